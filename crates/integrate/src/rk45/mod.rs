//! The adaptive Dormand–Prince 5(4) reference integrator with event
//! location and the Filippov sliding mode, one concern a file:
//!
//! - `tableau`: the method's coefficients as a cited value, the stage sum
//!   and the dense-output formula;
//! - `control`: the step-size controller (dopri5's PI control, named
//!   parameters);
//! - `window`: the active window (grains ahead of the pulse are skipped);
//! - `forces`: overlaps, contact forces and the right-hand side;
//! - `trial`: one trial step and its error estimate;
//! - `dense`: the continuous extension of an accepted step;
//! - `events`: where in a step a contact opens, closes or switches branch;
//! - `branches`: the loss branches, the sliding mode, settling;
//! - `clock`: the drive's walls and accelerations at a state's time;
//! - `output`: the states observers see (step ends and substeps);
//! - `guard`: the energy guard;
//!
//! and this file: the settings, the counts, the solver's state and its
//! step loop ([`Rk45::run`] over `step`).

#[macro_use]
mod window;

mod branches;
mod clock;
mod control;
mod dense;
mod events;
mod forces;
mod guard;
mod output;
mod tableau;
mod trial;

use hertzchain_contact::{ContactTable, Model};

use crate::{Error, Flow, Observer, Result, RunStats, StopReason, TimeScales};

use self::branches::MAX_RETRIES;
use self::control::StepControl;
use self::events::{Event, EventKind};
use self::output::{SUBSTEPS, SubstepPlan};
use self::tableau::dense_at;
use self::window::Window;

/// Settings of the adaptive Dormand–Prince 5(4) reference integrator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rk45Settings {
    /// Relative tolerance; finite, 1e-14 ≤ rtol ≤ 1e-2. Default
    /// [`Rk45Settings::DEFAULT_RTOL`].
    pub rtol: f64,
    /// Absolute tolerance, relative to the scene's scales (the struck
    /// contact's binary δ_max for displacements, the fastest initial speed
    /// for velocities); finite and > 0. Default: equal to `rtol`.
    pub atol: f64,
    /// Uniform samples for observers, µs: every multiple of this inside a
    /// step is handed to the observer as a dense-output state with
    /// [`StepView::sample`] set (a time series of the reference
    /// trajectory). Finite and > 0; default none.
    pub sample_us: Option<f64>,
}

impl Rk45Settings {
    /// The default tolerance: the cheapest that met 1e-6 on T_N and F_N in
    /// the work–precision diagram (rtol 1e-8) with a decade of margin; over
    /// the paper's 2178-chain grid it keeps T_N within 6.3e-8 of rtol 1e-12.
    pub const DEFAULT_RTOL: f64 = 1e-9;

    /// rtol with atol = rtol.
    pub fn with_rtol(rtol: f64) -> Self {
        Rk45Settings {
            rtol,
            atol: rtol,
            sample_us: None,
        }
    }

    /// rtol and atol.
    pub fn new(rtol: f64, atol: f64) -> Self {
        Rk45Settings {
            rtol,
            atol,
            sample_us: None,
        }
    }
}

impl Default for Rk45Settings {
    /// rtol = atol = [`Rk45Settings::DEFAULT_RTOL`], no samples.
    fn default() -> Self {
        Self::with_rtol(Self::DEFAULT_RTOL)
    }
}

// The branch of the loss law each contact is on (Doney & Sen, Eq. 5):
// Loading (dδ/dt ≥ 0, F = k δ^{3/2}, also open contacts), Unloading
// (F = (1 − ω) k δ^{3/2}) or Sliding (held at dδ/dt = 0 by its neighbours,
// the force between (1 − ω)F and F that keeps it there: the Filippov
// sliding mode). `Open` is never stored: the overlap says that.
use crate::view::ContactMode as Branch;

