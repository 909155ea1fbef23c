//! Bounded Levenberg–Marquardt from several starts: a coarse scan of the
//! box picks the starts (a trace multimodal in the wave speed does not trap
//! the fit), each start descends with a finite-difference Jacobian, the
//! best end wins.
//!
//! The parameters are searched in the unit box u ∈ [0, 1]^p
//! (x = lo + u (hi − lo)); a step that leaves it is clipped back, and a
//! parameter held at a bound by the gradient is left out of the step's
//! solve (a projected method). The damping follows Nielsen (1999): λ
//! shrinks by max(1/3, 1 − (2ρ − 1)³) on an accepted step and doubles
//! its growth on each rejected one.

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

/// Residuals of a point in the unit box, or why they cannot be had.
pub(crate) trait Residuals: Sync {
    /// The residual vector at unit coordinates `u`.
    fn at(&self, u: &[f64]) -> Result<Vec<f64>, String>;
}

/// How the solver runs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolverOptions {
    /// Evaluations in all (scan, Jacobians, steps), at most.
    pub max_evaluations: usize,
    /// Points of the coarse scan (Halton points in the box; the base
    /// scene's point is always one).
    pub scan: usize,
    /// Descents, from the best points of the scan.
    pub starts: usize,
    /// Central-difference step of the Jacobian in unit coordinates (a
    /// fraction of each box width): above the solver's noise.
    pub fd_step: f64,
    /// Iterations of one descent, at most.
    pub max_iterations: usize,
}

impl Default for SolverOptions {
    fn default() -> Self {
        SolverOptions {
            max_evaluations: 2000,
            scan: 0,
            starts: 3,
            fd_step: 1e-3,
            max_iterations: 60,
        }
    }
}

/// Where a descent ended.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Descent {
    pub u: Vec<f64>,
    pub residual: Vec<f64>,
    pub cost: f64,
    pub converged: bool,
    pub iterations: usize,
}

/// What the solver reports as it goes.
#[derive(Clone, Debug, PartialEq)]
pub enum Progress {
    /// The scan is done: its best cost.
    Scanned {
        /// Points evaluated.
        points: usize,
        /// The best cost among them.
        best_cost: f64,
    },
    /// A descent took a step.
    Step {
        /// Which descent (from 1).
        start: usize,
        /// Its iteration.
        iteration: usize,
        /// The cost now.
        cost: f64,
        /// Evaluations so far.
        evaluations: usize,
    },
}

/// The solver's state over one calibration: evaluations counted, an
/// interrupt honoured between evaluations.
pub(crate) struct Solver<'a, R: Residuals> {
    pub problem: &'a R,
    pub options: SolverOptions,
    pub evaluations: std::sync::atomic::AtomicUsize,
    pub stop: &'a (dyn Fn() -> bool + Sync),
}

/// Half the sum of squares.
pub(crate) fn cost(r: &[f64]) -> f64 {
    0.5 * r.iter().map(|x| x * x).sum::<f64>()
}

/// The k-th point of the Halton sequence in `dim` dimensions (bases the
/// first primes), in (0, 1)^dim.
pub(crate) fn halton(k: usize, dim: usize) -> Vec<f64> {
    const PRIMES: [usize; 16] = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53];
    (0..dim)
        .map(|d| {
            let b = PRIMES[d % PRIMES.len()];
            let (mut f, mut r, mut i) = (1.0, 0.0, k + 1);
            while i > 0 {
                f /= b as f64;
                r += f * (i % b) as f64;
                i /= b;
            }
            r
        })
        .collect()
}

