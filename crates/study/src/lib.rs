//! Studies of hertzchain: a scene plus the observables wanted becomes a run.
//!
//! The observables of Doney & Sen (2005) are the transmitted kinetic-energy
//! and force ratios:
//!
//! - T_N = T_out / T_in: T_out is the first local maximum in time of the last
//!   grain's kinetic energy, T_in the initial kinetic energy (the struck
//!   grain's).
//! - F_N = F_out / F_in: F_out is the first peak of the contact force between
//!   grains N−1 and N, F_in the first peak of the contact force between
//!   grains 1 and 2. At ω > 0 a contact's force drops by (1 − ω) at maximum
//!   compression, so its first peak is the loading-branch value at the first
//!   maximum of the overlap (the supremum).
//!
//! Peaks are located between steps by cubic Hermite interpolation
//! ([`peak`]); maxima below the noise floor ([`NOISE_AMPLITUDE`]: 1e-6 of
//! the impact speed in velocity, and the matching overlap and force) are the
//! precursor ahead of the pulse, and values within [`NEAR_NOISE_FACTOR`] of
//! it are flagged ([`PeakFlag`]). A run stops as soon as every requested
//! observable is known unless told to run to its end time; time series and
//! energy bookkeeping cost nothing unless asked for.
//!
//! ```
//! use hertzchain_core::ChainSpec;
//! use hertzchain_study::{RunConfig, SeriesSpec, run};
//!
//! // The paper's chain (N = 20, q = 0.1, ω = 0.05) at the defaults.
//! let spec = ChainSpec::doney_sen_tapered(20, 0.1, 0.05);
//! let out = run(&spec, &RunConfig::default())?;
//! assert!((out.t_n.value.expect("a first peak") - 0.0402).abs() < 1e-3);
//! // A time series kept in memory (no file): every 50th Verlet step of grain 20.
//! let cfg = RunConfig {
//!     method: hertzchain_integrate::Method::Verlet { dt_us: None },
//!     t_end_us: 60.0,
//!     series: Some(SeriesSpec { path: None, every: 50, grains: vec![20], contacts: vec![], sensors: vec![], sample_us: None, times: vec![] }),
//!     ..RunConfig::default()
//! };
//! let table = run(&spec, &cfg)?.series.expect("kept in memory");
//! let ke = table.column("ke_j_g20").expect("a column of grain 20");
//! // The sampled maximum lies at or below the located peak T_out.
//! assert!(ke.iter().cloned().fold(0.0, f64::max) <= out.t_out_j.unwrap() * (1.0 + 1e-6));
//! # Ok::<(), hertzchain_study::Error>(())
//! ```
//!
//! # Defaults, once
//!
//! | what | default | where it is set |
//! |---|---|---|
//! | integrator | RK45, rtol = atol = 1e-9 ([`hertzchain_integrate::Rk45Settings::DEFAULT_RTOL`]) | [`RunConfig::default`], [`scene::RunDef::to_config`] (scene files, CLI) |
//! | … with a time series or a step | velocity Verlet, dt = shortest binary contact time / 1000 | [`scene::RunDef::to_config`] |
//! | end time | 1000 µs (the paper's 1 ms), stopping at the first peaks | [`RunConfig::default`] |
//! | loss ω | 0 in scene files, in [`hertzchain_core::ChainSpec`] and in sweeps; 0.05 only in the paper-chain shortcut of `hertzchain run` (its flags describe the paper's N = 20, q = 0.1, ω = 0.05 chain) | `[chain]`/`omega`, `sweep --omega` |
//! | material, walls | SiC grains (ρ = 3.2 mg/mm³, D = 0.003266 mm²/kN), walls of the grain material | [`hertzchain_core::ChainSpec`] |
//! | contact law | Hertz, F = (√R_eff / D) δ^{3/2} | `[contact]` |
//! | impulse | 0.01 mm/µs (10 m/s) on grain 1 | `[impulse]` |
//!
//! This crate knows no command-line syntax.

pub mod batch;
pub mod bench;
pub mod ensemble;
mod error;
mod method_name;
mod observe;
pub mod peak;
mod run;
pub mod scene;
pub mod sweep;

pub use error::Error;
pub use observe::{
    ContactSample, EnergyProbe, Ledger, MaxProbe, Maxima, NEAR_NOISE_FACTOR, NOISE_AMPLITUDE, NOISE_FRACTION, PeakFlag,
    RatioProbe, SeriesRecorder, SeriesSidecar, SeriesTable, Transmission, TransmissionProbe,
};
pub use run::{
    EnergyReport, ErrorBasis, NoWatch, Ratio, RunConfig, RunOutcome, SeriesSpec, Stop, Until, default_sample_us,
    estimate_cost, noise_amplitude, rk45_promise, run, run_checked_observed, run_observed, run_with_error_estimate,
    run_with_error_estimate_observed, stops_at_first_peaks,
};

/// Result type of this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;
