//! The validated `Chain`: per-grain arrays (radius, mass, 1/m, materials),
//! the contacts' ends and the initial condition.

use std::f64::consts::PI;

use crate::{ChainSpec, ContactSpec, Dissipation, End, Error, Initial, Load, Material, Result};

/// What a contact joins: the bodies on either side of contact `c`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ContactEnds {
    /// Two grains (0-based indices `c − 1` and `c`).
    Grains(usize, usize),
    /// The left wall and grain 0.
    LeftWall,
    /// Grain N−1 and the right wall.
    RightWall,
    /// A free end: no contact.
    None,
}

/// A validated chain: immutable per-grain arrays and the initial condition.
///
/// Built by [`ChainSpec::build`]. Grain `i` (0-based) has radius
/// `radius_mm()[i]`, mass m_i = (4/3)π r_i³ ρ_i. Contacts are numbered 0…N
/// (see the crate docs); `gap_mm()[c]` is the initial gap at contact `c`
/// (zero when touching, zero for absent contacts).
#[derive(Clone, Debug, PartialEq)]
pub struct Chain {
    radius_mm: Vec<f64>,
    mass_mg: Vec<f64>,
    inv_mass: Vec<f64>,
    material: Vec<Material>,
    left: End,
    right: End,
    omega: f64,
    velocity0: Vec<f64>,
    gap_mm: Vec<f64>,
    contact: ContactSpec,
    load: Option<Load>,
    body_acceleration: f64,
    dissipation: Option<Dissipation>,
    drive: Option<crate::Drive>,
}

