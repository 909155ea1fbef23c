//! Dashpots in the lanes: the scalar Verlet's viscous and Kuwabara–Kono
//! contact damping ([`Verlet`](crate::Verlet)'s `predict_rates`,
//! `add_dashpots` and `split_close_extra`) on flat rows, one select per
//! branch of the scalar code, so each lane performs exactly the scalar
//! operations and keeps its bits.
//!
//! With a restitutive loss the lanes' sliding test runs on the forces
//! with their dashpots, before the close shares move between the half
//! kicks: the forces the scalar held-contact solve starts from (its
//! debug check of the test covers dashpot chains).

use super::{LANES, Lane, VerletLanes};
use hertzchain_contact::{Dashpot, OPEN_BELOW_MM};

/// The dashpot state of a batch, by contact row (the scalar integrator's
/// per-contact vectors of the same names).
#[derive(Clone, Debug)]
pub(super) struct DashpotRows {
    /// 1 on the contact rows of a lane whose chain has a dashpot, else 0.
    on: Vec<Lane>,
    /// γ of the lane's dashpot.
    gamma: Vec<Lane>,
    /// 1 where the dashpot is Kuwabara–Kono (γ δ^{1/2} dδ/dt), 0 viscous.
    kk: Vec<Lane>,
    /// The half-step rates of the last step.
    rate_hist: Vec<Lane>,
    /// The rates predicted for the force's time t_{n+1}.
    rate_pred: Vec<Lane>,
    /// The unclipped total force at the last step.
    total_prev: Vec<Lane>,
    /// The overlap at the last step (f64::MAX: closed with its dashpot
    /// acting from t = 0).
    delta_prev: Vec<Lane>,
    /// The share of this step's force that belongs to the half kick before
    /// t_{n+1} (a close before t_{n+1/2}).
    close_extra: Vec<Lane>,
    /// Scratch: δ^{1/2} of each contact this step (Kuwabara–Kono).
    roots: Vec<Lane>,
    /// Lanes whose chain has a dashpot.
    lanes: [bool; LANES],
    /// Whether the last pass left a close share to split.
    any_extra: bool,
}

/// The state a lane's dashpot starts from: the scalar integrator's
/// `rate_hist`, `rate_pred`, `total_prev` and `delta_prev` at t = 0.
pub(crate) type DashpotStart<'a> = [&'a [f64]; 4];

impl DashpotRows {
    /// Rows for a batch whose state has `rows` rows.
    pub(super) fn new(rows: usize) -> Self {
        let z = || vec![[0.0; LANES]; rows];
        DashpotRows {
            on: z(),
            gamma: z(),
            kk: z(),
            rate_hist: z(),
            rate_pred: z(),
            total_prev: z(),
            delta_prev: z(),
            close_extra: z(),
            roots: z(),
            lanes: [false; LANES],
            any_extra: false,
        }
    }

    /// Whether the last dashpot pass left a close share to split.
    pub(super) fn any_extra(&self) -> bool {
        self.any_extra
    }

    /// Whether a lane holds a chain with a dashpot.
    pub(super) fn any(&self) -> bool {
        self.lanes.iter().any(|&l| l)
    }

    /// Whether a lane's dashpot is Kuwabara–Kono.
    fn kk_lanes(&self) -> bool {
        self.kk[0].iter().any(|&x| x != 0.0)
    }

    /// Loads the dashpot `dp` of `lane`'s chain from the scalar run's t = 0
    /// state (`start`, one value per contact).
    pub(super) fn load(&mut self, lane: usize, dp: Dashpot, start: DashpotStart<'_>) {
        let [hist, pred, total, delta] = start;
        for c in 0..hist.len() {
            self.on[c][lane] = 1.0;
            self.gamma[c][lane] = dp.gamma;
            self.kk[c][lane] = if dp.kuwabara_kono { 1.0 } else { 0.0 };
            self.rate_hist[c][lane] = hist[c];
            self.rate_pred[c][lane] = pred[c];
            self.total_prev[c][lane] = total[c];
            self.delta_prev[c][lane] = delta[c];
        }
        self.lanes[lane] = true;
    }

    /// Empties `lane`.
    pub(super) fn clear(&mut self, lane: usize) {
        for rows in [
            &mut self.on,
            &mut self.gamma,
            &mut self.kk,
            &mut self.rate_hist,
            &mut self.rate_pred,
            &mut self.total_prev,
            &mut self.delta_prev,
            &mut self.close_extra,
        ] {
            for x in rows.iter_mut() {
                x[lane] = 0.0;
            }
        }
        self.lanes[lane] = false;
    }
}

