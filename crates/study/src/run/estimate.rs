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
            let (fine, f) = tighter(s);
            if f >= 10.0 {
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
    // The tighter run's own scatter: the same tolerance 0.1 % apart (another
    // step sequence, the same accuracy). Where a scene moves with the step
    // sequence itself, a run and its tighter rerun can agree by chance far
    // closer than either is to the truth (`cargo xtask diff --seed 2027
    // --case 3243`, a loaded chain: the rerun at 1e-11 within 9e-16 of the
    // default, both 5e-13 from rtol 1e-12, the rerun at 1.001e-11 3.9e-13
    // away); the scatter is added to the estimate.
    let scatter = match (basis, other) {
        (ErrorBasis::TighterTolerance, Method::Rk45(fine)) => {
            let mut alt = fine;
            alt.rtol *= 1.001;
            alt.atol *= 1.001;
            Some(run_observed(
                spec,
                &RunConfig {
                    method: Method::Rk45(alt),
                    energy: false,
                    series: None,
                    ..cfg.clone()
                },
                watch,
            )?)
        }
        _ => None,
    };
    let spread = |b: Option<f64>, pick: fn(&RunOutcome) -> Option<f64>| match (b, scatter.as_ref().and_then(pick)) {
        (Some(b), Some(c)) => (b - c).abs(),
        _ => 0.0,
    };
    let est = estimator(spec, cfg.method, basis, factor, first_order);
    out.t_n.err = est(out.t_n.value, second.t_n.value).map(|e| e + spread(second.t_n.value, |o| o.t_n.value));
    out.f_n.err = est(out.f_n.value, second.f_n.value).map(|e| e + spread(second.f_n.value, |o| o.f_n.value));
    out.error_basis = Some(basis);
    if let (Method::Rk45(base), Method::Rk45(fine), ErrorBasis::TighterTolerance) = (cfg.method, other, basis)
        && beyond_promise(&out, base.rtol)
    {
        tighten(spec, cfg, watch, &mut out, base.rtol, fine, second, first_order)?;
    }
    Ok(out)
}

/// A single run as the front ends make it by default: an RK45 run with its
/// error estimate ([`run_with_error_estimate_observed`]: a ratio beyond
/// what the tolerance promises comes from a tighter rerun or is flagged
/// unconverged, never handed back unchecked), any other run plain. Where
/// the estimate's rerun fails and the run alone does not, the run's own
/// outcome comes back with a warning saying its ratios are unchecked.
///
/// # Errors
///
/// What [`run_observed`] returns for the run itself.
pub fn run_checked_observed<X: Observer>(
    spec: &ChainSpec,
    cfg: &RunConfig,
    watch: &mut X,
) -> Result<(RunOutcome, Option<String>)> {
    if !matches!(cfg.method, Method::Rk45(_)) {
        return Ok((run_observed(spec, cfg, watch)?, None));
    }
    match run_with_error_estimate_observed(spec, cfg, watch) {
        Ok(out) => Ok((out, None)),
        Err(e) => {
            let out = run_observed(spec, cfg, watch)?;
            let warning = format!(
                "the error of this run could not be estimated (the rerun at a 100× tighter tolerance failed: {e}); \
                 its ratios are unchecked"
            );
            Ok((out, Some(warning)))
        }
    }
}

/// `s` 100× tighter (rtol at least its floor 1e-14, atol by the same
/// factor, no samples), and the factor f it came to.
fn tighter(s: hertzchain_integrate::Rk45Settings) -> (hertzchain_integrate::Rk45Settings, f64) {
    let rtol = (s.rtol * 1e-2).max(1e-14);
    let f = s.rtol / rtol;
    let mut fine = s;
    fine.rtol = rtol;
    fine.atol = (s.atol / f).max(1e-16);
    fine.sample_us = None;
    (fine, f)
}

/// What an RK45 run at rtol promises for T_N and F_N, relative: 2e-5 at
/// the default 1e-9 (what `cargo xtask diff` holds the default to),
/// proportional to rtol.
pub fn rk45_promise(rtol: f64) -> f64 {
    2e4 * rtol
}

