//! One run: a `ChainSpec` and a `RunConfig` become a `RunOutcome` (T_N,
//! F_N, peak times, energies, series), with the probes the run needs.

use std::path::PathBuf;

use hertzchain_contact::Model;
use hertzchain_core::{ChainSpec, units};
use hertzchain_integrate::{Flow, Halt, Method, Observer, Reads, Rk45Settings, StepView, StopReason, run_method};
use serde::{Deserialize, Serialize};

use crate::observe::NOISE_AMPLITUDE;
use crate::{EnergyProbe, PeakFlag, RatioProbe, Result, SeriesRecorder};

/// When a run stops.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Until {
    /// At the first peaks when only ratios are requested; at `t_end` when a
    /// time series is requested.
    #[default]
    Auto,
    /// As soon as T_out, F_in and F_out are known.
    FirstPeaks,
    /// At `t_end`.
    TEnd,
}

/// A time series to record ([`crate::SeriesRecorder`]).
#[derive(Clone, Debug, PartialEq)]
pub struct SeriesSpec {
    /// CSV file to write; `None` keeps the series in memory
    /// ([`RunOutcome::series`]).
    pub path: Option<PathBuf>,
    /// Write every K-th step of a fixed-step integrator (K ≥ 1).
    pub every: u64,
    /// Grains to record, numbered from 1.
    pub grains: Vec<usize>,
    /// Contacts to record, 0…N (0 the left end, N the right end).
    pub contacts: Vec<usize>,
    /// RK45 runs: sample the dense output every this many µs instead
    /// (required for an adaptive integrator's series, which has no fixed
    /// steps).
    pub sample_us: Option<f64>,
}

/// How to run a scene and what to measure.
#[derive(Clone, Debug, PartialEq)]
pub struct RunConfig {
    /// The integrator; default the RK45 reference at rtol = atol =
    /// [`Rk45Settings::DEFAULT_RTOL`] (1e-9), as for scene files and the
    /// CLI ([`crate::scene::RunDef::to_config`]).
    pub method: Method,
    /// End time, µs; default 1000 µs (the paper's 1 ms).
    pub t_end_us: f64,
    /// When to stop.
    pub until: Until,
    /// Measure T_N and F_N.
    pub ratios: bool,
    /// Keep energy bookkeeping.
    pub energy: bool,
    /// Write a time series.
    pub series: Option<SeriesSpec>,
    /// Stop cleanly after this many steps (stop reason `max-steps`),
    /// reporting what was measured; none by default.
    pub max_steps: Option<u64>,
    /// Also take the largest forces and energy over the whole run
    /// ([`RunOutcome::maxima`], [`crate::observe::MaxProbe`]).
    pub maxima: bool,
}

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig {
            method: Method::Rk45(Rk45Settings::default()),
            t_end_us: units::PAPER_T_END_US,
            until: Until::Auto,
            ratios: true,
            energy: false,
            series: None,
            max_steps: None,
            maxima: false,
        }
    }
}

/// Energies at the start and end of a run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EnergyReport {
    /// Total energy at t = 0, J.
    pub energy_initial_j: f64,
    /// Kinetic plus stored energy at the end, J.
    pub energy_final_j: f64,
    /// Energy given up to restitutive loss, J (E₀ − E_final).
    pub dissipated_j: f64,
    /// Largest |E(t) − E₀| over the run, J (the integrator's error at ω = 0).
    pub energy_max_deviation_j: f64,
    /// The energy by mechanism ([`crate::observe::EnergyProbe`]).
    #[serde(flatten)]
    pub ledger: crate::observe::Ledger,
}

