//! Contact physics of hertzchain.
//!
//! Two neighbours overlap by δ = r_i + r_{i+1} − (z_{i+1} − z_i). While
//! δ > 0 they repel with the Hertz force
//!
//! ```text
//! F = (5/2) a δ^{3/2} = k δ^{3/2},   V = a δ^{5/2} = (2/5) k δ^{5/2},
//! a = (2/(5D)) √(R_i R_{i+1}/(R_i + R_{i+1})),   k = √R_eff / D,
//! ```
//!
//! with D the pair constant of Eq. (2) and, for a rigid wall (infinite
//! radius), R_eff = R_i. While a contact unloads (dδ/dt < 0) its force is
//! (1 − ω) times the loading force (Eq. 5); for one isolated collision this
//! gives the coefficient of restitution e = √(1 − ω) exactly.
//!
//! This crate knows nothing about time stepping: it turns overlaps and
//! overlap rates into forces and energies, and it gives the closed forms of
//! a binary Hertz collision that set time scales and serve as test oracles.
//!
//! # References
//!
//! Doney & Sen, Phys. Rev. E 72, 041304 (2005), Eqs. (1)–(5);
//! L. D. Landau and E. M. Lifshitz, *Theory of Elasticity*, §9;
//! K. L. Johnson, *Contact Mechanics*, ch. 11.

mod binary;
mod law;
mod model;
mod table;

pub use binary::{BinaryCollision, CONTACT_TIME_FACTOR};
pub use law::{ContactLaw, ln_gamma};
pub use model::{Error, Model};
pub use table::{ContactTable, Dashpot};

/// Hertz force F = k δ^{3/2} for δ > 0, else 0 (kN, with k in kN/mm^{3/2}, δ in mm).
#[inline(always)]
pub fn hertz_force(k: f64, delta_mm: f64) -> f64 {
    if delta_mm > 0.0 {
        k * delta_mm * delta_mm.sqrt()
    } else {
        0.0
    }
}

/// Hertz potential V = (2/5) k δ^{5/2} for δ > 0, else 0 (J).
#[inline(always)]
pub fn hertz_potential(k: f64, delta_mm: f64) -> f64 {
    if delta_mm > 0.0 {
        0.4 * k * delta_mm * delta_mm * delta_mm.sqrt()
    } else {
        0.0
    }
}

/// The contact force with the restitution law of Eq. (5): the Hertz force,
/// times `keep` = 1 − ω while the contact unloads (`rate` = dδ/dt < 0).
///
/// This is the one place the loss branch is decided; every integrator calls it.
#[inline(always)]
pub fn contact_force(k: f64, keep: f64, delta_mm: f64, rate: f64) -> f64 {
    let f = hertz_force(k, delta_mm);
    if rate < 0.0 { keep * f } else { f }
}

/// The loss branch of Eq. (5) averaged over a step: the Hertz force times
/// `keep + (1 − keep) φ`, where φ ∈ [0, 1] is the fraction of the step the
/// contact spends loading (dδ/dt ≥ 0).
///
/// A fixed-step integrator that applies the branch of one instant to a whole
/// step makes an O(dt) impulse error at every loading→unloading switch; with
/// φ from the zero of dδ/dt inside the step the error is O(dt²).
#[inline(always)]
pub fn contact_force_blended(k: f64, keep: f64, delta_mm: f64, loading_fraction: f64) -> f64 {
    hertz_force(k, delta_mm) * (keep + (1.0 - keep) * loading_fraction)
}

/// Overlaps at or below this count as open in the fixed-step force loops
/// ([`ContactTable::forces`] at ω = 0, [`blended_force`]): their force,
/// below 1e-297 kN, cannot change any resolved quantity, and it keeps
/// subnormal numbers (slow on every CPU) out of the precursor ahead of the
/// pulse. Over the paper's 2178-chain grid and the N = 20 chain at
/// dt = 10 ps the results are bit-identical with and without it.
pub const OPEN_BELOW_MM: f64 = 1e-200;

/// The force [`ContactTable::forces_blended`] applies to one contact:
/// [`contact_force_blended`] with φ = [`loading_fraction`](rate, rate −
/// rate_prev) where δ > [`OPEN_BELOW_MM`], else 0 — written with selects
/// only, so loops over many contacts (or many chains) vectorise. Where
/// δ > [`OPEN_BELOW_MM`] the operations are exactly those of the two
/// functions, bit for bit.
#[inline(always)]
pub fn blended_force(k: f64, keep: f64, delta_mm: f64, rate: f64, rate_prev: f64) -> f64 {
    let phi = loading_fraction_selects(rate, rate_prev);
    let open = !(delta_mm > OPEN_BELOW_MM);
    let dp = if open { 0.0 } else { delta_mm };
    let val = k * dp * dp.sqrt() * (keep + (1.0 - keep) * phi);
    if open { 0.0 } else { val }
}

