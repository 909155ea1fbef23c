//! `Model`: a chain with its checked contact table and, under a load, its
//! static equilibrium: the one value every integrator takes.

use hertzchain_core::{Chain, ContactEnds, Load};

use crate::ContactTable;

/// Why a chain's contacts cannot be simulated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A contact's stiffness or reduced mass overflows or underflows.
    #[error(
        "contact {contact}: {what} = {value:e} is not allowed: it must be finite and > 0, and here it \
         overflows or underflows (the elastic constant D or the masses span too many orders of magnitude \
         for double precision)"
    )]
    DegenerateContact {
        /// Human-readable contact, e.g. "grain 3 – grain 4".
        contact: String,
        /// Which constant.
        what: &'static str,
        /// Its value.
        value: f64,
    },
    /// An initial impact would press two bodies into each other by more
    /// than their radii: the contact law has left its range.
    #[error(
        "contact {contact}: the initial approach at {speed_mm_per_us} mm/µs would overlap the bodies by \
         {delta_mm:.3e} mm at the peak of the collision, more than the smaller radius ({radius_mm} mm): the \
         impact is too fast for an elastic contact law; lower the velocity (or use larger grains)"
    )]
    OverlapBeyondRadius {
        /// Human-readable contact.
        contact: String,
        /// The relative approach speed, mm/µs.
        speed_mm_per_us: f64,
        /// The binary collision's largest overlap, mm.
        delta_mm: f64,
        /// The smaller radius of the two bodies, mm.
        radius_mm: f64,
    },
    /// A precompression outside the elastic range of the contact law (or
    /// one that over/underflows).
    #[error(
        "contact {contact}: the load's static force {force_kn:e} kN would overlap the {bodies} by {delta_mm:e} mm, \
         not within (0, a tenth of the radius {radius_mm} mm) where the contact law holds: lower the load"
    )]
    LoadOutOfRange {
        /// Human-readable contact.
        contact: String,
        /// The static force, kN.
        force_kn: f64,
        /// Its overlap, mm.
        delta_mm: f64,
        /// The smaller radius, mm.
        radius_mm: f64,
        /// "grains" or "wall".
        bodies: &'static str,
    },
    /// A wall displacement smaller than the column's settlement under its
    /// own weight.
    #[error(
        "load right_wall_displacement_mm = {displacement_mm} is not allowed: the column already settles by \
         {settled_mm:e} mm under its own weight; give a larger displacement"
    )]
    DisplacementBelowSettlement {
        /// The displacement asked for, mm.
        displacement_mm: f64,
        /// The settlement under the body force alone, mm.
        settled_mm: f64,
    },
}

/// A chain with its contact table: the one value every integrator steps.
///
/// Built only by [`Model::new`], which computes the contact constants from
/// the chain and checks them, so the two always belong together (a table
/// of another chain, or constants edited after the fact, cannot reach an
/// integrator).
///
/// ```
/// use hertzchain_contact::Model;
/// use hertzchain_core::ChainSpec;
///
/// let model = Model::new(ChainSpec::doney_sen_tapered(20, 0.1, 0.05).build()?)?;
/// assert_eq!(model.table().len(), model.chain().len() + 1);
/// assert!(model.table().lossy());
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    chain: Chain,
    table: ContactTable,
    /// Static overlap δ0 of each contact (all zero without a load), mm.
    static_overlap_mm: Vec<f64>,
    /// The static contact force F0 (0 without a load), kN.
    static_force_kn: f64,
}

impl Model {
    /// The contact constants of `chain`, checked: every contact that exists
    /// has a finite, positive stiffness and reduced mass.
    pub fn new(chain: Chain) -> Result<Model, Error> {
        let table = ContactTable::new(&chain);
        for c in 0..table.len() {
            if chain.contact_ends(c) == ContactEnds::None {
                continue;
            }
            for (what, value) in [
                ("stiffness k (kN/mm^1.5)", table.k()[c]),
                ("reduced mass (mg)", table.mu_mg()[c]),
            ] {
                if !(value.is_finite() && value > 0.0) {
                    return Err(Error::DegenerateContact {
                        contact: chain.describe_contact(c),
                        what,
                        value,
                    });
                }
            }
        }
        // Contacts that start touching and approach: their first collision
        // must stay within the grains (δ_max below the smaller radius).
        let (r, v) = (chain.radius_mm(), chain.velocity0());
        for c in 0..table.len() {
            let (speed, radius) = match chain.contact_ends(c) {
                ContactEnds::Grains(i, j) => (v[i] - v[j], r[i].min(r[j])),
                ContactEnds::LeftWall => (-v[0], r[0]),
                ContactEnds::RightWall => (v[chain.len() - 1], r[chain.len() - 1]),
                ContactEnds::None => continue,
            };
            if speed > 0.0
                && table.gap_mm()[c] == 0.0
                && let Some(b) = table.binary(c, speed)
            {
                let delta = b.delta_max_mm();
                if !(delta < radius) {
                    return Err(Error::OverlapBeyondRadius {
                        contact: chain.describe_contact(c),
                        speed_mm_per_us: speed,
                        delta_mm: delta,
                        radius_mm: radius,
                    });
                }
            }
        }
        let mut model = Model {
            static_overlap_mm: vec![0.0; table.len()],
            static_force_kn: 0.0,
            chain,
            table,
        };
        model.equilibrium()?;
        Ok(model)
    }