/// The result of one run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunOutcome {
    /// T_N = T_out / T_in.
    pub t_n: Option<f64>,
    /// F_N = F_out / F_in.
    pub f_n: Option<f64>,
    /// Input kinetic energy, J.
    pub t_in_j: f64,
    /// First peak of the last grain's kinetic energy, J.
    pub t_out_j: Option<f64>,
    /// Time of that peak, µs.
    pub t_out_time_us: Option<f64>,
    /// First peak of the contact force between grains 1 and 2, kN.
    pub f_in_kn: Option<f64>,
    /// First peak of the contact force between grains N−1 and N, kN.
    pub f_out_kn: Option<f64>,
    /// Time of F_in, µs.
    pub f_in_time_us: Option<f64>,
    /// Time of F_out, µs.
    pub f_out_time_us: Option<f64>,
    /// The loading force at the first compression maximum of grains N−1
    /// and N, kN (where the contact is held in the sliding mode and later
    /// compresses further, a later maximum than F_out's).
    #[serde(default)]
    pub f_out_compression_kn: Option<f64>,
    /// Time of that maximum, µs.
    #[serde(default)]
    pub f_out_compression_time_us: Option<f64>,
    /// F_out / F_in from the compression maxima of both contacts.
    #[serde(default)]
    pub f_n_compression: Option<f64>,
    /// A caveat on `t_n` (near the noise floor, unconfirmed at t_end).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t_n_flag: Option<PeakFlag>,
    /// A caveat on `f_n` (near the noise floor, unconfirmed, N = 2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub f_n_flag: Option<PeakFlag>,
    /// Step, µs (for RK45: the last step size).
    pub dt_us: f64,
    /// Steps taken.
    pub steps: u64,
    /// The integrator and its settings (in JSON its name alone,
    /// [`Method::name`]).
    #[serde(with = "crate::method_name")]
    pub integrator: Method,
    /// Time of the last state, µs.
    pub stopped_at_us: f64,
    /// Events located (RK45 only: contacts opening/closing, loading ↔
    /// unloading switches, sliding entries and exits).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub events: Option<u64>,
    /// Rejected steps (RK45 only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rejected_steps: Option<u64>,
    /// Sliding-mode entries: located by RK45, or contacts held by the
    /// Verlet step's sliding solve (where Verlet converges about first
    /// order; absent for the plain-switch Verlet).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slide_events: Option<u64>,
    /// Steps at which Verlet's held-contact solve did not converge within
    /// its cap (the forces were clamped into the branch interval); absent
    /// when none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub held_unsolved: Option<u64>,
    /// Estimated absolute error of `t_n` (with `--estimate-error`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t_n_err: Option<f64>,
    /// Estimated absolute error of `f_n` (with `--estimate-error`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub f_n_err: Option<f64>,
    /// How `t_n_err` and `f_n_err` were estimated.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error_basis: Option<ErrorBasis>,
    /// Why the run ended.
    pub stop_reason: Stop,
    /// Number of grains.
    pub grains: usize,
    /// Energy bookkeeping, when requested.
    #[serde(flatten, default, skip_serializing_if = "Option::is_none")]
    pub energy: Option<EnergyReport>,
    /// The steady transmission of a sine wall drive
    /// ([`crate::observe::TransmissionProbe`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub transmission: Option<crate::observe::Transmission>,
    /// The largest forces and energy over the run, when asked for
    /// ([`RunConfig::maxima`]).
    #[serde(flatten, default, skip_serializing_if = "Option::is_none")]
    pub maxima: Option<crate::observe::Maxima>,
    /// The time series kept in memory (a [`SeriesSpec`] without a path);
    /// not part of the serialised outcome.
    #[serde(skip)]
    pub series: Option<crate::observe::SeriesTable>,
}

struct Probes<'x, X: Observer> {
    ratios: Option<RatioProbe>,
    energy: Option<EnergyProbe>,
    transmission: Option<crate::observe::TransmissionProbe>,
    maxima: Option<crate::observe::MaxProbe>,
    series: Option<SeriesRecorder>,
    stop_when_known: bool,
    max_steps: Option<u64>,
    extra: &'x mut X,
}

impl<X: Observer> Observer for Probes<'_, X> {
    fn observe(&mut self, s: &StepView<'_>) -> Flow {
        if let Flow::Halt(h) = self.extra.observe(s) {
            return Flow::Halt(h);
        }
        if self.max_steps.is_some_and(|m| s.step >= m) {
            return Flow::Halt(Halt::MaxSteps);
        }
        if let Some(r) = &mut self.ratios {
            r.observe(s);
        }
        if let Some(e) = &mut self.energy {
            e.observe(s);
        }
        if let Some(t) = &mut self.transmission {
            t.observe(s);
        }
        if let Some(m) = &mut self.maxima {
            m.observe(s);
        }
        if let Some(w) = &mut self.series {
            w.observe(s);
        }
        let known = self.ratios.as_ref().is_none_or(|r| r.done());
        if self.stop_when_known && known {
            Flow::Stop
        } else {
            Flow::Continue
        }
    }
    fn substep_reads(&self) -> Reads {
        if self.energy.is_some() || self.transmission.is_some() || self.maxima.is_some() || self.series.is_some() {
            return Reads::All;
        }
        let ratios = self
            .ratios
            .as_ref()
            .map_or(Reads::Contacts(Vec::new()), |r| r.substep_reads());
        ratios.union(self.extra.substep_reads())
    }
}

