//! A solitary wave meeting a wall: a chain of 40 grains of 5 mm SiC struck
//! at grain 1 ends at a wall of a chosen elasticity (its Hertz constant
//! D_wall: ten times softer than the grains, the grains' own, ten times
//! stiffer, and rigid, D_wall = 1e-6 D). The wall's force (contact 40, the
//! right end) is compared with the free wave's force at the same contact of
//! an 80-grain chain (where nothing has come back yet).
//!
//! The prediction in closed form: a rigid wall is a mirror. The grain–wall
//! constant k_w = 2 √R/(D + D_wall) is, at D_wall = 0, 2^{3/2} times the
//! pair's √(R/2)/D, so the wall contact at overlap δ pushes as the contact
//! of the grain with its mirror image at overlap 2δ: the wall's force is the
//! force at the middle of a chain met by the mirror image of the wave. In a
//! linear chain (a weak pulse over a static load) the two waves superpose,
//! so the wall's dynamic force is exactly twice the free wave's at the same
//! contact. Beyond it the trends: the wall's force grows and the
//! reflection's delay shrinks as the wall stiffens.

use std::fmt::Write as _;

use anyhow::{Context, Result};

use super::{Ctx, Outcome, Series, force_peaks, list};

const R: f64 = 5.0;
const D: f64 = 0.003266;

fn scene(n: usize, wall_d: Option<f64>, load: Option<f64>, v: f64) -> String {
    let wall = wall_d.map_or(String::new(), |d| {
        format!(
            "[materials.wall]\ndensity_mg_per_mm3 = 3.2\nd_coef_mm2_per_kn = {d:e}\n\n\
             [right]\nkind = \"wall\"\nmaterial = \"wall\"\n\n"
        )
    });
    let load = load.map_or(String::new(), |f| format!("[load]\nforce_kn = {f}\n\n"));
    format!(
        "# A wave into a wall{}.\n\
         [chain]\nkind = \"monodisperse\"\ngrains = {n}\nradius_mm = {R}\n\n{wall}{load}\
         [impulse]\nvelocity_mm_per_us = {v:e}\n\n\
         [run]\nintegrator = \"rk45\"\nt_end_us = {}\nuntil = \"t-end\"\n",
        wall_d.map_or(" (the reference: a longer chain)".into(), |d| format!(
            " with D_wall = {d:e} mm²/kN"
        )),
        // Long enough for the wave to reach contact 40 and the wall to push
        // it back (a loaded chain's pulse runs at about c0 whatever v0).
        if load.is_empty() {
            400.0 * (0.01 / v).powf(0.2)
        } else {
            600.0
        }
    )
}

/// The first force peak (time, force) at `contact` rising above `base`
/// (the static force) by more than 1 % of the largest rise: the wave's, not
/// the precursor's ripples ahead of it.
fn first_peak(ctx: &Ctx, name: &str, text: &str, contact: usize, base: f64) -> Result<(f64, f64)> {
    let path = ctx.scene(name, text)?;
    let csv = ctx.p(&format!("{name}.csv"));
    ctx.run(
        &path,
        &[
            "--series",
            &csv,
            "--contacts-out",
            &contact.to_string(),
            "--sample-us",
            "0.01",
        ],
    )?;
    let peaks = force_peaks(&Series::read(&csv)?, contact, base)?;
    let top = peaks.iter().map(|p| p.1 - base).fold(0.0, f64::max);
    peaks
        .into_iter()
        .find(|p| p.1 - base > 0.01 * top)
        .with_context(|| format!("no force peak at contact {contact} ({name})"))
}

pub(crate) fn run(ctx: &Ctx) -> Result<Outcome> {
    let mut out = Outcome::default();
    // The linear limit: a weak pulse over F0 = 0.1 kN, a rigid wall.
    let f0 = 0.1;
    let v_weak = 1e-6;
    let (_, wall) = first_peak(
        ctx,
        "linear_rigid",
        &scene(40, Some(D * 1e-6), Some(f0), v_weak),
        40,
        f0,
    )?;
    let (_, free) = first_peak(ctx, "linear_reference", &scene(80, None, Some(f0), v_weak), 40, f0)?;
    let doubling = (wall - f0) / (free - f0);
    out.claim(
        "linear-doubling",
        format!("rigid wall's dynamic force over the free wave's: {doubling:.5}"),
        &[("value", &[doubling])],
    );
    let mut evidence = format!(
        "Weak pulse (v0 = {v_weak} mm/µs) over F0 = {f0} kN: the rigid wall's peak {wall:.9} kN, the free wave's at \
         contact 40 {free:.9} kN; dynamic parts {:.4e} and {:.4e} kN.\n\n\
         Uncompressed, v0 = 0.01 mm/µs (RK45 at its default tolerance, peaks refined from samples 0.01 µs apart):\n\n\
         | wall | D_wall, mm²/kN | wall's peak force, kN | over the free wave's | its time, µs | delay after the free wave's peak, µs |\n\
         |---|---|---|---|---|---|\n",
        wall - f0,
        free - f0
    );
    let (t_free, f_free) = first_peak(ctx, "reference", &scene(80, None, None, 0.01), 40, 0.0)?;
    let (mut ratios, mut delays) = (Vec::new(), Vec::new());
    for (label, d) in [
        ("10× softer", 10.0 * D),
        ("the grains'", D),
        ("10× stiffer", 0.1 * D),
        ("rigid", 1e-6 * D),
    ] {
        let (t, f) = first_peak(ctx, &format!("wall_d{d:e}"), &scene(40, Some(d), None, 0.01), 40, 0.0)?;
        writeln!(
            evidence,
            "| {label} | {d:.4e} | {f:.5} | {:.5} | {t:.3} | {:.3} |",
            f / f_free,
            t - t_free
        )?;
        ratios.push(f / f_free);
        delays.push(t - t_free);
    }
    writeln!(
        evidence,
        "\nThe free wave's peak at contact 40 of the 80-grain chain: {f_free:.5} kN at {t_free:.3} µs."
    )?;
    let steps = |x: &[f64]| x.windows(2).map(|w| w[1] - w[0]).collect::<Vec<f64>>();
    out.claim(
        "force-grows-with-stiffness",
        format!(
            "wall's force over the wave's, softest to rigid: {}",
            list(&ratios, 4, false)
        ),
        &[("increase", &steps(&ratios))],
    );
    let shrink: Vec<f64> = steps(&delays).iter().map(|d| -d).collect();
    out.claim(
        "delay-shrinks-with-stiffness",
        format!(
            "delay of the wall's peak after the free wave's, softest to rigid: {} µs",
            list(&delays, 3, false)
        ),
        &[("decrease", &shrink)],
    );
    let path = ctx.scene("wall_series", &scene(40, Some(D), None, 0.01))?;
    let csv = ctx.p("wall_series.csv");
    ctx.series_all(&path, &csv, &["--integrator", "verlet", "--every", "50"])?;
    ctx.spacetime(
        &mut out,
        &csv,
        "spacetime_v.png",
        "v",
        "Grain velocity against grain and time: the wave reflects from a wall of the grains' material and leaves the struck end again",
    )?;
    out.evidence = evidence;
    Ok(out)
}
