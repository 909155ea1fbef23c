//! A sweep's grid: its axes over scene keys, the configuration that names a
//! sweep, and each point's scene.

use crate::scene::{Key, SceneDoc};
use crate::{Error, Result};
use hertzchain_integrate::Method;
use serde::{Deserialize, Serialize};

/// The values of one sweep axis: integers (grain counts, repeats, seeds)
/// or reals.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum AxisValues {
    /// Integer values.
    Int(Vec<i64>),
    /// Real values.
    Real(Vec<f64>),
}

impl AxisValues {
    /// Number of values.
    pub fn len(&self) -> usize {
        match self {
            AxisValues::Int(v) => v.len(),
            AxisValues::Real(v) => v.len(),
        }
    }
    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Value `i` as a number.
    pub fn real(&self, i: usize) -> f64 {
        match self {
            AxisValues::Int(v) => v[i] as f64,
            AxisValues::Real(v) => v[i],
        }
    }
    /// Value `i` as results.csv writes it.
    pub fn text(&self, i: usize) -> String {
        match self {
            AxisValues::Int(v) => v[i].to_string(),
            AxisValues::Real(v) => v[i].to_string(),
        }
    }
    fn toml(&self, i: usize) -> toml::Value {
        match self {
            AxisValues::Int(v) => toml::Value::Integer(v[i]),
            AxisValues::Real(v) => toml::Value::Float(v[i]),
        }
    }
}

/// One axis of a sweep: a scene key (a dotted path into the scene file,
/// `chain.taper`, `omega`, `load.force_kn`, …) and its values.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Axis {
    /// The key's full path.
    pub key: String,
    /// Its values, in grid order.
    pub values: AxisValues,
}

/// The paper's three axes keep their short names as results.csv columns
/// (and may be given by them): `grains`, `taper`, `omega`.
const SHORT_NAMES: [(&str, &str); 3] = [("chain.grains", "grains"), ("chain.taper", "taper"), ("omega", "omega")];

impl Axis {
    /// An axis on `key` (a full path, or a short name of [`SHORT_NAMES`]).
    pub fn new(key: &str, values: AxisValues) -> Axis {
        Axis {
            key: Axis::path(key).to_string(),
            values,
        }
    }
    /// The full path of `key` (itself, or the path of a short name).
    pub fn path(key: &str) -> &str {
        SHORT_NAMES
            .iter()
            .find(|(_, short)| *short == key)
            .map_or(key, |(path, _)| path)
    }
    /// Its results.csv column: the key's path (the paper's axes by their
    /// short names).
    pub fn column(&self) -> &str {
        SHORT_NAMES
            .iter()
            .find(|(path, _)| *path == self.key)
            .map_or(&self.key, |(_, short)| short)
    }
}

/// What a sweep is: a base scene, the axes that vary keys of it, and the
/// run settings. Two folders belong to the same sweep exactly when their
/// configs are equal.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepConfig {
    /// The base scene (scene-file TOML) every point starts from.
    pub scene: String,
    /// The axes, outermost first (the last varies fastest).
    pub axes: Vec<Axis>,
    /// The integrator (its settings as the checkpoint holds them: RK45's
    /// tolerances, Verlet's step).
    pub method: Method,
    /// End time of each run, µs.
    pub t_end_us: f64,
    /// The last axis holds the realisations of an ensemble (`disorder.seed`
    /// from the base scene's seed S to S + M − 1): `ensemble.csv` then
    /// summarises each point of the other axes.
    #[serde(default)]
    pub ensemble: bool,
    /// An ensemble sweep whose integrator was left to the default: its
    /// points that an ensemble run would extrapolate
    /// ([`crate::ensemble::Integration::Extrapolated`]) are computed so
    /// (so `sweep` and `run` of one ensemble give the same numbers), the
    /// others by `method`. (Kept in the checkpoint after the results.)
    #[serde(skip)]
    pub extrapolate: bool,
}

/// One grid point's paper coordinates: N, q and ω, swept or the base
/// scene's (for the paper's phase diagrams and fits).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Point {
    /// Index in the grid order.
    pub index: usize,
    /// N.
    pub grains: usize,
    /// q.
    pub taper: f64,
    /// ω.
    pub omega: f64,
}

impl SweepConfig {
    /// The paper's grid over (N, q, ω) of tapered (or inverse) SiC chains
    /// struck at 10 m/s: the base scene with the axes `chain.grains`,
    /// `chain.taper` and `omega`.
    pub fn paper(
        grains: Vec<usize>,
        taper: Vec<f64>,
        omega: Vec<f64>,
        inverse: bool,
        method: Method,
        t_end_us: f64,
    ) -> SweepConfig {
        let kind = if inverse { "inverse" } else { "tapered" };
        SweepConfig {
            scene: format!("[chain]\nkind = \"{kind}\"\ngrains = 3\ntaper = 0.0\n"),
            axes: vec![
                Axis::new("grains", AxisValues::Int(grains.iter().map(|&n| n as i64).collect())),
                Axis::new("taper", AxisValues::Real(taper)),
                Axis::new("omega", AxisValues::Real(omega)),
            ],
            method,
            t_end_us,
            ensemble: false,
            extrapolate: false,
        }
    }

