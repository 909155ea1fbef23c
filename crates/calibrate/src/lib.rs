//! Calibration: a scene fitted to a measured trace, with confidence
//! intervals.
//!
//! An experiment holds a chain's response against a measurement — a force
//! gauge inside a bead, a vibrometer on the last grain — and asks which
//! Young's modulus, dashpot γ, loss ω or striker speed make the simulated
//! trace lie on the measured one. This crate answers by bounded nonlinear
//! least squares:
//!
//! - **residual**: each signal's simulated values at the data's own times
//!   (RK45's dense output at t_sim = t_data − shift, the run lasting to the
//!   latest data time of the whole shift box; data before the impact
//!   compared with the chain at rest) minus the data, weighted per signal
//!   (default 1 / RMS of its data), optionally times a fitted amplitude
//!   factor per signal;
//! - **parameters**: any real-valued scene keys within bounds, a trigger
//!   offset (t_data = t_sim + shift) and the amplitude factors;
//! - **solver**: a coarse Halton scan of the box picks the starts,
//!   bounded Levenberg–Marquardt descends from each with a central-
//!   difference Jacobian (step 1e-3 of each box width, well above the
//!   noise of RK45 at the fit's rtol 1e-10), the best end wins;
//! - **uncertainty**: s² (JᵀJ)⁻¹ at the optimum (nalgebra: the small dense
//!   solves), 95 % intervals from Student's t, the correlation matrix, and
//!   the parameters the data cannot determine (a zero or near-collinear
//!   column of J, or an interval wider than the box) named as such.
//!
//! A fit of a synthetic trace recovers the scene it was made from:
//!
//! ```no_run
//! use hertzchain_calibrate::{KeyBounds, Problem, Signal, SolverOptions, Trace, calibrate};
//! use hertzchain_study::scene::SceneDoc;
//!
//! let base = SceneDoc::parse("[chain]\nkind = \"monodisperse\"\ngrains = 10\n")?;
//! let trace = Trace::read("gauge.csv".as_ref(), "t_us")?;
//! let signals = vec![Signal {
//!     data_column: "gauge_kn".into(),
//!     series_column: "sensor_kn_g5".into(),
//!     weight: None,
//!     scale: None,
//! }];
//! let keys = vec![KeyBounds { key: "impulse.velocity_mm_per_us".into(), lo: 0.005, hi: 0.02 }];
//! let problem = Problem::new(base, trace, signals, keys, Some((-5.0, 5.0)), 1e-10)?;
//! let fit = calibrate(&problem, SolverOptions::default(), &|_| {}, &|| false)?;
//! println!("{:?}", fit.parameters);
//! # Ok::<(), hertzchain_calibrate::Error>(())
//! ```

mod data;
mod output;
mod problem;
mod signal;
mod solve;
mod stats;

pub use data::Trace;
pub use output::write_outputs;
pub use problem::{Evaluation, KeyBounds, Parameter, Problem};
pub use signal::Signal;
pub use solve::{Progress, SolverOptions};

use serde::Serialize;
use std::collections::BTreeMap;

/// What went wrong.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The data file.
    #[error("{path}: {message}")]
    Data {
        /// The file.
        path: String,
        /// What is wrong with it.
        message: String,
    },
    /// A setting with a value it cannot take.
    #[error("{name} = {value} is not allowed: {allowed}")]
    Setting {
        /// The setting.
        name: String,
        /// Its value.
        value: String,
        /// What it may be.
        allowed: String,
    },
    /// The scene or a run of it.
    #[error(transparent)]
    Study(#[from] hertzchain_study::Error),
    /// A run that gave no usable signal.
    #[error("a run of the fit failed: {message}")]
    Run {
        /// Why.
        message: String,
    },
    /// Writing the outputs.
    #[error("{path}: {message}")]
    Output {
        /// The file.
        path: String,
        /// Why.
        message: String,
    },
}

/// A crate result.
pub type Result<T> = std::result::Result<T, Error>;

