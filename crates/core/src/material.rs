//! Grain and wall materials: the elastic constant D of Eq. (3) and Eq. (2)
//! for a pair.

use serde::{Deserialize, Serialize};

use crate::{Error, Result, units};

/// An elastic, isotropic grain or wall material.
///
/// The elastic constant is stored as the single-material D of Eq. (3),
/// `D = (3/2)(1 − σ²)/E` in mm²/kN; a pair of materials combines by Eq. (2),
/// see [`pair_d_coef`].
///
/// # References
///
/// Doney & Sen, Phys. Rev. E 72, 041304 (2005), Eqs. (2)–(3).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Density ρ, mg/mm³; finite and > 0.
    pub density_mg_per_mm3: f64,
    /// Elastic constant D = (3/2)(1 − σ²)/E, mm²/kN; finite and > 0.
    pub d_coef_mm2_per_kn: f64,
}

impl Material {
    /// Silicon carbide as used by Doney & Sen (2005): ρ = 3.2 mg/mm³,
    /// D = 0.003266 mm²/kN.
    pub fn silicon_carbide() -> Self {
        Material {
            density_mg_per_mm3: units::SIC_DENSITY_MG_PER_MM3,
            d_coef_mm2_per_kn: units::SIC_D_COEF_MM2_PER_KN,
        }
    }

    /// A material from density and D; both must be finite and positive.
    pub fn new(density_mg_per_mm3: f64, d_coef_mm2_per_kn: f64) -> Result<Self> {
        let m = Material {
            density_mg_per_mm3,
            d_coef_mm2_per_kn,
        };
        m.validate()?;
        Ok(m)
    }

    /// A material from density, Young's modulus E (GPa = kN/mm²) and Poisson
    /// ratio σ, with D = (3/2)(1 − σ²)/E (Eq. 3).
    ///
    /// Allowed: E finite and > 0, −1 < σ < 0.5.
    pub fn from_moduli(density_mg_per_mm3: f64, youngs_modulus_gpa: f64, poisson_ratio: f64) -> Result<Self> {
        if !(youngs_modulus_gpa.is_finite() && youngs_modulus_gpa > 0.0) {
            return Err(Error::invalid(
                "youngs_modulus_gpa",
                youngs_modulus_gpa,
                "Young's modulus must be finite and > 0 (GPa)",
            ));
        }
        if !(poisson_ratio > -1.0 && poisson_ratio < 0.5) {
            return Err(Error::invalid(
                "poisson_ratio",
                poisson_ratio,
                "the Poisson ratio of an isotropic elastic solid lies in −1 < σ < 0.5",
            ));
        }
        Material::new(
            density_mg_per_mm3,
            1.5 * (1.0 - poisson_ratio * poisson_ratio) / youngs_modulus_gpa,
        )
    }

    /// Checks density and D are finite and positive.
    pub fn validate(&self) -> Result<()> {
        if !(self.density_mg_per_mm3.is_finite() && self.density_mg_per_mm3 > 0.0) {
            return Err(Error::invalid(
                "density_mg_per_mm3",
                self.density_mg_per_mm3,
                "density must be finite and > 0 (mg/mm³)",
            ));
        }
        if !(self.d_coef_mm2_per_kn.is_finite() && self.d_coef_mm2_per_kn > 0.0) {
            return Err(Error::invalid(
                "d_coef_mm2_per_kn",
                self.d_coef_mm2_per_kn,
                "the elastic constant D must be finite and > 0 (mm²/kN)",
            ));
        }
        Ok(())
    }
}

/// The pair elastic constant of Eq. (2), mm²/kN:
/// `D = (3/4)[(1−σ_a²)/E_a + (1−σ_b²)/E_b] = (D_a + D_b)/2`
/// in terms of the single-material constants of Eq. (3).
pub fn pair_d_coef(a: &Material, b: &Material) -> f64 {
    0.5 * (a.d_coef_mm2_per_kn + b.d_coef_mm2_per_kn)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moduli_reproduce_eq3() {
        // E = 410 GPa, σ = 0.14: D = 1.5 (1 − 0.0196) / 410.
        let m = Material::from_moduli(3.2, 410.0, 0.14).unwrap();
        assert!((m.d_coef_mm2_per_kn - 1.5 * 0.9804 / 410.0).abs() < 1e-15);
    }

    #[test]
    fn same_material_pair_is_its_own_d() {
        let m = Material::silicon_carbide();
        assert_eq!(pair_d_coef(&m, &m), m.d_coef_mm2_per_kn);
    }

    #[test]
    fn rejects_bad_values() {
        let bad = [
            Material::new(0.0, 0.003),
            Material::new(f64::NAN, 0.003),
            Material::new(3.2, -1.0),
            Material::from_moduli(3.2, 400.0, 0.5),
            Material::from_moduli(3.2, 400.0, -1.0),
            Material::from_moduli(3.2, 0.0, 0.2),
        ];
        for b in bad {
            assert!(b.is_err(), "{b:?}");
        }
    }
}
