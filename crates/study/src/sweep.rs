//! Sweeps: a grid over any keys of a scene (the paper's (N, q, ω) among
//! them) run in parallel, checkpointed atomically, resumable, shardable and
//! mergeable.
//!
//! Grid points are numbered in a fixed order (the first axis outermost, the
//! last fastest), so results never depend on the thread count or on the
//! order in which points finish; `results.csv` is written from the full, ordered
//! result table and is byte-identical however the sweep was run (in one go,
//! killed and resumed, or in shards merged afterwards).

use std::fs;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant, SystemTime};

use hertzchain_core::ChainSpec;
use hertzchain_integrate::{LaneKernel, Method};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::{Error, Result, RunConfig, run};

/// File names inside a sweep folder.
pub const RESULTS: &str = "results.csv";
/// Metadata file.
pub const METADATA: &str = "metadata.json";
/// Checkpoint file (bincode).
pub const CHECKPOINT: &str = "checkpoint.bin";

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
        }
    }

    /// Turns a base scene's `[disorder] ensemble = M` into the innermost
    /// axis `disorder.seed` = S … S + M − 1 (S the scene's seed), so each
    /// realisation is a point (checkpointed, sharded and resumed like any
    /// other) and `ensemble.csv` gives the statistics per point of the other
    /// axes. A scene without an ensemble is left as it is.
    pub fn expand_ensemble(&mut self) -> Result<()> {
        let mut tree = self.tree()?;
        let Some(disorder) = tree.get_mut("disorder").and_then(|d| d.as_table_mut()) else {
            return Ok(());
        };
        let Some(m) = disorder.remove("ensemble") else {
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
        let seed = disorder.get("seed").and_then(|v| v.as_integer()).unwrap_or(0);
        self.scene = toml::to_string(&tree).map_err(|e| Error::InvalidScene { message: e.to_string() })?;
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
        let tree = self.tree()?;
        for key in ["run", "disorder.ensemble"] {
            if crate::scene::get_key(&tree, key).is_some() {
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
                self.scene_at(&tree, &coords)?;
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
        let path = Axis::path(key);
        self.tree()
            .ok()
            .and_then(|t| {
                crate::scene::get_key(&t, path).and_then(|v| v.as_float().or(v.as_integer().map(|i| i as f64)))
            })
            .unwrap_or(0.0)
    }
    /// Whether the base scene is an inverse chain.
    pub fn is_inverse(&self) -> bool {
        self.tree()
            .ok()
            .and_then(|t| crate::scene::get_key(&t, "chain.kind").and_then(|v| v.as_str().map(|s| s == "inverse")))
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
    /// The base scene's value tree.
    pub fn tree(&self) -> Result<toml::Table> {
        crate::scene::Scene::parse_tree(&self.scene)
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
    fn scene_at(&self, tree: &toml::Table, coords: &[usize]) -> Result<crate::scene::Scene> {
        let mut t = tree.clone();
        for (a, &j) in self.axes.iter().zip(coords) {
            crate::scene::set_key(&mut t, &a.key, a.values.toml(j))
                .map_err(|message| Error::InvalidScene { message })?;
        }
        crate::scene::Scene::from_tree(t).map_err(|e| {
            let why = match e {
                Error::InvalidScene { message } => message,
                other => other.to_string(),
            };
            Error::InvalidScene {
                message: format!("grid point {}: {why}", self.describe_coords(coords)),
            }
        })
    }
    /// The scene of point `index`, from the base scene's `tree`.
    pub fn scene(&self, tree: &toml::Table, index: usize) -> Result<crate::scene::Scene> {
        self.scene_at(tree, &self.coords(index))
    }
    /// The scene of point `index` as scene-file TOML, with the sweep's run
    /// settings as its `[run]`: `run --scene` on it repeats the point.
    pub fn scene_text(&self, index: usize) -> Result<String> {
        let mut t = self.tree()?;
        let mut set = |key: &str, v: toml::Value| {
            crate::scene::set_key(&mut t, key, v).map_err(|message| Error::InvalidScene { message })
        };
        for (a, &j) in self.axes.iter().zip(&self.coords(index)) {
            set(&a.key, a.values.toml(j))?;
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
        let driven = ["left", "right"]
            .iter()
            .any(|e| t.get(*e).and_then(|v| v.get("motion")).is_some())
            || t.contains_key("force");
        let until = if driven { "auto" } else { "first-peaks" };
        crate::scene::set_key(&mut t, "run.until", toml::Value::String(until.into()))
            .map_err(|message| Error::InvalidScene { message })?;
        toml::to_string(&t).map_err(|e| Error::InvalidScene { message: e.to_string() })
    }
}

/// The result of one grid point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PointResult {
    /// Index in the grid order.
    pub index: usize,
    /// T_N, if found.
    pub t_n: Option<f64>,
    /// F_N, if found.
    pub f_n: Option<f64>,
    /// F_N from the compression maxima ([`crate::RunOutcome::f_n_compression`]).
    pub f_n_compression: Option<f64>,
    /// The caveat on T_N, if any.
    pub t_n_flag: Option<crate::PeakFlag>,
    /// The caveat on F_N, if any.
    pub f_n_flag: Option<crate::PeakFlag>,
    /// Time of T_out, µs.
    pub t_out_time_us: Option<f64>,
    /// Time of F_in, µs.
    pub f_in_time_us: Option<f64>,
    /// Time of F_out, µs.
    pub f_out_time_us: Option<f64>,
    /// Steps taken.
    pub steps: u64,
    /// Step (last step for RK45), µs.
    pub dt_us: f64,
    /// The transmission of a sine wall drive
    /// ([`crate::observe::Transmission::ratio`]), if the scene has one.
    pub transmission: Option<f64>,
    /// Whether the point gave its ratios, and if not why.
    pub status: PointStatus,
}

/// What became of one grid point (the `status` column of results.csv).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub enum PointStatus {
    /// T_N and F_N were found ("ok").
    Ok,
    /// The run ended before a first peak.
    NoFirstPeak {
        /// The end time, µs.
        t_end_us: f64,
    },
    /// The chain was refused or the run stopped with an error.
    Failed {
        /// The error's message.
        error: String,
    },
}

impl PointStatus {
    /// Whether the point gave its ratios.
    pub fn is_ok(&self) -> bool {
        matches!(self, PointStatus::Ok)
    }
}

impl std::fmt::Display for PointStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PointStatus::Ok => f.write_str("ok"),
            PointStatus::NoFirstPeak { t_end_us } => write!(f, "no first peak before t_end = {t_end_us} µs"),
            PointStatus::Failed { error } => write!(f, "error: {error}"),
        }
    }
}

