//! Fixed-step velocity Verlet on padded structure-of-arrays buffers, with the
//! active window and the held (sliding) contacts solved inside the step.

use hertzchain_contact::{ContactTable, Model};

use crate::{Error, Observer, Result, RunStats, StepView, StopReason, TimeScales};

/// Settings of a fixed-step velocity Verlet run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VerletSettings {
    /// Time step, µs. Finite, > 0 and below the scene's stability limit
    /// ([`TimeScales::stability_limit_us`]). Default: [`TimeScales::default_dt_us`].
    pub dt_us: f64,
    /// End time, µs; the run stops earlier if the observer says so.
    pub t_end_us: f64,
}

/// Velocity Verlet (Allen & Tildesley, *Computer Simulation of Liquids*,
/// §3.2) on the Hertz chain, fixed step:
///
/// ```text
/// v ← v + (dt/2) a;  u ← u + dt v;  a ← F(u, v)/m;  v ← v + (dt/2) a
/// ```
///
/// At ω = 0 the method is second order and symplectic. At ω > 0 the loss
/// branch of Eq. (5) switches where dδ/dt changes sign; a plain step that
/// applies one branch to the whole step is first order there. Here each
/// contact's force is the branch averaged over its kick interval
/// ([`ContactTable::forces_blended`]: the half-step rates, extrapolated
/// linearly, locate the switch inside the step), which keeps the method
/// second order at ω > 0. Where neighbours hold a contact at dδ/dt ≈ 0
/// (the sliding mode of the loss law) the step solves for the force between
/// (1 − ω)F and F that keeps it there (one tridiagonal solve per run of held
/// contacts, see `hold_sliding` in the source); blending
/// alone would chatter between the branches and, where several neighbouring
/// contacts slide together, converge to a different limit than the exact
/// (Filippov) dynamics.
///
/// The state arrays are padded with one fixed wall entry at each end so the
/// hot loop has no special cases; nothing is allocated per step.
#[derive(Clone, Debug)]
pub struct Verlet<'c> {
    table: &'c ContactTable,
    inv_mass: Vec<f64>,
    mass_mg: Vec<f64>,
    u: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
    f: Vec<f64>,
    rate_prev: Vec<f64>,
    /// Uniform body acceleration (gravity), mm/µs²; 0 without one.
    g: f64,
    /// The contacts' dashpot, if any.
    dashpot: Option<hertzchain_contact::Dashpot>,
    /// Drag η/m_i per padded grain (empty without drag), 1/µs.
    drag_im: Vec<f64>,
    /// With a dashpot: each contact's half-step rate of the last step, and
    /// the rate predicted at the force's time t_{n+1}.
    rate_hist: Vec<f64>,
    rate_pred: Vec<f64>,
    /// With a dashpot: each contact's unclipped total force at the last
    /// step (0 while open), and its overlap then.
    total_prev: Vec<f64>,
    delta_prev: Vec<f64>,
    dt_us: f64,
    step: u64,
    e0_j: f64,
    scales: TimeScales,
    plain_switch: bool,
    full_width: bool,
    /// Contacts held at dδ/dt = 0 by their neighbours (sliding mode).
    held: Vec<bool>,
    /// Scratch: contacts examined by [`Self::hold_sliding`] this step.
    candidates: Vec<usize>,
    /// Scratch: where released contacts sit during [`Self::hold_sliding`].
    bound: Vec<Bound>,
    /// Scratch of the tridiagonal solve.
    thomas: (Vec<f64>, Vec<f64>),
    /// Contacts that entered the held (sliding) mode so far.
    hold_entries: u64,
    /// Contacts held now.
    n_held: usize,
    /// Steps whose held-contact solve hit its iteration cap.
    hold_unsolved: u64,
    /// Scratch: contacts whose rate changed sign in the last force pass.
    switched: Vec<bool>,
    /// Whether held contacts are solved for ([`Self::without_sliding_solve`]).
    sliding_solve: bool,
    /// Moving walls and external forces, if any.
    driver: Option<crate::drive::Driver>,
    /// With a drive: each padded body's prescribed acceleration this kick
    /// (a forced grain's mean external force over its kick interval / m;
    /// a moving wall's discrete acceleration); empty without one.
    drive_acc: Vec<f64>,
    /// With a drive: the external forces at the current time, kN (padded).
    ext_kn: Vec<f64>,
    /// With a drive: its power now, J/µs, and the positive work it has
    /// done so far (the energy guard's allowance), J.
    drive_power: f64,
    work_bound: f64,
}

