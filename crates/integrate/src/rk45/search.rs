//! The event search: the earliest point in an accepted step where a
//! contact opens or closes or its loss branch switches, found on the dense
//! output (probes at θ = 1/4 … 1, then Illinois root finding). One search,
//! generic over which event functions the chain's branches need (`Touch`,
//! `Switch`, `Slide`), with a bound on the dense output as its prefilter
//! (`prefilter.rs`) that rules out events before the probes run.

use super::{
    At, Rk45,
    events::{EVENT_PROBES, Event, EventValues},
};

/// Whether event function `w` crosses between the values `a` and `b` at
/// two probes: the overlap (w = 0) changes sign, a switch function goes
/// from > 0 to ≤ 0 (never with a NaN).
#[inline(always)]
fn crosses(w: usize, a: f64, b: f64) -> bool {
    if w == 0 { a * b < 0.0 } else { (a > 0.0) & (b <= 0.0) }
}

/// Whether any event function of a contact crosses between two probes
/// while it touches (its overlap exceeds `d_tiny` at one of them); an
/// elastic contact has only its overlap's. Branch-free.
#[inline(always)]
fn any_crossing<G: EventValues>(a: &G, b: &G, lossy: bool, d_tiny: f64) -> bool {
    let touching = a.touch_value().max(b.touch_value()) > d_tiny;
    let mut any = crosses(0, a.value(0), b.value(0));
    for w in 1..G::COUNT {
        any |= lossy & crosses(w, a.value(w), b.value(w));
    }
    touching & any
}

/// One kind of event search: which event functions it evaluates and how
/// ([`Rk45::search`] is the search itself).
trait Search {
    /// A contact's event functions.
    type G: EventValues;
    /// Whether the prefilter rules out every event (undriven chains).
    fn prefilter(s: &Rk45) -> bool;
    /// The search's buffers (start values, probe values), N + 1 long.
    fn take(s: &mut Rk45) -> [Vec<Self::G>; 2];
    /// Gives them back.
    fn put(s: &mut Rk45, bufs: [Vec<Self::G>; 2]);
    /// The last contact searched (the others' entries are not written).
    fn last(s: &Rk45) -> usize;
    /// The functions at the step's start (`f`: force scratch).
    fn start(s: &mut Rk45, f: &mut [f64], out: &mut [Self::G]);
    /// The dense output at θ = `th` into `y_dense` and the functions there.
    fn probe(s: &mut Rk45, th: f64, f: &mut [f64], out: &mut [Self::G]);
    /// Contact `c`'s functions at the dense state (and forces `f`) that a
    /// bisection left.
    fn again(s: &Rk45, f: &[f64], c: usize) -> Self::G;
}

/// No contact is lossy or sliding: the only events are contacts closing
/// and opening, and only the dense output's positions are needed.
struct Touch;

/// Some contact is lossy, none slides: overlaps and the loss branches'
/// switch functions (rates), from the state alone.
struct Switch;

/// Some contact slides: its functions need the forces, and forming them
/// may widen the window, so every contact is searched.
struct Slide;

impl Search for Touch {
    type G = f64;
    #[inline(always)]
    fn prefilter(s: &Rk45) -> bool {
        s.probes_see_nothing::<false>()
    }
    fn take(s: &mut Rk45) -> [Vec<f64>; 2] {
        std::mem::take(&mut s.overlap_scratch)
    }
    fn put(s: &mut Rk45, bufs: [Vec<f64>; 2]) {
        s.overlap_scratch = bufs;
    }
    fn last(s: &Rk45) -> usize {
        s.window.live
    }
    #[inline(always)]
    fn start(s: &mut Rk45, _f: &mut [f64], out: &mut [f64]) {
        s.overlaps(&s.y, out);
    }
    #[inline(always)]
    fn probe(s: &mut Rk45, th: f64, _f: &mut [f64], out: &mut [f64]) {
        s.probe_overlaps(th, out);
    }
    #[inline(always)]
    fn again(s: &Rk45, _f: &[f64], c: usize) -> f64 {
        s.overlap_of(&s.y_dense, c)
    }
}

/// The three-function searches' buffers.
fn take_events(s: &mut Rk45) -> [Vec<[f64; 3]>; 2] {
    [std::mem::take(&mut s.events_scratch), std::mem::take(&mut s.events_now)]
}

fn put_events(s: &mut Rk45, [prev, now]: [Vec<[f64; 3]>; 2]) {
    s.events_scratch = prev;
    s.events_now = now;
}

impl Search for Switch {
    type G = [f64; 3];
    #[inline(always)]
    fn prefilter(s: &Rk45) -> bool {
        s.probes_see_nothing::<true>()
    }
    fn take(s: &mut Rk45) -> [Vec<[f64; 3]>; 2] {
        take_events(s)
    }
    fn put(s: &mut Rk45, bufs: [Vec<[f64; 3]>; 2]) {
        put_events(s, bufs)
    }
    fn last(s: &Rk45) -> usize {
        s.window.live
    }
    #[inline(always)]
    fn start(s: &mut Rk45, _f: &mut [f64], out: &mut [[f64; 3]]) {
        s.switch_events(&s.y, out);
    }
    #[inline(always)]
    fn probe(s: &mut Rk45, th: f64, _f: &mut [f64], out: &mut [[f64; 3]]) {
        s.dense_state(th);
        s.switch_events(&s.y_dense, out);
    }
    #[inline(always)]
    fn again(s: &Rk45, f: &[f64], c: usize) -> [f64; 3] {
        s.contact_events(&s.y_dense, f, c)
    }
}

