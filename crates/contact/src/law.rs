//! The elastic contact law F = k δ^n (Hertz by default) with its potential,
//! stiffness and contact-time factor.

use crate::CONTACT_TIME_FACTOR;

/// The elastic law of a chain's contacts, F = k δ^n for δ > 0, with the
/// potential V = k δ^{n+1} / (n + 1).
///
/// n = 3/2 is the Hertz law of spheres, computed as k δ √δ (exactly the
/// operations of [`crate::hertz_force`], so Hertz chains keep their bits);
/// n = 1, 2, 5/2 and 3 by products too (k δ, k δ δ, k δ δ √δ, k δ δ δ:
/// [`Self::has_product_form`], which the SIMD lanes can step); any other n
/// uses `powf`. Integrators pick the law once per step, outside their
/// loops.
///
/// # References
///
/// K. L. Johnson, *Contact Mechanics*, ch. 4–5 (n = 1 cylinders, n = 3/2
/// spheres, n = 2 cones); V. F. Nesterenko, *Dynamics of Heterogeneous
/// Materials* (2001), §1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactLaw {
    n: f64,
}

impl ContactLaw {
    /// The Hertz law, n = 3/2.
    pub const HERTZ: ContactLaw = ContactLaw { n: 1.5 };

    /// The law F = k δ^n; `n` is validated where chains are built (1 ≤ n ≤ 10).
    pub fn new(n: f64) -> Self {
        ContactLaw { n }
    }
    /// The exponent n.
    #[inline]
    pub fn exponent(&self) -> f64 {
        self.n
    }
    /// Whether n = 3/2.
    #[inline]
    pub fn is_hertz(&self) -> bool {
        self.n == 1.5
    }
    /// Whether n is 1, 3/2, 2, 5/2 or 3: the force is then products and a
    /// square root (the forms the SIMD lanes evaluate with selects,
    /// [`Self::k_pow`]).
    #[inline]
    pub fn has_product_form(&self) -> bool {
        matches!(self.n, 1.0 | 1.5 | 2.0 | 2.5 | 3.0)
    }
    /// k δ^n for δ ≥ 0: (k δ) √δ for Hertz, k δ, (k δ) δ, ((k δ) δ) √δ and
    /// ((k δ) δ) δ for n = 1, 2, 5/2, 3 (in this order of operations), else
    /// k δ^n by `powf`.
    #[inline(always)]
    pub fn k_pow(&self, k: f64, delta_mm: f64) -> f64 {
        let (n, d) = (self.n, delta_mm);
        if n == 1.5 {
            k * d * d.sqrt()
        } else if n == 1.0 {
            k * d
        } else if n == 2.0 {
            k * d * d
        } else if n == 2.5 {
            k * d * d * d.sqrt()
        } else if n == 3.0 {
            k * d * d * d
        } else {
            k * d.powf(n)
        }
    }
    /// F = k δ^n for δ > 0, else 0, kN ([`Self::k_pow`]).
    #[inline(always)]
    pub fn force(&self, k: f64, delta_mm: f64) -> f64 {
        if !(delta_mm > 0.0) {
            0.0
        } else {
            self.k_pow(k, delta_mm)
        }
    }
    /// V = k δ^{n+1} / (n + 1) for δ > 0, else 0, J (k δ^n · δ / (n + 1)
    /// where the force has a product form).
    #[inline(always)]
    pub fn potential(&self, k: f64, delta_mm: f64) -> f64 {
        if !(delta_mm > 0.0) {
            0.0
        } else if self.is_hertz() {
            0.4 * k * delta_mm * delta_mm * delta_mm.sqrt()
        } else if self.has_product_form() {
            self.k_pow(k, delta_mm) * delta_mm / (self.n + 1.0)
        } else {
            k * delta_mm.powf(self.n + 1.0) / (self.n + 1.0)
        }
    }
    /// dF/dδ = n k δ^{n−1}, kN/mm.
    #[inline]
    pub fn stiffness(&self, k: f64, delta_mm: f64) -> f64 {
        if !(delta_mm > 0.0) {
            if self.n == 1.0 { k } else { 0.0 }
        } else if self.is_hertz() {
            1.5 * k * delta_mm.sqrt()
        } else {
            self.n * k * delta_mm.powf(self.n - 1.0)
        }
    }
    /// The overlap at which the force is `force_kn`: (F/k)^{1/n}, mm.
    #[inline]
    pub fn overlap_at(&self, k: f64, force_kn: f64) -> f64 {
        if self.is_hertz() {
            (force_kn / k).powf(2.0 / 3.0)
        } else {
            (force_kn / k).powf(1.0 / self.n)
        }
    }
    /// 2 ∫₀¹ (1 − x^{n+1})^{−1/2} dx = 2√π Γ(1 + 1/(n+1)) / Γ(1/2 + 1/(n+1)):
    /// the binary contact time in units of δ_max / v (π for n = 1,
    /// [`CONTACT_TIME_FACTOR`] for n = 3/2).
    pub fn contact_time_factor(&self) -> f64 {
        if self.is_hertz() {
            return CONTACT_TIME_FACTOR;
        }
        let a = 1.0 / (self.n + 1.0);
        2.0 * std::f64::consts::PI.sqrt() * (ln_gamma(1.0 + a) - ln_gamma(0.5 + a)).exp()
    }
}