/// One fitted parameter.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Estimate {
    /// The best value.
    pub value: f64,
    /// Its 95 % interval (value ± t₀.₉₇₅ × standard error); the whole box
    /// where the data do not determine it.
    pub ci95: [f64; 2],
    /// Its standard error, where determined.
    pub std_err: Option<f64>,
    /// Whether the data determine it.
    pub determined: bool,
    /// Where the fit started (the base scene's value, in the box).
    pub start: f64,
    /// The box it was searched in.
    pub bounds: [f64; 2],
}

/// One signal's traces at the data's times: the data, the start's
/// simulation and the best fit's (each × its amplitude factor).
#[derive(Clone, Debug, PartialEq)]
pub struct Traces {
    /// The data column.
    pub data_column: String,
    /// The series column.
    pub series_column: String,
    /// The measured values.
    pub data: Vec<f64>,
    /// The start's simulated values.
    pub start: Vec<f64>,
    /// The best fit's simulated values.
    pub best: Vec<f64>,
}

/// How one descent ended.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StartReport {
    /// The parameters it started from.
    pub from: Vec<f64>,
    /// Where it ended.
    pub to: Vec<f64>,
    /// Its cost there (half the weighted sum of squares).
    pub cost: f64,
    /// Whether it converged.
    pub converged: bool,
    /// Its iterations.
    pub iterations: usize,
}

/// A calibration's result (`calibration.json`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Calibration {
    /// The fitted scene keys.
    pub parameters: BTreeMap<String, Estimate>,
    /// The fitted trigger offset, µs (t_data = t_sim + shift), if fitted.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub time_shift_us: Option<Estimate>,
    /// The fitted amplitude factors, by data column, if any.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub signal_scales: BTreeMap<String, Estimate>,
    /// The order of the correlation matrix's rows and columns.
    pub correlation_order: Vec<String>,
    /// Correlations of the determined parameters (null where undetermined).
    pub correlation: Vec<Vec<Option<f64>>>,
    /// RMS of the weighted residuals at the best fit.
    pub residual_rms: f64,
    /// RMS of each signal's residual in its data's units.
    pub residual_rms_by_signal: BTreeMap<String, f64>,
    /// Simulations run (scan, Jacobians, steps).
    pub evaluations: usize,
    /// Whether the best descent converged (not stopped by the budget or an
    /// interrupt).
    pub converged: bool,
    /// Whether the fit was interrupted.
    pub interrupted: bool,
    /// What to be careful of.
    pub warnings: Vec<String>,
    /// What the fit changed of the scene's settings.
    pub notes: Vec<String>,
    /// The tolerance of every run.
    pub rtol: f64,
    /// The Jacobian's difference step of each parameter, in its units.
    pub jacobian_step: BTreeMap<String, f64>,
    /// RMS of the solver's noise in the weighted residuals at the best fit
    /// (the run at rtol against one 100× tighter).
    pub solver_noise: Option<f64>,
    /// What one difference step of each parameter moves the residuals by
    /// (RMS), over the solver's noise (null where the noise is nil).
    pub jacobian_snr: BTreeMap<String, Option<f64>>,
    /// Each run's end time, µs.
    pub t_end_us: f64,
    /// The descents.
    pub starts: Vec<StartReport>,
    /// The parameters at the best fit, in `correlation_order`.
    #[serde(skip)]
    pub best: Vec<f64>,
    /// The signals' traces.
    #[serde(skip)]
    pub traces: Vec<Traces>,
    /// The data's times, µs.
    #[serde(skip)]
    pub t_us: Vec<f64>,
}

/// The problem as the solver sees it: unit coordinates.
struct Unit<'a>(&'a Problem);

impl Unit<'_> {
    fn x(&self, u: &[f64]) -> Vec<f64> {
        let p = self.0;
        u.iter()
            .enumerate()
            .map(|(j, &u)| p.lo[j] + u * (p.hi[j] - p.lo[j]))
            .collect()
    }
    fn u(&self, x: &[f64]) -> Vec<f64> {
        let p = self.0;
        x.iter()
            .enumerate()
            .map(|(j, &x)| ((x - p.lo[j]) / (p.hi[j] - p.lo[j])).clamp(0.0, 1.0))
            .collect()
    }
}