/// Counts of what the reference integrator did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Rk45Counts {
    /// Accepted steps (event-truncated steps included).
    pub accepted: u64,
    /// Rejected steps.
    pub rejected: u64,
    /// Right-hand-side evaluations.
    pub rhs_evaluations: u64,
    /// Contacts opening or closing (δ = 0).
    pub open_close_events: u64,
    /// Loading → unloading switches (maximum compression).
    pub unload_events: u64,
    /// Unloading → loading switches (reloading).
    pub reload_events: u64,
    /// Entries into the sliding mode.
    pub slide_events: u64,
    /// Exits from the sliding mode.
    pub slide_exit_events: u64,
    /// Branch changes made at a step's end because a contact's branch had
    /// become inconsistent there without a located crossing (two contacts
    /// switching at the same instant, or a sliding force pushed out of
    /// [(1 − ω)F, F] by a neighbour's switch).
    pub settled: u64,
    /// Steps redone at a quarter of their length because a branch was
    /// inconsistent at their end without a located crossing: a switch and
    /// its reversal both inside one step (a contact that unloads for a few
    /// ns and then slides), which the event probes did not resolve.
    pub retried: u64,
}

impl Rk45Counts {
    /// All located events.
    pub fn events(&self) -> u64 {
        self.open_close_events + self.unload_events + self.reload_events + self.slide_events + self.slide_exit_events
    }
}

/// Which of the solver's state vectors a force or event evaluation reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum At {
    /// The state at the step's start, y(t).
    State,
    /// The stage being formed inside a trial step.
    Stage,
    /// The trial step's end, its fifth-order solution.
    TrialEnd,
    /// The dense output at the θ last evaluated.
    Dense,
}

/// What one accepted step ended on ([`Rk45::step`]).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Step {
    /// The step's full length, a drive's breakpoint or t_end: no event.
    Accepted,
    /// An event, where the step was truncated; the contact's branch has
    /// been switched.
    Event(Event),
}

/// The step loop's state over one [`Rk45::run`].
struct Stepping {
    /// Where the run ends, µs.
    t_end_us: f64,
    /// Steps below this are too small: 1e-14 of the largest step, µs.
    h_min: f64,
    /// What the observer reads inside a step, when not everything.
    plan: Option<SubstepPlan>,
    /// Accepted steps in a row shorter than `h_min`.
    tiny: u32,
    /// Events in a row at θ < 1e-6 (a step collapsing onto events).
    crowded: u32,
    /// Retries of the current step for a branch missed inside it.
    retries: u32,
}

