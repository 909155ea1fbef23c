//! The force pass of a Verlet step over the active window: contact forces
//! on the blended loss switch, dashpots from predicted rates, the drive's
//! walls and its power.

use super::Verlet;

/// The forces of the held contacts that bring their rates dδ/dt to zero at
/// the next half step (relative acceleration −r / dt), the others fixed.
/// The mean of max(0, F) over an interval on which F runs linearly from
/// `a` to `b`.
#[inline]
pub(crate) fn positive_mean(a: f64, b: f64) -> f64 {
    if a >= 0.0 && b >= 0.0 {
        0.5 * (a + b)
    } else if a <= 0.0 && b <= 0.0 {
        0.0
    } else {
        let (pos, neg) = if a > b { (a, b) } else { (b, a) };
        pos * pos / (2.0 * (pos - neg))
    }
}

impl<'c> Verlet<'c> {
    pub(super) fn update_forces(&mut self) {
        if self.table.lossy() {
            self.table.forces::<true>(&self.u, &self.v, &mut self.f);
        } else {
            self.table.forces::<false>(&self.u, &self.v, &mut self.f);
        }
        if let Some(dp) = self.dashpot {
            for c in 0..self.f.len() {
                let d = self.table.overlap_mm(c, &self.u);
                // (Only contacts that exist: a free end's slot has k = 0.)
                // A contact that touches and closes at t = 0 carries its
                // dashpot over the whole first half kick.
                let r = self.v[c] - self.v[c + 1];
                self.delta_prev[c] = d;
                if (d > hertzchain_contact::OPEN_BELOW_MM || (d >= 0.0 && r > 0.0)) && self.table.k()[c] > 0.0 {
                    let total = dp.unclipped(self.f[c], d, r);
                    self.total_prev[c] = total;
                    self.f[c] = total.max(0.0);
                    // (Closed for the next step's share: its dashpot already
                    // acted on the whole first half kick.)
                    self.delta_prev[c] = f64::MAX;
                }
            }
        }
        let n = self.u.len() - 2;
        for i in 1..=n {
            let drag = self.drag_im.get(i).map_or(0.0, |d| d * self.v[i]);
            let ext = self.drive_acc.get(i).copied().unwrap_or(0.0);
            self.a[i] = (self.f[i - 1] - self.f[i]) * self.inv_mass[i] + self.g - drag + ext;
        }
    }

    /// Adds each closed contact's dashpot to its elastic force, at the rate
    /// predicted for the force's time t_{n+1} from the half-step rates,
    /// r_{n+1/2} + (r_{n+1/2} − r_{n−1/2})/2 (second order). The clip at 0
    /// is averaged over the kick interval [t_{n+1/2}, t_{n+3/2}] as the
    /// loss switch is: the unclipped total F is taken linear in time
    /// through its values at t_n and t_{n+1}, and the kick gets the mean of
    /// max(0, F) over the interval, so the impulse stays second order where
    /// the force reaches 0 inside a step.
    pub(super) fn add_dashpots(&mut self, dp: hertzchain_contact::Dashpot, m: usize) {
        let m = m.min(self.f.len());
        if self.any_close_extra {
            self.close_extra.iter_mut().for_each(|x| *x = 0.0);
            self.any_close_extra = false;
        }
        for c in 0..m {
            let d = self.table.overlap_mm(c, &self.u);
            // (Only contacts that exist: a free end's slot has k = 0.)
            let before = self.delta_prev[c];
            self.delta_prev[c] = d;
            if d > hertzchain_contact::OPEN_BELOW_MM && self.table.k()[c] > 0.0 {
                // The viscous dashpot jumps on at closing: where the contact
                // closed since the last step (δ linear between the steps, the
                // close at t* = t_n + dt (−δ_n)/(δ_{n+1} − δ_n)), it acts on
                // the part of the kick interval [t_{n+1/2}, t_{n+3/2}] after
                // the close, and, where t* < t_{n+1/2}, also on
                // [t*, t_{n+1/2}], which the last kick could not know of:
                // that share is added to this kick (up to 1.5 of it), so the
                // half-step velocities carry the dashpot's whole impulse.
                // Clipped at one kick, the lost share left the grains off by
                // a first-order impulse (`cargo xtask diff` seed 303 case
                // 1245: T_N 1.1e-3 off at the default step, erratic in dt).
                // (The Kuwabara–Kono dashpot vanishes at δ = 0: no jump.)
                let closed = if before > hertzchain_contact::OPEN_BELOW_MM {
                    1.0
                } else {
                    let share = 0.5 + d / (d - before.min(0.0));
                    if dp.kuwabara_kono { share.min(1.0) } else { share }
                };
                let elastic = self.f[c];
                let total = dp.unclipped(elastic, d, closed * self.rate_pred[c]);
                let prev = self.total_prev[c];
                self.f[c] = positive_mean(0.5 * (total + prev), 1.5 * total - 0.5 * prev);
                if closed > 1.0 {
                    // The share beyond one kick is the past's, [t*, t_{n+1/2}]:
                    // `split_close_extra` gives it to the half kick that ends at
                    // t_{n+1}, so the velocities there (what observers and the
                    // peak finders read) carry it, not the next half step's.
                    let one = dp.unclipped(elastic, d, self.rate_pred[c]);
                    let f_one = positive_mean(0.5 * (one + prev), 1.5 * one - 0.5 * prev);
                    self.close_extra[c] = self.f[c] - f_one;
                    self.total_prev[c] = one;
                    self.any_close_extra = true;
                } else {
                    self.total_prev[c] = total;
                }
            } else {
                self.total_prev[c] = 0.0;
            }
        }
    }