/// Which part of the grid this process runs: points with
/// `index % count == shard`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// This shard, 0 ≤ shard < count.
    pub shard: usize,
    /// Number of shards.
    pub count: usize,
}

impl Shard {
    /// The whole grid.
    pub const ALL: Shard = Shard { shard: 0, count: 1 };
    /// Parses "K/M" with 0 ≤ K < M.
    pub fn parse(s: &str) -> Result<Shard> {
        let err = |why: &str| Error::InvalidSetting {
            name: "shard".into(),
            value: s.into(),
            allowed: why.into(),
        };
        let (k, m) = s.split_once('/').ok_or_else(|| err("write K/M, e.g. 0/4"))?;
        let k: usize = k.trim().parse().map_err(|_| err("K and M are whole numbers"))?;
        let m: usize = m.trim().parse().map_err(|_| err("K and M are whole numbers"))?;
        if m == 0 || k >= m {
            return Err(err("0 ≤ K < M (shards are numbered from 0)"));
        }
        Ok(Shard { shard: k, count: m })
    }
    /// Whether this shard runs `index`.
    pub fn owns(&self, index: usize) -> bool {
        index % self.count == self.shard
    }
}

/// The checkpoint: the config, the shard and every finished point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// Format version.
    pub version: u32,
    /// The sweep.
    pub config: SweepConfig,
    /// The part of the grid this folder holds.
    pub shard: Shard,
    /// Results by grid index (None: not yet computed or not in this shard).
    pub results: Vec<Option<PointResult>>,
}