/// ln Γ(x) for x > 0 (Lanczos, g = 7, nine terms: relative error ~1e-15).
pub fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection: Γ(x) Γ(1 − x) = π / sin(πx).
        return (std::f64::consts::PI / (std::f64::consts::PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + G + 0.5;
    for (i, c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contact_time_factors_are_the_integrals() {
        // n = 1: π exactly; n = 3/2: the Hertz constant; others by quadrature
        // of 2 ∫₀¹ (1 − x^{n+1})^{−1/2} dx with x = 1 − s².
        assert!((ContactLaw::new(1.0).contact_time_factor() - std::f64::consts::PI).abs() < 1e-13);
        for n in [1.2, 2.0, 2.5, 4.0] {
            let f = |s: f64| {
                let x: f64 = 1.0 - s * s;
                if s == 0.0 {
                    2.0 / (n + 1.0f64).sqrt()
                } else {
                    2.0 * s / (1.0 - x.powf(n + 1.0)).sqrt()
                }
            };
            let m = 20_000;
            let h = 1.0 / m as f64;
            let mut sum = f(0.0) + f(1.0);
            for i in 1..m {
                sum += if i % 2 == 1 { 4.0 } else { 2.0 } * f(i as f64 * h);
            }
            let integral = 2.0 * sum * h / 3.0;
            let got = ContactLaw::new(n).contact_time_factor();
            assert!((got - integral).abs() < 1e-9, "n = {n}: {got} vs {integral}");
        }
        // The general formula at n = 3/2 agrees with the constant.
        let a: f64 = 0.4;
        let general = 2.0 * std::f64::consts::PI.sqrt() * (ln_gamma(1.0 + a) - ln_gamma(0.5 + a)).exp();
        assert!((general - CONTACT_TIME_FACTOR).abs() < 1e-13, "{general}");
    }

    #[test]
    fn product_forms_are_the_power_to_rounding() {
        // k δ^n by products agrees with powf to a few ulps (the lanes
        // evaluate the products); other exponents take powf itself.
        for n in [1.0, 1.5, 2.0, 2.5, 3.0] {
            let law = ContactLaw::new(n);
            assert!(law.has_product_form());
            for d in [1e-9, 3.7e-4, 0.013, 0.7, 2.0] {
                let (got, want) = (law.force(1.7, d), 1.7 * f64::powf(d, n));
                assert!(
                    (got - want).abs() <= 4.0 * f64::EPSILON * want,
                    "n = {n}, δ = {d}: {got} vs {want}"
                );
                let (got, want) = (law.potential(1.7, d), 1.7 * f64::powf(d, n + 1.0) / (n + 1.0));
                assert!((got - want).abs() <= 6.0 * f64::EPSILON * want, "V, n = {n}, δ = {d}");
            }
        }
        let law = ContactLaw::new(1.7);
        assert!(!law.has_product_form());
        assert_eq!(law.force(1.7, 0.013), 1.7 * 0.013f64.powf(1.7));
    }

    #[test]
    fn force_is_the_gradient_of_the_potential_for_every_exponent() {
        for n in [1.0, 1.5, 2.0, 2.5] {
            let law = ContactLaw::new(n);
            for d in [1e-4, 1e-3, 0.02] {
                let h = d * 1e-5;
                let dv = (law.potential(3.0, d + h) - law.potential(3.0, d - h)) / (2.0 * h);
                assert!(
                    (dv - law.force(3.0, d)).abs() < 1e-8 * law.force(3.0, d),
                    "n = {n}, δ = {d}"
                );
                let ds = (law.force(3.0, d + h) - law.force(3.0, d - h)) / (2.0 * h);
                assert!((ds - law.stiffness(3.0, d)).abs() < 1e-7 * law.stiffness(3.0, d));
            }
        }
        // Hertz keeps the bits of hertz_force.
        assert_eq!(ContactLaw::HERTZ.force(2.0, 0.013), crate::hertz_force(2.0, 0.013));
        assert_eq!(
            ContactLaw::HERTZ.potential(2.0, 0.013),
            crate::hertz_potential(2.0, 0.013)
        );
    }
}
