//! Nesterenko's solitary wave: an impulse on the first grain of an
//! uncompressed monodisperse Hertz chain (N = 100, 5 mm SiC, the far end
//! free) settles into a solitary wave; `run --wave 40,80` measures it well
//! away from both ends. The predictions: the long-wave continuum's speed
//! (Nesterenko 1983), the exponents that follow from the chain's scale
//! invariance for F = k δ^n, and the virial identity for the kinetic share.

use std::fmt::Write as _;

use anyhow::Result;

use super::{Ctx, Outcome, Series, list, num, range, slope};

/// SiC as the scenes use it (the default material): mg/mm³ and the Hertz
/// elastic constant D = (3/2)(1 − σ²)/E, mm²/kN.
const RHO: f64 = 3.2;
const D: f64 = 0.003266;
/// Grain radius, mm.
const R: f64 = 5.0;

fn scene(velocity: f64, exponent: f64) -> String {
    format!(
        "# Nesterenko's solitary wave: an impulse into an uncompressed chain.\n\
         [chain]\nkind = \"monodisperse\"\ngrains = 100\nradius_mm = {R}\n\n\
         [contact]\nexponent = {exponent}\n\n\
         [right]\nkind = \"free\"\n\n\
         [impulse]\nvelocity_mm_per_us = {velocity}\n\n\
         # long enough for the slowest wave (n = 2.5, v0 = 0.001) to reach grain N\n\
         [run]\nt_end_us = 20000.0\n"
    )
}

/// Nesterenko's long-wave speed for the Hertz chain,
/// V = 0.6802 (2E / (a ρ^{3/2} (1 − ν²)))^{1/3} F_m^{1/6}, with a the
/// diameter and 2E/(1 − ν²) = 3/D.
fn nesterenko_speed(force_kn: f64) -> f64 {
    0.6802 * (3.0 / (D * 2.0 * R * RHO.powf(1.5))).cbrt() * force_kn.powf(1.0 / 6.0)
}

/// The continuum wave's speed in terms of its peak grain velocity,
/// V = (4/5)^{2/5} c^{4/5} v_m^{1/5}, with c = a^{5/4} √(k/m) (the
/// continuum equation u_tt = c² ∂x[(−u_x)^{3/2}] + …, a the diameter,
/// k = √(R/2)/D the pair's Hertz constant).
fn continuum_speed(vm: f64) -> f64 {
    let a = 2.0 * R;
    let k = (R / 2.0).sqrt() / D;
    let m = RHO * std::f64::consts::PI * a.powi(3) / 6.0;
    let c = a.powf(1.25) * (k / m).sqrt();
    0.8_f64.powf(0.4) * c.powf(0.8) * vm.powf(0.2)
}

