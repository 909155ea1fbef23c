//! The least-squares problem: parameters in a box (scene keys, a trigger
//! offset, amplitude scales), and the weighted residual of a scene's
//! simulated signals against the data at the data's times.

use crate::signal::{Signal, Source, source};
use crate::{Error, Result, Trace};
use hertzchain_integrate::{Method, Rk45Settings};
use hertzchain_study::scene::{RunDef, SceneDoc};
use hertzchain_study::{SeriesSpec, Until};

/// A varied scene key and its bounds.
#[derive(Clone, Debug, PartialEq)]
pub struct KeyBounds {
    /// The scene key (`material.youngs_modulus_gpa`, `dissipation.gamma`).
    pub key: String,
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
}

/// What one parameter of the fit is.
#[derive(Clone, Debug, PartialEq)]
pub enum Parameter {
    /// A scene key.
    Key(String),
    /// The trigger offset, µs: t_data = t_sim + shift.
    TimeShift,
    /// The amplitude factor of signal `i`.
    Scale(usize),
}

impl Parameter {
    /// The name the outputs give it.
    pub fn name(&self, signals: &[Signal]) -> String {
        match self {
            Parameter::Key(k) => k.clone(),
            Parameter::TimeShift => "time_shift_us".into(),
            Parameter::Scale(i) => format!("scale.{}", signals[*i].data_column),
        }
    }
}

/// The fit's problem, checked: every value it will run is known to be a
/// scene the base can take.
#[derive(Clone, Debug)]
pub struct Problem {
    pub(crate) base: SceneDoc,
    pub(crate) trace: Trace,
    pub(crate) signals: Vec<Signal>,
    /// Per signal: its data, its weight, where its series column comes
    /// from, and whether it is a rate (0 before the impact).
    pub(crate) data: Vec<(Vec<f64>, f64, Source, bool)>,
    pub(crate) params: Vec<Parameter>,
    pub(crate) lo: Vec<f64>,
    pub(crate) hi: Vec<f64>,
    /// Where each parameter starts (the base scene's value, in the box).
    pub(crate) start: Vec<f64>,
    pub(crate) rtol: f64,
    pub(crate) t_end_us: f64,
    pub(crate) series: SeriesSpec,
    /// What the checks changed or noticed, for the outputs.
    pub(crate) notes: Vec<String>,
}

/// One evaluation: the weighted residuals (signal by signal, row by row)
/// and each signal's simulated values at the data's rows (before its
/// scale).
#[derive(Clone, Debug, PartialEq)]
pub struct Evaluation {
    /// Weighted residuals, signal-major.
    pub residual: Vec<f64>,
    /// Simulated values per signal, at the data's rows.
    pub simulated: Vec<Vec<f64>>,
}

impl Evaluation {
    /// Half the sum of squares.
    pub fn cost(&self) -> f64 {
        0.5 * self.residual.iter().map(|r| r * r).sum::<f64>()
    }
}

/// Whether the base scene has key `key` as an integer (a count: not fitted).
fn integer_key(doc: &SceneDoc, key: &str) -> bool {
    matches!(doc.get_str(key), Some(toml::Value::Integer(_)))
}

