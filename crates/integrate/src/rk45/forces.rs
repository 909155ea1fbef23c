//! The right-hand side: overlaps, the contact forces on each contact's
//! branch (with dashpots and the sliding contacts' held forces) and the
//! slopes dy/dt of the state y = (u, v).

use super::{At, Branch, Rk45};

impl<'c> Rk45<'c> {
    #[inline]
    pub(super) fn u_of(&self, y: &[f64], p: usize) -> f64 {
        if p == 0 {
            self.walls[0].u_mm
        } else if p == self.n + 1 {
            self.walls[1].u_mm
        } else {
            y[p - 1]
        }
    }

    #[inline]
    pub(super) fn v_of(&self, y: &[f64], p: usize) -> f64 {
        if p == 0 {
            self.walls[0].v_mm_per_us
        } else if p == self.n + 1 {
            self.walls[1].v_mm_per_us
        } else {
            y[self.n + p - 1]
        }
    }

    #[inline]
    pub(super) fn overlap_of(&self, y: &[f64], c: usize) -> f64 {
        self.u_of(y, c) - self.u_of(y, c + 1) - self.table.gap_mm()[c]
    }

    /// The overlaps of the window's contacts (0..=live) at `y` into `out`
    /// (N + 1 long; the rest is not written).
    #[inline(always)]
    pub(super) fn overlaps(&self, y: &[f64], out: &mut [f64]) {
        self.overlaps_in(y, out, 0, self.window.live);
    }

    /// The overlaps of contacts `lo..=hi` at `y` into `out`: the operations
    /// of [`Self::overlap_of`] through plain slices.
    #[inline(always)]
    pub(super) fn overlaps_in(&self, y: &[f64], out: &mut [f64], lo: usize, hi: usize) {
        let n = self.n;
        let (u, gap, out) = (&y[..n], &self.table.gap_mm()[..=n], &mut out[..=n]);
        // (A chain has at least one grain.)
        if lo == 0 && hi == n {
            // (The whole chain: one loop with constant bounds.)
            out[0] = self.walls[0].u_mm - u[0] - gap[0];
            for c in 1..n {
                out[c] = u[c - 1] - u[c] - gap[c];
            }
            out[n] = u[n - 1] - self.walls[1].u_mm - gap[n];
            return;
        }
        if lo == 0 {
            out[0] = self.walls[0].u_mm - u[0] - gap[0];
        }
        let (a, b) = (lo.max(1), (hi + 1).min(n));
        if a < b {
            let (ul, ur, gap, out) = (&u[a - 1..b - 1], &u[a..b], &gap[a..b], &mut out[a..b]);
            for i in 0..out.len() {
                out[i] = ul[i] - ur[i] - gap[i];
            }
        }
        if hi == n {
            out[n] = u[n - 1] - self.walls[1].u_mm - gap[n];
        }
    }

    #[inline]
    pub(super) fn rate_of(&self, y: &[f64], c: usize) -> f64 {
        self.v_of(y, c) - self.v_of(y, c + 1)
    }

    /// The force law's forces of contacts `lo..=hi` on `branch` from
    /// their overlaps in `f`.
    #[inline(always)]
    pub(super) fn law_forces(&self, branch: &[Branch], f: &mut [f64], lo: usize, hi: usize) {
        let table = self.table;
        let law = table.law();
        let (keep, k) = (&table.keep()[lo..=hi], &table.k()[lo..=hi]);
        let (branch, f) = (&branch[lo..=hi], &mut f[lo..=hi]);
        if law.is_hertz() {
            // The law's `force` without its branch, so that the pass
            // vectorises: at δ ≤ 0 (or NaN) k · 0 · √0 = +0, the value it
            // returns there.
            for (f, k) in f.iter_mut().zip(k) {
                let dp = f.max(0.0);
                *f = k * dp * dp.sqrt();
            }
        } else {
            for (f, k) in f.iter_mut().zip(k) {
                *f = law.force(*k, *f);
            }
        }
        if table.lossy() {
            for c in 0..f.len() {
                if branch[c] == Branch::Unloading {
                    f[c] *= keep[c];
                }
            }
        }
    }

    /// The state vector `at` names.
    #[inline(always)]
    pub(super) fn at(&self, at: At) -> &[f64] {
        match at {
            At::State => &self.y,
            At::Stage => &self.y_stage,
            At::TrialEnd => &self.y_new,
            At::Dense => &self.y_dense,
        }
    }

