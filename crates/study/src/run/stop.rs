//! Why a run ended (`Stop`) and what an error estimate is measured against
//! (`ErrorBasis`).

use hertzchain_integrate::StopReason;
use serde::{Deserialize, Serialize};

/// Why a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum Stop {
    /// Every requested observable was known.
    FirstPeaks,
    /// The end time was reached.
    TEnd,
    /// The step budget ran out ([`RunConfig::max_steps`]).
    MaxSteps,
    /// The run was interrupted (Ctrl-C).
    Interrupted,
}

impl Stop {
    /// Whether the run was cut short (a budget or an interrupt) rather
    /// than ending by its own rule.
    pub fn halted(self) -> bool {
        matches!(self, Stop::MaxSteps | Stop::Interrupted)
    }
}

impl From<StopReason> for Stop {
    fn from(r: StopReason) -> Self {
        match r {
            StopReason::ObserverDone => Stop::FirstPeaks,
            StopReason::MaxSteps => Stop::MaxSteps,
            StopReason::Interrupted => Stop::Interrupted,
            _ => Stop::TEnd,
        }
    }
}

impl std::fmt::Display for Stop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Stop::FirstPeaks => "first-peaks",
            Stop::TEnd => "t-end",
            Stop::MaxSteps => "max-steps",
            Stop::Interrupted => "interrupted",
        })
    }
}

/// How an error estimate was made ([`run_with_error_estimate`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum ErrorBasis {
    /// A Verlet rerun at half the step: (4/3)|X(dt) − X(dt/2)| (second
    /// order), 2|X(dt) − X(dt/2)| where the run is first order (the
    /// plain-switch scheme, or contacts held in the sliding mode).
    HalfStep,
    /// An RK45 rerun at a tighter tolerance (100×, or what is left above
    /// rtol = 1e-14): f/(f − 1) |X(tol) − X(tol/f)| for a refinement f; at
    /// least 100 rtol |X| where contacts slid (a sliding entry at a grazing
    /// touch can flip at a tolerance below the rerun's) or a dashpot acts
    /// (its clip at 0 is not located).
    TighterTolerance,
    /// rtol is at its floor (f < 10 left): |X(rtol) − X(100 rtol)|, an upper
    /// bound rather than an estimate.
    LooserBound,
    /// Richardson extrapolation of two Verlet runs at h and 2h (an elastic
    /// ensemble's default, [`crate::ensemble`]): the values
    /// (4 X(h) − X(2h)) / 3, the error |X(h) − X(2h)| / 3, the fine run's
    /// estimated error and a bound on the extrapolated value's.
    Extrapolation,
}