/// Adaptive Dormand–Prince 5(4) with event location: the reference
/// integrator.
///
/// FSAL, PI step-size control on `rtol`/`atol` (Hairer's dopri5 constants),
/// and the method's fourth-order continuous extension. The force law is
/// non-smooth where a contact opens or closes (δ = 0) and where it switches
/// between loading and unloading (dδ/dt = 0); each such point is located on
/// the dense output by bisection, the step is redone to end exactly there,
/// the branch is switched and the integration restarts, so no step straddles
/// a non-smooth point. A contact that cannot unload under the reduced force
/// (its relative acceleration with (1 − ω)F would be ≥ 0) slides: its force
/// is solved from dδ/dt = 0 (a tridiagonal system over runs of sliding
/// contacts) until that force leaves [(1 − ω)F, F].
///
/// # References
///
/// J. R. Dormand and P. J. Prince, J. Comput. Appl. Math. 6, 19 (1980);
/// E. Hairer, S. P. Nørsett and G. Wanner, *Solving Ordinary Differential
/// Equations I*, §II.4–II.6; A. F. Filippov, *Differential Equations with
/// Discontinuous Righthand Sides* (1988).
#[derive(Debug)]
pub struct Rk45<'c> {
    table: &'c ContactTable,
    settings: Rk45Settings,
    n: usize,
    inv_mass_p: Vec<f64>,
    /// Uniform body acceleration (gravity), mm/µs²; 0 without one.
    g: f64,
    /// Drag coefficient η, kN·µs/mm; 0 without one.
    drag: f64,
    branch: Vec<Branch>,
    /// The active window ([`Window`]).
    window: Window,
    active: Vec<bool>,
    /// Contacts whose loss branch matters (k > 0 and ω > 0).
    lossy: Vec<bool>,
    /// Whether any contact is lossy (without one no contact ever slides).
    any_lossy: bool,
    /// How many contacts are on the sliding branch ([`Self::set_branch`]).
    n_sliding: usize,
    /// Sign the overlap has after the last open/close event of each contact
    /// (+1 closed, −1 open): a step that starts on the event does not find
    /// it again in the rounding of δ ≈ 0.
    side: Vec<f64>,
    scale: Vec<f64>,
    /// Overlaps below this are treated as no contact for event purposes, mm.
    d_tiny: f64,
    t: f64,
    /// The step-size controller.
    control: StepControl,
    y: Vec<f64>,
    k: [Vec<f64>; 7],
    y_new: Vec<f64>,
    y_stage: Vec<f64>,
    err: Vec<f64>,
    rcont: [Vec<f64>; 5],
    y_dense: Vec<f64>,
    // Padded views for observers and force scratch.
    u_p: Vec<f64>,
    v_p: Vec<f64>,
    a_p: Vec<f64>,
    f: Vec<f64>,
    f_scratch: Vec<f64>,
    /// The last trial's forces at its end state (its seventh stage).
    f_end: Vec<f64>,
    /// The event functions at a probe's start, per contact (locate's buffer).
    events_scratch: Vec<[f64; 3]>,
    /// The event functions at a probe's end (the event search's buffer).
    events_now: Vec<[f64; 3]>,
    /// The overlaps at a probe's start and end (the elastic event search's
    /// buffers).
    overlap_scratch: [Vec<f64>; 2],
    /// The held-run solve's scratch (the Thomas algorithm's c′ and d′).
    tri: (Vec<f64>, Vec<f64>),
    counts: Rk45Counts,
    e0_j: f64,
    mass_mg: Vec<f64>,
    scales: TimeScales,
    /// Scratch: the dense-output points handed to observers in a step
    /// (θ, whether a uniform sample).
    thetas: Vec<(f64, bool)>,
    /// Index of the next uniform sample (time `next_sample × sample_us`).
    next_sample: u64,
    /// Width of the smooth loss switch in relative velocity, mm/µs
    /// ([`Rk45::with_regularized_loss`]); `None`: the exact switch.
    regularized: Option<f64>,
    /// Moving walls and external forces, if any.
    driver: Option<crate::drive::Driver>,
    /// The walls at the time the state being evaluated belongs to
    /// ([`Self::clock`]); at rest at 0 without a drive.
    walls: [hertzchain_core::WallState; 2],
    /// With a drive: the prescribed acceleration of each padded body at
    /// that time (a forced grain's external force / m, a moving wall's
    /// acceleration); empty without one.
    drive_acc: Vec<f64>,
    /// With a drive: the external forces on the grains then, kN (padded).
    ext_kn: Vec<f64>,
    /// The step of the last trial and of the dense output, µs.
    h_trial: f64,
    h_dense: f64,
    /// Where the drive is not smooth: steps end there (sorted, µs), and
    /// the next one ahead.
    breaks: Vec<f64>,
    next_break: usize,
    /// The drive's power at the last state shown to observers, J/µs, and
    /// the positive work it did so far (the energy guard's allowance), J.
    drive_power: f64,
    work_bound: f64,
}

