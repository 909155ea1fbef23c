//! The lanes' guards: the scalar integrator's energy check per lane (a
//! non-finite state or more energy than the chain was given stops its
//! run) and the one-pass range check of the driven lanes' overlaps.

use super::{LANES, VerletLanes};
use crate::{Error, Result};

/// Steps between the per-lane energy checks (as in [`Verlet`](crate::Verlet)).
const CHECK_EVERY: u64 = 256;
const ENERGY_SLACK: f64 = 0.05;

impl VerletLanes {
    /// The energy check of the scalar integrator for `lane`, due every
    /// 256 steps and at the end: a non-finite state or kinetic energy above
    /// the input energy stops the run.
    pub fn check(&self, lane: usize) -> Result<()> {
        let n = self.grains[lane];
        let mut ke = 0.0;
        let mut worst = (0usize, 0.0f64);
        for i in 0..n {
            let v = self.v[i + 1][lane];
            let e = 0.5 * self.mass[i + 1][lane] * v * v;
            if !(e.is_finite() && self.u[i + 1][lane].is_finite()) {
                return Err(self.unstable(lane, i, "a non-finite velocity or displacement".to_string()));
            }
            ke += e;
            if e > worst.1 {
                worst = (i, e);
            }
        }
        // As the scalar integrator: KE + (1 − ω)V never grows under the loss law.
        let pe: f64 = (0..=n)
            .map(|c| self.keep[c][lane] * self.law[lane].potential(self.k[c][lane], self.overlap(lane, c)))
            .sum();
        // The body force's potential, −g Σ m_i u_i (0 at the start).
        let g = self.g[lane];
        let pe = pe
            - if g != 0.0 {
                g * (0..n)
                    .map(|i| self.mass[i + 1][lane] * self.u[i + 1][lane])
                    .sum::<f64>()
            } else {
                0.0
            };
        let allowed = self.e0[lane] + self.drive.work_bound(lane);
        if !pe.is_finite() || ke + pe > allowed * (1.0 + ENERGY_SLACK) {
            return Err(self.unstable(lane, worst.0, crate::verlet::energy_gain(ke + pe, allowed)));
        }
        Ok(())
    }

    /// Whether `lane` is due for its periodic energy check.
    pub fn check_due(&self, lane: usize) -> bool {
        self.step[lane].is_multiple_of(CHECK_EVERY)
    }

    fn unstable(&self, lane: usize, grain: usize, what: String) -> Error {
        let dt = self.dt[lane];
        let safe = self.scales[lane].map_or(0.25 * dt, |s| s.default_dt_us());
        Error::Unstable {
            t_us: self.t_us(lane),
            step: self.step[lane],
            grain: grain + 1,
            what,
            dt_us: dt,
            suggest_us: safe.min(0.25 * dt),
        }
    }

    /// Watches `lane`'s overlaps: contact c may reach `limit_mm[c]`
    /// ([`Self::beyond_range`]); until the lane is cleared or loaded.
    pub fn watch_range(&mut self, lane: usize, limit_mm: &[f64]) {
        for (row, &l) in self.range_limit.iter_mut().zip(limit_mm) {
            row[lane] = l;
        }
    }

    /// Per lane, whether a contact's overlap is not within its limit
    /// (`!(δ ≤ limit)`, so a NaN overlap too; the limits of
    /// [`Self::watch_range`]), in one pass over the rows for all lanes: a
    /// lane that is not flagged has every contact within its limit.
    pub fn beyond_range(&self) -> [bool; LANES] {
        let mut beyond = [false; LANES];
        for c in 0..=self.n {
            let (u0, u1, gap, lim) = (&self.u[c], &self.u[c + 1], &self.gap[c], &self.range_limit[c]);
            for l in 0..LANES {
                beyond[l] |= !(u0[l] - u1[l] - gap[l] <= lim[l]);
            }
        }
        beyond
    }
}
