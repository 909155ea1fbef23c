//! Force exponents in the lanes: F = k δ^n for the n whose force is
//! products and a square root ([`ContactLaw::has_product_form`](hertzchain_contact::ContactLaw::has_product_form): 1, 3/2, 2,
//! 5/2, 3), each lane's n on its contact rows, the form picked per element
//! by selects in the operations of [`ContactLaw::k_pow`](hertzchain_contact::ContactLaw::k_pow), so a lane keeps
//! the scalar integrator's bits whatever its neighbours' exponents (other
//! n need `powf`, which does not vectorise: those chains run on their own).

use super::kernels::ForcePass;
use hertzchain_contact::OPEN_BELOW_MM;

/// [`ContactLaw::k_pow`](hertzchain_contact::ContactLaw::k_pow) of exponent `n` (one with a product form), with
/// selects: (k δ) √δ, k δ, (k δ) δ, ((k δ) δ) √δ or ((k δ) δ) δ.
#[inline(always)]
fn k_pow(k: f64, d: f64, n: f64) -> f64 {
    let kd = k * d;
    let root = d.sqrt();
    let kdd = kd * d;
    let low = if n == 1.5 { kd * root } else { kd };
    let high = if n == 2.5 {
        kdd * root
    } else if n == 3.0 {
        kdd * d
    } else {
        kdd
    };
    if n < 1.75 { low } else { high }
}

/// The elastic pass of the scalar integrator's ω = 0 loop for any law
/// with a product form: k δ^n of overlaps above [`OPEN_BELOW_MM`].
pub(super) struct LawElasticForces;

impl ForcePass for LawElasticForces {
    #[inline(always)]
    fn forces(
        u0: &[f64],
        u1: &[f64],
        _v0: &[f64],
        _v1: &[f64],
        k: &[f64],
        _keep: &[f64],
        gap: &[f64],
        expo: &[f64],
        f: &mut [f64],
        _rp: &mut [f64],
    ) {
        let n = f.len();
        let (u0, u1, k, gap, expo) = (&u0[..n], &u1[..n], &k[..n], &gap[..n], &expo[..n]);
        for j in 0..n {
            let d = u0[j] - u1[j] - gap[j];
            let d = if d > OPEN_BELOW_MM { d } else { 0.0 };
            f[j] = k_pow(k[j], d, expo[j]);
        }
    }
}

/// [`hertzchain_contact::blended_force_law`] contact by contact for any law
/// with a product form: the law's force times the branch blend, with the
/// selects of [`hertzchain_contact::blended_force`].
pub(super) struct LawExactForces;

impl ForcePass for LawExactForces {
    #[inline(always)]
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
    ) {
        let n = f.len();
        let (u0, u1, v0, v1, k, keep, gap, expo, rp) = (
            &u0[..n],
            &u1[..n],
            &v0[..n],
            &v1[..n],
            &k[..n],
            &keep[..n],
            &gap[..n],
            &expo[..n],
            &mut rp[..n],
        );
        for j in 0..n {
            let d = u0[j] - u1[j] - gap[j];
            let r = v0[j] - v1[j];
            let phi = hertzchain_contact::loading_fraction_selects(r, rp[j]);
            let open = !(d > OPEN_BELOW_MM);
            let dp = if open { 0.0 } else { d };
            let val = k_pow(k[j], dp, expo[j]) * (keep[j] + (1.0 - keep[j]) * phi);
            f[j] = if open { 0.0 } else { val };
            rp[j] = r;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_select_form_is_the_laws_own() {
        for n in [1.0, 1.5, 2.0, 2.5, 3.0] {
            let law = hertzchain_contact::ContactLaw::new(n);
            for d in [0.0, 1e-12, 3.7e-4, 0.013, 0.7] {
                assert_eq!(
                    k_pow(1.7, d, n).to_bits(),
                    law.k_pow(1.7, d).to_bits(),
                    "n = {n}, δ = {d}"
                );
            }
        }
    }
}