/// The noise floor of the ratio probes for `method` ([`NOISE_AMPLITUDE`]),
/// raised to 1000 × the absolute tolerance of a loose RK45 run (whose
/// errors in the precursor ahead of the pulse are of that size), at most 1e-3.
pub fn noise_amplitude(method: Method) -> f64 {
    match method {
        Method::Rk45(s) => NOISE_AMPLITUDE.max((1e3 * s.atol).min(1e-3)),
        _ => NOISE_AMPLITUDE,
    }
}

/// What running `spec` with `cfg` to its end time will cost, estimated
/// before it starts ([`hertzchain_integrate::TimeScales::estimate`]).
pub fn estimate_cost(spec: &ChainSpec, cfg: &RunConfig) -> Result<hertzchain_integrate::CostEstimate> {
    let model = Model::new(spec.build()?)?;
    let chain = model.chain();
    let scales = hertzchain_integrate::TimeScales::new(&model)?;
    scales.check_finishable(cfg.t_end_us)?;
    let mut e = scales.estimate(cfg.method, chain.len(), cfg.t_end_us);
    if !matches!(cfg.method, Method::Rk45(_)) && e.steps > hertzchain_integrate::MAX_FIXED_STEPS {
        return Err(hertzchain_integrate::Error::TooManySteps { steps: e.steps }.into());
    }
    if let Some(m) = cfg.max_steps
        && e.steps > m as f64
    {
        e.seconds *= m as f64 / e.steps;
        e.steps = m as f64;
    }
    Ok(e)
}

/// Watches a run without taking part: never stops or halts it.
#[derive(Debug)]
pub struct NoWatch;

impl Observer for NoWatch {
    fn observe(&mut self, _: &StepView<'_>) -> Flow {
        Flow::Continue
    }
    fn substep_reads(&self) -> Reads {
        Reads::Contacts(Vec::new())
    }
}

/// Runs one scene with the configured integrator and measures what `cfg` asks for.
///
/// ```
/// use hertzchain_core::ChainSpec;
/// use hertzchain_integrate::{Method, Rk45Settings};
/// use hertzchain_study::{RunConfig, Stop, run};
///
/// // Doney & Sen's Fig. 3 chain: N = 20, q = 0.1, ω = 0.05.
/// let spec = ChainSpec::doney_sen_tapered(20, 0.1, 0.05);
/// let cfg = RunConfig { method: Method::Rk45(Rk45Settings::default()), ..RunConfig::default() };
/// let out = run(&spec, &cfg)?;
/// assert!((out.t_n.unwrap() - 0.0402185).abs() < 1e-6);
/// assert!((out.f_n.unwrap() - 0.1894566).abs() < 1e-6);
/// assert_eq!(out.stop_reason, Stop::FirstPeaks);
/// # Ok::<(), hertzchain_study::Error>(())
/// ```
pub fn run(spec: &ChainSpec, cfg: &RunConfig) -> Result<RunOutcome> {
    run_observed(spec, cfg, &mut NoWatch)
}

