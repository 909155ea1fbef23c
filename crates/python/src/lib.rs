//! `hertzchain._native`: the compiled half of the Python package.
//!
//! The Python side (`python/hertzchain/__init__.py`) turns keyword
//! arguments into scene text and run settings and wraps the answers; this
//! module runs them through the same library calls as the CLI, so a run's
//! JSON is the CLI's JSON byte for byte (serde_json writes both). Work runs
//! with the GIL released on a worker thread while the calling thread checks
//! for signals every 50 ms: Ctrl-C in a notebook stops a run or a sweep
//! within about a step chunk, and raises `KeyboardInterrupt`. Bad input
//! raises `ValueError` with the library's message (the CLI's, without its
//! `error: ` prefix).

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use hertzchain_integrate::{Flow, Halt, LaneKernel, Method, Observer, Reads, StepView};
use hertzchain_study::scene::{RunDef, Scene, SceneDoc};
use hertzchain_study::sweep::{Axis, SweepConfig, SweepOptions};
use hertzchain_study::{Error, SeriesSpec};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

/// Library names for settings (scene keys, run options) and this package's
/// keyword arguments that set them: library messages name a setting in
/// backticks (`` `run.rtol` ``), raised here with the keyword (`rtol`).
const KEY_KWARGS: &[(&str, &str)] = &[
    ("run.integrator", "integrator"),
    ("run.dt_us", "dt_us"),
    ("run.rtol", "rtol"),
    ("run.atol", "atol"),
    ("run.t_end_us", "t_end_us"),
    ("run.until", "until"),
    ("run.max_steps", "max_steps"),
    ("series.sample_us", "sample_us"),
    ("series.every", "every"),
    ("series", "series"),
    ("impulse.velocity_mm_per_us", "velocity_mm_per_us"),
    ("kernel", "kernel"),
    ("resume", "resume"),
    ("force", "force"),
    ("out", "out"),
];

/// A library message in this package's keywords ([`KEY_KWARGS`]).
fn in_keywords(message: &str) -> String {
    let mut out = message.to_string();
    for (key, kw) in KEY_KWARGS {
        out = out.replace(&format!("`{key}`"), kw);
    }
    out
}

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(in_keywords(&e.to_string()))
}

/// Runs `work` on a worker thread with the GIL released; the calling thread
/// checks Python's signals meanwhile and, on one (Ctrl-C), sets the flag
/// `work` watches and re-raises the signal's exception once `work` has
/// returned.
fn interruptible<T: Send>(py: Python<'_>, work: impl FnOnce(&Arc<AtomicBool>) -> T + Send) -> PyResult<T> {
    let flag = Arc::new(AtomicBool::new(false));
    let mut signal: Option<PyErr> = None;
    let done = AtomicBool::new(false);
    let out = py.detach(|| {
        std::thread::scope(|s| {
            let caller = std::thread::current();
            let flag = &flag;
            let done = &done;
            let handle = s.spawn(move || {
                let out = work(flag);
                // Set before the wake-up, so the caller never parks again
                // after the work is over.
                done.store(true, Ordering::Release);
                caller.unpark();
                out
            });
            while !done.load(Ordering::Acquire) {
                std::thread::park_timeout(Duration::from_millis(50));
                if signal.is_none()
                    && !done.load(Ordering::Acquire)
                    && let Err(e) = Python::attach(|py| py.check_signals())
                {
                    signal = Some(e);
                    flag.store(true, Ordering::Relaxed);
                }
            }
            handle.join()
        })
    });
    match (out, signal) {
        (_, Some(e)) => Err(e),
        (Ok(v), None) => Ok(v),
        (Err(_), None) => Err(PyRuntimeError::new_err(
            "hertzchain: the worker thread panicked (a bug: please report the call that caused it)",
        )),
    }
}

/// Halts a run when the flag is set.
struct Interrupt<'f>(&'f AtomicBool);

