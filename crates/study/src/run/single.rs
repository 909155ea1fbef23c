//! One run: the probes a configuration asks for, fed by the chosen
//! integrator until the observables are known (or t_end, a budget, Ctrl-C).

use super::{config::RunConfig, config::Until, outcome::EnergyReport, outcome::Ratio, outcome::RunOutcome};
use crate::observe::NOISE_AMPLITUDE;
use crate::{EnergyProbe, RatioProbe, Result, SeriesRecorder};
use hertzchain_contact::Model;
use hertzchain_core::ChainSpec;
use hertzchain_integrate::{Flow, Halt, Method, Observer, Reads, StepView, TimeScales, run_method};

struct Probes<'x, X: Observer> {
    ratios: Option<RatioProbe>,
    energy: Option<EnergyProbe>,
    transmission: Option<crate::observe::TransmissionProbe>,
    maxima: Option<crate::observe::MaxProbe>,
    wave: Option<crate::observe::WaveProbe>,
    restitution: Option<crate::observe::RestitutionProbe>,
    series: Option<SeriesRecorder>,
    range: Option<crate::observe::RangeGuard>,
    stop_when_known: bool,
    max_steps: Option<u64>,
    extra: &'x mut X,
}

impl<X: Observer> Observer for Probes<'_, X> {
    fn observe(&mut self, s: &StepView<'_>) -> Flow {
        if let Flow::Halt(h) = self.extra.observe(s) {
            return Flow::Halt(h);
        }
        if let Some(g) = &mut self.range
            && let Flow::Halt(h) = g.observe(s)
        {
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
        if let Some(w) = &mut self.wave {
            w.observe(s);
        }
        if let Some(r) = &mut self.restitution {
            r.observe(s);
        }
        if let Some(w) = &mut self.series {
            w.observe(s);
        }
        let known = self.ratios.as_ref().is_none_or(|r| r.done())
            && self.wave.as_ref().is_none_or(|w| w.done())
            && self.restitution.as_ref().is_none_or(|r| r.done());
        if self.stop_when_known && known {
            Flow::Stop
        } else {
            Flow::Continue
        }
    }
    fn substep_reads(&self) -> Reads {
        if self.energy.is_some()
            || self.transmission.is_some()
            || self.maxima.is_some()
            || self.wave.is_some()
            || self.restitution.is_some()
            || self.series.is_some()
        {
            return Reads::All;
        }
        let ratios = self
            .ratios
            .as_ref()
            .map_or(Reads::Contacts(Vec::new()), |r| r.substep_reads());
        ratios.union(self.extra.substep_reads())
    }
    fn sample_times(&self) -> &[f64] {
        self.series.as_ref().map_or(&[], |s| s.sample_times())
    }
    fn step_budget(&self) -> Option<u64> {
        match (self.max_steps, self.extra.step_budget()) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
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

/// The interval at which an RK45 series samples its dense output when
/// `series.sample_us` is not given: every `every`-th step of the default
/// Verlet step (the time grid a Verlet series of the scene would have), µs.
pub fn default_sample_us(spec: &ChainSpec, every: u64) -> Result<f64> {
    sample_interval(&Model::new(spec.build()?)?, every)
}

/// [`default_sample_us`] of a built model.
fn sample_interval(model: &Model, every: u64) -> Result<f64> {
    Ok(every.max(1) as f64 * TimeScales::new(model)?.default_dt_us())
}

/// Whether `model`'s chain starts at rest under a load or a drive (no
/// impulse): it then runs to t_end and has no ratios (T_in = 0).
pub(crate) fn starts_at_rest(model: &Model) -> bool {
    (model.preloaded() || model.driven()) && model.chain().initial_kinetic_energy_j() == 0.0
}

/// Whether a run of `model` with `cfg` ends once its ratios are known
/// rather than at t_end.
pub(crate) fn stops_when_known(model: &Model, cfg: &RunConfig) -> bool {
    let at_rest = starts_at_rest(model);
    match cfg.until {
        // (A sine-driven chain runs to t_end: its transmission is measured
        // over the last periods.)
        Until::Auto => {
            cfg.series.is_none()
                && (cfg.ratios || cfg.wave.is_some() || cfg.restitution)
                && !at_rest
                && crate::observe::TransmissionProbe::new(model, cfg.t_end_us).is_none()
        }
        Until::FirstPeaks => !at_rest,
        Until::TEnd => false,
    }
}

/// Whether a run of `spec` with `cfg` ends at its first peaks (once T_N
/// and F_N are known) rather than at t_end: a cost estimate to t_end is
/// then an upper bound.
pub fn stops_at_first_peaks(spec: &ChainSpec, cfg: &RunConfig) -> Result<bool> {
    Ok(stops_when_known(&Model::new(spec.build()?)?, cfg))
}

/// What running `spec` with `cfg` to its end time will cost, estimated
/// before it starts ([`hertzchain_integrate::TimeScales::estimate`]).
pub fn estimate_cost(spec: &ChainSpec, cfg: &RunConfig) -> Result<hertzchain_integrate::CostEstimate> {
    let model = Model::new(spec.build()?)?;
    let chain = model.chain();
    let scales = hertzchain_integrate::TimeScales::new(&model)?;
    // (A budget of steps within the bound ends the run before t_end: the
    // bound's refusals are for runs that would count to it.)
    let capped = hertzchain_integrate::within_bound(cfg.max_steps).is_some();
    if !capped {
        scales.check_finishable(cfg.t_end_us)?;
    }
    if let Method::Rk45(_) = cfg.method {
        hertzchain_integrate::check_rk45_bound(&model, cfg.method, cfg.t_end_us, cfg.max_steps)?;
    }
    let mut e = scales.estimate(cfg.method, chain.len(), cfg.t_end_us);
    if !capped && !matches!(cfg.method, Method::Rk45(_)) && e.steps > hertzchain_integrate::MAX_FIXED_STEPS {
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

/// The refusal of a run of `model` with `cfg` whose wall drive must leave
/// the contact law's range before the run can stop (the range guard stops
/// the others where they leave it).
pub(crate) fn certainly_out_of_range(model: &Model, cfg: &RunConfig) -> Option<crate::Error> {
    let chain = model.chain();
    if cfg.max_steps.is_none()
        && !stops_when_known(model, cfg)
        && let (Some(b), Some(drive)) = (crate::observe::certain_breach(chain, cfg.t_end_us), chain.drive())
    {
        return Some(crate::Error::DriveCertainlyOutOfRange {
            drive: crate::observe::describe_drive(drive),
            t_us: b.t_us,
            squeeze_mm: b.squeeze_mm,
            capacity_mm: b.capacity_mm,
        });
    }
    None
}

/// The error of a run whose range guard saw `b` (a driven chain).
pub(crate) fn out_of_range(chain: &hertzchain_core::Chain, b: &crate::observe::Breach) -> crate::Error {
    crate::Error::DriveOutOfRange {
        drive: chain.drive().map_or_else(String::new, crate::observe::describe_drive),
        contact: chain.describe_contact(b.contact),
        t_us: b.t_us,
        overlap_mm: b.overlap_mm,
        limit_mm: b.limit_mm,
    }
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
/// assert!((out.t_n.value.unwrap() - 0.0402185).abs() < 1e-6);
/// assert!((out.f_n.value.unwrap() - 0.1894566).abs() < 1e-6);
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
    let at_rest = starts_at_rest(&model);
    if let Some(e) = certainly_out_of_range(&model, cfg) {
        return Err(e);
    }
    let ratios = if cfg.ratios && !at_rest && !cfg.restitution {
        Some(RatioProbe::with_noise_amplitude(&model, noise_amplitude(cfg.method))?)
    } else {
        None
    };
    // (An RK45 series samples its dense output; without an interval, at
    // `every` default Verlet steps: [`default_sample_us`].)
    let series_spec = match &cfg.series {
        Some(spec) if !spec.times.is_empty() && !matches!(cfg.method, Method::Rk45(_)) => {
            return Err(crate::Error::InvalidSetting {
                name: "times".into(),
                value: cfg.method.name().into(),
                allowed: "rows at chosen times come from RK45's dense output: run with RK45".into(),
            });
        }
        Some(spec)
            if spec.sample_us.is_none()
                && spec.times.is_empty()
                && let Method::Rk45(settings) = cfg.method =>
        {
            let mut spec = spec.clone();
            spec.sample_us = Some(match settings.sample_us {
                Some(dt) => dt,
                None => sample_interval(&model, spec.every)?,
            });
            Some(spec)
        }
        other => other.clone(),
    };
    let series = match &series_spec {
        Some(s) => {
            let recorder = SeriesRecorder::create(s, chain, cfg.energy)?;
            // (A file series carries its geometry beside it: FILE.json.)
            if let Some(path) = &s.path {
                crate::SeriesSidecar::new(spec, chain, s, cfg.method.name())
                    .write(&crate::SeriesSidecar::path_of(path))?;
            }
            Some(recorder)
        }
        None => None,
    };
    let transmission = crate::observe::TransmissionProbe::new(&model, cfg.t_end_us);
    let stop_when_known = stops_when_known(&model, cfg);
    let mut probes = Probes {
        ratios,
        energy: cfg.energy.then(|| EnergyProbe::new(chain)),
        transmission,
        maxima: (cfg.maxima && chain.len() >= 2).then(|| crate::observe::MaxProbe::new(chain)),
        wave: match cfg.wave {
            Some((a, b)) => Some(crate::observe::WaveProbe::new(
                &model,
                a,
                b,
                noise_amplitude(cfg.method),
            )?),
            None => None,
        },
        restitution: match cfg.restitution {
            true => Some(crate::observe::RestitutionProbe::new(&model)?),
            false => None,
        },
        series,
        range: model.driven().then(|| crate::observe::RangeGuard::new(chain)),
        stop_when_known,
        max_steps: cfg.max_steps,
        extra: watch,
    };
    let method = match (cfg.method, series_spec.as_ref().and_then(|s| s.sample_us)) {
        (Method::Rk45(mut s), Some(dt)) => {
            s.sample_us = Some(dt);
            Method::Rk45(s)
        }
        (m, _) => m,
    };
    let ms = run_method(&model, method, cfg.t_end_us, &mut probes)?;
    if let Some(b) = probes.range.as_ref().and_then(|g| g.breach()) {
        return Err(out_of_range(chain, b));
    }
    let stats = ms.run;
    if let Some(r) = &probes.restitution
        && !r.done()
        && !crate::Stop::from(stats.reason).halted()
    {
        return Err(crate::observe::RestitutionProbe::never_separated(cfg.t_end_us));
    }
    let series_table = match probes.series.take() {
        Some(w) => w.finish()?,
        None => None,
    };
    let r = probes.ratios.as_ref();
    let t_out = r.and_then(|r| r.t_out());
    let f_in = r.and_then(|r| r.f_in());
    let f_out = r.and_then(|r| r.f_out());
    Ok(RunOutcome {
        t_n: Ratio {
            value: r.and_then(|r| r.t_n()),
            time_us: t_out.map(|p| p.t_us),
            flag: r.and_then(|r| r.t_n_flag()),
            err: None,
        },
        f_n: Ratio {
            value: r.and_then(|r| r.f_n()),
            time_us: f_out.map(|p| p.t_us),
            flag: r.and_then(|r| r.f_n_flag()),
            err: None,
        },
        t_in_j: r.map_or(chain.initial_kinetic_energy_j(), |r| r.input_energy_j()),
        t_out_j: t_out.map(|p| p.value),
        f_in_kn: f_in.map(|p| p.value),
        f_out_kn: f_out.map(|p| p.value),
        f_in_time_us: f_in.map(|p| p.t_us),
        f_out_compression_kn: r.and_then(|r| r.f_out_compression()).map(|p| p.value),
        f_out_compression_time_us: r.and_then(|r| r.f_out_compression()).map(|p| p.t_us),
        f_n_compression: r.and_then(|r| r.f_n_compression()),
        dt_us: stats.dt_us,
        steps: stats.steps,
        integrator: cfg.method,
        stopped_at_us: stats.stopped_at_us,
        error_basis: None,
        rtol_used: None,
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
            .map(|m| m.result(r.map_or(chain.initial_kinetic_energy_j(), |r| r.total_input_energy_j()))),
        wave: probes.wave.as_ref().and_then(|w| w.result()),
        restitution: probes.restitution.as_ref().and_then(|r| r.result()),
        series: series_table,
    })
}
