//! The two-dimensional Weibull law of Doney & Sen (2005), Sec. IV, fitted by
//! linear least squares with faer.
//!
//! Eq. (16): T_N(ω, q) = A exp(B q^C) exp(D ω^E) at fixed N. Taking logs,
//! ln T_N = ln A + B q^C + D ω^E is linear in (ln A, B, D) once C and E are
//! fixed (the paper: C = 3/2, E = 1). Eq. (17) makes B and D fourth-order
//! polynomials; its published coefficients reproduce the simulation only
//! when q is read **in percent** in both the polynomials and q^{3/2}, with ω
//! a fraction: at N = 20, q = 10 %, ω = 0 Eq. (17) gives 0.0636 against the
//! simulated 0.0640, while reading q as a fraction gives 0.354.
//!
//! ```
//! use hertzchain_fit::{Form, Point, fit};
//!
//! // Points drawn from a known law, ln T_N = ln 0.35 − 0.05 s^{3/2} − 8 ω
//! // (s = 100 q), are fitted back to it.
//! let mut points = Vec::new();
//! for i in 0..=10 {
//!     for j in 0..=10 {
//!         let (q, w) = (0.01 * i as f64, 0.01 * j as f64);
//!         let s: f64 = 100.0 * q;
//!         points.push(Point { taper: q, omega: w, t_n: 0.35 * (-0.05 * s.powf(1.5) - 8.0 * w).exp() });
//!     }
//! }
//! let law = fit(&points, Form::Weibull)?;
//! assert!((law.a - 0.35).abs() < 1e-12 && (law.b[0] + 0.05).abs() < 1e-12 && (law.d[0] + 8.0).abs() < 1e-10);
//! assert!(law.rms_log_residual < 1e-12);
//! # Ok::<(), hertzchain_fit::Error>(())
//! ```
//!
//! # References
//!
//! Doney & Sen, Phys. Rev. E 72, 041304 (2005), Eqs. (16)–(17), Fig. 10.

use faer::Mat;
use faer::prelude::*;
use serde::{Deserialize, Serialize};

/// Why a fit was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// Some T_N are not positive, so ln T_N is undefined.
    #[error(
        "{count} of the points have T_N ≤ 0 or not finite (first: q = {q}, ω = {omega}, T_N = {t_n}); \
         the Weibull form fits ln T_N, so these cannot be used: remove them or check the sweep"
    )]
    NonPositive {
        /// How many.
        count: usize,
        /// First offending q.
        q: f64,
        /// First offending ω.
        omega: f64,
        /// Its T_N.
        t_n: f64,
    },
    /// The design matrix does not determine the coefficients.
    #[error(
        "the {form} form has {params} coefficients but the data determine only {rank} \
         (condition number {condition:.3e}): the sweep needs more distinct q and ω values \
         (at least {params} points spanning several q and ω)"
    )]
    RankDeficient {
        /// Form name.
        form: &'static str,
        /// Coefficients.
        params: usize,
        /// Numerical rank.
        rank: usize,
        /// Condition number.
        condition: f64,
    },
    /// The nonlinear fit of the exponents did not converge.
    #[error("the free-exponent fit did not converge in {iterations} iterations (last step {step:e})")]
    NoConvergence {
        /// Iterations.
        iterations: usize,
        /// Size of the last step.
        step: f64,
    },
}

/// Result type of this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// One simulated point at fixed N.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// Tapering q (a fraction).
    pub taper: f64,
    /// Restitutive loss ω.
    pub omega: f64,
    /// T_N.
    pub t_n: f64,
}

/// The fitted form.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Form {
    /// Eq. (17): B and D quartic in q (percent), C = 3/2, E = 1.
    Paper,
    /// Eq. (16) with constant B, D, C = 3/2, E = 1.
    Weibull,
    /// Eq. (16) with constant B, D and the exponents C, E fitted too.
    Free,
}

impl Form {
    fn name(self) -> &'static str {
        match self {
            Form::Paper => "paper",
            Form::Weibull => "weibull",
            Form::Free => "free",
        }
    }
}

