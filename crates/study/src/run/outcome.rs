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

/// A transmitted ratio (T_N or F_N) with what qualifies it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Ratio {
    /// The ratio; `None` where the output peak (or the input) was not seen.
    pub value: Option<f64>,
    /// Time of the output peak it is measured at, µs.
    pub time_us: Option<f64>,
    /// A caveat (near the noise floor, unconfirmed at t_end, N = 2).
    pub flag: Option<PeakFlag>,
    /// Estimated absolute error (with `estimate_error`).
    pub err: Option<f64>,
}

/// The result of one run.
#[derive(Clone, Debug, PartialEq)]
pub struct RunOutcome {
    /// T_N = T_out / T_in, at the time of T_out.
    pub t_n: Ratio,
    /// F_N = F_out / F_in, at the time of F_out.
    pub f_n: Ratio,
    /// Input kinetic energy, J.
    pub t_in_j: f64,
    /// First peak of the last grain's kinetic energy, J.
    pub t_out_j: Option<f64>,
    /// First peak of the contact force between grains 1 and 2, kN.
    pub f_in_kn: Option<f64>,
    /// First peak of the contact force between grains N−1 and N, kN.
    pub f_out_kn: Option<f64>,
    /// Time of F_in, µs.
    pub f_in_time_us: Option<f64>,
    /// The loading force at the first compression maximum of grains N−1
    /// and N, kN (where the contact is held in the sliding mode and later
    /// compresses further, a later maximum than F_out's).
    pub f_out_compression_kn: Option<f64>,
    /// Time of that maximum, µs.
    pub f_out_compression_time_us: Option<f64>,
    /// F_out / F_in from the compression maxima of both contacts.
    pub f_n_compression: Option<f64>,
    /// Step, µs (for RK45: the last step size).
    pub dt_us: f64,
    /// Steps taken.
    pub steps: u64,
    /// The integrator and its settings (in JSON its name alone,
    /// [`Method::name`]).
    pub integrator: Method,
    /// Time of the last state, µs.
    pub stopped_at_us: f64,
    /// Events located (RK45 only: contacts opening/closing, loading ↔
    /// unloading switches, sliding entries and exits).
    pub events: Option<u64>,
    /// Rejected steps (RK45 only).
    pub rejected_steps: Option<u64>,
    /// Sliding-mode entries: located by RK45, or contacts held by the
    /// Verlet step's sliding solve (where Verlet converges about first
    /// order; absent for the plain-switch Verlet).
    pub slide_events: Option<u64>,
    /// Steps at which Verlet's held-contact solve did not converge within
    /// its cap (the forces were clamped into the branch interval); absent
    /// when none.
    pub held_unsolved: Option<u64>,
    /// How the ratios' `err` were estimated.
    pub error_basis: Option<ErrorBasis>,
    /// The RK45 tolerance the ratios come from where an error estimate
    /// above the promise tightened it ([`crate::run_with_error_estimate`]);
    /// absent otherwise (the run's own).
    pub rtol_used: Option<f64>,
    /// Why the run ended.
    pub stop_reason: Stop,
    /// Number of grains.
    pub grains: usize,
    /// Energy bookkeeping, when requested.
    pub energy: Option<EnergyReport>,
    /// The steady transmission of a sine wall drive
    /// ([`crate::observe::TransmissionProbe`]).
    pub transmission: Option<crate::observe::Transmission>,
    /// The largest forces and energy over the run, when asked for
    /// ([`RunConfig::maxima`]).
    pub maxima: Option<crate::observe::Maxima>,
    /// The leading pulse between two grains, when asked for
    /// ([`RunConfig::wave`]).
    pub wave: Option<crate::observe::Wave>,
    /// The coefficient of restitution of a two-body scene, when asked for
    /// ([`RunConfig::restitution`]).
    pub restitution: Option<f64>,
    /// The time series kept in memory (a [`SeriesSpec`] without a path);
    /// not part of the serialised outcome.
    pub series: Option<crate::observe::SeriesTable>,
}

impl Serialize for RunOutcome {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        Wire::from(self).serialize(s)
    }
}

impl<'de> Deserialize<'de> for RunOutcome {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        Wire::deserialize(d).map(RunOutcome::from)
    }
}

impl From<&RunOutcome> for Wire {
    fn from(o: &RunOutcome) -> Wire {
        Wire {
            t_n: o.t_n.value,
            f_n: o.f_n.value,
            t_in_j: o.t_in_j,
            t_out_j: o.t_out_j,
            t_out_time_us: o.t_n.time_us,
            f_in_kn: o.f_in_kn,
            f_out_kn: o.f_out_kn,
            f_in_time_us: o.f_in_time_us,
            f_out_time_us: o.f_n.time_us,
            f_out_compression_kn: o.f_out_compression_kn,
            f_out_compression_time_us: o.f_out_compression_time_us,
            f_n_compression: o.f_n_compression,
            t_n_flag: o.t_n.flag,
            f_n_flag: o.f_n.flag,
            dt_us: o.dt_us,
            steps: o.steps,
            integrator: o.integrator,
            stopped_at_us: o.stopped_at_us,
            events: o.events,
            rejected_steps: o.rejected_steps,
            slide_events: o.slide_events,
            held_unsolved: o.held_unsolved,
            t_n_err: o.t_n.err,
            f_n_err: o.f_n.err,
            error_basis: o.error_basis,
            rtol_used: o.rtol_used,
            stop_reason: o.stop_reason,
            grains: o.grains,
            energy: o.energy,
            transmission: o.transmission,
            maxima: o.maxima,
            wave: o.wave,
            restitution: o.restitution,
        }
    }
}