impl Observer for Interrupt<'_> {
    fn observe(&mut self, _: &StepView<'_>) -> Flow {
        if self.0.load(Ordering::Relaxed) {
            Flow::Halt(Halt::Interrupted)
        } else {
            Flow::Continue
        }
    }
    fn substep_reads(&self) -> Reads {
        Reads::Contacts(Vec::new())
    }
}

/// Scene text from a JSON object of the scene file's tables and keys:
/// the object is read straight into a scene document and typed (the
/// scene's checks), then printed as the scene file it stands for.
#[pyfunction]
fn scene_text(json: &str) -> PyResult<String> {
    let tree: toml::Table =
        serde_json::from_str(json).map_err(|e| value_error(format!("scene: not a table of scene keys ({e})")))?;
    SceneDoc::from_table(tree)
        .and_then(|doc| doc.to_toml())
        .map_err(value_error)
}

/// The number of grains of scene text (parsing it: a scene the parser
/// refuses raises its message).
#[pyfunction]
fn scene_grains(text: &str) -> PyResult<usize> {
    Ok(Scene::parse(text).map_err(value_error)?.chain.grains())
}

/// The base scene of the paper's sweeps (tapered or inverse SiC chains).
#[pyfunction]
fn paper_scene(inverse: bool) -> String {
    SweepConfig::paper(vec![], vec![], vec![], inverse, Method::Verlet { dt_us: None }, 1.0).scene
}

/// A series in memory: column names and a (rows × columns) array.
type Table<'py> = (Vec<String>, Bound<'py, PyArray2<f64>>);

/// One run of a scene: the outcome's JSON (the CLI's `--format json`), or
/// an ensemble's for a scene with `[disorder] ensemble`, and the series
/// when asked.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (scene, run, energy, maxima, estimate_error, series, every, grains, contacts, sample_us, sensors, wave, restitution))]
fn run<'py>(
    py: Python<'py>,
    scene: &str,
    run: &str,
    energy: bool,
    maxima: bool,
    estimate_error: Option<bool>,
    series: bool,
    every: u64,
    grains: Option<Vec<usize>>,
    contacts: Vec<usize>,
    sample_us: Option<f64>,
    sensors: Vec<usize>,
    wave: Option<(usize, usize)>,
    restitution: bool,
) -> PyResult<(String, Option<Table<'py>>, Option<String>)> {
    let scene = Scene::parse(scene).map_err(value_error)?;
    let flags: RunDef = serde_json::from_str(run).map_err(|e| value_error(format!("run settings: {e}")))?;
    let n = scene.chain.grains();
    let spec = series.then(|| SeriesSpec {
        path: None,
        every,
        grains: grains.unwrap_or_else(|| (1..=n).collect()),
        contacts,
        sensors,
        sample_us,
        times: Vec::new(),
    });
    let chosen = scene.run.overlay(&flags).chooses_integrator();
    let mut cfg = scene.run.overlay(&flags).to_config(spec, energy).map_err(|e| match e {
        Error::InvalidSetting { allowed, .. } => PyValueError::new_err(in_keywords(&allowed)),
        e => value_error(e),
    })?;
    cfg.maxima = maxima;
    cfg.wave = wave;
    cfg.restitution = restitution;
    if let Some(m) = scene.ensemble {
        if series || estimate_error == Some(true) {
            return Err(value_error(
                "an ensemble ([disorder] ensemble = M) reports ratios: drop series and estimate_error",
            ));
        }
        let lanes = Some(LaneKernel::detect());
        let e = interruptible(py, |_| match chosen {
            true => hertzchain_study::ensemble::run_ensemble_on(&scene.chain, &cfg, m, lanes),
            false => hertzchain_study::ensemble::run_ensemble_default(&scene.chain, &cfg, m, lanes),
        })?
        .map_err(value_error)?;
        return Ok((serde_json::to_string(&e).map_err(value_error)?, None, None));
    }
    // (None: as the CLI's default, an RK45 run with its error estimate.)
    let (out, warning) = interruptible(py, |flag| {
        let mut watch = Interrupt(flag);
        match estimate_error {
            Some(true) => {
                hertzchain_study::run_with_error_estimate_observed(&scene.chain, &cfg, &mut watch).map(|o| (o, None))
            }
            Some(false) => hertzchain_study::run_observed(&scene.chain, &cfg, &mut watch).map(|o| (o, None)),
            None => hertzchain_study::run_checked_observed(&scene.chain, &cfg, &mut watch),
        }
    })?
    .map_err(value_error)?;
    let json = serde_json::to_string(&out).map_err(value_error)?;
    let table = match out.series {
        Some(t) => {
            let rows = t.rows();
            let array = Array2::from_shape_vec((rows, t.columns.len()), t.values).map_err(value_error)?;
            Some((t.columns, array.into_pyarray(py)))
        }
        None => None,
    };
    Ok((json, table, warning))
}

