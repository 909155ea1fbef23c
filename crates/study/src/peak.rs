//! Locating first peaks between samples.
//!
//! A signal y(t) is sampled with its derivative ẏ(t) at every step. Between
//! two samples the cubic Hermite interpolant through (y, ẏ) at both ends is
//! fourth-order accurate, so a peak is located at the root of the
//! interpolant's derivative, never at "the largest sample".

/// One sample of a signal: time (µs), value and time derivative.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Time, µs.
    pub t: f64,
    /// Value.
    pub y: f64,
    /// Time derivative dy/dt.
    pub dy: f64,
}

/// A located maximum.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Peak {
    /// Time of the maximum, µs.
    pub t_us: f64,
    /// Value of the signal at the maximum.
    pub value: f64,
}

/// The cubic Hermite interpolant between samples `a` and `b`.
#[derive(Clone, Copy, Debug)]
pub struct Hermite {
    t0: f64,
    h: f64,
    c: [f64; 4],
}

impl Hermite {
    /// The interpolant on [a.t, b.t].
    pub fn new(a: Sample, b: Sample) -> Self {
        let h = b.t - a.t;
        let c2 = 3.0 * (b.y - a.y) - h * (2.0 * a.dy + b.dy);
        let c3 = 2.0 * (a.y - b.y) + h * (a.dy + b.dy);
        Hermite {
            t0: a.t,
            h,
            c: [a.y, h * a.dy, c2, c3],
        }
    }
    /// Value at s ∈ [0, 1] (t = t0 + s h).
    pub fn value(&self, s: f64) -> f64 {
        let c = &self.c;
        c[0] + s * (c[1] + s * (c[2] + s * c[3]))
    }
    /// d/ds of the interpolant.
    pub fn slope(&self, s: f64) -> f64 {
        let c = &self.c;
        c[1] + s * (2.0 * c[2] + s * 3.0 * c[3])
    }
    /// Time at s.
    pub fn time(&self, s: f64) -> f64 {
        self.t0 + s * self.h
    }
    /// The first s in [0, 1] where the slope falls from > 0 to ≤ 0, given
    /// slope(0) > 0 ≥ slope(1).
    pub fn first_maximum(&self) -> f64 {
        let (a, b, c) = (3.0 * self.c[3], 2.0 * self.c[2], self.c[1]);
        let scale = a.abs() + b.abs() + c.abs();
        let mut best = None;
        if a.abs() <= 1e-12 * scale {
            if b != 0.0 {
                best = Some(-c / b);
            }
        } else {
            let disc = b * b - 4.0 * a * c;
            if disc >= 0.0 {
                let q = -0.5 * (b + b.signum() * disc.sqrt());
                let r1 = q / a;
                let r2 = if q != 0.0 { c / q } else { r1 };
                for r in [r1, r2] {
                    if (-1e-12..=1.0 + 1e-12).contains(&r) && best.is_none_or(|x: f64| r < x) {
                        best = Some(r);
                    }
                }
            }
        }
        match best {
            Some(s) if (-1e-12..=1.0 + 1e-12).contains(&s) => s.clamp(0.0, 1.0),
            _ => self.bisect(),
        }
    }
    fn bisect(&self) -> f64 {
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..80 {
            let mid = 0.5 * (lo + hi);
            if self.slope(mid) > 0.0 { lo = mid } else { hi = mid }
        }
        0.5 * (lo + hi)
    }
}

/// A maximum counts once the signal has fallen this fraction below it.
///
/// A contact held at dδ/dt = 0 (the sliding limit of the loss law) has a
/// plateau on which numerical noise makes tiny local maxima; a plateau after
/// which the overlap grows again is not a peak. Requiring the signal to fall
/// 1e-4 (relative) below a maximum before the maximum counts, and dropping
/// the candidate if the signal rises above it first, removes them (1e-6 was
/// too little for the Verlet step's drift on such plateaus: over the paper's
/// grid it let 14 F_N values take a spurious early peak, up to 53 % off).
pub const PROMINENCE: f64 = 1e-4;