impl From<Wire> for RunOutcome {
    fn from(w: Wire) -> RunOutcome {
        RunOutcome {
            t_n: Ratio {
                value: w.t_n,
                time_us: w.t_out_time_us,
                flag: w.t_n_flag,
                err: w.t_n_err,
            },
            f_n: Ratio {
                value: w.f_n,
                time_us: w.f_out_time_us,
                flag: w.f_n_flag,
                err: w.f_n_err,
            },
            t_in_j: w.t_in_j,
            t_out_j: w.t_out_j,
            f_in_kn: w.f_in_kn,
            f_out_kn: w.f_out_kn,
            f_in_time_us: w.f_in_time_us,
            f_out_compression_kn: w.f_out_compression_kn,
            f_out_compression_time_us: w.f_out_compression_time_us,
            f_n_compression: w.f_n_compression,
            dt_us: w.dt_us,
            steps: w.steps,
            integrator: w.integrator,
            stopped_at_us: w.stopped_at_us,
            events: w.events,
            rejected_steps: w.rejected_steps,
            slide_events: w.slide_events,
            held_unsolved: w.held_unsolved,
            error_basis: w.error_basis,
            rtol_used: w.rtol_used,
            stop_reason: w.stop_reason,
            grains: w.grains,
            energy: w.energy,
            transmission: w.transmission,
            maxima: w.maxima,
            wave: w.wave,
            restitution: w.restitution,
            series: None,
        }
    }
}

/// A run's outcome as it is written (JSON, checkpoints): the ratios'
/// parts as flat keys, the shape `run --format json` has always had.
#[derive(Serialize, Deserialize)]
struct Wire {
    /// T_N = T_out / T_in.
    t_n: Option<f64>,
    /// F_N = F_out / F_in.
    f_n: Option<f64>,
    /// Input kinetic energy, J.
    t_in_j: f64,
    /// First peak of the last grain's kinetic energy, J.
    t_out_j: Option<f64>,
    /// Time of that peak, µs.
    t_out_time_us: Option<f64>,
    /// First peak of the contact force between grains 1 and 2, kN.
    f_in_kn: Option<f64>,
    /// First peak of the contact force between grains N−1 and N, kN.
    f_out_kn: Option<f64>,
    /// Time of F_in, µs.
    f_in_time_us: Option<f64>,
    /// Time of F_out, µs.
    f_out_time_us: Option<f64>,
    /// The loading force at the first compression maximum of grains N−1
    /// and N, kN (where the contact is held in the sliding mode and later
    /// compresses further, a later maximum than F_out's).
    #[serde(default)]
    f_out_compression_kn: Option<f64>,
    /// Time of that maximum, µs.
    #[serde(default)]
    f_out_compression_time_us: Option<f64>,
    /// F_out / F_in from the compression maxima of both contacts.
    #[serde(default)]
    f_n_compression: Option<f64>,
    /// A caveat on `t_n` (near the noise floor, unconfirmed at t_end).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    t_n_flag: Option<PeakFlag>,
    /// A caveat on `f_n` (near the noise floor, unconfirmed, N = 2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    f_n_flag: Option<PeakFlag>,
    /// Step, µs (for RK45: the last step size).
    dt_us: f64,
    /// Steps taken.
    steps: u64,
    /// The integrator and its settings (in JSON its name alone,
    /// [`Method::name`]).
    #[serde(with = "crate::method_name")]
    integrator: Method,
    /// Time of the last state, µs.
    stopped_at_us: f64,
    /// Events located (RK45 only: contacts opening/closing, loading ↔
    /// unloading switches, sliding entries and exits).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    events: Option<u64>,
    /// Rejected steps (RK45 only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    rejected_steps: Option<u64>,
    /// Sliding-mode entries: located by RK45, or contacts held by the
    /// Verlet step's sliding solve (where Verlet converges about first
    /// order; absent for the plain-switch Verlet).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    slide_events: Option<u64>,
    /// Steps at which Verlet's held-contact solve did not converge within
    /// its cap (the forces were clamped into the branch interval); absent
    /// when none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    held_unsolved: Option<u64>,
    /// Estimated absolute error of `t_n` (with `--estimate-error`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    t_n_err: Option<f64>,
    /// Estimated absolute error of `f_n` (with `--estimate-error`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    f_n_err: Option<f64>,
    /// How `t_n_err` and `f_n_err` were estimated.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    error_basis: Option<ErrorBasis>,
    /// The tightened RK45 tolerance the ratios come from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    rtol_used: Option<f64>,
    /// Why the run ended.
    stop_reason: Stop,
    /// Number of grains.
    grains: usize,
    /// Energy bookkeeping, when requested.
    #[serde(flatten, default, skip_serializing_if = "Option::is_none")]
    energy: Option<EnergyReport>,
    /// The steady transmission of a sine wall drive
    /// ([`crate::observe::TransmissionProbe`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    transmission: Option<crate::observe::Transmission>,
    /// The largest forces and energy over the run, when asked for
    /// ([`RunConfig::maxima`]).
    #[serde(flatten, default, skip_serializing_if = "Option::is_none")]
    maxima: Option<crate::observe::Maxima>,
    /// The leading pulse between two grains, when asked for.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    wave: Option<crate::observe::Wave>,
    /// The coefficient of restitution of a two-body scene, when asked for.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    restitution: Option<f64>,
}
