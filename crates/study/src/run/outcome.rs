//! What a run reports: `RunOutcome` (the ratios, their peaks and flags, the
//! integrator's counts, energies, series) and the energy report.

use super::{stop::ErrorBasis, stop::Stop};
use crate::PeakFlag;
use hertzchain_integrate::Method;
use serde::{Deserialize, Serialize};

/// Energies at the start and end of a run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EnergyReport {
    /// Total energy at t = 0, J.
    pub energy_initial_j: f64,
    /// Kinetic plus stored energy at the end, J.
    pub energy_final_j: f64,
    /// Energy given up to restitutive loss, J (E₀ − E_final).
    pub dissipated_j: f64,
    /// Largest |E(t) − E₀| over the run, J (the integrator's error at ω = 0).
    pub energy_max_deviation_j: f64,
    /// The energy by mechanism ([`crate::observe::EnergyProbe`]).
    #[serde(flatten)]
    pub ledger: crate::observe::Ledger,
}

/// The result of one run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunOutcome {
    /// T_N = T_out / T_in.
    pub t_n: Option<f64>,
    /// F_N = F_out / F_in.
    pub f_n: Option<f64>,
    /// Input kinetic energy, J.
    pub t_in_j: f64,
    /// First peak of the last grain's kinetic energy, J.
    pub t_out_j: Option<f64>,
    /// Time of that peak, µs.
    pub t_out_time_us: Option<f64>,
    /// First peak of the contact force between grains 1 and 2, kN.
    pub f_in_kn: Option<f64>,
    /// First peak of the contact force between grains N−1 and N, kN.
    pub f_out_kn: Option<f64>,
    /// Time of F_in, µs.
    pub f_in_time_us: Option<f64>,
    /// Time of F_out, µs.
    pub f_out_time_us: Option<f64>,
    /// The loading force at the first compression maximum of grains N−1
    /// and N, kN (where the contact is held in the sliding mode and later
    /// compresses further, a later maximum than F_out's).
    #[serde(default)]
    pub f_out_compression_kn: Option<f64>,
    /// Time of that maximum, µs.
    #[serde(default)]
    pub f_out_compression_time_us: Option<f64>,
    /// F_out / F_in from the compression maxima of both contacts.
    #[serde(default)]
    pub f_n_compression: Option<f64>,
    /// A caveat on `t_n` (near the noise floor, unconfirmed at t_end).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t_n_flag: Option<PeakFlag>,
    /// A caveat on `f_n` (near the noise floor, unconfirmed, N = 2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub f_n_flag: Option<PeakFlag>,
    /// Step, µs (for RK45: the last step size).
    pub dt_us: f64,
    /// Steps taken.
    pub steps: u64,
    /// The integrator and its settings (in JSON its name alone,
    /// [`Method::name`]).
    #[serde(with = "crate::method_name")]
    pub integrator: Method,
    /// Time of the last state, µs.
    pub stopped_at_us: f64,
    /// Events located (RK45 only: contacts opening/closing, loading ↔
    /// unloading switches, sliding entries and exits).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub events: Option<u64>,
    /// Rejected steps (RK45 only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rejected_steps: Option<u64>,
    /// Sliding-mode entries: located by RK45, or contacts held by the
    /// Verlet step's sliding solve (where Verlet converges about first
    /// order; absent for the plain-switch Verlet).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slide_events: Option<u64>,
    /// Steps at which Verlet's held-contact solve did not converge within
    /// its cap (the forces were clamped into the branch interval); absent
    /// when none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub held_unsolved: Option<u64>,
    /// Estimated absolute error of `t_n` (with `--estimate-error`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t_n_err: Option<f64>,
    /// Estimated absolute error of `f_n` (with `--estimate-error`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub f_n_err: Option<f64>,
    /// How `t_n_err` and `f_n_err` were estimated.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error_basis: Option<ErrorBasis>,
    /// Why the run ended.
    pub stop_reason: Stop,
    /// Number of grains.
    pub grains: usize,
    /// Energy bookkeeping, when requested.
    #[serde(flatten, default, skip_serializing_if = "Option::is_none")]
    pub energy: Option<EnergyReport>,
    /// The steady transmission of a sine wall drive
    /// ([`crate::observe::TransmissionProbe`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub transmission: Option<crate::observe::Transmission>,
    /// The largest forces and energy over the run, when asked for
    /// ([`RunConfig::maxima`]).
    #[serde(flatten, default, skip_serializing_if = "Option::is_none")]
    pub maxima: Option<crate::observe::Maxima>,
    /// The time series kept in memory (a [`SeriesSpec`] without a path);
    /// not part of the serialised outcome.
    #[serde(skip)]
    pub series: Option<crate::observe::SeriesTable>,
}
