//! Precompressed chains: the same N = 100 chain of 5 mm SiC grains with a
//! static force F0 on every contact (`[load]`), grain 1 struck at v0, the
//! leading wave measured between grains 40 and 80. The predictions:
//! Nesterenko's long-wave speed as a function of f_r = F_m/F0 (Daraio et
//! al. 2006, Eq. 1), its weak-pulse limit (the linearized chain, whose
//! struck-grain solution is Bessel functions: `hertzchain_tests::
//! closed_form`), and the speed-up at a fixed dynamic force.

use std::fmt::Write as _;

use anyhow::Result;
use hertzchain_tests::closed_form::linear_chain_wave;

use super::{Ctx, Outcome, list, num};

const RHO: f64 = 3.2;
const D: f64 = 0.003266;
const R: f64 = 5.0;
/// The static force on every contact, kN.
const F0: f64 = 0.1;

fn scene(f0: Option<f64>, v: f64) -> String {
    let load = f0.map_or(String::new(), |f| format!("[load]\nforce_kn = {f}\n\n"));
    format!(
        "# The leading wave of an impulse into a precompressed chain.\n\
         [chain]\nkind = \"monodisperse\"\ngrains = 100\nradius_mm = {R}\n\n{load}\
         [impulse]\nvelocity_mm_per_us = {v:e}\n"
    )
}

/// Grain mass (mg), contact k (kN/mm^{3/2}), static overlap (mm), linear
/// stiffness K2 = (3/2) k δ0^{1/2} (kN/mm) and c0 = a √(K2/m) (mm/µs)
/// with a the spacing of the centres at rest.
struct Static {
    m: f64,
    delta0: f64,
    k2: f64,
    c0: f64,
}

fn statics(f0: f64) -> Static {
    let m = RHO * 4.0 / 3.0 * std::f64::consts::PI * R.powi(3);
    let k = (R / 2.0).sqrt() / D;
    let delta0 = (f0 / k).powf(2.0 / 3.0);
    let k2 = 1.5 * k * delta0.sqrt();
    Static {
        m,
        delta0,
        k2,
        c0: (2.0 * R - delta0) * (k2 / m).sqrt(),
    }
}

/// Daraio et al.'s Eq. (1): V = c0 (f^{2/3} − 1)^{−1} {(4/15)(3 + 2 f^{5/3} − 5 f^{2/3})}^{1/2}.
fn formula(c0: f64, f: f64) -> f64 {
    let (f23, f53) = (f.powf(2.0 / 3.0), f.powf(5.0 / 3.0));
    c0 / (f23 - 1.0) * ((4.0 / 15.0) * (3.0 + 2.0 * f53 - 5.0 * f23)).sqrt()
}