/// A signal that exceeds a candidate maximum by at most this fraction is on
/// the same plateau (the candidate takes the higher value and keeps its
/// time); above it, the candidate was not a maximum. Where a contact opens
/// at a located event, the overlap left at rounding level still pushes for
/// a moment: a grain's speed then creeps up after its maximum, by ~1e-12
/// on the paper's chains and by up to 1e-9 on a grain that leaves its last
/// contact to fly free under a dashpot (1e-10 dropped that plateau's
/// maximum at rtol 1e-11 and 1e-12 but not at 1e-9, whose T_N was then 40×
/// theirs: `cargo xtask diff --seed 101 --case 1886`). A true second
/// maximum within 1e-8 of the first, after a dip of less than
/// [`PROMINENCE`], is the same peak for every purpose here.
pub const PLATEAU: f64 = 1e-8;

/// Finds the first local maximum of a sampled signal whose value reaches
/// `threshold` (smaller maxima are numerical noise ahead of the pulse) and
/// from which the signal then falls by [`PROMINENCE`] (relative).
///
/// A maximum at a kink (the derivative jumps inside the step: a grain's
/// speed peaks where a contact next to it switches from loading to
/// unloading and its force drops by ω) is not smooth, and the Hermite
/// interpolant misses it at first order in the step. When the derivative
/// changes across the maximum [`KINK`] times faster than before it, the
/// peak is taken where the two sides' quadratic extrapolations meet. A
/// fixed-step integrator's derivative at a sample is averaged over the
/// step around it, so with the sign change between samples c and d the
/// kink lies in (c − h/2, d + h/2), and the two sides are built from
/// samples a step clear of it: (b, ḃ) and a before, (e, ė) and f after.
#[derive(Clone, Debug)]
pub struct FirstMax {
    threshold: f64,
    /// The last four samples' times, values and derivatives (rings: the
    /// newest at `head − 1`). Three arrays, not one of samples: a sample
    /// built field by field and copied whole into a ring slot was read back
    /// with one wide load across its narrow stores, which the CPU cannot
    /// forward (a stall at every step of every finder).
    hist_t: [f64; 4],
    hist_y: [f64; 4],
    hist_dy: [f64; 4],
    head: usize,
    /// Samples seen, up to 4.
    seen: usize,
    /// A kink maximum: samples a, b, c, d and the ones after (e, f) as
    /// they arrive.
    pending: Option<Kink>,
    candidate: Option<Peak>,
    found: Option<Peak>,
}

/// A kink maximum being resolved ([`FirstMax`]).
#[derive(Clone, Copy, Debug)]
struct Kink {
    before: [Sample; 4],
    after: Option<Sample>,
}

/// A maximum is treated as a kink when the derivative's change over the
/// three intervals up to it departs from three times its change over the
/// interval before by more than this fraction of that change. Smooth
/// signals sampled at a fixed step h depart by O(h / T) of it (T the
/// signal's time scale: ~1e-3 at the default step); a jump J of the
/// derivative departs by J, which at a loading → unloading switch is ~ω T / h
/// times the change per step.
pub const KINK: f64 = 0.5;

/// Whether the maximum between `c` and `d` sits on a kink, judged from the
/// equally spaced samples z, a, b, c, d: the derivative's change from `a` to
/// `d` against three times its change from `z` to `a`.
fn is_kink(z: Sample, a: Sample, b: Sample, c: Sample, d: Sample) -> bool {
    if !evenly_spaced(&[z, a, b, c, d]) {
        return false;
    }
    let step = a.dy - z.dy;
    ((d.dy - a.dy) - 3.0 * step).abs() > KINK * step.abs()
}

/// Whether the samples are equally spaced in time (a fixed-step
/// integrator's; the adaptive reference's are not, and its kinks sit on
/// samples at located events, where the smooth interpolant is exact).
fn evenly_spaced(s: &[Sample]) -> bool {
    let h = s[1].t - s[0].t;
    h > 0.0 && s.windows(2).all(|w| ((w[1].t - w[0].t) - h).abs() <= 1e-6 * h)
}

