//! Ensembles of disordered chains: M realisations of a scene's seeded
//! disorder (seeds S, S + 1, …), run in parallel, with per-realisation
//! rows and the statistics of T_N and F_N.

use hertzchain_core::ChainSpec;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::{Error, Result, RunConfig, RunOutcome, run};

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
    /// Every realisation, in seed order.
    pub realisations: Vec<Realisation>,
}

/// Runs `size` realisations of `spec`'s disorder (seeds S, S + 1, …, with
/// S the spec's seed) in parallel; results are in seed order whatever the
/// thread count.
pub fn run_ensemble(spec: &ChainSpec, cfg: &RunConfig, size: u32) -> Result<Ensemble> {
    let Some(d) = spec.disorder else {
        return Err(Error::InvalidSetting {
            name: "ensemble".into(),
            value: size.to_string(),
            allowed: "an ensemble needs a [disorder] to draw its realisations from".into(),
        });
    };
    let realisations: Vec<Realisation> = (0..size as u64)
        .into_par_iter()
        .map(|i| {
            let mut s = spec.clone();
            let seed = d.seed.wrapping_add(i);
            s.disorder = Some(hertzchain_core::Disorder { seed, ..d });
            match run(&s, cfg) {
                Ok(o) => Realisation {
                    seed,
                    outcome: Some(o),
                    error: None,
                },
                Err(e) => Realisation {
                    seed,
                    outcome: None,
                    error: Some(e.to_string()),
                },
            }
        })
        .collect();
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
        realisations,
    })
}