impl Search for Slide {
    type G = [f64; 3];
    fn prefilter(_s: &Rk45) -> bool {
        false
    }
    fn take(s: &mut Rk45) -> [Vec<[f64; 3]>; 2] {
        take_events(s)
    }
    fn put(s: &mut Rk45, bufs: [Vec<[f64; 3]>; 2]) {
        put_events(s, bufs)
    }
    fn last(s: &Rk45) -> usize {
        s.n
    }
    #[inline(always)]
    fn start(s: &mut Rk45, f: &mut [f64], out: &mut [[f64; 3]]) {
        s.forces(At::State, f);
        for c in 0..=s.n {
            if s.active[c] {
                out[c] = s.contact_events(&s.y, f, c);
            }
        }
    }
    #[inline(always)]
    fn probe(s: &mut Rk45, th: f64, f: &mut [f64], out: &mut [[f64; 3]]) {
        s.dense_state(th);
        s.forces(At::Dense, f);
        for c in 0..=s.n {
            if s.active[c] {
                out[c] = s.contact_events(&s.y_dense, f, c);
            }
        }
    }
    #[inline(always)]
    fn again(s: &Rk45, f: &[f64], c: usize) -> [f64; 3] {
        s.contact_events(&s.y_dense, f, c)
    }
}

impl<'c> Rk45<'c> {
    /// Finds the earliest event in the accepted trial step (dense output
    /// prepared): one search ([`Self::search`]) through the event
    /// functions the chain's branches need.
    #[inline(always)]
    pub(super) fn locate(&mut self) -> Option<Event> {
        if self.any_sliding() {
            self.search::<Slide>()
        } else if self.any_lossy {
            self.search::<Switch>()
        } else {
            self.search::<Touch>()
        }
    }

    /// The event search: the event functions at the step's start and at
    /// each probe in turn; at the first probe where one crosses (one
    /// branch-free pass tells; most probes see none), the root of each
    /// crossing function in the probe interval, the earliest of which is
    /// the event. Overlaps that never exceed d_tiny (the doubly
    /// exponential precursor ahead of the pulse) carry no event. Without a
    /// sliding contact or a drive, the prefilter
    /// ([`Self::probes_see_nothing`]) first rules out steps where no probe
    /// can see one (builds with debug assertions run the probes anyway and
    /// check the bound against them).
    #[inline(always)]
    fn search<S: Search>(&mut self) -> Option<Event> {
        let nothing = self.driver.is_none() && S::prefilter(self);
        if nothing && !cfg!(debug_assertions) {
            return None;
        }
        let mut f_buf = std::mem::take(&mut self.f_scratch);
        self.clock(self.t, false);
        let [mut prev, mut now] = S::take(self);
        S::start(self, &mut f_buf, &mut prev);
        // A start within d_tiny of 0 takes the sign after the contact's
        // last event.
        for (c, p) in prev.iter_mut().enumerate() {
            if self.side[c] != 0.0 && p.touch().abs() < self.d_tiny {
                *p.touch() = self.side[c] * self.d_tiny * 1e-3;
            }
        }
        // (Only the searched contacts' entries are read: see `S::last`.)
        let last = S::last(self);
        let mut prev_th = 0.0;
        let mut found: Option<(f64, usize, usize)> = None;
        for &th in &EVENT_PROBES {
            S::probe(self, th, &mut f_buf, &mut now);
            let d_tiny = self.d_tiny;
            let hit = prev[..=last]
                .iter()
                .zip(&now[..=last])
                .zip(self.active[..=last].iter().zip(&self.lossy[..=last]))
                .fold(false, |hit, ((a, b), (&on, &lossy))| {
                    hit | (on & any_crossing(a, b, lossy, d_tiny))
                });
            if !hit {
                std::mem::swap(&mut prev, &mut now);
                prev_th = th;
                continue;
            }
            debug_assert!(
                !nothing,
                "the probe bound passed a step whose probe at θ = {th} sees an event"
            );
            let mut bisected = false;
            for c in 0..=last {
                if !self.active[c] {
                    continue;
                }
                // (After a bisection the later contacts read the dense
                // state it left.)
                let b = if bisected { S::again(self, &f_buf, c) } else { now[c] };
                let a = prev[c];
                if a.touch_value().max(b.touch_value()) > self.d_tiny {
                    for w in 0..S::G::COUNT {
                        if (w == 0 || self.lossy[c]) && crosses(w, a.value(w), b.value(w)) {
                            let root = self.bisect(prev_th, th, c, w, a.value(w), &mut f_buf);
                            bisected = true;
                            if found.is_none_or(|(t0, _, _)| root < t0) {
                                found = Some((root, c, w));
                            }
                        }
                    }
                }
                prev[c] = b;
            }
            if found.is_some() {
                break;
            }
            prev_th = th;
        }
        self.f_scratch = f_buf;
        S::put(self, [prev, now]);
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
