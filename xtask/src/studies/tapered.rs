//! Long tapered chains and the binary-collision approximation: grain 1
//! (5 mm SiC) struck at 0.01 mm/µs into a chain whose radii shrink by
//! (1 − q) per grain, the far end free. The leading pulse's peak velocity
//! per grain comes from an RK45 series of every grain (dense output
//! sampled finely), its arrival at each grain from the time of that peak.
//!
//! The predictions: the binary-collision approximation's velocity gain per
//! grain 2/(1 + μ), μ = (1 − q)³ (each collision an isolated hard-sphere
//! one), and its leading-grain energy E_j/E_1 = (4μ/(1 + μ)²)^{j−1}; and,
//! exactly, the chain's self-similarity: grain j + 1 is grain j scaled by
//! (1 − q) in size, so once the pulse has forgotten its start its gain G is
//! the same at every grain and its transit time per grain shrinks by
//! (1 − q) G^{−1/5} per grain (Hertz times scale with the size and as the
//! velocity to the −1/5).

use std::fmt::Write as _;

use anyhow::Result;

use super::{Ctx, Outcome, Series, list, range};

const R: f64 = 5.0;

fn scene(q: f64, n: usize) -> String {
    format!(
        "# An impulse into a long tapered chain.\n\
         [chain]\nkind = \"tapered\"\ngrains = {n}\ntaper = {q}\nradius_mm = {R}\n\n\
         [right]\nkind = \"free\"\n\n\
         [impulse]\nvelocity_mm_per_us = 0.01\n\n\
         [run]\nintegrator = \"rk45\"\n"
    )
}

/// Each grain's peak velocity and its time.
fn peaks(ctx: &Ctx, q: f64, n: usize, t_end: f64, sample: f64) -> Result<Vec<(f64, f64)>> {
    let path = ctx.scene(&format!("tapered_q{q}_n{n}"), &scene(q, n))?;
    let csv = ctx.p(&format!("tapered_q{q}.csv"));
    ctx.series_all(
        &path,
        &csv,
        &[
            "--sample-us",
            &sample.to_string(),
            "--until",
            "t-end",
            "--t-end",
            &t_end.to_string(),
        ],
    )?;
    let s = Series::read(&csv)?;
    let t = s.col("t_us")?;
    (1..=n)
        .map(|g| {
            let v = s.col(&format!("v_mm_per_us_g{g}"))?;
            let best = s.rows.iter().fold(&s.rows[0], |b, r| if r[v] > b[v] { r } else { b });
            Ok((best[v], best[t]))
        })
        .collect()
}