/// Where a contact released from the sliding mode sits this step
/// ([`Verlet::hold_sliding`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Bound {
    None,
    Lower,
    Upper,
}

/// Steps between the cheap energy checks that catch instability.
const CHECK_EVERY: u64 = 256;
/// Kinetic energy may exceed the initial energy by this fraction before the
/// run is stopped as unstable (physically it never exceeds it).
const ENERGY_SLACK: f64 = 0.05;

impl<'c> Verlet<'c> {
    /// Prepares a run of `chain` with `table`; validates the step.
    pub fn new(model: &'c Model, dt_us: f64) -> Result<Self> {
        let (chain, table) = (model.chain(), model.table());
        if !(dt_us.is_finite() && dt_us > 0.0) {
            return Err(Error::InvalidStep { dt_us });
        }
        let scales = TimeScales::new(model)?;
        if dt_us > scales.stability_limit_us {
            return Err(Error::AboveStabilityLimit {
                dt_us,
                limit_us: scales.stability_limit_us,
                safe_us: scales.default_dt_us(),
            });
        }
        let n = chain.len();
        let pad = |x: &[f64]| {
            let mut p = Vec::with_capacity(n + 2);
            p.push(0.0);
            p.extend_from_slice(x);
            p.push(0.0);
            p
        };
        let mut s = Verlet {
            table,
            inv_mass: pad(chain.inv_mass()),
            mass_mg: chain.mass_mg().to_vec(),
            u: vec![0.0; n + 2],
            v: pad(chain.velocity0()),
            a: vec![0.0; n + 2],
            f: vec![0.0; n + 1],
            rate_prev: vec![0.0; n + 1],
            g: chain.body_acceleration(),
            dashpot: table.dashpot(),
            drag_im: match chain.dissipation() {
                Some(d) if d.drag > 0.0 => pad(chain.inv_mass()).iter().map(|im| d.drag * im).collect(),
                _ => Vec::new(),
            },
            rate_hist: if table.dashpot().is_some() {
                vec![0.0; n + 1]
            } else {
                Vec::new()
            },
            rate_pred: if table.dashpot().is_some() {
                vec![0.0; n + 1]
            } else {
                Vec::new()
            },
            total_prev: if table.dashpot().is_some() {
                vec![0.0; n + 1]
            } else {
                Vec::new()
            },
            delta_prev: if table.dashpot().is_some() {
                vec![0.0; n + 1]
            } else {
                Vec::new()
            },
            dt_us,
            step: 0,
            e0_j: model.initial_guarded_energy_j(),
            scales,
            plain_switch: false,
            // A loaded chain (precompression, body force) has forces ahead
            // of the pulse: no active window.
            full_width: model.preloaded(),
            // (Viscous terms vanish at rest: the active window holds.)
            held: vec![false; n + 1],
            bound: vec![Bound::None; n + 1],
            thomas: (vec![0.0; n + 1], vec![0.0; n + 1]),
            candidates: Vec::with_capacity(n + 1),
            sliding_solve: true,
            hold_entries: 0,
            n_held: 0,
            hold_unsolved: 0,
            switched: vec![false; n + 1],
            driver: crate::drive::Driver::new(model),
            drive_acc: Vec::new(),
            ext_kn: Vec::new(),
            drive_power: 0.0,
            work_bound: 0.0,
        };
        if let Some(d) = &s.driver {
            // Walls at t = 0 (u = 0), moving at their initial speed; forced
            // grains get the mean force of the first half kick [0, dt/2].
            s.full_width |= !d.left_only();
            s.drive_acc = vec![0.0; n + 2];
            s.ext_kn = vec![0.0; n + 2];
            let [l, r] = d.walls(0.0, false);
            s.v[0] = l.v_mm_per_us;
            s.v[n + 1] = r.v_mm_per_us;
            d.force_accel_mean(0.0, 0.5 * dt_us, &mut s.drive_acc);
            for p in 1..=n {
                s.ext_kn[p] = s.drive_acc[p] * s.mass_mg[p - 1];
            }
        }
        s.update_forces();
        if let Some(d) = &s.driver {
            s.drive_power = d.power(&s.f, &s.v, &s.ext_kn);
        }
        for c in 0..=n {
            s.rate_prev[c] = s.v[c] - s.v[c + 1];
        }
        if s.dashpot.is_some() {
            s.rate_hist.copy_from_slice(&s.rate_prev);
        }
        Ok(s)
    }