    /// Moves the impulse that a close before t_{n+1/2} adds to this step's
    /// kick ([`Self::add_dashpots`]) into its first half, [t_{n+1/2},
    /// t_{n+1}]: the grains' velocities at t_{n+1} get it whole, and the
    /// acceleration kept for the next half kick is the one without it (the
    /// force at t_{n+1}, the dashpot acting since the close). The kick's
    /// total is unchanged: dt/2 (a + e) + dt/2 (a − e) = dt a. Without it the
    /// velocities at t_{n+1} lagged by half the missed impulse and caught up
    /// one step later, a dip that the peak finders read as a first peak
    /// (`cargo xtask diff --seed 2027 --case 1785`: T_N 9.2e-4 at 0.57 µs
    /// against 3.9e-4 at 17.7 µs).
    pub(super) fn split_close_extra(&mut self, m: usize) {
        let h = 0.5 * self.dt_us;
        let n = self.u.len() - 2;
        for i in 1..=m.min(n) {
            let e = (self.close_extra[i - 1] - self.close_extra[i]) * self.inv_mass[i];
            if e != 0.0 {
                self.v[i] += h * e;
                self.a[i] -= e;
            }
        }
        for c in 0..self.close_extra.len() {
            self.f[c] -= self.close_extra[c];
        }
    }

    /// Records the half-step rates and predicts those at t_{n+1} (before
    /// the force pass, which needs the prediction).
    pub(super) fn predict_rates(&mut self, m: usize) {
        let m = m.min(self.f.len());
        for c in 0..m {
            let r = self.v[c] - self.v[c + 1];
            self.rate_pred[c] = 1.5 * r - 0.5 * self.rate_hist[c];
            self.rate_hist[c] = r;
        }
    }

    /// Moves the walls to t_{n+1} = (step + 1) dt before the force pass:
    /// positions at t_{n+1}, velocities the half-step ones
    /// (u(t_{n+1}) − u(t_n))/dt that the contact rates use; the walls'
    /// discrete accelerations and the forced grains' mean external force
    /// over the kick interval [t_{n+1} − dt/2, t_{n+1} + dt/2] (exact
    /// impulses: a force that switches on inside a step gives the step
    /// exactly its share). Returns the walls' states at t_{n+1}.
    pub(super) fn drive_walls(&mut self) -> Option<[hertzchain_core::WallState; 2]> {
        let d = self.driver.as_ref()?;
        let n = self.u.len() - 2;
        let dt = self.dt_us;
        let t1 = (self.step + 1) as f64 * dt;
        let (l0, r0) = (self.u[0], self.u[n + 1]);
        let [l1, r1] = d.walls(t1, false);
        let [l2, r2] = d.walls(t1 + dt, false);
        self.u[0] = l1.u_mm;
        self.u[n + 1] = r1.u_mm;
        self.v[0] = (l1.u_mm - l0) / dt;
        self.v[n + 1] = (r1.u_mm - r0) / dt;
        self.drive_acc[0] = (l2.u_mm - 2.0 * l1.u_mm + l0) / (dt * dt);
        self.drive_acc[n + 1] = (r2.u_mm - 2.0 * r1.u_mm + r0) / (dt * dt);
        d.force_accel_mean(t1 - 0.5 * dt, t1 + 0.5 * dt, &mut self.drive_acc);
        Some([l1, r1])
    }

    /// After the kick: the external forces and the drive's power at
    /// t_{n+1}, and the guard's allowance (the positive part of the work,
    /// trapezoidal in time).
    pub(super) fn drive_observe(&mut self) {
        let Some(d) = &self.driver else { return };
        // The external forces as the kick applied them: their means over
        // the kick interval (what the chain's energy changes by).
        let n = self.mass_mg.len();
        for p in 1..=n {
            self.ext_kn[p] = self.drive_acc[p] * self.mass_mg[p - 1];
        }
        let p = d.power(&self.f, &self.v, &self.ext_kn);
        self.work_bound += (0.5 * (p + self.drive_power) * self.dt_us).max(0.0);
        self.drive_power = p;
    }
}