pub(crate) fn run(ctx: &Ctx) -> Result<Outcome> {
    let mut out = Outcome::default();
    let velocities: &[f64] = if ctx.quick {
        &[0.001, 0.01, 0.1]
    } else {
        &[0.001, 0.003, 0.01, 0.03, 0.1]
    };
    let mut evidence = String::from(
        "The leading wave between grains 40 and 80 (RK45 at its default tolerance, peak times from the \
         dense output):\n\n| n | v0, mm/µs | speed, mm/µs | peak force, kN | width, grains | peak velocity / v0 | \
         Nesterenko's V (n = 1.5), mm/µs |\n|---|---|---|---|---|---|---|\n",
    );
    // (exponent, [(ln F, ln V, width)])
    let mut laws = Vec::new();
    for &n in &[1.5, 2.0, 2.5] {
        let mut pts = Vec::new();
        for &v in velocities {
            let path = ctx.scene(&format!("n{n}_v{v}"), &scene(v, n))?;
            let w = &ctx.run(&path, &["--wave", "40,80"])?["wave"];
            let (c, f, width, vm) = (
                num(w, &["speed_mm_per_us"])?,
                num(w, &["peak_force_kn"])?,
                num(w, &["width_grains"])?,
                num(w, &["peak_velocity_mm_per_us"])?,
            );
            let vn = if n == 1.5 {
                format!("{:.4}", nesterenko_speed(f))
            } else {
                "–".into()
            };
            writeln!(
                evidence,
                "| {n} | {v} | {c:.5} | {f:.5} | {width:.5} | {:.5} | {vn} |",
                vm / v
            )?;
            pts.push((f.ln(), c.ln(), width, c / nesterenko_speed(f), c / continuum_speed(vm)));
        }
        laws.push((n, pts));
    }
    let exponent = |n: f64| -> f64 {
        let pts = &laws.iter().find(|(m, _)| *m == n).expect("run above").1;
        let (x, y): (Vec<f64>, Vec<f64>) = pts.iter().map(|p| (p.0, p.1)).unzip();
        slope(&x, &y)
    };
    let hertz = &laws[0].1;
    let e15 = exponent(1.5);
    out.claim(
        "speed-exponent",
        format!("V ∝ F_m^{e15:.6} (fit over v0 = {:?} mm/µs)", velocities),
        &[("value", &[e15])],
    );
    let ratios: Vec<f64> = hertz.iter().map(|p| p.3).collect();
    out.claim(
        "speed-prefactor",
        format!("V / V_Nesterenko = {}", list(&ratios, 4, false)),
        &[("value", &ratios)],
    );
    let by_vm: Vec<f64> = hertz.iter().map(|p| p.4).collect();
    out.claim(
        "speed-peak-velocity",
        format!("V / ((4/5)^(2/5) c^(4/5) v_m^(1/5)) = {}", list(&by_vm, 5, false)),
        &[("value", &by_vm)],
    );
    let widths: Vec<f64> = hertz.iter().map(|p| p.2).collect();
    let (lo, hi) = range(&widths);
    let spread = hi / lo - 1.0;
    out.claim(
        "width-amplitude",
        format!("width {lo:.6}–{hi:.6} grains over a 100-fold v0 (spread {spread:.1e})"),
        &[("value", &[spread])],
    );
    let (e2, e25) = (exponent(2.0), exponent(2.5));
    out.claim(
        "exponent-other-laws",
        format!("n = 2: {e2:.5} (law 0.25); n = 2.5: {e25:.5} (law 0.3)"),
        &[("n2", &[e2]), ("n2_5", &[e25])],
    );

    // The kinetic share: a Verlet series of every grain and contact while
    // the wave crosses grains 30–70.
    let path = ctx.scene("kinetic_share", &scene(0.01, 1.5))?;
    let csv = ctx.p("series_n1.5_v0.01.csv");
    ctx.series_all(
        &path,
        &csv,
        &[
            "--contacts-out",
            "all",
            "--every",
            "20",
            "--until",
            "t-end",
            "--t-end",
            "450",
        ],
    )?;
    let s = Series::read(&csv)?;
    let ke_cols: Vec<usize> = (1..=100).map(|g| s.col(&format!("ke_j_g{g}"))).collect::<Result<_>>()?;
    let v_cols: Vec<usize> = (1..=100)
        .map(|g| s.col(&format!("v_mm_per_us_g{g}")))
        .collect::<Result<_>>()?;
    let contact = |j: usize| -> Result<(usize, usize)> {
        Ok((s.col(&format!("delta_mm_c{j}"))?, s.col(&format!("force_kn_c{j}"))?))
    };
    let contacts: Vec<(usize, usize)> = (0..=100).map(contact).collect::<Result<_>>()?;
    let (mut ke, mut pe, mut rows) = (0.0, 0.0, 0);
    for row in &s.rows {
        let peak = (0..100).fold(0, |b, g| if row[v_cols[g]] > row[v_cols[b]] { g } else { b }) + 1;
        if !(30..=70).contains(&peak) {
            continue;
        }
        // Grains peak − 8 … peak + 8 and the contacts among them: the
        // wave (about five grains long) and none of the tail far behind.
        for g in peak - 8..=peak + 8 {
            ke += row[ke_cols[g - 1]];
        }
        for &(d, f) in &contacts[peak - 8..=peak + 7] {
            // Potential energy of F = k δ^n: F δ / (n + 1).
            pe += row[f] * row[d] / 2.5;
        }
        rows += 1;
    }
    let share = ke / (ke + pe);
    // The energy in the wave: the window's mean over the input ½ m v0².
    let mass = RHO * 4.0 / 3.0 * std::f64::consts::PI * R.powi(3);
    let fraction = (ke + pe) / rows as f64 / (0.5 * mass * 0.01 * 0.01);
    out.claim(
        "energy-in-wave",
        format!("{fraction:.5} of ½ m v0² in grains peak ± 8 (mean over {rows} samples)"),
        &[("value", &[fraction])],
    );
    out.claim(
        "kinetic-share",
        format!("{share:.5} (time average over {rows} samples)"),
        &[("value", &[share])],
    );
    writeln!(
        evidence,
        "\nKinetic share of the wave's energy (Verlet, every 20th step while the peak crosses grains \
         30–70, grains peak ± 8): {share:.5} against 5/9 = {:.5}.",
        5.0 / 9.0
    )?;
    for (name, quantity, caption) in [
        (
            "spacetime_v.png",
            "v",
            "Grain velocity against grain and time: the solitary wave crossing the chain (v0 = 0.01 mm/µs)",
        ),
        (
            "spacetime_ke.png",
            "ke",
            "Kinetic energy on a log scale: the wave and the weak tail it leaves behind",
        ),
    ] {
        ctx.spacetime(&mut out, &csv, name, quantity, caption)?;
    }
    out.evidence = evidence;
    Ok(out)
}
