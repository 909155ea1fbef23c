//! `ChainSpec`: what a scene says about its chain (shape, materials, ends,
//! loss, initial velocities, gaps, contact law, disorder, load, body
//! force, dissipation, drive) and its validation into a `Chain`.

use serde::{Deserialize, Serialize};

use crate::{Chain, Error, Material, Result, units};

/// The radii of a chain.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Shape {
    /// Tapered chain: r₁ = `radius_mm`, r_{i+1} = (1 − q) r_i; the impulse
    /// enters the largest grain. Allowed: grains ≥ 2, 0 ≤ q < 1.
    Tapered {
        /// Number of grains N.
        grains: usize,
        /// Tapering q (a fraction, 0.1 = 10 %).
        taper: f64,
        /// Radius of grain 1, mm.
        radius_mm: f64,
    },
    /// Inverse tapered chain: r₁ = `radius_mm`, r_{i+1} = (1 + q) r_i; the
    /// impulse enters the smallest grain (Doney & Sen, Fig. 9).
    /// Allowed: grains ≥ 2, q ≥ 0 with every radius and mass finite.
    Inverse {
        /// Number of grains N.
        grains: usize,
        /// Tapering q (a fraction).
        taper: f64,
        /// Radius of grain 1 (the smallest), mm.
        radius_mm: f64,
    },
    /// Equal grains of radius `radius_mm`.
    Monodisperse {
        /// Number of grains N.
        grains: usize,
        /// Radius of every grain, mm.
        radius_mm: f64,
    },
    /// Any list of radii, grain 1 first. Allowed: at least one grain.
    Explicit {
        /// Radii, mm.
        radii_mm: Vec<f64>,
    },
    /// A unit of grains repeated `repeat` times, each successive unit
    /// scaled by 1 − q (the decorated tapered chains of Doney & Sen,
    /// PRL 97, 155502 (2006)), then an optional tail of fixed radii.
    /// Allowed: a non-empty unit, repeat ≥ 1, 0 ≤ q < 1, 2 grains or more.
    Pattern {
        /// Radii of one unit, mm, first grain first.
        unit_mm: Vec<f64>,
        /// Number of units K.
        repeat: usize,
        /// Taper q between successive units.
        taper: f64,
        /// Radii after the last unit, mm (unscaled).
        #[serde(default)]
        tail_mm: Vec<f64>,
    },
}

/// How the draws of a [`Disorder`] are distributed: each has mean 1 and
/// standard deviation `relative` (the disorder's strength).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Distribution {
    /// Uniform on [1 − √3 s, 1 + √3 s] (needs s < 1/√3); the default.
    #[default]
    Uniform,
    /// Normal N(1, s²), redrawn until positive.
    Normal,
    /// Log-normal with mean 1 and standard deviation s.
    Lognormal,
}

/// Seeded, portable disorder of a chain: every grain's radius (or mass)
/// multiplied by an independent draw of mean 1 and standard deviation
/// `relative`.
///
/// The stream is documented so a seed means the same chain on every
/// machine and version: ChaCha8 (rand_chacha's `ChaCha8Rng::seed_from_u64`)
/// gives 64-bit words, each mapped to a uniform u = (w >> 11) 2⁻⁵³ in
/// [0, 1); uniform draws use one u, normal draws the Box–Muller pair
/// √(−2 ln(1 − u₁)) cos(2π u₂) (one normal per pair; a draw ≤ 0 is
/// redrawn), log-normal draws exp(μ + σ z) with σ² = ln(1 + s²),
/// μ = −σ²/2. Grains are drawn in order from grain 1.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Disorder {
    /// The standard deviation s of the multiplier (0.05 = 5 %); finite, ≥ 0.
    pub relative: f64,
    /// Whether the multiplier acts on the masses (radii then change by its
    /// cube root) instead of the radii.
    #[serde(default)]
    pub on_mass: bool,
    /// The distribution.
    pub distribution: Distribution,
    /// The seed.
    pub seed: u64,
}

