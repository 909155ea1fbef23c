//! A scene's time scales: the shortest binary contact time, the stability
//! bound of a fixed step, the default Verlet step, and a run's cost estimate.

use hertzchain_contact::Model;
use hertzchain_core::ContactEnds;

use crate::{Error, Result};

/// Time scales of a scene, from the binary Hertz collisions it can produce.
///
/// No grain can carry more kinetic energy than the chain was given, so grain
/// i never moves faster than v_i^max = √(2 E₀ / m_i). Each contact's binary
/// collision at the relative speed v_a^max + v_b^max bounds how short
/// (t_c) and how stiff (dF/dδ at δ_max) that contact can be. These bounds
/// scale exactly like the dynamics (times as R · v^{−1/5}), so a step chosen
/// from them makes results scale invariant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimeScales {
    /// Shortest binary Hertz contact time over all contacts, µs.
    pub contact_time_min_us: f64,
    /// Contact with the shortest contact time.
    pub contact_min: usize,
    /// Estimated Verlet stability limit 2/ω_max, µs, with ω_max² bounded by
    /// Gershgorin's theorem on M⁻¹K at each contact's peak stiffness.
    pub stability_limit_us: f64,
    /// Shortest relaxation time of a contact's dashpot, µs: μ/γ (viscous;
    /// μ the contact's reduced mass) or μ/(γ δ_max^{1/2}) (Kuwabara–Kono,
    /// at the binary collision's δ_max); infinite without one. A strong
    /// dashpot (γ ≳ μ/t_c) relaxes faster than the contact collides.
    pub damping_time_min_us: f64,
}

impl TimeScales {
    /// Steps per shortest contact time used by the default Verlet step.
    ///
    /// Chosen from measurement: at dt = t_c,min / 400 the largest relative
    /// error of T_N or F_N over the paper's chains (ω = 0 and ω > 0) was
    /// 3.3e-6 and falls as dt², so t_c,min / 1000 keeps it near 5e-7
    /// (README, "Accuracy").
    pub const STEPS_PER_CONTACT_TIME: f64 = 1000.0;

    /// The time scales of `chain`.
    pub fn new(model: &Model) -> Result<Self> {
        let (chain, table) = (model.chain(), model.table());
        let e0 = chain.initial_kinetic_energy_j() + model.initial_potential_j() + model.drive_energy_scale_j();
        if !(e0 > 0.0) {
            return Err(Error::NothingMoves);
        }
        let vmax: Vec<f64> = chain.mass_mg().iter().map(|m| (2.0 * e0 / m).sqrt()).collect();
        let n = chain.len();
        let mut tc_min = f64::INFINITY;
        let mut c_min = 0;
        let mut damping_min = f64::INFINITY;
        let dashpot = table.dashpot().filter(|d| d.gamma > 0.0);
        // Σ_c 2 s_c per grain (Gershgorin row sum of K for grain i).
        let mut row = vec![0.0; n];
        for c in 0..table.len() {
            let (speed, bodies) = match chain.contact_ends(c) {
                ContactEnds::Grains(i, j) => (vmax[i] + vmax[j], [Some(i), Some(j)]),
                ContactEnds::LeftWall => (vmax[0], [Some(0), None]),
                ContactEnds::RightWall => (vmax[n - 1], [Some(n - 1), None]),
                ContactEnds::None => continue,
            };
            let b = table.binary(c, speed).ok_or(Error::DegenerateScales {
                what: "stiffness of a contact (kN/mm^1.5)",
                value: table.k()[c],
                hint: "the elastic constant D is too large for its radius: the stiffness √R_eff / D underflows",
            })?;
            let tc = b.contact_time_us();
            if tc < tc_min {
                tc_min = tc;
                c_min = c;
            }
            if let Some(d) = dashpot {
                let rate = if d.kuwabara_kono {
                    d.gamma * b.delta_max_mm().sqrt()
                } else {
                    d.gamma
                };
                damping_min = damping_min.min(b.mu_mg / rate);
            }
            let s = b.peak_stiffness_kn_per_mm();
            for i in bodies.into_iter().flatten() {
                row[i] += 2.0 * s;
            }
        }
        let omega2_max = row
            .iter()
            .zip(chain.inv_mass())
            .map(|(r, im)| r * im)
            .fold(0.0, f64::max);
        let stability_limit_us = if omega2_max > 0.0 {
            2.0 / omega2_max.sqrt()
        } else {
            f64::INFINITY
        };
        if tc_min.is_nan() {
            return Err(Error::DegenerateScales {
                what: "shortest binary contact time (µs)",
                value: tc_min,
                hint: "check the elastic constants and the impact velocity",
            });
        }
        if !tc_min.is_finite() {
            // No contact at all: free grains; any step is exact.
            tc_min = f64::INFINITY;
        }
        if !(tc_min > 1e-250) {
            return Err(Error::DegenerateScales {
                what: "shortest binary contact time (µs)",
                value: tc_min,
                hint: "use fewer grains or a smaller taper",
            });
        }
        if !(stability_limit_us > 0.0) {
            return Err(Error::DegenerateScales {
                what: "Verlet stability limit (µs)",
                value: stability_limit_us,
                hint: "use fewer grains or a smaller taper",
            });
        }
        Ok(TimeScales {
            contact_time_min_us: tc_min,
            contact_min: c_min,
            stability_limit_us,
            damping_time_min_us: damping_min,
        })
    }