impl Problem {
    /// Checks the pieces and builds the problem.
    ///
    /// # Errors
    ///
    /// [`Error::Setting`] naming the value for: no signals or parameters, a
    /// data or series column that does not exist, a weight that is not
    /// positive, a key that is not a real-valued key of the scene, bounds
    /// reversed or outside what the key allows, a Young's modulus varied on
    /// a scene that gives its material by D, an rtol outside RK45's range.
    pub fn new(
        base: SceneDoc,
        trace: Trace,
        signals: Vec<Signal>,
        keys: Vec<KeyBounds>,
        time_shift_us: Option<(f64, f64)>,
        rtol: f64,
    ) -> Result<Problem> {
        let setting = |name: &str, value: String, allowed: String| Error::Setting {
            name: name.into(),
            value,
            allowed,
        };
        if signals.is_empty() {
            return Err(setting(
                "signal",
                "none".into(),
                "at least one DATA_COLUMN=SERIES_COLUMN".into(),
            ));
        }
        if keys.is_empty() && time_shift_us.is_none() && signals.iter().all(|s| s.scale.is_none()) {
            return Err(setting(
                "vary",
                "none".into(),
                "at least one KEY=MIN:MAX, a time shift or a signal scale to fit".into(),
            ));
        }
        if !(Rk45Settings::RTOL_MIN..=1e-6).contains(&rtol) {
            return Err(setting(
                "run.rtol",
                format!("{rtol:e}"),
                "1e-14 ≤ rtol ≤ 1e-6 (the Jacobian's finite differences need a tight solver)".into(),
            ));
        }
        let scene = base.scene()?;
        let n = scene.chain.grains();
        let mut notes = Vec::new();
        let mut data = Vec::new();
        let mut series = SeriesSpec {
            path: None,
            every: 1,
            grains: vec![],
            contacts: vec![],
            sensors: vec![],
            sample_us: None,
            times: vec![],
        };
        for s in &signals {
            let values = trace.column(&s.data_column)?.to_vec();
            let (src, rate) = source(&s.series_column, n)?;
            let weight = match s.weight {
                Some(w) if w > 0.0 && w.is_finite() => w,
                Some(w) => {
                    return Err(setting(
                        "weights",
                        format!("{}={w}", s.data_column),
                        "a finite weight > 0".into(),
                    ));
                }
                None => {
                    let rms = (values.iter().map(|v| v * v).sum::<f64>() / values.len() as f64).sqrt();
                    if !(rms > 0.0) {
                        return Err(setting(
                            "signal",
                            s.data_column.clone(),
                            "a data column that is not all zeros (its RMS weights it; or give it a weight, `weights`)"
                                .into(),
                        ));
                    }
                    1.0 / rms
                }
            };
            match src {
                Source::Grain(g) => series.grains.push(g),
                Source::Contact(c) => series.contacts.push(c),
                Source::Sensor(g) => series.sensors.push(g),
            }
            data.push((values, weight, src, rate));
        }
        for v in [&mut series.grains, &mut series.contacts, &mut series.sensors] {
            v.sort_unstable();
            v.dedup();
        }
        let (mut params, mut lo, mut hi, mut start) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for k in &keys {
            check_key(&base, k)?;
            let value = base
                .get_str(&k.key)
                .and_then(|v| v.as_float().or(v.as_integer().map(|i| i as f64)));
            params.push(Parameter::Key(k.key.clone()));
            lo.push(k.lo);
            hi.push(k.hi);
            start.push(value.unwrap_or(0.5 * (k.lo + k.hi)).clamp(k.lo, k.hi));
            if value.is_none_or(|v| !(k.lo..=k.hi).contains(&v)) {
                notes.push(format!(
                    "`{}` starts at {} (the base scene's value is {})",
                    k.key,
                    start.last().unwrap(),
                    value.map_or("not set".into(), |v| v.to_string())
                ));
            }
        }
        if let Some((a, b)) = time_shift_us {
            if !(a.is_finite() && b.is_finite() && a < b) {
                return Err(setting(
                    "time-shift-us",
                    format!("{a}:{b}"),
                    "finite MIN < MAX, µs (t_data = t_sim + shift)".into(),
                ));
            }
            params.push(Parameter::TimeShift);
            lo.push(a);
            hi.push(b);
            start.push(0.0f64.clamp(a, b));
        }
        for (i, s) in signals.iter().enumerate() {
            if let Some((a, b)) = s.scale {
                if !(a.is_finite() && b.is_finite() && 0.0 < a && a < b) {
                    return Err(setting(
                        "signal-scale",
                        format!("{}={a}:{b}", s.data_column),
                        "0 < MIN < MAX".into(),
                    ));
                }
                params.push(Parameter::Scale(i));
                lo.push(a);
                hi.push(b);
                start.push(1.0f64.clamp(a, b));
            }
        }
        let rows: usize = data.iter().map(|d| d.0.len()).sum();
        if rows <= params.len() {
            return Err(setting(
                "data",
                format!("{rows} residuals for {} parameters", params.len()),
                "more data rows than fitted parameters".into(),
            ));
        }
        // The run lasts to the latest simulated time any shift in the box
        // asks for.
        let shift_lo = time_shift_us.map_or(0.0, |(a, _)| a);
        let t_last = trace.t_us.last().copied().unwrap_or(0.0) - shift_lo;
        if !(t_last > 0.0) {
            return Err(setting(
                "time-shift-us",
                format!("{shift_lo}"),
                "a shift box that leaves some data after the impact (t_data − shift > 0)".into(),
            ));
        }
        let t_end_us = t_last * (1.0 + 1e-12);
        if let Some(t) = scene.run.t_end_us
            && (t - t_end_us).abs() > 1e-9 * t
        {
            notes.push(format!(
                "every run lasts {t_end_us:.6} µs (the latest data time over the shift box), not the scene's {t} µs"
            ));
        }
        if scene.run.integrator.is_some_and(|m| !matches!(m, Method::Rk45(_))) {
            notes.push(format!(
                "the scene asks for {}; calibration runs RK45 at rtol {rtol:e}, whose dense output gives the \
                 signals at the data's times",
                scene.run.integrator.map_or("", |m| m.name())
            ));
        }
        Ok(Problem {
            base,
            trace,
            signals,
            data,
            params,
            lo,
            hi,
            start,
            rtol,
            t_end_us,
            series,
            notes,
        })
    }

