//! The lanes' sliding test: which lanes met a contact that the scalar
//! Verlet may hold in the sliding mode (or load in full), so that their
//! chains are rerun there.

use super::{LANES, VerletLanes};

/// The lanes' sliding test for one contact: whether the scalar
/// [`Verlet`](crate::Verlet) may change its force in this step by holding
/// it in the sliding mode or loading it in full. `fc` is its blended force,
/// `rate` its dδ/dt at the half step, `gain` 2 dt (im_c + im_{c+1}) ω / (1 − ω),
/// `keep` 1 − ω, `fl` its loading force and `f_rest` the force its
/// neighbours' forces would hold it at rest with. A superset of the
/// scalar solve's entry conditions, each with a relative slack of 1e-9
/// (the scalar integrator asserts it in debug builds).
pub(crate) fn may_hold(fc: f64, rate: f64, gain: f64, keep: f64, fl: f64, f_rest: f64) -> bool {
    if !(fc > 0.0 && rate.abs() <= gain * fc) || keep >= 1.0 {
        return false;
    }
    // Inside [(1 − ω)F, F] the scalar run may hold the contact; above F,
    // with the blended force below F, it may load it in full (the box
    // LCP's upper bound).
    let above_loads = f_rest > fl * (1.0 + 1e-9) && fc < fl;
    f_rest >= keep * fl * (1.0 - 1e-9) && (f_rest <= fl * (1.0 + 1e-9) || above_loads)
}

impl VerletLanes {
    /// The relative acceleration of contact `c` in `lane` besides the
    /// contact forces, as the scalar held-contact solve's: the body force's
    /// share, the drag's at the velocities predicted for t_{n+1} (before
    /// the kick: `a` is the last step's) and a drive's.
    fn extra_accel(&self, lane: usize, c: usize) -> f64 {
        let n = self.grains[lane];
        let body = crate::held::body_relative_accel(c, n, self.g[lane]);
        let drag = if self.drag_rows[1][lane] != 0.0 {
            let d = |p: usize| self.drag_rows[p][lane] * (self.v[p][lane] + self.half[lane] * self.a[p][lane]);
            d(c + 1) - d(c)
        } else {
            0.0
        };
        let driven = self.drive.acc(lane).map_or(0.0, |a| a[c] - a[c + 1]);
        body + drag + driven
    }

    /// Whether `lane` has met a contact that the scalar [`Verlet`](crate::Verlet)
    /// may hold at dδ/dt = 0 (the sliding mode of the loss law, solved there
    /// by a tridiagonal solve the lanes do not do). From the step at which
    /// this turns true the lane's trajectory is no longer the scalar one:
    /// its chain must be rerun on the scalar integrator. The test is a
    /// superset of the scalar integrator's, so a lane that never reports it
    /// stays bit-identical to the scalar run.
    pub fn sliding(&self, lane: usize) -> bool {
        self.sliding[lane]
    }

    /// Flags lanes in which a contact within the first `m + 1` meets the
    /// necessary conditions for the scalar integrator to hold it: loaded
    /// and lossy, a rate dδ/dt at the half step within one step's reach of
    /// zero under the branch interval, and neighbours whose forces would
    /// hold it at rest inside [(1 − ω)F, F] (with a relative slack of 1e-9
    /// for rounding).
    pub(super) fn detect_sliding(&mut self, m: usize) {
        let rows = m.min(self.n) + 1;
        for c in 0..rows {
            let (f, rp, gain) = (&self.f[c], &self.rate_prev[c], &self.hold_gain[c]);
            // The held force and the force at rest differ by at most ωF,
            // and F ≤ f / (1 − ω), so |r| ≤ dt (im_c + im_{c+1}) ω f / (1 − ω)
            // (twice that here, for rounding). One select per lane, no branch.
            let mut near = false;
            for l in 0..LANES {
                near |= (f[l] > 0.0) & (rp[l].abs() <= gain[l] * f[l]);
            }
            if near {
                self.check_hold(c);
            }
        }
    }

