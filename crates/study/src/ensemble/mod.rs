//! Ensembles of disordered chains: M realisations of a scene's seeded
//! disorder (seeds S, S + 1, …), run in parallel, with per-realisation
//! rows and the statistics of T_N and F_N.

use hertzchain_core::ChainSpec;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

pub(crate) mod extrapolate;

pub use extrapolate::{AGREE, FINE_STEP};

use crate::batch::{ChainPath, Measure};
use crate::{Error, Result, RunConfig, RunOutcome, run};
use hertzchain_contact::Model;
use hertzchain_integrate::{LaneKernel, Method};

/// The Verlet step of an ensemble that the lane batches can run exactly as
/// [`run`] would (`Some((dt, measure))`, `dt` None for each chain's
/// default): Verlet, T_N and F_N and perhaps the maxima, to the first peaks
/// or to t_end, no step budget, and a chain the lanes step. Disorder changes
/// radii or masses only, so the spec's own chain decides for every
/// realisation.
fn batched_method(spec: &ChainSpec, cfg: &RunConfig) -> Option<(Option<f64>, Measure)> {
    let Method::Verlet { dt_us } = cfg.method else {
        return None;
    };
    let plain = RunConfig {
        method: cfg.method,
        t_end_us: cfg.t_end_us,
        until: cfg.until,
        maxima: cfg.maxima,
        ..RunConfig::default()
    };
    if *cfg != plain {
        return None;
    }
    let model = Model::new(spec.build().ok()?).ok()?;
    // (A batch stops each chain where `run` would: at its first peaks, or
    // at t_end at rest under a load or a drive, or driven by a sine.)
    let measure = Measure {
        maxima: cfg.maxima,
        until: cfg.until,
    };
    // (The realisations of one scene share what decides it.)
    crate::batch::takes_lane(&model, measure).then_some((dt_us, measure))
}

/// Mean, spread and quantiles of one ratio over an ensemble.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    /// Realisations the statistics are over (those that gave the ratio).
    pub count: usize,
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (n − 1; 0 for one realisation).
    pub sd: f64,
    /// Standard error of the mean, sd / √count.
    pub se: f64,
    /// 5 % quantile (linear interpolation between order statistics).
    pub q05: f64,
    /// Median.
    pub q50: f64,
    /// 95 % quantile.
    pub q95: f64,
}

impl Stats {
    /// The statistics of `values` (None if empty).
    pub fn of(values: &[f64]) -> Option<Stats> {
        if values.is_empty() {
            return None;
        }
        let n = values.len();
        let mean = values.iter().sum::<f64>() / n as f64;
        let var = if n > 1 {
            values.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1) as f64
        } else {
            0.0
        };
        let mut sorted = values.to_vec();
        sorted.sort_by(f64::total_cmp);
        let q = |p: f64| {
            let x = p * (n - 1) as f64;
            let (i, f) = (x.floor() as usize, x - x.floor());
            if i + 1 < n {
                sorted[i] + f * (sorted[i + 1] - sorted[i])
            } else {
                sorted[n - 1]
            }
        };
        let sd = var.sqrt();
        Some(Stats {
            count: n,
            mean,
            sd,
            se: sd / (n as f64).sqrt(),
            q05: q(0.05),
            q50: q(0.5),
            q95: q(0.95),
        })
    }
}

/// One realisation of an ensemble.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Realisation {
    /// Its disorder seed.
    pub seed: u64,
    /// Its outcome, or the error that stopped it.
    #[serde(flatten)]
    pub outcome: Option<RunOutcome>,
    /// The error, if it failed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// How it ran: in a SIMD lane beside other realisations, or on its own.
    #[serde(default)]
    pub path: ChainPath,
    /// Why an extrapolated ensemble's realisation ran RK45 instead
    /// ([`Integration::Extrapolated`]: its two Verlet runs disagreed or
    /// failed); absent otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fallback: Option<String>,
}

/// How an ensemble's realisations were integrated.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Integration {
    /// By the run's integrator, as configured.
    #[default]
    AsConfigured,
    /// Richardson-extrapolated velocity Verlet: each realisation run at
    /// h = [`FINE_STEP`] × its default Verlet step and at 2h, in the SIMD
    /// lanes, its values (4 X(h) − X(2h)) / 3; a realisation whose two runs
    /// differ by more than [`AGREE`] (relative) runs RK45 at the default
    /// settings instead ([`Realisation::fallback`]). The default for an
    /// elastic Hertz chain's ensemble when no integrator is chosen
    /// ([`run_ensemble_default`]).
    Extrapolated,
}

