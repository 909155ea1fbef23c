//! Drives in the lanes: moving walls and forces on grains as the scalar
//! Verlet applies them ([`Verlet`](crate::Verlet)'s `drive_walls`, the
//! kick's external term and `drive_observe`). The walls, the forces' means
//! over the kick interval and the drive's power are evaluated lane by lane
//! (a few scalar operations per driven lane and step, the scalar code's);
//! the kick adds each lane's external accelerations on flat rows with one
//! select, so every lane performs the scalar operations and keeps its bits.
//!
//! In a lossy lane the walls' discrete accelerations are kept too: the
//! sliding test reads the drive's share of a contact's relative
//! acceleration, as the scalar held-contact solve does.
//!
//! A lane's walls are its rows 0 and n + 1 (the first ghost grain stands
//! in for the right wall): the drift may move row n + 1, so its position at
//! the step's start is kept for the discrete wall velocity, as the scalar
//! step reads it before the wall moves.

use super::{LANES, Lane, VerletLanes};
use crate::drive::Driver;
use hertzchain_core::WallState;

/// One lane's drive and the scalar integrator's state of it.
#[derive(Clone, Debug)]
struct LaneDrive {
    driver: Driver,
    /// The padded accelerations of this kick (`drive_acc`: each forced
    /// grain's mean external force over its kick interval / m).
    acc: Vec<f64>,
    /// The external forces as the last kick applied them, kN (padded).
    ext_kn: Vec<f64>,
    /// The drive's power at the last step end, J/µs.
    power: f64,
    /// The positive work the drive has done (the energy guard's allowance), J.
    work_bound: f64,
    /// The walls' displacements at the step's start (left, right), mm.
    u_start: [f64; 2],
    /// The walls at the step's end.
    walls: [WallState; 2],
}

/// The drives of a batch.
#[derive(Clone, Debug)]
pub(super) struct DriveRows {
    lanes: [Option<Box<LaneDrive>>; LANES],
    /// Each driven lane's `drive_acc` on its grain rows (0 elsewhere).
    pub(super) ext: Vec<Lane>,
    /// 1 on the grain rows of a driven lane (its kick adds `ext`), else 0.
    pub(super) on: Vec<Lane>,
}

impl DriveRows {
    /// Rows for a batch whose state has `rows` rows.
    pub(super) fn new(rows: usize) -> Self {
        DriveRows {
            lanes: std::array::from_fn(|_| None),
            ext: vec![[0.0; LANES]; rows],
            on: vec![[0.0; LANES]; rows],
        }
    }

    /// Whether a lane holds a driven chain.
    pub(super) fn any(&self) -> bool {
        self.lanes.iter().any(Option::is_some)
    }

    /// Loads the drive of `lane`'s chain of `n` grains from the scalar
    /// run's t = 0 state.
    pub(super) fn load(&mut self, lane: usize, n: usize, start: (&Driver, &[f64], &[f64], f64)) {
        let (driver, acc, ext_kn, power) = start;
        for p in 1..=n {
            self.on[p][lane] = 1.0;
            self.ext[p][lane] = acc[p];
        }
        self.lanes[lane] = Some(Box::new(LaneDrive {
            driver: driver.clone(),
            acc: acc.to_vec(),
            ext_kn: ext_kn.to_vec(),
            power,
            work_bound: 0.0,
            u_start: [0.0; 2],
            walls: [WallState::default(); 2],
        }));
    }

    /// Empties `lane`.
    pub(super) fn clear(&mut self, lane: usize) {
        for rows in [&mut self.ext, &mut self.on] {
            for x in rows.iter_mut() {
                x[lane] = 0.0;
            }
        }
        self.lanes[lane] = None;
    }

    /// Whether `lane`'s drive leaves the pulse a front (a left wall
    /// motion only), None without a drive.
    pub(super) fn left_only(&self, lane: usize) -> Option<bool> {
        self.lanes[lane].as_ref().map(|d| d.driver.left_only())
    }

    /// The power of `lane`'s drive at its last step end, J/µs (0 without one).
    pub(super) fn power(&self, lane: usize) -> f64 {
        self.lanes[lane].as_ref().map_or(0.0, |d| d.power)
    }

    /// The padded accelerations `lane`'s drive gives this kick (the scalar
    /// `drive_acc`; the walls' only in a lossy lane), None without one.
    pub(super) fn acc(&self, lane: usize) -> Option<&[f64]> {
        self.lanes[lane].as_ref().map(|d| &d.acc[..])
    }

    /// The positive work `lane`'s drive has done so far, J (0 without one).
    pub(super) fn work_bound(&self, lane: usize) -> f64 {
        self.lanes[lane].as_ref().map_or(0.0, |d| d.work_bound)
    }
}

impl VerletLanes {
    /// Before the drift: each driven lane's walls where the step starts.
    pub(super) fn drive_save_walls(&mut self) {
        for (l, d) in self.drive.lanes.iter_mut().enumerate() {
            if let Some(d) = d {
                d.u_start = [self.u[0][l], self.u[self.grains[l] + 1][l]];
            }
        }
    }

    /// After the drift, as the scalar `drive_walls`: each driven lane's
    /// walls at t_{n+1}, moving at their mean velocity over the step, and
    /// its forced grains' mean accelerations over the kick interval.
    pub(super) fn drive_walls(&mut self) {
        let (u, v, ext) = (&mut self.u, &mut self.v, &mut self.drive.ext);
        for (l, d) in self.drive.lanes.iter_mut().enumerate() {
            let Some(d) = d else { continue };
            let n = self.grains[l];
            let dt = self.dt[l];
            let t1 = (self.step[l] + 1) as f64 * dt;
            let [l0, r0] = d.u_start;
            let [l1, r1] = d.driver.walls(t1, false);
            u[0][l] = l1.u_mm;
            u[n + 1][l] = r1.u_mm;
            v[0][l] = (l1.u_mm - l0) / dt;
            v[n + 1][l] = (r1.u_mm - r0) / dt;
            if self.lossy[l] {
                // (The walls' discrete accelerations: the sliding test's
                // share of the drive, as the scalar held-contact solve's.)
                let [l2, r2] = d.driver.walls(t1 + dt, false);
                d.acc[0] = (l2.u_mm - 2.0 * l1.u_mm + l0) / (dt * dt);
                d.acc[n + 1] = (r2.u_mm - 2.0 * r1.u_mm + r0) / (dt * dt);
            }
            d.driver.force_accel_mean(t1 - 0.5 * dt, t1 + 0.5 * dt, &mut d.acc);
            for &p in d.driver.forced() {
                ext[p][l] = d.acc[p];
            }
            d.walls = [l1, r1];
        }
    }

    /// After the kick, as the scalar `drive_observe`: the walls'
    /// velocities at t_{n+1}, the external forces as the kick applied
    /// them, the drive's power and the guard's allowance.
    pub(super) fn drive_after(&mut self) {
        let (f, v, mass) = (&self.f, &mut self.v, &self.mass);
        for (l, d) in self.drive.lanes.iter_mut().enumerate() {
            let Some(d) = d else { continue };
            let n = self.grains[l];
            v[0][l] = d.walls[0].v_mm_per_us;
            v[n + 1][l] = d.walls[1].v_mm_per_us;
            for &p in d.driver.forced() {
                d.ext_kn[p] = d.acc[p] * mass[p][l];
            }
            let p = d.driver.power_by(|c| f[c][l], |q| v[q][l], &d.ext_kn);
            d.work_bound += (0.5 * (p + d.power) * self.dt[l]).max(0.0);
            d.power = p;
        }
    }
}
