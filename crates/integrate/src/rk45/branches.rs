//! The loss branch of each contact (Doney & Sen, Eq. 5) and the Filippov
//! sliding mode: switching at located events, settling the branches after
//! a step, and detecting a switch missed inside one.

use super::{At, Branch, Rk45, events::EventKind};
use crate::{Error, Result};

/// Relative margin below which a branch is not called inconsistent at a
/// step's end ([`Rk45::settle`]); at loose tolerances the margin is
/// 100 × max(rtol, atol), the accuracy to which switches are located.
const SETTLE_MARGIN: f64 = 1e-9;

/// Times a step is redone shorter for a branch found inconsistent at its
/// end ([`Rk45Counts::retried`]) before the branch is settled there instead.
pub(super) const MAX_RETRIES: u32 = 8;

impl<'c> Rk45<'c> {
    pub(super) fn any_sliding(&self) -> bool {
        debug_assert_eq!(self.n_sliding > 0, self.branch.contains(&Branch::Sliding));
        self.n_sliding > 0
    }

    /// Relative acceleration of contact c at the current state if it were
    /// on `trial` (others unchanged).
    pub(super) fn relative_accel(&mut self, c: usize, trial: Branch) -> f64 {
        let saved = self.branch[c];
        // (Neither is the sliding branch: the sliding count holds.)
        debug_assert!(saved != Branch::Sliding && trial != Branch::Sliding);
        self.branch[c] = trial;
        self.clock(self.t, false);
        let mut f = std::mem::take(&mut self.f_scratch);
        self.forces(At::State, &mut f);
        self.branch[c] = saved;
        let im = &self.inv_mass_p;
        let a = |p: usize| {
            if p == 0 || p == self.n + 1 {
                self.driven_accel(p)
            } else {
                (f[p - 1] - f[p] - self.drag * self.v_of(&self.y, p)) * im[p] + self.g + self.driven_accel(p)
            }
        };
        let r = a(c) - a(c + 1);
        self.f_scratch = f;
        r
    }

    /// The rate |dδ/dt| of contact `c` at `y` below which it counts as zero:
    /// events are located to the dense output's accuracy, so a rate that
    /// small is at a located switch.
    pub(super) fn rate_tol(&self, y: &[f64], c: usize) -> f64 {
        let margin = SETTLE_MARGIN.max(100.0 * self.settings.rtol.max(self.settings.atol));
        let v_abs = self.v_of(y, c).abs().max(self.v_of(y, c + 1).abs());
        margin * (self.scale[self.n] + v_abs)
    }

    pub(super) fn switch(&mut self, c: usize, kind: EventKind) {
        self.clock(self.t, false);
        if kind == EventKind::Touch {
            self.counts.open_close_events += 1;
            // A contact that closes is loading; one that opens carries no
            // force and waits on loading, the branch it closes on. (An open
            // contact left on unloading would load at (1 − ω)F if its close
            // fell inside the event tolerance and was not located.)
            let r = self.rate_of(&self.y, c);
            self.set_branch(c, Branch::Loading);
            self.side[c] = if r >= 0.0 { 1.0 } else { -1.0 };
            return;
        }
        let d = self.overlap_of(&self.y, c);
        // Sliding is entered only at dδ/dt ≈ 0: a branch found wrong with a
        // rate of the wrong sign well beyond the event tolerance (a switch
        // that was missed) goes straight to the other branch.
        let at_rest = self.rate_of(&self.y, c).abs() <= self.rate_tol(&self.y, c);
        let new = match (self.branch[c], kind) {
            (Branch::Loading | Branch::Open, _) => {
                self.counts.unload_events += 1;
                if d > 0.0 && at_rest && self.relative_accel(c, Branch::Unloading) >= 0.0 {
                    self.counts.slide_events += 1;
                    Branch::Sliding
                } else {
                    Branch::Unloading
                }
            }
            (Branch::Unloading, _) => {
                self.counts.reload_events += 1;
                if d > 0.0 && at_rest && self.relative_accel(c, Branch::Loading) <= 0.0 {
                    self.counts.slide_events += 1;
                    Branch::Sliding
                } else {
                    Branch::Loading
                }
            }
            (Branch::Sliding, EventKind::Switch) => {
                self.counts.slide_exit_events += 1;
                Branch::Loading
            }
            (Branch::Sliding, _) => {
                self.counts.slide_exit_events += 1;
                Branch::Unloading
            }
        };
        self.set_branch(c, new);
    }

    /// Puts contact `c` on branch `b`, keeping the sliding count.
    pub(super) fn set_branch(&mut self, c: usize, b: Branch) {
        let was = std::mem::replace(&mut self.branch[c], b) == Branch::Sliding;
        let is = b == Branch::Sliding;
        self.n_sliding = self.n_sliding + usize::from(is) - usize::from(was);
    }

    /// Makes every contact's branch consistent with the state after a step:
    /// a sliding contact whose force left [(1 − ω)F, F] exits, a loading
    /// contact that is separating and decelerating under F unloads (or
    /// slides), an unloading one that is closing and accelerating under
    /// (1 − ω)F reloads (or slides). Returns whether anything changed.
    ///
    /// # Errors
    ///
    /// [`Error::Unsettled`] when the branches still disagree with the state
    /// after 2(N + 1) changes (each contact can change at most twice for one
    /// consistent assignment).
    pub(super) fn settle(&mut self) -> Result<bool> {
        let n = self.n;
        let mut changed = false;
        for _round in 0..=2 * (n + 1) {
            let Some((c, kind)) = self.inconsistent(false) else {
                return Ok(changed);
            };
            self.counts.settled += 1;
            self.switch(c, kind);
            changed = true;
        }
        match self.inconsistent(false) {
            None => Ok(changed),
            Some((c, _)) => Err(Error::Unsettled {
                t_us: self.t,
                contact: c,
                changes: 2 * (n + 1) + 1,
            }),
        }
    }