    /// What the checks changed of the scene's settings or noticed (the
    /// run's end time, the integrator, a start moved into its box).
    pub fn notes(&self) -> &[String] {
        &self.notes
    }

    /// How many parameters.
    pub fn len(&self) -> usize {
        self.params.len()
    }

    /// Whether there are none (never, once built).
    pub fn is_empty(&self) -> bool {
        self.params.is_empty()
    }

    /// The residuals' count.
    pub fn residuals(&self) -> usize {
        self.data.iter().map(|d| d.0.len()).sum()
    }

    /// The parameters' names.
    pub fn names(&self) -> Vec<String> {
        self.params.iter().map(|p| p.name(&self.signals)).collect()
    }

    /// The scene at parameters `x` (the keys set; shift and scales are not
    /// scene keys), with the run settings every evaluation uses.
    pub fn scene_doc(&self, x: &[f64]) -> Result<SceneDoc> {
        let mut doc = self.base.clone();
        for (p, &v) in self.params.iter().zip(x) {
            if let Parameter::Key(k) = p {
                doc.set_str(k, toml::Value::Float(v))?;
            }
        }
        let run = [
            ("run.integrator", toml::Value::String("rk45".into())),
            ("run.rtol", toml::Value::Float(self.rtol)),
            ("run.atol", toml::Value::Float(self.rtol)),
            ("run.t_end_us", toml::Value::Float(self.t_end_us)),
            ("run.until", toml::Value::String("t-end".into())),
        ];
        for (k, v) in run {
            doc.set_str(k, v)?;
        }
        doc.remove(&hertzchain_study::scene::Key::parse("run.dt_us")?);
        Ok(doc)
    }

    /// The time shift at `x` (0 when not fitted).
    pub fn shift(&self, x: &[f64]) -> f64 {
        self.params
            .iter()
            .position(|p| *p == Parameter::TimeShift)
            .map_or(0.0, |i| x[i])
    }

    /// Signal `s`'s amplitude factor at `x` (1 when not fitted).
    pub fn scale(&self, x: &[f64], s: usize) -> f64 {
        self.params
            .iter()
            .position(|p| *p == Parameter::Scale(s))
            .map_or(1.0, |i| x[i])
    }

    /// The simulated signals at `x` at the data's times, and the weighted
    /// residuals.
    ///
    /// # Errors
    ///
    /// What the run returns (a scene the values cannot make, an
    /// integrator failure).
    pub fn evaluate(&self, x: &[f64]) -> Result<Evaluation> {
        let simulated = self.simulate(x)?;
        let mut residual = Vec::with_capacity(self.residuals());
        for (s, ((data, w, _, _), sim)) in self.data.iter().zip(&simulated).enumerate() {
            let k = self.scale(x, s);
            residual.extend(data.iter().zip(sim).map(|(d, y)| w * (k * y - d)));
        }
        if residual.iter().any(|r| !r.is_finite()) {
            return Err(Error::Run {
                message: "a simulated signal is not finite".into(),
            });
        }
        Ok(Evaluation { residual, simulated })
    }

