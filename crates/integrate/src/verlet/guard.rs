//! The Verlet run's guard: the pulse's front, non-finite states and energy
//! gains that stop a run as unstable.

use super::{ENERGY_SLACK, Verlet};
use crate::{Error, Result};

impl<'c> Verlet<'c> {
    /// The last grain (1-based) that moves or is displaced; 0 if none.
    pub(super) fn front(&self) -> usize {
        let n = self.u.len() - 2;
        (1..=n)
            .rev()
            .find(|&i| self.v[i] != 0.0 || self.u[i] != 0.0 || self.a[i] != 0.0)
            .unwrap_or(0)
    }

    /// Stops the run if the state is non-finite or the chain holds more
    /// energy than it was given: kinetic energy plus what each contact
    /// would return if it unloaded now, (1 − ω) V, never grows under the
    /// loss law, so beyond the integrator's error (`ENERGY_SLACK`) a gain
    /// is an instability.
    pub(super) fn check(&self) -> Result<()> {
        let t = self.table;
        let pe: f64 = (0..t.k().len())
            .map(|c| t.keep()[c] * t.law().potential(t.k()[c], t.overlap_mm(c, &self.u)))
            .sum();
        let mut ke = 0.0;
        let mut worst = (0usize, 0.0f64);
        for (i, (m, v)) in self.mass_mg.iter().zip(&self.v[1..]).enumerate() {
            let e = 0.5 * m * v * v;
            if !(e.is_finite() && self.u[i + 1].is_finite()) {
                return Err(self.unstable(i, "a non-finite velocity or displacement".to_string()));
            }
            ke += e;
            if e > worst.1 {
                worst = (i, e);
            }
        }
        // The body force's potential, −g Σ m_i u_i (0 at the start).
        let pe = pe
            - if self.g != 0.0 {
                self.g * self.mass_mg.iter().zip(&self.u[1..]).map(|(m, u)| m * u).sum::<f64>()
            } else {
                0.0
            };
        let allowed = self.e0_j + self.work_bound;
        if !pe.is_finite() || ke + pe > allowed * (1.0 + ENERGY_SLACK) {
            return Err(self.unstable(worst.0, energy_gain(ke + pe, allowed)));
        }
        Ok(())
    }

    pub(super) fn unstable(&self, grain: usize, what: String) -> Error {
        Error::Unstable {
            t_us: self.t_us(),
            step: self.step,
            grain: grain + 1,
            what,
            dt_us: self.dt_us,
            suggest_us: self.scales.default_dt_us().min(0.25 * self.dt_us),
        }
    }
}

/// What the energy guard of a Verlet run (scalar or in a lane) found:
/// `energy_j` held against `allowed_j` given.
pub(crate) fn energy_gain(energy_j: f64, allowed_j: f64) -> String {
    format!(
        "the energy KE + (1 − ω)V (− g Σ m u) = {energy_j:.6e} J exceeds what the chain was given, {allowed_j:.6e} J (initial energy + work by a drive; fastest grain)"
    )
}