    /// The rest of [`Self::detect_sliding`]'s test for contact `c` in every
    /// lane: whether its neighbours' forces would hold it at rest inside
    /// [(1 − ω)F, F].
    fn check_hold(&mut self, c: usize) {
        let (im0, im1) = (self.inv_mass[c], self.inv_mass[c + 1]);
        for l in 0..LANES {
            let (fc, gain) = (self.f[c][l], self.hold_gain[c][l]);
            if self.sliding[l] || self.grains[l] == 0 || !(fc > 0.0 && self.rate_prev[c][l].abs() <= gain * fc) {
                continue;
            }
            let keep = self.keep[c][l];
            if keep >= 1.0 {
                continue;
            }
            let fl = self.law(l).force(self.k[c][l], self.overlap(l, c));
            let left = if c > 0 { im0[l] * self.f[c - 1][l] } else { 0.0 };
            let right = if c < self.n { im1[l] * self.f[c + 1][l] } else { 0.0 };
            let f_rest = (left + right + self.extra_accel(l, c)) / (im0[l] + im1[l]);
            if may_hold(fc, self.rate_prev[c][l], gain, keep, fl, f_rest) {
                self.sliding[l] = true;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::LaneKernel;
    use hertzchain_contact::Model;
    use hertzchain_core::{ChainSpec, Drive, End, Forcing};

    /// A lossy three-grain chain, free at the left, grain 1 pushed by F
    /// (or not), put by hand in a state where contact 1 carries F and
    /// contact 2 0.9 F at rest and contact 3 is open: with the force's
    /// share of contact 1's relative acceleration its neighbours hold it at
    /// rest inside [(1 − ω)F, F]; without it they do not, and neither holds
    /// contact 2.
    fn flagged(pushed: bool) -> bool {
        let force = 0.5;
        let mut spec = ChainSpec::doney_sen_monodisperse(3, 0.1);
        spec.left = End::Free;
        if pushed {
            spec.drive = Some(Drive {
                forces: vec![Forcing::Step {
                    grain: 1,
                    amplitude_kn: force,
                    duration_us: None,
                    start_us: 0.0,
                }],
                ..Drive::default()
            });
        }
        let model = Model::new(spec.build().unwrap()).unwrap();
        let mut lanes = VerletLanes::new(3, LaneKernel::Portable);
        lanes.load(0, &model, 1e-3).unwrap();
        let k = model.table().k();
        let delta = |f: f64, c: usize| (f / k[c]).powf(2.0 / 3.0);
        let (d1, d2) = (delta(force, 1), delta(0.9 * force, 2));
        // Padded rows: 0 the free end, 4 the right wall; δ_c = u_c − u_{c+1}.
        let u = [0.0, d1 + d2 - 1e-3, d2 - 1e-3, -1e-3, 0.0];
        for p in 0..5 {
            lanes.u[p][0] = u[p];
            lanes.v[p][0] = 0.0;
            lanes.a[p][0] = 0.0;
        }
        for (c, f) in [
            0.0,
            model.table().law().force(k[1], d1),
            model.table().law().force(k[2], d2),
            0.0,
        ]
        .into_iter()
        .enumerate()
        {
            lanes.f[c][0] = f;
            lanes.rate_prev[c][0] = 0.0;
        }
        lanes.detect_sliding(3);
        lanes.sliding(0)
    }

    /// Two lossy tapered grains with free ends under a drag η (or not),
    /// moving together at V with their contact carrying F: the drag slows
    /// the lighter second grain more, so that the first presses on it with
    /// η (1/m₂ − 1/m₁) V / (1/m₁ + 1/m₂), set to 0.95 F, which holds the
    /// contact at rest inside [(1 − ω)F, F]; without the drag's share
    /// nothing holds it.
    fn flagged_under_drag(drag: bool) -> bool {
        use hertzchain_core::Dissipation;
        let (force, eta) = (0.5, 0.5);
        let mut spec = ChainSpec::doney_sen_tapered(2, 0.3, 0.1);
        spec.left = End::Free;
        spec.right = End::Free;
        spec.dissipation = drag.then_some(Dissipation {
            model: None,
            gamma: 0.0,
            drag: eta,
        });
        let model = Model::new(spec.build().unwrap()).unwrap();
        let im = model.chain().inv_mass();
        let speed = 0.95 * force * (im[0] + im[1]) / (eta * (im[1] - im[0]));
        let mut lanes = VerletLanes::new(2, LaneKernel::Portable);
        lanes.load(0, &model, 1e-3).unwrap();
        let k = model.table().k();
        let d1 = (force / k[1]).powf(2.0 / 3.0);
        let (u, v) = ([0.0, d1, 0.0, 0.0], [0.0, speed, speed, 0.0]);
        for p in 0..4 {
            lanes.u[p][0] = u[p];
            lanes.v[p][0] = v[p];
            lanes.a[p][0] = 0.0;
        }
        for (c, f) in [0.0, model.table().law().force(k[1], d1), 0.0].into_iter().enumerate() {
            lanes.f[c][0] = f;
            lanes.rate_prev[c][0] = 0.0;
        }
        lanes.detect_sliding(2);
        lanes.sliding(0)
    }

    #[test]
    fn the_sliding_test_carries_a_drags_share() {
        assert!(flagged_under_drag(true), "the drag holds the contact at rest");
        assert!(!flagged_under_drag(false), "without the drag nothing holds it");
    }

    /// A lossy two-grain chain, free at the left, whose right wall shakes
    /// (u = A sin ωt), at the step whose end is a crest of the wall: grain
    /// 2 rides on the wall, which decelerates it with −A ω² (the discrete
    /// acceleration the scalar solve reads), so that their contact carrying
    /// F = 0.95 F_load(δ) at rest is held by the wall's share alone (a lane
    /// marked lossless keeps no wall acceleration: `lossy`).
    fn flagged_by_the_wall(lossy: bool) -> bool {
        use hertzchain_core::Motion;
        let (amplitude, khz, dt) = (1e-3, 10.0, 1e-3);
        let mut spec = ChainSpec::doney_sen_monodisperse(2, 0.1);
        spec.left = End::Free;
        spec.drive = Some(Drive {
            right: Some(Motion::Sine {
                amplitude_mm: amplitude,
                frequency_khz: khz,
                duration_us: None,
            }),
            ..Drive::default()
        });
        let model = Model::new(spec.build().unwrap()).unwrap();
        let mut lanes = VerletLanes::new(2, LaneKernel::Portable);
        lanes.load(0, &model, dt).unwrap();
        // (Whether the lane keeps the walls' accelerations.)
        lanes.lossy[0] = lossy;
        // The step from t0 to t1 = a quarter period (the crest).
        let w = 2.0 * std::f64::consts::PI * khz * 1e-3;
        let quarter = (0.25 * 1e3 / khz / dt).round() as u64;
        lanes.step[0] = quarter - 1;
        lanes.u[3][0] = amplitude * (w * (quarter - 1) as f64 * dt).sin();
        lanes.drive_save_walls();
        lanes.drive_walls();
        let wall_acc = lanes.drive.acc(0).unwrap()[3];
        assert!(
            wall_acc < 0.0 || !lossy,
            "the wall decelerates at its crest: {wall_acc}"
        );
        let k = model.table().k();
        let im2 = model.chain().inv_mass()[1];
        let f_load = amplitude * w * w / im2 / 0.95;
        let d2 = (f_load / k[2]).powf(2.0 / 3.0);
        let wall_u = lanes.u[3][0];
        lanes.u[2][0] = wall_u + d2;
        lanes.u[1][0] = wall_u + d2 - 1e-3;
        lanes.v[1][0] = 0.0;
        lanes.v[2][0] = lanes.v[3][0];
        for (c, f) in [0.0, 0.0, model.table().law().force(k[2], d2)].into_iter().enumerate() {
            lanes.f[c][0] = f;
            lanes.rate_prev[c][0] = 0.0;
        }
        lanes.detect_sliding(2);
        lanes.sliding(0)
    }

    #[test]
    fn the_sliding_test_carries_a_moving_walls_share() {
        assert!(
            flagged_by_the_wall(true),
            "the wall's deceleration holds the contact at rest"
        );
        // (Without the wall's acceleration nothing holds it.)
        assert!(!flagged_by_the_wall(false));
    }

    #[test]
    fn the_sliding_test_carries_a_drives_share() {
        assert!(
            flagged(true),
            "the pushed contact is held at rest by its neighbour and the force"
        );
        assert!(!flagged(false), "without the force nothing holds it");
    }
}