/// [`run`], also showing every state to `watch` (a progress display, an
/// interrupt check): its [`Flow::Halt`] ends the run cleanly with what was
/// measured so far (a series complete to its last row); its other answers
/// are ignored.
pub fn run_observed<X: Observer>(spec: &ChainSpec, cfg: &RunConfig, watch: &mut X) -> Result<RunOutcome> {
    let model = Model::new(spec.build()?)?;
    let chain = model.chain();
    // A loaded chain may start at rest (no impulse): it runs to t_end and
    // has no ratios (T_in = 0).
    // So may a driven one; with an impulse, a drive's work counts into T_in.
    let at_rest = (model.preloaded() || model.driven()) && chain.initial_kinetic_energy_j() == 0.0;
    let ratios = if cfg.ratios && !at_rest {
        Some(RatioProbe::with_noise_amplitude(&model, noise_amplitude(cfg.method))?)
    } else {
        None
    };
    let series = match &cfg.series {
        Some(s) => Some(SeriesRecorder::create(s, chain, cfg.energy)?),
        None => None,
    };
    let transmission = crate::observe::TransmissionProbe::new(&model, cfg.t_end_us);
    let stop_when_known = match cfg.until {
        // (A sine-driven chain runs to t_end: its transmission is measured
        // over the last periods.)
        Until::Auto => series.is_none() && ratios.is_some() && transmission.is_none(),
        Until::FirstPeaks => !at_rest,
        Until::TEnd => false,
    };
    let mut probes = Probes {
        ratios,
        energy: cfg.energy.then(|| EnergyProbe::new(chain)),
        transmission,
        maxima: (cfg.maxima && chain.len() >= 2).then(|| crate::observe::MaxProbe::new(chain)),
        series,
        stop_when_known,
        max_steps: cfg.max_steps,
        extra: watch,
    };
    let method = match (cfg.method, cfg.series.as_ref().and_then(|s| s.sample_us)) {
        (Method::Rk45(mut s), Some(dt)) => {
            s.sample_us = Some(dt);
            Method::Rk45(s)
        }
        (Method::Rk45(s), None) if cfg.series.is_some() && s.sample_us.is_none() => {
            return Err(crate::Error::InvalidSetting {
                name: "series".into(),
                value: "rk45".into(),
                allowed: "an RK45 series needs a sample interval (`series.sample_us`): its steps are not uniform"
                    .into(),
            });
        }
        (m, _) => m,
    };
    let ms = run_method(&model, method, cfg.t_end_us, &mut probes)?;
    let stats = ms.run;
    let series_table = match probes.series.take() {
        Some(w) => w.finish()?,
        None => None,
    };
    let r = probes.ratios.as_ref();
    let t_out = r.and_then(|r| r.t_out());
    let f_in = r.and_then(|r| r.f_in());
    let f_out = r.and_then(|r| r.f_out());
    Ok(RunOutcome {
        t_n: r.and_then(|r| r.t_n()),
        f_n: r.and_then(|r| r.f_n()),
        t_in_j: r.map_or(chain.initial_kinetic_energy_j(), |r| r.input_energy_j()),
        t_out_j: t_out.map(|p| p.value),
        t_out_time_us: t_out.map(|p| p.t_us),
        f_in_kn: f_in.map(|p| p.value),
        f_out_kn: f_out.map(|p| p.value),
        f_in_time_us: f_in.map(|p| p.t_us),
        f_out_time_us: f_out.map(|p| p.t_us),
        f_out_compression_kn: r.and_then(|r| r.f_out_compression()).map(|p| p.value),
        f_out_compression_time_us: r.and_then(|r| r.f_out_compression()).map(|p| p.t_us),
        f_n_compression: r.and_then(|r| r.f_n_compression()),
        t_n_flag: r.and_then(|r| r.t_n_flag()),
        f_n_flag: r.and_then(|r| r.f_n_flag()),
        dt_us: stats.dt_us,
        steps: stats.steps,
        integrator: cfg.method,
        stopped_at_us: stats.stopped_at_us,
        t_n_err: None,
        f_n_err: None,
        error_basis: None,
        events: ms.rk45.map(|c| c.events()),
        rejected_steps: ms.rk45.map(|c| c.rejected),
        slide_events: ms.rk45.map(|c| c.slide_events).or(ms.held),
        held_unsolved: (ms.held_unsolved > 0).then_some(ms.held_unsolved),
        stop_reason: stats.reason.into(),
        grains: chain.len(),
        energy: probes.energy.map(|e| EnergyReport {
            energy_initial_j: e.initial_j,
            energy_final_j: e.current_j,
            dissipated_j: e.initial_j + e.ledger.work_in_j - e.current_j,
            energy_max_deviation_j: e.max_deviation_j,
            ledger: e.ledger,
        }),
        transmission: probes.transmission.and_then(|t| t.result()),
        maxima: probes
            .maxima
            .map(|m| m.result(r.map_or(chain.initial_kinetic_energy_j(), |r| r.input_energy_j()))),
        series: series_table,
    })
}

/// Why a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum Stop {
    /// Every requested observable was known.
    FirstPeaks,
    /// The end time was reached.
    TEnd,
    /// The step budget ran out ([`RunConfig::max_steps`]).
    MaxSteps,
    /// The run was interrupted (Ctrl-C).
    Interrupted,
}

impl Stop {
    /// Whether the run was cut short (a budget or an interrupt) rather
    /// than ending by its own rule.
    pub fn halted(self) -> bool {
        matches!(self, Stop::MaxSteps | Stop::Interrupted)
    }
}

impl From<StopReason> for Stop {
    fn from(r: StopReason) -> Self {
        match r {
            StopReason::ObserverDone => Stop::FirstPeaks,
            StopReason::MaxSteps => Stop::MaxSteps,
            StopReason::Interrupted => Stop::Interrupted,
            _ => Stop::TEnd,
        }
    }
}

impl std::fmt::Display for Stop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Stop::FirstPeaks => "first-peaks",
            Stop::TEnd => "t-end",
            Stop::MaxSteps => "max-steps",
            Stop::Interrupted => "interrupted",
        })
    }
}

