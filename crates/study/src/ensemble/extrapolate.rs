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
use hertzchain_integrate::{LaneKernel, TimeScales};
use rayon::prelude::*;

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
/// between walls (ω = 0, n = 3/2, no load, body force, dashpot, drag, drive
/// or gaps)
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
        && spec.gaps_mm.is_none()
        // (A free end's last grain leaves at a plateau of its energy, whose
        // peak the two runs read apart: measured, T_N extrapolated 1.1e-7
        // off against RK45's 7.6e-8 on a 30-grain chain with a free right
        // end.)
        && matches!(spec.left, hertzchain_core::End::Wall { .. })
        && matches!(spec.right, hertzchain_core::End::Wall { .. });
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

/// One chain's outcome by extrapolation: its two runs combined where both
/// ran and agree, else RK45 at the run's settings, `fallback` saying why.
pub(crate) struct Extrapolated {
    /// The outcome (or the error of the run that gave it).
    pub outcome: crate::Result<RunOutcome>,
    /// The fine run's path (lanes or alone), or alone for a fallback.
    pub path: ChainPath,
    /// Why RK45 ran instead of the extrapolation, if it did.
    pub fallback: Option<String>,
}

/// `spec`'s outcome from its two runs: extrapolated where both ran and
/// agree, else RK45 at `cfg` (the reference default), saying why.
fn extrapolated(
    spec: &ChainSpec,
    cfg: &RunConfig,
    fine: (crate::Result<RunOutcome>, ChainPath),
    coarse: crate::Result<RunOutcome>,
) -> Extrapolated {
    let why = match (&fine.0, &coarse) {
        (Ok(f), Ok(c)) => match combine(f, c) {
            Ok(o) => {
                return Extrapolated {
                    outcome: Ok(o),
                    path: fine.1,
                    fallback: None,
                };
            }
            Err(why) => why,
        },
        (Err(e), _) | (_, Err(e)) => format!("a Verlet run failed: {e}"),
    };
    Extrapolated {
        outcome: crate::run(spec, cfg),
        path: ChainPath::Scalar,
        fallback: Some(why),
    }
}

/// The chains `specs` (each [`in_scope`] under `cfg`) by extrapolation, in
/// order: both runs of each in one lane batch on `lanes` (None: one run at
/// a time, the same bits).
pub(crate) fn run_batch(
    specs: &[ChainSpec],
    cfg: &RunConfig,
    lanes: Option<LaneKernel>,
    slides: &crate::batch::SlideTally,
) -> Vec<Extrapolated> {
    let measure = Measure {
        maxima: false,
        until: cfg.until,
    };
    // (Both runs of a chain in one batch, each at its step: the fine runs
    // first, then the coarse ones, which take half the steps, so that the
    // lanes stay full to the batch's end.)
    let runs: Vec<ChainSpec> = [specs, specs].concat();
    let steps: Vec<[Option<f64>; 2]> = specs.iter().map(steps).collect();
    let dts: Vec<Option<f64>> = (0..2).flat_map(|k| steps.iter().map(move |s| s[k])).collect();
    let mut out: Vec<Option<(crate::Result<RunOutcome>, ChainPath)>> = (0..runs.len()).map(|_| None).collect();
    match lanes {
        Some(kernel) => {
            crate::batch::run_verlet_batch_stepped(&runs, &dts, cfg.t_end_us, kernel, measure, slides, |k, r, path| {
                out[k] = Some((r, path))
            })
        }
        None => {
            for (k, o) in out.iter_mut().enumerate() {
                let r = crate::run(&runs[k], &measure.run_config(dts[k], cfg.t_end_us));
                *o = Some((r, ChainPath::Scalar));
            }
        }
    }
    let mut out = out.into_iter().map(|r| r.expect("every chain of a batch is reported"));
    let fine: Vec<_> = out.by_ref().take(specs.len()).collect();
    specs
        .iter()
        .zip(fine.into_iter().zip(out))
        .map(|(s, (fine, coarse))| extrapolated(s, cfg, fine, coarse.0))
        .collect()
}

