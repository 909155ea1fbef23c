//! The work of a moving wall across a corner of its motion (a ramp's end,
//! a table's breakpoint, a timed sine's end) inside a step: the trapezoid
//! rule on the power at the step's ends is first order there (the wall's
//! velocity jumps), so such a step's work is taken instead as the integral
//! of the wall's exact velocity times its contact force, the force linear
//! between the step's ends, split at the corners (three-point Gauss on
//! each piece). RK45 ends its steps at the corners; a fixed step does not.

use hertzchain_core::{Chain, Motion};
use hertzchain_integrate::StepView;

use super::quadrature::GAUSS3;

/// A step end as the correction needs it.
#[derive(Clone, Copy, Debug)]
struct End {
    t_us: f64,
    /// The walls' contact forces (contacts 0 and N), kN.
    force_kn: [f64; 2],
    /// The walls' velocities the integrator used there, mm/µs.
    wall_v: [f64; 2],
}

/// The corrections of the trapezoid rule's drive work in steps that
/// contain a corner of a wall's motion.
#[derive(Clone, Debug)]
pub(crate) struct CornerWork {
    walls: [Option<Motion>; 2],
    corners: Vec<f64>,
    n: usize,
    last: Option<End>,
    /// Whether the step now running showed states inside it (then it is
    /// not a trapezoid step).
    inner: bool,
    /// The sum of the corrections, J.
    pub(crate) correction_j: f64,
}

impl CornerWork {
    /// For `chain`, if a wall of it moves with a corner.
    pub(crate) fn new(chain: &Chain) -> Option<Self> {
        let d = chain.drive()?;
        let walls = [d.left.clone(), d.right.clone()];
        let mut corners: Vec<f64> = walls
            .iter()
            .flatten()
            .flat_map(Motion::breakpoints)
            .filter(|t| *t > 0.0)
            .collect();
        if corners.is_empty() {
            return None;
        }
        corners.sort_by(f64::total_cmp);
        corners.dedup();
        Some(CornerWork {
            walls,
            corners,
            n: chain.len(),
            last: None,
            inner: false,
            correction_j: 0.0,
        })
    }

    /// The walls' power at `t` from their contact forces `f`.
    fn power(&self, t: f64, f: [f64; 2]) -> f64 {
        let v = |m: &Option<Motion>| m.as_ref().map_or(0.0, |m| m.at(t, false).v_mm_per_us);
        f[0] * v(&self.walls[0]) - f[1] * v(&self.walls[1])
    }

    /// Feeds a state (all of them, in order).
    pub(crate) fn push(&mut self, s: &StepView<'_>) {
        if s.substep {
            self.inner |= !s.sample;
            return;
        }
        let now = End {
            t_us: s.t_us,
            force_kn: [s.contact_force_kn(0), s.contact_force_kn(self.n)],
            wall_v: {
                let v = s.padded_velocities();
                [v[0], v[self.n + 1]]
            },
        };
        if let Some(a) = self.last
            && !self.inner
        {
            let (t0, t1) = (a.t_us, now.t_us);
            // (A corner at a step's end counts too: the state there has
            // one of the wall's two velocities, which the trapezoid rule
            // then applies to the whole step.)
            let lo = self.corners.partition_point(|&c| c < t0);
            let hi = self.corners.partition_point(|&c| c <= t1);
            if lo < hi && t1 > t0 {
                let h = t1 - t0;
                let force = |t: f64| -> [f64; 2] {
                    let x = (t - t0) / h;
                    std::array::from_fn(|k| a.force_kn[k] + x * (now.force_kn[k] - a.force_kn[k]))
                };
                let mut exact = 0.0;
                let mut from = t0;
                let inside = self.corners[lo..hi].iter().filter(|&&c| c > t0 && c < t1);
                for &to in inside.chain(std::iter::once(&t1)) {
                    let w = to - from;
                    exact += w * GAUSS3
                        .iter()
                        .map(|&(x, g)| {
                            let t = from + x * w;
                            g * self.power(t, force(t))
                        })
                        .sum::<f64>();
                    from = to;
                }
                // (The walls' part of what the trapezoid rule added for
                // this step; forces on grains are left to it.)
                let used = |e: &End| e.force_kn[0] * e.wall_v[0] - e.force_kn[1] * e.wall_v[1];
                let walls_trapezoid = 0.5 * (used(&a) + used(&now)) * h;
                self.correction_j += exact - walls_trapezoid;
            }
        }
        self.last = Some(now);
        self.inner = false;
    }
}
