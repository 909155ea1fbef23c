//! The integrators' error type: bad settings, unstable or unfinishable runs.

/// Why a run could not be made or was stopped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The step is not a finite positive number.
    #[error("dt = {dt_us} µs is not allowed: the time step must be finite and > 0")]
    InvalidStep {
        /// The rejected step, µs.
        dt_us: f64,
    },
    /// The step exceeds the stability limit estimated for this scene.
    #[error(
        "dt = {dt_us} µs exceeds the Verlet stability limit of this scene, ≈ {limit_us:.3e} µs \
         (2/ω_max, with ω_max bounded from the stiffest Hertz contact the impact can reach); \
         use dt ≤ {limit_us:.3e} µs, e.g. the default {safe_us:.3e} µs"
    )]
    AboveStabilityLimit {
        /// The rejected step, µs.
        dt_us: f64,
        /// The estimated stability limit, µs.
        limit_us: f64,
        /// The default step for this scene, µs.
        safe_us: f64,
    },
    /// The end time is not a finite non-negative number.
    #[error("t_end = {t_end_us} µs is not allowed: the end time must be finite and ≥ 0")]
    InvalidEndTime {
        /// The rejected end time, µs.
        t_end_us: f64,
    },
    /// The run would take more steps than can be counted sensibly.
    #[error(
        "t_end / dt = {steps:.3e} steps is too many (at most 1e12): raise `run.dt_us` or lower `run.t_end_us`, \
         or give a budget of steps (`run.max_steps`) to run that many"
    )]
    TooManySteps {
        /// t_end / dt.
        steps: f64,
    },
    /// An RK45 run estimated beyond [`crate::MAX_RK45_STEPS`] without a
    /// budget of steps that ends it sooner.
    #[error(
        "this rk45 run is estimated at ≈ {steps:.1e} steps, more than 1e10 (the bound Verlet's 1e12 steps is in \
         time): its step follows the shortest contact time, {contact_time_us:.3e} µs at contact {contact}; lower \
         `run.t_end_us`, use fewer grains or a smaller taper, or give a budget of steps (`run.max_steps`) to run \
         that many"
    )]
    Rk45TooManySteps {
        /// The estimate ([`crate::TimeScales::estimate`]).
        steps: f64,
        /// The shortest contact time, µs.
        contact_time_us: f64,
        /// The contact (0…N) it belongs to.
        contact: usize,
    },
    /// The run cannot finish: even one step per shortest contact time
    /// makes too many.
    #[error(
        "this run needs at least {steps:.3e} steps (t_end = {t_end_us} µs over the shortest binary \
         contact time, {contact_time_us:.3e} µs at contact {contact}; at most 1e12): the smallest \
         grains are too small for this end time; lower t_end, or use fewer grains or a smaller taper"
    )]
    CannotFinish {
        /// t_end over the shortest contact time.
        steps: f64,
        /// The end time, µs.
        t_end_us: f64,
        /// The shortest contact time, µs.
        contact_time_us: f64,
        /// The contact (0…N) it belongs to.
        contact: usize,
    },
    /// The scene's time or force scales overflow or underflow.
    #[error(
        "the scene's {what} is {value:e}, which double precision cannot resolve (masses, stiffnesses \
         and the impact speed span too many orders of magnitude): {hint}"
    )]
    DegenerateScales {
        /// Which scale.
        what: &'static str,
        /// Its value.
        value: f64,
        /// What to change.
        hint: &'static str,
    },
    /// A chain does not fit the lane batch it is loaded into.
    #[error(
        "a chain of {grains} grains cannot go into lane {lane} of a batch for chains of up to {max_grains} \
         grains and 8 lanes (0…7)"
    )]
    DoesNotFit {
        /// Grains of the chain.
        grains: usize,
        /// The batch's largest chain.
        max_grains: usize,
        /// The lane asked for.
        lane: usize,
    },
    /// The SIMD lanes step the laws whose force is products and a square
    /// root only (n = 1, 3/2, 2, 5/2, 3).
    #[error(
        "the SIMD lanes step the force exponents n = 1, 1.5, 2, 2.5 and 3 only (the others need `powf`); a chain \
         with exponent n = {exponent} runs on the scalar integrator (`kernel` scalar)"
    )]
    LanesNeedProductForm {
        /// The chain's exponent.
        exponent: f64,
    },
    /// Nothing moves, so there is no time scale and nothing to simulate.
    #[error(
        "no grain moves initially (v0 = 0): give the struck grain a non-zero velocity \
         (`impulse.velocity_mm_per_us`)"
    )]
    NothingMoves,
    /// A tolerance is outside its allowed range.
    #[error("{name} = {value} is not allowed: {allowed}")]
    InvalidTolerance {
        /// Setting.
        name: &'static str,
        /// Rejected value.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
    /// The adaptive step collapsed.
    #[error(
        "the RK45 step size fell to {h_us:e} µs at t = {t_us} µs without meeting the tolerance \
         (or events pile up at one instant); loosen rtol/atol"
    )]
    StepSizeTooSmall {
        /// Time, µs.
        t_us: f64,
        /// Step, µs.
        h_us: f64,
    },
    /// The RK45 reference's state became non-finite or gained energy.
    #[error(
        "the RK45 run became unreliable at t = {t_us:.6} µs (step {step}): {what}; tighten the \
         tolerance (`run.rtol`, `run.atol`) or compare with `run.integrator` verlet"
    )]
    Rk45Unstable {
        /// Time of detection, µs.
        t_us: f64,
        /// Accepted steps so far.
        step: u64,
        /// What was seen.
        what: String,
    },
    /// The RK45 reference could not make the contacts' loss branches
    /// consistent with the state at a step's end.
    #[error(
        "the RK45 loss branches could not be settled at t = {t_us} µs: contact {contact} (0 = left \
         wall) was still inconsistent after {changes} branch changes; tighten `run.rtol`, or use \
         `run.integrator` verlet"
    )]
    Unsettled {
        /// Time, µs.
        t_us: f64,
        /// Contact (0…N).
        contact: usize,
        /// Branch changes tried.
        changes: usize,
    },
    /// The state became non-finite or gained energy: the step is too large.
    #[error(
        "the run became unstable at t = {t_us:.6} µs (step {step}): {what} at grain {grain}; \
         the time step dt = {dt_us:e} µs is too large for this scene, try dt ≤ {suggest_us:.3e} µs"
    )]
    Unstable {
        /// Time of detection, µs.
        t_us: f64,
        /// Step of detection.
        step: u64,
        /// Grain (numbered from 1) with the largest or non-finite kinetic energy.
        grain: usize,
        /// What was seen.
        what: String,
        /// The step in use, µs.
        dt_us: f64,
        /// A smaller step to try, µs.
        suggest_us: f64,
    },
}
