//! Fixed-step velocity Verlet on padded structure-of-arrays buffers, with the
//! active window and the held (sliding) contacts solved inside the step.

mod forces;
mod guard;
mod held;

#[cfg(test)]
pub(crate) use forces::positive_mean;
pub(crate) use guard::energy_gain;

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
    /// With a dashpot: the part of each contact's force this step that
    /// makes up for the dashpot's impulse between a close and the last half
    /// step (0 but where a viscous contact closed before t_{n+1/2}), and
    /// whether any contact has one.
    close_extra: Vec<f64>,
    any_close_extra: bool,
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
    /// Whether the SIMD lanes step this chain when lossy (a law with a
    /// product form, unloaded): the held-contact solve then asserts, in
    /// debug builds, that the lanes' sliding test flags what it changes.
    lane_like: bool,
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
pub(super) enum Bound {
    None,
    Lower,
    Upper,
}

/// Steps between the cheap energy checks that catch instability.
const CHECK_EVERY: u64 = 256;
/// Kinetic energy may exceed the initial energy by this fraction before the
/// run is stopped as unstable (physically it never exceeds it).
pub(super) const ENERGY_SLACK: f64 = 0.05;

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
            close_extra: if table.dashpot().is_some() {
                vec![0.0; n + 1]
            } else {
                Vec::new()
            },
            any_close_extra: false,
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
            lane_like: table.law().has_product_form() && !model.preloaded(),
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

    /// The dashpot and its state at t = 0 (rate_hist, rate_pred,
    /// total_prev, delta_prev) for the lane kernel, if the chain has one.
    pub(crate) fn dashpot_start(&self) -> Option<(hertzchain_contact::Dashpot, crate::lanes::DashpotStart<'_>)> {
        let dp = self.dashpot?;
        Some((
            dp,
            [&self.rate_hist, &self.rate_pred, &self.total_prev, &self.delta_prev],
        ))
    }

    /// The drive and its state at t = 0 (the padded accelerations of the
    /// first half kick, the external forces, the power) for the lane
    /// kernel, if the chain has one.
    pub(crate) fn drive_start(&self) -> Option<(&crate::drive::Driver, &[f64], &[f64], f64)> {
        let d = self.driver.as_ref()?;
        Some((d, &self.drive_acc, &self.ext_kn, self.drive_power))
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

    /// Runs until `t_end_us` or until `observer` stops it; the observer sees
    /// t = 0 and every step.
    pub fn run<O: Observer>(&mut self, t_end_us: f64, observer: &mut O) -> Result<RunStats> {
        if !(t_end_us.is_finite() && t_end_us >= 0.0) {
            return Err(Error::InvalidEndTime { t_end_us });
        }
        let last = match crate::fixed_steps(t_end_us, self.dt_us) {
            // (Too many steps to reach t_end, but the observer halts the
            // run at its budget first.)
            Err(Error::TooManySteps { .. }) if let Some(b) = crate::within_bound(observer.step_budget()) => b,
            steps => steps?,
        };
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
            if self.any_close_extra {
                self.split_close_extra(m);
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

    fn stats(&self, reason: StopReason) -> RunStats {
        RunStats {
            steps: self.step,
            stopped_at_us: self.t_us(),
            dt_us: self.dt_us,
            reason,
        }
    }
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