impl<'c> Rk45<'c> {
    /// Prepares a run; validates the tolerances.
    pub fn new(model: &'c Model, settings: Rk45Settings) -> Result<Self> {
        let (chain, table) = (model.chain(), model.table());
        if !(settings.rtol.is_finite() && (1e-14..=1e-2).contains(&settings.rtol)) {
            return Err(Error::InvalidTolerance {
                name: "rtol",
                value: settings.rtol,
                allowed: "1e-14 ≤ rtol ≤ 1e-2",
            });
        }
        if !(settings.atol.is_finite() && settings.atol > 0.0) {
            return Err(Error::InvalidTolerance {
                name: "atol",
                value: settings.atol,
                allowed: "atol > 0 (relative to the scene's displacement and velocity scales)",
            });
        }
        if let Some(dt) = settings.sample_us
            && !(dt.is_finite() && dt > 0.0)
        {
            return Err(Error::InvalidTolerance {
                name: "sample interval (µs)",
                value: dt,
                allowed: "a finite interval > 0 µs",
            });
        }
        let scales = TimeScales::new(model)?;
        let n = chain.len();
        let mut inv_mass_p = vec![0.0; n + 2];
        inv_mass_p[1..=n].copy_from_slice(chain.inv_mass());
        // Scales of the error norm: the fastest initial speed and the
        // largest binary overlap at it; a precompression adds its static
        // overlaps and the speed its stored energy would give the chain's
        // mass (the only scales of a loaded chain left at rest).
        let stored = model.initial_potential_j();
        let v_load = (2.0 * stored / chain.mass_mg().iter().sum::<f64>()).sqrt();
        // A drive's: the speed its energy scale would give the chain.
        let v_drive = (2.0 * model.drive_energy_scale_j() / chain.mass_mg().iter().sum::<f64>()).sqrt();
        let v0 = chain
            .velocity0()
            .iter()
            .fold(v_load.max(v_drive), |a, v| a.max(v.abs()));
        let d_scale = (0..table.len())
            .filter_map(|c| table.binary(c, v0))
            .map(|b| b.delta_max_mm())
            .fold(0.0f64, f64::max)
            .max(model.static_overlap_mm().iter().copied().fold(0.0, f64::max))
            .max(f64::MIN_POSITIVE);
        let mut scale = vec![v0; 2 * n];
        scale[..n].fill(d_scale);
        let mut y = vec![0.0; 2 * n];
        y[n..].copy_from_slice(chain.velocity0());
        let zeros = || vec![0.0; 2 * n];
        let h_max = if scales.contact_time_min_us.is_finite() {
            scales.contact_time_min_us
        } else {
            1e3
        };
        let mut s = Rk45 {
            table,
            settings,
            n,
            inv_mass_p,
            g: chain.body_acceleration(),
            drag: chain.dissipation().map_or(0.0, |d| d.drag),
            branch: vec![Branch::Loading; n + 1],
            window: Window::whole(n),
            active: table.k().iter().map(|&k| k > 0.0).collect(),
            side: vec![0.0; n + 1],
            lossy: table
                .keep()
                .iter()
                .zip(table.k())
                .map(|(&keep, &k)| k > 0.0 && keep < 1.0)
                .collect(),
            any_lossy: table
                .keep()
                .iter()
                .zip(table.k())
                .any(|(&keep, &k)| k > 0.0 && keep < 1.0),
            n_sliding: 0,
            scale,
            d_tiny: 1e-10 * d_scale,
            t: 0.0,
            control: StepControl::new(h_max),
            y,
            k: std::array::from_fn(|_| zeros()),
            y_new: zeros(),
            y_stage: zeros(),
            err: zeros(),
            rcont: std::array::from_fn(|_| zeros()),
            y_dense: zeros(),
            u_p: vec![0.0; n + 2],
            v_p: vec![0.0; n + 2],
            a_p: vec![0.0; n + 2],
            f: vec![0.0; n + 1],
            f_scratch: vec![0.0; n + 1],
            f_end: vec![0.0; n + 1],
            events_scratch: vec![[f64::NAN; 3]; n + 1],
            overlap_scratch: [vec![0.0; n + 1], vec![0.0; n + 1]],
            events_now: vec![[f64::NAN; 3]; n + 1],
            tri: (vec![0.0; n + 1], vec![0.0; n + 1]),
            counts: Rk45Counts::default(),
            e0_j: model.initial_guarded_energy_j(),
            mass_mg: chain.mass_mg().to_vec(),
            scales,
            regularized: None,
            thetas: Vec::with_capacity(SUBSTEPS + 8),
            next_sample: 1,
            driver: crate::drive::Driver::new(model),
            walls: Default::default(),
            drive_acc: Vec::new(),
            ext_kn: Vec::new(),
            h_trial: 0.0,
            h_dense: 0.0,
            breaks: Vec::new(),
            next_break: 0,
            drive_power: 0.0,
            work_bound: 0.0,
        };
        if let Some(d) = &s.driver {
            s.drive_acc = vec![0.0; n + 2];
            s.ext_kn = vec![0.0; n + 2];
            s.breaks = d.breakpoints();
            s.clock(0.0, false);
        }
        // Initial branches: the branch of a contact follows the sign of
        // dδ/dt only while it is closed; an open contact (δ ≤ 0, every
        // contact of a chain that starts touching) is on loading, the branch
        // it takes when it closes.
        for c in 0..=n {
            if s.overlap_of(&s.y, c) > 0.0 && s.rate_of(&s.y, c) < 0.0 {
                s.branch[c] = Branch::Unloading;
            }
        }
        let windowed = s.driver.is_none() && s.g == 0.0 && s.drag == 0.0 && table.dashpot().is_none();
        if windowed {
            // The window: past the last grain that moves or feels a force
            // at the start (+0 exactly: a -0 counts as moving). Every other
            // buffer starts at +0.
            let mut f = vec![0.0; n + 1];
            s.forces(At::State, &mut f);
            let y = &s.y;
            let moving = |i: usize| y[i].to_bits() != 0 || y[n + i].to_bits() != 0 || f[i].to_bits() != 0;
            let live = (0..n).rev().find(|&i| moving(i)).map_or(0, |i| i + 1);
            let live = if f[live..].iter().all(|x| x.to_bits() == 0) {
                live
            } else {
                n
            };
            s.window.live = live;
        }
        Ok(s)
    }

