//! Time stepping of hertzchain.
//!
//! Every integrator steps the same [`hertzchain_core::Chain`] with the same
//! force routine ([`hertzchain_contact::ContactTable::forces`]) and hands
//! each accepted state to an [`Observer`] through a [`StepView`]; observers
//! decide when the run is done. The step loop owns its buffers and
//! allocates nothing per step.
//!
//! Positions are stored as displacements u_i from the initial configuration
//! (absolute coordinates lose digits: ~1e-9 in T_N for 5 mm grains).
//!
//! This crate knows nothing about which observables a study wants.
//!
//! ```
//! use hertzchain_contact::Model;
//! use hertzchain_core::ChainSpec;
//! use hertzchain_integrate::{Flow, Method, Observer, Rk45Settings, StepView, run_method};
//!
//! /// Tracks the total energy and the last grain's top speed.
//! struct Watch {
//!     mass_mg: Vec<f64>,
//!     e0: Option<f64>,
//!     drift: f64,
//!     top_speed: f64,
//! }
//! impl Observer for Watch {
//!     fn observe(&mut self, s: &StepView<'_>) -> Flow {
//!         let e = s.kinetic_energy_j(&self.mass_mg) + s.potential_energy_j();
//!         let e0 = *self.e0.get_or_insert(e);
//!         self.drift = self.drift.max((e - e0).abs() / e0);
//!         self.top_speed = self.top_speed.max(s.velocity_mm_per_us(s.grains() - 1).abs());
//!         Flow::Continue
//!     }
//! }
//!
//! // An elastic chain (ω = 0) between walls keeps its energy under both
//! // integrators, and both see the same pulse reach the last grain.
//! let model = Model::new(ChainSpec::doney_sen_tapered(10, 0.1, 0.0).build()?)?;
//! let mut speeds = Vec::new();
//! for method in [Method::Verlet { dt_us: None }, Method::Rk45(Rk45Settings::default())] {
//!     let mut w = Watch { mass_mg: model.chain().mass_mg().to_vec(), e0: None, drift: 0.0, top_speed: 0.0 };
//!     run_method(&model, method, 40.0, &mut w)?;
//!     assert!(w.drift < 1e-6, "energy drift {}", w.drift);
//!     speeds.push(w.top_speed);
//! }
//! assert!(speeds[0] > 0.0 && (speeds[0] - speeds[1]).abs() < 1e-5 * speeds[1]);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod drive;
mod error;
mod held;
mod lanes;
mod rk45;
mod scales;
mod verlet;
mod view;

pub use error::Error;
pub use lanes::{LANES, LaneKernel, VerletLanes};
pub use rk45::{Rk45, Rk45Counts, Rk45Settings};
pub use scales::{CostEstimate, TimeScales};
pub use verlet::{Verlet, VerletSettings};
pub use view::{ContactMode, Flow, Halt, Observer, Reads, StepView};

/// Result type of this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// The integrators with their settings: the one type that names an
/// integrator everywhere (scenes, runs, sweeps and their checkpoints, the
/// command line, Python).
///
/// Serialised (sweep checkpoints, metadata) as `verlet`, `rk45` or
/// `verlet_plain` with the settings; in that order, so that bincode keeps
/// the encoding earlier checkpoints used for the first two. By name
/// ([`Method::named`], [`Method::name`]) in scene files, on the command
/// line and in a run's JSON.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum Method {
    /// Fixed-step velocity Verlet; `None` uses [`TimeScales::default_dt_us`].
    Verlet {
        /// Step, µs.
        dt_us: Option<f64>,
    },
    /// Adaptive Dormand–Prince 5(4) with event location.
    Rk45(Rk45Settings),
    /// Fixed-step velocity Verlet with one loss branch per step
    /// ([`Verlet::with_plain_loss_switch`]): the paper's scheme, first order
    /// at ω > 0; for comparison only.
    VerletPlain {
        /// Step, µs.
        dt_us: Option<f64>,
    },
}

impl Method {
    /// Every method's name, as [`Method::name`] spells it.
    pub const NAMES: [&'static str; 3] = ["verlet", "verlet-plain", "rk45"];

    /// The method's name.
    pub fn name(&self) -> &'static str {
        match self {
            Method::Verlet { .. } => "verlet",
            Method::VerletPlain { .. } => "verlet-plain",
            Method::Rk45(_) => "rk45",
        }
    }

    /// The method called `name` (one of [`Method::NAMES`]) with its
    /// default settings.
    pub fn named(name: &str) -> Option<Method> {
        match name {
            "verlet" => Some(Method::Verlet { dt_us: None }),
            "verlet-plain" => Some(Method::VerletPlain { dt_us: None }),
            "rk45" => Some(Method::Rk45(Rk45Settings::default())),
            _ => None,
        }
    }

    /// Whether `self` and `other` are the same integrator (settings aside).
    pub fn same_kind(&self, other: &Method) -> bool {
        std::mem::discriminant(self) == std::mem::discriminant(other)
    }
}

impl std::fmt::Display for Method {
    /// The method's name ([`Method::name`]).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// What a run of any method reports.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MethodStats {
    /// Steps, stop time, last step size, stop reason.
    pub run: RunStats,
    /// Event and step counts of the RK45 reference (None for Verlet).
    pub rk45: Option<Rk45Counts>,
    /// Entries of contacts into the held (sliding) mode of Verlet's step
    /// (None for RK45 and the plain-switch Verlet).
    pub held: Option<u64>,
    /// Steps whose held-contact solve hit its iteration cap (Verlet; the
    /// forces were clamped into the branch interval there): 0 normally.
    pub held_unsolved: u64,
}