impl Disorder {
    /// The multipliers for `n` grains.
    pub fn multipliers(&self, n: usize) -> Result<Vec<f64>> {
        use rand_chacha::rand_core::{RngCore, SeedableRng};
        let s = self.relative;
        if !(s.is_finite() && s >= 0.0) {
            return Err(Error::invalid(
                "relative",
                s,
                "the disorder strength must be finite and ≥ 0",
            ));
        }
        if self.distribution == Distribution::Uniform && s >= 1.0 / 3f64.sqrt() {
            return Err(Error::invalid(
                "relative",
                s,
                "a uniform disorder needs s < 1/√3 ≈ 0.577 (radii stay positive)",
            ));
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(self.seed);
        let mut unit = || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        let normal = |unit: &mut dyn FnMut() -> f64| {
            let (u1, u2) = (unit(), unit());
            (-2.0 * (1.0 - u1).ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
        };
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            let x = match self.distribution {
                Distribution::Uniform => 1.0 + 3f64.sqrt() * s * (2.0 * unit() - 1.0),
                Distribution::Normal => {
                    let mut x = 1.0 + s * normal(&mut unit);
                    let mut tries = 0;
                    while !(x > 0.0) {
                        x = 1.0 + s * normal(&mut unit);
                        tries += 1;
                        if tries > 1000 {
                            return Err(Error::invalid(
                                "relative",
                                s,
                                "a normal disorder this strong has almost no positive draws; use a lognormal one",
                            ));
                        }
                    }
                    x
                }
                Distribution::Lognormal => {
                    let sigma2 = (1.0 + s * s).ln();
                    (-0.5 * sigma2 + sigma2.sqrt() * normal(&mut unit)).exp()
                }
            };
            out.push(if self.on_mass { x.cbrt() } else { x });
        }
        Ok(out)
    }
}

/// What bounds the chain at one end.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum End {
    /// A rigid wall: a sphere of infinite radius of the given material, so the
    /// contact's effective radius is the grain's radius.
    Wall {
        /// Material of the wall (enters D of Eq. 2).
        material: Material,
    },
    /// No contact: the end grain moves freely.
    Free,
}

impl End {
    /// A wall of silicon carbide, as in Doney & Sen (2005).
    pub fn sic_wall() -> Self {
        End::Wall {
            material: Material::silicon_carbide(),
        }
    }
    /// Whether this end is a wall.
    pub fn is_wall(&self) -> bool {
        matches!(self, End::Wall { .. })
    }
}

/// The initial velocities.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Initial {
    /// Grain 1 moves at `velocity_mm_per_us` into the chain (towards grain 2),
    /// every other grain is at rest.
    Struck {
        /// Velocity v₀ of grain 1, mm/µs; finite.
        velocity_mm_per_us: f64,
    },
    /// One velocity per grain, mm/µs, positive towards grain N.
    Velocities {
        /// Velocities, grain 1 first.
        velocities_mm_per_us: Vec<f64>,
    },
}

/// A static precompression of the chain between its two walls.
///
/// At t = 0 the walls hold the chain compressed and at rest: every contact
/// carries the same static force F0 (there is no body force), so contact c
/// starts at its equilibrium overlap δ0_c = (F0/k_c)^{1/n}; the impulse is
/// added on top. Displacements and the series are measured from that
/// equilibrium.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Load {
    /// Every contact carries `force_kn` (kN); finite, > 0.
    Force {
        /// The static force F0, kN.
        force_kn: f64,
    },
    /// The right wall pushed in by `displacement_mm` from where the chain
    /// just touches both walls (mm; finite, > 0): F0 is the force whose
    /// overlaps add up to it, Σ_c (F0/k_c)^{1/n} = d.
    RightWallDisplacement {
        /// The wall's displacement d, mm.
        displacement_mm: f64,
    },
}