    /// Each signal's simulated values at the data's rows: the dense output
    /// at t_sim = t_data − shift; a row before the impact (t_sim ≤ 0) is
    /// the chain at rest (its initial state, rates 0).
    pub fn simulate(&self, x: &[f64]) -> Result<Vec<Vec<f64>>> {
        let doc = self.scene_doc(x)?;
        let scene = doc.into_scene()?;
        let shift = self.shift(x);
        let t_sim: Vec<f64> = self.trace.t_us.iter().map(|t| t - shift).collect();
        // (Times ≤ 0 all read the initial state's row: one time 0.)
        let first_after = t_sim.partition_point(|&t| t <= 0.0);
        let mut times = Vec::with_capacity(t_sim.len() - first_after + 1);
        times.push(0.0);
        times.extend(t_sim[first_after..].iter().copied().filter(|&t| t > 0.0));
        times.dedup();
        let series = SeriesSpec {
            times,
            ..self.series.clone()
        };
        let mut cfg = scene.run.overlay(&RunDef::default()).to_config(Some(series), false)?;
        cfg.ratios = false;
        cfg.until = Until::TEnd;
        let out = hertzchain_study::run(&scene.chain, &cfg)?;
        if out.stop_reason.halted() {
            return Err(Error::Run {
                message: format!("the run stopped at {} µs ({:?})", out.stopped_at_us, out.stop_reason),
            });
        }
        let table = out.series.ok_or_else(|| Error::Run {
            message: "the run kept no series".into(),
        })?;
        let rows = table.rows();
        let expected = t_sim.len() - first_after + 1;
        if rows != expected {
            return Err(Error::Run {
                message: format!("the run gave {rows} samples where {expected} data times were asked"),
            });
        }
        self.signals
            .iter()
            .zip(&self.data)
            .map(|(s, (_, _, _, rate))| {
                let col = table.column(&s.series_column).ok_or_else(|| Error::Run {
                    message: format!("the series has no column `{}`", s.series_column),
                })?;
                let at_rest = if *rate { 0.0 } else { col[0] };
                Ok((0..t_sim.len())
                    .map(|i| {
                        if i < first_after {
                            at_rest
                        } else {
                            col[i - first_after + 1]
                        }
                    })
                    .collect())
            })
            .collect()
    }
}

/// Refuses a key the fit cannot vary: not in the scene's grammar, an
/// integer, a Young's modulus on a scene that gives its material by D,
/// bounds reversed or outside what the key allows.
fn check_key(base: &SceneDoc, k: &KeyBounds) -> Result<()> {
    let bad = |allowed: String| Error::Setting {
        name: "vary".into(),
        value: format!("{}={}:{}", k.key, k.lo, k.hi),
        allowed,
    };
    if !(k.lo.is_finite() && k.hi.is_finite() && k.lo < k.hi) {
        return Err(bad("finite bounds MIN < MAX".into()));
    }
    if integer_key(base, &k.key) {
        return Err(bad(format!(
            "a real-valued scene key: `{}` is a count (integer), which a least-squares fit cannot vary",
            k.key
        )));
    }
    if let Some((table, leaf)) = k.key.rsplit_once('.')
        && matches!(leaf, "youngs_modulus_gpa" | "poisson_ratio")
        && base.get_str(&format!("{table}.d_coef_mm2_per_kn")).is_some()
    {
        return Err(bad(format!(
            "a key the scene sets: [{table}] gives its elastic constant as d_coef_mm2_per_kn, so vary \
             `{table}.d_coef_mm2_per_kn` (D = 3(1 − σ²)/(2E)), or give [{table}] youngs_modulus_gpa and \
             poisson_ratio instead"
        )));
    }
    for v in [k.lo, k.hi] {
        let mut doc = base.clone();
        doc.set_str(&k.key, toml::Value::Float(v))
            .map_err(|e| bad(message(e)))?;
        let scene = doc
            .into_scene()
            .map_err(|e| bad(format!("bounds the scene key takes (at {v}: {})", message(e))))?;
        scene
            .chain
            .build()
            .map_err(|e| bad(format!("bounds the scene key takes (at {v}: {e})")))?;
    }
    Ok(())
}

/// A scene error's message without its kind's prefix.
fn message(e: hertzchain_study::Error) -> String {
    match e {
        hertzchain_study::Error::InvalidScene { message } => message,
        e => e.to_string(),
    }
}
