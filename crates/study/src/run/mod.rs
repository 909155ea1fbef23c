//! One run: a `ChainSpec` and a `RunConfig` become a `RunOutcome` (T_N,
//! F_N, peak times, energies, series), with the probes the run needs.

mod config;
mod estimate;
mod outcome;
mod single;
mod stop;

pub use config::{RunConfig, SeriesSpec, Until};
pub use estimate::{rk45_promise, run_checked_observed, run_with_error_estimate, run_with_error_estimate_observed};
pub use outcome::{EnergyReport, Ratio, RunOutcome};
pub use single::{NoWatch, default_sample_us, estimate_cost, noise_amplitude, run, run_observed, stops_at_first_peaks};
pub(crate) use single::{certainly_out_of_range, out_of_range, starts_at_rest, stops_when_known};
pub use stop::{ErrorBasis, Stop};
