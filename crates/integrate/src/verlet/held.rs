//! Contacts held in the sliding mode inside the step: the candidates, the
//! small box LCP over each run of held contacts and its tridiagonal solve.

use super::{Bound, Verlet};

pub(super) fn solve_held(
    f: &mut [f64],
    n: usize,
    held: &[bool],
    im: &[f64],
    target: impl Fn(usize) -> f64,
    thomas: &mut (Vec<f64>, Vec<f64>),
) {
    crate::held::solve_held_runs(f, n, |c| held[c], im, target, &mut thomas.0, &mut thomas.1);
}

impl<'c> Verlet<'c> {
    /// Lists the contacts among the first `m` that [`Self::hold_sliding`]
    /// must look at: the held ones and the loaded lossy ones whose rate
    /// dδ/dt changed sign over the last step or is about to inside the
    /// coming one (a switch, or the chatter that starts a sliding mode;
    /// marked by the force pass).
    pub(super) fn mark_candidates(&mut self, m: usize) {
        let m = m.min(self.table.k().len());
        self.candidates.clear();
        for c in 0..m {
            if self.held[c] || self.switched[c] {
                self.candidates.push(c);
            }
        }
    }

    /// The sliding mode of the loss law, solved inside the step.
    ///
    /// A contact at dδ/dt ≈ 0 whose neighbours push it so that it would
    /// reload under (1 − ω)F and unload under F is held: its force is the
    /// one between (1 − ω)F and F that brings its rate at the next half step
    /// to zero, v_{n+3/2} = v_{n+1/2} + dt a_{n+1} (the discrete form of the
    /// Filippov condition dδ/dt = 0; one tridiagonal solve per run of held
    /// contacts). Which of the contacts examined are held is the solution
    /// of a box linear complementarity problem: a held contact's force lies
    /// in [(1 − ω)F, F]; one released at the lower bound must not close at
    /// the next half step, one at the upper bound must not open. The matrix
    /// (im_c + im_{c+1} on the diagonal, −im on the off-diagonals) is
    /// positive definite, so the solution is unique; it is found by
    /// flipping the first inconsistent contact at a time (Murty's
    /// least-index rule, finite for such matrices). Releasing contacts one
    /// by one without letting them back would chatter where several
    /// neighbours slide near the lower edge of the interval.
    pub(super) fn hold_sliding(&mut self) {
        let t = self.table;
        let n = self.u.len() - 2;
        let dt = self.dt_us;
        let im = &self.inv_mass;
        let (u, v) = (&self.u, &self.v);
        let f = &mut self.f;
        let rate = |c: usize| v[c] - v[c + 1];
        let hertz = |c: usize| t.loading_force(c, u[c] - u[c + 1] - t.gap_mm()[c]);
        // |dδ/dt| at most half the lanes' sliding test allows
        // (`VerletLanes::detect_sliding`), so that whatever this solve does
        // to a contact, a lane running the same chain has flagged it.
        let near_rest = |c: usize, fc: f64| {
            let keep = t.keep()[c];
            if fc > 0.0 && keep > 0.0 && keep < 1.0 && t.k()[c] > 0.0 {
                dt * (im[c] + im[c + 1]) * (1.0 - keep) / keep * fc
            } else {
                -1.0
            }
        };
        // The relative acceleration of contact c without its own force: its
        // neighbours' forces and, at a wall, the body force.
        let g = self.g;
        // The drag's share at the velocities predicted for t_{n+1} (as in
        // the kick), zero without drag.
        let (a_old, drag_im) = (&self.a, &self.drag_im);
        let drag = |c: usize| {
            if drag_im.is_empty() {
                return 0.0;
            }
            let d = |p: usize| drag_im[p] * (v[p] + 0.5 * dt * a_old[p]);
            d(c + 1) - d(c)
        };
        let drive_acc = &self.drive_acc;
        let driven = |c: usize| {
            if drive_acc.is_empty() {
                0.0
            } else {
                drive_acc[c] - drive_acc[c + 1]
            }
        };
        let extra = |c: usize| crate::held::body_relative_accel(c, n, g) + drag(c) + driven(c);
        let neighbours = |f: &[f64], c: usize| {
            let left = if c > 0 { im[c] * f[c - 1] } else { 0.0 };
            let right = if c < n { im[c + 1] * f[c + 1] } else { 0.0 };
            left + right + extra(c)
        };
        // A held contact's relative acceleration from its own and its
        // neighbours' forces: the one that brings its rate to 0 at the next
        // half step, less the body force's and the drag's share.
        let held_target = |c: usize| -(v[c] - v[c + 1]) / dt - extra(c);
        // The first force this solve changes, in a step that starts with
        // nothing held, must pass the lanes' sliding test (on the forces
        // before the change, as a lane sees them): a lane that never flags
        // stays bit-identical to this run.
        let mut unflagged = cfg!(debug_assertions) && self.lane_like && self.n_held == 0;
        let mut lane_check = |c: usize, f: &[f64]| {
            if std::mem::take(&mut unflagged) {
                let keep = t.keep()[c];
                let gain = 2.0 * dt * (im[c] + im[c + 1]) * (1.0 - keep) / keep;
                let fl = t.law().force(t.k()[c], u[c] - u[c + 1] - t.gap_mm()[c]);
                let left = if c > 0 { im[c] * f[c - 1] } else { 0.0 };
                let right = if c < n { im[c + 1] * f[c + 1] } else { 0.0 };
                let f_rest = (left + right + extra(c)) / (im[c] + im[c + 1]);
                debug_assert!(
                    crate::lanes::may_hold(f[c], rate(c), gain, keep, fl, f_rest),
                    "contact {c}: the held-contact solve changes a force the lanes' sliding test does not flag \
                     (f = {}, rate = {}, F = {fl}, f_rest = {f_rest}, keep = {keep})",
                    f[c],
                    rate(c)
                );
            }
        };
        // Entry: the held force, and the one that holds it at rest, both
        // lie inside the branch interval.
        for &c in &self.candidates {
            if self.held[c] {
                continue;
            }
            let fl = hertz(c);
            let lo = t.keep()[c] * fl;
            let rest = neighbours(f, c);
            let fh = (rest + rate(c) / dt) / (im[c] + im[c + 1]);
            let f_rest = rest / (im[c] + im[c + 1]);
            if (lo..=fl).contains(&f_rest) {
                if (lo..=fl).contains(&fh) {
                    lane_check(c, f);
                    self.held[c] = true;
                    self.hold_entries += 1;
                } else if fh > fl && rate(c) > 0.0 && f[c] < fl && rate(c).abs() <= near_rest(c, f[c]) {
                    // About to slide, still closing: even the loading force
                    // leaves dδ/dt > 0 at the next half step, so the rate's
                    // extrapolated crossing does not happen in this step and
                    // the contact loads (φ = 1; the box LCP's upper bound).
                    // A blended partial unload here would push the rate up
                    // again, and the contact would chatter below the sliding
                    // mode instead of entering it once its rate reaches 0.
                    lane_check(c, f);
                    f[c] = fl;
                }
            } else if f_rest > fl && rate(c) >= 0.0 && f[c] < fl && rate(c) <= near_rest(c, f[c]) {
                // At rest or still closing, and the neighbours' forces now
                // (a held neighbour's among them) compress it even under
                // the loading force: it loads, whatever the extrapolated
                // rate says. It enters the box LCP at its upper bound, so
                // that a joint hold with the neighbour is found where the
                // neighbour's held force changes. (A blended partial unload
                // here pushed the rate up again, step after step, and the
                // contact chattered below the sliding mode it enters
                // together with its neighbour.)
                lane_check(c, f);
                f[c] = fl;
                self.bound[c] = Bound::Upper;
            }
        }
        let bound = &mut self.bound;
        // Ordinary switches (the common case) hold nothing: done.
        if !self.candidates.iter().any(|&c| self.held[c]) {
            for &c in &self.candidates {
                bound[c] = Bound::None;
            }
            self.n_held = 0;
            return;
        }
        let mut solved = false;
        for _round in 0..4 * self.candidates.len() + 8 {
            solve_held(f, n, &self.held, im, held_target, &mut self.thomas);
            let mut flip = None;
            for &c in &self.candidates {
                let fl = hertz(c);
                let lo = t.keep()[c] * fl;
                let inconsistent = if self.held[c] {
                    !(lo..=fl).contains(&f[c])
                } else if bound[c] != Bound::None {
                    // The rate at the next half step with the force at its bound.
                    let w = rate(c) + dt * (neighbours(f, c) - (im[c] + im[c + 1]) * f[c]);
                    let tol = 1e-9 * dt * (im[c] + im[c + 1]) * fl;
                    (bound[c] == Bound::Lower && w > tol) || (bound[c] == Bound::Upper && w < -tol)
                } else {
                    false
                };
                if inconsistent {
                    flip = Some((c, lo, fl));
                    break;
                }
            }
            match flip {
                None => {
                    solved = true;
                    break;
                }
                Some((c, lo, fl)) if self.held[c] => {
                    bound[c] = if f[c] < lo { Bound::Lower } else { Bound::Upper };
                    f[c] = f[c].clamp(lo, fl);
                    self.held[c] = false;
                }
                Some((c, _, _)) => {
                    bound[c] = Bound::None;
                    self.held[c] = true;
                    self.hold_entries += 1;
                }
            }
        }
        if !solved {
            // Murty's rule terminates in exact arithmetic; rounding can make
            // it cycle. Solve once more for the contacts held now and keep
            // their forces inside the branch interval; the outcome counts it.
            solve_held(f, n, &self.held, im, held_target, &mut self.thomas);
            for &c in &self.candidates {
                if self.held[c] {
                    let fl = hertz(c);
                    f[c] = f[c].clamp(t.keep()[c] * fl, fl);
                }
            }
            self.hold_unsolved += 1;
        }
        for &c in &self.candidates {
            bound[c] = Bound::None;
        }
        self.n_held = self.candidates.iter().filter(|&&c| self.held[c]).count();
    }

    /// Steps at which the held-contact solve of the sliding mode did not
    /// converge within its iteration cap (the forces were then clamped into
    /// the branch interval); 0 in a normal run.
    pub fn hold_unsolved(&self) -> u64 {
        self.hold_unsolved
    }
}