/// One compared signal: (data column, series column, weight, scale bounds).
type SignalArg = (String, String, Option<f64>, Option<(f64, f64)>);

/// A calibration's traces: (data column, data, start, best).
type TraceArg = (String, Vec<f64>, Vec<f64>, Vec<f64>);

/// A scene fitted to the trace in `data` (a CSV file): the calibration's
/// JSON (`calibration.json`), the data's times and each signal's traces;
/// the files written into `out` when given (no figure: plot the traces).
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (scene, data, time_column, signals, keys, time_shift_us, rtol, starts, scan, max_evaluations, out))]
fn calibrate(
    py: Python<'_>,
    scene: &str,
    data: PathBuf,
    time_column: &str,
    signals: Vec<SignalArg>,
    keys: Vec<(String, f64, f64)>,
    time_shift_us: Option<(f64, f64)>,
    rtol: f64,
    starts: usize,
    scan: usize,
    max_evaluations: usize,
    out: Option<PathBuf>,
) -> PyResult<(String, Vec<f64>, Vec<TraceArg>)> {
    use hertzchain_calibrate::{KeyBounds, Problem, Signal, SolverOptions, Trace};
    let base = SceneDoc::parse(scene).map_err(value_error)?;
    let trace = Trace::read(&data, time_column).map_err(value_error)?;
    let signals = signals
        .into_iter()
        .map(|(d, s, weight, scale)| Signal {
            data_column: d,
            series_column: s,
            weight,
            scale,
        })
        .collect();
    let keys = keys
        .into_iter()
        .map(|(key, lo, hi)| KeyBounds { key, lo, hi })
        .collect();
    let problem = Problem::new(base, trace, signals, keys, time_shift_us, rtol).map_err(value_error)?;
    if starts == 0 {
        return Err(value_error("starts = 0 is not allowed: give at least 1 descent"));
    }
    let options = SolverOptions {
        max_evaluations,
        scan,
        starts,
        ..SolverOptions::default()
    };
    let cal = interruptible(py, |flag| {
        hertzchain_calibrate::calibrate(&problem, options, &|_| {}, &|| flag.load(Ordering::Relaxed))
    })?
    .map_err(value_error)?;
    if let Some(dir) = out {
        hertzchain_calibrate::write_outputs(&dir, &problem, &cal, "hertzchain.calibrate(...)").map_err(value_error)?;
    }
    let json = serde_json::to_string(&cal).map_err(value_error)?;
    let traces = cal
        .traces
        .into_iter()
        .map(|t| (t.data_column, t.data, t.start, t.best))
        .collect();
    Ok((json, cal.t_us, traces))
}

/// The integrator that run settings name, refused in this package's
/// keywords.
fn method_of(flags: &RunDef) -> PyResult<Method> {
    Ok(flags
        .to_config(None, false)
        .map_err(|e| match e {
            Error::InvalidSetting { allowed, .. } => PyValueError::new_err(in_keywords(&allowed)),
            e => value_error(e),
        })?
        .method)
}