/// A fitted law: ln T_N = ln A + B(s) s^C + D(s) ω^E, s = 100 q (percent),
/// with B(s) = Σ b_k s^k and D(s) = Σ d_k s^k (one coefficient each for the
/// Weibull and free forms).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fit {
    /// Which form.
    pub form: Form,
    /// A.
    pub a: f64,
    /// Coefficients of B, constant term first.
    pub b: Vec<f64>,
    /// Coefficients of D, constant term first.
    pub d: Vec<f64>,
    /// C.
    pub c_exponent: f64,
    /// E.
    pub e_exponent: f64,
    /// Numerical rank of the (final) design matrix.
    pub rank: usize,
    /// Its 2-norm condition number.
    pub condition: f64,
    /// RMS of ln T_N − ln fit.
    pub rms_log_residual: f64,
    /// Largest |ln T_N − ln fit|.
    pub max_log_residual: f64,
    /// RMS of T_N − fit.
    pub rms_abs_residual: f64,
    /// Largest |T_N − fit|.
    pub max_abs_residual: f64,
    /// Points used.
    pub points: usize,
}

fn poly(c: &[f64], s: f64) -> f64 {
    c.iter().rev().fold(0.0, |acc, &k| acc * s + k)
}

impl Fit {
    /// The fitted T_N at (q, ω), q a fraction.
    pub fn eval(&self, taper: f64, omega: f64) -> f64 {
        let s = 100.0 * taper;
        let q_term = if s > 0.0 { s.powf(self.c_exponent) } else { 0.0 };
        let w_term = if omega > 0.0 { omega.powf(self.e_exponent) } else { 0.0 };
        self.a * (poly(&self.b, s) * q_term + poly(&self.d, s) * w_term).exp()
    }

    /// Eq. (17) as published (N = 20), q in percent.
    pub fn published_eq17() -> Fit {
        Fit {
            form: Form::Paper,
            a: 0.35544,
            b: vec![-0.05435, 0.0147, -3.981e-3, 4.016e-4, -1.5055e-5],
            d: vec![-8.341, 0.02887, -0.03962, 1.955e-3, 4.144e-5],
            c_exponent: 1.5,
            e_exponent: 1.0,
            rank: 0,
            condition: f64::NAN,
            rms_log_residual: f64::NAN,
            max_log_residual: f64::NAN,
            rms_abs_residual: f64::NAN,
            max_abs_residual: f64::NAN,
            points: 0,
        }
    }

    /// Residual statistics of this law against `points`.
    pub fn score(&mut self, points: &[Point]) {
        let (mut sl, mut ml, mut sa, mut ma) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for p in points {
            let f = self.eval(p.taper, p.omega);
            let rl = (p.t_n.ln() - f.ln()).abs();
            let ra = (p.t_n - f).abs();
            sl += rl * rl;
            sa += ra * ra;
            ml = ml.max(rl);
            ma = ma.max(ra);
        }
        let n = points.len().max(1) as f64;
        self.rms_log_residual = (sl / n).sqrt();
        self.max_log_residual = ml;
        self.rms_abs_residual = (sa / n).sqrt();
        self.max_abs_residual = ma;
        self.points = points.len();
    }
}

fn check_positive(points: &[Point]) -> Result<()> {
    let bad: Vec<&Point> = points.iter().filter(|p| !(p.t_n.is_finite() && p.t_n > 0.0)).collect();
    if let Some(p) = bad.first() {
        return Err(Error::NonPositive {
            count: bad.len(),
            q: p.taper,
            omega: p.omega,
            t_n: p.t_n,
        });
    }
    Ok(())
}

/// Solves the linear least-squares problem `design · x ≈ rhs` with faer's
/// column-pivoted QR, after checking the rank from the singular values.
fn lstsq(design: &Mat<f64>, rhs: &Mat<f64>, form: Form) -> Result<(Vec<f64>, usize, f64)> {
    let sv = design.singular_values().map_err(|_| Error::RankDeficient {
        form: form.name(),
        params: design.ncols(),
        rank: 0,
        condition: f64::INFINITY,
    })?;
    let smax = sv.iter().copied().fold(0.0f64, f64::max);
    let smin = sv.iter().copied().fold(f64::INFINITY, f64::min);
    let tol = smax * 1e-10 * design.nrows().max(design.ncols()) as f64;
    let rank = sv.iter().filter(|&&s| s > tol).count();
    let condition = smax / smin;
    if rank < design.ncols() || design.nrows() < design.ncols() {
        return Err(Error::RankDeficient {
            form: form.name(),
            params: design.ncols(),
            rank,
            condition,
        });
    }
    let x = design.col_piv_qr().solve_lstsq(rhs);
    Ok(((0..design.ncols()).map(|i| x[(i, 0)]).collect(), rank, condition))
}

