//! A chain's drive (moving walls, forces on grains) as the integrators
//! evaluate it: padded per-body accelerations at a time, and the work the
//! drive does.

use hertzchain_contact::Model;
use hertzchain_core::{Drive, WallState};

/// The drive of a model, prepared for an integrator.
#[derive(Clone, Debug)]
pub(crate) struct Driver {
    drive: Drive,
    /// Padded index of each force's grain.
    grain_p: Vec<usize>,
    /// The forced grains, padded, each once.
    unique_p: Vec<usize>,
    inv_mass_p: Vec<f64>,
    n: usize,
}

impl Driver {
    /// The model's drive; `None` without one.
    pub(crate) fn new(model: &Model) -> Option<Driver> {
        let drive = model.chain().drive()?.clone();
        let n = model.len();
        let mut inv_mass_p = vec![0.0; n + 2];
        inv_mass_p[1..=n].copy_from_slice(model.chain().inv_mass());
        let grain_p: Vec<usize> = drive.forces.iter().map(|f| f.grain_index() + 1).collect();
        let mut unique_p = grain_p.clone();
        unique_p.sort_unstable();
        unique_p.dedup();
        Some(Driver {
            grain_p,
            unique_p,
            drive,
            inv_mass_p,
            n,
        })
    }

    /// The forced grains, padded, each once.
    pub(crate) fn forced(&self) -> &[usize] {
        &self.unique_p
    }

    /// Whether every moving body sits at the left end (a left wall motion
    /// and nothing else): then the pulse still has a front.
    pub(crate) fn left_only(&self) -> bool {
        self.drive.right.is_none() && self.drive.forces.is_empty()
    }

    /// The walls at `t` (left, right); a fixed wall is at rest at 0.
    #[inline]
    pub(crate) fn walls(&self, t: f64, left: bool) -> [WallState; 2] {
        let w = |m: &Option<hertzchain_core::Motion>| m.as_ref().map_or(WallState::default(), |m| m.at(t, left));
        [w(&self.drive.left), w(&self.drive.right)]
    }

    /// Writes the external force per unit mass on each forced grain at
    /// `t` into `acc` (padded; other slots untouched).
    pub(crate) fn force_accel(&self, t: f64, left: bool, acc: &mut [f64]) {
        for &p in &self.grain_p {
            acc[p] = 0.0;
        }
        for (f, &p) in self.drive.forces.iter().zip(&self.grain_p) {
            acc[p] += f.at(t, left) * self.inv_mass_p[p];
        }
    }

    /// As [`Self::force_accel`], the mean over [t0, t1] (exact).
    pub(crate) fn force_accel_mean(&self, t0: f64, t1: f64, acc: &mut [f64]) {
        for &p in &self.grain_p {
            acc[p] = 0.0;
        }
        for (f, &p) in self.drive.forces.iter().zip(&self.grain_p) {
            acc[p] += f.mean(t0, t1) * self.inv_mass_p[p];
        }
    }

    /// The power the drive puts into the chain, kW (J/µs): the wall
    /// contacts' forces times the walls' velocities and the external
    /// forces times their grains' velocities.
    pub(crate) fn power(&self, f: &[f64], v: &[f64], ext_kn: &[f64]) -> f64 {
        self.power_by(|c| f[c], |p| v[p], ext_kn)
    }

    /// [`Self::power`] of a state read through `f(contact)` and
    /// `v(padded body)` (a lane of a batch): the same operations.
    #[inline]
    pub(crate) fn power_by(&self, f: impl Fn(usize) -> f64, v: impl Fn(usize) -> f64, ext_kn: &[f64]) -> f64 {
        let n = self.n;
        let mut p = f(0) * v(0) - f(n) * v(n + 1);
        for &g in &self.unique_p {
            p += ext_kn[g] * v(g);
        }
        p
    }

    /// Times where the drive is not smooth, sorted, µs.
    pub(crate) fn breakpoints(&self) -> Vec<f64> {
        self.drive.breakpoints()
    }
}