const CHECKPOINT_VERSION: u32 = 4;

fn io_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Output {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Writes `bytes` to `path` atomically and durably: a temporary file in the
/// same folder, synced, then renamed over `path`.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    replace(path, bytes, true)
}

/// Writes a file derived from the checkpoint (results.csv, ensemble.csv,
/// metadata.json) atomically but without waiting for the disk: a reader
/// sees the old file or the new one, never a part. The checkpoint is the
/// durable record; should a power loss take a derived file, `--resume`
/// writes it again from the checkpoint at once.
fn write_derived(path: &Path, bytes: &[u8]) -> Result<()> {
    replace(path, bytes, false)
}

fn replace(path: &Path, bytes: &[u8], sync: bool) -> Result<()> {
    let tmp = path.with_extension("tmp");
    {
        let mut f = fs::File::create(&tmp).map_err(|e| io_err(&tmp, e))?;
        f.write_all(bytes).map_err(|e| io_err(&tmp, e))?;
        if sync {
            f.sync_all().map_err(|e| io_err(&tmp, e))?;
        }
    }
    fs::rename(&tmp, path).map_err(|e| io_err(path, e))
}

impl Checkpoint {
    fn new(config: SweepConfig, shard: Shard) -> Self {
        let n = config.len();
        Checkpoint {
            version: CHECKPOINT_VERSION,
            config,
            shard,
            results: vec![None; n],
        }
    }

    /// Saves atomically.
    pub fn save(&self, dir: &Path) -> Result<()> {
        let bytes = bincode::serde::encode_to_vec(self, bincode::config::standard())
            .map_err(|e| io_err(&dir.join(CHECKPOINT), e))?;
        write_atomic(&dir.join(CHECKPOINT), &bytes)
    }

    /// Loads the checkpoint of a sweep folder, if there is one.
    pub fn load(dir: &Path) -> Result<Option<Checkpoint>> {
        let path = dir.join(CHECKPOINT);
        let bytes = match fs::read(&path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(io_err(&path, e)),
        };
        let corrupt = |why: String| Error::InvalidSetting {
            name: "checkpoint".into(),
            value: path.display().to_string(),
            allowed: format!(
                "the checkpoint is corrupt or truncated ({why}); it was not used. Delete it, or run \
                 again with `force` to start the sweep over"
            ),
        };
        // The version comes first: a checkpoint of another format version
        // is named as such, not as corrupt.
        if let Ok((v, _)) = bincode::serde::decode_from_slice::<u32, _>(&bytes, bincode::config::standard())
            && v != CHECKPOINT_VERSION
            && v < 100
        {
            return Err(Error::InvalidSetting {
                name: "checkpoint".into(),
                value: path.display().to_string(),
                allowed: format!(
                    "the checkpoint has format version {v} and this hertzchain reads version {CHECKPOINT_VERSION} \
                     (version 3 sweeps any scene key); rerun the sweep into a new folder, or with `force`"
                ),
            });
        }
        let (c, used): (Checkpoint, usize) = bincode::serde::decode_from_slice(&bytes, bincode::config::standard())
            .map_err(|e| corrupt(e.to_string()))?;
        if used != bytes.len() || c.version != CHECKPOINT_VERSION || c.results.len() != c.config.len() {
            return Err(corrupt("unexpected length or version".into()));
        }
        Ok(Some(c))
    }

    /// Indices this folder should hold that are still missing.
    pub fn missing(&self) -> Vec<usize> {
        (0..self.results.len())
            .filter(|&i| self.shard.owns(i) && self.results[i].is_none())
            .collect()
    }
}

