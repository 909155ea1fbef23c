//! One trial step: the six stages after the FSAL slope and the error
//! estimate, over the active window.

use super::{
    Rk45,
    tableau::{self, A, C, E},
};

impl<'c> Rk45<'c> {
    /// One trial step of size h from (t, y) with k[0] = f(y); fills y_new, k[1..7], err.
    #[inline(always)]
    pub(super) fn trial(&mut self, h: f64) -> f64 {
        let dim = 2 * self.n;
        self.h_trial = h;
        for s in 1..7 {
            // Over the window (a stage's rhs may widen it): past it the
            // stage state is the state, +0.
            let a = A[s].map(|a| h * a);
            over_window!(self, |lo, hi| self.stage_span(s, &a, lo, hi));
            // (The stages at the step's end see the drive's left limit: a
            // step never straddles a breakpoint, and one ending on it
            // belongs to the interval before.)
            if self.driver.is_some() {
                self.clock(self.t + C[s] * h, C[s] == 1.0);
            }
            self.rhs(true, s);
            if s == 6 {
                // (Swapped, not copied: every stage rewrites y_stage, and
                // the contact forces' scratch is rewritten before it is
                // read. f_end: the forces at the step's end on the step's
                // branches, for the observers if the step is accepted.)
                std::mem::swap(&mut self.y_new, &mut self.y_stage);
                std::mem::swap(&mut self.f_end, &mut self.f);
            }
        }
        // Error estimate, over the window: past it every term is +0, and
        // leaving a +0 out of the sum leaves it bit for bit.
        let mut sum = 0.0;
        over_window!(self, |lo, hi| sum = self.error_span(h, lo, hi, sum));
        (sum / dim as f64).sqrt()
    }

    /// Stage `s`'s state (weights `a` = h A[s]) in components `lo..hi`.
    #[inline(always)]
    pub(super) fn stage_span(&mut self, s: usize, a: &[f64; 6], lo: usize, hi: usize) {
        // (Through plain slices of one length: no per-element bounds checks.)
        let y = &self.y[lo..hi];
        let k: [&[f64]; 7] = std::array::from_fn(|j| &self.k[j].as_slice()[lo..hi]);
        let ys = &mut self.y_stage.as_mut_slice()[lo..hi];
        tableau::stage(s, ys, y, k, a);
    }

    /// The error estimate of components `lo..hi` into `err`; returns `sum`
    /// plus their squared scaled errors, added in order.
    #[inline(always)]
    pub(super) fn error_span(&mut self, h: f64, lo: usize, hi: usize, mut sum: f64) -> f64 {
        let (atol, rtol) = (self.settings.atol, self.settings.rtol);
        let k: [&[f64]; 7] = std::array::from_fn(|j| &self.k[j].as_slice()[lo..hi]);
        let (y, y_new) = (&self.y[lo..hi], &self.y_new.as_slice()[lo..hi]);
        let scale = &self.scale.as_slice()[lo..hi];
        let err = &mut self.err.as_mut_slice()[lo..hi];
        // (The non-zero entries of E in order: E[1] = 0.)
        let [k0, _, k2, k3, k4, k5, k6] = k;
        for i in 0..y.len() {
            let mut e = 0.0;
            e += E[0] * k0[i];
            e += E[2] * k2[i];
            e += E[3] * k3[i];
            e += E[4] * k4[i];
            e += E[5] * k5[i];
            e += E[6] * k6[i];
            e *= h;
            err[i] = e;
            let sk = atol * scale[i] + rtol * y[i].abs().max(y_new[i].abs());
            sum += (e / sk) * (e / sk);
        }
        sum
    }
}