pub(crate) fn run(ctx: &Ctx) -> Result<Outcome> {
    let mut out = Outcome::default();
    let mut evidence = String::from(
        "| q | grains fitted | gain G (mean) | spread of G | binary-collision gain 2/(1 + μ) | G / BCA | \
         transit ratio / ((1 − q) G^(−1/5)) | E_40/E_1 (Hertz, leading grain) | E_40/E_1 (BCA) |\n\
         |---|---|---|---|---|---|---|---|---|\n",
    );
    // (q, grains, the self-similar window, t_end, sample step)
    let cases = [(0.05, 60, (20, 40), 400.0, 0.002), (0.1, 40, (15, 30), 300.0, 0.002)];
    let (mut spreads, mut ratios, mut transits, mut gains, mut energies) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut splits = Vec::new();
    for (q, n, (a, b), t_end, sample) in cases {
        let p = peaks(ctx, q, n, t_end, sample)?;
        let g: Vec<f64> = (a..b).map(|j| p[j].0 / p[j - 1].0).collect();
        let mean = g.iter().sum::<f64>() / g.len() as f64;
        let (lo, hi) = range(&g);
        let mu = (1.0 - q).powi(3);
        let bca = 2.0 / (1.0 + mu);
        // Successive transit times t_{j+1} − t_j, their ratios.
        let dt: Vec<f64> = (a..=b).map(|j| p[j].1 - p[j - 1].1).collect();
        let tr: Vec<f64> = dt.windows(2).map(|w| w[1] / w[0]).collect();
        let tr_mean = tr.iter().sum::<f64>() / tr.len() as f64;
        let predicted = (1.0 - q) * mean.powf(-0.2);
        // Leading-grain energy at grain 40 (or the last fitted one).
        let j = 40.min(b);
        let mass = |g: usize| (1.0 - q).powi(3 * (g as i32 - 1));
        let e_hertz = mass(j) * p[j - 1].0 * p[j - 1].0 / (0.01 * 0.01);
        let e_bca = (4.0 * mu / ((1.0 + mu) * (1.0 + mu))).powi(j as i32 - 1);
        writeln!(
            evidence,
            "| {q} | {}–{} | {mean:.5} | {:.1e} | {bca:.5} | {:.4} | {:.5} | {e_hertz:.4e} (grain {j}) | {e_bca:.4e} |",
            a,
            b,
            (hi - lo) / mean,
            mean / bca,
            tr_mean / predicted
        )?;
        // The energy ratio split: what the start leaves at the window's
        // first grain, and the gain's shortfall compounded beyond it.
        let start = mass(a) * p[a - 1].0 * p[a - 1].0
            / (0.01 * 0.01)
            / (4.0 * mu / ((1.0 + mu) * (1.0 + mu))).powi(a as i32 - 1);
        let compounded = (mean / bca).powi(2 * (j - a) as i32);
        splits.push(format!(
            "q = {q}: at grain {a} the leading grain holds {start:.3} of the BCA's energy (the impulse has \
             spread into a pulse several grains long); the gain's shortfall compounds by {compounded:.3} from grain \
             {a} to {j} (the product, {:.3}, is the measured ratio but for the gain's variation in the window).",
            start * compounded
        ));
        spreads.push((hi - lo) / mean);
        ratios.push(mean / bca);
        transits.push(tr_mean / predicted);
        gains.push(mean);
        energies.push(e_hertz / e_bca);
    }
    writeln!(evidence, "\n{}", splits.join(" "))?;
    out.claim(
        "constant-gain",
        format!(
            "relative spread of the gain per grain: {} (q = 0.05, 0.1)",
            list(&spreads, 1, true)
        ),
        &[("value", &spreads)],
    );
    out.claim(
        "transit-times",
        format!(
            "mean transit ratio over (1 − q) G^(−1/5): {}",
            list(&transits, 5, false)
        ),
        &[("value", &transits)],
    );
    out.claim(
        "gain-vs-binary-collisions",
        format!(
            "G / (2/(1 + μ)) = {} (q = 0.05, 0.1); G grows with q: {:.5} → {:.5}",
            list(&ratios, 4, false),
            gains[0],
            gains[1]
        ),
        &[("ratio", &ratios), ("growth", &[gains[1] - gains[0]])],
    );
    out.claim(
        "energy-vs-binary-collisions",
        format!(
            "leading-grain energy over the BCA's: {} (q = 0.05 at grain 40, q = 0.1 at grain 30)",
            list(&energies, 3, false)
        ),
        &[("value", &energies)],
    );
    if !ctx.quick {
        // A strong taper: no self-similar regime within 25 grains.
        let p = peaks(ctx, 0.2, 25, 150.0, 0.0005)?;
        let g: Vec<String> = (1..24).map(|j| format!("{:.3}", p[j].0 / p[j - 1].0)).collect();
        writeln!(
            evidence,
            "\nq = 0.2 (N = 25, BCA gain {:.4}): the gain per grain is {}: it rises to a maximum and falls \
             again, with no constant stretch in which to test self-similarity (not claimed).",
            2.0 / (1.0 + 0.8_f64.powi(3)),
            g.join(", ")
        )?;
    }
    let csv = ctx.p("tapered_q0.05.csv");
    ctx.spacetime(&mut out, &csv, "spacetime_ke.png", "ke", "Kinetic energy (log scale) against grain and time, q = 0.05: the pulse speeds up as the grains shrink and leaves energy behind")?;
    out.evidence = evidence;
    Ok(out)
}