/// How to run a sweep.
#[derive(Clone, Debug)]
pub struct SweepOptions {
    /// Output folder.
    pub out: PathBuf,
    /// Continue a matching sweep found in `out`.
    pub resume: bool,
    /// Start over even if `out` holds another sweep.
    pub force: bool,
    /// The part of the grid to run.
    pub shard: Shard,
    /// Minimum time between checkpoints.
    pub checkpoint_every: Duration,
    /// Verlet sweeps: step chains in SIMD lanes on this kernel
    /// ([`crate::batch`], bit-identical results); `None` runs chains one
    /// by one.
    pub lanes: Option<LaneKernel>,
    /// Set from elsewhere (a signal, a notebook's Ctrl-C) to stop soon:
    /// points not yet started are skipped, the checkpoint keeps what was
    /// done and the call returns [`Error::Interrupted`]; `None` never
    /// stops.
    pub interrupt: Option<Arc<AtomicBool>>,
    /// Worker threads of a pool of the sweep's own; `None` uses rayon's
    /// global pool (all cores unless configured).
    pub threads: Option<usize>,
}

/// What a finished sweep reports.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepSummary {
    /// Points computed by this call.
    pub computed: usize,
    /// Points already in the checkpoint.
    pub reused: usize,
    /// Points that failed (recorded with their error).
    pub failed: usize,
    /// Wall time of this call, s.
    pub wall_s: f64,
}

fn compute(config: &SweepConfig, tree: &toml::Table, index: usize) -> PointResult {
    let cfg = RunConfig {
        method: config.method,
        t_end_us: config.t_end_us,
        ..RunConfig::default()
    };
    let r = config.scene(tree, index).and_then(|s| run(&s.chain, &cfg));
    point_result(config, index, r)
}

/// Chains per lane-batched task: enough to keep the lanes full, few enough
/// to balance the threads.
const BATCH_CHAINS: usize = 4 * hertzchain_integrate::LANES;

fn compute_batch(
    config: &SweepConfig,
    tree: &toml::Table,
    indices: &[usize],
    kernel: LaneKernel,
    mut send: impl FnMut(PointResult),
) {
    let Method::Verlet { dt_us } = config.method else {
        unreachable!("lane batches run Verlet sweeps only");
    };
    let mut specs: Vec<ChainSpec> = Vec::with_capacity(indices.len());
    let mut at = Vec::with_capacity(indices.len());
    for &i in indices {
        match config.scene(tree, i) {
            Ok(s) => {
                specs.push(s.chain);
                at.push(i);
            }
            Err(e) => send(point_result(config, i, Err(e))),
        }
    }
    crate::batch::run_verlet_batch(&specs, dt_us, config.t_end_us, kernel, |k, r| {
        send(point_result(config, at[k], r));
    });
}

/// Where the workers file finished points: the checkpoint, the count, the
/// periodic save and the caller's progress callback.
struct Sink<'a, P> {
    ckpt: Checkpoint,
    done: usize,
    total: usize,
    last_save: Instant,
    every: Duration,
    out: &'a Path,
    save_error: Option<Error>,
    progress: P,
}

impl<P: FnMut(usize, usize)> Sink<'_, P> {
    fn file(&mut self, r: PointResult) {
        let i = r.index;
        self.ckpt.results[i] = Some(r);
        self.done += 1;
        (self.progress)(self.done, self.total);
        if self.last_save.elapsed() >= self.every {
            if let Err(e) = self.ckpt.save(self.out) {
                self.save_error.get_or_insert(e);
            }
            self.last_save = Instant::now();
        }
    }
}

/// The points in the order to start them: most grains first (a run's cost
/// grows with its grain count), grid order among equals. A point whose
/// scene fails counts as free (it fails at once when run).
fn longest_first(config: &SweepConfig, tree: &toml::Table, pending: &[usize]) -> Vec<usize> {
    let grains: Vec<usize> = pending
        .par_iter()
        .map(|&i| config.scene(tree, i).map_or(0, |s| s.chain.grains()))
        .collect();
    let mut order: Vec<usize> = (0..pending.len()).collect();
    order.sort_by_key(|&k| std::cmp::Reverse(grains[k]));
    order.into_iter().map(|k| pending[k]).collect()
}