/// Fits `form` to `points` (one N).
pub fn fit(points: &[Point], form: Form) -> Result<Fit> {
    check_positive(points)?;
    let (c, e) = (1.5, 1.0);
    let mut f = fit_linear(points, form, c, e)?;
    if form == Form::Free {
        f = fit_free(points, f)?;
    }
    f.score(points);
    Ok(f)
}

fn fit_linear(points: &[Point], form: Form, c: f64, e: f64) -> Result<Fit> {
    let degree = if form == Form::Paper { 4 } else { 0 };
    let k = degree + 1;
    let cols = 1 + 2 * k;
    let m = points.len();
    let design = Mat::<f64>::from_fn(m, cols, |i, j| {
        let p = &points[i];
        let s = 100.0 * p.taper;
        let qt = if s > 0.0 { s.powf(c) } else { 0.0 };
        let wt = if p.omega > 0.0 { p.omega.powf(e) } else { 0.0 };
        if j == 0 {
            1.0
        } else if j <= k {
            s.powi(j as i32 - 1) * qt
        } else {
            s.powi((j - k) as i32 - 1) * wt
        }
    });
    let rhs = Mat::<f64>::from_fn(m, 1, |i, _| points[i].t_n.ln());
    let (x, rank, condition) = lstsq(&design, &rhs, form)?;
    Ok(Fit {
        form,
        a: x[0].exp(),
        b: x[1..=k].to_vec(),
        d: x[k + 1..].to_vec(),
        c_exponent: c,
        e_exponent: e,
        rank,
        condition,
        rms_log_residual: 0.0,
        max_log_residual: 0.0,
        rms_abs_residual: 0.0,
        max_abs_residual: 0.0,
        points: m,
    })
}

/// Levenberg–Marquardt on (ln A, B, D, C, E), faer solving each damped
/// linear step.
fn fit_free(points: &[Point], start: Fit) -> Result<Fit> {
    let mut x = [start.a.ln(), start.b[0], start.d[0], start.c_exponent, start.e_exponent];
    let resid = |x: &[f64; 5]| -> Vec<f64> {
        points
            .iter()
            .map(|p| {
                let s = 100.0 * p.taper;
                let qt = if s > 0.0 { s.powf(x[3]) } else { 0.0 };
                let wt = if p.omega > 0.0 { p.omega.powf(x[4]) } else { 0.0 };
                x[0] + x[1] * qt + x[2] * wt - p.t_n.ln()
            })
            .collect()
    };
    let cost = |r: &[f64]| r.iter().map(|v| v * v).sum::<f64>();
    let mut lambda: f64 = 1e-3;
    let mut r = resid(&x);
    let mut last_step;
    let (mut rank, mut condition) = (start.rank, start.condition);
    for it in 0..200 {
        let m = points.len();
        let jac = Mat::<f64>::from_fn(m, 5, |i, j| {
            let p = &points[i];
            let s = 100.0 * p.taper;
            let qt = if s > 0.0 { s.powf(x[3]) } else { 0.0 };
            let wt = if p.omega > 0.0 { p.omega.powf(x[4]) } else { 0.0 };
            match j {
                0 => 1.0,
                1 => qt,
                2 => wt,
                3 => {
                    if s > 0.0 {
                        x[1] * qt * s.ln()
                    } else {
                        0.0
                    }
                }
                _ => {
                    if p.omega > 0.0 {
                        x[2] * wt * p.omega.ln()
                    } else {
                        0.0
                    }
                }
            }
        });
        // Damped normal equations as an augmented least-squares problem:
        // [J; √λ diag] δ ≈ [−r; 0].
        let aug = Mat::<f64>::from_fn(m + 5, 5, |i, j| {
            if i < m {
                jac[(i, j)]
            } else if i - m == j {
                lambda.sqrt() * (1.0 + (0..m).map(|k| jac[(k, j)] * jac[(k, j)]).sum::<f64>().sqrt())
            } else {
                0.0
            }
        });
        let rhs = Mat::<f64>::from_fn(m + 5, 1, |i, _| if i < m { -r[i] } else { 0.0 });
        let (dx, rk, cond) = lstsq(&aug, &rhs, Form::Free)?;
        rank = rk;
        condition = cond;
        let mut trial = x;
        for j in 0..5 {
            trial[j] += dx[j];
        }
        let rt = resid(&trial);
        last_step = dx.iter().map(|v| v * v).sum::<f64>().sqrt();
        if cost(&rt) < cost(&r) {
            x = trial;
            r = rt;
            lambda = (lambda * 0.3).max(1e-12);
            if last_step < 1e-12 * (1.0 + x.iter().map(|v| v * v).sum::<f64>().sqrt()) {
                break;
            }
        } else {
            lambda *= 10.0;
            if lambda > 1e12 {
                break;
            }
        }
        if it == 199 {
            return Err(Error::NoConvergence {
                iterations: 200,
                step: last_step,
            });
        }
    }
    Ok(Fit {
        form: Form::Free,
        a: x[0].exp(),
        b: vec![x[1]],
        d: vec![x[2]],
        c_exponent: x[3],
        e_exponent: x[4],
        rank,
        condition,
        ..start
    })
}

