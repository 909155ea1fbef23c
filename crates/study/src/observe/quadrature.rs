//! `Quadrature`: an integral over a run from the states an integrator shows
//! (Simpson's rule on RK45's substeps, the trapezoid rule otherwise), from
//! the run's start or from a given time.

use hertzchain_integrate::StepView;

/// Time integrals of K powers over the states of a run: composite Simpson
/// over an adaptive step's three interior dense-output points where it
/// shows them (RK45: θ = 1/4, 1/2, 3/4), the trapezoid rule between step
/// ends otherwise (a fixed-step integrator's every step).
#[derive(Clone, Debug)]
pub(crate) struct Quadrature<const K: usize> {
    sum: [f64; K],
    start: Option<(f64, [f64; K])>,
    inner: Vec<(f64, [f64; K])>,
    /// Where the integrals begin, µs (−∞: the run's start).
    from_us: f64,
}

/// Gauss–Legendre nodes and weights on [0, 1], three points (exact for
/// the quartic through a step's five Simpson points).
pub(crate) const GAUSS3: [(f64, f64); 3] = [
    (0.112_701_665_379_258_31, 5.0 / 18.0),
    (0.5, 8.0 / 18.0),
    (0.887_298_334_620_741_7, 5.0 / 18.0),
];

/// The quartic through values `p` at θ = 0, 1/4, 1/2, 3/4, 1, at θ.
fn quartic(p: [f64; 5], th: f64) -> f64 {
    let nodes = [0.0, 0.25, 0.5, 0.75, 1.0];
    let mut v = 0.0;
    for j in 0..5 {
        let mut l = 1.0;
        for m in 0..5 {
            if m != j {
                l *= (th - nodes[m]) / (nodes[j] - nodes[m]);
            }
        }
        v += p[j] * l;
    }
    v
}

impl<const K: usize> Quadrature<K> {
    pub(crate) fn new() -> Self {
        Self::from(f64::NEG_INFINITY)
    }

    /// Integrals from `from_us` on: the step that contains it counts from
    /// there (its Simpson quartic, or the trapezoid's line, integrated over
    /// the part), the steps before it not at all.
    pub(crate) fn from(from_us: f64) -> Self {
        Quadrature {
            sum: [0.0; K],
            start: None,
            inner: Vec::with_capacity(4),
            from_us,
        }
    }

    /// The integrals up to the last step end seen.
    pub(crate) fn sum(&self) -> [f64; K] {
        self.sum
    }

    /// Feeds one state; returns whether it ended a step (the sums then
    /// reach its time).
    pub(crate) fn push(&mut self, s: &StepView<'_>, p: [f64; K]) -> bool {
        if s.sample && s.substep {
            return false;
        }
        if s.substep {
            self.inner.push((s.t_us, p));
            return false;
        }
        self.push_end(s.t_us, p)
    }

    /// Feeds the state at a step's end, time `t` (a fixed-step run's every
    /// state: [`Self::push`] of a view that is not a substep); returns true.
    pub(crate) fn push_end(&mut self, t: f64, p: [f64; K]) -> bool {
        if let Some((t0, p0)) = self.start
            && t > self.from_us
        {
            let h = t - t0;
            let uniform = self.inner.len() == 3
                && h > 0.0
                && self
                    .inner
                    .iter()
                    .enumerate()
                    .all(|(j, (t, _))| (t - (t0 + (j + 1) as f64 * 0.25 * h)).abs() <= 1e-9 * h);
            // (The part of the step inside the integrals, from θ = a.)
            let a = if t0 < self.from_us {
                (self.from_us - t0) / h
            } else {
                0.0
            };
            for k in 0..K {
                if uniform {
                    let q = &self.inner;
                    let p5 = [p0[k], q[0].1[k], q[1].1[k], q[2].1[k], p[k]];
                    self.sum[k] += if a > 0.0 {
                        (1.0 - a)
                            * h
                            * GAUSS3
                                .iter()
                                .map(|&(x, w)| w * quartic(p5, a + (1.0 - a) * x))
                                .sum::<f64>()
                    } else {
                        h / 12.0 * (p5[0] + 4.0 * p5[1] + 2.0 * p5[2] + 4.0 * p5[3] + p5[4])
                    };
                } else {
                    let mut prev = (t0, p0[k]);
                    for &(t, v) in self.inner.iter().chain(std::iter::once(&(t, p))) {
                        if t > self.from_us {
                            // (A piece that begins before the start: its line from there.)
                            let (t_a, v_a) = if prev.0 < self.from_us {
                                let x = (self.from_us - prev.0) / (t - prev.0);
                                (self.from_us, prev.1 + x * (v[k] - prev.1))
                            } else {
                                prev
                            };
                            self.sum[k] += 0.5 * (v_a + v[k]) * (t - t_a);
                        }
                        prev = (t, v[k]);
                    }
                }
            }
        }
        self.inner.clear();
        self.start = Some((t, p));
        true
    }
}
