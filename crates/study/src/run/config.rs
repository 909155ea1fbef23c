//! What a run is asked to do: `RunConfig` (integrator, end time, stop rule,
//! observables, series, budget) and its parts.

use hertzchain_core::units;
use hertzchain_integrate::{Method, Rk45Settings};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// When a run stops.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Until {
    /// At the first peaks when only ratios are requested; at `t_end` when a
    /// time series is requested.
    #[default]
    Auto,
    /// As soon as T_out, F_in and F_out are known.
    FirstPeaks,
    /// At `t_end`.
    TEnd,
}

/// A time series to record ([`crate::SeriesRecorder`]).
#[derive(Clone, Debug, PartialEq)]
pub struct SeriesSpec {
    /// CSV file to write; `None` keeps the series in memory
    /// ([`RunOutcome::series`]).
    pub path: Option<PathBuf>,
    /// Write every K-th step of a fixed-step integrator (K ≥ 1).
    pub every: u64,
    /// Grains to record, numbered from 1.
    pub grains: Vec<usize>,
    /// Contacts to record, 0…N (0 the left end, N the right end).
    pub contacts: Vec<usize>,
    /// Sensor grains, numbered from 1: the column `sensor_kn_gI`, the mean
    /// of grain I's two contact forces (a gauge inside a bead).
    pub sensors: Vec<usize>,
    /// RK45 runs: sample the dense output every this many µs (an adaptive
    /// integrator has no fixed steps); default [`crate::default_sample_us`]
    /// (`every` × the default Verlet step).
    pub sample_us: Option<f64>,
    /// RK45 runs: rows at exactly these times, µs (increasing), from the
    /// dense output, instead of uniform samples (what a fit to a measured
    /// trace compares with its data; a time ≤ 0 gives the initial state's
    /// row). Empty: uniform samples.
    pub times: Vec<f64>,
}

/// How to run a scene and what to measure.
#[derive(Clone, Debug, PartialEq)]
pub struct RunConfig {
    /// The integrator; default the RK45 reference at rtol = atol =
    /// [`Rk45Settings::DEFAULT_RTOL`] (1e-9), as for scene files and the
    /// CLI ([`crate::scene::RunDef::to_config`]).
    pub method: Method,
    /// End time, µs; default 1000 µs (the paper's 1 ms).
    pub t_end_us: f64,
    /// When to stop.
    pub until: Until,
    /// Measure T_N and F_N.
    pub ratios: bool,
    /// Keep energy bookkeeping.
    pub energy: bool,
    /// Write a time series.
    pub series: Option<SeriesSpec>,
    /// Stop cleanly after this many steps (stop reason `max-steps`),
    /// reporting what was measured; none by default.
    pub max_steps: Option<u64>,
    /// Also take the largest forces and energy over the whole run
    /// ([`RunOutcome::maxima`], [`crate::observe::MaxProbe`]).
    pub maxima: bool,
    /// Also measure the leading pulse between grains A and B, numbered
    /// from 1 ([`RunOutcome::wave`], [`crate::observe::WaveProbe`]); the run
    /// goes on until it has passed B.
    pub wave: Option<(usize, usize)>,
    /// Also measure the coefficient of restitution of a two-body scene
    /// ([`RunOutcome::restitution`], [`crate::observe::RestitutionProbe`]);
    /// the run goes on until the bodies separate.
    pub restitution: bool,
}

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig {
            method: Method::Rk45(Rk45Settings::default()),
            t_end_us: units::PAPER_T_END_US,
            until: Until::Auto,
            ratios: true,
            energy: false,
            series: None,
            max_steps: None,
            maxima: false,
            wave: None,
            restitution: false,
        }
    }
}
