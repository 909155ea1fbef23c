//! The lanes' sliding test: which lanes met a contact that the scalar
//! Verlet may hold in the sliding mode (or load in full), so that their
//! chains are rerun there.

use super::{LANES, VerletLanes};

/// The lanes' sliding test for one contact: whether the scalar
/// [`Verlet`](crate::Verlet) may change its force in this step by holding
/// it in the sliding mode or loading it in full. `fc` is its blended force,
/// `rate` its dδ/dt at the half step, `gain` 2 dt (im_c + im_{c+1}) ω / (1 − ω),
/// `keep` 1 − ω, `fl` its loading force and `f_rest` the force its
/// neighbours' forces would hold it at rest with. A superset of the
/// scalar solve's entry conditions, each with a relative slack of 1e-9
/// (the scalar integrator asserts it in debug builds).
pub(crate) fn may_hold(fc: f64, rate: f64, gain: f64, keep: f64, fl: f64, f_rest: f64) -> bool {
    if !(fc > 0.0 && rate.abs() <= gain * fc) || keep >= 1.0 {
        return false;
    }
    // Inside [(1 − ω)F, F] the scalar run may hold the contact; above F,
    // with the blended force below F, it may load it in full (the box
    // LCP's upper bound).
    let above_loads = f_rest > fl * (1.0 + 1e-9) && fc < fl;
    f_rest >= keep * fl * (1.0 - 1e-9) && (f_rest <= fl * (1.0 + 1e-9) || above_loads)
}

impl VerletLanes {
    /// Whether `lane` has met a contact that the scalar [`Verlet`](crate::Verlet)
    /// may hold at dδ/dt = 0 (the sliding mode of the loss law, solved there
    /// by a tridiagonal solve the lanes do not do). From the step at which
    /// this turns true the lane's trajectory is no longer the scalar one:
    /// its chain must be rerun on the scalar integrator. The test is a
    /// superset of the scalar integrator's, so a lane that never reports it
    /// stays bit-identical to the scalar run.
    pub fn sliding(&self, lane: usize) -> bool {
        self.sliding[lane]
    }

    /// Flags lanes in which a contact within the first `m + 1` meets the
    /// necessary conditions for the scalar integrator to hold it: loaded
    /// and lossy, a rate dδ/dt at the half step within one step's reach of
    /// zero under the branch interval, and neighbours whose forces would
    /// hold it at rest inside [(1 − ω)F, F] (with a relative slack of 1e-9
    /// for rounding).
    pub(super) fn detect_sliding(&mut self, m: usize) {
        let rows = m.min(self.n) + 1;
        for c in 0..rows {
            let (f, rp, gain) = (&self.f[c], &self.rate_prev[c], &self.hold_gain[c]);
            // The held force and the force at rest differ by at most ωF,
            // and F ≤ f / (1 − ω), so |r| ≤ dt (im_c + im_{c+1}) ω f / (1 − ω)
            // (twice that here, for rounding). One select per lane, no branch.
            let mut near = false;
            for l in 0..LANES {
                near |= (f[l] > 0.0) & (rp[l].abs() <= gain[l] * f[l]);
            }
            if near {
                self.check_hold(c);
            }
        }
    }

    /// The rest of [`Self::detect_sliding`]'s test for contact `c` in every
    /// lane: whether its neighbours' forces would hold it at rest inside
    /// [(1 − ω)F, F].
    fn check_hold(&mut self, c: usize) {
        let (im0, im1) = (self.inv_mass[c], self.inv_mass[c + 1]);
        for l in 0..LANES {
            let (fc, gain) = (self.f[c][l], self.hold_gain[c][l]);
            if self.sliding[l] || self.grains[l] == 0 || !(fc > 0.0 && self.rate_prev[c][l].abs() <= gain * fc) {
                continue;
            }
            let keep = self.keep[c][l];
            if keep >= 1.0 {
                continue;
            }
            let fl = self.law(l).force(self.k[c][l], self.overlap(l, c));
            let left = if c > 0 { im0[l] * self.f[c - 1][l] } else { 0.0 };
            let right = if c < self.n { im1[l] * self.f[c + 1][l] } else { 0.0 };
            let f_rest = (left + right) / (im0[l] + im1[l]);
            if may_hold(fc, self.rate_prev[c][l], gain, keep, fl, f_rest) {
                self.sliding[l] = true;
            }
        }
    }
}