    /// Turns a base scene's `[disorder] ensemble = M` into the innermost
    /// axis `disorder.seed` = S … S + M − 1 (S the scene's seed), so each
    /// realisation is a point (checkpointed, sharded and resumed like any
    /// other) and `ensemble.csv` gives the statistics per point of the other
    /// axes. A scene without an ensemble is left as it is.
    pub fn expand_ensemble(&mut self) -> Result<()> {
        let mut doc = self.doc()?;
        let Some(m) = doc.remove(&Key::parse("disorder.ensemble")?) else {
            return Ok(());
        };
        let m = m
            .as_integer()
            .filter(|&m| m >= 1)
            .ok_or_else(|| Error::InvalidSetting {
                name: "disorder.ensemble".into(),
                value: m.to_string(),
                allowed: "a number of realisations ≥ 1".into(),
            })?;
        if self.axis("disorder.seed").is_some() {
            return Err(Error::InvalidSetting {
                name: "disorder.seed".into(),
                value: "(swept)".into(),
                allowed: "a sweep with an ensemble draws its seeds S … S + M − 1 itself: sweep the seed or give \
                          `ensemble`, not both"
                    .into(),
            });
        }
        let seed = doc
            .get(&Key::parse("disorder.seed")?)
            .and_then(|v| v.as_integer())
            .unwrap_or(0);
        self.scene = doc.to_toml()?;
        self.axes
            .push(Axis::new("disorder.seed", AxisValues::Int((seed..seed + m).collect())));
        self.ensemble = true;
        Ok(())
    }

    /// Checks the sweep: axes non-empty, finite and on distinct keys, the
    /// base scene a scene without run settings or ensembles, and every
    /// value of every axis a scene (with the other axes at their first
    /// values): an unknown key, one that does not fit the chain kind or a
    /// value of the wrong type is refused with the keys that exist. A value
    /// the chain refuses (N = 1, q ≥ 1, …) fails its own points, recorded
    /// in results.csv, and not the sweep.
    pub fn validate(&self) -> Result<()> {
        let bad = |name: &str, value: String, why: String| Error::InvalidSetting {
            name: name.into(),
            value,
            allowed: why,
        };
        for (k, a) in self.axes.iter().enumerate() {
            if a.values.is_empty() {
                return Err(bad(
                    &a.key,
                    "(no values)".into(),
                    "every axis needs at least one value".into(),
                ));
            }
            if let AxisValues::Real(v) = &a.values
                && let Some(x) = v.iter().find(|x| !x.is_finite())
            {
                return Err(bad(&a.key, x.to_string(), "axis values must be finite".into()));
            }
            if self.axes[..k].iter().any(|b| b.key == a.key) {
                return Err(bad(&a.key, "(twice)".into(), "each key may be swept once".into()));
            }
        }
        if !(self.t_end_us.is_finite() && self.t_end_us > 0.0) {
            return Err(bad(
                "t_end",
                self.t_end_us.to_string(),
                "the end time must be finite and > 0 µs".into(),
            ));
        }
        let doc = self.doc()?;
        for key in ["run", "disorder.ensemble"] {
            if doc.get(&Key::parse(key)?).is_some() {
                return Err(bad(
                    "scene",
                    key.into(),
                    format!(
                        "a sweep's scene has no `{key}` left: the integrator and end time are sweep \
                         flags (an ensemble becomes the disorder.seed axis, see `SweepConfig::expand_ensemble`)"
                    ),
                ));
            }
        }
        let mut coords = vec![0; self.axes.len()];
        for (k, a) in self.axes.iter().enumerate() {
            for j in 0..a.values.len() {
                coords[k] = j;
                self.scene_at(&doc, &coords)?;
            }
            coords[k] = 0;
        }
        Ok(())
    }
    /// Number of grid points.
    pub fn len(&self) -> usize {
        self.axes.iter().map(|a| a.values.len()).product()
    }
    /// Whether the grid is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The per-axis value indices of point `index` (the last axis fastest).
    pub fn coords(&self, index: usize) -> Vec<usize> {
        let mut rest = index;
        let mut c = vec![0; self.axes.len()];
        for (k, a) in self.axes.iter().enumerate().rev() {
            c[k] = rest % a.values.len();
            rest /= a.values.len();
        }
        c
    }
    /// The axis on `key` (a path, or a short name).
    pub fn axis(&self, key: &str) -> Option<&Axis> {
        let key = Axis::path(key);
        self.axes.iter().find(|a| a.key == key)
    }
    /// The values a paper key (`grains`, `taper`, `omega`) takes: its
    /// axis's, or the one value of the base scene.
    pub fn values_of(&self, key: &str) -> Vec<f64> {
        match self.axis(key) {
            Some(a) => (0..a.values.len()).map(|i| a.values.real(i)).collect(),
            None => vec![self.base_number(key)],
        }
    }
    fn base_number(&self, key: &str) -> f64 {
        let key = Key::parse(Axis::path(key)).ok();
        self.doc().ok().and_then(|d| d.number(key.as_ref()?)).unwrap_or(0.0)
    }
    /// Whether the base scene is an inverse chain.
    pub fn is_inverse(&self) -> bool {
        let kind = Key::parse("chain.kind").ok();
        self.doc()
            .ok()
            .and_then(|d| d.get(kind.as_ref()?).and_then(|v| v.as_str().map(|s| s == "inverse")))
            .unwrap_or(false)
    }
    /// The paper coordinates of point `index`.
    pub fn point(&self, index: usize) -> Point {
        let c = self.coords(index);
        let get = |key: &str| match self.axes.iter().position(|a| a.key == key) {
            Some(k) => self.axes[k].values.real(c[k]),
            None => self.base_number(key),
        };
        Point {
            index,
            grains: get("chain.grains") as usize,
            taper: get("chain.taper"),
            omega: get("omega"),
        }
    }
    /// The base scene's document.
    pub fn doc(&self) -> Result<SceneDoc> {
        SceneDoc::parse(&self.scene)
    }
    /// `key = value` for each axis at `coords`.
    fn describe_coords(&self, coords: &[usize]) -> String {
        self.axes
            .iter()
            .zip(coords)
            .map(|(a, &j)| format!("{} = {}", a.key, a.values.text(j)))
            .collect::<Vec<_>>()
            .join(", ")
    }
    /// `key = value` for each axis at point `index`.
    pub fn describe(&self, index: usize) -> String {
        self.describe_coords(&self.coords(index))
    }
    fn scene_at(&self, doc: &SceneDoc, coords: &[usize]) -> Result<crate::scene::Scene> {
        let mut d = doc.clone();
        for (a, &j) in self.axes.iter().zip(coords) {
            d.set(&Key::parse(&a.key)?, a.values.toml(j))?;
        }
        d.into_scene().map_err(|e| {
            let why = match e {
                Error::InvalidScene { message } => message,
                other => other.to_string(),
            };
            Error::InvalidScene {
                message: format!("grid point {}: {why}", self.describe_coords(coords)),
            }
        })
    }
    /// The scene of point `index`, from the base scene's document.
    pub fn scene(&self, doc: &SceneDoc, index: usize) -> Result<crate::scene::Scene> {
        self.scene_at(doc, &self.coords(index))
    }
    /// The scene of point `index` as scene-file TOML, with the sweep's run
    /// settings as its `[run]`: `run --scene` on it repeats the point.
    pub fn scene_text(&self, index: usize) -> Result<String> {
        self.scene_text_as(index, false)
    }

