use std::path::PathBuf;

use hertzchain_contact::ContactTable;
use hertzchain_core::{ChainSpec, units};
use hertzchain_integrate::{Flow, Method, Observer, StepView, StopReason, run_method};
use serde::{Deserialize, Serialize};

use crate::{EnergyProbe, RatioProbe, Result, SeriesRecorder};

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

/// A time series to write.
#[derive(Clone, Debug, PartialEq)]
pub struct SeriesSpec {
    /// CSV file to write.
    pub path: PathBuf,
    /// Write every K-th step (K ≥ 1).
    pub every: u64,
    /// Grains to record, numbered from 1.
    pub grains: Vec<usize>,
}

/// How to run a scene and what to measure.
#[derive(Clone, Debug, PartialEq)]
pub struct RunConfig {
    /// The integrator; default velocity Verlet at
    /// `hertzchain_integrate::TimeScales::default_dt_us` (the shortest binary
    /// Hertz contact time / 1000).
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
}

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig {
            method: Method::Verlet { dt_us: None },
            t_end_us: units::PAPER_T_END_US,
            until: Until::Auto,
            ratios: true,
            energy: false,
            series: None,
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
    /// Step, µs (for RK45: the last step size).
    pub dt_us: f64,
    /// Steps taken.
    pub steps: u64,
    /// Integrator name.
    pub integrator: String,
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
    /// Estimated absolute error of `t_n` (with `--estimate-error`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t_n_err: Option<f64>,
    /// Estimated absolute error of `f_n` (with `--estimate-error`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub f_n_err: Option<f64>,
    /// "first-peaks" or "t-end".
    pub stop_reason: String,
    /// Number of grains.
    pub grains: usize,
    /// Energy bookkeeping, when requested.
    #[serde(flatten, default, skip_serializing_if = "Option::is_none")]
    pub energy: Option<EnergyReport>,
}

struct Probes {
    ratios: Option<RatioProbe>,
    energy: Option<EnergyProbe>,
    series: Option<SeriesRecorder>,
    stop_when_known: bool,
}

impl Observer for Probes {
    fn observe(&mut self, s: &StepView<'_>) -> Flow {
        if let Some(r) = &mut self.ratios {
            r.observe(s);
        }
        if let Some(e) = &mut self.energy {
            e.observe(s);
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
}

/// Runs one scene with the configured integrator and measures what `cfg` asks for.
pub fn run(spec: &ChainSpec, cfg: &RunConfig) -> Result<RunOutcome> {
    let chain = spec.build()?;
    let table = ContactTable::new(&chain);
    let ratios = if cfg.ratios {
        Some(RatioProbe::new(&chain, &table)?)
    } else {
        None
    };
    let series = match &cfg.series {
        Some(s) => Some(SeriesRecorder::create(&s.path, s.every, &s.grains, &chain, cfg.energy)?),
        None => None,
    };
    let stop_when_known = match cfg.until {
        Until::Auto => series.is_none() && ratios.is_some(),
        Until::FirstPeaks => true,
        Until::TEnd => false,
    };
    let mut probes = Probes {
        ratios,
        energy: cfg.energy.then(|| EnergyProbe::new(&chain)),
        series,
        stop_when_known,
    };
    let ms = run_method(&chain, &table, cfg.method, cfg.t_end_us, &mut probes)?;
    let stats = ms.run;
    if let Some(w) = probes.series.take() {
        w.finish()?;
    }
    let r = probes.ratios.as_ref();
    let t_out = r.and_then(|r| r.t_out());
    let f_in = r.and_then(|r| r.f_in());
    let f_out = r.and_then(|r| r.f_out());
    Ok(RunOutcome {
        t_n: r.and_then(|r| r.t_n()),
        f_n: r.and_then(|r| r.f_n()),
        t_in_j: chain.initial_kinetic_energy_j(),
        t_out_j: t_out.map(|p| p.value),
        t_out_time_us: t_out.map(|p| p.t_us),
        f_in_kn: f_in.map(|p| p.value),
        f_out_kn: f_out.map(|p| p.value),
        f_in_time_us: f_in.map(|p| p.t_us),
        f_out_time_us: f_out.map(|p| p.t_us),
        dt_us: stats.dt_us,
        steps: stats.steps,
        integrator: cfg.method.name().to_string(),
        stopped_at_us: stats.stopped_at_us,
        t_n_err: None,
        f_n_err: None,
        events: ms.rk45.map(|c| c.events()),
        rejected_steps: ms.rk45.map(|c| c.rejected),
        slide_events: ms.rk45.map(|c| c.slide_events).or(ms.held),
        stop_reason: match stats.reason {
            StopReason::ObserverDone => "first-peaks",
            _ => "t-end",
        }
        .to_string(),
        grains: chain.len(),
        energy: probes.energy.map(|e| EnergyReport {
            energy_initial_j: e.initial_j,
            energy_final_j: e.current_j,
            dissipated_j: e.initial_j - e.current_j,
            energy_max_deviation_j: e.max_deviation_j,
        }),
    })
}

/// Runs `spec` and estimates the error of T_N and F_N by a second run with a
/// refined method: Verlet at half the step (the error of a second-order
/// method is then (4/3)|X(dt) − X(dt/2)|; where the run held contacts in the
/// sliding mode Verlet is about first order and the error 2|X(dt) − X(dt/2)|), RK45 with a 100× tighter rtol and
/// atol (the error is then ≈ |X(rtol) − X(rtol/100)|). The refined run writes
/// no series and keeps no energy bookkeeping.
pub fn run_with_error_estimate(spec: &ChainSpec, cfg: &RunConfig) -> Result<RunOutcome> {
    let mut out = run(spec, cfg)?;
    let (refined, factor) = match cfg.method {
        Method::Verlet { .. } => (
            Method::Verlet {
                dt_us: Some(0.5 * out.dt_us),
            },
            4.0 / 3.0,
        ),
        // First order at ω > 0: the error is about |X(dt) − X(dt/2)|.
        Method::VerletPlain { .. } => (
            Method::VerletPlain {
                dt_us: Some(0.5 * out.dt_us),
            },
            1.0,
        ),
        Method::Rk45(s) => (
            Method::Rk45(hertzchain_integrate::Rk45Settings {
                rtol: (s.rtol * 1e-2).max(1e-14),
                atol: (s.atol * 1e-2).max(1e-16),
            }),
            1.0,
        ),
        _ => return Ok(out),
    };
    let fine = run(
        spec,
        &RunConfig {
            method: refined,
            energy: false,
            series: None,
            ..cfg.clone()
        },
    )?;
    let factor = if matches!(cfg.method, Method::Verlet { .. }) && out.slide_events.is_some_and(|h| h > 0) {
        2.0
    } else {
        factor
    };
    let est = |a: Option<f64>, b: Option<f64>| Some(factor * (a? - b?).abs());
    out.t_n_err = est(out.t_n, fine.t_n);
    out.f_n_err = est(out.f_n, fine.f_n);
    Ok(out)
}