    /// Steps the whole chain every step instead of its active window (the
    /// same results bit for bit, slower ahead of a pulse): for tests.
    #[doc(hidden)]
    pub fn full_width(mut self) -> Self {
        self.window.live = self.n;
        self
    }

    /// The grains the active window holds now (from grain 1): the others
    /// are at rest, untouched, and not stepped.
    pub fn window_grains(&self) -> usize {
        self.window.live
    }

    /// Replaces the loss law's switch by a smooth one of width `width` × the
    /// fastest initial speed in the relative velocity r = dδ/dt:
    /// F = k δ^{3/2} (1 − ω s(r)), s(r) = (1 − tanh(r / width)) / 2.
    ///
    /// An independent oracle for the sliding mode: the regularised
    /// equations are smooth away from δ = 0, so no branch is ever chosen or
    /// settled, and as the width → 0 their solution tends to the Filippov
    /// (equivalent-force) solution that [`Rk45`] integrates with events.
    /// Stiff for small widths (steps shrink like the width); for
    /// verification only.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidTolerance`] unless 0 < `width` ≤ 1.
    pub fn with_regularized_loss(mut self, width: f64) -> Result<Self> {
        if !(width.is_finite() && width > 0.0 && width <= 1.0) {
            return Err(Error::InvalidTolerance {
                name: "regularization width",
                value: width,
                allowed: "0 < width ≤ 1 (relative to the fastest initial speed)",
            });
        }
        self.regularized = Some(width * self.scale[self.n]);
        self.window.live = self.n;
        self.lossy.fill(false);
        self.any_lossy = false;
        self.branch.fill(Branch::Loading);
        self.n_sliding = 0;
        Ok(self)
    }

    /// What the integrator did so far.
    pub fn counts(&self) -> Rk45Counts {
        self.counts
    }

    /// The scene's time scales.
    pub fn scales(&self) -> &TimeScales {
        &self.scales
    }

    /// Runs until `t_end_us` or until the observer stops it.
    pub fn run<O: Observer>(&mut self, t_end_us: f64, observer: &mut O) -> Result<RunStats> {
        if !(t_end_us.is_finite() && t_end_us >= 0.0) {
            return Err(Error::InvalidEndTime { t_end_us });
        }
        self.scales.check_finishable(t_end_us)?;
        self.rhs(false, 0);
        self.fill_view();
        let mut first = self.view();
        first.sample = self.settings.sample_us.is_some();
        let plan = self.substep_plan(observer.substep_reads());
        if let Some(reason) = observer.observe(&first).stop_reason() {
            return Ok(self.stats(reason));
        }
        let mut lp = Stepping {
            t_end_us,
            h_min: 1e-14 * self.control.h_max,
            plan,
            tiny: 0,
            crowded: 0,
            retries: 0,
        };
        self.control.forget_rejection();
        while self.t < t_end_us {
            let (_, flow) = self.step(&mut lp, observer)?;
            if let Some(reason) = flow.stop_reason() {
                return Ok(self.stats(reason));
            }
        }
        Ok(self.stats(StopReason::TimeReached))
    }