fn point_result(config: &SweepConfig, index: usize, r: Result<crate::RunOutcome>) -> PointResult {
    match r {
        Ok(o) => {
            let transmission = o.transmission.and_then(|t| t.ratio);
            let status = if (o.t_n.is_some() && o.f_n.is_some()) || transmission.is_some() {
                PointStatus::Ok
            } else {
                PointStatus::NoFirstPeak {
                    t_end_us: config.t_end_us,
                }
            };
            PointResult {
                index,
                t_n: o.t_n,
                f_n: o.f_n,
                f_n_compression: o.f_n_compression,
                t_n_flag: o.t_n_flag,
                f_n_flag: o.f_n_flag,
                t_out_time_us: o.t_out_time_us,
                f_in_time_us: o.f_in_time_us,
                f_out_time_us: o.f_out_time_us,
                steps: o.steps,
                dt_us: o.dt_us,
                transmission,
                status,
            }
        }
        Err(e) => PointResult {
            index,
            t_n: None,
            f_n: None,
            f_n_compression: None,
            t_n_flag: None,
            f_n_flag: None,
            t_out_time_us: None,
            f_in_time_us: None,
            f_out_time_us: None,
            steps: 0,
            dt_us: 0.0,
            transmission: None,
            status: PointStatus::Failed { error: e.to_string() },
        },
    }
}

