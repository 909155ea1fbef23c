//! Closed forms of an isolated binary collision under F = k δ^n: the
//! largest overlap, the contact time, the peak force.

use crate::ContactLaw;

/// 2 ∫₀¹ (1 − x^{5/2})^{−1/2} dx = 2√π Γ(7/5)/Γ(9/10): the contact time of a binary Hertz
/// collision in units of δ_max / v.
pub const CONTACT_TIME_FACTOR: f64 = 2.943_275_184_324_706;

/// The exact closed forms of an isolated binary Hertz collision
/// (two grains, or a grain on a wall) at relative speed `v`.
///
/// F = k δ^{3/2}, reduced mass μ (μ = m for a grain on a wall):
/// δ_max = (5 μ v² / (4 k))^{2/5}, F_max = k δ_max^{3/2},
/// t_c = 2.943275 δ_max / v at ω = 0, and with the loss of Eq. (5)
/// t_c(ω) = t_c(0) [1 + (1 − ω)^{−1/2}] / 2 and e = √(1 − ω).
///
/// # References
///
/// Landau & Lifshitz, *Theory of Elasticity*, §9; Johnson, *Contact
/// Mechanics*, ch. 11; Doney & Sen (2005), Eq. (5).
///
/// For any exponent n of [`ContactLaw`] (F = k δ^n): δ_max =
/// ((n + 1) μ v² / (2k))^{1/(n+1)}, t_c = [`ContactLaw::contact_time_factor`]
/// × δ_max / v (π √(μ/k) at n = 1), and the loss law's factors are the same.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BinaryCollision {
    /// Stiffness k of F = k δ^n (Hertz: √R_eff / D), kN/mm^n.
    pub k: f64,
    /// Reduced mass μ, mg.
    pub mu_mg: f64,
    /// Relative approach speed, mm/µs (> 0).
    pub speed_mm_per_us: f64,
    /// The contact law (its exponent n).
    pub law: ContactLaw,
}

impl BinaryCollision {
    /// Maximum overlap δ_max = ((n + 1) μ v² / (2k))^{1/(n+1)}, mm
    /// ((5 μ v² / (4 k))^{2/5} for Hertz).
    pub fn delta_max_mm(&self) -> f64 {
        let (mu, v, k) = (self.mu_mg, self.speed_mm_per_us, self.k);
        if self.law.is_hertz() {
            (5.0 * mu * v * v / (4.0 * k)).powf(0.4)
        } else {
            let n = self.law.exponent();
            ((n + 1.0) * mu * v * v / (2.0 * k)).powf(1.0 / (n + 1.0))
        }
    }
    /// Peak force k δ_max^n, kN (unchanged by ω).
    pub fn peak_force_kn(&self) -> f64 {
        self.law.force(self.k, self.delta_max_mm())
    }
    /// Contact time at ω = 0, µs.
    pub fn contact_time_us(&self) -> f64 {
        let factor = if self.law.is_hertz() {
            CONTACT_TIME_FACTOR
        } else {
            self.law.contact_time_factor()
        };
        factor * self.delta_max_mm() / self.speed_mm_per_us
    }
    /// Contact time with the loss of Eq. (5), µs: the unloading half lasts
    /// (1 − ω)^{−1/2} times the loading half.
    pub fn contact_time_lossy_us(&self, omega: f64) -> f64 {
        self.contact_time_us() * 0.5 * (1.0 + 1.0 / (1.0 - omega).sqrt())
    }
    /// Coefficient of restitution √(1 − ω).
    pub fn restitution(omega: f64) -> f64 {
        (1.0 - omega).sqrt()
    }
    /// Largest local stiffness dF/dδ = n k δ_max^{n−1} reached, kN/mm.
    pub fn peak_stiffness_kn_per_mm(&self) -> f64 {
        self.law.stiffness(self.k, self.delta_max_mm())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// SiC, R = 5 mm, v = 0.01 mm/µs (PHYSICS-CHECKS.md).
    fn sic(wall: bool) -> BinaryCollision {
        let m = 4.0 / 3.0 * std::f64::consts::PI * 125.0 * 3.2;
        let (r_eff, mu) = if wall { (5.0, m) } else { (2.5, m / 2.0) };
        BinaryCollision {
            k: f64::sqrt(r_eff) / 0.003266,
            mu_mg: mu,
            speed_mm_per_us: 0.01,
            law: ContactLaw::HERTZ,
        }
    }

    #[test]
    fn published_sic_numbers() {
        let g = sic(false);
        assert!((g.delta_max_mm() - 0.0342).abs() < 5e-5);
        assert!((g.peak_force_kn() - 3.06).abs() < 5e-3);
        assert!((g.contact_time_us() - 10.1).abs() < 0.05);
        let w = sic(true);
        assert!((w.delta_max_mm() - 0.0393).abs() < 5e-5);
        assert!((w.peak_force_kn() - 5.33).abs() < 5e-3);
        assert!((w.contact_time_us() - 11.6).abs() < 0.05);
    }

    #[test]
    fn contact_time_factor_is_the_integral() {
        // 2 ∫₀¹ (1 − x^{5/2})^{−1/2} dx, substituting x = 1 − s² to remove
        // the endpoint singularity, by composite Simpson.
        let f = |s: f64| {
            let x: f64 = 1.0 - s * s;
            if s == 0.0 {
                // limit 2s / sqrt(1 - x^{5/2}) as s→0: 1 − x^{5/2} ≈ (5/2)s².
                2.0 / (2.5f64).sqrt()
            } else {
                2.0 * s / (1.0 - x.powf(2.5)).sqrt()
            }
        };
        let n = 20_000;
        let h = 1.0 / n as f64;
        let mut sum = f(0.0) + f(1.0);
        for i in 1..n {
            sum += if i % 2 == 1 { 4.0 } else { 2.0 } * f(i as f64 * h);
        }
        let integral = 2.0 * sum * h / 3.0;
        assert!((integral - CONTACT_TIME_FACTOR).abs() < 1e-9, "{integral}");
    }
}
