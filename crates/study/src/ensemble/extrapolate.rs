//! Richardson extrapolation of two velocity Verlet runs: an elastic
//! ensemble's default where it is as accurate as RK45's default and
//! cheaper.
//!
//! Velocity Verlet is symmetric, so on a smooth problem its error has an
//! expansion in even powers of the step: X(h) = X + C h² + O(h⁴). From a
//! run at h and one at 2h, X* = (4 X(h) − X(2h)) / 3 cancels the h² term,
//! and |X(h) − X(2h)| / 3 estimates the error of X(h), a bound on X*'s.
//! A Hertz contact's force is not smooth where it closes (δ^{3/2}), and the
//! peaks are read between samples, so what is left is not O(h⁴); it was
//! measured instead (docs/integrators.md, "Extrapolated Verlet"): on
//! elastic disordered chains, at h = 2 and 4 × the default step, T_N and
//! F_N come out 5–10× closer to `--rtol 1e-12` than RK45 at its default
//! rtol = 1e-9, for 0.75 of one default Verlet run's work. A lossy
//! chain's loss switch and sliding mode leave a first-order part that the
//! extrapolation does not remove (measured: worse than RK45's default), so
//! the scope is elastic Hertz chains.

use super::Realisation;
use crate::batch::{ChainPath, Measure};
use crate::run::stops_when_known;
use crate::{ErrorBasis, RunConfig, RunOutcome};
use hertzchain_contact::Model;
use hertzchain_core::ChainSpec;
use hertzchain_integrate::TimeScales;

/// The fine run's step in default Verlet steps
/// ([`TimeScales::default_dt_us`]); the coarse run takes twice it.
pub const FINE_STEP: f64 = 2.0;

/// The largest relative difference between the two runs' values that the
/// extrapolation accepts: 15× the largest seen on the measured chains
/// (6.7e-6, T_N at N = 100); a realisation whose runs differ by more (two
/// different peaks read, or a step too coarse for it) runs RK45 instead.
pub const AGREE: f64 = 1e-4;

/// Whether an ensemble of `spec` under `cfg`, with the integrator left to
/// the default, runs extrapolated Verlet: a struck elastic Hertz chain
/// (ω = 0, n = 3/2, no load, body force, dashpot, drag, drive or gaps)
/// measured for T_N and F_N alone, to its first peaks, with RK45's default
/// settings as the run's.
pub(crate) fn in_scope(spec: &ChainSpec, cfg: &RunConfig) -> bool {
    let plain = RunConfig {
        t_end_us: cfg.t_end_us,
        until: cfg.until,
        ..RunConfig::default()
    };
    let physics = spec.omega == 0.0
        && spec.contact.exponent == 1.5
        && spec.load.is_none()
        && spec.body_force.is_none()
        && spec.dissipation.is_none()
        && spec.drive.is_none()
        && spec.gaps_mm.is_none();
    if *cfg != plain || !physics {
        return false;
    }
    let Some(model) = spec.build().ok().and_then(|c| Model::new(c).ok()) else {
        return false;
    };
    let measure = Measure {
        maxima: false,
        until: cfg.until,
    };
    crate::batch::takes_lane(&model, measure) && stops_when_known(&model, cfg)
}

/// The fine and coarse steps of `spec`'s realisation, µs (None where the
/// chain does not build: its run reports why).
pub(crate) fn steps(spec: &ChainSpec) -> [Option<f64>; 2] {
    let dt = spec
        .build()
        .ok()
        .and_then(|c| Model::new(c).ok())
        .and_then(|m| TimeScales::new(&m).ok())
        .map(|s| FINE_STEP * s.default_dt_us());
    [dt, dt.map(|d| 2.0 * d)]
}