/// Runs (or resumes) a sweep into `opts.out`. `progress(done, total)` is
/// called as points finish.
pub fn run_sweep(
    config: &SweepConfig,
    opts: &SweepOptions,
    metadata_extra: serde_json::Value,
    mut progress: impl FnMut(usize, usize) + Send,
) -> Result<SweepSummary> {
    config.validate()?;
    let start = Instant::now();
    let started = SystemTime::now();
    fs::create_dir_all(&opts.out).map_err(|e| io_err(&opts.out, e))?;
    let existing = if opts.force { None } else { Checkpoint::load(&opts.out)? };
    let ckpt = match existing {
        Some(c) if c.config == *config && c.shard == opts.shard => {
            if !opts.resume {
                return Err(Error::InvalidSetting {
                    name: "out".into(),
                    value: opts.out.display().to_string(),
                    allowed: "this folder already holds this sweep: add `resume` to continue it, or \
                              `force` to start over"
                        .into(),
                });
            }
            c
        }
        Some(_) => {
            return Err(Error::InvalidSetting {
                name: "out".into(),
                value: opts.out.display().to_string(),
                allowed: "this folder holds a different sweep (other axes, settings or shard); use \
                          another folder, or `force` to overwrite it"
                    .into(),
            });
        }
        None => Checkpoint::new(config.clone(), opts.shard),
    };
    let pending = ckpt.missing();
    let owned = (0..config.len()).filter(|&i| opts.shard.owns(i)).count();
    let reused = owned - pending.len();
    // A folder taken over with --force drops the other sweep's files at
    // once, so that an interrupted run never leaves its checkpoint beside
    // another sweep's results. This sweep's first checkpoint is the first
    // periodic one (or the last); a resumed one is on disk already.
    if opts.force {
        for name in [CHECKPOINT, RESULTS, ENSEMBLE, METADATA] {
            let path = opts.out.join(name);
            match fs::remove_file(&path) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(io_err(&path, e)),
                _ => {}
            }
        }
    }
    progress(reused, owned);
    let tree = config.tree()?;
    let pool = match opts.threads {
        Some(0) => {
            return Err(Error::InvalidSetting {
                name: "threads".into(),
                value: "0".into(),
                allowed: "give at least one thread".into(),
            });
        }
        Some(t) => Some(
            rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .build()
                .map_err(|e| Error::InvalidSetting {
                    name: "threads".into(),
                    value: t.to_string(),
                    allowed: format!("a pool of that size could not start: {e}"),
                })?,
        ),
        None => None,
    };
    // The workers file their own results: the calling thread sleeps until
    // the pool is done instead of waking (and taking a core from a worker)
    // for every point.
    let sink = Mutex::new(Sink {
        ckpt,
        done: reused,
        total: owned,
        last_save: Instant::now(),
        every: opts.checkpoint_every,
        out: &opts.out,
        save_error: None,
        progress,
    });
    let file = |r: PointResult| sink.lock().unwrap_or_else(PoisonError::into_inner).file(r);
    let stop = opts.interrupt.clone();
    let stopped = move || stop.as_ref().is_some_and(|f| f.load(Ordering::Relaxed));
    let lanes = opts.lanes.filter(|_| matches!(config.method, Method::Verlet { .. }));
    let tree = &tree;
    let work = || match lanes {
        Some(kernel) => pending.par_chunks(BATCH_CHAINS).for_each(|chunk| {
            if !stopped() {
                compute_batch(config, tree, chunk, kernel, file);
            }
        }),
        None => {
            // Longest chains first, each worker taking the next point as it
            // frees: the last points to finish are the short ones, so the
            // cores stay busy to the end.
            let order = longest_first(config, tree, &pending);
            let next = AtomicUsize::new(0);
            rayon::broadcast(|_| {
                while !stopped() {
                    let Some(&i) = order.get(next.fetch_add(1, Ordering::Relaxed)) else {
                        break;
                    };
                    file(compute(config, tree, i));
                }
            });
        }
    };
    match pool {
        Some(p) => p.install(work),
        None => work(),
    }
    let Sink {
        ckpt, done, save_error, ..
    } = sink.into_inner().unwrap_or_else(PoisonError::into_inner);
    if let Some(e) = save_error {
        return Err(e);
    }
    ckpt.save(&opts.out)?;
    if done < owned {
        return Err(Error::Interrupted { done, total: owned });
    }
    write_results(&ckpt, &opts.out)?;
    let failed = ckpt.results.iter().flatten().filter(|r| !r.status.is_ok()).count();
    let wall_s = start.elapsed().as_secs_f64();
    write_metadata(&ckpt, &opts.out, started, wall_s, metadata_extra)?;
    Ok(SweepSummary {
        computed: pending.len(),
        reused,
        failed,
        wall_s,
    })
}

fn fmt_opt(x: Option<f64>) -> String {
    x.map_or(String::new(), |v| v.to_string())
}

/// Writes `results.csv` for the points the checkpoint holds, in grid order.
pub fn write_results(ckpt: &Checkpoint, dir: &Path) -> Result<()> {
    let path = dir.join(RESULTS);
    let mut w = csv::Writer::from_writer(Vec::new());
    let outputs = [
        "t_n",
        "f_n",
        "f_n_compression",
        "t_out_time_us",
        "f_in_time_us",
        "f_out_time_us",
        "steps",
        "dt_us",
        "t_n_flag",
        "f_n_flag",
        "status",
    ];
    let axes = &ckpt.config.axes;
    // A sweep of driven scenes has a transmission column too.
    let transmission = ckpt.results.iter().flatten().any(|r| r.transmission.is_some());
    let header = axes
        .iter()
        .map(|a| a.column())
        .chain(outputs)
        .chain(transmission.then_some("transmission"));
    w.write_record(header).map_err(|e| io_err(&path, e))?;
    for r in ckpt.results.iter().flatten() {
        let c = ckpt.config.coords(r.index);
        let coords = axes.iter().zip(&c).map(|(a, &j)| a.values.text(j));
        let extra = transmission.then(|| fmt_opt(r.transmission));
        w.write_record(
            coords
                .chain([
                    fmt_opt(r.t_n),
                    fmt_opt(r.f_n),
                    fmt_opt(r.f_n_compression),
                    fmt_opt(r.t_out_time_us),
                    fmt_opt(r.f_in_time_us),
                    fmt_opt(r.f_out_time_us),
                    r.steps.to_string(),
                    r.dt_us.to_string(),
                    r.t_n_flag.map_or(String::new(), |f| f.to_string()),
                    r.f_n_flag.map_or(String::new(), |f| f.to_string()),
                    r.status.to_string(),
                ])
                .chain(extra),
        )
        .map_err(|e| io_err(&path, e))?;
    }
    let bytes = w.into_inner().map_err(|e| io_err(&path, e))?;
    write_derived(&path, &bytes)?;
    if ckpt.config.ensemble {
        write_ensemble(ckpt, dir)?;
    }
    Ok(())
}