/// How an error estimate was made ([`run_with_error_estimate`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum ErrorBasis {
    /// A Verlet rerun at half the step: (4/3)|X(dt) − X(dt/2)| (second
    /// order), 2|X(dt) − X(dt/2)| where the run is first order (the
    /// plain-switch scheme, or contacts held in the sliding mode).
    HalfStep,
    /// An RK45 rerun at a tighter tolerance (100×, or what is left above
    /// rtol = 1e-14): f/(f − 1) |X(tol) − X(tol/f)| for a refinement f; at
    /// least 100 rtol |X| where contacts slid (a sliding entry at a grazing
    /// touch can flip at a tolerance below the rerun's) or a dashpot acts
    /// (its clip at 0 is not located).
    TighterTolerance,
    /// rtol is at its floor (f < 10 left): |X(rtol) − X(100 rtol)|, an upper
    /// bound rather than an estimate.
    LooserBound,
}

/// Runs `spec` and estimates the error of T_N and F_N by a second run
/// ([`ErrorBasis`]): Verlet at half the step, RK45 at a 100× tighter rtol
/// and atol (at a looser one where rtol is already within 10× of its floor
/// 1e-14). The second run writes no series and keeps no energy bookkeeping.
pub fn run_with_error_estimate(spec: &ChainSpec, cfg: &RunConfig) -> Result<RunOutcome> {
    run_with_error_estimate_observed(spec, cfg, &mut NoWatch)
}

/// [`run_with_error_estimate`] with both runs shown to `watch` (see
/// [`run_observed`]); a halted first run is returned without an estimate.
pub fn run_with_error_estimate_observed<X: Observer>(
    spec: &ChainSpec,
    cfg: &RunConfig,
    watch: &mut X,
) -> Result<RunOutcome> {
    let mut out = run_observed(spec, cfg, watch)?;
    if out.stop_reason.halted() {
        return Ok(out);
    }
    let first_order = out.slide_events.is_some_and(|h| h > 0);
    let (other, factor, basis) = match cfg.method {
        Method::Verlet { .. } => (
            Method::Verlet {
                dt_us: Some(0.5 * out.dt_us),
            },
            if first_order { 2.0 } else { 4.0 / 3.0 },
            ErrorBasis::HalfStep,
        ),
        // First order at ω > 0: X(dt) − X = C dt, so the error of X(dt)
        // is 2|X(dt) − X(dt/2)|.
        Method::VerletPlain { .. } => (
            Method::VerletPlain {
                dt_us: Some(0.5 * out.dt_us),
            },
            2.0,
            ErrorBasis::HalfStep,
        ),
        Method::Rk45(s) => {
            let rtol = (s.rtol * 1e-2).max(1e-14);
            let f = s.rtol / rtol;
            if f >= 10.0 {
                let mut fine = s;
                fine.rtol = rtol;
                fine.atol = (s.atol / f).max(1e-16);
                fine.sample_us = None;
                (Method::Rk45(fine), f / (f - 1.0), ErrorBasis::TighterTolerance)
            } else {
                let mut loose = s;
                loose.rtol = (s.rtol * 1e2).min(1e-2);
                loose.atol = (s.atol * 1e2).min(1e-2);
                loose.sample_us = None;
                (Method::Rk45(loose), 1.0, ErrorBasis::LooserBound)
            }
        }
        _ => return Ok(out),
    };
    let second = run_observed(
        spec,
        &RunConfig {
            method: other,
            energy: false,
            series: None,
            ..cfg.clone()
        },
        watch,
    )?;
    // RK45 decides a sliding entry where |dδ/dt| is within its event
    // tolerance, so at a grazing touch of dδ/dt = 0 a run and its 100×
    // tighter rerun can make the same decision that a tighter one still
    // reverses: `cargo xtask diff` (seed 11, case 618: 33 linear-spring
    // grains, 22 sliding entries) found T_N 1e-7 off at rtol 1e-9 while the
    // rerun at 1e-11 agreed to 7e-9. Where a run slid, its estimate is at
    // least 100 rtol |X|.
    // Likewise where a dashpot's force is clipped at 0: RK45 does not
    // locate that kink, and its error there need not fall with the
    // tolerance (diff seed 7, case 7018: F_N 1e-7 off, estimate 8.5e-9).
    let clipped = spec.dissipation.is_some_and(|d| d.gamma > 0.0);
    let floor = match cfg.method {
        Method::Rk45(s) if basis == ErrorBasis::TighterTolerance && (first_order || clipped) => 100.0 * s.rtol,
        _ => 0.0,
    };
    let est = |a: Option<f64>, b: Option<f64>| Some((factor * (a? - b?).abs()).max(floor * a?.abs()));
    out.t_n_err = est(out.t_n, second.t_n);
    out.f_n_err = est(out.f_n, second.f_n);
    out.error_basis = Some(basis);
    Ok(out)
}
