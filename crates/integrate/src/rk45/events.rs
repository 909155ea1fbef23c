//! Event location: the earliest point in an accepted step where a contact
//! opens or closes or its loss branch switches, found on the dense output
//! (probes at θ = 1/4 … 1, then Illinois root finding), with a bound on the
//! dense output as a prefilter that rules out events before the probes run.

use super::{At, Branch, Rk45, tableau::dense_at};

/// What happens at an event: which of a contact's event functions
/// [g_touch, g_switch, g_floor] crosses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(super) enum EventKind {
    /// The overlap δ crosses 0 (g_touch = δ): the contact opens or closes.
    Touch,
    /// The branch's switch function crosses from > 0 to ≤ 0: a loading
    /// contact reaches maximum compression (g = dδ/dt) and unloads or
    /// slides, an unloading one turns (g = −dδ/dt) and reloads or slides,
    /// a sliding one's held force reaches the loading force F
    /// (g = F − F_held) and leaves to loading.
    Switch,
    /// A sliding contact's held force falls to the unloading force
    /// (g = F_held − (1 − ω)F): it leaves to unloading.
    SlideFloor,
}

impl EventKind {
    /// The kind whose event function has index `w` in a contact's
    /// [g_touch, g_switch, g_floor].
    pub(super) fn of_index(w: usize) -> Self {
        match w {
            0 => EventKind::Touch,
            1 => EventKind::Switch,
            _ => EventKind::SlideFloor,
        }
    }
}

/// An event located inside an accepted step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Event {
    /// Where in the step, as a fraction θ ∈ (0, 1] of it.
    pub(super) theta: f64,
    /// The contact (0…N).
    pub(super) contact: usize,
    /// What happens there.
    pub(super) kind: EventKind,
}

impl Event {
    fn of((theta, contact, w): (f64, usize, usize)) -> Self {
        Event {
            theta,
            contact,
            kind: EventKind::of_index(w),
        }
    }
}

/// Where the event search evaluates the event functions in an accepted
/// step, as fractions of it.
pub(super) const EVENT_PROBES: [f64; 4] = [0.25, 0.5, 0.75, 1.0];

impl<'c> Rk45<'c> {
    /// Event functions of contact c at state y: (g_open, g_switch, g_switch2).
    /// Switch functions are arranged so that the event is a + → − crossing.
    #[inline]
    pub(super) fn events_at(&self, y: &[f64], f: &[f64], c: usize) -> [f64; 3] {
        let d = self.overlap_of(y, c);
        let r = self.rate_of(y, c);
        match self.branch[c] {
            Branch::Loading | Branch::Open => [d, r, f64::NAN],
            Branch::Unloading => [d, -r, f64::NAN],
            Branch::Sliding => {
                let fl = self.table.loading_force(c, d);
                [d, fl - f[c], f[c] - self.table.keep()[c] * fl]
            }
        }
    }

