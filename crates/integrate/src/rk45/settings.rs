//! What the reference integrator is told (tolerances, samples) and what it
//! reports it did (steps and events by kind).

/// Settings of the adaptive Dormand–Prince 5(4) reference integrator.
///
/// Serialised (a sweep's method) as its tolerances: the samples are a
/// run's, not a sweep's, and are left out.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Rk45Settings {
    /// Relative tolerance; finite, 1e-14 ≤ rtol ≤ 1e-2. Default
    /// [`Rk45Settings::DEFAULT_RTOL`].
    pub rtol: f64,
    /// Absolute tolerance, relative to the scene's scales (the struck
    /// contact's binary δ_max for displacements, the fastest initial speed
    /// for velocities); finite and > 0. Default: equal to `rtol`.
    pub atol: f64,
    /// Uniform samples for observers, µs: every multiple of this inside a
    /// step is handed to the observer as a dense-output state with
    /// [`StepView::sample`] set (a time series of the reference
    /// trajectory). Finite and > 0; default none.
    #[serde(skip)]
    pub sample_us: Option<f64>,
}

impl Rk45Settings {
    /// The default tolerance: the cheapest that met 1e-6 on T_N and F_N in
    /// the work–precision diagram (rtol 1e-8) with a decade of margin; over
    /// the paper's 2178-chain grid it keeps T_N within 6.3e-8 of rtol 1e-12.
    pub const DEFAULT_RTOL: f64 = 1e-9;

    /// rtol with atol = rtol.
    pub fn with_rtol(rtol: f64) -> Self {
        Rk45Settings {
            rtol,
            atol: rtol,
            sample_us: None,
        }
    }

    /// rtol and atol.
    pub fn new(rtol: f64, atol: f64) -> Self {
        Rk45Settings {
            rtol,
            atol,
            sample_us: None,
        }
    }
}

impl Default for Rk45Settings {
    /// rtol = atol = [`Rk45Settings::DEFAULT_RTOL`], no samples.
    fn default() -> Self {
        Self::with_rtol(Self::DEFAULT_RTOL)
    }
}

/// Counts of what the reference integrator did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Rk45Counts {
    /// Accepted steps (event-truncated steps included).
    pub accepted: u64,
    /// Rejected steps.
    pub rejected: u64,
    /// Right-hand-side evaluations.
    pub rhs_evaluations: u64,
    /// Contacts opening or closing (δ = 0).
    pub open_close_events: u64,
    /// Loading → unloading switches (maximum compression).
    pub unload_events: u64,
    /// Unloading → loading switches (reloading).
    pub reload_events: u64,
    /// Entries into the sliding mode.
    pub slide_events: u64,
    /// Exits from the sliding mode.
    pub slide_exit_events: u64,
    /// Branch changes made at a step's end because a contact's branch had
    /// become inconsistent there without a located crossing (two contacts
    /// switching at the same instant, or a sliding force pushed out of
    /// [(1 − ω)F, F] by a neighbour's switch).
    pub settled: u64,
    /// Steps redone at a quarter of their length because a branch was
    /// inconsistent at their end without a located crossing: a switch and
    /// its reversal both inside one step (a contact that unloads for a few
    /// ns and then slides), which the event probes did not resolve.
    pub retried: u64,
}

impl Rk45Counts {
    /// All located events.
    pub fn events(&self) -> u64 {
        self.open_close_events + self.unload_events + self.reload_events + self.slide_events + self.slide_exit_events
    }
}