/// Every realisation of an extrapolated ensemble: realisation `i` is
/// `spec_of(i)`, with seed `seed0 + i`; both runs of each in the lanes on
/// `lanes` (None: one run at a time, the same bits).
pub(super) fn run_all(
    spec_of: &(dyn Fn(u64) -> ChainSpec + Sync),
    seed0: u64,
    size: u32,
    cfg: &RunConfig,
    lanes: Option<LaneKernel>,
) -> Vec<Realisation> {
    let all: Vec<u64> = (0..size as u64).collect();
    let slides = crate::batch::SlideTally::default();
    all.par_chunks(super::BATCH_REALISATIONS)
        .flat_map_iter(|chunk| {
            let specs: Vec<ChainSpec> = chunk.iter().map(|&i| spec_of(i)).collect();
            let done: Vec<Realisation> = chunk
                .iter()
                .zip(run_batch(&specs, cfg, lanes, &slides))
                .map(|(&i, x)| {
                    let mut r = super::filed(seed0.wrapping_add(i), x.outcome, x.path);
                    r.fallback = x.fallback;
                    r
                })
                .collect();
            done.into_iter()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ensemble::{Integration, run_ensemble_default, run_ensemble_on};
    use hertzchain_core::Disorder;
    use hertzchain_integrate::{LaneKernel, Method, Rk45Settings};

    fn disordered(omega: f64) -> ChainSpec {
        crate::ensemble::tests::disordered_from(omega, 11)
    }

    fn realisation(spec: &ChainSpec, k: u64) -> ChainSpec {
        let mut s = spec.clone();
        s.disorder = s.disorder.map(|d| Disorder { seed: d.seed + k, ..d });
        s
    }

    #[test]
    fn an_elastic_ensemble_extrapolates_closer_than_rk45s_default() {
        let spec = disordered(0.0);
        let cfg = RunConfig::default();
        let x = run_ensemble_default(&spec, &cfg, 8, Some(LaneKernel::detect())).unwrap();
        assert_eq!(x.integration, Integration::Extrapolated);
        // The same numbers with every run on its own.
        let alone = run_ensemble_default(&spec, &cfg, 8, None).unwrap();
        let strip = |e: &crate::ensemble::Ensemble| -> Vec<_> {
            e.realisations
                .iter()
                .map(|r| (r.seed, r.outcome.clone(), r.fallback.clone()))
                .collect()
        };
        assert_eq!(strip(&x), strip(&alone));
        let rk45 = run_ensemble_on(&spec, &cfg, 8, None).unwrap();
        assert_eq!(rk45.integration, Integration::AsConfigured);
        let tight = RunConfig {
            method: Method::Rk45(Rk45Settings {
                rtol: 1e-12,
                atol: 1e-12,
                ..Rk45Settings::default()
            }),
            ..RunConfig::default()
        };
        let (mut worst_x, mut worst_rk) = ([0.0f64; 2], [0.0f64; 2]);
        for (k, (r, q)) in x.realisations.iter().zip(&rk45.realisations).enumerate() {
            let s = realisation(&spec, k as u64);
            let o = r.outcome.as_ref().expect("each realisation runs");
            assert_eq!(r.fallback, None);
            assert_eq!(o.error_basis, Some(ErrorBasis::Extrapolation));
            // (4 X(h) − X(2h)) / 3 of the two runs `run` gives.
            let [h, h2] = steps(&s);
            let at = |dt| {
                crate::run(
                    &s,
                    &RunConfig {
                        method: Method::Verlet { dt_us: dt },
                        ..RunConfig::default()
                    },
                )
                .unwrap()
            };
            let (fine, coarse) = (at(h), at(h2));
            let (tf, tc) = (fine.t_n.value.unwrap(), coarse.t_n.value.unwrap());
            assert_eq!(o.t_n.value, Some((4.0 * tf - tc) / 3.0));
            assert_eq!(o.t_n.err, Some((tf - tc).abs() / 3.0));
            assert_eq!(o.steps, fine.steps + coarse.steps);
            let reference = crate::run(&s, &tight).unwrap();
            let q = q.outcome.as_ref().unwrap();
            for (i, pick) in [|o: &RunOutcome| o.t_n.value, |o: &RunOutcome| o.f_n.value]
                .into_iter()
                .enumerate()
            {
                let truth = pick(&reference).unwrap();
                worst_x[i] = worst_x[i].max((pick(o).unwrap() - truth).abs());
                worst_rk[i] = worst_rk[i].max((pick(q).unwrap() - truth).abs());
            }
        }
        // As close to the converged T_N and F_N as RK45's default, or closer.
        assert!(
            worst_x[0] <= worst_rk[0] && worst_x[1] <= worst_rk[1],
            "extrapolated {worst_x:?} against RK45 {worst_rk:?}"
        );
    }

    #[test]
    fn only_an_elastic_hertz_ensemble_left_to_the_default_extrapolates() {
        let cfg = RunConfig::default();
        assert!(in_scope(&disordered(0.0), &cfg));
        assert!(!in_scope(&disordered(0.05), &cfg), "lossy");
        let mut cone = disordered(0.0);
        cone.contact.exponent = 2.0;
        assert!(!in_scope(&cone, &cfg), "n = 2");
        let mut free = disordered(0.0);
        free.right = hertzchain_core::End::Free;
        assert!(!in_scope(&free, &cfg), "a free end");
        let mut loaded = disordered(0.0);
        loaded.load = Some(hertzchain_core::Load::Force { force_kn: 0.01 });
        assert!(!in_scope(&loaded, &cfg), "loaded");
        for other in [
            RunConfig {
                maxima: true,
                ..cfg.clone()
            },
            RunConfig {
                energy: true,
                ..cfg.clone()
            },
            RunConfig {
                until: crate::Until::TEnd,
                ..cfg.clone()
            },
            RunConfig {
                method: Method::Rk45(Rk45Settings {
                    rtol: 1e-10,
                    ..Rk45Settings::default()
                }),
                ..cfg.clone()
            },
        ] {
            assert!(!in_scope(&disordered(0.0), &other), "{other:?}");
        }
        let lossy = run_ensemble_default(&disordered(0.05), &cfg, 2, None).unwrap();
        assert_eq!(lossy.integration, Integration::AsConfigured);
        assert!(
            lossy
                .realisations
                .iter()
                .all(|r| r.outcome.as_ref().unwrap().integrator.name() == "rk45")
        );
    }

    #[test]
    fn runs_that_disagree_fall_back_to_rk45_saying_why() {
        let spec = realisation(&disordered(0.0), 0);
        let [h, h2] = steps(&spec);
        let at = |dt| {
            crate::run(
                &spec,
                &RunConfig {
                    method: Method::Verlet { dt_us: dt },
                    ..RunConfig::default()
                },
            )
        };
        let (fine, coarse) = (at(h).unwrap(), at(h2).unwrap());
        assert!(combine(&fine, &coarse).is_ok());
        let mut off = coarse.clone();
        off.f_n.value = off.f_n.value.map(|x| x * (1.0 + 3.0 * AGREE));
        let why = combine(&fine, &off).unwrap_err();
        assert!(why.contains("F_N differs"), "{why}");
        let mut lost = coarse.clone();
        lost.f_in_time_us = None;
        assert!(combine(&fine, &lost).unwrap_err().contains("only one of the runs"));
        let cfg = RunConfig::default();
        let r = extrapolated(&spec, &cfg, (Ok(fine.clone()), ChainPath::Lanes), Ok(off));
        assert_eq!(r.path, ChainPath::Scalar);
        assert_eq!(r.outcome.unwrap(), crate::run(&spec, &cfg).unwrap());
        assert!(r.fallback.unwrap().contains("F_N differs"));
        let failed = extrapolated(&spec, &cfg, (Ok(fine), ChainPath::Lanes), at(Some(-1.0)));
        assert!(failed.fallback.unwrap().starts_with("a Verlet run failed"));
        assert!(failed.outcome.is_ok());
    }
}
