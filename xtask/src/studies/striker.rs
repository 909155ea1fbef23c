//! Solitary wave trains: a striker heavier than the grains (a SiC sphere of
//! radius R_s, mass (R_s/R)³ m) hits a free chain of 5 mm SiC grains, or a
//! wave crosses from large beads into small ones (a stepped chain). The
//! force at a contact far down the chain (RK45 dense output sampled every
//! 0.05 µs, peaks refined by a parabola) shows the train.
//!
//! The predictions: a train of solitary waves ordered by decreasing
//! amplitude, longer the heavier the striker; and, exactly by the chain's
//! scale invariance (v0 → λ v0, t → λ^{−1/5} t, F → λ^{6/5} F), that the
//! train's shape and the edge force's unloading time τ v0^{1/5} depend on
//! the masses only, as the source's analysis has it.

use std::fmt::Write as _;

use anyhow::{Context, Result};

use super::{Ctx, Outcome, Series, force_peaks, range};

const R: f64 = 5.0;
const N: usize = 200;

fn striker(rs: f64, v: f64) -> String {
    let radii: Vec<String> = std::iter::once(rs)
        .chain(std::iter::repeat_n(R, N - 1))
        .map(|r| r.to_string())
        .collect();
    format!(
        "# A SiC striker of radius {rs} mm (mass {:.3} grains) into a free chain of 5 mm grains.\n\
         [chain]\nkind = \"explicit\"\nradii_mm = [{}]\n\n\
         [left]\nkind = \"free\"\n\n[right]\nkind = \"free\"\n\n\
         [impulse]\nvelocity_mm_per_us = {v}\n\n\
         [run]\nintegrator = \"rk45\"\nt_end_us = {}\nuntil = \"t-end\"\n",
        (rs / R).powi(3),
        radii.join(", "),
        2000.0 * (0.01 / v).powf(0.2)
    )
}

fn stepped() -> String {
    let radii: Vec<String> = std::iter::repeat_n(2.0 * R, 40)
        .chain(std::iter::repeat_n(R, N - 40))
        .map(|r| r.to_string())
        .collect();
    format!(
        "# A stepped chain: 40 beads of 10 mm, then 160 of 5 mm; the first struck. Both ends free, so\n\
         # what the step reflects leaves the chain instead of coming back among the train.\n\
         [chain]\nkind = \"explicit\"\nradii_mm = [{}]\n\n\
         [left]\nkind = \"free\"\n\n[right]\nkind = \"free\"\n\n\
         [impulse]\nvelocity_mm_per_us = 0.01\n\n\
         [run]\nintegrator = \"rk45\"\nt_end_us = 2000.0\nuntil = \"t-end\"\n",
        radii.join(", ")
    )
}

/// The train at `contact`: the force peaks above 1 % of the largest, and
/// the edge (contact 1) force's time to fall from its maximum to 1/e of it.
fn train(ctx: &Ctx, name: &str, scene: &str, contact: usize, sample: f64) -> Result<(Vec<f64>, f64)> {
    let path = ctx.scene(name, scene)?;
    let csv = ctx.p(&format!("{name}.csv"));
    ctx.run(
        &path,
        &[
            "--series",
            &csv,
            "--contacts-out",
            &format!("1,{contact}"),
            "--sample-us",
            &sample.to_string(),
        ],
    )?;
    let s = Series::read(&csv)?;
    let all = force_peaks(&s, contact, 0.0)?;
    let top = all.iter().map(|p| p.1).fold(0.0, f64::max);
    let peaks: Vec<f64> = all.iter().map(|p| p.1).filter(|&f| f > 0.01 * top).collect();
    let (t, f) = (s.col("t_us")?, s.col("force_kn_c1")?);
    let imax = (0..s.rows.len()).fold(0, |b, i| if s.rows[i][f] > s.rows[b][f] { i } else { b });
    let fmax = s.rows[imax][f];
    let fall = s.rows[imax..]
        .windows(2)
        .find(|w| w[1][f] < fmax / std::f64::consts::E)
        .map(|w| {
            let target = fmax / std::f64::consts::E;
            w[0][t] + (w[0][f] - target) / (w[0][f] - w[1][f]) * (w[1][t] - w[0][t]) - s.rows[imax][t]
        })
        .context("the edge force never fell to 1/e of its maximum")?;
    Ok((peaks, fall))
}

fn decreasing(p: &[f64]) -> f64 {
    p.windows(2).map(|w| w[1] / w[0]).fold(0.0, f64::max)
}

