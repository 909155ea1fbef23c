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
//! ([`peak`]); maxima below 1e-9 of the input scale (T_in for energies, the
//! struck pair's binary peak force for forces) are noise ahead of the pulse.
//! A run stops as soon as every requested observable is known unless told to
//! run to its end time; time series and energy bookkeeping cost nothing
//! unless asked for.
//!
//! This crate knows no command-line syntax.

pub mod batch;
pub mod bench;
pub mod ensemble;
mod error;
mod observe;
pub mod peak;
mod run;
pub mod scene;
pub mod sweep;

pub use error::Error;
pub use observe::{
    ContactSample, EnergyProbe, NEAR_NOISE_FACTOR, NOISE_AMPLITUDE, NOISE_FRACTION, PeakFlag, RatioProbe,
    SeriesRecorder,
};
pub use run::{
    EnergyReport, ErrorBasis, Integrator, NoWatch, RunConfig, RunOutcome, SeriesSpec, Stop, Until, estimate_cost,
    noise_amplitude, run, run_observed, run_with_error_estimate, run_with_error_estimate_observed,
};

/// Result type of this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;