/// File of an ensemble sweep's statistics.
pub const ENSEMBLE: &str = "ensemble.csv";

/// Writes `ensemble.csv`: per point of the axes before the realisations,
/// the statistics ([`crate::ensemble::Stats`]) of T_N and F_N over the
/// realisations that gave them, for the points whose realisations are all
/// in the folder.
fn write_ensemble(ckpt: &Checkpoint, dir: &Path) -> Result<()> {
    use crate::ensemble::Stats;
    let path = dir.join(ENSEMBLE);
    let axes = &ckpt.config.axes;
    let m = axes.last().map_or(1, |a| a.values.len());
    let outer = &axes[..axes.len().saturating_sub(1)];
    let mut w = csv::Writer::from_writer(Vec::new());
    let stats = ["count", "mean", "sd", "se", "q05", "q50", "q95"];
    let header = outer.iter().map(|a| a.column().to_string()).chain(
        ["t_n", "f_n"]
            .iter()
            .flat_map(|r| stats.iter().map(move |s| format!("{r}_{s}"))),
    );
    w.write_record(header.chain(["failed".to_string()]))
        .map_err(|e| io_err(&path, e))?;
    for (g, group) in ckpt.results.chunks(m).enumerate() {
        if group.iter().any(|r| r.is_none()) {
            continue;
        }
        let rows: Vec<&PointResult> = group.iter().flatten().collect();
        let c = ckpt.config.coords(g * m);
        let mut rec: Vec<String> = outer.iter().zip(&c).map(|(a, &j)| a.values.text(j)).collect();
        for pick in [|r: &PointResult| r.t_n, |r: &PointResult| r.f_n] {
            let v: Vec<f64> = rows.iter().filter_map(|r| pick(r)).collect();
            match Stats::of(&v) {
                Some(s) => rec.extend([s.count as f64, s.mean, s.sd, s.se, s.q05, s.q50, s.q95].map(|x| x.to_string())),
                None => rec.extend(
                    ["0".to_string()]
                        .into_iter()
                        .chain(std::iter::repeat_n(String::new(), 6)),
                ),
            }
        }
        rec.push(rows.iter().filter(|r| !r.status.is_ok()).count().to_string());
        w.write_record(rec).map_err(|e| io_err(&path, e))?;
    }
    let bytes = w.into_inner().map_err(|e| io_err(&path, e))?;
    write_derived(&path, &bytes)
}

fn write_metadata(
    ckpt: &Checkpoint,
    dir: &Path,
    started: SystemTime,
    wall_s: f64,
    extra: serde_json::Value,
) -> Result<()> {
    let meta = serde_json::json!({
        "config": ckpt.config,
        "shard": ckpt.shard,
        "points": ckpt.config.len(),
        "points_in_folder": ckpt.results.iter().flatten().count(),
        "threads": rayon::current_num_threads(),
        "started": humantime::format_rfc3339_seconds(started).to_string(),
        "finished": humantime::format_rfc3339_seconds(SystemTime::now()).to_string(),
        "wall_s": wall_s,
        "build": extra,
    });
    let path = dir.join(METADATA);
    let text = serde_json::to_string_pretty(&meta).map_err(|e| io_err(&path, e))?;
    write_derived(&path, text.as_bytes())
}

