//! A run with an error estimate: the same scene rerun refined, the
//! difference reported as the error of T_N and F_N.

use super::{config::RunConfig, outcome::RunOutcome, single::NoWatch, single::run_observed, stop::ErrorBasis};
use crate::Result;
use hertzchain_core::ChainSpec;
use hertzchain_integrate::{Method, Observer};

/// Runs `spec` and estimates the error of T_N and F_N by a second run
/// ([`ErrorBasis`]): Verlet at half the step, RK45 at a 100× tighter rtol
/// and atol (at a looser one where rtol is already within 10× of its floor
/// 1e-14). The second run writes no series and keeps no energy bookkeeping.
pub fn run_with_error_estimate(spec: &ChainSpec, cfg: &RunConfig) -> Result<RunOutcome> {
    run_with_error_estimate_observed(spec, cfg, &mut NoWatch)
}

/// [`run_with_error_estimate`] with both runs shown to `watch` (see
/// [`run_observed`]); a halted first run is returned without an estimate.
pub fn run_with_error_estimate_observed<X: Observer>(
    spec: &ChainSpec,
    cfg: &RunConfig,
    watch: &mut X,
) -> Result<RunOutcome> {
    let mut out = run_observed(spec, cfg, watch)?;
    if out.stop_reason.halted() {
        return Ok(out);
    }
    let first_order = out.slide_events.is_some_and(|h| h > 0);
    let (other, factor, basis) = match cfg.method {
        Method::Verlet { .. } => (
            Method::Verlet {
                dt_us: Some(0.5 * out.dt_us),
            },
            if first_order { 2.0 } else { 4.0 / 3.0 },
            ErrorBasis::HalfStep,
        ),
        // First order at ω > 0: X(dt) − X = C dt, so the error of X(dt)
        // is 2|X(dt) − X(dt/2)|.
        Method::VerletPlain { .. } => (
            Method::VerletPlain {
                dt_us: Some(0.5 * out.dt_us),
            },
            2.0,
            ErrorBasis::HalfStep,
        ),
        Method::Rk45(s) => {
            let rtol = (s.rtol * 1e-2).max(1e-14);
            let f = s.rtol / rtol;
            if f >= 10.0 {
                let mut fine = s;
                fine.rtol = rtol;
                fine.atol = (s.atol / f).max(1e-16);
                fine.sample_us = None;
                (Method::Rk45(fine), f / (f - 1.0), ErrorBasis::TighterTolerance)
            } else {
                let mut loose = s;
                loose.rtol = (s.rtol * 1e2).min(1e-2);
                loose.atol = (s.atol * 1e2).min(1e-2);
                loose.sample_us = None;
                (Method::Rk45(loose), 1.0, ErrorBasis::LooserBound)
            }
        }
        _ => return Ok(out),
    };
    let second = run_observed(
        spec,
        &RunConfig {
            method: other,
            energy: false,
            series: None,
            ..cfg.clone()
        },
        watch,
    )?;
    // RK45 decides a sliding entry where |dδ/dt| is within its event
    // tolerance, so at a grazing touch of dδ/dt = 0 a run and its 100×
    // tighter rerun can make the same decision that a tighter one still
    // reverses: `cargo xtask diff` (seed 11, case 618: 33 linear-spring
    // grains, 22 sliding entries) found T_N 1e-7 off at rtol 1e-9 while the
    // rerun at 1e-11 agreed to 7e-9. Where a run slid, its estimate is at
    // least 100 rtol |X|.
    // Likewise where a dashpot's force is clipped at 0: RK45 does not
    // locate that kink, and its error there need not fall with the
    // tolerance (diff seed 7, case 7018: F_N 1e-7 off, estimate 8.5e-9).
    let clipped = spec.dissipation.is_some_and(|d| d.gamma > 0.0);
    let floor = match cfg.method {
        Method::Rk45(s) if basis == ErrorBasis::TighterTolerance && (first_order || clipped) => 100.0 * s.rtol,
        _ => 0.0,
    };
    let est = |a: Option<f64>, b: Option<f64>| Some((factor * (a? - b?).abs()).max(floor * a?.abs()));
    out.t_n.err = est(out.t_n.value, second.t_n.value);
    out.f_n.err = est(out.f_n.value, second.f_n.value);
    out.error_basis = Some(basis);
    Ok(out)
}
