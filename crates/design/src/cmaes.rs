//! CMA-ES: the (μ/μ_w, λ) covariance matrix adaptation evolution strategy
//! with cumulative step-size adaptation and rank-one and rank-μ updates
//! (Hansen, "The CMA Evolution Strategy: A Tutorial", arXiv:1604.00772,
//! the default parameters of its Table 1), in the unit box of the design
//! variables. A sample outside the box is evaluated at its projection onto
//! the box and ranked with a penalty of its squared distance, so the
//! search learns the bounds.
//!
//! Written here rather than taken from a crate: the `cmaes` crate brings
//! nalgebra and its own random-number stack into a crate that needs neither,
//! and the strategy is a hundred lines over a symmetric eigensolver.

use rand_xoshiro::Xoroshiro128Plus;
use rand_xoshiro::rand_core::{RngCore, SeedableRng};

/// The costs of a generation of points, or why they could not be had.
pub(crate) type Costs<'a, E> = dyn FnMut(&[Vec<f64>]) -> Result<Vec<f64>, E> + 'a;

/// The strategy's population λ for `n` variables: 4 + ⌊3 ln n⌋.
pub fn population(n: usize) -> usize {
    4 + (3.0 * (n.max(1) as f64).ln()).floor() as usize
}

/// Minimises `cost` (a generation of points in the box `lo`…`hi` → their
/// costs) for `generations` generations of [`population`] points each,
/// from `x0` (or a uniform point of the box) with a step of 0.3 of the box.
/// Deterministic for a seed. `cost` may fail; the failure ends the search.
pub(crate) fn minimise<E>(
    lo: &[f64],
    hi: &[f64],
    x0: Option<&[f64]>,
    generations: usize,
    seed: u64,
    cost: &mut Costs<'_, E>,
) -> Result<(), E> {
    let n = lo.len();
    let mut rng = Xoroshiro128Plus::seed_from_u64(seed);
    let mut uniform = move || ((rng.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
    let lambda = population(n);
    let mu = lambda / 2;
    let raw: Vec<f64> = (1..=mu)
        .map(|i| ((lambda as f64 + 1.0) / 2.0).ln() - (i as f64).ln())
        .collect();
    let sum: f64 = raw.iter().sum();
    let w: Vec<f64> = raw.iter().map(|x| x / sum).collect();
    let mu_eff = 1.0 / w.iter().map(|x| x * x).sum::<f64>();
    let nf = n as f64;
    let c_sigma = (mu_eff + 2.0) / (nf + mu_eff + 5.0);
    let d_sigma = 1.0 + 2.0 * (((mu_eff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0) + c_sigma;
    let c_c = (4.0 + mu_eff / nf) / (nf + 4.0 + 2.0 * mu_eff / nf);
    let c_1 = 2.0 / ((nf + 1.3).powi(2) + mu_eff);
    let c_mu = (1.0 - c_1).min(2.0 * (mu_eff - 2.0 + 1.0 / mu_eff) / ((nf + 2.0).powi(2) + mu_eff));
    let chi_n = nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf));

    let to_unit = |x: &[f64]| -> Vec<f64> {
        x.iter()
            .zip(lo.iter().zip(hi))
            .map(|(x, (a, b))| {
                if b > a {
                    ((x - a) / (b - a)).clamp(0.0, 1.0)
                } else {
                    0.5
                }
            })
            .collect()
    };
    let mut m = match x0 {
        Some(x) => to_unit(x),
        None => (0..n).map(|_| uniform()).collect(),
    };
    let mut sigma = 0.3;
    let mut c = identity(n);
    let (mut b, mut d) = (identity(n), vec![1.0; n]);
    let mut p_sigma = vec![0.0; n];
    let mut p_c = vec![0.0; n];
    let mut gauss = Gauss::default();
    for g in 0..generations {
        // Samples y = B D z, x = m + σ y.
        let mut ys = Vec::with_capacity(lambda);
        let mut xs = Vec::with_capacity(lambda);
        for _ in 0..lambda {
            let z: Vec<f64> = (0..n).map(|_| gauss.next(&mut uniform)).collect();
            let y: Vec<f64> = (0..n)
                .map(|i| (0..n).map(|j| b[i * n + j] * d[j] * z[j]).sum())
                .collect();
            let x: Vec<f64> = (0..n).map(|i| m[i] + sigma * y[i]).collect();
            ys.push(y);
            xs.push(x);
        }
        let real: Vec<Vec<f64>> = xs
            .iter()
            .map(|x| {
                x.iter()
                    .zip(lo.iter().zip(hi))
                    .map(|(u, (a, b))| a + u.clamp(0.0, 1.0) * (b - a))
                    .collect()
            })
            .collect();
        let f = cost(&real)?;
        let ranked: Vec<f64> = xs
            .iter()
            .zip(&f)
            .map(|(x, f)| {
                let out: f64 = x.iter().map(|u| (u - u.clamp(0.0, 1.0)).powi(2)).sum();
                f + 10.0 * out
            })
            .collect();
        let mut order: Vec<usize> = (0..lambda).collect();
        order.sort_by(|&i, &j| ranked[i].total_cmp(&ranked[j]).then(i.cmp(&j)));
        // The weighted mean of the best μ steps.
        let y_w: Vec<f64> = (0..n).map(|i| (0..mu).map(|k| w[k] * ys[order[k]][i]).sum()).collect();
        for i in 0..n {
            m[i] += sigma * y_w[i];
        }
        // C^{-1/2} y_w = B D⁻¹ Bᵀ y_w.
        let bt_y: Vec<f64> = (0..n)
            .map(|j| (0..n).map(|i| b[i * n + j] * y_w[i]).sum::<f64>() / d[j])
            .collect();
        let inv_sqrt_c_y: Vec<f64> = (0..n).map(|i| (0..n).map(|j| b[i * n + j] * bt_y[j]).sum()).collect();
        let k_sigma = (c_sigma * (2.0 - c_sigma) * mu_eff).sqrt();
        for i in 0..n {
            p_sigma[i] = (1.0 - c_sigma) * p_sigma[i] + k_sigma * inv_sqrt_c_y[i];
        }
        let norm_p_sigma = p_sigma.iter().map(|x| x * x).sum::<f64>().sqrt();
        let h_sigma =
            norm_p_sigma / (1.0 - (1.0 - c_sigma).powi(2 * (g as i32 + 1))).sqrt() < (1.4 + 2.0 / (nf + 1.0)) * chi_n;
        let h = if h_sigma { 1.0 } else { 0.0 };
        let k_c = (c_c * (2.0 - c_c) * mu_eff).sqrt();
        for i in 0..n {
            p_c[i] = (1.0 - c_c) * p_c[i] + h * k_c * y_w[i];
        }
        let keep = 1.0 - c_1 - c_mu + (1.0 - h) * c_1 * c_c * (2.0 - c_c);
        for i in 0..n {
            for j in 0..=i {
                let rank_mu: f64 = (0..mu).map(|k| w[k] * ys[order[k]][i] * ys[order[k]][j]).sum();
                let v = keep * c[i * n + j] + c_1 * p_c[i] * p_c[j] + c_mu * rank_mu;
                c[i * n + j] = v;
                c[j * n + i] = v;
            }
        }
        sigma = (sigma * ((c_sigma / d_sigma) * (norm_p_sigma / chi_n - 1.0)).exp()).min(1.0);
        let (values, vectors) = symmetric_eigen(&c, n);
        d = values.iter().map(|v| v.max(1e-300).sqrt()).collect();
        b = vectors;
    }
    Ok(())
}

fn identity(n: usize) -> Vec<f64> {
    let mut a = vec![0.0; n * n];
    for i in 0..n {
        a[i * n + i] = 1.0;
    }
    a
}

/// Standard normal deviates by the Box–Muller transform (two per pair of
/// uniforms).
#[derive(Default)]
struct Gauss {
    spare: Option<f64>,
}

impl Gauss {
    fn next(&mut self, uniform: &mut dyn FnMut() -> f64) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let (u, v) = (uniform(), uniform());
        let r = (-2.0 * u.ln()).sqrt();
        let t = 2.0 * std::f64::consts::PI * v;
        self.spare = Some(r * t.sin());
        r * t.cos()
    }
}

/// Eigenvalues and eigenvectors (the columns of the row-major n × n result)
/// of the symmetric row-major matrix `a`, by cyclic Jacobi rotations.
pub(crate) fn symmetric_eigen(a: &[f64], n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut a = a.to_vec();
    let mut v = identity(n);
    let total: f64 = a.iter().map(|x| x * x).sum();
    for _sweep in 0..100 {
        let off: f64 = (0..n)
            .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| a[i * n + j].powi(2))
            .sum();
        if off <= 1e-30 * total.max(f64::MIN_POSITIVE) {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[p * n + q];
                if apq == 0.0 {
                    continue;
                }
                let theta = (a[q * n + q] - a[p * n + p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let cs = 1.0 / (t * t + 1.0).sqrt();
                let sn = t * cs;
                for k in 0..n {
                    let (akp, akq) = (a[k * n + p], a[k * n + q]);
                    a[k * n + p] = cs * akp - sn * akq;
                    a[k * n + q] = sn * akp + cs * akq;
                }
                for k in 0..n {
                    let (apk, aqk) = (a[p * n + k], a[q * n + k]);
                    a[p * n + k] = cs * apk - sn * aqk;
                    a[q * n + k] = sn * apk + cs * aqk;
                }
                for k in 0..n {
                    let (vkp, vkq) = (v[k * n + p], v[k * n + q]);
                    v[k * n + p] = cs * vkp - sn * vkq;
                    v[k * n + q] = sn * vkp + cs * vkq;
                }
            }
        }
    }
    ((0..n).map(|i| a[i * n + i]).collect(), v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobi_diagonalises_a_symmetric_matrix() {
        let n = 4;
        let a = [
            4.0, 1.0, 0.5, 0.0, //
            1.0, 3.0, 0.2, 0.1, //
            0.5, 0.2, 2.0, 0.3, //
            0.0, 0.1, 0.3, 1.0,
        ];
        let (values, v) = symmetric_eigen(&a, n);
        // A v_k = λ_k v_k and VᵀV = I.
        for k in 0..n {
            for i in 0..n {
                let av: f64 = (0..n).map(|j| a[i * n + j] * v[j * n + k]).sum();
                assert!((av - values[k] * v[i * n + k]).abs() < 1e-12);
            }
            for l in 0..n {
                let dot: f64 = (0..n).map(|i| v[i * n + k] * v[i * n + l]).sum();
                assert!((dot - f64::from(u8::from(k == l))).abs() < 1e-12);
            }
        }
        assert!((values.iter().sum::<f64>() - 10.0).abs() < 1e-12, "the trace");
    }

    /// An ill-conditioned, rotated ellipsoid in 10 dimensions (condition
    /// 10⁶): CMA-ES learns its shape and reaches 1e-10 of the minimum in
    /// 12 000 evaluations (2e-17 here).
    #[test]
    fn cmaes_minimises_a_rotated_ellipsoid_inside_its_box() {
        let n = 10;
        let (lo, hi) = (vec![-1.0; n], vec![2.0; n]);
        let centre: Vec<f64> = (0..n).map(|i| 0.1 * i as f64).collect();
        let f = |x: &[f64]| -> f64 {
            // Rotate by a fixed orthogonal mixing (pairs at 30°), scale by
            // 10^(6 i / (n − 1)).
            let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
            let d: Vec<f64> = x.iter().zip(&centre).map(|(x, c0)| x - c0).collect();
            let mut y = d.clone();
            for i in (0..n - 1).step_by(2) {
                y[i] = c * d[i] - s * d[i + 1];
                y[i + 1] = s * d[i] + c * d[i + 1];
            }
            y.iter()
                .enumerate()
                .map(|(i, y)| 10f64.powf(6.0 * i as f64 / (n - 1) as f64) * y * y)
                .sum()
        };
        let mut best = f64::INFINITY;
        let mut evaluations = 0;
        minimise::<()>(&lo, &hi, None, 1200, 7, &mut |xs| {
            evaluations += xs.len();
            let v: Vec<f64> = xs.iter().map(|x| f(x)).collect();
            best = v.iter().copied().fold(best, f64::min);
            Ok(v)
        })
        .unwrap();
        assert_eq!(evaluations, 1200 * population(n));
        assert!(best < 1e-10, "best {best:e}");
    }

    #[test]
    fn the_same_seed_gives_the_same_search() {
        let trace = |seed| {
            let mut seen = Vec::new();
            minimise::<()>(&[0.0, 0.0], &[1.0, 1.0], Some(&[0.9, 0.9]), 20, seed, &mut |xs| {
                seen.extend(xs.iter().flatten().copied());
                Ok(xs.iter().map(|x| (x[0] - 0.3).powi(2) + (x[1] - 0.6).powi(2)).collect())
            })
            .unwrap();
            seen
        };
        assert_eq!(trace(3), trace(3));
        assert_ne!(trace(3), trace(4));
        // Every point asked for lies in the box.
        assert!(trace(3).iter().all(|x| (0.0..=1.0).contains(x)));
    }
}