/// The elastic law of every contact: F = k δ^n.
///
/// n = 3/2 with k = √R_eff / D is the Hertz law of spheres (the paper's);
/// n = 1 is a linear spring (cylinders along their axis, a linearised
/// contact), n = 2 a cone. Without `stiffness_kn_per_mm_n` each contact
/// keeps the Hertz prefactor k = √R_eff / D (with D of Eq. 2) whatever n;
/// with it, every contact has that k.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactSpec {
    /// The exponent n, finite, 1 ≤ n ≤ 10; default 1.5 (Hertz).
    #[serde(default = "hertz_exponent")]
    pub exponent: f64,
    /// The prefactor k of every contact, kN/mm^n; finite and > 0; default:
    /// the Hertz form √R_eff / D per contact.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stiffness_kn_per_mm_n: Option<f64>,
}

fn hertz_exponent() -> f64 {
    1.5
}

impl ContactSpec {
    /// The Hertz law of spheres, F = (√R_eff / D) δ^{3/2}.
    pub const HERTZ: ContactSpec = ContactSpec {
        exponent: 1.5,
        stiffness_kn_per_mm_n: None,
    };
    /// Whether this is the Hertz law with its own prefactors.
    pub fn is_hertz(&self) -> bool {
        self.exponent == 1.5 && self.stiffness_kn_per_mm_n.is_none()
    }
}

impl Default for ContactSpec {
    fn default() -> Self {
        ContactSpec::HERTZ
    }
}

/// A complete description of a chain: grains, materials, ends, loss and
/// initial condition. [`ChainSpec::build`] validates it into a [`Chain`].
///
/// Initially every pair of neighbours touches with zero overlap unless
/// `gaps_mm` says otherwise (no precompression: a "sonic vacuum").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChainSpec {
    /// The radii.
    pub shape: Shape,
    /// Material of every grain unless `grain_materials` is given.
    pub material: Material,
    /// One material per grain (overrides `material`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grain_materials: Option<Vec<Material>>,
    /// The end before grain 1.
    pub left: End,
    /// The end after grain N.
    pub right: End,
    /// Restitutive loss ω of Eq. (5) at every contact, walls included:
    /// while a contact unloads its force is (1 − ω) times the loading force.
    /// Allowed: 0 ≤ ω < 1.
    pub omega: f64,
    /// Initial velocities.
    pub initial: Initial,
    /// Initial gap at each contact that exists, in order from the left end
    /// (wall contacts included), mm; default all zero. Must be ≥ 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gaps_mm: Option<Vec<f64>>,
    /// The elastic law of the contacts; default Hertz.
    #[serde(default, skip_serializing_if = "ContactSpec::is_hertz")]
    pub contact: ContactSpec,
    /// A seeded disorder of the radii (or masses); default none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub disorder: Option<Disorder>,
    /// A static precompression between the walls; default none (the
    /// grains just touch: a "sonic vacuum").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub load: Option<Load>,
    /// A uniform body force along the chain (gravity on a vertical column);
    /// default none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub body_force: Option<BodyForce>,
    /// Viscous dissipation: a dashpot in every contact and/or a drag on
    /// every grain; default none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dissipation: Option<Dissipation>,
    /// Moving walls and forces on grains; default none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub drive: Option<crate::Drive>,
}

/// The dashpot in parallel with each contact's elastic force.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DashpotModel {
    /// F = k δ^n + γ dδ/dt (γ in kN·µs/mm).
    Viscous,
    /// Kuwabara & Kono (1987), Brilliantov et al., PRE 53, 5382 (1996):
    /// F = k δ^n + γ δ^{1/2} dδ/dt (γ in kN·µs/mm^{3/2}).
    KuwabaraKono,
}

