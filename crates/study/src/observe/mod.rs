//! Observables as observers: the ratio probe (T_N, F_N and their peaks), the
//! energy ledger, time series (with sensor grains), the transmission of a
//! sine drive, maxima, the leading wave between two grains, a pair's
//! restitution, and the guard of the contact law's range under a drive.

mod corners;
mod energy;
mod force_peak;
mod maxima;
mod quadrature;
mod range;
mod ratio;
mod restitution;
mod series;
mod transmission;
mod wave;

pub use energy::{EnergyProbe, Ledger};
pub use force_peak::ContactSample;
pub use maxima::{MaxProbe, Maxima};
pub use range::{Breach, RangeGuard, certain_breach, describe_drive};
pub use ratio::RatioProbe;
pub use restitution::RestitutionProbe;
pub use series::{SeriesRecorder, SeriesSidecar, SeriesTable};
pub use transmission::{Transmission, TransmissionProbe};
pub use wave::{Wave, WaveProbe};

use serde::{Deserialize, Serialize};

/// Force maxima below this fraction of the input scale (the struck pair's
/// binary peak force) are noise, not peaks.
pub const NOISE_FRACTION: f64 = 1e-9;

/// The same floor in amplitude units, NOISE_FRACTION^{2/3}: a speed below
/// 1e-6 of the fastest initial speed, or an overlap below 1e-6 of the
/// struck pair's δ_max (scaled by its stiffness), has not been reached by
/// the pulse. For the last grain's kinetic energy this is
/// 1e-12 (m_N/m_1) T_in of a struck chain: ahead of the pulse the precursor
/// grows monotonically, so only an integrator's rounding-level wiggles lie
/// below it, while the rattling of a tiny last grain (T_N ≈ 1e-10 at
/// N = 20, q = 0.3) lies far above it.
pub const NOISE_AMPLITUDE: f64 = 1e-6;

/// A ratio is flagged as near the noise floor below this multiple of it.
pub const NEAR_NOISE_FACTOR: f64 = 10.0;

/// A caveat on a reported ratio.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum PeakFlag {
    /// The peak (T_out, or F_out for F_N) lies within 10× of the noise
    /// floor ([`NOISE_AMPLITUDE`]): it may be a rattle of a tiny grain, and
    /// small changes of the scene can move it by orders of magnitude.
    NearNoise,
    /// The run ended before the signal fell from its maximum: the value is
    /// the largest seen, not a confirmed first peak.
    Unconfirmed,
    /// N = 2: grains 1–2 are both the struck and the last contact, so
    /// F_N = 1 by construction.
    SameContact,
    /// A precompressed chain with restitutive loss (ω > 0): the loss law
    /// drops a loaded contact's force by ω F0 at every reversal of the
    /// linear precursor ahead of the pulse, so which maximum comes first
    /// depends on the integrator's resolution (Verlet's default step picks
    /// another at F0 = 0.01 kN, ω = 0.05). The maxima over the run
    /// (`maxima`) or a dashpot for the loss are well posed.
    IllPosed,
    /// The run's error estimate stayed above what the tolerance promises
    /// even at RK45's tightest tolerance ([`crate::run_with_error_estimate`]):
    /// the value is not converged (a first peak decided by a grazing event
    /// moves with the resolution).
    Unconverged,
}

impl std::fmt::Display for PeakFlag {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            PeakFlag::NearNoise => "near-noise",
            PeakFlag::Unconfirmed => "unconfirmed",
            PeakFlag::SameContact => "same-contact",
            PeakFlag::IllPosed => "ill-posed",
            PeakFlag::Unconverged => "unconverged",
        })
    }
}