impl<R: Residuals> Solver<'_, R> {
    fn spent(&self) -> usize {
        self.evaluations.load(std::sync::atomic::Ordering::Relaxed)
    }

    fn out_of_budget(&self) -> bool {
        self.spent() >= self.options.max_evaluations || (self.stop)()
    }

    fn eval(&self, u: &[f64]) -> Result<Vec<f64>, String> {
        self.evaluations.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        self.problem.at(u)
    }

    /// The scan: the base point (its residuals `base_r` already known) and
    /// `scan` Halton points, evaluated in parallel; (u, residuals, cost) of
    /// those that ran, best first (never empty: the base is one).
    pub fn scan(&self, base: &[f64], base_r: Vec<f64>) -> Vec<(Vec<f64>, Vec<f64>, f64)> {
        let p = base.len();
        let points: Vec<Vec<f64>> = (0..self.options.scan).map(|k| halton(k, p)).collect();
        let mut done: Vec<(Vec<f64>, Vec<f64>, f64)> = points
            .into_par_iter()
            .filter_map(|u| {
                if self.out_of_budget() {
                    return None;
                }
                let r = self.eval(&u).ok()?;
                let c = cost(&r);
                c.is_finite().then_some((u, r, c))
            })
            .collect();
        let c = cost(&base_r);
        done.push((base.to_vec(), base_r, c));
        done.sort_by(|a, b| a.2.total_cmp(&b.2));
        done
    }

    /// The Jacobian at `u` (residuals `r`) by central differences of step
    /// h in unit coordinates (one-sided at a bound), columns in parallel.
    pub fn jacobian(&self, u: &[f64], r: &[f64]) -> Result<DMatrix<f64>, String> {
        let (m, p, h) = (r.len(), u.len(), self.options.fd_step);
        let cols: Vec<Result<Vec<f64>, String>> = (0..p)
            .into_par_iter()
            .map(|j| {
                let at = |x: f64| {
                    let mut v = u.to_vec();
                    v[j] = x;
                    self.eval(&v)
                };
                let (a, b) = (u[j] - h, u[j] + h);
                if a >= 0.0 && b <= 1.0 {
                    let (ra, rb) = (at(a)?, at(b)?);
                    Ok(ra.iter().zip(&rb).map(|(x, y)| (y - x) / (2.0 * h)).collect())
                } else if b <= 1.0 {
                    let rb = at(b)?;
                    Ok(r.iter().zip(&rb).map(|(x, y)| (y - x) / h).collect())
                } else {
                    let ra = at(a)?;
                    Ok(ra.iter().zip(r).map(|(x, y)| (y - x) / h).collect())
                }
            })
            .collect();
        let mut jac = DMatrix::zeros(m, p);
        for (j, c) in cols.into_iter().enumerate() {
            let c = c?;
            jac.column_mut(j).copy_from_slice(&c);
        }
        Ok(jac)
    }

    /// One descent from `u` (residuals `r`).
    pub fn descend(
        &self,
        start: usize,
        mut u: Vec<f64>,
        mut r: Vec<f64>,
        progress: &(dyn Fn(Progress) + Sync),
    ) -> Descent {
        let p = u.len();
        let mut c = cost(&r);
        let mut lambda: Option<f64> = None;
        let mut nu = 2.0;
        let mut converged = false;
        let mut iterations = 0;
        'outer: for it in 1..=self.options.max_iterations {
            iterations = it;
            if self.out_of_budget() {
                break;
            }
            let Ok(jac) = self.jacobian(&u, &r) else {
                break;
            };
            let rv = DVector::from_column_slice(&r);
            let g = jac.transpose() * &rv;
            let a = jac.transpose() * &jac;
            // Parameters a bound holds (the gradient pushes them out).
            let free: Vec<usize> = (0..p)
                .filter(|&j| !((u[j] <= 0.0 && g[j] > 0.0) || (u[j] >= 1.0 && g[j] < 0.0)))
                .collect();
            let pg = free.iter().map(|&j| g[j].abs()).fold(0.0, f64::max);
            if free.is_empty() || pg <= 1e-12 * (c + f64::MIN_POSITIVE).sqrt() * a.diagonal().amax().sqrt() {
                converged = true;
                break;
            }
            let lam = *lambda.get_or_insert(1e-3 * a.diagonal().max().max(f64::MIN_POSITIVE));
            let mut lam = lam;
            for _try in 0..30 {
                if self.out_of_budget() {
                    break 'outer;
                }
                let k = free.len();
                let mut af = DMatrix::zeros(k, k);
                let mut gf = DVector::zeros(k);
                for (i, &fi) in free.iter().enumerate() {
                    gf[i] = -g[fi];
                    for (j, &fj) in free.iter().enumerate() {
                        af[(i, j)] = a[(fi, fj)];
                    }
                    af[(i, i)] += lam * a[(fi, fi)].max(1e-12 * a.diagonal().max()) + 1e-300;
                }
                let Some(chol) = af.cholesky() else {
                    lam *= nu;
                    nu *= 2.0;
                    continue;
                };
                let step = chol.solve(&gf);
                let mut trial = u.clone();
                for (i, &fi) in free.iter().enumerate() {
                    trial[fi] = (u[fi] + step[i]).clamp(0.0, 1.0);
                }
                let d = DVector::from_iterator(p, trial.iter().zip(&u).map(|(a, b)| a - b));
                let predicted = -(g.dot(&d) + 0.5 * d.dot(&(&a * &d)));
                let (rt, ct) = match self.eval(&trial) {
                    Ok(rt) => {
                        let ct = cost(&rt);
                        (rt, ct)
                    }
                    Err(_) => (Vec::new(), f64::INFINITY),
                };
                if ct < c {
                    let rho = if predicted > 0.0 { (c - ct) / predicted } else { 1.0 };
                    lam *= (1.0 - (2.0 * rho - 1.0).powi(3)).max(1.0 / 3.0);
                    nu = 2.0;
                    let small_step = d.amax() <= 1e-7;
                    let small_gain = c - ct <= 1e-12 * c;
                    u = trial;
                    r = rt;
                    c = ct;
                    lambda = Some(lam);
                    progress(Progress::Step {
                        start,
                        iteration: it,
                        cost: c,
                        evaluations: self.spent(),
                    });
                    if small_step || small_gain {
                        converged = true;
                        break 'outer;
                    }
                    continue 'outer;
                }
                // A step too short to change the parameters cannot lower
                // the cost: a minimum to the Jacobian's resolution.
                if d.amax() <= 1e-10 {
                    converged = true;
                    break 'outer;
                }
                lam *= nu;
                nu *= 2.0;
            }
            // No step lowered the cost: a minimum within the residuals' noise.
            converged = true;
            break;
        }
        Descent {
            u,
            residual: r,
            cost: c,
            converged,
            iterations,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// y = a exp(−t / τ) + noise-free, a ∈ [0, 4], τ ∈ [0.1, 10].
    struct Decay {
        t: Vec<f64>,
        y: Vec<f64>,
    }
    impl Residuals for Decay {
        fn at(&self, u: &[f64]) -> Result<Vec<f64>, String> {
            let (a, tau) = (4.0 * u[0], 0.1 + 9.9 * u[1]);
            Ok(self
                .t
                .iter()
                .zip(&self.y)
                .map(|(t, y)| a * (-t / tau).exp() - y)
                .collect())
        }
    }

    #[test]
    fn a_descent_finds_an_exponential_from_far_away() {
        let t: Vec<f64> = (0..40).map(|i| i as f64 * 0.25).collect();
        let y = t.iter().map(|t| 2.5 * (-t / 3.0f64).exp()).collect();
        let problem = Decay { t, y };
        let never = || false;
        let s = Solver {
            problem: &problem,
            options: SolverOptions::default(),
            evaluations: 0.into(),
            stop: &never,
        };
        let u0 = vec![0.05, 0.95];
        let r0 = problem.at(&u0).unwrap();
        let d = s.descend(1, u0, r0, &|_| {});
        assert!(d.converged, "{d:?}");
        let (a, tau) = (4.0 * d.u[0], 0.1 + 9.9 * d.u[1]);
        assert!((a - 2.5).abs() < 1e-6 && (tau - 3.0).abs() < 1e-6, "a {a}, τ {tau}");
    }

    #[test]
    fn halton_points_fill_the_box() {
        let pts: Vec<Vec<f64>> = (0..64).map(|k| halton(k, 2)).collect();
        assert!(pts.iter().flatten().all(|&x| 0.0 < x && x < 1.0));
        // Every quarter of the square gets its share (16 ± 3).
        for (qx, qy) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
            let n = pts
                .iter()
                .filter(|p| (p[0] >= 0.5) as usize == qx && (p[1] >= 0.5) as usize == qy)
                .count();
            assert!((13..=19).contains(&n), "{n}");
        }
    }
}
