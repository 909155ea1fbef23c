//! The lane kernels: the portable step (compiled for the baseline target and
//! again with AVX2), the elastic and exact force passes, and the fused
//! AVX-512 kernel written with intrinsics (exact `sqrt` and `div`, no fused
//! multiply–add, so it gives the scalar integrator's bits), plus the opt-in
//! fast variant.

use super::{LANES, Lane, batch::VerletLanes};
use hertzchain_contact::blended_force;

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,fma")]
pub(super) fn step_avx512(s: &mut VerletLanes, m: usize) -> bool {
    fused_avx512(s, m, FusedLaw::Exact)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(super) fn step_avx2(s: &mut VerletLanes, m: usize) -> bool {
    step_body(s, m);
    near_any(s, m)
}

/// Whether any contact within the first `m + 1` of any lane passes the
/// sliding check's first test (f > 0 and |dδ/dt| ≤ gain · f, the test
/// [`VerletLanes::detect_sliding`] starts with), in one pass over the flat
/// rows that the compiler vectorises; the full check runs only then.
#[inline(always)]
pub(super) fn near_any(s: &VerletLanes, m: usize) -> bool {
    let rows = m.min(s.n) + 1;
    let (f, rp, gain) = (
        s.f[..rows].as_flattened(),
        s.rate_prev[..rows].as_flattened(),
        s.hold_gain[..rows].as_flattened(),
    );
    f.iter()
        .zip(rp)
        .zip(gain)
        .fold(false, |near, ((&f, &r), &g)| near | ((f > 0.0) & (r.abs() <= g * f)))
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,fma")]
pub(super) fn step_avx512_elastic(s: &mut VerletLanes, m: usize) {
    fused_avx512(s, m, FusedLaw::Elastic);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,fma")]
pub(super) fn step_avx512_fast(s: &mut VerletLanes, m: usize) -> bool {
    fused_avx512(s, m, FusedLaw::Fast)
}

/// Grains 1…m and contacts 0…m of every lane: the scalar step's operations
/// on flat arrays (grain-major, lanes side by side), so the compiler's loop
/// vectoriser turns each line into vector instructions.
#[inline(always)]
pub(super) fn step_body(s: &mut VerletLanes, m: usize) {
    step_with::<ExactForces>(s, m)
}

/// The contact-force pass of one step over flat arrays of equal length
/// (contact c's left body in `u0`/`v0`, its right body in `u1`/`v1`).
pub(super) trait ForcePass {
    #[allow(clippy::too_many_arguments)]
    fn forces(
        u0: &[f64],
        u1: &[f64],
        v0: &[f64],
        v1: &[f64],
        k: &[f64],
        keep: &[f64],
        gap: &[f64],
        expo: &[f64],
        f: &mut [f64],
        rp: &mut [f64],
    );
}

/// [`blended_force`] contact by contact: the scalar integrator's operations.
pub(super) struct ExactForces;

impl ForcePass for ExactForces {
    #[inline(always)]
    fn forces(
        u0: &[f64],
        u1: &[f64],
        v0: &[f64],
        v1: &[f64],
        k: &[f64],
        keep: &[f64],
        gap: &[f64],
        _expo: &[f64],
        f: &mut [f64],
        rp: &mut [f64],
    ) {
        let n = f.len();
        let (u0, u1, v0, v1, k, keep, gap, rp) = (
            &u0[..n],
            &u1[..n],
            &v0[..n],
            &v1[..n],
            &k[..n],
            &keep[..n],
            &gap[..n],
            &mut rp[..n],
        );
        for j in 0..n {
            let d = u0[j] - u1[j] - gap[j];
            let r = v0[j] - v1[j];
            f[j] = blended_force(k[j], keep[j], d, r, rp[j]);
            rp[j] = r;
        }
    }
}

/// The scalar integrator's ω = 0 loop ([`ContactTable::forces`]): the
/// Hertz force of overlaps above [`hertzchain_contact::OPEN_BELOW_MM`].
pub(super) struct ElasticForces;

impl ForcePass for ElasticForces {
    #[inline(always)]
    fn forces(
        u0: &[f64],
        u1: &[f64],
        _v0: &[f64],
        _v1: &[f64],
        k: &[f64],
        _keep: &[f64],
        gap: &[f64],
        _expo: &[f64],
        f: &mut [f64],
        _rp: &mut [f64],
    ) {
        let n = f.len();
        let (u0, u1, k, gap) = (&u0[..n], &u1[..n], &k[..n], &gap[..n]);
        for j in 0..n {
            let d = u0[j] - u1[j] - gap[j];
            let d = if d > hertzchain_contact::OPEN_BELOW_MM { d } else { 0.0 };
            f[j] = k[j] * d * d.sqrt();
        }
    }
}

#[inline(always)]
pub(super) fn step_with<P: ForcePass>(s: &mut VerletLanes, m: usize) {
    kick_drift(s, m);
    force_pass::<P>(s, m);
    kick(s, m);
}

/// Contacts 0…m of every lane through the pass `P` over flat rows.
#[inline(always)]
pub(super) fn force_pass<P: ForcePass>(s: &mut VerletLanes, m: usize) {
    {
        const L: usize = LANES;
        let len = (m + 1) * L;
        let (uf, vf) = (s.u.as_flattened(), s.v.as_flattened());
        let (u0, u1, v0, v1) = (&uf[..len], &uf[L..len + L], &vf[..len], &vf[L..len + L]);
        let k = &s.k.as_flattened()[..len];
        let keep = &s.keep.as_flattened()[..len];
        let gap = &s.gap.as_flattened()[..len];
        let expo = &s.exponent.as_flattened()[..len];
        let f = &mut s.f.as_flattened_mut()[..len];
        let rp = &mut s.rate_prev.as_flattened_mut()[..len];
        P::forces(u0, u1, v0, v1, k, keep, gap, expo, f, rp);
    }
}

/// A step of Hertz lanes of which some carry a body force (a column under
/// gravity): the force pass `P`, then [`kick_body_force`].
#[inline(always)]
pub(super) fn step_body_force<P: ForcePass>(s: &mut VerletLanes, m: usize) {
    kick_drift(s, m);
    force_pass::<P>(s, m);
    kick_body_force(s, m);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(super) fn step_avx2_body_force(s: &mut VerletLanes, m: usize, elastic: bool) {
    if elastic {
        step_body_force::<ElasticForces>(s, m)
    } else {
        step_body_force::<ExactForces>(s, m)
    }
}

/// The kick of the scalar integrator's loop with a body force or drag,
/// `(F_{i−1} − F_i)/m_i + g − (η/m_i) v_p + 0` with v_p = v + (dt/2) a (the
/// same operations in the same order, the absent term's and drive's zeros
/// included) for the chain's own grains of a lane with either (`g_rows` or
/// `drag_rows` ≠ 0), the plain kick `(F_{i−1} − F_i)/m_i` elsewhere: one
/// select per element, so the loop vectorises.
#[inline(always)]
pub(super) fn kick_body_force(s: &mut VerletLanes, m: usize) {
    kick_loaded::<false>(s, m)
}

/// [`kick_body_force`], with `DRIVE` also for a driven lane's grains
/// (`drive.on` ≠ 0), whose last term is their external acceleration
/// (`drive.ext`) instead of 0: the scalar kick of a driven chain.
#[inline(always)]
pub(super) fn kick_loaded<const DRIVE: bool>(s: &mut VerletLanes, m: usize) {
    const L: usize = LANES;
    let grains = L..(m + 1) * L;
    let ff = s.f.as_flattened();
    let (fl, fr) = (&ff[..m * L], &ff[L..(m + 1) * L]);
    let im = &s.inv_mass.as_flattened()[grains.clone()];
    let h = &s.half_rows.as_flattened()[grains.clone()];
    let g = &s.g_rows.as_flattened()[grains.clone()];
    let drag = &s.drag_rows.as_flattened()[grains.clone()];
    let v = &mut s.v.as_flattened_mut()[grains.clone()];
    let a = &mut s.a.as_flattened_mut()[grains];
    if DRIVE {
        let n = v.len();
        let ext = &s.drive.ext.as_flattened()[L..L + n];
        let on = &s.drive.on.as_flattened()[L..L + n];
        for j in 0..n {
            let plain = (fl[j] - fr[j]) * im[j];
            let vp = v[j] + h[j] * a[j];
            let loaded = plain + g[j] - drag[j] * vp + ext[j];
            a[j] = if (g[j] != 0.0) | (drag[j] != 0.0) | (on[j] != 0.0) {
                loaded
            } else {
                plain
            };
            v[j] += h[j] * a[j];
        }
        return;
    }
    let zero = 0.0;
    for j in 0..v.len() {
        let plain = (fl[j] - fr[j]) * im[j];
        let vp = v[j] + h[j] * a[j];
        let loaded = plain + g[j] - drag[j] * vp + zero;
        a[j] = if (g[j] != 0.0) | (drag[j] != 0.0) {
            loaded
        } else {
            plain
        };
        v[j] += h[j] * a[j];
    }
}

/// The first half kick and the drift of grains 1…m of every lane.
#[inline(always)]
pub(super) fn kick_drift(s: &mut VerletLanes, m: usize) {
    const L: usize = LANES;
    let grains = L..(m + 1) * L;
    {
        let u = &mut s.u.as_flattened_mut()[grains.clone()];
        let v = &mut s.v.as_flattened_mut()[grains.clone()];
        let a = &s.a.as_flattened()[grains.clone()];
        let dt = &s.dt_rows.as_flattened()[grains.clone()];
        let h = &s.half_rows.as_flattened()[grains.clone()];
        for j in 0..u.len() {
            v[j] += h[j] * a[j];
            u[j] += dt[j] * v[j];
        }
    }
}

/// The accelerations from the contact forces and the second half kick of
/// grains 1…m of every lane.
#[inline(always)]
pub(super) fn kick(s: &mut VerletLanes, m: usize) {
    const L: usize = LANES;
    let grains = L..(m + 1) * L;
    {
        let ff = s.f.as_flattened();
        let (fl, fr) = (&ff[..m * L], &ff[L..(m + 1) * L]);
        let im = &s.inv_mass.as_flattened()[grains.clone()];
        let h = &s.half_rows.as_flattened()[grains.clone()];
        let v = &mut s.v.as_flattened_mut()[grains.clone()];
        let a = &mut s.a.as_flattened_mut()[grains];
        for j in 0..v.len() {
            a[j] = (fl[j] - fr[j]) * im[j];
            v[j] += h[j] * a[j];
        }
    }
}

/// Force law of a fused AVX-512 step.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy, PartialEq, Eq)]
enum FusedLaw {
    /// [`blended_force`], exact `sqrt` and `div`, no FMA: the scalar bits.
    Exact,
    /// The ω = 0 loop of the scalar integrator.
    Elastic,
    /// Approximate `rsqrt14` / `rcp14` with Newton steps and FMA.
    Fast,
}

/// One Verlet step of every lane in a single pass over the rows with
/// AVX-512 intrinsics: for row i, kick–drift grain i + 1, the force of
/// contact i, then the acceleration and second kick of grain i; the rows in
/// flight stay in registers, so each row is loaded and stored once.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,fma")]
#[allow(unsafe_code)]
/// Returns whether any contact passed the sliding check's first test
/// (f > 0 and |dδ/dt| ≤ gain · f, [`VerletLanes::detect_sliding`]); always
/// false for the elastic law.
fn fused_avx512(s: &mut VerletLanes, m: usize, law: FusedLaw) -> bool {
    use std::arch::x86_64::*;
    assert!(m >= 1 && m <= s.n);
    let rows = s.n + 2;
    for x in [
        &s.u,
        &s.v,
        &s.a,
        &s.f,
        &s.rate_prev,
        &s.k,
        &s.keep,
        &s.gap,
        &s.inv_mass,
        &s.hold_gain,
    ] {
        assert!(x.len() >= rows);
    }
    // SAFETY: AVX-512F and FMA are enabled for this function (it is only
    // called after runtime detection); every row is a [f64; 8] of 64 bytes
    // and every row index used below is ≤ m + 1 ≤ n + 1 < rows (asserted).
    unsafe {
        let ld = |x: &Vec<Lane>, i: usize| _mm512_loadu_pd(x.as_ptr().add(i).cast::<f64>());
        let st = |x: &mut Vec<Lane>, i: usize, val: __m512d| _mm512_storeu_pd(x.as_mut_ptr().add(i).cast::<f64>(), val);
        let h = _mm512_loadu_pd(s.half.as_ptr());
        let dt = _mm512_loadu_pd(s.dt.as_ptr());
        let zero = _mm512_setzero_pd();
        let one = _mm512_set1_pd(1.0);
        let two = _mm512_set1_pd(2.0);
        let half = _mm512_set1_pd(0.5);
        let three_halves = _mm512_set1_pd(1.5);
        let tiny = _mm512_set1_pd(hertzchain_contact::OPEN_BELOW_MM);
        // Kick–drift: v += h a; u += dt v (no FMA, as the scalar step).
        let kick_drift = |u: __m512d, v: __m512d, a: __m512d| {
            let v = _mm512_add_pd(v, _mm512_mul_pd(h, a));
            let u = _mm512_add_pd(u, _mm512_mul_pd(dt, v));
            (u, v)
        };
        // Force of one contact from its two rows; returns (f, r).
        let force = |u0: __m512d,
                     u1: __m512d,
                     v0: __m512d,
                     v1: __m512d,
                     k: __m512d,
                     keep: __m512d,
                     gap: __m512d,
                     rp: __m512d| {
            let d = _mm512_sub_pd(_mm512_sub_pd(u0, u1), gap);
            let r = _mm512_sub_pd(v0, v1);
            let closed = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(d, tiny);
            if law == FusedLaw::Elastic {
                let dp = _mm512_maskz_mov_pd(closed, d);
                let val = _mm512_mul_pd(_mm512_mul_pd(k, dp), _mm512_sqrt_pd(dp));
                return (val, r);
            }
            let slope = _mm512_sub_pd(r, rp);
            let neg_r = _mm512_sub_pd(zero, r);
            let q = if law == FusedLaw::Fast {
                let mut inv = _mm512_rcp14_pd(slope);
                inv = _mm512_mul_pd(inv, _mm512_fnmadd_pd(slope, inv, two));
                inv = _mm512_mul_pd(inv, _mm512_fnmadd_pd(slope, inv, two));
                _mm512_mul_pd(neg_r, inv)
            } else {
                _mm512_div_pd(neg_r, slope)
            };
            // clamp(q, 0, 1); a NaN q only arises with slope = 0, masked below.
            let s0 = _mm512_min_pd(_mm512_max_pd(q, zero), one);
            let neg = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(slope, zero);
            let phi = _mm512_mask_blend_pd(neg, _mm512_sub_pd(one, s0), s0);
            let flat = _mm512_cmp_pd_mask::<_CMP_EQ_OQ>(slope, zero);
            let loading = _mm512_cmp_pd_mask::<_CMP_GE_OQ>(r, zero);
            let phi = _mm512_mask_blend_pd(flat, phi, _mm512_mask_blend_pd(loading, zero, one));
            let factor = if law == FusedLaw::Fast {
                _mm512_fmadd_pd(_mm512_sub_pd(one, keep), phi, keep)
            } else {
                _mm512_add_pd(keep, _mm512_mul_pd(_mm512_sub_pd(one, keep), phi))
            };
            let dp = _mm512_maskz_mov_pd(closed, d);
            let val = if law == FusedLaw::Fast {
                let dq = _mm512_mask_blend_pd(closed, one, d);
                let mut y = _mm512_rsqrt14_pd(dq);
                let hd = _mm512_mul_pd(half, dq);
                y = _mm512_mul_pd(y, _mm512_fnmadd_pd(hd, _mm512_mul_pd(y, y), three_halves));
                y = _mm512_mul_pd(y, _mm512_fnmadd_pd(hd, _mm512_mul_pd(y, y), three_halves));
                let d32 = _mm512_mul_pd(_mm512_mul_pd(dq, dq), y);
                _mm512_mul_pd(_mm512_mul_pd(k, d32), factor)
            } else {
                // ((k dp) √dp) · factor, as blended_force groups it.
                _mm512_mul_pd(_mm512_mul_pd(_mm512_mul_pd(k, dp), _mm512_sqrt_pd(dp)), factor)
            };
            (_mm512_maskz_mov_pd(closed, val), r)
        };
        // Row 1 and contact 0 (the left wall, row 0, never moves).
        let (mut ui, mut vi) = kick_drift(ld(&s.u, 1), ld(&s.v, 1), ld(&s.a, 1));
        st(&mut s.u, 1, ui);
        let (f0, r0) = force(
            ld(&s.u, 0),
            ui,
            ld(&s.v, 0),
            vi,
            ld(&s.k, 0),
            ld(&s.keep, 0),
            ld(&s.gap, 0),
            ld(&s.rate_prev, 0),
        );
        st(&mut s.f, 0, f0);
        // The sliding check's first test, f > 0 and |r| ≤ gain f, as
        // `detect_sliding` evaluates it (same operations).
        let near = |f: __m512d, r: __m512d, gain: __m512d| {
            _mm512_cmp_pd_mask::<_CMP_GT_OQ>(f, zero)
                & _mm512_cmp_pd_mask::<_CMP_LE_OQ>(_mm512_abs_pd(r), _mm512_mul_pd(gain, f))
        };
        let mut near_any: __mmask8 = 0;
        if law != FusedLaw::Elastic {
            st(&mut s.rate_prev, 0, r0);
            near_any |= near(f0, r0, ld(&s.hold_gain, 0));
        }
        let mut f_prev = f0;
        for i in 1..=m {
            let (mut un, mut vn) = (ld(&s.u, i + 1), ld(&s.v, i + 1));
            if i < m {
                (un, vn) = kick_drift(un, vn, ld(&s.a, i + 1));
                st(&mut s.u, i + 1, un);
            }
            let (fi, ri) = force(
                ui,
                un,
                vi,
                vn,
                ld(&s.k, i),
                ld(&s.keep, i),
                ld(&s.gap, i),
                ld(&s.rate_prev, i),
            );
            st(&mut s.f, i, fi);
            if law != FusedLaw::Elastic {
                st(&mut s.rate_prev, i, ri);
                near_any |= near(fi, ri, ld(&s.hold_gain, i));
            }
            let ai = _mm512_mul_pd(_mm512_sub_pd(f_prev, fi), ld(&s.inv_mass, i));
            vi = _mm512_add_pd(vi, _mm512_mul_pd(h, ai));
            st(&mut s.a, i, ai);
            st(&mut s.v, i, vi);
            (ui, vi, f_prev) = (un, vn, fi);
        }
        // Row m + 1 was kicked only if it is inside the window (it is not);
        // its velocity is unchanged, nothing to store.
        let _ = (ui, vi);
        near_any != 0
    }
}
