//! The energy guard: a run stops as unstable when the chain holds more
//! energy than it was given, or its state is not finite.

use super::Rk45;
use crate::{Error, Result};

impl<'c> Rk45<'c> {
    /// Stops the run if the state is non-finite or the chain holds more
    /// energy than it was given: kinetic energy plus the energy each contact
    /// would return if it unloaded now, (1 − ω) V, never grows under the
    /// loss law (it is conserved at ω = 0), so it may exceed E₀ only by the
    /// integrator's error ([`Self::energy_slack`]).
    #[inline(always)]
    pub(super) fn check(&self) -> Result<()> {
        let n = self.n;
        // (Through plain slices: the operations of `overlap_of` in order.)
        let (u, v, m) = (&self.y[..n], &self.y[n..2 * n], &self.mass_mg[..n]);
        let (keep, k, gap, law) = (
            &self.table.keep()[..=n],
            &self.table.k()[..=n],
            &self.table.gap_mm()[..=n],
            self.table.law(),
        );
        // (Over the window: past it every term is +0.)
        let w = self.window.live;
        let (mut ke, mut pe, mut mu) = (0.0, 0.0, 0.0);
        for i in 0..w {
            ke += 0.5 * m[i] * v[i] * v[i];
            mu += m[i] * u[i];
        }
        let (w0, w1) = (self.walls[0].u_mm, self.walls[1].u_mm);
        let pot = |c: usize, d: f64| keep[c] * law.potential(k[c], d);
        pe += pot(0, w0 - u[0] - gap[0]);
        for c in 1..(w + 1).min(n) {
            pe += pot(c, u[c - 1] - u[c] - gap[c]);
        }
        if w == n {
            pe += pot(n, u[n - 1] - w1 - gap[n]);
        }
        // The body force's potential, −g Σ m_i u_i (0 at the start).
        let e = ke + pe - self.g * mu;
        if !e.is_finite() {
            return Err(self.unstable("a non-finite state"));
        }
        let given = self.e0_j + self.work_bound;
        if e > given * (1.0 + self.energy_slack()) {
            return Err(self.unstable(&format!(
                "the energy E = KE + (1 − ω)V = {e:.9e} J exceeds what the chain was given, {given:.9e} J \
                 (initial energy + work by a drive), by {:.2e} (allowed {:.1e} at this tolerance)",
                e / given - 1.0,
                self.energy_slack()
            )));
        }
        Ok(())
    }

    /// The relative energy gain [`Self::check`] tolerates: 1e-4 plus 1e4 ×
    /// the tolerance (DP5 is not symplectic: its energy drifts with the
    /// number of steps), at most 5 %.
    pub(super) fn energy_slack(&self) -> f64 {
        if self.driver.is_some() {
            // The drive's work is a quadrature over the dense output: the
            // guard only catches blow-ups.
            return 0.05;
        }
        (1e-4 + 1e4 * self.settings.rtol.max(self.settings.atol)).min(0.05)
    }

    pub(super) fn unstable(&self, what: &str) -> Error {
        Error::Rk45Unstable {
            t_us: self.t,
            step: self.counts.accepted,
            what: what.to_string(),
        }
    }
}
