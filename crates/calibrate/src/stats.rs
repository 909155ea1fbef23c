//! Uncertainty at the optimum: the covariance s² (JᵀJ)⁻¹, 95 % intervals,
//! the correlation matrix, and the parameters the data cannot determine.

use nalgebra::{DMatrix, SymmetricEigen};

/// What the data say of the parameters at the optimum.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Uncertainty {
    /// Per parameter: its standard error (None where undetermined).
    pub std_err: Vec<Option<f64>>,
    /// Per parameter: whether the data determine it.
    pub determined: Vec<bool>,
    /// Correlations among the determined parameters (None elsewhere; 1 on
    /// the diagonal of a determined one).
    pub correlation: Vec<Vec<Option<f64>>>,
    /// The 97.5 % quantile of Student's t at the residuals' degrees of
    /// freedom.
    pub t_quantile: f64,
    /// The residuals' variance estimate s² = Σ r² / (m − p).
    pub s2: f64,
    /// The condition number of the scaled information matrix.
    pub condition: f64,
}

/// Eigenvalues of the scaled information matrix below this fraction of
/// the largest mark a direction the data cannot see.
const NEAR_SINGULAR: f64 = 1e-10;

/// The 97.5 % quantile of Student's t with `nu` degrees of freedom: the
/// Cornish–Fisher expansion about the normal quantile to ν⁻⁴ (within
/// 0.2 % at ν = 3, 1e-6 at ν = 30).
pub(crate) fn t975(nu: f64) -> f64 {
    let z: f64 = 1.959_963_984_540_054;
    let (z3, z5, z7, z9) = (z.powi(3), z.powi(5), z.powi(7), z.powi(9));
    z + (z3 + z) / (4.0 * nu)
        + (5.0 * z5 + 16.0 * z3 + 3.0 * z) / (96.0 * nu * nu)
        + (3.0 * z7 + 19.0 * z5 + 17.0 * z3 - 15.0 * z) / (384.0 * nu.powi(3))
        + (79.0 * z9 + 776.0 * z7 + 1482.0 * z5 - 1920.0 * z3 - 945.0 * z) / (92160.0 * nu.powi(4))
}