/// Whether a ratio's error estimate exceeds the promise of `rtol`
/// (values near the noise floor, or 1 by construction, aside).
fn beyond_promise(out: &RunOutcome, rtol: f64) -> bool {
    [&out.t_n, &out.f_n].iter().any(|r| ratio_beyond(r, rtol))
}

fn ratio_beyond(r: &super::outcome::Ratio, rtol: f64) -> bool {
    use crate::PeakFlag::{NearNoise, SameContact};
    match (r.value, r.err) {
        (Some(x), Some(e)) => !matches!(r.flag, Some(NearNoise | SameContact)) && e > rk45_promise(rtol) * x.abs(),
        _ => false,
    }
}

/// The error estimate of a value from the refined run's: `factor` times
/// their distance, at least 100 rtol |X| where contacts slid or a dashpot
/// is clipped (see below).
fn estimator(
    spec: &ChainSpec,
    method: Method,
    basis: ErrorBasis,
    factor: f64,
    first_order: bool,
) -> impl Fn(Option<f64>, Option<f64>) -> Option<f64> {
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
    let floor = match method {
        Method::Rk45(s) if basis == ErrorBasis::TighterTolerance && (first_order || clipped) => 100.0 * s.rtol,
        _ => 0.0,
    };
    move |a: Option<f64>, b: Option<f64>| Some((factor * (a? - b?).abs()).max(floor * a?.abs()))
}

/// An RK45 run whose error estimate exceeds the promise of its tolerance
/// `rtol`: its ratios are replaced by those of the 100× tighter run
/// (`fine`, `second`), estimated in turn by one 100× tighter still, until
/// the estimate meets the promise of `rtol` or the tolerance reaches its
/// floor (1e-14); `rtol_used` says which tolerance the ratios come from,
/// and a ratio still beyond the promise there is flagged
/// [`crate::PeakFlag::Unconverged`]. The rest of the outcome (energy,
/// series, counts) is the first run's.
#[allow(clippy::too_many_arguments)]
fn tighten<X: Observer>(
    spec: &ChainSpec,
    cfg: &RunConfig,
    watch: &mut X,
    out: &mut RunOutcome,
    rtol: f64,
    mut fine: hertzchain_integrate::Rk45Settings,
    mut ratios: RunOutcome,
    first_order: bool,
) -> Result<()> {
    loop {
        let (next, f) = tighter(fine);
        let next_rtol = next.rtol;
        let refined = run_observed(
            spec,
            &RunConfig {
                method: Method::Rk45(next),
                energy: false,
                series: None,
                ..cfg.clone()
            },
            watch,
        )?;
        let first_order = first_order || ratios.slide_events.is_some_and(|h| h > 0);
        let est = estimator(
            spec,
            Method::Rk45(fine),
            ErrorBasis::TighterTolerance,
            f / (f - 1.0),
            first_order,
        );
        let t_err = est(ratios.t_n.value, refined.t_n.value);
        let f_err = est(ratios.f_n.value, refined.f_n.value);
        take_ratios(out, &ratios);
        out.t_n.err = t_err;
        out.f_n.err = f_err;
        out.rtol_used = Some(fine.rtol);
        let floor = next_rtol <= 1e-14 || f < 10.0;
        if !beyond_promise(out, rtol) {
            return Ok(());
        }
        if floor {
            for r in [&mut out.t_n, &mut out.f_n] {
                if ratio_beyond(r, rtol) {
                    r.flag = Some(crate::PeakFlag::Unconverged);
                }
            }
            return Ok(());
        }
        fine = next;
        ratios = refined;
    }
}

/// The ratios' part of `from` into `out`: T_N, F_N and what they are made of.
fn take_ratios(out: &mut RunOutcome, from: &RunOutcome) {
    out.t_n = from.t_n;
    out.f_n = from.f_n;
    out.t_in_j = from.t_in_j;
    out.t_out_j = from.t_out_j;
    out.f_in_kn = from.f_in_kn;
    out.f_out_kn = from.f_out_kn;
    out.f_in_time_us = from.f_in_time_us;
    out.f_out_compression_kn = from.f_out_compression_kn;
    out.f_out_compression_time_us = from.f_out_compression_time_us;
    out.f_n_compression = from.f_n_compression;
}
