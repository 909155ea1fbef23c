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
mod prefilter;
mod search;
mod settings;
mod stepping;
mod tableau;
mod trial;

use hertzchain_contact::{ContactTable, Model};

use crate::{Error, Observer, Result, RunStats, StopReason, TimeScales};

use self::control::StepControl;
use self::output::SUBSTEPS;
pub use self::settings::{Rk45Counts, Rk45Settings};
use self::stepping::Stepping;
use self::tableau::dense_at;
use self::window::Window;

// The branch of the loss law each contact is on (Doney & Sen, Eq. 5):
// Loading (dδ/dt ≥ 0, F = k δ^{3/2}, also open contacts), Unloading
// (F = (1 − ω) k δ^{3/2}) or Sliding (held at dδ/dt = 0 by its neighbours,
// the force between (1 − ω)F and F that keeps it there: the Filippov
// sliding mode). `Open` is never stored: the overlap says that.
use crate::view::ContactMode as Branch;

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
    /// The observer's sample times ([`Observer::sample_times`]) and the
    /// index of the next one not yet shown.
    sample_times: (Vec<f64>, usize),
    /// Width of the smooth loss switch in relative velocity, mm/µs
    /// ([`Rk45::with_regularized_loss`]); `None`: the exact switch.
    regularized: Option<f64>,
    /// Step with the baseline target's code even where the CPU has AVX2
    /// ([`Self::baseline_target`]).
    baseline: bool,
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
        settings.validate()?;
        let scales = TimeScales::new(model)?;
        let n = chain.len();
        let mut inv_mass_p = vec![0.0; n + 2];
        inv_mass_p[1..=n].copy_from_slice(chain.inv_mass());
        // Scales of the error norm: the dynamic part of the motion — the
        // fastest initial speed (or the speed a drive's energy scale would
        // give the chain's mass) and the largest binary overlap at it, or a
        // wall's largest displacement. A precompression's static overlaps,
        // and the speed its stored energy would give the chain's mass, only
        // where nothing else sets a scale (a loaded chain left at rest): a
        // norm sized by them lets a small motion about the load (a linear
        // study) converge only slowly in rtol.
        let mass: f64 = chain.mass_mg().iter().sum();
        let v_drive = (2.0 * model.drive_energy_scale_j() / mass).sqrt();
        let v_dyn = chain.velocity0().iter().fold(v_drive, |a, v| a.max(v.abs()));
        let v0 = if v_dyn > 0.0 {
            v_dyn
        } else {
            (2.0 * model.initial_potential_j() / mass).sqrt()
        };
        let wall_mm = chain.drive().map_or(0.0, |d| {
            [&d.left, &d.right]
                .iter()
                .filter_map(|m| m.as_ref())
                .map(|m| m.max_displacement_mm())
                .fold(0.0, f64::max)
        });
        let d_dyn = (0..table.len())
            .filter_map(|c| table.binary(c, v0))
            .map(|b| b.delta_max_mm())
            .fold(wall_mm, f64::max);
        let d_scale = if d_dyn > 0.0 {
            d_dyn
        } else {
            model.static_overlap_mm().iter().copied().fold(0.0, f64::max)
        }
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
            baseline: false,
            thetas: Vec::with_capacity(SUBSTEPS + 8),
            next_sample: 1,
            sample_times: (Vec::new(), 0),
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

    /// Steps with the baseline target's code on every CPU (the same results
    /// bit for bit as the AVX2 step, [`Self::run`]): for tests.
    #[doc(hidden)]
    pub fn baseline_target(mut self) -> Self {
        self.baseline = true;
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
        if crate::within_bound(observer.step_budget()).is_none() {
            self.scales.check_finishable(t_end_us)?;
        }
        self.start_sides();
        self.rhs(false, 0);
        self.fill_view();
        let times = observer.sample_times();
        // (Times at or before the start are the initial state's.)
        let shown = times.partition_point(|&t| t <= self.t);
        self.sample_times = (times.to_vec(), shown);
        let mut first = self.view();
        first.sample = self.settings.sample_us.is_some() || shown > 0;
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
            let (_, flow) = self.step_on_this_cpu(&mut lp, observer)?;
            if let Some(reason) = flow.stop_reason() {
                return Ok(self.stats(reason));
            }
        }
        Ok(self.stats(StopReason::TimeReached))
    }

    /// A contact that starts open across a gap, or touching (|δ| within
    /// d_tiny) and separating, starts on the open side, and one touching
    /// and closing on the closed side, as if an event had just put it
    /// there: an open one counts as closed only once its overlap passes
    /// d_tiny, where the search locates its close. (Left at 0, a viscous
    /// dashpot would switch on at δ = 0⁺ inside a step, before the close is
    /// located, and a neighbour held in the sliding mode would meet the
    /// jump without its cause, over and over: `cargo xtask diff` seed 777
    /// case 6404, touching at t = 0, and seed 4242 case 5194, a gap.)
    fn start_sides(&mut self) {
        for c in 0..=self.n {
            if self.side[c] != 0.0 || !self.active[c] {
                continue;
            }
            let d = self.overlap_of(&self.y, c);
            if d < -self.d_tiny {
                self.side[c] = -1.0;
                continue;
            }
            if d.abs() > self.d_tiny {
                continue;
            }
            let r = self.rate_of(&self.y, c);
            self.side[c] = if r > 0.0 {
                1.0
            } else if r < 0.0 {
                -1.0
            } else {
                0.0
            };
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