/// [`positive_mean`](crate::verlet) written with selects: the mean of
/// max(0, F) over an interval on which F runs linearly from `a` to `b`,
/// each branch's operations as the scalar function's.
#[inline(always)]
fn positive_mean(a: f64, b: f64) -> f64 {
    let both_pos = (a >= 0.0) & (b >= 0.0);
    let both_neg = (a <= 0.0) & (b <= 0.0);
    let (pos, neg) = if a > b { (a, b) } else { (b, a) };
    let crossing = pos * pos / (2.0 * (pos - neg));
    let mean = 0.5 * (a + b);
    if both_pos {
        mean
    } else if both_neg {
        0.0
    } else {
        crossing
    }
}

/// The dashpot's force added to a closed contact: γ dδ/dt or γ δ^{1/2}
/// dδ/dt (`Dashpot::unclipped`'s operations).
#[inline(always)]
fn unclipped(elastic: f64, kk: bool, gamma: f64, sqrt_d: f64, rate: f64) -> f64 {
    let damp = if kk { gamma * sqrt_d * rate } else { gamma * rate };
    elastic + damp
}

impl VerletLanes {
    /// Records the half-step rates of contacts 0…m and predicts those at
    /// t_{n+1}, r_{n+1/2} + (r_{n+1/2} − r_{n−1/2})/2 (before the force
    /// pass; a lane without a dashpot never reads them).
    #[inline(always)]
    pub(super) fn predict_rates(&mut self, m: usize) {
        const L: usize = LANES;
        let len = (m + 1) * L;
        let vf = self.v.as_flattened();
        let (v0, v1) = (&vf[..len], &vf[L..len + L]);
        let hist = &mut self.dashpot.rate_hist.as_flattened_mut()[..len];
        let pred = &mut self.dashpot.rate_pred.as_flattened_mut()[..len];
        for j in 0..len {
            let r = v0[j] - v1[j];
            pred[j] = 1.5 * r - 0.5 * hist[j];
            hist[j] = r;
        }
    }

    /// Adds each closed contact's dashpot to its elastic force (contacts
    /// 0…m of the lanes with one), as the scalar `add_dashpots`: at the
    /// predicted rate, the clip at 0 averaged over the kick interval, and a
    /// close since the last step acting on its share of the interval (with
    /// the share before t_{n+1/2} kept in `close_extra`).
    ///
    /// A step in which no lane's contact closed since the last step or has
    /// its total force cross 0 inside the kick interval (all but a few in a
    /// hundred) takes the scalar code's common branches only, without its
    /// three divisions; the others take every branch. Each pass is one loop
    /// over flat rows with every store a select, so that it vectorises.
    #[inline(always)]
    pub(super) fn add_dashpots(&mut self, m: usize) {
        if self.dashpot.kk_lanes() {
            self.add_dashpots_with::<true>(m)
        } else {
            self.add_dashpots_with::<false>(m)
        }
    }