/// An ensemble's result.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Ensemble {
    /// Realisations asked for.
    pub size: u32,
    /// Realisations that failed.
    pub failed: usize,
    /// Statistics of T_N over the realisations that found it.
    pub t_n: Option<Stats>,
    /// Statistics of F_N.
    pub f_n: Option<Stats>,
    /// How the realisations were integrated.
    #[serde(default)]
    pub integration: Integration,
    /// Every realisation, in seed order.
    pub realisations: Vec<Realisation>,
}

/// A realisation from its run's result.
fn filed(seed: u64, r: Result<RunOutcome>, path: ChainPath) -> Realisation {
    match r {
        Ok(o) => Realisation {
            seed,
            outcome: Some(o),
            error: None,
            path,
            fallback: None,
        },
        Err(e) => Realisation {
            seed,
            outcome: None,
            error: Some(e.to_string()),
            path,
            fallback: None,
        },
    }
}

/// Realisations per lane-batched task: enough to keep the lanes full, few
/// enough to balance the threads.
const BATCH_REALISATIONS: usize = 4 * hertzchain_integrate::LANES;

/// Runs `size` realisations of `spec`'s disorder (seeds S, S + 1, …, with
/// S the spec's seed) in parallel; results are in seed order whatever the
/// thread count.
///
/// A Verlet ensemble that measures T_N and F_N alone, to the first peaks,
/// of a chain the SIMD lanes step (a force exponent of 1, 3/2, 2, 5/2 or 3,
/// with any dashpot, drag, drive, load or body force, loaded only where
/// lossless) runs its realisations in lane batches ([`crate::batch`]) on
/// the widest kernel the CPU has: the same results bit for bit (a
/// realisation that meets a contact that may slide is rerun on its own),
/// each realisation saying which path it took. Everything else runs one
/// realisation per task.
pub fn run_ensemble(spec: &ChainSpec, cfg: &RunConfig, size: u32) -> Result<Ensemble> {
    run_ensemble_on(spec, cfg, size, Some(LaneKernel::detect()))
}

/// [`run_ensemble`] with the lane kernel chosen (`None`: every realisation
/// on its own, as a reference for the batched path).
pub fn run_ensemble_on(spec: &ChainSpec, cfg: &RunConfig, size: u32, lanes: Option<LaneKernel>) -> Result<Ensemble> {
    run_ensemble_as(spec, cfg, size, lanes, Integration::AsConfigured)
}

/// [`run_ensemble_on`] where the integrator was left to the default (`cfg`
/// holds RK45's default settings, not chosen): an elastic Hertz chain's
/// ensemble that measures T_N and F_N to the first peaks runs
/// Richardson-extrapolated Verlet ([`Integration::Extrapolated`]: T_N and
/// F_N closer to the converged values than RK45's default, for less work;
/// docs/integrators.md); anything else runs as configured.
pub fn run_ensemble_default(
    spec: &ChainSpec,
    cfg: &RunConfig,
    size: u32,
    lanes: Option<LaneKernel>,
) -> Result<Ensemble> {
    let how = match extrapolate::in_scope(spec, cfg) {
        true => Integration::Extrapolated,
        false => Integration::AsConfigured,
    };
    run_ensemble_as(spec, cfg, size, lanes, how)
}