    /// [`Self::scene_text`] of a point computed `extrapolated`
    /// ([`super::PointIntegration::Extrapolated`]): a one-realisation
    /// ensemble with no integrator named, which `run` extrapolates the same
    /// way (a single run does not).
    pub fn scene_text_as(&self, index: usize, extrapolated: bool) -> Result<String> {
        let mut d = self.doc()?;
        let mut set = |key: &str, v: toml::Value| d.set_str(key, v);
        for (a, &j) in self.axes.iter().zip(&self.coords(index)) {
            set(&a.key, a.values.toml(j))?;
        }
        if extrapolated {
            set("disorder.ensemble", toml::Value::Integer(1))?;
            set("run.t_end_us", toml::Value::Float(self.t_end_us))?;
            d.set_str("run.until", toml::Value::String("first-peaks".into()))?;
            return d.to_toml();
        }
        match self.method {
            Method::Rk45(r) => {
                set("run.integrator", toml::Value::String("rk45".into()))?;
                set("run.rtol", toml::Value::Float(r.rtol))?;
                set("run.atol", toml::Value::Float(r.atol))?;
            }
            Method::Verlet { dt_us } | Method::VerletPlain { dt_us } => {
                set("run.integrator", toml::Value::String(self.method.name().into()))?;
                if let Some(dt) = dt_us {
                    set("run.dt_us", toml::Value::Float(dt))?;
                }
            }
            _ => unreachable!("a method without its scene keys"),
        }
        set("run.t_end_us", toml::Value::Float(self.t_end_us))?;
        // (A driven scene's rule is "auto": a sine drive runs to t_end.)
        let driven = ["left.motion", "right.motion"]
            .iter()
            .any(|k| Key::parse(k).is_ok_and(|k| d.get(&k).is_some()))
            || d.has("force");
        let until = if driven { "auto" } else { "first-peaks" };
        d.set_str("run.until", toml::Value::String(until.into()))?;
        d.to_toml()
    }
}