/// Viscous dissipation. The dashpot acts only while a contact is closed
/// (δ > 0) and never pulls: the total contact force is clipped at 0. It
/// combines with the restitutive loss ω (which scales the elastic part).
/// The drag is an on-site force −η v on every grain.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Dissipation {
    /// The dashpot model (needed with γ > 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model: Option<DashpotModel>,
    /// Dashpot coefficient γ ≥ 0 (units by model).
    #[serde(default)]
    pub gamma: f64,
    /// Drag coefficient η ≥ 0, kN·µs/mm.
    #[serde(default)]
    pub drag: f64,
}

/// A uniform acceleration of every grain along the chain: gravity on a
/// vertical column. The chain starts in its static equilibrium, resting on
/// the wall the force points to (each contact carries the weight on its
/// far side, plus a precompression's force at the top).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodyForce {
    /// Acceleration, mm/µs², positive towards grain N (9.81 m/s² =
    /// 9.81e-9 mm/µs²); finite, non-zero.
    pub acceleration_mm_per_us2: f64,
}

impl ChainSpec {
    fn paper(shape: Shape, omega: f64) -> Self {
        ChainSpec {
            shape,
            material: Material::silicon_carbide(),
            grain_materials: None,
            left: End::sic_wall(),
            right: End::sic_wall(),
            omega,
            initial: Initial::Struck {
                velocity_mm_per_us: units::PAPER_VELOCITY_MM_PER_US,
            },
            gaps_mm: None,
            contact: ContactSpec::HERTZ,
            disorder: None,
            load: None,
            body_force: None,
            dissipation: None,
            drive: None,
        }
    }

    /// The tapered SiC chain of Doney & Sen (2005) between two SiC walls:
    /// R₁ = 5 mm, v₀ = 0.01 mm/µs into grain 1.
    pub fn doney_sen_tapered(grains: usize, taper: f64, omega: f64) -> Self {
        Self::paper(
            Shape::Tapered {
                grains,
                taper,
                radius_mm: units::PAPER_RADIUS_MM,
            },
            omega,
        )
    }

    /// The inverse tapered SiC chain of Doney & Sen (2005), Fig. 9:
    /// r₁ = 5 mm is the struck, smallest grain and r_{i+1} = (1 + q) r_i.
    pub fn doney_sen_inverse(grains: usize, taper: f64, omega: f64) -> Self {
        Self::paper(
            Shape::Inverse {
                grains,
                taper,
                radius_mm: units::PAPER_RADIUS_MM,
            },
            omega,
        )
    }

    /// A monodisperse SiC chain (R = 5 mm) between SiC walls.
    pub fn doney_sen_monodisperse(grains: usize, omega: f64) -> Self {
        Self::paper(
            Shape::Monodisperse {
                grains,
                radius_mm: units::PAPER_RADIUS_MM,
            },
            omega,
        )
    }

    /// Number of grains the shape describes (before validation).
    pub fn grains(&self) -> usize {
        match &self.shape {
            Shape::Tapered { grains, .. } | Shape::Inverse { grains, .. } | Shape::Monodisperse { grains, .. } => {
                *grains
            }
            Shape::Explicit { radii_mm } => radii_mm.len(),
            Shape::Pattern {
                unit_mm,
                repeat,
                tail_mm,
                ..
            } => unit_mm.len().saturating_mul(*repeat).saturating_add(tail_mm.len()),
        }
    }

