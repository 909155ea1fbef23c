//! The coefficient of restitution of viscoelastic spheres: a free pair of
//! 5 mm SiC grains with the Kuwabara–Kono force
//! F = k δ^{3/2} + γ δ^{1/2} dδ/dt (clipped at zero: the grains part when
//! it vanishes), struck at v, measured by `run --restitution`.
//!
//! With A = γ/k and α = k/m_eff the coefficient depends on
//! x = A α^{2/5} v^{1/5} alone. The predictions: the first two terms of
//! Ramírez et al.'s series ε = 1 − C1 x + C2 x² ∓ …, C1 in closed form here
//! (first-order perturbation of the elastic collision: the energy lost is
//! ∫ γ δ^{1/2} δ̇² dt along the Hertz orbit), the v^{1/5} law, and ε at
//! strong damping against an independent fixed-step RK4 of the same
//! (dimensionless) equation written below.

use std::fmt::Write as _;

use anyhow::Result;

use super::{Ctx, Outcome, num, slope};

const RHO: f64 = 3.2;
const D: f64 = 0.003266;
const R: f64 = 5.0;

/// The pair's k (kN/mm^{3/2}) and α = k/m_eff (1/(mm^{1/2} µs²)).
fn pair() -> (f64, f64) {
    let k = (R / 2.0).sqrt() / D;
    let m = RHO * 4.0 / 3.0 * std::f64::consts::PI * R.powi(3);
    (k, k / (m / 2.0))
}

/// γ (kN·µs/mm^{3/2}) that gives the dimensionless loss `x` at impact
/// velocity `v` (mm/µs).
fn gamma_for(x: f64, v: f64) -> f64 {
    let (k, alpha) = pair();
    x * k / (alpha.powf(0.4) * v.powf(0.2))
}

/// The first coefficient in closed form: 1 − ε = C1 x + O(x²) with
/// C1 = 2 (2/5) B(3/5, 3/2) (5/4)^{3/5}.
fn c1() -> f64 {
    0.8 * gamma(0.6) * gamma(1.5) / gamma(2.1) * 1.25_f64.powf(0.6)
}

/// Γ(z) for z > 0.
fn gamma(z: f64) -> f64 {
    hertzchain_contact::ln_gamma(z).exp()
}

/// The independent reference: ξ'' = −(ξ^{3/2} + x ξ^{1/2} ξ'), clipped at
/// zero, from ξ = 0, ξ' = 1 (the dimensionless pair), by classical RK4 at
/// step `h`, until the force vanishes on the way out; the separation is
/// located inside the last step by bisection on the RK4 substep. Returns
/// ε = −ξ' there.
fn reference(x: f64, h: f64) -> f64 {
    let acc = |q: f64, p: f64| {
        if q <= 0.0 {
            0.0
        } else {
            -(q.powf(1.5) + x * q.sqrt() * p).max(0.0)
        }
    };
    let step = |q: f64, p: f64, h: f64| -> (f64, f64) {
        let (k1q, k1p) = (p, acc(q, p));
        let (k2q, k2p) = (p + h / 2.0 * k1p, acc(q + h / 2.0 * k1q, p + h / 2.0 * k1p));
        let (k3q, k3p) = (p + h / 2.0 * k2p, acc(q + h / 2.0 * k2q, p + h / 2.0 * k2p));
        let (k4q, k4p) = (p + h * k3p, acc(q + h * k3q, p + h * k3p));
        (
            q + h / 6.0 * (k1q + 2.0 * k2q + 2.0 * k3q + k4q),
            p + h / 6.0 * (k1p + 2.0 * k2p + 2.0 * k3p + k4p),
        )
    };
    // The force the grains feel, unclipped: it crosses zero where they part.
    let force = |q: f64, p: f64| if q <= 0.0 { -1.0 } else { q.powf(1.5) + x * q.sqrt() * p };
    let (mut q, mut p) = (0.0, 1.0);
    loop {
        let (qn, pn) = step(q, p, h);
        if p < 0.0 && force(qn, pn) <= 0.0 {
            let (mut lo, mut hi) = (0.0, h);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                let (qm, pm) = step(q, p, mid);
                if force(qm, pm) <= 0.0 { hi = mid } else { lo = mid }
            }
            return -step(q, p, hi).1;
        }
        (q, p) = (qn, pn);
    }
}

/// The reference's RK4 step (dimensionless; the contact lasts about 3).
const H: f64 = 1e-5;

fn scene(gamma: f64, v: f64) -> String {
    format!(
        "# A free Kuwabara–Kono pair struck at v: its coefficient of restitution.\n\
         [chain]\nkind = \"monodisperse\"\ngrains = 2\nradius_mm = {R}\n\n\
         [left]\nkind = \"free\"\n\n[right]\nkind = \"free\"\n\n\
         [dissipation]\nmodel = \"kuwabara-kono\"\ngamma = {gamma:e}\n\n\
         [impulse]\nvelocity_mm_per_us = {v}\n\n\
         [run]\nintegrator = \"rk45\"\nrtol = 1e-14\n"
    )
}