impl Chain {
    pub(crate) fn from_spec(spec: &ChainSpec) -> Result<Chain> {
        let radius_mm = spec.radii_mm()?;
        let n = radius_mm.len();
        spec.material.validate()?;
        let material = match &spec.grain_materials {
            None => vec![spec.material; n],
            Some(list) => {
                if list.len() != n {
                    return Err(Error::LengthMismatch {
                        name: "grain_materials".into(),
                        got: list.len(),
                        expected: n,
                        why: "one material per grain".into(),
                    });
                }
                for m in list {
                    m.validate()?;
                }
                list.clone()
            }
        };
        for end in [&spec.left, &spec.right] {
            if let End::Wall { material } = end {
                material.validate()?;
            }
        }
        if !(spec.omega >= 0.0 && spec.omega < 1.0) {
            return Err(Error::invalid(
                "omega",
                spec.omega,
                "the restitutive loss of Eq. (5) needs 0 ≤ ω < 1 (F_unloading = (1 − ω) F_loading)",
            ));
        }
        let law = spec.contact;
        if !(law.exponent.is_finite() && (1.0..=10.0).contains(&law.exponent)) {
            return Err(Error::invalid(
                "exponent",
                law.exponent,
                "the contact law F = k δ^n needs 1 ≤ n ≤ 10 (1 linear, 1.5 Hertz, 2 cone)",
            ));
        }
        if let Some(k) = law.stiffness_kn_per_mm_n
            && !(k.is_finite() && k > 0.0)
        {
            return Err(Error::invalid(
                "stiffness_kn_per_mm_n",
                k,
                "the contact prefactor k of F = k δ^n must be finite and > 0 (kN/mm^n)",
            ));
        }
        let mut mass_mg = Vec::with_capacity(n);
        for (i, (r, m)) in radius_mm.iter().zip(&material).enumerate() {
            let mass = 4.0 / 3.0 * PI * r * r * r * m.density_mg_per_mm3;
            if !(mass.is_finite() && mass > 0.0 && (1.0 / mass).is_finite()) {
                return Err(Error::invalid(
                    format!("mass of grain {}", i + 1),
                    mass,
                    "every mass (4/3)π r³ ρ must be finite and > 0 (mg): the radii span too \
                     many orders of magnitude; use fewer grains or a smaller taper",
                ));
            }
            mass_mg.push(mass);
        }
        let inv_mass = mass_mg.iter().map(|m| 1.0 / m).collect();
        let velocity0 = match &spec.initial {
            Initial::Struck { velocity_mm_per_us } => {
                if !velocity_mm_per_us.is_finite() {
                    return Err(Error::invalid(
                        "velocity_mm_per_us",
                        *velocity_mm_per_us,
                        "the impact velocity must be finite (mm/µs)",
                    ));
                }
                let mut v = vec![0.0; n];
                v[0] = *velocity_mm_per_us;
                v
            }
            Initial::Velocities { velocities_mm_per_us } => {
                if velocities_mm_per_us.len() != n {
                    return Err(Error::LengthMismatch {
                        name: "velocities_mm_per_us".into(),
                        got: velocities_mm_per_us.len(),
                        expected: n,
                        why: "one initial velocity per grain".into(),
                    });
                }
                for (i, v) in velocities_mm_per_us.iter().enumerate() {
                    if !v.is_finite() {
                        return Err(Error::invalid(
                            format!("initial velocity of grain {}", i + 1),
                            *v,
                            "velocities must be finite (mm/µs)",
                        ));
                    }
                }
                velocities_mm_per_us.clone()
            }
        };
        let mut chain = Chain {
            radius_mm,
            mass_mg,
            inv_mass,
            material,
            left: spec.left,
            right: spec.right,
            omega: spec.omega,
            velocity0,
            gap_mm: vec![0.0; n + 1],
            contact: law,
            load: spec.load,
            body_acceleration: 0.0,
            dissipation: None,
            drive: None,
        };
        if let Some(gaps) = &spec.gaps_mm {
            let present: Vec<usize> = (0..=n)
                .filter(|&c| chain.contact_ends(c) != ContactEnds::None)
                .collect();
            if gaps.len() != present.len() {
                return Err(Error::LengthMismatch {
                    name: "gaps_mm".into(),
                    got: gaps.len(),
                    expected: present.len(),
                    why: "one gap per contact, wall contacts included, from the left end".into(),
                });
            }
            for (&c, &g) in present.iter().zip(gaps) {
                if g.is_nan() || g.is_infinite() {
                    return Err(Error::invalid(
                        format!("gap at contact {}", chain.describe_contact(c)),
                        g,
                        "gaps must be finite (mm)",
                    ));
                }
                if g < 0.0 {
                    return Err(Error::InitialOverlap {
                        contact: chain.describe_contact(c),
                        overlap_mm: -g,
                    });
                }
                chain.gap_mm[c] = g;
            }
        }
        if let Some(load) = spec.load {
            let (name, value) = match load {
                Load::Force { force_kn } => ("load force_kn", force_kn),
                Load::RightWallDisplacement { displacement_mm } => ("load right_wall_displacement_mm", displacement_mm),
            };
            if !(value.is_finite() && value > 0.0) {
                return Err(Error::invalid(name, value, "a precompression must be finite and > 0"));
            }
            if !(chain.left.is_wall() && chain.right.is_wall()) {
                return Err(Error::invalid(
                    name,
                    value,
                    "a precompressed chain needs a wall at both ends to hold it (left and right kind = \"wall\")",
                ));
            }
            if !chain.gap_mm.iter().all(|&g| g == 0.0) {
                return Err(Error::invalid(
                    name,
                    value,
                    "a precompressed chain has no gaps: every contact carries the load (drop gaps_mm)",
                ));
            }
        }
        if let Some(b) = spec.body_force {
            let g = b.acceleration_mm_per_us2;
            let name = "body_force acceleration_mm_per_us2";
            if !(g.is_finite() && g != 0.0) {
                return Err(Error::invalid(
                    name,
                    g,
                    "a body force must be finite and non-zero (mm/µs²)",
                ));
            }
            let floor = if g > 0.0 { &chain.right } else { &chain.left };
            if !floor.is_wall() {
                return Err(Error::invalid(
                    name,
                    g,
                    "the chain must rest on a wall at the end the body force points to (right for g > 0, left for g < 0)",
                ));
            }
            if !chain.gap_mm.iter().all(|&x| x == 0.0) {
                return Err(Error::invalid(
                    name,
                    g,
                    "a chain under a body force starts in its static equilibrium, with every contact closed: drop gaps_mm",
                ));
            }
            chain.body_acceleration = g;
        }
        if let Some(d) = spec.dissipation {
            for (name, v) in [("dissipation gamma", d.gamma), ("dissipation drag", d.drag)] {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(Error::invalid(
                        name,
                        v,
                        "a dissipation coefficient must be finite and ≥ 0",
                    ));
                }
            }
            if d.gamma > 0.0 && d.model.is_none() {
                return Err(Error::invalid(
                    "dissipation gamma",
                    d.gamma,
                    "a dashpot needs its model: model = \"viscous\" or \"kuwabara-kono\"",
                ));
            }
            if d.gamma > 0.0 || d.drag > 0.0 {
                chain.dissipation = Some(d);
            }
        }
        if let Some(d) = &spec.drive
            && !d.is_empty()
        {
            d.validate(n)?;
            for (name, motion, end) in [
                ("left.motion", &d.left, &chain.left),
                ("right.motion", &d.right, &chain.right),
            ] {
                if let Some(m) = motion
                    && !end.is_wall()
                {
                    return Err(Error::invalid(
                        name,
                        m.max_displacement_mm(),
                        "only a wall can be moved: that end is free (kind = \"wall\")",
                    ));
                }
            }
            chain.drive = Some(d.clone());
        }
        Ok(chain)
    }

    /// What drives the chain from outside (moving walls, forces on
    /// grains), if anything.
    pub fn drive(&self) -> Option<&crate::Drive> {
        self.drive.as_ref()
    }

    /// The viscous dissipation (dashpots, drag), if any coefficient is > 0.
    pub fn dissipation(&self) -> Option<Dissipation> {
        self.dissipation
    }

    /// The uniform body acceleration along the chain (gravity), mm/µs²;
    /// 0 without one.
    pub fn body_acceleration(&self) -> f64 {
        self.body_acceleration
    }

    /// The static precompression, if any.
    pub fn load(&self) -> Option<Load> {
        self.load
    }

    /// Number of grains N.
    pub fn len(&self) -> usize {
        self.radius_mm.len()
    }
    /// Always false: a chain has at least one grain.
    pub fn is_empty(&self) -> bool {
        self.radius_mm.is_empty()
    }
    /// Radii r_i, mm.
    pub fn radius_mm(&self) -> &[f64] {
        &self.radius_mm
    }
    /// Masses m_i = (4/3)π r_i³ ρ_i, mg.
    pub fn mass_mg(&self) -> &[f64] {
        &self.mass_mg
    }
    /// Inverse masses 1/m_i, 1/mg.
    pub fn inv_mass(&self) -> &[f64] {
        &self.inv_mass
    }
    /// Grain materials.
    pub fn material(&self) -> &[Material] {
        &self.material
    }
    /// The left end (before grain 1).
    pub fn left(&self) -> End {
        self.left
    }
    /// The right end (after grain N).
    pub fn right(&self) -> End {
        self.right
    }
    /// Restitutive loss ω (Eq. 5), the same at every contact.
    pub fn omega(&self) -> f64 {
        self.omega
    }
    /// The contact law (exponent, optional common prefactor).
    pub fn contact(&self) -> ContactSpec {
        self.contact
    }
    /// Initial velocities, mm/µs.
    pub fn velocity0(&self) -> &[f64] {
        &self.velocity0
    }
    /// Initial gaps per contact 0…N, mm.
    pub fn gap_mm(&self) -> &[f64] {
        &self.gap_mm
    }
    /// Number of contact slots, N + 1 (absent end contacts included).
    pub fn contact_slots(&self) -> usize {
        self.len() + 1
    }
    /// Total initial kinetic energy Σ ½ m_i v_i², J.
    pub fn initial_kinetic_energy_j(&self) -> f64 {
        self.mass_mg
            .iter()
            .zip(&self.velocity0)
            .map(|(m, v)| 0.5 * m * v * v)
            .sum()
    }
    /// Whether every gap is zero (then T_N is scale invariant).
    pub fn touching(&self) -> bool {
        self.gap_mm.iter().all(|&g| g == 0.0)
    }
    /// Total length Σ 2 r_i plus gaps, mm.
    pub fn length_mm(&self) -> f64 {
        self.radius_mm.iter().map(|r| 2.0 * r).sum::<f64>() + self.gap_mm.iter().sum::<f64>()
    }

    /// The bodies joined by contact `c` (0 ≤ c ≤ N).
    pub fn contact_ends(&self, c: usize) -> ContactEnds {
        let n = self.len();
        if c == 0 {
            if self.left.is_wall() {
                ContactEnds::LeftWall
            } else {
                ContactEnds::None
            }
        } else if c == n {
            if self.right.is_wall() {
                ContactEnds::RightWall
            } else {
                ContactEnds::None
            }
        } else if c < n {
            ContactEnds::Grains(c - 1, c)
        } else {
            ContactEnds::None
        }
    }

    /// A human-readable name of contact `c`, grains numbered from 1.
    pub fn describe_contact(&self, c: usize) -> String {
        match self.contact_ends(c) {
            ContactEnds::Grains(a, b) => format!("grain {} – grain {}", a + 1, b + 1),
            ContactEnds::LeftWall => "left wall – grain 1".to_string(),
            ContactEnds::RightWall => format!("grain {} – right wall", self.len()),
            ContactEnds::None => format!("{c} (free end)"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Shape, units};

    #[test]
    fn paper_masses_and_energy() {
        let c = ChainSpec::doney_sen_tapered(20, 0.1, 0.05).build().unwrap();
        // m1 = 4/3 π 125 · 3.2 mg; T_in = ½ m1 v0² = 0.0838 J (Doney & Sen, Fig. 2).
        assert!((c.mass_mg()[0] - 4.0 / 3.0 * PI * 125.0 * 3.2).abs() < 1e-9);
        assert!((c.initial_kinetic_energy_j() - 0.083776).abs() < 1e-6);
        assert_eq!(c.contact_ends(0), ContactEnds::LeftWall);
        assert_eq!(c.contact_ends(20), ContactEnds::RightWall);
        assert_eq!(c.contact_ends(5), ContactEnds::Grains(4, 5));
    }

    fn explicit(gaps: Option<Vec<f64>>) -> ChainSpec {
        let mut s = ChainSpec::doney_sen_tapered(3, 0.0, 0.0);
        s.shape = Shape::Explicit {
            radii_mm: vec![1.0, 2.0, 3.0],
        };
        s.right = End::Free;
        s.gaps_mm = gaps;
        s
    }

    #[test]
    fn gaps_and_overlaps() {
        let c = explicit(Some(vec![0.0, 0.1, 0.2])).build().unwrap();
        assert_eq!(c.gap_mm(), &[0.0, 0.1, 0.2, 0.0]);
        let e = explicit(Some(vec![0.0, -0.1, 0.0])).build().unwrap_err();
        assert!(matches!(e, Error::InitialOverlap { .. }), "{e}");
        assert!(e.to_string().contains("grain 1 – grain 2"), "{e}");
        let e = explicit(Some(vec![0.0, 0.0])).build().unwrap_err();
        assert!(matches!(e, Error::LengthMismatch { expected: 3, .. }), "{e}");
    }

    #[test]
    fn rejects_bad_omega_and_velocity() {
        let mut s = ChainSpec::doney_sen_tapered(5, 0.0, 1.0);
        assert!(s.build().is_err());
        s.omega = 0.1;
        s.initial = Initial::Struck {
            velocity_mm_per_us: f64::INFINITY,
        };
        assert!(s.build().is_err());
        s.initial = Initial::Velocities {
            velocities_mm_per_us: vec![units::PAPER_VELOCITY_MM_PER_US; 4],
        };
        assert!(matches!(s.build(), Err(Error::LengthMismatch { .. })));
    }
}