    /// The radii, mm, grain 1 first, validated.
    pub fn radii_mm(&self) -> Result<Vec<f64>> {
        let check_grains = |grains: usize| {
            if grains < 2 {
                Err(Error::TooFewGrains { grains, min: 2 })
            } else if grains > MAX_GRAINS {
                Err(Error::TooManyGrains {
                    grains,
                    max: MAX_GRAINS,
                })
            } else {
                Ok(())
            }
        };
        let check_r1 = |r: f64| {
            if r.is_finite() && r > 0.0 {
                Ok(())
            } else {
                Err(Error::invalid("radius_mm", r, "a radius must be finite and > 0 (mm)"))
            }
        };
        let radii: Vec<f64> = match &self.shape {
            Shape::Tapered {
                grains,
                taper,
                radius_mm,
            } => {
                check_grains(*grains)?;
                check_r1(*radius_mm)?;
                if !(*taper >= 0.0 && *taper < 1.0) {
                    return Err(Error::invalid(
                        "taper",
                        *taper,
                        "a tapered chain needs 0 ≤ q < 1 (r_{i+1} = (1 − q) r_i)",
                    ));
                }
                geometric(*radius_mm, 1.0 - taper, *grains)
            }
            Shape::Inverse {
                grains,
                taper,
                radius_mm,
            } => {
                check_grains(*grains)?;
                check_r1(*radius_mm)?;
                if !(taper.is_finite() && *taper >= 0.0) {
                    return Err(Error::invalid(
                        "taper",
                        *taper,
                        "an inverse chain needs q ≥ 0 (r_{i+1} = (1 + q) r_i)",
                    ));
                }
                geometric(*radius_mm, 1.0 + taper, *grains)
            }
            Shape::Monodisperse { grains, radius_mm } => {
                check_grains(*grains)?;
                check_r1(*radius_mm)?;
                vec![*radius_mm; *grains]
            }
            Shape::Explicit { radii_mm } => {
                if radii_mm.is_empty() {
                    return Err(Error::TooFewGrains { grains: 0, min: 1 });
                }
                if radii_mm.len() > MAX_GRAINS {
                    return Err(Error::TooManyGrains {
                        grains: radii_mm.len(),
                        max: MAX_GRAINS,
                    });
                }
                radii_mm.clone()
            }
            Shape::Pattern {
                unit_mm,
                repeat,
                taper,
                tail_mm,
            } => {
                if unit_mm.is_empty() || *repeat == 0 {
                    return Err(Error::TooFewGrains { grains: 0, min: 2 });
                }
                check_grains(self.grains())?;
                if !(*taper >= 0.0 && *taper < 1.0) {
                    return Err(Error::invalid(
                        "taper",
                        *taper,
                        "a pattern chain needs 0 ≤ q < 1 (unit u + 1 = (1 − q) × unit u)",
                    ));
                }
                let mut r = Vec::with_capacity(self.grains());
                for u in 0..*repeat {
                    let scale = (1.0 - taper).powi(u as i32);
                    r.extend(unit_mm.iter().map(|x| x * scale));
                }
                r.extend_from_slice(tail_mm);
                r
            }
        };
        let radii = match &self.disorder {
            None => radii,
            Some(d) => radii
                .iter()
                .zip(d.multipliers(radii.len())?)
                .map(|(r, x)| r * x)
                .collect(),
        };
        for (i, &r) in radii.iter().enumerate() {
            if !(r.is_finite() && r > 0.0) {
                return Err(Error::invalid(
                    format!("radius of grain {}", i + 1),
                    r,
                    "every radius must be finite and > 0 (mm); a strong taper over many \
                     grains can underflow or overflow: use fewer grains or a smaller q",
                ));
            }
        }
        Ok(radii)
    }

    /// Validates the specification and builds the chain.
    pub fn build(&self) -> Result<Chain> {
        Chain::from_spec(self)
    }
}

/// The most grains a chain may have: checked before anything is allocated
/// (a run keeps ~30 numbers per grain, 240 MB at this size).
pub const MAX_GRAINS: usize = 1_000_000;