    /// [`Self::add_dashpots`]; `KK`: whether a lane is Kuwabara–Kono (else
    /// no lane needs δ^{1/2}).
    #[inline(always)]
    fn add_dashpots_with<const KK: bool>(&mut self, m: usize) {
        const L: usize = LANES;
        let len = (m + 1) * L;
        let uf = self.u.as_flattened();
        // (Every slice cut to `len` where it is used, so that the loops
        // carry no bounds check.)
        let (u0, u1) = (&uf[..len], &uf[L..][..len]);
        let gap = &self.gap.as_flattened()[..len];
        let k = &self.k.as_flattened()[..len];
        let f = &mut self.f.as_flattened_mut()[..len];
        let d = &mut self.dashpot;
        let (on, gamma, kk) = (
            &d.on.as_flattened()[..len],
            &d.gamma.as_flattened()[..len],
            &d.kk.as_flattened()[..len],
        );
        let pred = &d.rate_pred.as_flattened()[..len];
        let total_prev = &mut d.total_prev.as_flattened_mut()[..len];
        let delta_prev = &mut d.delta_prev.as_flattened_mut()[..len];
        let close_extra = &mut d.close_extra.as_flattened_mut()[..len];
        // δ^{1/2} of a Kuwabara–Kono batch, taken once in the check.
        let roots = &mut d.roots.as_flattened_mut()[..len];
        let mut rare = false;
        for j in 0..len {
            let delta = u0[j] - u1[j] - gap[j];
            let closed_now = (delta > OPEN_BELOW_MM) & (k[j] > 0.0) & (on[j] != 0.0);
            let root = if KK { delta.sqrt() } else { 0.0 };
            roots[j] = root;
            let total = unclipped(f[j], KK & (kk[j] != 0.0), gamma[j], root, pred[j]);
            let (a, b) = (0.5 * (total + total_prev[j]), 1.5 * total - 0.5 * total_prev[j]);
            let smooth = ((a >= 0.0) & (b >= 0.0)) | ((a <= 0.0) & (b <= 0.0));
            rare |= closed_now & (!(delta_prev[j] > OPEN_BELOW_MM) | !smooth);
        }
        if !rare {
            // Every closed contact was closed at the last step (the close
            // share is 1: the rate is `1.0 × rate_pred`, the same bits) and
            // its total force keeps its sign over the interval (no crossing
            // branch).
            for j in 0..len {
                let delta = u0[j] - u1[j] - gap[j];
                let closed_now = (delta > OPEN_BELOW_MM) & (k[j] > 0.0);
                let elastic = f[j];
                let total = unclipped(elastic, KK & (kk[j] != 0.0), gamma[j], roots[j], pred[j]);
                let prev = total_prev[j];
                let (a, b) = (0.5 * (total + prev), 1.5 * total - 0.5 * prev);
                let mean = if (a >= 0.0) & (b >= 0.0) { 0.5 * (a + b) } else { 0.0 };
                // (A lane without a dashpot writes state rows it never
                // reads: only its force is kept from the elastic pass.)
                delta_prev[j] = delta;
                close_extra[j] = 0.0;
                total_prev[j] = if closed_now { total } else { 0.0 };
                f[j] = if (on[j] != 0.0) & closed_now { mean } else { elastic };
            }
            d.any_extra = false;
            return;
        }
        for j in 0..len {
            let (delta, before) = (u0[j] - u1[j] - gap[j], delta_prev[j]);
            let closed_now = (delta > OPEN_BELOW_MM) & (k[j] > 0.0);
            let kk = KK & (kk[j] != 0.0);
            let share = 0.5 + delta / (delta - before.min(0.0));
            let share = if kk { share.min(1.0) } else { share };
            let closed = if before > OPEN_BELOW_MM { 1.0 } else { share };
            let elastic = f[j];
            let sqrt_d = roots[j];
            let total = unclipped(elastic, kk, gamma[j], sqrt_d, closed * pred[j]);
            let prev = total_prev[j];
            let mean = positive_mean(0.5 * (total + prev), 1.5 * total - 0.5 * prev);
            let one = unclipped(elastic, kk, gamma[j], sqrt_d, pred[j]);
            let f_one = positive_mean(0.5 * (one + prev), 1.5 * one - 0.5 * prev);
            let extra = closed_now & (closed > 1.0);
            let on = on[j] != 0.0;
            let next_total = if !closed_now {
                0.0
            } else if extra {
                one
            } else {
                total
            };
            delta_prev[j] = delta;
            close_extra[j] = if on & extra { mean - f_one } else { 0.0 };
            total_prev[j] = next_total;
            f[j] = if on & closed_now { mean } else { elastic };
        }
        d.any_extra = close_extra.iter().fold(false, |any, &x| any | (x != 0.0));
    }

    /// Moves a close's share before t_{n+1/2} into the first half of this
    /// step's kick (grains 1…m), as the scalar `split_close_extra`: the
    /// velocities at t_{n+1} carry it, the acceleration kept for the next
    /// half kick and the forces observed do not.
    #[inline(always)]
    pub(super) fn split_close_extra(&mut self, m: usize) {
        const L: usize = LANES;
        let grains = L..(m + 1) * L;
        let ce = self.dashpot.close_extra.as_flattened();
        let (cl, cr) = (&ce[..m * L], &ce[L..(m + 1) * L]);
        let im = &self.inv_mass.as_flattened()[grains.clone()];
        let h = &self.half_rows.as_flattened()[grains.clone()];
        let v = &mut self.v.as_flattened_mut()[grains.clone()];
        let a = &mut self.a.as_flattened_mut()[grains];
        for j in 0..v.len() {
            let e = (cl[j] - cr[j]) * im[j];
            let moved = e != 0.0;
            v[j] = if moved { v[j] + h[j] * e } else { v[j] };
            a[j] = if moved { a[j] - e } else { a[j] };
        }
        let len = (m + 1) * L;
        let f = &mut self.f.as_flattened_mut()[..len];
        for j in 0..len {
            f[j] -= ce[j];
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_select_form_of_the_positive_mean_is_the_scalar_one() {
        let xs = [-3.0, -1.0, -1e-300, -0.0, 0.0, 1e-300, 0.25, 1.0, 2.5, 1e300];
        for a in xs {
            for b in xs {
                let (got, want) = (super::positive_mean(a, b), crate::verlet::positive_mean(a, b));
                assert_eq!(got.to_bits(), want.to_bits(), "a = {a}, b = {b}");
            }
        }
    }
}
