//! The elastic Hertz step fused into one pass over the rows for AVX2: the
//! kick–drift of grain i + 1, contact i's force and grain i's kick in one
//! iteration, the state carried in registers, as the fused AVX-512 kernel
//! does. A row of [`LANES`] = 8 lanes is two 256-bit halves, stepped side by
//! side (two independent chains of operations). The operations and their
//! order are [`super::kernels::step_with`]'s with the elastic pass, so the
//! bits are the same (no FMA); it reads and writes each row once where the
//! three separate passes stream every row three times.

use super::{LANES, Lane, VerletLanes};

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(unsafe_code)] // the intrinsics; see the SAFETY note
pub(super) fn step_avx2_elastic_fused(s: &mut VerletLanes, m: usize) {
    use std::arch::x86_64::*;
    const HALF: usize = LANES / 2;
    assert!(m >= 1 && m <= s.n);
    let rows = s.n + 2;
    for x in [&s.u, &s.v, &s.a, &s.f, &s.k, &s.gap, &s.inv_mass] {
        assert!(x.len() >= rows);
    }
    // SAFETY: AVX2 is enabled for this function (it is only called after
    // runtime detection); every row is a [f64; 8], read or written as two
    // unaligned 4-wide halves at offsets 0 and 4, and every row index used
    // below is ≤ m + 1 ≤ n + 1 < rows (asserted).
    unsafe {
        let ld = |x: &Vec<Lane>, i: usize, o: usize| _mm256_loadu_pd(x.as_ptr().add(i).cast::<f64>().add(o));
        let st = |x: &mut Vec<Lane>, i: usize, o: usize, val: __m256d| {
            _mm256_storeu_pd(x.as_mut_ptr().add(i).cast::<f64>().add(o), val)
        };
        let h = [
            _mm256_loadu_pd(s.half.as_ptr()),
            _mm256_loadu_pd(s.half.as_ptr().add(HALF)),
        ];
        let dt = [_mm256_loadu_pd(s.dt.as_ptr()), _mm256_loadu_pd(s.dt.as_ptr().add(HALF))];
        let zero = _mm256_setzero_pd();
        let tiny = _mm256_set1_pd(hertzchain_contact::OPEN_BELOW_MM);
        // v += h a; u += dt v.
        let kick_drift = |u: __m256d, v: __m256d, a: __m256d, j: usize| {
            let v = _mm256_add_pd(v, _mm256_mul_pd(h[j], a));
            let u = _mm256_add_pd(u, _mm256_mul_pd(dt[j], v));
            (u, v)
        };
        // k · d⁺ · √d⁺ with d⁺ = d where d > OPEN_BELOW_MM, else +0.
        let force = |u0: __m256d, u1: __m256d, k: __m256d, gap: __m256d| {
            let d = _mm256_sub_pd(_mm256_sub_pd(u0, u1), gap);
            let closed = _mm256_cmp_pd::<_CMP_GT_OQ>(d, tiny);
            let dp = _mm256_blendv_pd(zero, d, closed);
            _mm256_mul_pd(_mm256_mul_pd(k, dp), _mm256_sqrt_pd(dp))
        };
        let (mut ui, mut vi, mut f_prev) = ([zero; 2], [zero; 2], [zero; 2]);
        for j in 0..2 {
            let o = j * HALF;
            // Row 1 and contact 0 (the left wall, row 0, never moves).
            (ui[j], vi[j]) = kick_drift(ld(&s.u, 1, o), ld(&s.v, 1, o), ld(&s.a, 1, o), j);
            st(&mut s.u, 1, o, ui[j]);
            f_prev[j] = force(ld(&s.u, 0, o), ui[j], ld(&s.k, 0, o), ld(&s.gap, 0, o));
            st(&mut s.f, 0, o, f_prev[j]);
        }
        for i in 1..=m {
            for j in 0..2 {
                let o = j * HALF;
                let (mut un, mut vn) = (ld(&s.u, i + 1, o), ld(&s.v, i + 1, o));
                if i < m {
                    (un, vn) = kick_drift(un, vn, ld(&s.a, i + 1, o), j);
                    st(&mut s.u, i + 1, o, un);
                }
                let fi = force(ui[j], un, ld(&s.k, i, o), ld(&s.gap, i, o));
                st(&mut s.f, i, o, fi);
                let ai = _mm256_mul_pd(_mm256_sub_pd(f_prev[j], fi), ld(&s.inv_mass, i, o));
                let v = _mm256_add_pd(vi[j], _mm256_mul_pd(h[j], ai));
                st(&mut s.a, i, o, ai);
                st(&mut s.v, i, o, v);
                (ui[j], vi[j], f_prev[j]) = (un, vn, fi);
            }
        }
    }
}