fn geometric(r1: f64, ratio: f64, n: usize) -> Vec<f64> {
    // r_i = r1 ratio^(i-1), computed by powi so errors do not accumulate.
    (0..n).map(|i| r1 * ratio.powi(i as i32)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn length_mm(spec: &ChainSpec) -> f64 {
        spec.radii_mm().unwrap().iter().map(|r| 2.0 * r).sum()
    }

    #[test]
    fn fig1_geometry() {
        // Doney & Sen, Fig. 1: N = 10, q = 8 %, L = 70.7 mm.
        let l = length_mm(&ChainSpec::doney_sen_tapered(10, 0.08, 0.0));
        assert!((l - 70.7).abs() < 0.05, "L = {l}");
    }

    #[test]
    fn fig4_radii() {
        // Doney & Sen, Fig. 4: N = 15, q = 0.1, grains 11–15.
        let r = ChainSpec::doney_sen_tapered(15, 0.1, 0.0).radii_mm().unwrap();
        for (got, want) in r[10..].iter().zip([1.74, 1.57, 1.41, 1.27, 1.14]) {
            assert!((got - want).abs() < 0.005, "{got} vs {want}");
        }
    }

    #[test]
    fn inverse_grows() {
        let r = ChainSpec::doney_sen_inverse(3, 0.1, 0.0).radii_mm().unwrap();
        assert_eq!(r[0], 5.0);
        assert!((r[2] - 5.0 * 1.21).abs() < 1e-12);
    }

    #[test]
    fn rejects_bad_shapes() {
        let cases = [
            ChainSpec::doney_sen_tapered(1, 0.1, 0.0),
            ChainSpec::doney_sen_tapered(10, 1.0, 0.0),
            ChainSpec::doney_sen_tapered(10, -0.1, 0.0),
            ChainSpec::doney_sen_tapered(10, f64::NAN, 0.0),
            ChainSpec::doney_sen_inverse(10, -0.5, 0.0),
            ChainSpec::doney_sen_inverse(2000, 1.0, 0.0),
            ChainSpec::doney_sen_tapered(2000, 0.9, 0.0),
        ];
        for c in cases {
            assert!(c.radii_mm().is_err() || c.build().is_err(), "{c:?}");
        }
    }
}

#[cfg(test)]
mod properties {
    use super::*;
    use proptest::prelude::*;

    fn any_f64() -> impl Strategy<Value = f64> {
        prop_oneof![
            -1e3f64..1e3,
            Just(0.0),
            Just(-0.0),
            Just(f64::NAN),
            Just(f64::INFINITY),
            Just(f64::NEG_INFINITY),
            Just(1e300),
            Just(5e-324),
            Just(f64::MAX),
        ]
    }

    proptest! {
        // Every specification builds into a valid chain or is refused
        // with a message; none panics, and a built chain's numbers are
        // finite and positive.
        #[test]
        fn validation_accepts_only_valid_chains(
            grains in prop_oneof![0usize..50, Just(usize::MAX), Just(2_000_000usize)],
            taper in any_f64(),
            radius in any_f64(),
            omega in any_f64(),
            v0 in any_f64(),
            density in any_f64(),
            d in any_f64(),
            kind in 0u8..4,
        ) {
            let shape = match kind {
                0 => Shape::Tapered { grains, taper, radius_mm: radius },
                1 => Shape::Inverse { grains, taper, radius_mm: radius },
                2 => Shape::Monodisperse { grains, radius_mm: radius },
                _ => Shape::Explicit { radii_mm: vec![radius; grains.min(60)] },
            };
            let spec = ChainSpec {
                shape,
                material: Material { density_mg_per_mm3: density, d_coef_mm2_per_kn: d },
                initial: Initial::Struck { velocity_mm_per_us: v0 },
                omega,
                ..ChainSpec::doney_sen_tapered(3, 0.0, 0.0)
            };
            match spec.build() {
                Ok(c) => {
                    prop_assert!(!c.is_empty() && c.len() <= MAX_GRAINS);
                    prop_assert!(c.mass_mg().iter().all(|m| m.is_finite() && *m > 0.0));
                    prop_assert!(c.inv_mass().iter().all(|m| m.is_finite() && *m > 0.0));
                    prop_assert!(c.radius_mm().iter().all(|r| r.is_finite() && *r > 0.0));
                    prop_assert!((0.0..1.0).contains(&c.omega()));
                    prop_assert!(c.velocity0().iter().all(|v| v.is_finite()));
                }
                Err(e) => prop_assert!(!e.to_string().is_empty()),
            }
        }
    }
}
