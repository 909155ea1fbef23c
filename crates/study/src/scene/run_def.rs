//! A scene's `[run]` table and the flags over it: `RunDef`, and the one
//! place the run defaults and the integrator choice are decided
//! (`RunDef::to_config`).

use hertzchain_core::units;
use hertzchain_integrate::{Method, Rk45Settings};
use serde::Deserialize;

use crate::{Error, Result, RunConfig, SeriesSpec, Until};

/// Run settings a scene file may carry; command-line flags override them.
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunDef {
    /// The integrator: "verlet", "verlet-plain" or "rk45" (by name: its
    /// settings come from the keys below).
    #[serde(default, deserialize_with = "crate::method_name::option::deserialize")]
    pub integrator: Option<Method>,
    /// Verlet step, µs.
    pub dt_us: Option<f64>,
    /// RK45 relative tolerance.
    pub rtol: Option<f64>,
    /// RK45 absolute tolerance (relative to the scene's scales).
    pub atol: Option<f64>,
    /// End time, µs.
    pub t_end_us: Option<f64>,
    /// When to stop.
    pub until: Option<Until>,
    /// Stop cleanly after this many steps.
    pub max_steps: Option<u64>,
}

impl RunDef {
    /// These settings with every field that `over` sets replaced by its
    /// value (command-line flags over a scene file's `[run]`).
    pub fn overlay(&self, over: &RunDef) -> RunDef {
        RunDef {
            integrator: over.integrator.or(self.integrator),
            dt_us: over.dt_us.or(self.dt_us),
            rtol: over.rtol.or(self.rtol),
            atol: over.atol.or(self.atol),
            t_end_us: over.t_end_us.or(self.t_end_us),
            until: over.until.or(self.until),
            max_steps: over.max_steps.or(self.max_steps),
        }
    }

    /// Whether these settings choose the integrator (its name, a step or a
    /// tolerance); where they do not, a run takes the default one, and an
    /// elastic ensemble its extrapolated Verlet
    /// ([`crate::ensemble::run_ensemble_default`]).
    pub fn chooses_integrator(&self) -> bool {
        self.integrator.is_some() || self.dt_us.is_some() || self.rtol.is_some() || self.atol.is_some()
    }

    /// The typed run these settings describe, with a time series and
    /// energy bookkeeping if asked.
    ///
    /// The defaults, stated once: RK45 at rtol = atol =
    /// [`Rk45Settings::DEFAULT_RTOL`]; velocity Verlet at its default step
    /// instead when a step is given or a series is written without
    /// `sample_us` (uniform samples come from fixed steps); t_end = 1000 µs
    /// (the paper's 1 ms); stop at the first peaks unless a series is
    /// written; no step budget.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidSetting`] for settings of the other integrator
    /// (`rtol`/`atol` with Verlet, `dt` with RK45), an RK45 series without
    /// a sample interval, a sample interval with Verlet, `max_steps = 0`.
    pub fn to_config(&self, series: Option<SeriesSpec>, energy: bool) -> Result<RunConfig> {
        let bad = |name: &str, value: String, allowed: &str| Error::InvalidSetting {
            name: name.into(),
            value,
            allowed: allowed.into(),
        };
        let sampled = series.as_ref().is_some_and(|s| s.sample_us.is_some());
        let fixed_step = self.dt_us.is_some() || (series.is_some() && !sampled);
        let integrator = self.integrator.unwrap_or(if fixed_step {
            Method::Verlet { dt_us: None }
        } else {
            Method::Rk45(Rk45Settings::default())
        });
        let method = match integrator {
            Method::Rk45(_) => {
                if let Some(dt) = self.dt_us {
                    return Err(bad(
                        "run.dt_us",
                        dt.to_string(),
                        "`run.dt_us` sets the Verlet step; the RK45 integrator adapts its step to `run.rtol`/`run.atol`",
                    ));
                }
                let rtol = self.rtol.unwrap_or(Rk45Settings::DEFAULT_RTOL);
                Method::Rk45(Rk45Settings::new(rtol, self.atol.unwrap_or(rtol))?)
            }
            verlet => {
                if let Some(r) = self.rtol.or(self.atol) {
                    return Err(bad(
                        "run.rtol/run.atol",
                        r.to_string(),
                        "`run.rtol` and `run.atol` set the RK45 tolerances; choose `run.integrator` rk45 (Verlet takes \
                         `run.dt_us`)",
                    ));
                }
                if sampled {
                    return Err(bad(
                        "series.sample_us",
                        "verlet".into(),
                        "`series.sample_us` samples the RK45 dense output; a Verlet series takes every K-th step \
                         (`series.every` K)",
                    ));
                }
                if matches!(verlet, Method::VerletPlain { .. }) {
                    Method::VerletPlain { dt_us: self.dt_us }
                } else {
                    Method::Verlet { dt_us: self.dt_us }
                }
            }
        };
        if self.max_steps == Some(0) {
            return Err(bad(
                "run.max_steps",
                "0".into(),
                "`run.max_steps` is a budget of steps: give at least 1",
            ));
        }
        Ok(RunConfig {
            method,
            t_end_us: self.t_end_us.unwrap_or(units::PAPER_T_END_US),
            until: self.until.unwrap_or_default(),
            ratios: true,
            energy,
            series,
            max_steps: self.max_steps,
            maxima: false,
            wave: None,
            restitution: false,
        })
    }
}