/// The maximum of a kink near the sign change between `c` and `d`: where
/// the quadratic through (b, ḃ) and a meets the one through (e, ė) and f,
/// searched on [b.t, e.t]. None if they do not cross there.
fn kink_peak([a, b, c, d]: [Sample; 4], e: Sample, f: Sample) -> Option<Peak> {
    let (h1, h2) = (b.t - a.t, f.t - e.t);
    if !evenly_spaced(&[a, b, c, d, e, f]) {
        return None;
    }
    let cl = (a.y - b.y + b.dy * h1) / (h1 * h1);
    let cr = (f.y - e.y - e.dy * h2) / (h2 * h2);
    let left = |t: f64| {
        let x = t - b.t;
        b.y + x * (b.dy + x * cl)
    };
    let right = |t: f64| {
        let x = t - e.t;
        e.y + x * (e.dy + x * cr)
    };
    let g = |t: f64| left(t) - right(t);
    let (mut lo, mut hi) = (b.t, e.t);
    if !(g(lo) <= 0.0 && g(hi) >= 0.0) {
        return None;
    }
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if g(mid) < 0.0 { lo = mid } else { hi = mid }
    }
    let t = 0.5 * (lo + hi);
    // The maximum cannot lie below a sample.
    let value = [b.y, c.y, d.y, e.y].into_iter().fold(left(t), f64::max);
    value.is_finite().then_some(Peak { t_us: t, value })
}

/// The smooth maximum between `p` (rising) and `s` (falling).
fn hermite_peak(p: Sample, s: Sample) -> Peak {
    let h = Hermite::new(p, s);
    let x = h.first_maximum();
    // The interpolant's maximum cannot lie below either sample.
    let value = h.value(x).max(p.y).max(s.y);
    Peak { t_us: h.time(x), value }
}

impl FirstMax {
    /// A finder that ignores maxima below `threshold`.
    pub fn new(threshold: f64) -> Self {
        FirstMax {
            threshold,
            hist_t: [0.0; 4],
            hist_y: [0.0; 4],
            hist_dy: [0.0; 4],
            head: 0,
            seen: 0,
            pending: None,
            candidate: None,
            found: None,
        }
    }
    /// The peak, once confirmed; at the end of a run an unconfirmed maximum
    /// (the signal had not yet fallen from it) is returned too.
    pub fn peak(&self) -> Option<Peak> {
        let pending = self
            .pending
            .map(|k| hermite_peak(k.before[2], k.before[3]))
            .filter(|k| k.value >= self.threshold && self.candidate.is_none_or(|c| k.value > c.value));
        self.found.or(pending).or(self.candidate)
    }
    /// Whether the peak has been confirmed.
    pub fn done(&self) -> bool {
        self.found.is_some()
    }
    /// The confirmed peak, or the largest maximum offered and not yet
    /// confirmed or superseded (None while a kink maximum is being
    /// resolved and nothing else is offered).
    pub fn candidate(&self) -> Option<Peak> {
        self.found.or(self.candidate)
    }
    /// The smallest value a maximum must reach to count.
    pub fn threshold(&self) -> f64 {
        self.threshold
    }
    /// The sample `k` pushes back (0: the newest).
    #[inline]
    fn back(&self, k: usize) -> Sample {
        let i = (self.head + 3 - k) % 4;
        Sample {
            t: self.hist_t[i],
            y: self.hist_y[i],
            dy: self.hist_dy[i],
        }
    }

    /// Takes `peak` as the candidate if it is the largest maximum so far
    /// and reaches the threshold.
    fn offer(&mut self, peak: Peak) {
        if peak.value >= self.threshold && self.candidate.is_none_or(|c| peak.value > c.value) {
            self.candidate = Some(peak);
        }
    }

    /// Feeds one sample; returns the peak when this sample confirms it.
    ///
    /// Most samples only enter the history: with nothing pending, no
    /// candidate and no fall of the derivative from > 0 to ≤ 0, the full
    /// step ([`Self::push_any`]) would do nothing else. That case is taken
    /// inline (the sample's fields stay in registers); the rest out of line.
    #[inline(always)]
    pub fn push(&mut self, s: Sample) -> Option<Peak> {
        if self.found.is_some() {
            return None;
        }
        let turns = self.seen > 0 && self.back(0).dy > 0.0 && s.dy <= 0.0;
        if self.pending.is_none() && self.candidate.is_none() && !turns {
            self.record(s);
            return None;
        }
        self.push_any(s)
    }