/// The extrapolation of a fine run (step h) and a coarse one (2h), or why
/// it does not apply.
pub(crate) fn combine(fine: &RunOutcome, coarse: &RunOutcome) -> Result<RunOutcome, String> {
    if fine.stop_reason != coarse.stop_reason {
        return Err(format!(
            "the runs at h and 2h stopped differently ({} and {})",
            fine.stop_reason, coarse.stop_reason
        ));
    }
    if fine.t_n.flag != coarse.t_n.flag || fine.f_n.flag != coarse.f_n.flag {
        return Err("the runs at h and 2h flag their ratios differently".into());
    }
    if fine.t_in_j != coarse.t_in_j {
        return Err("the runs at h and 2h start with different energies".into());
    }
    let mut out = fine.clone();
    let x = |name: &str, f: Option<f64>, c: Option<f64>| -> Result<Option<f64>, String> {
        match (f, c) {
            (None, None) => Ok(None),
            (Some(f), Some(c)) => {
                let d = (f - c).abs();
                let scale = f.abs().max(c.abs());
                if !(d <= AGREE * scale) {
                    return Err(format!(
                        "{name} differs by {:.1e} (relative) between the runs at h and 2h, above {AGREE:.0e}",
                        d / scale
                    ));
                }
                Ok(Some((4.0 * f - c) / 3.0))
            }
            _ => Err(format!("{name} was found in only one of the runs at h and 2h")),
        }
    };
    out.t_n.value = x("T_N", fine.t_n.value, coarse.t_n.value)?;
    out.t_n.time_us = x("T_out's time", fine.t_n.time_us, coarse.t_n.time_us)?;
    out.f_n.value = x("F_N", fine.f_n.value, coarse.f_n.value)?;
    out.f_n.time_us = x("F_out's time", fine.f_n.time_us, coarse.f_n.time_us)?;
    out.t_out_j = x("T_out", fine.t_out_j, coarse.t_out_j)?;
    out.f_in_kn = x("F_in", fine.f_in_kn, coarse.f_in_kn)?;
    out.f_out_kn = x("F_out", fine.f_out_kn, coarse.f_out_kn)?;
    out.f_in_time_us = x("F_in's time", fine.f_in_time_us, coarse.f_in_time_us)?;
    out.f_out_compression_kn = x(
        "F_out's compression maximum",
        fine.f_out_compression_kn,
        coarse.f_out_compression_kn,
    )?;
    out.f_out_compression_time_us = x(
        "its time",
        fine.f_out_compression_time_us,
        coarse.f_out_compression_time_us,
    )?;
    out.f_n_compression = x("F_N's compression ratio", fine.f_n_compression, coarse.f_n_compression)?;
    let err = |f: Option<f64>, c: Option<f64>| f.zip(c).map(|(f, c)| (f - c).abs() / 3.0);
    out.t_n.err = err(fine.t_n.value, coarse.t_n.value);
    out.f_n.err = err(fine.f_n.value, coarse.f_n.value);
    out.error_basis = Some(ErrorBasis::Extrapolation);
    out.steps = fine.steps + coarse.steps;
    Ok(out)
}

/// One realisation from its two runs: extrapolated where both ran and
/// agree, else RK45 at `cfg` (the reference default), saying why.
pub(crate) fn realisation(
    seed: u64,
    spec: &ChainSpec,
    cfg: &RunConfig,
    fine: (crate::Result<RunOutcome>, ChainPath),
    coarse: crate::Result<RunOutcome>,
) -> Realisation {
    let why = match (&fine.0, &coarse) {
        (Ok(f), Ok(c)) => match combine(f, c) {
            Ok(o) => {
                return Realisation {
                    seed,
                    outcome: Some(o),
                    error: None,
                    path: fine.1,
                    fallback: None,
                };
            }
            Err(why) => why,
        },
        (Err(e), _) | (_, Err(e)) => format!("a Verlet run failed: {e}"),
    };
    let mut r = super::filed(seed, crate::run(spec, cfg), ChainPath::Scalar);
    r.fallback = Some(why);
    r
}