/// Runs `chain` with `method` until `t_end_us` or until `observer` stops it.
///
/// ```
/// use hertzchain_contact::Model;
/// use hertzchain_core::ChainSpec;
/// use hertzchain_integrate::{Flow, Method, Observer, StepView, run_method};
///
/// /// The largest speed grain 5 reaches.
/// struct Fastest(f64);
/// impl Observer for Fastest {
///     fn observe(&mut self, s: &StepView<'_>) -> Flow {
///         self.0 = self.0.max(s.velocity_mm_per_us(4).abs());
///         Flow::Continue
///     }
/// }
/// let chain = ChainSpec::doney_sen_monodisperse(5, 0.0).build()?;
/// let model = Model::new(chain.clone())?;
/// let mut f = Fastest(0.0);
/// let stats = run_method(&model, Method::Verlet { dt_us: None }, 60.0, &mut f)?;
/// assert!(stats.run.stopped_at_us <= 60.0 && f.0 > 0.5 * chain.velocity0()[0]);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn run_method<O: Observer>(
    model: &hertzchain_contact::Model,
    method: Method,
    t_end_us: f64,
    observer: &mut O,
) -> Result<MethodStats> {
    match method {
        Method::Verlet { dt_us } | Method::VerletPlain { dt_us } => {
            let dt = match dt_us {
                Some(dt) => dt,
                None => TimeScales::new(model)?.default_dt_us(),
            };
            let mut verlet = Verlet::new(model, dt)?;
            if matches!(method, Method::VerletPlain { .. }) {
                verlet = verlet.with_plain_loss_switch();
            }
            let run = verlet.run(t_end_us, observer)?;
            let held = (!matches!(method, Method::VerletPlain { .. })).then(|| verlet.hold_entries());
            Ok(MethodStats {
                run,
                rk45: None,
                held,
                held_unsolved: verlet.hold_unsolved(),
            })
        }
        Method::Rk45(settings) => {
            check_rk45_bound(model, method, t_end_us, observer.step_budget())?;
            let mut s = Rk45::new(model, settings)?;
            let run = s.run(t_end_us, observer)?;
            Ok(MethodStats {
                run,
                held: None,
                rk45: Some(s.counts()),
                held_unsolved: 0,
            })
        }
    }
}

/// Most steps an RK45 run is estimated to take ([`TimeScales::estimate`]),
/// beyond which it is refused unless its observer's budget of steps is
/// within it: the bound [`MAX_FIXED_STEPS`] sets for Verlet, in time (an
/// RK45 step costs ~100 Verlet steps; about a day on one core at N = 20).
pub const MAX_RK45_STEPS: f64 = 1e10;

/// [`Error::Rk45TooManySteps`] for an RK45 run of `model` to `t_end_us`
/// estimated above [`MAX_RK45_STEPS`] without a `budget` within it.
pub fn check_rk45_bound(
    model: &hertzchain_contact::Model,
    method: Method,
    t_end_us: f64,
    budget: Option<u64>,
) -> Result<()> {
    if budget.is_some_and(|b| b as f64 <= MAX_RK45_STEPS) {
        return Ok(());
    }
    let scales = TimeScales::new(model)?;
    // (A run that cannot finish at all says so first.)
    scales.check_finishable(t_end_us)?;
    let e = scales.estimate(method, model.chain().len(), t_end_us);
    if e.steps > MAX_RK45_STEPS {
        return Err(Error::Rk45TooManySteps {
            steps: e.steps,
            contact_time_us: e.contact_time_min_us,
            contact: e.contact_min,
        });
    }
    Ok(())
}

/// Most fixed steps a run may take (t_end / dt), beyond which it is refused
/// (unless its observer's budget of steps ends it sooner,
/// [`Observer::step_budget`]).
pub const MAX_FIXED_STEPS: f64 = 1e12;

/// A step budget that ends a run within [`MAX_FIXED_STEPS`].
pub fn within_bound(budget: Option<u64>) -> Option<u64> {
    budget.filter(|&b| b as f64 <= MAX_FIXED_STEPS)
}

/// The number of fixed steps of size `dt_us` that end at or before
/// `t_end_us`: ⌊t_end / dt⌋, with a quotient within 1e-9 below an integer
/// rounded up to it (so t_end = 1000 µs at dt = 1e-3 µs is 10⁶ steps).
/// A fixed-step run never steps past its end time.
///
/// # Errors
///
/// [`Error::TooManySteps`] above [`MAX_FIXED_STEPS`].
pub fn fixed_steps(t_end_us: f64, dt_us: f64) -> Result<u64> {
    let x = t_end_us / dt_us;
    if !(x <= MAX_FIXED_STEPS) {
        return Err(Error::TooManySteps { steps: x });
    }
    let s = x.floor();
    Ok(if x - s > 1.0 - 1e-9 { s as u64 + 1 } else { s as u64 })
}

/// Why a run stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum StopReason {
    /// The observer said it had what it needed.
    ObserverDone,
    /// The end time was reached.
    TimeReached,
    /// An observer's step budget ran out ([`Halt::MaxSteps`]).
    MaxSteps,
    /// The run was interrupted ([`Halt::Interrupted`]).
    Interrupted,
    /// An observer found the state outside the model's range
    /// ([`Halt::OutOfRange`]).
    OutOfRange,
}

/// What a finished run reports about its stepping.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunStats {
    /// Steps taken.
    pub steps: u64,
    /// Time of the last state, µs.
    pub stopped_at_us: f64,
    /// Step size, µs.
    pub dt_us: f64,
    /// Why the run stopped.
    pub reason: StopReason,
}