    /// Appends `s` to the history of the last four samples.
    #[inline(always)]
    fn record(&mut self, s: Sample) {
        let i = self.head;
        self.hist_t[i] = s.t;
        self.hist_y[i] = s.y;
        self.hist_dy[i] = s.dy;
        self.head = (self.head + 1) % 4;
        self.seen = (self.seen + 1).min(4);
    }

    /// [`Self::push`] in full: resolves a pending kink, offers a maximum
    /// at a fall of the derivative, records the sample and judges the
    /// candidate against it.
    #[inline(never)]
    fn push_any(&mut self, s: Sample) -> Option<Peak> {
        if let Some(k) = self.pending.take() {
            match k.after {
                None => self.pending = Some(Kink { after: Some(s), ..k }),
                Some(e) => {
                    let [_, _, c, d] = k.before;
                    let peak = kink_peak(k.before, e, s).unwrap_or_else(|| hermite_peak(c, d));
                    self.offer(peak);
                }
            }
        }
        if self.seen > 0 {
            let c = self.back(0);
            if c.dy > 0.0 && s.dy <= 0.0 {
                if self.seen == 4 && self.pending.is_none() && is_kink(self.back(3), self.back(2), self.back(1), c, s) {
                    self.pending = Some(Kink {
                        before: [self.back(2), self.back(1), c, s],
                        after: None,
                    });
                } else {
                    self.offer(hermite_peak(c, s));
                }
            }
        }
        self.record(s);
        if let Some(c) = self.candidate {
            if s.y > c.value * (1.0 + PLATEAU) {
                // Higher, but no longer rising: the maximum is here. (A
                // grain whose contact force is clipped to 0 inside an
                // adaptive step flies free, dy = 0 exactly, while the dense
                // output still climbs onto the plateau by ~1e-7: dropping
                // the candidate left no rise for a later maximum to be
                // found at, and the first peak was lost — `cargo xtask diff`
                // seed 1 case 2507, T_N None at the default against 0.458.)
                self.candidate = (s.dy <= 0.0).then_some(Peak { t_us: s.t, value: s.y });
            } else if s.y > c.value {
                // Rounding on a plateau (a grain leaving a contact at
                // constant speed, a held overlap) is the same maximum.
                self.candidate = Some(Peak { value: s.y, ..c });
            } else if s.y < c.value * (1.0 - PROMINENCE) {
                self.found = Some(c);
                return Some(c);
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(f: impl Fn(f64) -> (f64, f64), dt: f64, t_peak: f64, y_peak: f64, tol_t: f64, tol_y: f64) {
        let mut m = FirstMax::new(1e-12);
        let mut t = 0.0;
        let p = loop {
            let (y, dy) = f(t);
            if let Some(p) = m.push(Sample { t, y, dy }) {
                break p;
            }
            t += dt;
            assert!(t < 100.0, "no peak");
        };
        assert!((p.t_us - t_peak).abs() < tol_t, "t {} vs {}", p.t_us, t_peak);
        assert!((p.value - y_peak).abs() < tol_y, "y {} vs {}", p.value, y_peak);
    }

    #[test]
    fn a_plateau_the_samples_still_climb_onto_is_the_peak() {
        // A rise, then dy = 0 exactly (a clipped force: free flight) while
        // the values creep up by 1e-7 over two samples, a flat stretch, and
        // a fall: the first peak is the plateau's, at the sample where the
        // creep ends (it was lost: no rise was left to mark a maximum).
        let mut m = FirstMax::new(1e-12);
        let mut found = None;
        // (y = 1 − 0.01 (3 − t)² up to t = 3.)
        let ys = [
            0.91,
            0.96,
            0.99,
            1.0,
            1.0 + 1e-7,
            1.0 + 1.5e-7,
            1.0 + 1.5e-7,
            1.0 + 1.5e-7,
            0.99,
            0.98,
        ];
        let dys = [0.06, 0.04, 0.02, 0.0, 0.0, 0.0, 0.0, 0.0, -0.01, -0.01];
        for (k, (&y, &dy)) in ys.iter().zip(&dys).enumerate() {
            if let Some(p) = m.push(Sample { t: k as f64, y, dy }) {
                found = Some(p);
                break;
            }
        }
        let p = found.expect("the plateau's peak");
        assert_eq!((p.t_us, p.value), (5.0, 1.0 + 1.5e-7));
    }

    #[test]
    fn locates_peaks_between_samples() {
        // sin peaks at π/2 with value 1; a step of 0.1 puts no sample there.
        check(
            |t| (t.sin(), t.cos()),
            0.05,
            std::f64::consts::FRAC_PI_2,
            1.0,
            1e-5,
            1e-7,
        );
        // A cubic is reproduced exactly: y = 3t² − t³ peaks at t = 2, y = 4.
        check(
            |t| (3.0 * t * t - t.powi(3), 6.0 * t - 3.0 * t * t),
            0.37,
            2.0,
            4.0,
            1e-12,
            1e-12,
        );
        // The first of several peaks: sin(3t) peaks first at π/6.
        check(
            |t| ((3.0 * t).sin(), 3.0 * (3.0 * t).cos()),
            0.05,
            std::f64::consts::PI / 6.0,
            1.0,
            1e-5,
            2e-6,
        );
    }

    #[test]
    fn locates_a_maximum_on_a_kink_to_second_order() {
        // y rises as t − t²/10 until t_s = 1.2345, then falls with slope −2:
        // a maximum where the derivative jumps, as a grain's speed peaks
        // where a neighbouring contact switches to unloading.
        let ts = 1.2345;
        let ys = ts - 0.1 * ts * ts;
        let f = |t: f64| {
            if t <= ts {
                (t - 0.1 * t * t, 1.0 - 0.2 * t)
            } else {
                let x = t - ts;
                (ys - 2.0 * x - 0.3 * x * x, -2.0 - 0.6 * x)
            }
        };
        let mut errors = Vec::new();
        for dt in [0.01, 0.005, 0.0025] {
            let mut m = FirstMax::new(1e-9);
            let mut t = 0.0;
            while !m.done() {
                let (y, dy) = f(t);
                m.push(Sample { t, y, dy });
                t += dt;
                assert!(t < 10.0);
            }
            let p = m.peak().unwrap();
            assert!((p.t_us - ts).abs() < dt, "t {} vs {ts}", p.t_us);
            errors.push((p.value - ys).abs());
        }
        // The smooth interpolant misses it by 2.6e-3 at dt = 0.01 (2.1e-4,
        // 2.5e-4 at dt = 0.005, 0.0025: first order, erratic).
        assert!(errors[0] < 1e-6, "{errors:?}");
        assert!(errors[2] < errors[0] / 3.9 || errors[2] < 1e-14, "{errors:?}");
    }

    #[test]
    fn a_plateau_that_rises_again_is_not_a_peak() {
        // y rises to 1, wiggles by 1e-9 on a plateau, then rises to 2 and falls.
        let f = |t: f64| -> (f64, f64) {
            if t < 1.0 {
                (t, 1.0)
            } else if t < 2.0 {
                let w = 1e-9 * (40.0 * t).sin();
                (1.0 + w, 40e-9 * (40.0 * t).cos())
            } else {
                let x = t - 2.0;
                (1.0 + 2.0 * x - x * x, 2.0 - 2.0 * x)
            }
        };
        let mut m = FirstMax::new(1e-9);
        let mut t = 0.0;
        while !m.done() {
            let (y, dy) = f(t);
            m.push(Sample { t, y, dy });
            t += 0.01;
            assert!(t < 10.0);
        }
        let p = m.peak().unwrap();
        assert!((p.t_us - 3.0).abs() < 1e-6 && (p.value - 2.0).abs() < 1e-9, "{p:?}");
    }

    #[test]
    fn ignores_noise_below_threshold() {
        // A tiny bump (1e-15) before the real peak at t = 5.
        let f = |t: f64| {
            let bump = 1e-15 * (-(t - 1.0) * (t - 1.0)).exp();
            let dbump = -2.0 * (t - 1.0) * bump;
            let main = (-(t - 5.0) * (t - 5.0)).exp();
            (bump + main, dbump - 2.0 * (t - 5.0) * main)
        };
        let mut m = FirstMax::new(1e-9);
        let mut t = 0.0;
        while !m.done() {
            let (y, dy) = f(t);
            m.push(Sample { t, y, dy });
            t += 0.01;
        }
        assert!((m.peak().unwrap().t_us - 5.0).abs() < 1e-6);
    }
}