fn run_ensemble_as(
    spec: &ChainSpec,
    cfg: &RunConfig,
    size: u32,
    lanes: Option<LaneKernel>,
    how: Integration,
) -> Result<Ensemble> {
    let Some(d) = spec.disorder else {
        return Err(Error::InvalidSetting {
            name: "ensemble".into(),
            value: size.to_string(),
            allowed: "an ensemble needs a [disorder] to draw its realisations from".into(),
        });
    };
    let realisation = |i: u64| {
        let mut s = spec.clone();
        s.disorder = Some(hertzchain_core::Disorder {
            seed: d.seed.wrapping_add(i),
            ..d
        });
        s
    };
    let realisations: Vec<Realisation> = match (lanes, batched_method(spec, cfg)) {
        _ if how == Integration::Extrapolated => extrapolate::run_all(&realisation, d.seed, size, cfg, lanes),
        (Some(kernel), Some((dt_us, measure))) => {
            let all: Vec<u64> = (0..size as u64).collect();
            let slides = crate::batch::SlideTally::default();
            all.par_chunks(BATCH_REALISATIONS)
                .flat_map_iter(|chunk| {
                    let specs: Vec<ChainSpec> = chunk.iter().map(|&i| realisation(i)).collect();
                    let mut out: Vec<Option<Realisation>> = vec![None; chunk.len()];
                    crate::batch::run_verlet_batch_measuring(
                        &specs,
                        dt_us,
                        cfg.t_end_us,
                        kernel,
                        measure,
                        &slides,
                        |k, r, path| {
                            out[k] = Some(filed(d.seed.wrapping_add(chunk[k]), r, path));
                        },
                    );
                    out.into_iter().map(|r| r.expect("every chain of a batch is reported"))
                })
                .collect()
        }
        _ => (0..size as u64)
            .into_par_iter()
            .map(|i| filed(d.seed.wrapping_add(i), run(&realisation(i), cfg), ChainPath::Scalar))
            .collect(),
    };
    let pick = |f: fn(&RunOutcome) -> Option<f64>| -> Vec<f64> {
        realisations
            .iter()
            .filter_map(|r| r.outcome.as_ref().and_then(f))
            .collect()
    };
    Ok(Ensemble {
        size,
        failed: realisations.iter().filter(|r| r.outcome.is_none()).count(),
        t_n: Stats::of(&pick(|o| o.t_n.value)),
        f_n: Stats::of(&pick(|o| o.f_n.value)),
        integration: how,
        realisations,
    })
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use hertzchain_core::{Disorder, Distribution, Shape};

    /// 24 grains of 2 mm with 5 % uniform radius disorder, seed 7.
    pub(super) fn disordered(omega: f64) -> ChainSpec {
        disordered_from(omega, 7)
    }

    /// [`disordered`] from seed `seed`.
    pub(super) fn disordered_from(omega: f64, seed: u64) -> ChainSpec {
        ChainSpec {
            shape: Shape::Monodisperse {
                grains: 24,
                radius_mm: 2.0,
            },
            omega,
            disorder: Some(Disorder {
                relative: 0.05,
                on_mass: false,
                distribution: Distribution::Uniform,
                seed,
            }),
            ..ChainSpec::doney_sen_tapered(24, 0.0, 0.0)
        }
    }

    #[test]
    fn a_verlet_ensemble_in_lanes_equals_one_run_realisation_by_realisation() {
        let cfg = RunConfig {
            method: Method::Verlet { dt_us: None },
            ..RunConfig::default()
        };
        // (With and without loss, a precompression.)
        for (omega, load) in [
            (0.0, None),
            (0.1, None),
            (0.0, Some(hertzchain_core::Load::Force { force_kn: 0.02 })),
        ] {
            let mut spec = disordered(omega);
            spec.load = load;
            let lanes = run_ensemble_on(&spec, &cfg, 40, Some(LaneKernel::detect())).unwrap();
            let alone = run_ensemble_on(&spec, &cfg, 40, None).unwrap();
            assert_eq!(lanes.realisations.len(), 40);
            for (a, b) in lanes.realisations.iter().zip(&alone.realisations) {
                assert_eq!((a.seed, &a.outcome, &a.error), (b.seed, &b.outcome, &b.error));
                assert_eq!(b.path, ChainPath::Scalar);
            }
            assert_eq!((lanes.t_n, lanes.f_n), (alone.t_n, alone.f_n));
            let in_lanes = lanes.realisations.iter().filter(|r| r.path == ChainPath::Lanes).count();
            assert!(in_lanes > 0, "ω = {omega}, {load:?}: no realisation ran in a lane");
        }
        // The maxima over a run to t_end run in the lanes too.
        let maxima = RunConfig {
            maxima: true,
            until: crate::Until::TEnd,
            t_end_us: 60.0,
            ..cfg.clone()
        };
        let spec = disordered(0.0);
        let lanes = run_ensemble_on(&spec, &maxima, 16, Some(LaneKernel::detect())).unwrap();
        let alone = run_ensemble_on(&spec, &maxima, 16, None).unwrap();
        for (a, b) in lanes.realisations.iter().zip(&alone.realisations) {
            assert_eq!((&a.outcome, &a.error), (&b.outcome, &b.error));
            assert!(a.outcome.as_ref().is_some_and(|o| o.maxima.is_some()));
        }
        assert!(lanes.realisations.iter().any(|r| r.path == ChainPath::Lanes));
        // RK45, a run that measures more, or a law whose force needs `powf`
        // runs one realisation per task; a cone's (n = 2) runs in the lanes.
        let mut cone = disordered(0.0);
        cone.contact.exponent = 2.0;
        let c = run_ensemble(&cone, &cfg, 3).unwrap();
        assert!(c.realisations.iter().all(|r| r.path == ChainPath::Lanes));
        cone.contact.exponent = 2.2;
        let c = run_ensemble(&cone, &cfg, 3).unwrap();
        assert!(c.realisations.iter().all(|r| r.path == ChainPath::Scalar));
        let spec = disordered(0.0);
        let rk45 = run_ensemble(&spec, &RunConfig::default(), 3).unwrap();
        assert!(rk45.realisations.iter().all(|r| r.path == ChainPath::Scalar));
        let energy = RunConfig {
            energy: true,
            ..cfg.clone()
        };
        let e = run_ensemble(&spec, &energy, 3).unwrap();
        assert!(e.realisations.iter().all(|r| r.path == ChainPath::Scalar));
    }
}
