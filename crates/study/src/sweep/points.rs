//! What a sweep records of each point (`PointResult`, `PointStatus`) and the
//! part of the grid a folder holds (`Shard`).

use crate::{Error, Result};
use serde::{Deserialize, Serialize};

/// The result of one grid point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PointResult {
    /// Index in the grid order.
    pub index: usize,
    /// T_N, if found.
    pub t_n: Option<f64>,
    /// F_N, if found.
    pub f_n: Option<f64>,
    /// F_N from the compression maxima ([`crate::RunOutcome::f_n_compression`]).
    pub f_n_compression: Option<f64>,
    /// The caveat on T_N, if any.
    pub t_n_flag: Option<crate::PeakFlag>,
    /// The caveat on F_N, if any.
    pub f_n_flag: Option<crate::PeakFlag>,
    /// Time of T_out, µs.
    pub t_out_time_us: Option<f64>,
    /// Time of F_in, µs.
    pub f_in_time_us: Option<f64>,
    /// Time of F_out, µs.
    pub f_out_time_us: Option<f64>,
    /// Steps taken.
    pub steps: u64,
    /// Step (last step for RK45), µs.
    pub dt_us: f64,
    /// The transmission of a sine wall drive
    /// ([`crate::observe::Transmission::ratio`]), if the scene has one.
    pub transmission: Option<f64>,
    /// Whether the point gave its ratios, and if not why.
    pub status: PointStatus,
    /// How a point of an extrapolating sweep ([`super::SweepConfig::extrapolate`])
    /// was computed; None: by the sweep's method. (Kept in the checkpoint
    /// after the results, see [`super::checkpoint`].)
    #[serde(skip)]
    pub integration: Option<PointIntegration>,
}

/// How a point of an extrapolating sweep was computed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum PointIntegration {
    /// Richardson-extrapolated Verlet: two runs, at 2 and 4 × the default
    /// step, combined ([`crate::ErrorBasis::Extrapolation`]).
    Extrapolated,
    /// RK45 at its defaults instead: the two runs did not agree (or one
    /// failed), for the reason given.
    Fallback(String),
}

impl PointIntegration {
    /// The `integration` column of results.csv.
    pub fn text(p: Option<&PointIntegration>) -> String {
        match p {
            Some(PointIntegration::Extrapolated) => "extrapolated".into(),
            Some(PointIntegration::Fallback(why)) => format!("rk45 ({why})"),
            None => "rk45".into(),
        }
    }
}

/// What became of one grid point (the `status` column of results.csv).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub enum PointStatus {
    /// T_N and F_N were found ("ok").
    Ok,
    /// The run ended before a first peak.
    NoFirstPeak {
        /// The end time, µs.
        t_end_us: f64,
    },
    /// The chain was refused or the run stopped with an error.
    Failed {
        /// The error's message.
        error: String,
    },
}

impl PointStatus {
    /// Whether the point gave its ratios.
    pub fn is_ok(&self) -> bool {
        matches!(self, PointStatus::Ok)
    }
}

impl std::fmt::Display for PointStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PointStatus::Ok => f.write_str("ok"),
            PointStatus::NoFirstPeak { t_end_us } => write!(f, "no first peak before t_end = {t_end_us} µs"),
            PointStatus::Failed { error } => write!(f, "error: {error}"),
        }
    }
}

/// Which part of the grid this process runs: points with
/// `index % count == shard`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// This shard, 0 ≤ shard < count.
    pub shard: usize,
    /// Number of shards.
    pub count: usize,
}

impl Shard {
    /// The whole grid.
    pub const ALL: Shard = Shard { shard: 0, count: 1 };
    /// Parses "K/M" with 0 ≤ K < M.
    pub fn parse(s: &str) -> Result<Shard> {
        let err = |why: &str| Error::InvalidSetting {
            name: "shard".into(),
            value: s.into(),
            allowed: why.into(),
        };
        let (k, m) = s.split_once('/').ok_or_else(|| err("write K/M, e.g. 0/4"))?;
        let k: usize = k.trim().parse().map_err(|_| err("K and M are whole numbers"))?;
        let m: usize = m.trim().parse().map_err(|_| err("K and M are whole numbers"))?;
        if m == 0 || k >= m {
            return Err(err("0 ≤ K < M (shards are numbered from 0)"));
        }
        Ok(Shard { shard: k, count: m })
    }
    /// Whether this shard runs `index`.
    pub fn owns(&self, index: usize) -> bool {
        index % self.count == self.shard
    }
}
