//! `EnergyProbe`: the chain's energy at every state and the ledger of where
//! it went (dissipated by each mechanism, the drive's work).

use super::{corners::CornerWork, quadrature::Quadrature};
use hertzchain_core::Chain;
use hertzchain_integrate::{Flow, Observer, StepView};
use serde::{Deserialize, Serialize};

/// Energy bookkeeping: total energy now, its largest deviation from the
/// start, and what has been dissipated.
///
/// The stored energy counts each contact along its current branch: the Hertz
/// potential V while loading, (1 − ω) V while unloading (what it will give
/// back). So `dissipated = E₀ − KE − PE` is exact whenever contacts are open,
/// and at ω = 0 the deviation measures the integrator's energy error.
///
/// Beside it the probe keeps a ledger by mechanism, each a quadrature over
/// the states seen of its power (`Quadrature`; a wall's work across a
/// corner of its motion inside a step exactly, `CornerWork`): the work of a drive
/// (walls' contact forces × their velocities, external forces × their
/// grains' velocities), the loss to ω (the loading force less the
/// unloading branch's, times |dδ/dt|, while a contact opens), to dashpots (the applied force less the elastic one,
/// times dδ/dt) and to drag (η Σ v²). With the mechanical energy
/// E = KE + Σ V(δ) (− g Σ m u), E(t) = E(0) + W − L_ω − L_dashpot − L_drag
/// up to the integrator's and the quadrature's error: the residual.
#[derive(Clone, Debug)]
pub struct EnergyProbe {
    mass_mg: Vec<f64>,
    /// Initial total energy, J.
    pub initial_j: f64,
    /// Total energy at the last state seen, J.
    pub current_j: f64,
    /// Largest |E − E₀| seen, J.
    pub max_deviation_j: f64,
    /// The ledger's terms so far, J.
    pub ledger: Ledger,
    drag: f64,
    mechanical0_j: f64,
    seen: bool,
    quadrature: Quadrature<4>,
    corners: Option<CornerWork>,
}

/// Energy by mechanism over a run, J ([`EnergyProbe`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Ledger {
    /// Work a drive did on the chain.
    pub work_in_j: f64,
    /// Lost to the restitutive loss ω.
    pub dissipated_omega_j: f64,
    /// Lost in the contacts' dashpots.
    pub dissipated_dashpot_j: f64,
    /// Lost to drag.
    pub dissipated_drag_j: f64,
    /// E(end) − [E(0) + W − losses], with E = KE + Σ V(δ) (− g Σ m u): the
    /// integrator's and the quadrature's error.
    pub balance_residual_j: f64,
}

impl EnergyProbe {
    /// A probe for `chain`.
    pub fn new(chain: &Chain) -> Self {
        let e0 = chain.initial_kinetic_energy_j();
        EnergyProbe {
            mass_mg: chain.mass_mg().to_vec(),
            initial_j: e0,
            current_j: e0,
            max_deviation_j: 0.0,
            ledger: Ledger::default(),
            drag: chain.dissipation().map_or(0.0, |d| d.drag),
            mechanical0_j: 0.0,
            seen: false,
            quadrature: Quadrature::new(),
            corners: CornerWork::new(chain),
        }
    }

    /// The powers of the ledger at one state: (work in, ω, dashpot, drag),
    /// J/µs, and the mechanical energy KE + Σ V(δ) (− g Σ m u), J.
    fn powers(&self, s: &StepView<'_>) -> ([f64; 4], f64) {
        let t = s.table;
        let law = t.law();
        let dashpot = t.dashpot().is_some();
        let (mut p_omega, mut p_dash, mut elastic) = (0.0, 0.0, 0.0);
        for c in 0..t.len() {
            let d = s.overlap_mm(c);
            if !(d > hertzchain_contact::OPEN_BELOW_MM) || t.k()[c] == 0.0 {
                continue;
            }
            elastic += law.potential(t.k()[c], d);
            let r = s.overlap_rate(c);
            let fl = t.loading_force(c, d);
            let f = s.contact_force_kn(c);
            // The contacts' loss rate (f − F_l) dδ/dt: ω's share is the
            // unloading branch's reduction while the contact opens, the
            // dashpot's the rest (each all of it where the other is absent).
            let keep = t.keep()[c];
            if !dashpot {
                p_omega += (f - fl) * r;
            } else if keep == 1.0 {
                p_dash += (f - fl) * r;
            } else {
                let f_el = if r < 0.0 { keep * fl } else { fl };
                p_omega += (f_el - fl) * r;
                p_dash += (f - f_el) * r;
            }
        }
        let p_drag = if self.drag > 0.0 {
            (0..s.grains())
                .map(|i| self.drag * s.velocity_mm_per_us(i).powi(2))
                .sum()
        } else {
            0.0
        };
        let e = s.kinetic_energy_j(&self.mass_mg) + elastic + s.body_potential_j(&self.mass_mg);
        ([s.drive_power, p_omega, p_dash, p_drag], e)
    }
}

impl Observer for EnergyProbe {
    fn observe(&mut self, s: &StepView<'_>) -> Flow {
        let e = s.kinetic_energy_j(&self.mass_mg) + s.potential_energy_j() + s.body_potential_j(&self.mass_mg);
        // (The first state seen: an adaptive integrator's dense output
        // inside its first step also counts step 0.)
        if !self.seen {
            self.initial_j = e;
        }
        self.current_j = e;
        self.max_deviation_j = self.max_deviation_j.max((e - self.initial_j).abs());
        let (p, mech) = self.powers(s);
        if !self.seen {
            self.mechanical0_j = mech;
            self.seen = true;
        }
        if let Some(c) = &mut self.corners {
            c.push(s);
        }
        if !self.quadrature.push(s, p) {
            return Flow::Continue;
        }
        let [mut w, lo, ld, lr] = self.quadrature.sum();
        w += self.corners.as_ref().map_or(0.0, |c| c.correction_j);
        let l = &mut self.ledger;
        (
            l.work_in_j,
            l.dissipated_omega_j,
            l.dissipated_dashpot_j,
            l.dissipated_drag_j,
        ) = (w, lo, ld, lr);
        l.balance_residual_j = mech
            - (self.mechanical0_j + l.work_in_j - l.dissipated_omega_j - l.dissipated_dashpot_j - l.dissipated_drag_j);
        // A recorder never has "everything it needs": it never ends a run.
        Flow::Continue
    }
}