/// [`loading_fraction`]`(rate, rate − rate_prev)` written with selects
/// only (the same operations), for loops that must vectorise.
#[inline(always)]
pub fn loading_fraction_selects(rate: f64, rate_prev: f64) -> f64 {
    let slope = rate - rate_prev;
    let s0 = (-rate / slope).clamp(0.0, 1.0);
    let phi = if slope < 0.0 { s0 } else { 1.0 - s0 };
    if slope == 0.0 {
        if rate >= 0.0 { 1.0 } else { 0.0 }
    } else {
        phi
    }
}

/// [`blended_force`] for any [`ContactLaw`]: the same selects with the
/// law's force in place of k δ √δ (the same bits for Hertz).
#[inline(always)]
pub fn blended_force_law(law: ContactLaw, k: f64, keep: f64, delta_mm: f64, rate: f64, rate_prev: f64) -> f64 {
    if law.is_hertz() {
        return blended_force(k, keep, delta_mm, rate, rate_prev);
    }
    if !(delta_mm > OPEN_BELOW_MM) {
        return 0.0;
    }
    law.force(k, delta_mm) * (keep + (1.0 - keep) * loading_fraction(rate, rate - rate_prev))
}

/// Fraction of the interval s ∈ [0, 1] on which the linear rate
/// `rate + slope · s` is ≥ 0 (`slope` = change of dδ/dt over the interval).
#[inline(always)]
pub fn loading_fraction(rate: f64, slope: f64) -> f64 {
    if slope == 0.0 {
        return if rate >= 0.0 { 1.0 } else { 0.0 };
    }
    let s0 = (-rate / slope).clamp(0.0, 1.0);
    if slope < 0.0 { s0 } else { 1.0 - s0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn force_is_minus_gradient_of_potential() {
        // F = dV/dδ, checked by central differences over several decades.
        let k = 484.1;
        for &d in &[1e-6, 1e-4, 1e-3, 0.01, 0.05] {
            let h = d * 1e-5;
            let dv = (hertz_potential(k, d + h) - hertz_potential(k, d - h)) / (2.0 * h);
            let f = hertz_force(k, d);
            assert!((dv - f).abs() <= 1e-8 * f, "δ = {d}: dV/dδ = {dv}, F = {f}");
        }
    }

    #[test]
    fn select_form_of_the_blended_force_is_bit_identical() {
        // Deterministic pseudo-random inputs covering open contacts, rates of
        // both signs, zero slope and switches inside the step.
        let mut x = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for i in 0..100_000 {
            let (k, keep) = (480.0 * (1.0 + next()), 0.9 + 0.1 * next());
            let d = if i % 5 == 0 {
                -1e-3 * next().abs()
            } else {
                0.02 * next()
            };
            let r = 0.01 * next();
            let rp = if i % 7 == 0 { r } else { r + 0.01 * next() };
            let reference = if d > OPEN_BELOW_MM {
                contact_force_blended(k, keep, d, loading_fraction(r, r - rp))
            } else {
                0.0
            };
            assert_eq!(
                blended_force(k, keep, d, r, rp).to_bits(),
                reference.to_bits(),
                "{k} {keep} {d} {r} {rp}"
            );
        }
    }

    #[test]
    fn open_contacts_carry_nothing() {
        assert_eq!(hertz_force(1.0, 0.0), 0.0);
        assert_eq!(hertz_force(1.0, -1e-3), 0.0);
        assert_eq!(hertz_potential(1.0, -1.0), 0.0);
        assert_eq!(contact_force(1.0, 0.5, -1.0, -1.0), 0.0);
    }

    #[test]
    fn loading_fraction_cases() {
        assert_eq!(loading_fraction(1.0, 0.0), 1.0);
        assert_eq!(loading_fraction(-1.0, 0.0), 0.0);
        // Rate falls from 1 to −1 over the step: loading for the first half.
        assert_eq!(loading_fraction(1.0, -2.0), 0.5);
        // Rate rises from −1 to 3: loading for the last three quarters.
        assert_eq!(loading_fraction(-1.0, 4.0), 0.75);
        // No zero inside the step.
        assert_eq!(loading_fraction(2.0, -1.0), 1.0);
        assert_eq!(loading_fraction(-2.0, 1.0), 0.0);
        let f = hertz_force(3.0, 0.02);
        assert!((contact_force_blended(3.0, 0.8, 0.02, 0.5) - 0.9 * f).abs() < 1e-15);
    }

    #[test]
    fn unloading_branch_is_reduced() {
        let f = hertz_force(2.0, 0.01);
        assert_eq!(contact_force(2.0, 0.9, 0.01, 1.0), f);
        assert_eq!(contact_force(2.0, 0.9, 0.01, 0.0), f);
        assert_eq!(contact_force(2.0, 0.9, 0.01, -1.0), 0.9 * f);
    }
}