pub(crate) fn run(ctx: &Ctx) -> Result<Outcome> {
    let mut out = Outcome::default();
    let mut evidence = String::from(
        "Force peaks above 1 % of the largest at contact 150 (RK45 at its default tolerance):\n\n\
         | striker | mass / grain's | v0, mm/µs | waves | amplitudes, kN (first five) | edge force: max to 1/e, µs | same × (v0/0.01)^(1/5) |\n\
         |---|---|---|---|---|---|---|\n",
    );
    let mut row = |label: &str, rs: f64, v: f64, p: &[f64], tau: f64| {
        let first: Vec<String> = p.iter().take(5).map(|f| format!("{f:.4}")).collect();
        let _ = writeln!(
            evidence,
            "| {label} | {:.3} | {v} | {} | {} | {tau:.3} | {:.4} |",
            (rs / R).powi(3),
            p.len(),
            first.join(", "),
            tau * (v / 0.01).powf(0.2)
        );
    };
    let mut counts = Vec::new();
    let (mut heavy, mut tau_ref) = (Vec::new(), 0.0);
    for rs in [6.3, 10.0, 15.0] {
        let (p, tau) = train(ctx, &format!("striker_r{rs}_v0.01"), &striker(rs, 0.01), 150, 0.05)?;
        row(&format!("R_s = {rs} mm"), rs, 0.01, &p, tau);
        counts.push(p.len() as f64);
        if rs == 10.0 {
            (heavy, tau_ref) = (p, tau);
        }
    }
    out.claim(
        "train-ordered",
        format!(
            "M = 8 m: {} waves, successive amplitude ratios at most {:.3}",
            heavy.len(),
            decreasing(&heavy)
        ),
        &[
            ("count", &[heavy.len() as f64]),
            ("largest_ratio", &[decreasing(&heavy)]),
        ],
    );
    out.claim(
        "heavier-longer",
        format!(
            "waves for M = 2, 8, 27 m: {}",
            counts.iter().map(|c| format!("{c}")).collect::<Vec<_>>().join(", ")
        ),
        &[("increase", &[counts[1] - counts[0], counts[2] - counts[1]])],
    );
    // The masses alone: the same striker at three velocities.
    let velocities: &[f64] = if ctx.quick { &[0.003, 0.03] } else { &[0.003, 0.03, 0.1] };
    let mut shapes = vec![heavy.iter().map(|f| f / heavy[0]).collect::<Vec<f64>>()];
    let mut taus = vec![tau_ref];
    for &v in velocities {
        let sample = 0.05 * (0.01 / v).powf(0.2);
        let (p, tau) = train(ctx, &format!("striker_r10_v{v}"), &striker(10.0, v), 150, sample)?;
        row("R_s = 10 mm", 10.0, v, &p, tau);
        shapes.push(p.iter().map(|f| f / p[0]).collect());
        taus.push(tau * (v / 0.01).powf(0.2));
    }
    let n = shapes.iter().map(Vec::len).min().unwrap_or(0).min(8);
    let mut worst = 0.0_f64;
    for s in &shapes[1..] {
        for k in 0..n {
            worst = worst.max((s[k] / shapes[0][k] - 1.0).abs());
        }
    }
    let (lo, hi) = range(&taus);
    out.claim(
        "masses-only",
        format!(
            "the first {n} amplitudes over the first agree to {worst:.1e}; τ v0^(1/5) spread {:.1e}",
            (hi - lo) / lo
        ),
        &[("shape", &[worst]), ("time", &[(hi - lo) / lo])],
    );
    let (p, _) = train(ctx, "stepped", &stepped(), 150, 0.05)?;
    // The step contact (40) and the first train: the peaks up to the first
    // that is larger than the one before.
    let path = ctx.scene("stepped", &stepped())?;
    let csv = ctx.p("stepped_step.csv");
    ctx.run(
        &path,
        &["--series", &csv, "--contacts-out", "40", "--sample-us", "0.05"],
    )?;
    let step = Series::read(&csv)?;
    let at_step = force_peaks(&step, 40, 0.0)?;
    let top = at_step.iter().map(|q| q.1).fold(0.0, f64::max);
    let loads: Vec<String> = at_step
        .iter()
        .filter(|q| q.1 > 0.01 * top)
        .map(|q| format!("{:.4} kN at {:.1} µs", q.1, q.0))
        .collect();
    let first = p.windows(2).position(|w| w[1] > w[0]).map_or(p.len(), |i| i + 1);
    writeln!(
        evidence,
        "\nStepped chain (40 beads of 10 mm, then 5 mm ones), at contact 150: {} waves, {}. The step contact \
         (40) is loaded {} times: {}. The first train is the first {first} waves (largest successive ratio {:.3}); \
         then the next group arrives.",
        p.len(),
        p.iter()
            .take(6)
            .map(|f| format!("{f:.4}"))
            .collect::<Vec<_>>()
            .join(", "),
        loads.len(),
        loads.join("; "),
        decreasing(&p[..first])
    )?;
    out.claim(
        "stepped-chain",
        format!(
            "{} waves, successive amplitude ratios at most {:.3}",
            p.len(),
            decreasing(&p)
        ),
        &[("count", &[p.len() as f64]), ("largest_ratio", &[decreasing(&p)])],
    );
    let csv = ctx.p("striker_r10_v0.01_all.csv");
    let path = ctx.scene("striker_r10_series", &striker(10.0, 0.01))?;
    ctx.series_all(
        &path,
        &csv,
        &["--integrator", "verlet", "--every", "200", "--t-end", "1200"],
    )?;
    ctx.spacetime(&mut out, &csv, "spacetime_ke.png", "ke", "Kinetic energy (log scale) against grain and time: a striker of eight grains' mass sends a train of solitary waves of decreasing amplitude")?;
    out.evidence = evidence;
    Ok(out)
}