/// Joins shard folders into `out`: they must hold the same sweep, distinct
/// shards of one count, and together every point.
pub fn merge(dirs: &[PathBuf], out: &Path, extra: serde_json::Value) -> Result<usize> {
    let bad = |why: String| Error::InvalidSetting {
        name: "merge".into(),
        value: dirs
            .iter()
            .map(|d| d.display().to_string())
            .collect::<Vec<_>>()
            .join(" "),
        allowed: why,
    };
    let mut merged: Option<Checkpoint> = None;
    let mut seen = Vec::new();
    for d in dirs {
        let c = Checkpoint::load(d)?.ok_or_else(|| bad(format!("{} holds no sweep checkpoint", d.display())))?;
        if let Some(m) = &merged
            && (m.config != c.config || m.shard.count != c.shard.count)
        {
            return Err(bad(format!(
                "{} holds a different sweep (axes, settings or shard count differ); \
                 only shards of one sweep can be merged",
                d.display()
            )));
        }
        if seen.contains(&c.shard.shard) {
            return Err(bad(format!("shard {}/{} is given twice", c.shard.shard, c.shard.count)));
        }
        seen.push(c.shard.shard);
        match &mut merged {
            None => merged = Some(c),
            Some(m) => {
                for (slot, r) in m.results.iter_mut().zip(c.results) {
                    if slot.is_none() {
                        *slot = r;
                    }
                }
            }
        }
    }
    let mut m = merged.ok_or_else(|| bad("give at least one folder".into()))?;
    let missing = m.results.iter().filter(|r| r.is_none()).count();
    if missing > 0 {
        return Err(bad(format!(
            "{missing} of {} points are missing (unfinished or absent shards); finish them with `resume`",
            m.results.len()
        )));
    }
    m.shard = Shard::ALL;
    fs::create_dir_all(out).map_err(|e| io_err(out, e))?;
    m.save(out)?;
    write_results(&m, out)?;
    write_metadata(&m, out, SystemTime::now(), 0.0, extra)?;
    Ok(m.results.len())
}

/// Reads a sweep folder's checkpoint (for plotting and fitting).
pub fn load_results(dir: &Path) -> Result<Checkpoint> {
    Checkpoint::load(dir)?.ok_or_else(|| Error::InvalidSetting {
        name: "input".into(),
        value: dir.display().to_string(),
        allowed: "a folder written by `hertzchain sweep` (it holds checkpoint.bin)".into(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> SweepConfig {
        SweepConfig::paper(
            vec![3, 4, 5],
            vec![0.0, 0.05],
            vec![0.0, 0.02],
            false,
            Method::Verlet { dt_us: None },
            1000.0,
        )
    }

    #[test]
    fn grid_order_and_shards() {
        let c = config();
        assert_eq!(c.len(), 12);
        let p = c.point(7);
        assert_eq!((p.grains, p.taper, p.omega), (4, 0.05, 0.02));
        let s = Shard::parse("1/3").unwrap();
        assert_eq!((0..12).filter(|&i| s.owns(i)).collect::<Vec<_>>(), vec![1, 4, 7, 10]);
        for bad in ["3/3", "0/0", "a/2", "2"] {
            assert!(Shard::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn checkpoint_round_trip_and_corruption() {
        let dir = std::env::temp_dir().join(format!("hertzchain-ckpt-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let mut c = Checkpoint::new(config(), Shard::ALL);
        c.results[3] = Some(compute(&c.config, &c.config.tree().unwrap(), 3));
        c.save(&dir).unwrap();
        assert_eq!(Checkpoint::load(&dir).unwrap().unwrap(), c);
        let bytes = fs::read(dir.join(CHECKPOINT)).unwrap();
        fs::write(dir.join(CHECKPOINT), &bytes[..bytes.len() / 2]).unwrap();
        let e = Checkpoint::load(&dir).unwrap_err().to_string();
        assert!(e.contains("corrupt or truncated") && e.contains("`force`"), "{e}");
    }
}