    /// The static equilibrium a chain starts in, under a precompression
    /// and/or a body force g. Grain i between contacts i − 1 and i balances
    /// f_{i−1} − f_i + m_i g = 0, so f_c = f_top + g S_c − (g < 0 ? g M : 0)
    /// with S_c the mass of grains 1…c and M the chain's: the tridiagonal
    /// static balance solved exactly, from the top contact (the end away
    /// from the wall g points to), whose force is the load's F0 (0 without
    /// one, or where that end is free). A wall displacement d fixes f_top by
    /// Σ_c δ0_c = d (monotone in f_top: bracketed Newton to rounding). Each
    /// contact then starts at δ0_c = (f_c/k_c)^{1/n} through a negative gap,
    /// so displacements are measured from the equilibrium.
    fn equilibrium(&mut self) -> Result<(), Error> {
        let g = self.chain.body_acceleration();
        let load = self.chain.load();
        if load.is_none() && g == 0.0 {
            return Ok(());
        }
        let law = self.table.law();
        let n_exp = law.exponent();
        let len = self.table.len();
        let present: Vec<usize> = (0..len)
            .filter(|&c| self.chain.contact_ends(c) != ContactEnds::None)
            .collect();
        let m = self.chain.mass_mg();
        let mut s = vec![0.0; len];
        for c in 1..len {
            s[c] = s[c - 1] + m[c - 1];
        }
        let total = s[len - 1];
        let offset = if g < 0.0 { g * total } else { 0.0 };
        let k = self.table.k().to_vec();
        let force = |f_top: f64, c: usize| f_top + g * s[c] - offset;
        let overlaps = |f_top: f64| -> f64 {
            present
                .iter()
                .map(|&c| {
                    let f = force(f_top, c);
                    if f > 0.0 { law.overlap_at(k[c], f) } else { 0.0 }
                })
                .sum()
        };
        let f_top = match load {
            None => 0.0,
            Some(Load::Force { force_kn }) => force_kn,
            Some(Load::RightWallDisplacement { displacement_mm: d }) => {
                let settled = overlaps(0.0);
                if !(settled < d) {
                    return Err(Error::DisplacementBelowSettlement {
                        displacement_mm: d,
                        settled_mm: settled,
                    });
                }
                // Bracket, then Newton kept inside the bracket (bisection
                // where a step leaves it).
                let compliance: f64 = present.iter().map(|&c| k[c].powf(-1.0 / n_exp)).sum();
                let mut hi = (d / compliance).powf(n_exp).max(f64::MIN_POSITIVE);
                while overlaps(hi) < d && hi < f64::MAX / 4.0 {
                    hi *= 2.0;
                }
                let (mut lo, mut x) = (0.0f64, hi);
                for _ in 0..200 {
                    let h = overlaps(x) - d;
                    if h > 0.0 {
                        hi = x;
                    } else {
                        lo = x;
                    }
                    let slope: f64 = present
                        .iter()
                        .map(|&c| {
                            let f = force(x, c);
                            if f > 0.0 {
                                law.overlap_at(k[c], f) / (n_exp * f)
                            } else {
                                0.0
                            }
                        })
                        .sum();
                    let mut next = x - h / slope;
                    if !(next > lo && next < hi) {
                        next = 0.5 * (lo + hi);
                    }
                    if (next - x).abs() <= 1e-16 * x.abs() || hi - lo <= 1e-16 * hi {
                        x = next;
                        break;
                    }
                    x = next;
                }
                x
            }
        };
        let mut delta0 = vec![0.0; len];
        for &c in &present {
            let f = force(f_top, c);
            if f == 0.0 && load.is_none() {
                continue; // the top wall just touches
            }
            let kc = k[c];
            let mut d = law.overlap_at(kc, f);
            // Two Newton steps on the law's own force evaluation, so the
            // force pass meets the static force to rounding.
            for _ in 0..2 {
                let slope = n_exp * law.force(kc, d) / d;
                if slope > 0.0 && slope.is_finite() {
                    d -= (law.force(kc, d) - f) / slope;
                }
            }
            let (r, what) = match self.chain.contact_ends(c) {
                ContactEnds::Grains(i, j) => (self.chain.radius_mm()[i].min(self.chain.radius_mm()[j]), "grains"),
                ContactEnds::LeftWall => (self.chain.radius_mm()[0], "wall"),
                ContactEnds::RightWall => (self.chain.radius_mm()[self.chain.len() - 1], "wall"),
                ContactEnds::None => continue,
            };
            if !(f.is_finite() && f > 0.0 && d.is_finite() && d > 0.0 && d < 0.1 * r) {
                return Err(Error::LoadOutOfRange {
                    contact: self.chain.describe_contact(c),
                    force_kn: f,
                    delta_mm: d,
                    radius_mm: r,
                    bodies: what,
                });
            }
            delta0[c] = d;
        }
        self.table.preload(&delta0);
        self.static_overlap_mm = delta0;
        self.static_force_kn = f_top;
        Ok(())
    }