/// One simulated point with its N.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PointN {
    /// N.
    pub grains: usize,
    /// q (a fraction).
    pub taper: f64,
    /// ω.
    pub omega: f64,
    /// T_N.
    pub t_n: f64,
}

/// One law over several N: Eq. (16) with C = 3/2, E = 1 and ln A, B, D
/// polynomials in x = N/10 — the paper's "B and D would be written as
/// functions of N".
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FitN {
    /// Coefficients of ln A in x = N/10, constant first.
    pub ln_a: Vec<f64>,
    /// Coefficients of B in x.
    pub b: Vec<f64>,
    /// Coefficients of D in x.
    pub d: Vec<f64>,
    /// Numerical rank.
    pub rank: usize,
    /// Condition number.
    pub condition: f64,
    /// RMS of ln T_N − ln fit over all points.
    pub rms_log_residual: f64,
    /// Largest |T_N − fit|.
    pub max_abs_residual: f64,
    /// Points used.
    pub points: usize,
}

impl FitN {
    /// The fitted T_N.
    pub fn eval(&self, grains: usize, taper: f64, omega: f64) -> f64 {
        let x = grains as f64 / 10.0;
        let s = 100.0 * taper;
        (poly(&self.ln_a, x) + poly(&self.b, x) * s.powf(1.5) + poly(&self.d, x) * omega).exp()
    }
}