/// A design search into `out` (its checkpoint, `best.toml` and
/// `history.csv`); returns the summary as JSON: the best design, the best
/// uniform taper, the counts, the best scene's text.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (scene, vary, radius_mm, materials, objective, robust, mass_mg, length_mm, evaluations, optimizer, particles, restarts, seed, run, t_end_us, out, resume, force))]
fn optimize(
    py: Python<'_>,
    scene: &str,
    vary: Option<Vec<(String, f64, f64)>>,
    radius_mm: (f64, f64),
    materials: Vec<String>,
    objective: &str,
    robust: Vec<(String, Vec<f64>)>,
    mass_mg: Option<f64>,
    length_mm: Option<f64>,
    evaluations: usize,
    optimizer: &str,
    particles: usize,
    restarts: usize,
    seed: u64,
    run: &str,
    t_end_us: f64,
    out: PathBuf,
    resume: bool,
    force: bool,
) -> PyResult<String> {
    use hertzchain_design::{Constraint, Design, DesignConfig, Evaluation, KeyRange, Objective, Observable, Start};
    let flags: RunDef = serde_json::from_str(run).map_err(|e| value_error(format!("run settings: {e}")))?;
    let method = method_of(&flags)?;
    if matches!(method, Method::VerletPlain { .. }) {
        return Err(value_error(
            "integrator = \"verlet-plain\" is for single runs and comparisons; searches use verlet or rk45",
        ));
    }
    let variables = match vary {
        None => hertzchain_design::Variables::Radii {
            lo: radius_mm.0,
            hi: radius_mm.1,
        },
        Some(keys) => {
            hertzchain_design::Variables::Keys(keys.into_iter().map(|(key, lo, hi)| KeyRange { key, lo, hi }).collect())
        }
    };
    let constraint = match (mass_mg, length_mm) {
        (Some(_), Some(_)) => {
            return Err(value_error(
                "mass_mg and length_mm both given: a search holds one of them fixed",
            ));
        }
        (Some(m), None) => Constraint::MassMg(m),
        (None, Some(l)) => Constraint::LengthMm(l),
        (None, None) => Constraint::None,
    };
    let optimizer = hertzchain_design::Optimizer::parse(optimizer).ok_or_else(|| {
        value_error(format!(
            "optimizer = {optimizer:?} is not allowed: \"auto\" (the particle swarm), \"swarm\" or \"cmaes\""
        ))
    })?;
    let config = DesignConfig {
        base: scene.to_string(),
        variables,
        materials,
        objective: Objective::parse(objective).map_err(value_error)?,
        robust,
        constraint,
        evaluations,
        optimizer,
        particles,
        restarts,
        seed,
        method,
        t_end_us,
    };
    let design = Design::new(config).map_err(value_error)?;
    let start = if force {
        Start::Over
    } else if resume {
        Start::Resume
    } else {
        Start::New
    };
    let searched = interruptible(py, |flag| {
        let taper = hertzchain_design::best_taper(&design, 0.4);
        let seed_x = taper.as_ref().and_then(|(q, _)| design.taper_parameters(*q));
        hertzchain_design::search(&design, &out, start, seed_x, &|_, _| {}, &|| {
            flag.load(Ordering::Relaxed)
        })
        .map(|found| (taper, found))
    });
    // (On Ctrl-C the search saved its checkpoint, and the signal's
    // KeyboardInterrupt is raised.)
    let (taper, found) = searched?.map_err(value_error)?;
    let best = &found.best;
    if best.objective >= hertzchain_design::PENALTY {
        return Err(value_error(format!(
            "no design gave the objective (every one failed: {}); check the bounds and the constraint",
            best.status
        )));
    }
    let best_scene = hertzchain_design::scene_text(&design, best).map_err(value_error)?;
    let write = |name: &str, text: &str| {
        std::fs::write(out.join(name), text).map_err(|e| value_error(format!("{}: {e}", out.join(name).display())))
    };
    write("best.toml", &best_scene)?;
    hertzchain_design::write_history(&design, &found.history, &out.join("history.csv")).map_err(value_error)?;
    let summary = |e: &Evaluation| {
        let values = e.values.first().copied().unwrap_or([None; 5]);
        let mut v = serde_json::Map::new();
        for (o, x) in Observable::ALL.iter().zip(values) {
            v.insert(o.name().into(), x.into());
        }
        serde_json::json!({
            "objective": e.objective,
            "radii_mm": e.radii_mm,
            "materials": e.materials,
            "mass_mg": e.mass_mg,
            "length_mm": e.length_mm,
            "parameters": e.x,
            "values": v,
            "status": e.status.to_string(),
        })
    };
    let json = serde_json::json!({
        "objective": design.config().objective.text(),
        "parameter_names": design.parameter_names(),
        "best": summary(best),
        "taper": taper.as_ref().map(|(q, e)| serde_json::json!({"q": q, "design": summary(e)})),
        "evaluations": found.history.len(),
        "reused": found.reused,
        "best_scene": best_scene,
    });
    serde_json::to_string(&json).map_err(value_error)
}

