//! Decorated tapered chains: ten large SiC grains tapered by q = 0.1 from
//! 5 mm, with a small grain of s times their neighbours' geometric-mean
//! radius between each pair (s = 0.3, 0.5, 0.7), struck at grain 1 between
//! walls, ω = 0. T_N of the decorated chain is compared with two simple
//! tapers: the ten large grains alone, and a 19-grain taper from 5 mm of
//! the decorated chain's total mass (its q found by bisection here).
//!
//! The trend in closed form: in the binary-collision picture each
//! large–small–large step hands on a fraction
//! [4ε/(1 + ε)²] [4(μ/ε)/(1 + μ/ε)²] of the leading grain's energy (ε the
//! small-to-large mass ratio s³(1 − q)^{3/2}, μ = (1 − q)³), which grows
//! with ε for ε < √μ: smaller interstitials absorb more.

use std::fmt::Write as _;

use anyhow::Result;

use super::{Ctx, Outcome, list, num};

const R: f64 = 5.0;
const Q: f64 = 0.1;
const LARGE: usize = 10;

fn scene(radii: &[f64], what: &str) -> String {
    let r: Vec<String> = radii.iter().map(|x| format!("{x:.9}")).collect();
    format!(
        "# {what}: struck at grain 1 between walls.\n[chain]\nkind = \"explicit\"\nradii_mm = [{}]\n",
        r.join(", ")
    )
}

fn decorated(s: f64) -> Vec<f64> {
    let mut r = Vec::new();
    for k in 0..LARGE {
        let big = R * (1.0 - Q).powi(k as i32);
        r.push(big);
        if k + 1 < LARGE {
            r.push(s * big * (1.0 - Q).sqrt());
        }
    }
    r
}

/// A simple taper of `n` grains from R whose total mass (Σ r³) is `mass`.
fn same_mass(n: usize, mass: f64) -> (f64, Vec<f64>) {
    let total = |q: f64| (0..n).map(|k| (R * (1.0 - q).powi(k as i32)).powi(3)).sum::<f64>();
    let (mut lo, mut hi) = (0.0, 0.9);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if total(mid) > mass { lo = mid } else { hi = mid }
    }
    let q = 0.5 * (lo + hi);
    (q, (0..n).map(|k| R * (1.0 - q).powi(k as i32)).collect())
}

pub(crate) fn run(ctx: &Ctx) -> Result<Outcome> {
    let mut out = Outcome::default();
    let t_n = |name: &str, radii: &[f64], what: &str| -> Result<f64> {
        let path = ctx.scene(name, &scene(radii, what))?;
        num(&ctx.run(&path, &[])?, &["t_n"])
    };
    let large: Vec<f64> = (0..LARGE).map(|k| R * (1.0 - Q).powi(k as i32)).collect();
    let t_large = t_n("large_grains_only", &large, "The ten large grains alone")?;
    let mut evidence = format!(
        "T_N by RK45 at its default tolerance. The ten large grains alone: T_N = {t_large:.5}.\n\n\
         | s | T_N decorated | same-mass taper (q, N = 19) | its T_N | decorated / same mass | decorated / large grains | \
         binary-collision share per step |\n|---|---|---|---|---|---|---|\n"
    );
    let (mut by_mass, mut by_large, mut tns) = (Vec::new(), Vec::new(), Vec::new());
    let mu = (1.0 - Q).powi(3);
    for s in [0.3, 0.5, 0.7] {
        let dec = decorated(s);
        let td = t_n(
            &format!("decorated_s{s}"),
            &dec,
            &format!("A decorated taper, interstitials s = {s}"),
        )?;
        let mass: f64 = dec.iter().map(|r| r.powi(3)).sum();
        let (q, simple) = same_mass(dec.len(), mass);
        let tm = t_n(
            &format!("same_mass_s{s}"),
            &simple,
            &format!("A simple taper of the s = {s} chain's mass"),
        )?;
        let eps = s.powi(3) * (1.0 - Q).powf(1.5);
        let share = 4.0 * eps / (1.0 + eps).powi(2) * 4.0 * (mu / eps) / (1.0 + mu / eps).powi(2);
        writeln!(
            evidence,
            "| {s} | {td:.5} | q = {q:.4} | {tm:.5} | {:.3} | {:.3} | {share:.4} |",
            td / tm,
            td / t_large
        )?;
        by_mass.push(td / tm);
        by_large.push(td / t_large);
        tns.push(td);
    }
    out.claim(
        "same-mass",
        format!(
            "T_N decorated over a simple taper of the same mass: {} (s = 0.3, 0.5, 0.7)",
            list(&by_mass, 3, false)
        ),
        &[("value", &by_mass)],
    );
    out.claim(
        "same-large-grains",
        format!(
            "T_N decorated over the large grains alone: {}",
            list(&by_large, 3, false)
        ),
        &[("value", &by_large)],
    );
    let steps: Vec<f64> = tns.windows(2).map(|w| w[1] - w[0]).collect();
    out.claim(
        "smaller-interstitials",
        format!("T_N decorated at s = 0.3, 0.5, 0.7: {}", list(&tns, 4, false)),
        &[("increase", &steps)],
    );
    let path = ctx.scene(
        "decorated_s0.3_series",
        &scene(&decorated(0.3), "A decorated taper, s = 0.3"),
    )?;
    let csv = ctx.p("decorated_s0.3.csv");
    ctx.series_all(&path, &csv, &["--every", "20", "--until", "t-end", "--t-end", "200"])?;
    ctx.spacetime(
        &mut out,
        &csv,
        "spacetime_ke.png",
        "ke",
        "Kinetic energy (log scale) against grain and time, s = 0.3: the small grains between the large ones scatter the pulse",
    )?;
    out.evidence = evidence;
    Ok(out)
}