pub(crate) fn run(ctx: &Ctx) -> Result<Outcome> {
    let mut out = Outcome::default();
    let mut evidence = String::from(
        "| x = A α^{2/5} v^{1/5} | v, mm/µs | γ, kN·µs/mm^{3/2} | ε (hertzchain, RK45 rtol 1e-14) | ε (RK4 reference) | \
         (1 − ε)/x |\n|---|---|---|---|---|---|\n",
    );
    let mut measured = |x: f64, v: f64, reference_h: Option<f64>| -> Result<f64> {
        let g = gamma_for(x, v);
        let path = ctx.scene(&format!("x{x}_v{v}"), &scene(g, v))?;
        let e = num(&ctx.run(&path, &["--restitution"])?, &["restitution"])?;
        let r = reference_h.map(|h| reference(x, h));
        writeln!(
            evidence,
            "| {x} | {v} | {g:.5} | {e:.12} | {} | {:.8} |",
            r.map_or("–".into(), |r| format!("{r:.12}")),
            (1.0 - e) / x
        )?;
        Ok(e)
    };
    let v = 0.01;
    // First and second order: small losses, extrapolated in √x (the next
    // term of the clipped force's ε is of order x^{5/2}).
    let xs = [2.5e-4, 1e-3];
    let es: Vec<f64> = xs.iter().map(|&x| measured(x, v, None)).collect::<Result<_>>()?;
    let c1_exact = c1();
    let q: Vec<f64> = xs
        .iter()
        .zip(&es)
        .map(|(x, e)| (e - 1.0 + c1_exact * x) / (x * x))
        .collect();
    let (s0, s1) = (xs[0].sqrt(), xs[1].sqrt());
    let c2 = q[0] - (q[1] - q[0]) / (s1 - s0) * s0;
    // C1 from the measurement at x = 1e-3 with the second-order term
    // removed (Ramírez et al.'s C2).
    let c1_measured = (1.0 - es[1]) / xs[1] + 0.79826 * xs[1];
    out.claim(
        "first-coefficient",
        format!("C1 = {c1_measured:.6} (closed form {c1_exact:.6})"),
        &[("value", &[c1_measured]), ("closed_form", &[c1_exact])],
    );
    out.claim(
        "second-coefficient",
        format!("C2 = {c2:.5} (from x = 2.5e-4 and 1e-3, extrapolated in √x)"),
        &[("value", &[c2])],
    );
    // The v^{1/5} law: γ fixed, v over two decades.
    let g = gamma_for(1e-3, 0.01);
    let vs = [0.001, 0.01, 0.1];
    let mut lx = Vec::new();
    let mut ly = Vec::new();
    for &vi in &vs {
        let path = ctx.scene(&format!("gamma_fixed_v{vi}"), &scene(g, vi))?;
        let e = num(&ctx.run(&path, &["--restitution"])?, &["restitution"])?;
        lx.push(vi.ln());
        ly.push((1.0 - e).ln());
    }
    let exponent = slope(&lx, &ly);
    out.claim(
        "velocity-exponent",
        format!("1 − ε ∝ v^{exponent:.5} (γ fixed, v = 0.001…0.1 mm/µs)"),
        &[("value", &[exponent])],
    );
    // Strong damping: against the independent reference.
    let strong: &[f64] = if ctx.quick { &[0.3] } else { &[0.1, 0.3, 1.0, 3.0] };
    let mut diffs = Vec::new();
    for &x in strong {
        let e = measured(x, v, Some(H))?;
        diffs.push((e - reference(x, H)).abs());
    }
    let worst = diffs.iter().cloned().fold(0.0, f64::max);
    // The contact force of the strongly damped collisions.
    let mut curves = Vec::new();
    for &x in strong {
        let path = ctx.scene(&format!("x{x}_v{v}"), &scene(gamma_for(x, v), v))?;
        let csv = ctx.p(&format!("force_x{x}.csv"));
        ctx.run(
            &path,
            &[
                "--series",
                &csv,
                "--contacts-out",
                "1",
                "--sample-us",
                "0.02",
                "--until",
                "t-end",
                "--t-end",
                "12",
            ],
        )?;
        curves.push(format!("{csv}:force_kn_c1:x = {x}"));
    }
    let mut args = vec!["plot", "overlay", "--title", "contact force of the Kuwabara–Kono pair"];
    for c in &curves {
        args.extend(["--input", c]);
    }
    let fig = ctx.p("force.png");
    args.extend(["--out", &fig]);
    ctx.hertzchain(&args)?;
    out.figures.push((
        "force.png".into(),
        "The pair's contact force against time at v = 0.01 mm/µs: the stronger the damping, the earlier the \
         force vanishes and the grains part (while they still overlap)"
            .into(),
    ));
    out.claim(
        "strong-damping",
        format!("largest difference from the RK4 reference's ε: {worst:.1e} over x = {strong:?}"),
        &[("value", &[worst])],
    );
    writeln!(
        evidence,
        "\nThe reference's own error: ε at its step {H:e} against twice that, x = 0.3: {:.1e}.",
        (reference(0.3, H) - reference(0.3, 2.0 * H)).abs()
    )?;
    out.evidence = evidence;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gamma_and_the_first_coefficient() {
        assert!((gamma(0.5) - std::f64::consts::PI.sqrt()).abs() < 1e-14);
        assert!((gamma(5.0) - 24.0).abs() < 1e-12);
        // Ramírez et al.'s 1.15344, to its digits.
        assert!((c1() - 1.15344).abs() < 1e-5, "{}", c1());
    }

    #[test]
    fn the_reference_is_elastic_without_loss_and_first_order_at_small_loss() {
        assert!((reference(0.0, 1e-3) - 1.0).abs() < 1e-9);
        let x = 1e-3;
        let e = reference(x, 1e-3);
        assert!(((1.0 - e) / x - c1()).abs() < 2e-3, "{e}");
    }
}