/// A sweep into `out`; returns the summary as JSON.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (scene, axes, run, t_end_us, out, resume, force, threads, kernel))]
fn sweep(
    py: Python<'_>,
    scene: String,
    axes: &str,
    run: &str,
    t_end_us: f64,
    out: PathBuf,
    resume: bool,
    force: bool,
    threads: Option<usize>,
    kernel: &str,
) -> PyResult<String> {
    // Each axis through `Axis::new`, which knows the short names
    // (`grains`, `taper`, `omega`).
    let axes: Vec<Axis> = serde_json::from_str::<Vec<Axis>>(axes)
        .map_err(|e| value_error(format!("axes: {e}")))?
        .into_iter()
        .map(|a| Axis::new(&a.key, a.values))
        .collect();
    let flags: RunDef = serde_json::from_str(run).map_err(|e| value_error(format!("run settings: {e}")))?;
    if matches!(flags.integrator, Some(Method::VerletPlain { .. })) {
        return Err(value_error(
            "integrator = \"verlet-plain\" is for single runs and comparisons; sweeps use verlet or rk45",
        ));
    }
    let method = method_of(&flags)?;
    let mut config = SweepConfig {
        scene,
        axes,
        method,
        t_end_us,
        ensemble: false,
        extrapolate: false,
    };
    config.expand_ensemble().map_err(value_error)?;
    config.validate().map_err(value_error)?;
    // (As the command line: an ensemble left to the default integrator is
    // extrapolated where `run_scene` would extrapolate it.)
    config.extrapolate = config.ensemble && !flags.chooses_integrator();
    let lanes = match kernel {
        "auto" => Some(LaneKernel::detect()),
        "scalar" => None,
        other => {
            let k = [
                LaneKernel::Portable,
                LaneKernel::Avx2,
                LaneKernel::Avx512,
                LaneKernel::Avx512Fast,
            ]
            .into_iter()
            .find(|k| k.name() == other)
            .ok_or_else(|| {
                value_error(format!(
                    "kernel = {other:?} is not allowed: auto, scalar, portable, avx2, avx512 or avx512-fast"
                ))
            })?;
            if !k.available() {
                return Err(value_error(format!(
                    "kernel = {other:?}: this CPU does not support it (the widest it runs is {}; use auto)",
                    LaneKernel::detect().name()
                )));
            }
            Some(k)
        }
    };
    let mut info = serde_json::json!({
        "hertzchain_version": env!("CARGO_PKG_VERSION"),
        "front_end": "python",
    });
    info["lane_kernel"] = match (lanes, &config.method) {
        (Some(k), Method::Verlet { .. }) => k.name().into(),
        (Some(k), _) if config.extrapolate => k.name().into(),
        _ => "none".into(),
    };
    let summary = interruptible(py, |flag| {
        let opts = SweepOptions {
            out,
            resume,
            force,
            shard: hertzchain_study::sweep::Shard::ALL,
            checkpoint_every: Duration::from_millis(200),
            lanes,
            interrupt: Some(Arc::clone(flag)),
            threads,
        };
        hertzchain_study::sweep::run_sweep(&config, &opts, info, |_, _| {})
    })?
    .map_err(value_error)?;
    Ok(serde_json::json!({
        "computed": summary.computed,
        "reused": summary.reused,
        "failed": summary.failed,
        "wall_s": summary.wall_s,
    })
    .to_string())
}

