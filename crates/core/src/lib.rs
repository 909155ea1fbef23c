//! Core types of hertzchain: units, materials, chain specifications and the
//! built [`Chain`] that every other crate works on.
//!
//! ```
//! use hertzchain_core::ChainSpec;
//!
//! // The paper's chain: 20 SiC spheres from R1 = 5 mm, q = 0.1, ω = 0.05,
//! // grain 1 struck at 10 m/s.
//! let chain = ChainSpec::doney_sen_tapered(20, 0.1, 0.05).build()?;
//! assert_eq!(chain.len(), 20);
//! // m_i = 4/3 π r_i³ ρ with r_{i+1} = (1 − q) r_i: each mass is 0.9³ of the one before.
//! let m = chain.mass_mg();
//! assert!((m[1] / m[0] - 0.9f64.powi(3)).abs() < 1e-12);
//! // T_in = ½ m1 v0² = 0.0838 J.
//! assert!((chain.initial_kinetic_energy_j() - 0.0838).abs() < 1e-4);
//! # Ok::<(), hertzchain_core::Error>(())
//! ```
//!
//! # Units
//!
//! hertzchain uses one consistent unit system everywhere; public names carry
//! the unit as a suffix (`_mm`, `_us`, `_kn`, `_j`).
//!
//! | quantity | unit | suffix |
//! |---|---|---|
//! | length | mm | `_mm` |
//! | time | µs | `_us` |
//! | mass | mg | `_mg` |
//! | force | kN (= mg·mm/µs²) | `_kn` |
//! | energy | J (= kN·mm) | `_j` |
//! | velocity | mm/µs (= km/s) | `_mm_per_us` |
//! | density | mg/mm³ | `_mg_per_mm3` |
//! | elastic constant D | mm²/kN | `_mm2_per_kn` |
//! | Young's modulus | GPa (= kN/mm²) | `_gpa` |
//!
//! # The model
//!
//! N spheres on a line, numbered 1…N from the struck end (index 0…N−1 in
//! code). Neighbours interact through the Hertz law while they overlap;
//! each end is either a rigid wall (a sphere of infinite radius) or free.
//! Contacts are numbered 0…N: contact `c` lies between grain `c−1` and grain
//! `c` (0-based), so contact 0 is the left end and contact N the right end.
//! Positive displacement and velocity point from grain 1 towards grain N.
//!
//! # References
//!
//! R. L. Doney and S. Sen, "Impulse absorption by tapered horizontal
//! alignments of elastic spheres", Phys. Rev. E 72, 041304 (2005).

mod chain;
mod drive;
mod error;
mod material;
mod spec;

pub use chain::{Chain, ContactEnds};
pub use drive::{Drive, Forcing, Motion, WallState};
pub use error::Error;
pub use material::{Material, pair_d_coef};
pub use spec::{
    BodyForce, ChainSpec, ContactSpec, DashpotModel, Disorder, Dissipation, Distribution, End, Initial, Load,
    MAX_GRAINS, Shape,
};

/// Result type of this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Physical constants and defaults, in hertzchain units.
pub mod units {
    /// Density of silicon carbide used by Doney & Sen (2005), mg/mm³.
    pub const SIC_DENSITY_MG_PER_MM3: f64 = 3.2;
    /// Elastic constant D of silicon carbide used by Doney & Sen (2005),
    /// Eq. (3): D = (3/2)(1 − σ²)/E, mm²/kN.
    pub const SIC_D_COEF_MM2_PER_KN: f64 = 0.003266;
    /// Radius of the largest (struck) grain in Doney & Sen (2005), mm.
    pub const PAPER_RADIUS_MM: f64 = 5.0;
    /// Impact velocity of the struck grain in Doney & Sen (2005), mm/µs (10 m/s).
    pub const PAPER_VELOCITY_MM_PER_US: f64 = 0.01;
    /// Simulated time span in Doney & Sen (2005), µs (1 ms).
    pub const PAPER_T_END_US: f64 = 1000.0;
}