    /// Static overlap δ0 of each contact at t = 0 (zero without a load), mm.
    #[inline]
    pub fn static_overlap_mm(&self) -> &[f64] {
        &self.static_overlap_mm
    }

    /// The static force of the top contact at t = 0 (a precompression's
    /// F0, which every contact carries without a body force; 0 without a
    /// load), kN.
    #[inline]
    pub fn static_force_kn(&self) -> f64 {
        self.static_force_kn
    }

    /// Whether walls move or forces act on grains.
    #[inline]
    pub fn driven(&self) -> bool {
        self.chain.drive().is_some()
    }

    /// An energy scale of the drive, J (0 without one): what the time
    /// scales and the error norm size a driven run by. A moving wall
    /// counts ½ M (2 v_w)² (the chain's mass M thrown at twice the wall's
    /// top speed) plus the energy of pressing its contact by the motion's
    /// largest displacement; a force F on a grain the energy 2 F δ(F) of
    /// pressing the grain's stiffer contact by the force, plus J²/(2m)
    /// for its impulse J. An overestimate only shortens the default step.
    pub fn drive_energy_scale_j(&self) -> f64 {
        let Some(drive) = self.chain.drive() else {
            return 0.0;
        };
        let t = &self.table;
        let law = t.law();
        let m = self.chain.mass_mg();
        let total: f64 = m.iter().sum();
        let mut e = 0.0;
        for (motion, c) in [(&drive.left, 0), (&drive.right, t.len() - 1)] {
            if let Some(w) = motion {
                let v = 2.0 * w.max_speed_mm_per_us();
                e += 0.5 * total * v * v + law.potential(t.k()[c], w.max_displacement_mm());
            }
        }
        for f in &drive.forces {
            let i = f.grain_index();
            let k = [i, i + 1]
                .iter()
                .map(|&c| t.k()[c])
                .filter(|&k| k > 0.0)
                .fold(0.0, f64::max);
            let fmax = f.max_abs_kn();
            if k > 0.0 {
                e += 2.0 * fmax * law.overlap_at(k, fmax);
            }
            if let Some(j) = f.total_impulse() {
                e += j * j / (2.0 * m[i]);
            }
        }
        e
    }

    /// Whether the chain has viscous dissipation (dashpots or drag).
    #[inline]
    pub fn viscous(&self) -> bool {
        self.chain.dissipation().is_some()
    }

    /// Whether the chain starts in a loaded equilibrium (precompressed or
    /// under a body force): forces act ahead of any pulse.
    #[inline]
    pub fn preloaded(&self) -> bool {
        self.chain.load().is_some() || self.chain.body_acceleration() != 0.0
    }

    /// Elastic energy stored at t = 0, Σ_c V(δ0_c), J.
    pub fn initial_potential_j(&self) -> f64 {
        let t = &self.table;
        (0..t.len())
            .map(|c| t.law().potential(t.k()[c], self.static_overlap_mm[c]))
            .sum()
    }

    /// The energy the integrators' guard starts from: kinetic energy plus
    /// what each contact would return if it unloaded, (1 − ω) V(δ0), J
    /// (this never grows under the loss law).
    pub fn initial_guarded_energy_j(&self) -> f64 {
        let t = &self.table;
        self.chain.initial_kinetic_energy_j()
            + (0..t.len())
                .map(|c| t.keep()[c] * t.law().potential(t.k()[c], self.static_overlap_mm[c]))
                .sum::<f64>()
    }
    /// The chain.
    #[inline]
    pub fn chain(&self) -> &Chain {
        &self.chain
    }
    /// Its contact constants.
    #[inline]
    pub fn table(&self) -> &ContactTable {
        &self.table
    }
    /// Number of grains N.
    #[inline]
    pub fn len(&self) -> usize {
        self.chain.len()
    }
    /// Always false: a chain has at least one grain.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.chain.is_empty()
    }
}