    /// RK45 steps per shortest contact time at rtol = 1e-9 used by
    /// [`Self::estimate`]: the largest measured over the paper's chains
    /// (48 for a monodisperse chain of 20; tapered chains take 3–15, since
    /// t_c,min bounds the smallest grain's contact time from below).
    pub const RK45_STEPS_PER_CONTACT_TIME: f64 = 50.0;

    /// An estimate of the cost of running to `t_end_us` with `method`
    /// (an upper bound for RK45; the run may also stop earlier at its first
    /// peaks), from the step rule and the shortest contact time.
    pub fn estimate(&self, method: crate::Method, grains: usize, t_end_us: f64) -> CostEstimate {
        let (steps, ns_per_grain_step) = match method {
            crate::Method::Verlet { dt_us } | crate::Method::VerletPlain { dt_us } => {
                (t_end_us / dt_us.unwrap_or_else(|| self.default_dt_us()), 4.0)
            }
            crate::Method::Rk45(s) => {
                let per_tc = Self::RK45_STEPS_PER_CONTACT_TIME * (1e-9 / s.rtol.min(s.atol)).powf(0.2);
                let steps = if self.contact_time_min_us.is_finite() {
                    t_end_us / self.contact_time_min_us * per_tc
                } else {
                    1.0
                };
                (steps, 400.0)
            }
        };
        CostEstimate {
            steps,
            seconds: steps * grains.max(1) as f64 * ns_per_grain_step * 1e-9,
            contact_time_min_us: self.contact_time_min_us,
            contact_min: self.contact_min,
        }
    }

    /// Refuses a run to `t_end_us` that cannot finish: more than 1e12
    /// shortest contact times (a lower bound on the steps of any
    /// integrator that resolves the stiffest contact).
    pub fn check_finishable(&self, t_end_us: f64) -> Result<()> {
        let steps = t_end_us / self.contact_time_min_us;
        if steps > crate::MAX_FIXED_STEPS {
            return Err(Error::CannotFinish {
                steps,
                t_end_us,
                contact_time_us: self.contact_time_min_us,
                contact: self.contact_min,
            });
        }
        Ok(())
    }

    /// The default Verlet step: the shorter of t_c,min and the dashpots'
    /// relaxation time, over [`Self::STEPS_PER_CONTACT_TIME`], µs.
    ///
    /// A strong dashpot's relaxation time μ/γ can be far below the contact
    /// time, and Verlet's error grows as (dt γ/μ)² (measured: T_N 6.9e-3
    /// off at t_c/1000 on `cargo xtask diff` seed 101 case 409, where
    /// μ/γ = 12 such steps; 1.3e-4, 3.2e-5, 8e-6 at μ/γ over 87, 174, 348
    /// steps), so the step resolves it as it does the contact time.
    pub fn default_dt_us(&self) -> f64 {
        let t = self.contact_time_min_us.min(self.damping_time_min_us);
        if t.is_finite() {
            t / Self::STEPS_PER_CONTACT_TIME
        } else {
            1.0
        }
    }
}

/// What a run will cost, estimated before it starts ([`TimeScales::estimate`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CostEstimate {
    /// Steps to the end time.
    pub steps: f64,
    /// Wall time on one core, s (from the step count and a per-step cost
    /// measured on the development machine: 4 ns per grain for Verlet,
    /// 400 ns per grain for RK45).
    pub seconds: f64,
    /// The shortest binary contact time, µs, which sets the step.
    pub contact_time_min_us: f64,
    /// The contact it belongs to.
    pub contact_min: usize,
}

#[cfg(test)]
mod tests {
    use super::*;
    use hertzchain_core::ChainSpec;

    #[test]
    fn limit_is_well_above_default_and_below_contact_time() {
        for spec in [
            ChainSpec::doney_sen_tapered(20, 0.1, 0.0),
            ChainSpec::doney_sen_monodisperse(10, 0.0),
            ChainSpec::doney_sen_inverse(10, 0.2, 0.05),
        ] {
            let chain = spec.build().unwrap();
            let t = TimeScales::new(&Model::new(chain).unwrap()).unwrap();
            assert!(t.stability_limit_us < t.contact_time_min_us);
            assert!(t.default_dt_us() < 0.05 * t.stability_limit_us, "{t:?}");
        }
    }

    #[test]
    fn time_scales_scale_as_r_v_minus_fifth() {
        let s = |r: f64, v: f64| {
            let mut spec = ChainSpec::doney_sen_tapered(12, 0.07, 0.0);
            spec.shape = hertzchain_core::Shape::Tapered {
                grains: 12,
                taper: 0.07,
                radius_mm: r,
            };
            spec.initial = hertzchain_core::Initial::Struck { velocity_mm_per_us: v };
            let chain = spec.build().unwrap();
            TimeScales::new(&Model::new(chain).unwrap()).unwrap()
        };
        let a = s(5.0, 0.01);
        let b = s(10.0, 0.1);
        let ratio = 2.0 * 10f64.powf(-0.2);
        assert!((b.contact_time_min_us / a.contact_time_min_us - ratio).abs() < 1e-12);
        assert!((b.stability_limit_us / a.stability_limit_us - ratio).abs() < 1e-12);
    }
}