    /// Contact forces on the contacts' branches at the state `at` into
    /// `f`; widens the active window when its edge contact takes a force.
    #[inline(always)]
    pub(super) fn forces(&mut self, at: At, f: &mut [f64]) {
        let n = self.n;
        if let Some(width) = self.regularized {
            let y = self.at(at);
            for c in 0..=n {
                let fl = self.table.loading_force(c, self.overlap_of(y, c));
                let s = 0.5 * (1.0 - (self.rate_of(y, c) / width).tanh());
                f[c] = fl * (1.0 - (1.0 - self.table.keep()[c]) * s);
            }
            return;
        }
        // (Through plain slices, the walls outside the loop: the same
        // operations as `overlap_of` and `loading_force`, in the same order.)
        let any_sliding = self.any_sliding();
        let w = {
            let (y, branch) = (self.at(at), self.branch.as_slice());
            let mut w = self.window.live;
            self.overlaps(y, f);
            self.law_forces(branch, f, 0, w);
            // The window's edge contact took a force: the grain past it
            // moves from now on.
            while w < n && f[w] != 0.0 {
                w += 1;
                self.overlaps_in(y, f, w, w);
                self.law_forces(branch, f, w, w);
            }
            w
        };
        self.window.live = w;
        let y = self.at(at);
        // The dashpot of each closed contact, the total clipped at 0 (a
        // kink in the force that the step-size control resolves; not an
        // event).
        if let Some(dp) = self.table.dashpot() {
            for c in 0..=n {
                let d = self.overlap_of(y, c);
                // (Only contacts that exist: a free end's slot has k = 0.)
                // The viscous dashpot's jump falls on the located close:
                // a contact whose close was just located counts as closed
                // within d_tiny of δ = 0, and one last seen opening only
                // once its overlap passes d_tiny, where the search locates
                // its close (below d_tiny no event exists). Otherwise the
                // jump falls inside the next step, which the step control
                // could not pass at tight tolerances, and a neighbour held
                // in the sliding mode feels it without the close that
                // causes it being located: its switch is found at the
                // jump, over and over, a Zeno stall.
                let closed = if self.side[c] > 0.0 {
                    d > -self.d_tiny
                } else if self.side[c] < 0.0 {
                    d > self.d_tiny
                } else {
                    d > 0.0
                };
                if closed && self.table.k()[c] > 0.0 {
                    f[c] = dp.total(f[c], d.max(0.0), self.rate_of(y, c));
                }
            }
        }
        if !any_sliding {
            return;
        }
        // Sliding contacts: im_c F_{c−1} − (im_c + im_{c+1}) F_c + im_{c+1} F_{c+1} = 0
        // (padded bodies c and c + 1 keep equal accelerations), solved by the
        // Thomas algorithm over each run of consecutive sliding contacts.
        let (mut cp, mut dp) = std::mem::take(&mut self.tri);
        let y = self.at(at);
        let branch = self.branch.as_slice();
        crate::held::solve_held_runs(
            f,
            n,
            |c| branch[c] == Branch::Sliding,
            &self.inv_mass_p,
            |c| {
                let im = &self.inv_mass_p;
                let drag = self.drag * (self.v_of(y, c) * im[c] - self.v_of(y, c + 1) * im[c + 1]);
                drag - crate::held::body_relative_accel(c, n, self.g)
                    - (self.driven_accel(c) - self.driven_accel(c + 1))
            },
            &mut cp,
            &mut dp,
        );
        self.tri = (cp, dp);
    }

    /// dy/dt at `y` for `branch`; also leaves the contact forces in `f`.
    #[inline(always)]
    pub(super) fn rhs(&mut self, y_is_stage: bool, out: usize) {
        let n = self.n;
        if !y_is_stage {
            self.clock(self.t, false);
        }
        let mut f = std::mem::take(&mut self.f);
        let at = if y_is_stage { At::Stage } else { At::State };
        self.forces(at, &mut f);
        let y = if y_is_stage { &self.y_stage } else { &self.y };
        {
            // (The window's grains: the slopes past it stay +0.)
            let w = self.window.live;
            let y = &y[..2 * n];
            let k = &mut self.k[out].as_mut_slice()[..2 * n];
            let (drag, g) = (self.drag, self.g);
            let (ku, kv) = k.split_at_mut(n);
            let (v, im, fl, fr) = (&y[n..n + w], &self.inv_mass_p[1..=w], &f[..w], &f[1..=w]);
            let (ku, kv) = (&mut ku[..w], &mut kv[..w]);
            // (One loop: a copy of a short chain's velocities as a call to
            // memcpy cost more than the copy.)
            for i in 0..w {
                ku[i] = v[i];
                kv[i] = (fl[i] - fr[i] - drag * v[i]) * im[i] + g;
            }
            if !self.drive_acc.is_empty() {
                for i in 0..n {
                    k[n + i] += self.drive_acc[i + 1];
                }
            }
        }
        self.f = f;
        self.counts.rhs_evaluations += 1;
    }
}