pub(crate) fn run(ctx: &Ctx) -> Result<Outcome> {
    let mut out = Outcome::default();
    let st = statics(F0);
    let wave = |name: &str, f0: Option<f64>, v: f64| -> Result<(f64, f64)> {
        let path = ctx.scene(name, &scene(f0, v))?;
        let w = &ctx.run(&path, &["--wave", "40,80"])?["wave"];
        Ok((num(w, &["speed_mm_per_us"])?, num(w, &["peak_force_kn"])?))
    };
    // The uncompressed chain once: by its scale invariance V0(F) = V_ref
    // (F/F_ref)^{1/6} at any force.
    let (v_ref, f_ref) = wave("uncompressed_v0.01", None, 0.01)?;
    let velocities: &[f64] = if ctx.quick {
        &[0.0002, 0.003, 0.03]
    } else {
        &[0.0002, 0.0005, 0.001, 0.003, 0.01, 0.03, 0.1]
    };
    let mut evidence = format!(
        "F0 = {F0} kN on every contact: static overlap {:.4e} mm, K2 = {:.3} kN/mm, c0 = {:.5} mm/µs. \
         Uncompressed reference: V = {v_ref:.5} mm/µs at F_m = {f_ref:.5} kN.\n\n\
         | v0, mm/µs | F_m, kN | f_r = F_m/F0 | V, mm/µs | Eq. (1), mm/µs | V / Eq. (1) | F0 / F_d | speed-up at F_d | Eq. (1)'s speed-up |\n\
         |---|---|---|---|---|---|---|---|---|\n",
        st.delta0, st.k2, st.c0
    );
    let mut ratios = Vec::new();
    let mut frs = Vec::new();
    let mut speedups = Vec::new();
    let mut speedup_ratios = Vec::new();
    for &v in velocities {
        let (c, fm) = wave(&format!("f0_{F0}_v{v}"), Some(F0), v)?;
        let fr = fm / F0;
        let vf = formula(st.c0, fr);
        // At the same dynamic force F_d = F_m − F0 without precompression:
        // measured (by scaling) and by the formula's f → ∞ limit,
        // V = c0 √(8/15) (F_d/F0)^{1/6}.
        let fd = fm - F0;
        let v0_measured = v_ref * (fd / f_ref).powf(1.0 / 6.0);
        let speedup = c / v0_measured;
        let speedup_formula = vf / (st.c0 * (8.0_f64 / 15.0).sqrt() * (fd / F0).powf(1.0 / 6.0));
        writeln!(
            evidence,
            "| {v} | {fm:.5} | {fr:.4} | {c:.5} | {vf:.5} | {:.4} | {:.3} | {speedup:.4} | {speedup_formula:.4} |",
            c / vf,
            F0 / fd
        )?;
        ratios.push(c / vf);
        frs.push(fr);
        speedups.push(speedup);
        speedup_ratios.push(speedup / speedup_formula);
    }
    out.claim(
        "speed-law",
        format!(
            "V / Eq. (1) = {} at f_r = {}",
            list(&ratios, 4, false),
            list(&frs, 3, false),
        ),
        &[("value", &ratios)],
    );
    let best = speedups.iter().cloned().fold(0.0, f64::max);
    out.claim(
        "speed-up",
        format!(
            "speed-up at the same dynamic force: up to {best:.3}; over Eq. (1)'s: {}",
            list(&speedup_ratios, 4, false)
        ),
        &[("largest", &[best]), ("against_formula", &speedup_ratios)],
    );
    // The weak pulse: f_r − 1 of order 5e-4, against the linearized chain.
    let (c, fm) = wave("f0_weak", Some(F0), 1e-6)?;
    let omega = 2.0 * (st.k2 / st.m).sqrt();
    let (bessel, ..) = linear_chain_wave(40, 80, omega, 2.0 * R - st.delta0);
    let r = c / bessel;
    out.claim(
        "weak-limit",
        format!(
            "V = {c:.6} mm/µs at f_r = {:.6}; the linearized chain's {bessel:.6} (c0 = {:.6}): ratio {r:.6}",
            fm / F0,
            st.c0
        ),
        &[("value", &[r])],
    );
    writeln!(
        evidence,
        "\nThe weak pulse (v0 = 1e-6 mm/µs, f_r = {:.6}): V = {c:.6} mm/µs; the linearized chain's Bessel \
         solution gives {bessel:.6} mm/µs between grains 40 and 80 ({:.4} c0: a finite pulse's peak runs behind \
         the long waves' c0).",
        fm / F0,
        bessel / st.c0
    )?;
    // The figure: a moderately nonlinear wave over the static load.
    let path = ctx.scene("f0_series", &scene(Some(F0), 0.001))?;
    let csv = ctx.p("series_f0_v0.001.csv");
    ctx.series_all(
        &path,
        &csv,
        &[
            "--sensors",
            "all",
            "--every",
            "20",
            "--until",
            "t-end",
            "--t-end",
            "700",
        ],
    )?;
    ctx.spacetime(&mut out, &csv, "spacetime_sensor.png", "sensor", &format!("Sensor force (the mean of a grain's two contact forces) against grain and time: v0 = 0.001 mm/µs into F0 = {F0} kN, reflected at the far wall"))?;
    out.evidence = evidence;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_formula_tends_to_c0_for_weak_waves_and_to_the_sixth_root_law_for_strong_ones() {
        let c0 = 1.7;
        // (Nearer f = 1 the bracket cancels to rounding.)
        assert!((formula(c0, 1.001) / c0 - 1.0).abs() < 1e-3);
        let f: f64 = 1e8;
        let strong = c0 * (8.0_f64 / 15.0).sqrt() * f.powf(1.0 / 6.0);
        assert!((formula(c0, f) / strong - 1.0).abs() < 1e-3);
    }
}
