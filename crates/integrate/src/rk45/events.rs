//! Events: what can happen at one (a contact opens or closes, its loss
//! branch switches), the event functions that tell, and their values at a
//! state or a probe of the dense output. The search for them is
//! `search.rs`.

use super::{Branch, Rk45, tableau::dense_at};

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
    pub(super) fn of((theta, contact, w): (f64, usize, usize)) -> Self {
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

/// A contact's event functions as a search holds them: its overlap alone
/// (an elastic chain's search) or [g_touch, g_switch, g_floor] (NaN where
/// a branch has no such function).
pub(super) trait EventValues: Copy {
    /// How many functions (1 or 3).
    const COUNT: usize;
    /// Function `w`.
    fn value(&self, w: usize) -> f64;
    /// The overlap, g_touch.
    fn touch_value(&self) -> f64 {
        self.value(0)
    }
    /// The overlap, to set.
    fn touch(&mut self) -> &mut f64;
}

impl EventValues for f64 {
    const COUNT: usize = 1;
    #[inline(always)]
    fn value(&self, _w: usize) -> f64 {
        *self
    }
    #[inline(always)]
    fn touch(&mut self) -> &mut f64 {
        self
    }
}

impl EventValues for [f64; 3] {
    const COUNT: usize = 3;
    #[inline(always)]
    fn value(&self, w: usize) -> f64 {
        self[w]
    }
    #[inline(always)]
    fn touch(&mut self) -> &mut f64 {
        &mut self[0]
    }
}

impl<'c> Rk45<'c> {
    /// The event functions of contact `c` at state `y` (forces `f`) as the
    /// searches hold them: [`Self::events_at`] for a lossy contact, the
    /// overlap alone for an elastic one (whose switch functions are never
    /// read).
    #[inline]
    pub(super) fn contact_events(&self, y: &[f64], f: &[f64], c: usize) -> [f64; 3] {
        if self.lossy[c] {
            self.events_at(y, f, c)
        } else {
            [self.overlap_of(y, c), f64::NAN, f64::NAN]
        }
    }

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
    #[inline(always)]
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
}
