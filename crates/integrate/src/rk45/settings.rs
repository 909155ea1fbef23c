//! What the reference integrator is told (tolerances, samples) and what it
//! reports it did (steps and events by kind).

use crate::{Error, Result};

/// Settings of the adaptive Dormand–Prince 5(4) reference integrator.
///
/// Serialised (a sweep's method) as its tolerances: the samples are a
/// run's, not a sweep's, and are left out.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Rk45Settings {
    /// Relative tolerance; finite, [`Rk45Settings::RTOL_MIN`] ≤ rtol ≤
    /// [`Rk45Settings::RTOL_MAX`] (1e-14 … 1e-2). Default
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
    /// The tightest rtol accepted: below it the error estimate is rounding.
    pub const RTOL_MIN: f64 = 1e-14;
    /// The loosest rtol accepted.
    pub const RTOL_MAX: f64 = 1e-2;

    /// rtol with atol = rtol.
    pub fn with_rtol(rtol: f64) -> Self {
        Rk45Settings {
            rtol,
            atol: rtol,
            sample_us: None,
        }
    }

    /// rtol and atol, validated ([`Rk45Settings::validate`]).
    pub fn new(rtol: f64, atol: f64) -> Result<Self> {
        let settings = Rk45Settings {
            rtol,
            atol,
            sample_us: None,
        };
        settings.validate()?;
        Ok(settings)
    }

    /// Checks each setting against its documented range (the fields are
    /// public, so [`crate::Rk45::new`] checks again what it is given):
    /// [`Error::InvalidTolerance`] naming the setting, its value and what
    /// is allowed.
    pub fn validate(&self) -> Result<()> {
        if !(self.rtol.is_finite() && (Self::RTOL_MIN..=Self::RTOL_MAX).contains(&self.rtol)) {
            return Err(Error::InvalidTolerance {
                name: "rtol",
                value: self.rtol,
                allowed: "1e-14 ≤ rtol ≤ 1e-2",
            });
        }
        if !(self.atol.is_finite() && self.atol > 0.0) {
            return Err(Error::InvalidTolerance {
                name: "atol",
                value: self.atol,
                allowed: "atol > 0 (relative to the scene's displacement and velocity scales)",
            });
        }
        if let Some(dt) = self.sample_us
            && !(dt.is_finite() && dt > 0.0)
        {
            return Err(Error::InvalidTolerance {
                name: "sample interval (µs)",
                value: dt,
                allowed: "a finite interval > 0 µs",
            });
        }
        Ok(())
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn construction_refuses_each_setting_outside_its_range() {
        assert!(Rk45Settings::new(1e-9, 1e-9).is_ok());
        assert!(Rk45Settings::new(Rk45Settings::RTOL_MIN, 1e-3).is_ok());
        assert!(Rk45Settings::new(Rk45Settings::RTOL_MAX, 1e-3).is_ok());
        for (rtol, atol, name) in [
            (1e-15, 1e-9, "rtol"),
            (0.1, 1e-9, "rtol"),
            (f64::NAN, 1e-9, "rtol"),
            (1e-9, 0.0, "atol"),
            (1e-9, -1e-9, "atol"),
            (1e-9, f64::INFINITY, "atol"),
        ] {
            let err = Rk45Settings::new(rtol, atol).unwrap_err();
            let text = err.to_string();
            assert!(text.starts_with(&format!("{name} = ")), "{text}");
            assert!(text.contains("is not allowed"), "{text}");
        }
        let sampled = Rk45Settings {
            sample_us: Some(0.0),
            ..Rk45Settings::default()
        };
        assert!(
            sampled
                .validate()
                .unwrap_err()
                .to_string()
                .starts_with("sample interval")
        );
    }
}