    /// Takes one accepted step towards `lp.t_end_us` (redoing rejected
    /// trials shorter), shows its substeps and its end to `observer`, and
    /// says whether it ended on an event and what the observer answered.
    /// The step ends on an event (its contact's branch switched, the
    /// integration restarted), on the drive's next breakpoint or at t_end,
    /// whichever comes first.
    ///
    /// # Errors
    ///
    /// [`Error::StepSizeTooSmall`] when steps collapse, [`Error::Rk45Unstable`]
    /// for a non-finite state or an energy gain, [`Error::Unsettled`] when
    /// the branches cannot be made consistent.
    fn step<O: Observer>(&mut self, lp: &mut Stepping, observer: &mut O) -> Result<(Step, Flow)> {
        loop {
            let mut h_full = self.control.h.min(self.control.h_max).min(lp.t_end_us - self.t);
            // A step ends on the drive's next breakpoint, never across it.
            while self.next_break < self.breaks.len() && self.breaks[self.next_break] <= self.t {
                self.next_break += 1;
            }
            let to_break = self.breaks.get(self.next_break).map(|b| b - self.t);
            if let Some(dt) = to_break
                && dt <= h_full
            {
                h_full = dt;
            }
            let mut h = h_full;
            let err = self.trial(h);
            if !err.is_finite() {
                return Err(self.unstable("a non-finite state in a trial step"));
            }
            if err > 1.0 {
                self.counts.rejected += 1;
                let h_next = self.control.reject(h, err);
                if h_next < lp.h_min {
                    return Err(Error::StepSizeTooSmall {
                        t_us: self.t,
                        h_us: h_next,
                    });
                }
                continue;
            }
            // Accepted: look for events inside it.
            self.prepare_dense(h);
            let event = self.locate();
            if let Some(Event { theta: th, .. }) = event {
                // Redo the step to end exactly at the event. The shorter
                // step's error is below the accepted one's, but its state is
                // checked like any other.
                h *= th.max(1e-12);
                let err_event = self.trial(h);
                if !err_event.is_finite() {
                    return Err(self.unstable("a non-finite state in a step truncated at an event"));
                }
                if err_event > 1.0 {
                    self.counts.rejected += 1;
                    self.control.retry(0.5 * h);
                    continue;
                }
                if th < 1e-6 {
                    lp.crowded += 1;
                    if lp.crowded > 10_000 {
                        return Err(Error::StepSizeTooSmall { t_us: self.t, h_us: h });
                    }
                } else {
                    lp.crowded = 0;
                }
            } else {
                lp.crowded = 0;
                // A branch that is wrong at the step's end with no crossing
                // found means the crossing and its reversal both fell
                // between the event probes: redo the step shorter.
                if self.table.lossy()
                    && self.regularized.is_none()
                    && lp.retries < MAX_RETRIES
                    && h > 1e3 * lp.h_min
                    && let Some((c, _)) = self.inconsistent(true)
                    && self.violation(true, c) > 4.0 * self.violation(false, c)
                {
                    lp.retries += 1;
                    self.counts.retried += 1;
                    self.control.retry(0.25 * h);
                    continue;
                }
            }
            lp.retries = 0;
            // The next step's size (the controller's PI proposal).
            let h_new = self.control.accept(h_full, h, err);
            // Observers see the dense output inside the step too, so peaks
            // are located on a fine grid however long the step. (Without an
            // event the step is the one `locate` searched, its dense output
            // already prepared.)
            if event.is_some() {
                self.prepare_dense(h);
            }
            let mut flow = Flow::Continue;
            // The substeps, and the uniform samples asked for, in time order.
            self.thetas.clear();
            self.thetas
                .extend((1..SUBSTEPS).map(|j| (j as f64 / SUBSTEPS as f64, false)));
            if let Some(ds) = self.settings.sample_us {
                while (self.next_sample as f64) * ds <= self.t + h {
                    let th = ((self.next_sample as f64) * ds - self.t) / h;
                    self.thetas.push((th.clamp(0.0, 1.0), true));
                    self.next_sample += 1;
                }
                self.thetas.sort_by(|a, b| a.0.total_cmp(&b.0));
            }
            let mut theta_prev = 0.0;
            // (A sliding contact's force comes from a solve over its run of
            // contacts: the whole state then.)
            let sparse = lp.plan.as_ref().filter(|_| !self.any_sliding());
            for j in 0..self.thetas.len() {
                let (th, sample) = self.thetas[j];
                if let Some(plan) = sparse {
                    self.fill_sparse(th, plan);
                } else {
                    self.dense_state(th);
                    let mut f = std::mem::take(&mut self.f);
                    self.forces(At::Dense, &mut f);
                    self.f = f;
                    self.fill_padded();
                }
                if self.driver.is_some() {
                    let power_before = self.drive_power;
                    self.pad_walls();
                    self.work_bound += (0.5 * (power_before + self.drive_power) * (th - theta_prev) * h).max(0.0);
                    theta_prev = th;
                }
                let mut view = self.view();
                view.t_us = self.t + th * h;
                view.substep = true;
                view.sample = sample;
                flow = flow.most_urgent(observer.observe(&view));
            }
            // Advance.
            std::mem::swap(&mut self.y, &mut self.y_new);
            let on_break = event.is_none() && to_break.is_some_and(|dt| h >= dt);
            self.t = if on_break {
                self.breaks[self.next_break]
            } else {
                self.t + h
            };
            self.counts.accepted += 1;
            // Observers see the step's end as the step reached it: at a
            // breakpoint, the drive's left limit (the restart below shows
            // the right one).
            self.clock(self.t, true);
            // (FSAL; k[6] is rewritten by the next trial before it is read.)
            self.k.swap(0, 6);
            // Forces at the new state on the old branches, for the observer:
            // the last stage's (FSAL: the same state, branches and walls)
            // unless a drive's clock moved the walls to a breakpoint.
            if self.driver.is_none() {
                std::mem::swap(&mut self.f, &mut self.f_end);
            } else {
                let mut f = std::mem::take(&mut self.f);
                self.forces(At::State, &mut f);
                self.f = f;
            }
            let power_before = self.drive_power;
            self.fill_view();
            if self.driver.is_some() {
                self.work_bound += (0.5 * (power_before + self.drive_power) * (1.0 - theta_prev) * h).max(0.0);
            }
            flow = flow.most_urgent(observer.observe(&self.view()));
            // Past a breakpoint the drive's right-hand side jumps: restart.
            let mut switched = on_break;
            if let Some(ev) = event {
                self.switch(ev.contact, ev.kind);
                switched = ev.kind != EventKind::Touch;
            }
            if self.table.lossy() && self.regularized.is_none() && self.settle()? {
                switched = true;
            }
            {
                if switched {
                    // The right-hand side changed: restart (no FSAL) and let
                    // observers see the post-switch accelerations.
                    self.rhs(false, 0);
                    self.fill_view();
                    flow = flow.most_urgent(observer.observe(&self.view()));
                }
            }
            self.control.h = h_new;
            if h < lp.h_min {
                lp.tiny += 1;
                if lp.tiny > 10_000 {
                    return Err(Error::StepSizeTooSmall { t_us: self.t, h_us: h });
                }
            } else {
                lp.tiny = 0;
            }
            self.check()?;
            let step = match event {
                Some(ev) => Step::Event(ev),
                None => Step::Accepted,
            };
            return Ok((step, flow));
        }
    }

