//! `Quadrature`: an integral over a run from the states an integrator shows
//! (Simpson's rule on RK45's substeps, the trapezoid rule otherwise).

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
}

impl<const K: usize> Quadrature<K> {
    pub(crate) fn new() -> Self {
        Quadrature {
            sum: [0.0; K],
            start: None,
            inner: Vec::with_capacity(4),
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
        if let Some((t0, p0)) = self.start {
            let h = s.t_us - t0;
            let uniform = self.inner.len() == 3
                && h > 0.0
                && self
                    .inner
                    .iter()
                    .enumerate()
                    .all(|(j, (t, _))| (t - (t0 + (j + 1) as f64 * 0.25 * h)).abs() <= 1e-9 * h);
            for k in 0..K {
                if uniform {
                    let q = &self.inner;
                    self.sum[k] += h / 12.0 * (p0[k] + 4.0 * q[0].1[k] + 2.0 * q[1].1[k] + 4.0 * q[2].1[k] + p[k]);
                } else {
                    let mut prev = (t0, p0[k]);
                    for &(t, v) in self.inner.iter().chain(std::iter::once(&(s.t_us, p))) {
                        self.sum[k] += 0.5 * (prev.1 + v[k]) * (t - prev.0);
                        prev = (t, v[k]);
                    }
                }
            }
        }
        self.inner.clear();
        self.start = Some((s.t_us, p));
        true
    }
}