impl solve::Residuals for Unit<'_> {
    fn at(&self, u: &[f64]) -> std::result::Result<Vec<f64>, String> {
        self.0
            .evaluate(&self.x(u))
            .map(|e| e.residual)
            .map_err(|e| e.to_string())
    }
}

/// Fits `problem`: the scan, the descents, the uncertainty at the best.
/// `progress` hears of each step; `stop` is asked between evaluations (an
/// interrupt ends the fit with what it has, `interrupted` set).
///
/// # Errors
///
/// [`Error::Run`] when the base scene itself cannot be run, or no point of
/// the box could be.
pub fn calibrate(
    problem: &Problem,
    options: SolverOptions,
    progress: &(dyn Fn(Progress) + Sync),
    stop: &(dyn Fn() -> bool + Sync),
) -> Result<Calibration> {
    let p = problem.len();
    let unit = Unit(problem);
    let start_x = problem.start.clone();
    // The start's traces (an error here is the scene's own: say it).
    let start_eval = problem.evaluate(&start_x)?;
    let options = SolverOptions {
        scan: if options.scan == 0 {
            (8 * p).clamp(8, 64)
        } else {
            options.scan
        },
        ..options
    };
    let solver = solve::Solver {
        problem: &unit,
        options,
        evaluations: 1.into(),
        stop,
    };
    let scanned = solver.scan(&unit.u(&start_x), start_eval.residual.clone());
    let best_scan = scanned.first().ok_or_else(|| Error::Run {
        message: "the scan ran no point".into(),
    })?;
    progress(Progress::Scanned {
        points: scanned.len(),
        best_cost: best_scan.2,
    });
    let mut descents: Vec<(Vec<f64>, solve::Descent)> = Vec::new();
    for (k, (u, r, _)) in scanned.iter().take(options.starts.max(1)).enumerate() {
        if stop() {
            break;
        }
        let d = solver.descend(k + 1, u.clone(), r.clone(), progress);
        descents.push((u.clone(), d));
    }
    let interrupted = stop();
    // (An interrupt before any descent: the scan's best.)
    let best = descents
        .iter()
        .map(|(_, d)| d.clone())
        .min_by(|a, b| a.cost.total_cmp(&b.cost))
        .unwrap_or_else(|| solve::Descent {
            u: best_scan.0.clone(),
            residual: best_scan.1.clone(),
            cost: best_scan.2,
            converged: false,
            iterations: 0,
        });
    let x = unit.x(&best.u);
    let widths: Vec<f64> = (0..p).map(|j| problem.hi[j] - problem.lo[j]).collect();
    let jac_u = solver
        .jacobian(&best.u, &best.residual)
        .map_err(|message| Error::Run { message })?;
    let jac = nalgebra::DMatrix::from_fn(jac_u.nrows(), p, |i, j| jac_u[(i, j)] / widths[j]);
    let unc = stats::uncertainty(&jac, &best.residual, &widths);
    // The solver's noise in the residuals (the best point rerun 100×
    // tighter), against what one difference step of each parameter moves
    // them by: the step must stand well above the noise.
    let tight = Problem {
        rtol: (problem.rtol * 1e-2).max(1e-14),
        ..problem.clone()
    };
    let noise = tight.evaluate(&x).ok().map(|e| {
        let n = e.residual.len() as f64;
        (e.residual
            .iter()
            .zip(&best.residual)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            / n)
            .sqrt()
    });
    let names = problem.names();
    let mut warnings = Vec::new();
    let m_rows = jac_u.nrows() as f64;
    let step_effect: Vec<f64> = (0..p)
        .map(|j| options.fd_step * (jac_u.column(j).norm_squared() / m_rows).sqrt())
        .collect();
    let jacobian_snr: BTreeMap<String, Option<f64>> = names
        .iter()
        .zip(&step_effect)
        .map(|(n, e)| (n.clone(), noise.filter(|&z| z > 0.0).map(|z| e / z)))
        .collect();
    for (j, n) in names.iter().enumerate() {
        if let Some(Some(snr)) = jacobian_snr.get(n)
            && unc.determined[j]
            && *snr < 100.0
        {
            warnings.push(format!(
                "`{n}`: one difference step moves the residuals only {snr:.1}× the solver's noise: tighten \
                 `run.rtol`"
            ));
        }
    }
    let mut parameters = BTreeMap::new();
    let mut time_shift_us = None;
    let mut signal_scales = BTreeMap::new();
    for (j, param) in problem.params.iter().enumerate() {
        let (lo, hi) = (problem.lo[j], problem.hi[j]);
        let ci95 = match unc.std_err[j] {
            Some(e) if unc.determined[j] => [x[j] - unc.t_quantile * e, x[j] + unc.t_quantile * e],
            _ => [lo, hi],
        };
        if !unc.determined[j] {
            warnings.push(format!(
                "`{}` is not determined by the data: its effect on the residual is nil, or the same as other \
                 parameters' (its interval is the whole box)",
                names[j]
            ));
        } else if best.u[j] <= 0.0 || best.u[j] >= 1.0 {
            warnings.push(format!(
                "`{}` ends on its bound {}: the best value may lie outside the box",
                names[j], x[j]
            ));
        }
        let est = Estimate {
            value: x[j],
            ci95,
            std_err: unc.std_err[j],
            determined: unc.determined[j],
            start: start_x[j],
            bounds: [lo, hi],
        };
        match param {
            Parameter::Key(k) => {
                parameters.insert(k.clone(), est);
            }
            Parameter::TimeShift => time_shift_us = Some(est),
            Parameter::Scale(s) => {
                signal_scales.insert(problem.signals[*s].data_column.clone(), est);
            }
        }
    }
    if !best.converged {
        warnings.push(if interrupted {
            "interrupted: the values are the best found so far, not converged".into()
        } else {
            format!(
                "not converged within {} evaluations: raise the budget (`max_evaluations`)",
                options.max_evaluations
            )
        });
    }
    if unc.condition > 1e8 && unc.determined.iter().all(|d| *d) {
        warnings.push(format!(
            "the parameters are strongly correlated (condition number {:.1e}): their intervals are wide",
            unc.condition
        ));
    }
    let best_eval = problem.evaluate(&x)?;
    let mut traces = Vec::new();
    let mut rms_by_signal = BTreeMap::new();
    for (s, sig) in problem.signals.iter().enumerate() {
        let data = problem.data[s].0.clone();
        let (k0, k1) = (problem.scale(&start_x, s), problem.scale(&x, s));
        let start: Vec<f64> = start_eval.simulated[s].iter().map(|y| k0 * y).collect();
        let best: Vec<f64> = best_eval.simulated[s].iter().map(|y| k1 * y).collect();
        let rms = (data.iter().zip(&best).map(|(d, y)| (y - d) * (y - d)).sum::<f64>() / data.len() as f64).sqrt();
        rms_by_signal.insert(sig.data_column.clone(), rms);
        traces.push(Traces {
            data_column: sig.data_column.clone(),
            series_column: sig.series_column.clone(),
            data,
            start,
            best,
        });
    }
    let m = best_eval.residual.len() as f64;
    Ok(Calibration {
        parameters,
        time_shift_us,
        signal_scales,
        correlation_order: names.clone(),
        correlation: unc.correlation,
        residual_rms: (2.0 * best_eval.cost() / m).sqrt(),
        residual_rms_by_signal: rms_by_signal,
        evaluations: solver.evaluations.load(std::sync::atomic::Ordering::Relaxed),
        converged: best.converged && !interrupted,
        interrupted,
        warnings,
        notes: problem.notes.clone(),
        rtol: problem.rtol,
        jacobian_step: names
            .iter()
            .zip(&widths)
            .map(|(n, w)| (n.clone(), options.fd_step * w))
            .collect(),
        solver_noise: noise,
        jacobian_snr,
        t_end_us: problem.t_end_us,
        starts: descents
            .iter()
            .map(|(from, d)| StartReport {
                from: unit.x(from),
                to: unit.x(&d.u),
                cost: d.cost,
                converged: d.converged,
                iterations: d.iterations,
            })
            .collect(),
        best: x,
        traces,
        t_us: problem.trace.t_us.clone(),
    })
}