    fn stats(&self, reason: StopReason) -> RunStats {
        RunStats {
            steps: self.counts.accepted,
            stopped_at_us: self.t,
            dt_us: self.control.h,
            reason,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hertzchain_core::ChainSpec;

    #[test]
    fn the_energy_guard_counts_stored_energy() {
        // A state with the initial kinetic energy and an extra overlap at
        // rest: the kinetic energy alone does not exceed E0, KE + (1 − ω)V
        // does. The old guard (kinetic energy only) let such states pass.
        let chain = ChainSpec::doney_sen_tapered(5, 0.1, 0.05).build().unwrap();
        let model = Model::new(chain.clone()).unwrap();
        // (The whole chain: the state is set by hand past the window.)
        let mut s = Rk45::new(&model, Rk45Settings::default()).unwrap().full_width();
        assert!(s.check().is_ok());
        let n = s.n;
        // Grain 2 pushed into grain 3 by 0.02 mm (V ≈ 0.2 J > E0 = 0.084 J).
        s.y[1] = 0.02;
        let e = s.check().unwrap_err();
        assert!(matches!(e, Error::Rk45Unstable { .. }), "{e}");
        assert!(e.to_string().contains("exceeds what the chain was given"), "{e}");
        // Kinetic energy unchanged throughout.
        assert_eq!(s.y[n], chain.velocity0()[0]);
    }

    #[test]
    fn open_contacts_start_on_loading() {
        // Grain 1 moves away from grain 2 into the left wall: contact 1
        // opens with dδ/dt < 0 and must wait on loading.
        let mut spec = ChainSpec::doney_sen_tapered(5, 0.1, 0.05);
        spec.initial = hertzchain_core::Initial::Struck {
            velocity_mm_per_us: -0.01,
        };
        let chain = spec.build().unwrap();
        let model = Model::new(chain.clone()).unwrap();
        let s = Rk45::new(&model, Rk45Settings::default()).unwrap();
        assert!(s.branch.iter().all(|&b| b == Branch::Loading), "{:?}", s.branch);
    }
}