/// Fits one law over all N of `points` with coefficients of `degree` in N.
pub fn fit_over_n(points: &[PointN], degree: usize) -> Result<FitN> {
    let flat: Vec<Point> = points
        .iter()
        .map(|p| Point {
            taper: p.taper,
            omega: p.omega,
            t_n: p.t_n,
        })
        .collect();
    check_positive(&flat)?;
    let k = degree + 1;
    let m = points.len();
    let design = Mat::<f64>::from_fn(m, 3 * k, |i, j| {
        let p = &points[i];
        let x = p.grains as f64 / 10.0;
        let s = 100.0 * p.taper;
        let basis = [1.0, s.powf(1.5), p.omega][j / k];
        basis * x.powi((j % k) as i32)
    });
    let rhs = Mat::<f64>::from_fn(m, 1, |i, _| points[i].t_n.ln());
    let (c, rank, condition) = lstsq(&design, &rhs, Form::Weibull)?;
    let mut f = FitN {
        ln_a: c[..k].to_vec(),
        b: c[k..2 * k].to_vec(),
        d: c[2 * k..].to_vec(),
        rank,
        condition,
        rms_log_residual: 0.0,
        max_abs_residual: 0.0,
        points: m,
    };
    let (mut sl, mut ma) = (0.0f64, 0.0f64);
    for p in points {
        let v = f.eval(p.grains, p.taper, p.omega);
        sl += (p.t_n.ln() - v.ln()).powi(2);
        ma = ma.max((p.t_n - v).abs());
    }
    f.rms_log_residual = (sl / m as f64).sqrt();
    f.max_abs_residual = ma;
    Ok(f)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(law: &Fit, noise: f64) -> Vec<Point> {
        // A deterministic pseudo-random sequence for noise (no rand crate).
        let mut seed = 12345u64;
        let mut next = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        let mut pts = Vec::new();
        for i in 0..=10 {
            for j in 0..=10 {
                let (q, w) = (i as f64 * 0.01, j as f64 * 0.01);
                pts.push(Point {
                    taper: q,
                    omega: w,
                    t_n: law.eval(q, w) * (1.0 + noise * next()),
                });
            }
        }
        pts
    }

    #[test]
    fn recovers_eq17_exactly_and_with_noise() {
        let truth = Fit::published_eq17();
        let f = fit(&grid(&truth, 0.0), Form::Paper).unwrap();
        assert!((f.a / truth.a - 1.0).abs() < 1e-9, "{}", f.a);
        for (x, y) in f.b.iter().zip(&truth.b).chain(f.d.iter().zip(&truth.d)) {
            assert!((x - y).abs() < 1e-6 * (1.0 + y.abs()), "{x} vs {y}");
        }
        assert!(f.rms_log_residual < 1e-10);
        assert_eq!(f.rank, 11);
        // 1e-3 relative noise: ln A within a few noise widths.
        let g = fit(&grid(&truth, 1e-3), Form::Paper).unwrap();
        assert!((g.a / truth.a - 1.0).abs() < 3e-3, "{}", g.a);
        assert!(g.rms_log_residual < 1e-3 && g.rms_log_residual > 1e-4);
    }

    #[test]
    fn free_exponents_are_recovered() {
        let truth = Fit {
            form: Form::Free,
            a: 0.3,
            b: vec![-0.02],
            d: vec![-6.0],
            c_exponent: 1.8,
            e_exponent: 0.8,
            ..Fit::published_eq17()
        };
        let f = fit(&grid(&truth, 0.0), Form::Free).unwrap();
        assert!(
            (f.c_exponent - 1.8).abs() < 1e-6 && (f.e_exponent - 0.8).abs() < 1e-6,
            "{f:?}"
        );
        assert!((f.a - 0.3).abs() < 1e-8);
    }

    #[test]
    fn published_eq17_reads_q_in_percent() {
        // N = 20, q = 10 %, ω = 0: the simulation gives 0.0640 (README).
        let t = Fit::published_eq17().eval(0.1, 0.0);
        assert!((t - 0.0636).abs() < 5e-4, "{t}");
    }

    #[test]
    fn n_dependent_law_is_recovered() {
        let truth = FitN {
            ln_a: vec![-0.9, -0.1, 0.01],
            b: vec![-0.03, -0.01, 0.001],
            d: vec![-5.0, -2.0, 0.1],
            rank: 0,
            condition: 0.0,
            rms_log_residual: 0.0,
            max_abs_residual: 0.0,
            points: 0,
        };
        let mut pts = Vec::new();
        for n in [10, 12, 15, 18, 20] {
            for i in 0..=5 {
                for j in 0..=5 {
                    let (q, w) = (0.02 * i as f64, 0.02 * j as f64);
                    pts.push(PointN {
                        grains: n,
                        taper: q,
                        omega: w,
                        t_n: truth.eval(n, q, w),
                    });
                }
            }
        }
        let f = fit_over_n(&pts, 2).unwrap();
        for (x, y) in f
            .ln_a
            .iter()
            .chain(&f.b)
            .chain(&f.d)
            .zip(truth.ln_a.iter().chain(&truth.b).chain(&truth.d))
        {
            assert!((x - y).abs() < 1e-8, "{x} vs {y}");
        }
        // A single N cannot determine an N-dependence.
        let one: Vec<PointN> = pts.iter().copied().filter(|p| p.grains == 10).collect();
        assert!(matches!(fit_over_n(&one, 2), Err(Error::RankDeficient { .. })));
    }

    #[test]
    fn bad_data_is_refused() {
        let truth = Fit::published_eq17();
        // One q value: the q columns are collinear with the intercept.
        let one_q: Vec<Point> = grid(&truth, 0.0).into_iter().filter(|p| p.taper == 0.05).collect();
        let e = fit(&one_q, Form::Weibull).unwrap_err();
        assert!(matches!(e, Error::RankDeficient { .. }), "{e}");
        let mut pts = grid(&truth, 0.0);
        pts[7].t_n = 0.0;
        pts[9].t_n = -1.0;
        let e = fit(&pts, Form::Paper).unwrap_err();
        assert!(matches!(e, Error::NonPositive { count: 2, .. }), "{e}");
    }
}