    /// The first contact whose branch is inconsistent with the state (`y`,
    /// or the trial step's end `y_new`), and the switch that fixes it.
    pub(super) fn inconsistent(&mut self, at_trial_end: bool) -> Option<(usize, EventKind)> {
        let n = self.n;
        let margin = SETTLE_MARGIN.max(100.0 * self.settings.rtol.max(self.settings.atol));
        if at_trial_end {
            self.clock(self.t + self.h_trial, true);
        } else {
            self.clock(self.t, false);
        }
        // Only a sliding contact, or one whose rate has the wrong sign for
        // its branch, can be inconsistent (both tests below need s · r < 0):
        // without one, neither the forces nor the margins are needed.
        {
            let y = if at_trial_end { &self.y_new } else { &self.y };
            let mut ev = std::mem::take(&mut self.events_now);
            self.switch_events(y, &mut ev);
            // (The switch function is the rate signed for the branch: < 0
            // when it is the wrong sign; NaN for elastic contacts.)
            let d_tiny = self.d_tiny;
            let suspect = (0..=self.window.live).fold(false, |any, c| {
                let [d, g, _] = ev[c];
                let wrong = (self.branch[c] == Branch::Sliding) | (g < 0.0);
                any | (self.lossy[c] & self.active[c] & wrong & !(d <= d_tiny))
            });
            self.events_now = ev;
            if !suspect {
                return None;
            }
        }
        let mut f = std::mem::take(&mut self.f_scratch);
        {
            let at = if at_trial_end { At::TrialEnd } else { At::State };
            self.forces(at, &mut f);
            let y = self.at(at);
            let mut fix: Option<(usize, EventKind)> = None;
            for c in 0..=n {
                if !self.lossy[c] || !self.active[c] {
                    continue;
                }
                let d = self.overlap_of(y, c);
                if d <= self.d_tiny {
                    continue;
                }
                let fl = self.table.loading_force(c, d);
                // Rounding-level violations at a switch point are not
                // inconsistencies; these margins are far below rtol.
                let tol = margin * fl;
                match self.branch[c] {
                    Branch::Sliding => {
                        if f[c] > fl + tol {
                            fix = Some((c, EventKind::Switch));
                        } else if f[c] < self.table.keep()[c] * fl - tol {
                            fix = Some((c, EventKind::SlideFloor));
                        }
                    }
                    Branch::Loading | Branch::Unloading | Branch::Open => {
                        let r = self.rate_of(y, c);
                        let im = &self.inv_mass_p;
                        let acc = |p: usize| {
                            if p == 0 || p == n + 1 {
                                self.driven_accel(p)
                            } else {
                                (f[p - 1] - f[p] - self.drag * self.v_of(y, p)) * im[p] + self.g + self.driven_accel(p)
                            }
                        };
                        let ra = acc(c) - acc(c + 1);
                        // Margins on the scale of the terms that make up the
                        // rate and the relative acceleration, not of their
                        // (possibly cancelling) sums.
                        let fc = |k: usize| if k <= n { f[k].abs() } else { 0.0 };
                        let eps_a =
                            SETTLE_MARGIN * ((fc(c.wrapping_sub(1)) + fc(c)) * im[c] + (fc(c) + fc(c + 1)) * im[c + 1]);
                        let eps_r = self.rate_tol(y, c);
                        let s = if self.branch[c] == Branch::Unloading { -1.0 } else { 1.0 };
                        // Loading needs dδ/dt ≥ 0, unloading ≤ 0; at dδ/dt ≈ 0
                        // the relative acceleration decides.
                        if s * r < -eps_r || (s * r < 0.0 && s * ra < -eps_a) {
                            fix = Some((c, EventKind::Switch));
                        }
                    }
                }
                if fix.is_some() {
                    break;
                }
            }
            self.f_scratch = f;
            fix
        }
    }

    /// How far contact `c`'s state (`y`, or the trial step's end) is from
    /// its branch: the rate of the wrong sign for loading and unloading, the
    /// force outside [(1 − ω)F, F] (relative to the rate scale) for sliding.
    /// A violation that grew over a step is a crossing missed inside it; one
    /// that did not was already there and is settled, not retried.
    pub(super) fn violation(&mut self, at_trial_end: bool, c: usize) -> f64 {
        if at_trial_end {
            self.clock(self.t + self.h_trial, true);
        } else {
            self.clock(self.t, false);
        }
        let at = if at_trial_end { At::TrialEnd } else { At::State };
        let y = self.at(at);
        match self.branch[c] {
            Branch::Loading | Branch::Open => (-self.rate_of(y, c)).max(0.0),
            Branch::Unloading => self.rate_of(y, c).max(0.0),
            Branch::Sliding => {
                let mut f = std::mem::take(&mut self.f_scratch);
                self.forces(at, &mut f);
                let y = self.at(at);
                let fl = self.table.loading_force(c, self.overlap_of(y, c));
                let out = (f[c] - fl).max(self.table.keep()[c] * fl - f[c]).max(0.0);
                self.f_scratch = f;
                if fl > 0.0 { out / fl } else { 0.0 }
            }
        }
    }
}