    /// Applies one loss branch per step, chosen by the sign of dδ/dt at the
    /// half-step velocities, instead of the blended force: the textbook
    /// scheme (and the paper's protocol), first order at ω > 0. Kept as the
    /// baseline the blended step is measured against.
    pub fn with_plain_loss_switch(mut self) -> Self {
        self.plain_switch = true;
        self
    }

    /// Leaves contacts that are held at dδ/dt ≈ 0 to the blended force alone
    /// (which then chatters between the branches) instead of solving for
    /// the force that holds them. For comparison only: that limit is not the
    /// sliding mode's.
    pub fn without_sliding_solve(mut self) -> Self {
        self.sliding_solve = false;
        self
    }

    /// Steps every grain every step instead of only the active window (the
    /// grains the pulse has reached); gives bit-identical results, slower.
    /// For tests and benchmarks of the window.
    pub fn with_full_width(mut self) -> Self {
        self.full_width = true;
        self
    }

    /// The padded state (u, v, a, f, rate_prev) for the lane kernel, which
    /// starts each chain from exactly the scalar integrator's t = 0.
    pub(crate) fn padded_state(&self) -> [&[f64]; 5] {
        [&self.u, &self.v, &self.a, &self.f, &self.rate_prev]
    }

    /// How many times a contact entered the held (sliding) mode so far; 0
    /// in a run that never met the sliding mode.
    pub fn hold_entries(&self) -> u64 {
        self.hold_entries
    }

    /// The scene's time scales.
    pub fn scales(&self) -> &TimeScales {
        &self.scales
    }

    /// Current time, µs.
    pub fn t_us(&self) -> f64 {
        self.step as f64 * self.dt_us
    }