    /// Finds the earliest event in the accepted trial step (dense output
    /// prepared). Returns (θ, contact, which function).
    pub(super) fn locate(&mut self) -> Option<Event> {
        let n = self.n;
        let sliding = self.any_sliding();
        if !sliding && !self.any_lossy {
            return self.locate_contacts();
        }
        // (Builds with debug assertions run the probes anyway and check the
        // bound against them.)
        let nothing = !sliding && self.driver.is_none() && self.probes_see_nothing::<true>();
        if nothing && !cfg!(debug_assertions) {
            return None;
        }
        let mut f_buf = std::mem::take(&mut self.f_scratch);
        self.clock(self.t, false);
        if sliding {
            self.forces(At::State, &mut f_buf);
        }
        // (Only active contacts are searched; the others' entries are not read.)
        let mut prev = std::mem::take(&mut self.events_scratch);
        // An elastic contact has only its opening/closing event: its switch
        // functions are never read, so only the overlap is evaluated.
        let events = |s: &Self, y: &[f64], f: &[f64], c: usize| {
            if s.lossy[c] {
                s.events_at(y, f, c)
            } else {
                [s.overlap_of(y, c), f64::NAN, f64::NAN]
            }
        };
        if sliding {
            for c in 0..=n {
                if self.active[c] {
                    prev[c] = events(self, &self.y, &f_buf, c);
                }
            }
        } else {
            self.switch_events(&self.y, &mut prev);
        }
        for (c, p) in prev.iter_mut().enumerate() {
            if self.side[c] != 0.0 && p[0].abs() < self.d_tiny {
                p[0] = self.side[c] * self.d_tiny * 1e-3;
            }
        }
        // (Without a sliding contact no force is formed here and the window
        // stays put: its contacts alone can cross. A sliding contact's
        // search forms forces, which may widen it: every contact then.)
        let hi = if sliding { n } else { self.window.live };
        let mut prev_th = 0.0;
        let mut found: Option<(f64, usize, usize)> = None;
        for &th in &EVENT_PROBES {
            self.dense_state(th);
            if sliding {
                self.forces(At::Dense, &mut f_buf);
            } else {
                // Without a sliding contact: every contact's event functions
                // through slices, and one test whether any crosses (the
                // tests of the loop below); most probes see none.
                let mut now = std::mem::take(&mut self.events_now);
                self.switch_events(&self.y_dense, &mut now);
                let d_tiny = self.d_tiny;
                let hit = (0..=hi).fold(false, |hit, c| {
                    let (a, b) = (prev[c], now[c]);
                    let touching = a[0].max(b[0]) > d_tiny;
                    let closes = a[0] * b[0] < 0.0;
                    let switches = self.lossy[c] & (a[1] > 0.0) & (b[1] <= 0.0);
                    hit | (self.active[c] & touching & (closes | switches))
                });
                if !hit {
                    std::mem::swap(&mut prev, &mut now);
                    self.events_now = now;
                    prev_th = th;
                    continue;
                }
                debug_assert!(
                    !nothing,
                    "the probe bound passed a step whose probe at θ = {th} sees an event"
                );
                self.events_now = now;
            }
            for c in 0..=hi {
                if !self.active[c] {
                    continue;
                }
                let g = events(self, &self.y_dense, &f_buf, c);
                // Overlaps that never exceed d_tiny (the doubly exponential
                // precursor ahead of the pulse) carry no force worth an event.
                let touching = prev[c][0].max(g[0]) > self.d_tiny;
                for w in 0..3 {
                    let (a, b) = (prev[c][w], g[w]);
                    if a.is_nan() || b.is_nan() || !touching || (w > 0 && !self.lossy[c]) {
                        continue;
                    }
                    let crossed = if w == 0 { a * b < 0.0 } else { a > 0.0 && b <= 0.0 };
                    if crossed {
                        let root = self.bisect(prev_th, th, c, w, a, &mut f_buf);
                        if found.is_none_or(|(t0, _, _)| root < t0) {
                            found = Some((root, c, w));
                        }
                    }
                }
                prev[c] = g;
            }
            if found.is_some() {
                break;
            }
            prev_th = th;
        }
        self.f_scratch = f_buf;
        self.events_scratch = prev;
        found.map(Event::of)
    }

    /// The event functions of every contact at `y` when none slides, as
    /// `locate` forms them (`events_at` for a lossy contact, the overlap
    /// alone for an elastic one), through plain slices.
    pub(super) fn switch_events(&self, y: &[f64], out: &mut [[f64; 3]]) {
        let n = self.n;
        // (The window's contacts; the rest are not written.)
        let w = self.window.live;
        let (u, v) = (&y[..n], &y[n..2 * n]);
        let gap = &self.table.gap_mm()[..=n];
        let (w0, w1) = (self.walls[0], self.walls[1]);
        let (lossy, branch, out) = (&self.lossy[..=n], &self.branch[..=n], &mut out[..=n]);
        for c in 0..=w {
            let (ul, vl) = if c == 0 {
                (w0.u_mm, w0.v_mm_per_us)
            } else {
                (u[c - 1], v[c - 1])
            };
            let (ur, vr) = if c == n {
                (w1.u_mm, w1.v_mm_per_us)
            } else {
                (u[c], v[c])
            };
            let (d, r) = (ul - ur - gap[c], vl - vr);
            let g = if !lossy[c] {
                f64::NAN
            } else if branch[c] == Branch::Unloading {
                -r
            } else {
                r
            };
            out[c] = [d, g, f64::NAN];
        }
    }

    /// The dense output's positions at θ = `th` into `y_dense` and the
    /// window's overlaps from them into `out`, in one pass: what
    /// `dense_prefix(th, N)` and `overlaps` leave, by the same operations.
    pub(super) fn probe_overlaps(&mut self, th: f64, out: &mut [f64]) {
        if self.driver.is_some() {
            // (The walls move with the clock `dense_prefix` sets.)
            self.dense_prefix(th, self.n);
            self.overlaps(&self.y_dense, out);
            return;
        }
        let (n, w) = (self.n, self.window.live);
        let r = self.rcont.each_ref().map(|x| &x.as_slice()[..n]);
        let gap = &self.table.gap_mm()[..=n];
        let (yd, out) = (&mut self.y_dense.as_mut_slice()[..n], &mut out[..=n]);
        let mut left = self.walls[0].u_mm;
        for i in 0..w {
            let u = dense_at(&r, th, i);
            yd[i] = u;
            out[i] = left - u - gap[i];
            left = u;
        }
        // The window's edge contact (the wall's when the window is the
        // chain): past the window the positions are the state's.
        out[w] = if w == n {
            left - self.walls[1].u_mm - gap[n]
        } else {
            left - yd[w] - gap[w]
        };
    }