/// T_N of the hard-sphere model: Eq. (12) at E_L = 0, Eq. (15), or the
/// inverse chain.
#[pyfunction]
fn hardsphere(grains: usize, taper: f64, loss: f64, inverse: bool) -> PyResult<f64> {
    if inverse {
        hertzchain_hardsphere::inverse(grains, taper, loss)
    } else {
        hertzchain_hardsphere::eq15(grains, taper, loss)
    }
    .map_err(value_error)
}

/// The Weibull law (Eqs. 16–17) fitted to points (q, ω, T_N); the fit's JSON.
#[pyfunction]
fn fit(taper: Vec<f64>, omega: Vec<f64>, t_n: Vec<f64>, form: &str) -> PyResult<String> {
    use hertzchain_fit::{Form, Point};
    if taper.len() != omega.len() || taper.len() != t_n.len() {
        return Err(value_error(format!(
            "taper, omega and t_n need one value per point: got {}, {} and {}",
            taper.len(),
            omega.len(),
            t_n.len()
        )));
    }
    let form = match form {
        "paper" => Form::Paper,
        "weibull" => Form::Weibull,
        "free" => Form::Free,
        other => {
            return Err(value_error(format!(
                "form = {other:?} is not allowed: paper (Eq. 17), weibull (Eq. 16, C = 3/2, E = 1) or free"
            )));
        }
    };
    let points: Vec<Point> = (0..taper.len())
        .map(|i| Point {
            taper: taper[i],
            omega: omega[i],
            t_n: t_n[i],
        })
        .collect();
    let f = hertzchain_fit::fit(&points, form).map_err(value_error)?;
    serde_json::to_string(&f).map_err(value_error)
}

/// Eq. (17) as published (N = 20), scored against points when given.
#[pyfunction]
#[pyo3(signature = (taper=None, omega=None, t_n=None))]
fn published_eq17(taper: Option<Vec<f64>>, omega: Option<Vec<f64>>, t_n: Option<Vec<f64>>) -> PyResult<String> {
    let mut f = hertzchain_fit::Fit::published_eq17();
    if let (Some(q), Some(w), Some(t)) = (taper, omega, t_n) {
        let points: Vec<_> = (0..q.len().min(w.len()).min(t.len()))
            .map(|i| hertzchain_fit::Point {
                taper: q[i],
                omega: w[i],
                t_n: t[i],
            })
            .collect();
        f.score(&points);
    }
    serde_json::to_string(&f).map_err(value_error)
}

/// A fitted law (its JSON) evaluated at (q, ω) pairs.
#[pyfunction]
fn fit_eval(fit: &str, taper: Vec<f64>, omega: Vec<f64>) -> PyResult<Vec<f64>> {
    let f: hertzchain_fit::Fit = serde_json::from_str(fit).map_err(value_error)?;
    if taper.len() != omega.len() {
        return Err(value_error("taper and omega need the same length"));
    }
    Ok(taper.iter().zip(&omega).map(|(&q, &w)| f.eval(q, w)).collect())
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(scene_text, m)?)?;
    m.add_function(wrap_pyfunction!(scene_grains, m)?)?;
    m.add_function(wrap_pyfunction!(paper_scene, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(calibrate, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(optimize, m)?)?;
    m.add_function(wrap_pyfunction!(hardsphere, m)?)?;
    m.add_function(wrap_pyfunction!(fit, m)?)?;
    m.add_function(wrap_pyfunction!(published_eq17, m)?)?;
    m.add_function(wrap_pyfunction!(fit_eval, m)?)?;
    Ok(())
}
