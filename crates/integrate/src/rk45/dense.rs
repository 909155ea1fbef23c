//! The continuous extension: the coefficients of an accepted step's dense
//! output and the dense state at any θ in it.

use super::{
    Rk45,
    tableau::{D, dense_at},
};

impl<'c> Rk45<'c> {
    #[inline(always)]
    pub(super) fn prepare_dense(&mut self, h: f64) {
        self.h_dense = h;
        // (Over the window: past it the coefficients stay +0 and the state.)
        over_window!(self, |lo, hi| self.dense_coefficients(h, lo, hi));
    }

    /// The dense output's coefficients of components `lo..hi`.
    #[inline(always)]
    pub(super) fn dense_coefficients(&mut self, h: f64, lo: usize, hi: usize) {
        let k: [&[f64]; 7] = std::array::from_fn(|j| &self.k[j].as_slice()[lo..hi]);
        let (y, y_new) = (&self.y[lo..hi], &self.y_new.as_slice()[lo..hi]);
        let [r0, r1, r2, r3, r4] = &mut self.rcont;
        let (r0, r1, r2, r3, r4) = (
            &mut r0.as_mut_slice()[lo..hi],
            &mut r1.as_mut_slice()[lo..hi],
            &mut r2.as_mut_slice()[lo..hi],
            &mut r3.as_mut_slice()[lo..hi],
            &mut r4.as_mut_slice()[lo..hi],
        );
        for i in 0..y.len() {
            let y0 = y[i];
            let y1 = y_new[i];
            let dy = y1 - y0;
            let bspl = h * k[0][i] - dy;
            r0[i] = y0;
            r1[i] = dy;
            r2[i] = bspl;
            r3[i] = dy - h * k[6][i] - bspl;
            // (The non-zero entries of D in order: D[1] = 0.)
            let mut d = 0.0;
            d += D[0] * k[0][i];
            d += D[2] * k[2][i];
            d += D[3] * k[3][i];
            d += D[4] * k[4][i];
            d += D[5] * k[5][i];
            d += D[6] * k[6][i];
            r4[i] = h * d;
        }
    }

    #[inline(always)]
    pub(super) fn dense_state(&mut self, th: f64) {
        self.dense_prefix(th, 2 * self.n);
    }

    /// The dense output's first `len` components (the positions alone with
    /// `len` = N) into `y_dense`, the rest left as they were.
    #[inline(always)]
    pub(super) fn dense_prefix(&mut self, th: f64, len: usize) {
        if self.driver.is_some() {
            self.clock(self.t + th * self.h_dense, th >= 1.0);
        }
        // (Through plain slices, not `self`'s fields after the drive's
        // `&mut self` call: docs/speed.md, "Code shaped by a measurement".
        // Over the window: past it the dense state is the state, +0.)
        let (n, w) = (self.n, self.window.live);
        if w == n {
            self.dense_span(th, 0, len);
        } else {
            self.dense_span(th, 0, w);
            if len > n {
                self.dense_span(th, n, n + w);
            }
        }
    }

    #[inline(always)]
    pub(super) fn dense_span(&mut self, th: f64, lo: usize, hi: usize) {
        let r = self.rcont.each_ref().map(|x| &x.as_slice()[lo..hi]);
        for (i, y) in self.y_dense.as_mut_slice()[lo..hi].iter_mut().enumerate() {
            *y = dense_at(&r, th, i);
        }
    }
}