    /// [`Self::locate`] when no contact is lossy or sliding: the only events
    /// are contacts closing and opening, and only the positions of the
    /// dense output are needed (the same overlaps, probes and crossings as
    /// the general search).
    pub(super) fn locate_contacts(&mut self) -> Option<Event> {
        self.clock(self.t, false);
        let [mut prev, mut now] = std::mem::take(&mut self.overlap_scratch);
        self.overlaps(&self.y, &mut prev);
        // (Builds with debug assertions, the tests', run the probes anyway
        // and check the bound against them.)
        let nothing = self.driver.is_none() && self.probes_see_nothing::<false>();
        if nothing && !cfg!(debug_assertions) {
            self.overlap_scratch = [prev, now];
            return None;
        }
        for (c, p) in prev.iter_mut().enumerate() {
            if self.side[c] != 0.0 && p.abs() < self.d_tiny {
                *p = self.side[c] * self.d_tiny * 1e-3;
            }
        }
        let mut prev_th = 0.0;
        let mut found: Option<(f64, usize, usize)> = None;
        for &th in &EVENT_PROBES {
            self.probe_overlaps(th, &mut now);
            // Most probes see no crossing: one branch-free pass tells, and
            // the probe's overlaps become the next one's start.
            let d_tiny = self.d_tiny;
            // (The window's contacts: the others' overlaps do not move.)
            let w = self.window.live;
            let hit = prev[..=w]
                .iter()
                .zip(&now[..=w])
                .zip(&self.active[..=w])
                .fold(false, |hit, ((&a, &b), &on)| {
                    hit | (on & (a.max(b) > d_tiny) & (a * b < 0.0))
                });
            if !hit {
                std::mem::swap(&mut prev, &mut now);
                prev_th = th;
                continue;
            }
            debug_assert!(
                !nothing,
                "the probe bound passed a step whose probe at θ = {th} sees a crossing"
            );
            let mut bisected = false;
            for c in 0..=w {
                if !self.active[c] {
                    continue;
                }
                // (After a bisection the later contacts read the state it
                // left, as in `locate`.)
                let b = if bisected {
                    self.overlap_of(&self.y_dense, c)
                } else {
                    now[c]
                };
                let a = prev[c];
                // (As in `locate`: the precursor's overlaps below d_tiny
                // carry no event.)
                if a.max(b) > self.d_tiny && a * b < 0.0 {
                    let mut f_buf = std::mem::take(&mut self.f_scratch);
                    let root = self.bisect(prev_th, th, c, 0, a, &mut f_buf);
                    self.f_scratch = f_buf;
                    bisected = true;
                    if found.is_none_or(|(t0, _, _)| root < t0) {
                        found = Some((root, c, 0));
                    }
                }
                prev[c] = b;
            }
            if found.is_some() {
                break;
            }
            prev_th = th;
        }
        self.overlap_scratch = [prev, now];
        found.map(Event::of)
    }

    /// The first root of event function `w` of contact `c` on the dense
    /// output in (lo, hi], where g(lo) = `g_lo` and the crossing is known:
    /// Illinois (modified regula falsi), falling back to bisection, to a
    /// bracket of 1e-14 of the step.
    pub(super) fn bisect(&mut self, mut lo: f64, mut hi: f64, c: usize, w: usize, g_lo: f64, f_buf: &mut [f64]) -> f64 {
        let sliding = self.any_sliding();
        // (The elastic search reads the positions alone; the general one
        // goes on reading the whole dense state bisection leaves behind.)
        let positions_only = w == 0 && !sliding && !self.any_lossy;
        let eval = |s: &mut Self, th: f64, f_buf: &mut [f64]| {
            if positions_only {
                s.dense_prefix(th, s.n);
                return s.overlap_of(&s.y_dense, c);
            }
            s.dense_state(th);
            if sliding {
                s.forces(At::Dense, f_buf);
            }
            s.events_at(&s.y_dense, f_buf, c)[w]
        };
        // For switch functions the crossing is + → ≤ 0; map g so that the
        // "before" side is positive in both cases.
        let sign = if w == 0 && g_lo < 0.0 { -1.0 } else { 1.0 };
        let mut ga = sign * g_lo;
        let mut gb = sign * eval(self, hi, f_buf);
        let mut side = 0i8;
        for it in 0..200 {
            if hi - lo < 1e-14 {
                break;
            }
            let mid = if it % 4 == 3 || !(ga > 0.0 && gb <= 0.0) || ga == gb {
                0.5 * (lo + hi)
            } else {
                (lo * gb - hi * ga) / (gb - ga)
            };
            let mid = mid.clamp(lo + 0.01 * (hi - lo), hi - 0.01 * (hi - lo));
            let g = sign * eval(self, mid, f_buf);
            if g > 0.0 {
                lo = mid;
                ga = g;
                if side == -1 {
                    gb *= 0.5;
                }
                side = -1;
            } else {
                hi = mid;
                gb = g;
                if side == 1 {
                    ga *= 0.5;
                }
                side = 1;
            }
        }
        hi
    }
}
