//! The Dormand–Prince 5(4) tableau (RK5(4)7M) and its continuous extension,
//! as a cited value, with the stage sum and the dense-output formula every
//! part of the solver shares.
//!
//! ```text
//!   c  |  a
//!  ----+-------------------------------------------------------------------
//!   0  |
//!  1/5 |  1/5
//! 3/10 |  3/40         9/40
//!  4/5 |  44/45       −56/15        32/9
//!  8/9 |  19372/6561  −25360/2187   64448/6561  −212/729
//!   1  |  9017/3168   −355/33       46732/5247   49/176  −5103/18656
//!   1  |  35/384       0            500/1113     125/192 −2187/6784   11/84
//!  ----+-------------------------------------------------------------------
//!   b  |  35/384       0            500/1113     125/192 −2187/6784   11/84   0
//!   b̂  |  5179/57600   0            7571/16695   393/640 −92097/339200 187/2100 1/40
//! ```
//!
//! The seventh stage is evaluated at the fifth-order solution (FSAL: first
//! same as last), so b is the last row of a and the next step's first slope
//! is this step's last. [`E`] holds b − b̂, the error estimator's weights;
//! [`D`] the coefficients of the fourth-order continuous extension of
//! dopri5.f.
//!
//! # References
//!
//! J. R. Dormand and P. J. Prince, *A family of embedded Runge–Kutta
//! formulae*, J. Comput. Appl. Math. 6, 19–26 (1980); E. Hairer,
//! S. P. Nørsett and G. Wanner, *Solving Ordinary Differential Equations I*,
//! 2nd ed., Table II.5.2 and the code dopri5.f (dense output, §II.6).

/// The stage matrix a_sj (row s: the weights of the slopes before stage s).
pub(super) const A: [[f64; 6]; 7] = [
    [0.0; 6],
    [0.2, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
        0.0,
    ],
    [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
    ],
];

/// b − b̂ (fifth minus fourth order weights): the error estimate's.
pub(super) const E: [f64; 7] = [
    71.0 / 57600.0,
    0.0,
    -71.0 / 16695.0,
    71.0 / 1920.0,
    -17253.0 / 339200.0,
    22.0 / 525.0,
    -1.0 / 40.0,
];

/// The dense output's coefficients d_j (dopri5.f).
pub(super) const D: [f64; 7] = [
    -12715105075.0 / 11282082432.0,
    0.0,
    87487479700.0 / 32700410799.0,
    -10690763975.0 / 1880347072.0,
    701980252875.0 / 199316789632.0,
    -1453857185.0 / 822651844.0,
    69997945.0 / 29380423.0,
];

/// The nodes c_s (the times of the stages in a step, as fractions of it).
pub(super) const C: [f64; 7] = [0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0];

/// `out[i] = y[i] + Σ_j w[j] k[j][i]`, the terms added in the order given:
/// a stage's state from the slopes before it (weights h a_sj).
#[inline(always)]
pub(super) fn stage_sum<const S: usize>(out: &mut [f64], y: &[f64], k: [&[f64]; S], w: [f64; S]) {
    let n = out.len();
    let (y, k) = (&y[..n], k.map(|kj| &kj[..n]));
    for i in 0..n {
        let mut acc = y[i];
        for j in 0..S {
            acc += w[j] * k[j][i];
        }
        out[i] = acc;
    }
}

/// Stage `s`'s state `ys = y + Σ_j a_sj k_j` (weights `a` = h A[s]) over
/// slices of one length: the non-zero entries of row s, in order
/// (A[6][1] = 0; checked by a test).
#[inline(always)]
pub(super) fn stage(s: usize, ys: &mut [f64], y: &[f64], k: [&[f64]; 7], a: &[f64; 6]) {
    match s {
        1 => stage_sum(ys, y, [k[0]], [a[0]]),
        2 => stage_sum(ys, y, [k[0], k[1]], [a[0], a[1]]),
        3 => stage_sum(ys, y, [k[0], k[1], k[2]], [a[0], a[1], a[2]]),
        4 => stage_sum(ys, y, [k[0], k[1], k[2], k[3]], [a[0], a[1], a[2], a[3]]),
        5 => stage_sum(ys, y, [k[0], k[1], k[2], k[3], k[4]], [a[0], a[1], a[2], a[3], a[4]]),
        _ => stage_sum(ys, y, [k[0], k[2], k[3], k[4], k[5]], [a[0], a[2], a[3], a[4], a[5]]),
    }
}

/// Component `i` of the dense output at θ = `th` from its coefficients `r`
/// (dopri5's form; the one formula every dense state uses).
#[inline(always)]
pub(super) fn dense_at(r: &[&[f64]; 5], th: f64, i: usize) -> f64 {
    let th1 = 1.0 - th;
    r[0][i] + th * (r[1][i] + th1 * (r[2][i] + th * (r[3][i] + th1 * r[4][i])))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The stage sums, the error estimate and the dense output skip exactly
    /// the zero entries of the tableau, and only those.
    #[test]
    fn the_unrolled_sums_skip_the_tableau_zeros_only() {
        let used: [&[usize]; 7] = [
            &[],
            &[0],
            &[0, 1],
            &[0, 1, 2],
            &[0, 1, 2, 3],
            &[0, 1, 2, 3, 4],
            &[0, 2, 3, 4, 5],
        ];
        for (s, row) in A.iter().enumerate() {
            for (j, a) in row.iter().enumerate() {
                assert_eq!(*a != 0.0, used[s].contains(&j), "A[{s}][{j}] = {a}");
            }
        }
        for (j, (e, d)) in E.iter().zip(D).enumerate() {
            assert_eq!(*e == 0.0, j == 1, "E[{j}] = {e}");
            assert_eq!(d == 0.0, j == 1, "D[{j}] = {d}");
        }
    }

    /// The tableau's order conditions that a transcription error would
    /// break: rows sum to the nodes, b sums to 1, b − b̂ to 0, and the
    /// fifth-order solution integrates t⁴ exactly (Σ b_j c_j⁴ = 1/5).
    #[test]
    fn the_tableau_meets_its_order_conditions() {
        for s in 1..7 {
            let row: f64 = A[s].iter().sum();
            assert!((row - C[s]).abs() < 1e-14, "row {s}: {row} vs c = {}", C[s]);
        }
        let b: [f64; 7] = std::array::from_fn(|j| if j < 6 { A[6][j] } else { 0.0 });
        assert!((b.iter().sum::<f64>() - 1.0).abs() < 1e-14);
        assert!(E.iter().sum::<f64>().abs() < 1e-15);
        for q in 1..=5 {
            let s: f64 = (0..7).map(|j| b[j] * C[j].powi(q - 1)).sum();
            assert!((s - 1.0 / f64::from(q)).abs() < 1e-14, "Σ b c^{} = {s}", q - 1);
        }
        // The embedded solution b̂ = b − E is fourth order (Σ b̂ c³ = 1/4)
        // but not fifth (Σ b̂ c⁴ ≠ 1/5).
        let bh: [f64; 7] = std::array::from_fn(|j| b[j] - E[j]);
        let q4: f64 = (0..7).map(|j| bh[j] * C[j].powi(3)).sum();
        let q5: f64 = (0..7).map(|j| bh[j] * C[j].powi(4)).sum();
        assert!((q4 - 0.25).abs() < 1e-14, "{q4}");
        assert!((q5 - 0.2).abs() > 1e-6, "{q5}");
    }
}
