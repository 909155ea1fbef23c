//! Head-on collisions of solitary waves: a free chain of 5 mm SiC grains
//! struck at both ends with equal and opposite velocities, so two equal
//! waves meet in the middle (at the middle contact for an even N, at the
//! middle grain for an odd one). The force at contact 20 (RK45 dense
//! output sampled every 0.01 µs, each peak refined by a parabola through
//! the three samples around it) shows the incident wave, the other wave
//! after it has crossed, and the secondary waves the collision leaves.
//! The predictions: the waves cross; the chain's scale invariance makes
//! every ratio of forces and every shift in grains independent of the
//! amplitude; the secondary waves are stronger for an even N.

use std::fmt::Write as _;

use anyhow::{Context, Result};

use super::{Ctx, Outcome, Series, force_peaks, list, range};

const R: f64 = 5.0;

fn scene(n: usize, v: f64, both: bool) -> String {
    let mut vs = vec![0.0; n];
    vs[0] = v;
    if both {
        vs[n - 1] = -v;
    }
    let list = vs.iter().map(|x| format!("{x:e}")).collect::<Vec<_>>().join(", ");
    format!(
        "# {}\n\
         [chain]\nkind = \"monodisperse\"\ngrains = {n}\nradius_mm = {R}\n\n\
         [left]\nkind = \"free\"\n\n[right]\nkind = \"free\"\n\n\
         [impulse]\nvelocities_mm_per_us = [{list}]\n\n\
         [run]\nintegrator = \"rk45\"\nt_end_us = {}\nuntil = \"t-end\"\n",
        if both {
            "Two equal solitary waves launched from both ends meet in the middle."
        } else {
            "One solitary wave, the reference for the collision's phase shift."
        },
        // Long enough for the secondary waves to pass contact 20.
        600.0 * (0.01 / v).powf(0.2)
    )
}

/// (incident force, crossed force, largest secondary force, crossed wave's
/// arrival time) at contact 20 of the two-ended run.
fn collision(ctx: &Ctx, n: usize, v: f64) -> Result<(f64, f64, f64, f64)> {
    let path = ctx.scene(&format!("collision_n{n}_v{v}"), &scene(n, v, true))?;
    let csv = ctx.p(&format!("collision_n{n}_v{v}.csv"));
    let sample = format!("{}", 0.01 * (0.01 / v).powf(0.2));
    ctx.run(
        &path,
        &["--series", &csv, "--contacts-out", "20", "--sample-us", &sample],
    )?;
    let p = force_peaks(&Series::read(&csv)?, 20, 1e-6)?;
    let [incident, crossed, secondary, ..] = p[..] else {
        return None.with_context(|| format!("fewer than three force peaks at contact 20 (N = {n}, v0 = {v}): {p:?}"));
    };
    Ok((incident.1, crossed.1, secondary.1, crossed.0))
}

pub(crate) fn run(ctx: &Ctx) -> Result<Outcome> {
    let mut out = Outcome::default();
    let velocities: &[f64] = if ctx.quick { &[0.01, 0.03] } else { &[0.003, 0.01, 0.03] };
    let mut evidence = String::from(
        "Force peaks at contact 20 (RK45 at its default tolerance):\n\n\
         | N | v0, mm/µs | incident, kN | crossed, kN | secondary, kN | secondary / incident | phase shift, grains |\n\
         |---|---|---|---|---|---|---|\n",
    );
    let (mut crossed, mut secondary, mut shifts) = (Vec::new(), Vec::new(), Vec::new());
    for &v in velocities {
        let (fi, fc, fs, tc) = collision(ctx, 80, v)?;
        // Without the collision: one wave from grain 1 reaches contact 60
        // (as far from its start as contact 20 is from grain 80), peaking
        // there at the undisturbed time; the speed converts the shift to
        // grains.
        let path = ctx.scene(&format!("single_n80_v{v}"), &scene(80, v, false))?;
        let csv = ctx.p(&format!("single_n80_v{v}.csv"));
        let sample = format!("{}", 0.01 * (0.01 / v).powf(0.2));
        ctx.run(
            &path,
            &["--series", &csv, "--contacts-out", "20,60", "--sample-us", &sample],
        )?;
        let s = Series::read(&csv)?;
        let (p20, p60) = (force_peaks(&s, 20, 1e-6)?, force_peaks(&s, 60, 1e-6)?);
        let (t20, t60) = (p20.first().context("no peak")?.0, p60.first().context("no peak")?.0);
        let speed = 40.0 / (t60 - t20);
        let shift = (tc - t60) * speed;
        writeln!(
            evidence,
            "| 80 | {v} | {fi:.5} | {fc:.5} | {fs:.5} | {:.6} | {shift:.5} |",
            fs / fi
        )?;
        crossed.push(fc / fi);
        secondary.push(fs / fi);
        shifts.push(shift);
    }
    out.claim(
        "waves-cross",
        format!("crossed over incident force: {}", list(&crossed, 5, false)),
        &[("value", &crossed)],
    );
    let spread = |x: &[f64]| {
        let (lo, hi) = range(x);
        (hi - lo) / lo.abs()
    };
    let smallest = shifts.iter().map(|s| s.abs()).fold(f64::INFINITY, f64::min);
    out.claim(
        "phase-shift",
        format!(
            "{} grains against the undisturbed wave (negative: ahead of it; relative spread {:.1e})",
            list(&shifts, 5, false),
            spread(&shifts)
        ),
        &[("magnitude", &[smallest]), ("spread", &[spread(&shifts)])],
    );
    out.claim(
        "secondary-proportional",
        format!(
            "secondary over incident force: {} (relative spread {:.1e})",
            list(&secondary, 6, false),
            spread(&secondary)
        ),
        &[("ratio", &secondary), ("spread", &[spread(&secondary)])],
    );
    let (fi_odd, _, fs_odd, _) = collision(ctx, 81, 0.01)?;
    let even = secondary[velocities.iter().position(|&v| v == 0.01).context("v0 = 0.01 is run")?];
    let odd = fs_odd / fi_odd;
    writeln!(
        evidence,
        "\nN = 81 (the waves meet at grain 41), v0 = 0.01 mm/µs: secondary over incident {odd:.6}, against {even:.6} for N = 80."
    )?;
    out.claim(
        "even-stronger",
        format!(
            "secondary over incident: N = 80 {even:.5}, N = 81 {odd:.5} (ratio {:.3})",
            even / odd
        ),
        &[("value", &[even / odd])],
    );
    let csv = ctx.p("collision_all_n80.csv");
    let path = ctx.scene("collision_n80_series", &scene(80, 0.01, true))?;
    ctx.series_all(&path, &csv, &["--integrator", "verlet", "--every", "100"])?;
    ctx.spacetime(&mut out, &csv, "spacetime_ke.png", "ke", "Kinetic energy (log scale) against grain and time, N = 80: the two waves cross in the middle and leave secondary waves behind")?;
    out.evidence = evidence;
    Ok(out)
}