    /// A view of the current state.
    pub fn view(&self) -> StepView<'_> {
        let mut view = StepView::new(self.t_us(), self.step, &self.u, &self.v, &self.a, &self.f, self.table);
        view.held = &self.held;
        view.g = self.g;
        view.ext = &self.ext_kn;
        view.drive_power = self.drive_power;
        view
    }

    fn update_forces(&mut self) {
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
    fn add_dashpots(&mut self, dp: hertzchain_contact::Dashpot, m: usize) {
        let m = m.min(self.f.len());
        for c in 0..m {
            let d = self.table.overlap_mm(c, &self.u);
            // (Only contacts that exist: a free end's slot has k = 0.)
            let before = self.delta_prev[c];
            self.delta_prev[c] = d;
            if d > hertzchain_contact::OPEN_BELOW_MM && self.table.k()[c] > 0.0 {
                // The viscous dashpot jumps on at closing: where the contact
                // closed since the last step (δ linear between the steps),
                // it acts on the part of the kick interval after the close.
                let closed = if before > hertzchain_contact::OPEN_BELOW_MM {
                    1.0
                } else {
                    (0.5 + d / (d - before.min(0.0))).min(1.0)
                };
                let total = dp.unclipped(self.f[c], d, closed * self.rate_pred[c]);
                let prev = self.total_prev[c];
                self.f[c] = positive_mean(0.5 * (total + prev), 1.5 * total - 0.5 * prev);
                self.total_prev[c] = total;
            } else {
                self.total_prev[c] = 0.0;
            }
        }
    }

    /// Records the half-step rates and predicts those at t_{n+1} (before
    /// the force pass, which needs the prediction).
    fn predict_rates(&mut self, m: usize) {
        let m = m.min(self.f.len());
        for c in 0..m {
            let r = self.v[c] - self.v[c + 1];
            self.rate_pred[c] = 1.5 * r - 0.5 * self.rate_hist[c];
            self.rate_hist[c] = r;
        }
    }

    /// Runs until `t_end_us` or until `observer` stops it; the observer sees
    /// t = 0 and every step.
    pub fn run<O: Observer>(&mut self, t_end_us: f64, observer: &mut O) -> Result<RunStats> {
        if !(t_end_us.is_finite() && t_end_us >= 0.0) {
            return Err(Error::InvalidEndTime { t_end_us });
        }
        let last = crate::fixed_steps(t_end_us, self.dt_us)?;
        if let Some(reason) = observer.observe(&self.view()).stop_reason() {
            return Ok(self.stats(reason));
        }
        if self.table.lossy() {
            self.run_loop::<true, O>(last, observer)
        } else {
            self.run_loop::<false, O>(last, observer)
        }
    }

    fn run_loop<const LOSSY: bool, O: Observer>(&mut self, last: u64, observer: &mut O) -> Result<RunStats> {
        let n = self.u.len() - 2;
        let dt = self.dt_us;
        let h = 0.5 * dt;
        // Active window: grains after `front` are exactly at rest and
        // untouched (without a precompression; with one the run is full
        // width), so the step skips them. Grain
        // front + 1 can start moving this step and front + 2 feel it only at
        // the next, so m = front + 2 grains and contacts 0…m are exact.
        let mut front = if self.full_width { n } else { self.front() };
        while self.step < last {
            let m = (front + 2).min(n);
            {
                let (u, v, a) = (&mut self.u[1..=m], &mut self.v[1..=m], &self.a[1..=m]);
                for i in 0..m {
                    v[i] += h * a[i];
                    u[i] += dt * v[i];
                }
            }
            let walls = self.drive_walls();
            let dashpot = self.dashpot;
            if dashpot.is_some() {
                self.predict_rates(m + 1);
            }
            if LOSSY && !self.plain_switch {
                let switched = self.table.forces_blended_first_marked(
                    m + 1,
                    &self.u,
                    &self.v,
                    &mut self.rate_prev,
                    &mut self.f,
                    &mut self.switched,
                );
                if let Some(dp) = dashpot {
                    self.add_dashpots(dp, m + 1);
                }
                if self.sliding_solve && (switched || self.n_held > 0) {
                    self.mark_candidates(m + 1);
                    self.hold_sliding();
                }
            } else {
                self.table.forces_first::<LOSSY>(m + 1, &self.u, &self.v, &mut self.f);
                if let Some(dp) = dashpot {
                    self.add_dashpots(dp, m + 1);
                }
            }
            {
                let (v, a, im) = (&mut self.v[1..=m], &mut self.a[1..=m], &self.inv_mass[1..=m]);
                let (fl, fr) = (&self.f[0..m], &self.f[1..=m]);
                let g = self.g;
                // Two loops, so a chain without a body force, drag or drive
                // runs exactly the operations it always did.
                if g == 0.0 && self.drag_im.is_empty() && self.drive_acc.is_empty() {
                    for i in 0..m {
                        a[i] = (fl[i] - fr[i]) * im[i];
                        v[i] += h * a[i];
                    }
                } else {
                    // Drag at the velocity predicted for t_{n+1},
                    // v_{n+1/2} + (dt/2) a_n (second order).
                    let zeros = [0.0];
                    let drag = |i: usize| self.drag_im.get(i + 1).unwrap_or(&zeros[0]);
                    let ext = |i: usize| self.drive_acc.get(i + 1).unwrap_or(&zeros[0]);
                    for i in 0..m {
                        let vp = v[i] + h * a[i];
                        a[i] = (fl[i] - fr[i]) * im[i] + g - drag(i) * vp + ext(i);
                        v[i] += h * a[i];
                    }
                }
            }
            if let Some([l, r]) = walls {
                // The walls' velocities at t_{n+1} (observers, the guard).
                self.v[0] = l.v_mm_per_us;
                self.v[n + 1] = r.v_mm_per_us;
                self.drive_observe();
            }
            while front < n && (self.v[front + 1] != 0.0 || self.u[front + 1] != 0.0) {
                front += 1;
            }
            self.step += 1;
            if self.step.is_multiple_of(CHECK_EVERY) {
                self.check()?;
            }
            if let Some(reason) = observer.observe(&self.view()).stop_reason() {
                self.check()?;
                return Ok(self.stats(reason));
            }
        }
        self.check()?;
        Ok(self.stats(StopReason::TimeReached))
    }

    /// Moves the walls to t_{n+1} = (step + 1) dt before the force pass:
    /// positions at t_{n+1}, velocities the half-step ones
    /// (u(t_{n+1}) − u(t_n))/dt that the contact rates use; the walls'
    /// discrete accelerations and the forced grains' mean external force
    /// over the kick interval [t_{n+1} − dt/2, t_{n+1} + dt/2] (exact
    /// impulses: a force that switches on inside a step gives the step
    /// exactly its share). Returns the walls' states at t_{n+1}.
    fn drive_walls(&mut self) -> Option<[hertzchain_core::WallState; 2]> {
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
    fn drive_observe(&mut self) {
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

    /// Lists the contacts among the first `m` that [`Self::hold_sliding`]
    /// must look at: the held ones and the loaded lossy ones whose rate
    /// dδ/dt changed sign over the last step or is about to inside the
    /// coming one (a switch, or the chatter that starts a sliding mode;
    /// marked by the force pass).
    fn mark_candidates(&mut self, m: usize) {
        let m = m.min(self.table.k().len());
        self.candidates.clear();
        for c in 0..m {
            if self.held[c] || self.switched[c] {
                self.candidates.push(c);
            }
        }
    }

    /// The sliding mode of the loss law, solved inside the step.
    ///
    /// A contact at dδ/dt ≈ 0 whose neighbours push it so that it would
    /// reload under (1 − ω)F and unload under F is held: its force is the
    /// one between (1 − ω)F and F that brings its rate at the next half step
    /// to zero, v_{n+3/2} = v_{n+1/2} + dt a_{n+1} (the discrete form of the
    /// Filippov condition dδ/dt = 0; one tridiagonal solve per run of held
    /// contacts). Which of the contacts examined are held is the solution
    /// of a box linear complementarity problem: a held contact's force lies
    /// in [(1 − ω)F, F]; one released at the lower bound must not close at
    /// the next half step, one at the upper bound must not open. The matrix
    /// (im_c + im_{c+1} on the diagonal, −im on the off-diagonals) is
    /// positive definite, so the solution is unique; it is found by
    /// flipping the first inconsistent contact at a time (Murty's
    /// least-index rule, finite for such matrices). Releasing contacts one
    /// by one without letting them back would chatter where several
    /// neighbours slide near the lower edge of the interval.
    fn hold_sliding(&mut self) {
        let t = self.table;
        let n = self.u.len() - 2;
        let dt = self.dt_us;
        let im = &self.inv_mass;
        let (u, v) = (&self.u, &self.v);
        let f = &mut self.f;
        let rate = |c: usize| v[c] - v[c + 1];
        let hertz = |c: usize| t.loading_force(c, u[c] - u[c + 1] - t.gap_mm()[c]);
        // |dδ/dt| at most half the lanes' sliding test allows
        // (`VerletLanes::detect_sliding`), so that whatever this solve does
        // to a contact, a lane running the same chain has flagged it.
        let near_rest = |c: usize, fc: f64| {
            let keep = t.keep()[c];
            if fc > 0.0 && keep > 0.0 && keep < 1.0 && t.k()[c] > 0.0 {
                dt * (im[c] + im[c + 1]) * (1.0 - keep) / keep * fc
            } else {
                -1.0
            }
        };
        // The relative acceleration of contact c without its own force: its
        // neighbours' forces and, at a wall, the body force.
        let g = self.g;
        // The drag's share at the velocities predicted for t_{n+1} (as in
        // the kick), zero without drag.
        let (a_old, drag_im) = (&self.a, &self.drag_im);
        let drag = |c: usize| {
            if drag_im.is_empty() {
                return 0.0;
            }
            let d = |p: usize| drag_im[p] * (v[p] + 0.5 * dt * a_old[p]);
            d(c + 1) - d(c)
        };
        let drive_acc = &self.drive_acc;
        let driven = |c: usize| {
            if drive_acc.is_empty() {
                0.0
            } else {
                drive_acc[c] - drive_acc[c + 1]
            }
        };
        let extra = |c: usize| crate::held::body_relative_accel(c, n, g) + drag(c) + driven(c);
        let neighbours = |f: &[f64], c: usize| {
            let left = if c > 0 { im[c] * f[c - 1] } else { 0.0 };
            let right = if c < n { im[c + 1] * f[c + 1] } else { 0.0 };
            left + right + extra(c)
        };
        // A held contact's relative acceleration from its own and its
        // neighbours' forces: the one that brings its rate to 0 at the next
        // half step, less the body force's and the drag's share.
        let held_target = |c: usize| -(v[c] - v[c + 1]) / dt - extra(c);
        // Entry: the held force, and the one that holds it at rest, both
        // lie inside the branch interval.
        for &c in &self.candidates {
            if self.held[c] {
                continue;
            }
            let fl = hertz(c);
            let lo = t.keep()[c] * fl;
            let rest = neighbours(f, c);
            let fh = (rest + rate(c) / dt) / (im[c] + im[c + 1]);
            let f_rest = rest / (im[c] + im[c + 1]);
            if (lo..=fl).contains(&f_rest) {
                if (lo..=fl).contains(&fh) {
                    self.held[c] = true;
                    self.hold_entries += 1;
                } else if fh > fl && rate(c) > 0.0 && f[c] < fl && rate(c).abs() <= near_rest(c, f[c]) {
                    // About to slide, still closing: even the loading force
                    // leaves dδ/dt > 0 at the next half step, so the rate's
                    // extrapolated crossing does not happen in this step and
                    // the contact loads (φ = 1; the box LCP's upper bound).
                    // A blended partial unload here would push the rate up
                    // again, and the contact would chatter below the sliding
                    // mode instead of entering it once its rate reaches 0.
                    f[c] = fl;
                }
            }
        }
        // Ordinary switches (the common case) hold nothing: done.
        if !self.candidates.iter().any(|&c| self.held[c]) {
            self.n_held = 0;
            return;
        }
        let bound = &mut self.bound;
        let mut solved = false;
        for _round in 0..4 * self.candidates.len() + 8 {
            solve_held(f, n, &self.held, im, held_target, &mut self.thomas);
            let mut flip = None;
            for &c in &self.candidates {
                let fl = hertz(c);
                let lo = t.keep()[c] * fl;
                let inconsistent = if self.held[c] {
                    !(lo..=fl).contains(&f[c])
                } else if bound[c] != Bound::None {
                    // The rate at the next half step with the force at its bound.
                    let w = rate(c) + dt * (neighbours(f, c) - (im[c] + im[c + 1]) * f[c]);
                    let tol = 1e-9 * dt * (im[c] + im[c + 1]) * fl;
                    (bound[c] == Bound::Lower && w > tol) || (bound[c] == Bound::Upper && w < -tol)
                } else {
                    false
                };
                if inconsistent {
                    flip = Some((c, lo, fl));
                    break;
                }
            }
            match flip {
                None => {
                    solved = true;
                    break;
                }
                Some((c, lo, fl)) if self.held[c] => {
                    bound[c] = if f[c] < lo { Bound::Lower } else { Bound::Upper };
                    f[c] = f[c].clamp(lo, fl);
                    self.held[c] = false;
                }
                Some((c, _, _)) => {
                    bound[c] = Bound::None;
                    self.held[c] = true;
                    self.hold_entries += 1;
                }
            }
        }
        if !solved {
            // Murty's rule terminates in exact arithmetic; rounding can make
            // it cycle. Solve once more for the contacts held now and keep
            // their forces inside the branch interval; the outcome counts it.
            solve_held(f, n, &self.held, im, held_target, &mut self.thomas);
            for &c in &self.candidates {
                if self.held[c] {
                    let fl = hertz(c);
                    f[c] = f[c].clamp(t.keep()[c] * fl, fl);
                }
            }
            self.hold_unsolved += 1;
        }
        for &c in &self.candidates {
            bound[c] = Bound::None;
        }
        self.n_held = self.candidates.iter().filter(|&&c| self.held[c]).count();
    }

    /// Steps at which the held-contact solve of the sliding mode did not
    /// converge within its iteration cap (the forces were then clamped into
    /// the branch interval); 0 in a normal run.
    pub fn hold_unsolved(&self) -> u64 {
        self.hold_unsolved
    }

    /// The last grain (1-based) that moves or is displaced; 0 if none.
    fn front(&self) -> usize {
        let n = self.u.len() - 2;
        (1..=n)
            .rev()
            .find(|&i| self.v[i] != 0.0 || self.u[i] != 0.0 || self.a[i] != 0.0)
            .unwrap_or(0)
    }

    /// Stops the run if the state is non-finite or the chain holds more
    /// energy than it was given: kinetic energy plus what each contact
    /// would return if it unloaded now, (1 − ω) V, never grows under the
    /// loss law, so beyond the integrator's error (`ENERGY_SLACK`) a gain
    /// is an instability.
    fn check(&self) -> Result<()> {
        let t = self.table;
        let pe: f64 = (0..t.k().len())
            .map(|c| t.keep()[c] * t.law().potential(t.k()[c], t.overlap_mm(c, &self.u)))
            .sum();
        let mut ke = 0.0;
        let mut worst = (0usize, 0.0f64);
        for (i, (m, v)) in self.mass_mg.iter().zip(&self.v[1..]).enumerate() {
            let e = 0.5 * m * v * v;
            if !(e.is_finite() && self.u[i + 1].is_finite()) {
                return Err(self.unstable(i, "a non-finite velocity or displacement".to_string()));
            }
            ke += e;
            if e > worst.1 {
                worst = (i, e);
            }
        }
        // The body force's potential, −g Σ m_i u_i (0 at the start).
        let pe = pe
            - if self.g != 0.0 {
                self.g * self.mass_mg.iter().zip(&self.u[1..]).map(|(m, u)| m * u).sum::<f64>()
            } else {
                0.0
            };
        let allowed = self.e0_j + self.work_bound;
        if !pe.is_finite() || ke + pe > allowed * (1.0 + ENERGY_SLACK) {
            return Err(self.unstable(
                worst.0,
                format!(
                    "the energy KE + (1 − ω)V (− g Σ m u) = {:.6e} J exceeds what the chain was given, {:.6e} J (initial energy + work by a drive; fastest grain)",
                    ke + pe,
                    allowed
                ),
            ));
        }
        Ok(())
    }

    fn unstable(&self, grain: usize, what: String) -> Error {
        Error::Unstable {
            t_us: self.t_us(),
            step: self.step,
            grain: grain + 1,
            what,
            dt_us: self.dt_us,
            suggest_us: self.scales.default_dt_us().min(0.25 * self.dt_us),
        }
    }

    fn stats(&self, reason: StopReason) -> RunStats {
        RunStats {
            steps: self.step,
            stopped_at_us: self.t_us(),
            dt_us: self.dt_us,
            reason,
        }
    }
}

/// The forces of the held contacts that bring their rates dδ/dt to zero at
/// the next half step (relative acceleration −r / dt), the others fixed.
/// The mean of max(0, F) over an interval on which F runs linearly from
/// `a` to `b`.
#[inline]
fn positive_mean(a: f64, b: f64) -> f64 {
    if a >= 0.0 && b >= 0.0 {
        0.5 * (a + b)
    } else if a <= 0.0 && b <= 0.0 {
        0.0
    } else {
        let (pos, neg) = if a > b { (a, b) } else { (b, a) };
        pos * pos / (2.0 * (pos - neg))
    }
}

fn solve_held(
    f: &mut [f64],
    n: usize,
    held: &[bool],
    im: &[f64],
    target: impl Fn(usize) -> f64,
    thomas: &mut (Vec<f64>, Vec<f64>),
) {
    crate::held::solve_held_runs(f, n, |c| held[c], im, target, &mut thomas.0, &mut thomas.1);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Flow;
    use hertzchain_core::ChainSpec;

    struct Never;
    impl Observer for Never {
        fn observe(&mut self, _: &StepView<'_>) -> Flow {
            Flow::Continue
        }
    }

    /// Records every step's full state bit for bit.
    #[derive(Default)]
    struct Trace(Vec<u64>);
    impl Observer for Trace {
        fn observe(&mut self, s: &StepView<'_>) -> Flow {
            for i in 0..s.grains() {
                self.0
                    .push(s.displacement_mm(i).to_bits() ^ s.velocity_mm_per_us(i).to_bits().rotate_left(1));
                self.0.push(s.acceleration(i).to_bits());
            }
            Flow::Continue
        }
    }

    #[test]
    fn active_window_is_bit_identical_to_full_width() {
        use hertzchain_core::Initial;
        let mut gapped = ChainSpec::doney_sen_tapered(12, 0.05, 0.05);
        gapped.gaps_mm = Some((0..13).map(|c| if c % 3 == 1 { 1e-4 } else { 0.0 }).collect());
        let mut middle = ChainSpec::doney_sen_monodisperse(15, 0.0);
        middle.initial = Initial::Velocities {
            velocities_mm_per_us: (0..15).map(|i| if i == 7 { 0.01 } else { 0.0 }).collect(),
        };
        for spec in [
            ChainSpec::doney_sen_tapered(20, 0.1, 0.05),
            ChainSpec::doney_sen_tapered(30, 0.0, 0.0),
            gapped,
            middle,
        ] {
            let chain = spec.build().unwrap();
            let model = Model::new(chain.clone()).unwrap();
            let dt = TimeScales::new(&model).unwrap().default_dt_us();
            let (mut a, mut b) = (Trace::default(), Trace::default());
            let sa = Verlet::new(&model, dt).unwrap().run(60.0, &mut a).unwrap();
            let sb = Verlet::new(&model, dt)
                .unwrap()
                .with_full_width()
                .run(60.0, &mut b)
                .unwrap();
            assert_eq!(sa, sb);
            assert!(a.0 == b.0, "active window changed the trajectory of {spec:?}");
        }
    }

    #[test]
    fn blow_up_stops_with_time_and_grain() {
        let chain = ChainSpec::doney_sen_tapered(10, 0.1, 0.0).build().unwrap();
        let model = Model::new(chain.clone()).unwrap();
        let mut s = Verlet::new(&model, 1e-3).unwrap();
        // Bypass the stability check: 20× the estimated limit.
        s.dt_us = 20.0 * s.scales.stability_limit_us;
        let err = s.run(2000.0, &mut Never).unwrap_err();
        match &err {
            Error::Unstable { t_us, grain, .. } => {
                assert!(*t_us > 0.0 && *grain >= 1 && *grain <= 10, "{err}");
            }
            other => panic!("expected an instability, got {other}"),
        }
        let msg = err.to_string();
        assert!(msg.contains("unstable at t =") && msg.contains("try dt ≤"), "{msg}");
    }
}