/// The uncertainty of parameters x from the Jacobian `jac` (m × p, in the
/// parameters' own units) and the residuals `r` at the optimum; `width`
/// is each parameter's box (an interval wider than it counts as
/// undetermined).
pub(crate) fn uncertainty(jac: &DMatrix<f64>, r: &[f64], width: &[f64]) -> Uncertainty {
    let (m, p) = jac.shape();
    let dof = (m - p).max(1) as f64;
    let s2 = r.iter().map(|x| x * x).sum::<f64>() / dof;
    let a = jac.transpose() * jac;
    let norm: Vec<f64> = (0..p).map(|j| a[(j, j)].sqrt()).collect();
    let mut determined: Vec<bool> = norm.iter().map(|&n| n > 0.0 && n.is_finite()).collect();
    // Directions of the scaled information matrix the data barely see:
    // the parameters that make them up are undetermined.
    let scaled = |set: &[usize]| {
        DMatrix::from_fn(set.len(), set.len(), |i, j| {
            a[(set[i], set[j])] / (norm[set[i]] * norm[set[j]])
        })
    };
    let mut condition = 1.0;
    let t_quantile = t975(dof);
    let mut std_err = vec![None; p];
    let mut correlation = vec![vec![None; p]; p];
    // Drop what the data cannot see, then what they pin no better than the
    // box, and recompute the rest without it, until nothing changes: the
    // intervals of the determined parameters are conditional on the others.
    for _pass in 0..=p {
        for _round in 0..p {
            let set: Vec<usize> = (0..p).filter(|&j| determined[j]).collect();
            if set.is_empty() {
                break;
            }
            let eig = SymmetricEigen::new(scaled(&set));
            let max = eig.eigenvalues.max();
            let min = eig.eigenvalues.min();
            condition = if min > 0.0 { max / min } else { f64::INFINITY };
            if min > NEAR_SINGULAR * max {
                break;
            }
            // The parameter that dominates the weakest direction goes first.
            let v = eig.eigenvectors.column(eig.eigenvalues.imin());
            let worst = (0..set.len())
                .max_by(|&i, &j| v[i].abs().total_cmp(&v[j].abs()))
                .unwrap_or(0);
            determined[set[worst]] = false;
        }
        let set: Vec<usize> = (0..p).filter(|&j| determined[j]).collect();
        std_err = vec![None; p];
        correlation = vec![vec![None; p]; p];
        // (The set is well conditioned now: a plain inverse.)
        if let Some(ci) = scaled(&set).try_inverse() {
            for (i, &pi) in set.iter().enumerate() {
                let var = s2 * ci[(i, i)] / (norm[pi] * norm[pi]);
                std_err[pi] = (var >= 0.0).then(|| var.sqrt());
                for (j, &pj) in set.iter().enumerate() {
                    correlation[pi][pj] = Some(ci[(i, j)] / (ci[(i, i)] * ci[(j, j)]).sqrt());
                }
            }
        }
        // An interval wider than the box: the data do not pin the value.
        let wide: Vec<usize> = set
            .iter()
            .copied()
            .filter(|&j| std_err[j].is_none_or(|e| t_quantile * e > width[j]))
            .collect();
        if wide.is_empty() {
            break;
        }
        for j in wide {
            determined[j] = false;
        }
    }
    for j in 0..p {
        if !determined[j] {
            std_err[j] = None;
        }
    }
    Uncertainty {
        std_err,
        determined,
        correlation,
        t_quantile,
        s2,
        condition,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn student_quantiles_match_the_tables() {
        for (nu, t) in [
            (3.0, 3.182_446),
            (10.0, 2.228_139),
            (30.0, 2.042_272),
            (1000.0, 1.962_339),
        ] {
            assert!(
                (t975(nu) - t).abs() < if nu < 5.0 { 2e-3 } else { 1e-5 } * t,
                "ν = {nu}: {} vs {t}",
                t975(nu)
            );
        }
    }

    #[test]
    fn a_straight_line_has_its_textbook_intervals_and_a_blind_parameter_is_named() {
        // y = a + b t + noise, fitted: Var(b) = s² / Σ(t − t̄)²; a third
        // parameter with no effect (a zero column) is undetermined.
        let t: Vec<f64> = (0..10).map(f64::from).collect();
        let noise = [0.1, -0.2, 0.05, 0.0, 0.15, -0.1, -0.05, 0.2, -0.15, 0.0];
        let jac = DMatrix::from_fn(10, 3, |i, j| [1.0, t[i], 0.0][j]);
        let u = uncertainty(&jac, &noise, &[10.0, 10.0, 1.0]);
        assert_eq!(u.determined, [true, true, false]);
        let s2 = noise.iter().map(|x| x * x).sum::<f64>() / 7.0;
        let sxx: f64 = t.iter().map(|x| (x - 4.5) * (x - 4.5)).sum();
        assert!((u.std_err[1].unwrap() - (s2 / sxx).sqrt()).abs() < 1e-12);
        assert!((u.std_err[0].unwrap() - (s2 * (0.1 + 4.5 * 4.5 / sxx)).sqrt()).abs() < 1e-12);
        let r = u.correlation[0][1].unwrap();
        assert!((r + 4.5 / (sxx / 10.0 + 4.5 * 4.5).sqrt()).abs() < 1e-12, "{r}");
        assert_eq!(u.correlation[2][0], None);
        // Two columns that are the same direction: one of them is named.
        let jac = DMatrix::from_fn(10, 2, |i, j| [t[i], 2.0 * t[i]][j]);
        let u = uncertainty(&jac, &noise, &[1.0, 1.0]);
        assert_eq!(u.determined.iter().filter(|d| !**d).count(), 1, "{:?}", u.determined);
    }
}
