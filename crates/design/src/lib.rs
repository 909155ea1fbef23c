//! Design search: the chain that lets the least force or energy through.
//!
//! Doney & Sen study one family of absorbers, the uniform taper; decorated
//! and graded chains do better (Doney & Sen, PRL 97, 155502 (2006);
//! Fraternali, Porter & Daraio, Mech. Adv. Mater. Struct. 17, 1 (2010)).
//! This crate searches a family a scene defines:
//!
//! - **variables**: the radius of every grain after the struck one within
//!   bounds ([`Variables::Radii`], optionally with a material per grain
//!   from a list), or any numeric scene keys within bounds
//!   ([`Variables::Keys`]). Grain 1 is the impact — its mass and speed are
//!   the load case the protector must take — and keeps the base scene's
//!   radius and material; otherwise the search would shrink the striker;
//! - **objective**: a weighted sum of T_N, F_N and the first peak of the
//!   force on the far wall ([`Objective`]), minimised; with robust
//!   conditions, the worst case over every combination of their values;
//! - **constraint**: the chain's total mass or length held fixed by a
//!   repair ([`Constraint`]): the radii are scaled by one factor s, those
//!   that leave the bounds clamped there, s found by bisection so that the
//!   constraint holds exactly (a design that cannot meet it is infeasible);
//! - **search**: particle swarm optimisation (argmin's canonical PSO,
//!   Zambrano-Bigiarini et al. 2013) with restarts, seeded and reproducible;
//!   each swarm's generation is evaluated in parallel (rayon, all cores).
//!
//! Every evaluation is kept in a checkpoint; a search that is killed and
//! started again replays its seeded swarms and takes every evaluation it
//! already made from the checkpoint, so it resumes where it stopped and
//! ends with the same result as an uninterrupted one.
//!
//! The hard-sphere estimate each report carries, for any chain of masses
//! ([`hard_sphere_t_n`]; a run of the search itself is `hertzchain
//! optimize`, see `docs/design.md`):
//!
//! ```
//! use hertzchain_design::hard_sphere_t_n;
//!
//! // For a uniform taper it is the paper's Eq. (12).
//! let q: f64 = 0.1;
//! let masses: Vec<f64> = (0..20).map(|i| (1.0 - q).powi(3 * i)).collect();
//! let t_n = hard_sphere_t_n(&masses, 0.0).unwrap();
//! assert!((t_n - hertzchain_hardsphere::eq12(20, q)?).abs() < 1e-12);
//! // Equal masses hand the whole impulse on.
//! assert!((hard_sphere_t_n(&[1.0; 8], 0.0).unwrap() - 1.0).abs() < 1e-12);
//! # Ok::<(), hertzchain_hardsphere::Error>(())
//! ```

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use argmin::core::{CostFunction, Executor};
use argmin::solver::particleswarm::{Particle, ParticleSwarm};
use hertzchain_integrate::Method;
use hertzchain_study::scene::{Scene, get_key, set_key};
use hertzchain_study::{RunConfig, Until, run};
use rand_xoshiro::Xoroshiro128Plus;
use rand_xoshiro::rand_core::{RngCore, SeedableRng};
use serde::{Deserialize, Serialize};

/// Why a design search cannot run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A setting is not allowed.
    #[error("{name} = {value} is not allowed: {allowed}")]
    Invalid {
        /// The setting.
        name: String,
        /// Its value.
        value: String,
        /// What is allowed.
        allowed: String,
    },
    /// The base scene or a design's scene is refused.
    #[error(transparent)]
    Study(#[from] hertzchain_study::Error),
    /// A file could not be read or written.
    #[error("{path}: {message}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

/// Result type of this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

fn invalid(name: &str, value: impl std::fmt::Display, allowed: impl Into<String>) -> Error {
    Error::Invalid {
        name: name.into(),
        value: value.to_string(),
        allowed: allowed.into(),
    }
}

/// What a design is judged by.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Observable {
    /// F_N = F_out / F_in from the first peaks (the paper's).
    FN,
    /// T_N = T_out / T_in from the first peak (the paper's).
    TN,
    /// The largest force between grains N − 1 and N over the run, over the
    /// largest force between grains 1 and 2.
    FNMax,
    /// The largest kinetic energy of grain N over the run, over T_in.
    TNMax,
    /// The largest force on the far end's contact (the wall) over the run,
    /// kN.
    WallForce,
}

impl Observable {
    /// The name used on the command line and in `history.csv`.
    pub fn name(self) -> &'static str {
        match self {
            Observable::FN => "f_n",
            Observable::TN => "t_n",
            Observable::FNMax => "f_n_max",
            Observable::TNMax => "t_n_max",
            Observable::WallForce => "wall_force",
        }
    }

    /// Whether it is a maximum over the run (the run then lasts to t_end).
    pub fn over_the_run(self) -> bool {
        matches!(self, Observable::FNMax | Observable::TNMax | Observable::WallForce)
    }

    const ALL: [Observable; 5] = [
        Observable::TN,
        Observable::FN,
        Observable::TNMax,
        Observable::FNMax,
        Observable::WallForce,
    ];
}

/// A weighted sum of observables, minimised: `f_n`, `t_n` (the paper's
/// first-peak ratios), `f_n_max`, `t_n_max`, `wall_force` (the largest
/// values over the run), or e.g. `0.7*f_n_max+0.3*t_n_max`.
///
/// A first-peak ratio is a poor design objective on its own: a search
/// finds chains whose first transmitted peak is small while a larger force
/// follows (heavy grains behind light ones); the maxima over the run do not
/// have that loophole.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Objective {
    /// (weight, observable).
    pub terms: Vec<(f64, Observable)>,
}

impl Objective {
    /// Parses `TERM[+TERM…]`, each `NAME` or `WEIGHT*NAME`.
    pub fn parse(text: &str) -> Result<Objective> {
        let bad = || {
            invalid(
                "objective",
                text,
                "f_n, t_n, f_n_max, t_n_max, wall_force, or a weighted sum such as 0.7*f_n_max+0.3*t_n_max \
                 (weights finite and > 0)",
            )
        };
        let mut terms = Vec::new();
        for part in text.split('+') {
            let part = part.trim();
            let (w, name) = match part.split_once('*') {
                Some((w, n)) => (w.trim().parse::<f64>().map_err(|_| bad())?, n.trim()),
                None => (1.0, part),
            };
            let Some(o) = Observable::ALL.into_iter().find(|o| o.name() == name) else {
                return Err(bad());
            };
            if !(w.is_finite() && w > 0.0) {
                return Err(bad());
            }
            terms.push((w, o));
        }
        if terms.is_empty() {
            return Err(bad());
        }
        Ok(Objective { terms })
    }

    /// The objective written back as text.
    pub fn text(&self) -> String {
        self.terms
            .iter()
            .map(|(w, o)| {
                if *w == 1.0 {
                    o.name().to_string()
                } else {
                    format!("{w}*{}", o.name())
                }
            })
            .collect::<Vec<_>>()
            .join("+")
    }

    fn over_the_run(&self) -> bool {
        self.terms.iter().any(|t| t.1.over_the_run())
    }
}

/// One numeric scene key and its bounds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KeyRange {
    /// The dotted key, e.g. `chain.taper`.
    pub key: String,
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
}

/// What the search varies.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Variables {
    /// The radius of grains 2…N within [lo, hi] mm (the chain becomes an
    /// explicit chain of the base scene's length; grain 1, the struck
    /// grain, keeps the base's radius and material).
    Radii {
        /// Smallest radius, mm.
        lo: f64,
        /// Largest radius, mm.
        hi: f64,
    },
    /// Scene keys within bounds.
    Keys(Vec<KeyRange>),
}

/// What is held fixed while the design changes.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Constraint {
    /// Nothing beyond the bounds.
    None,
    /// The total mass, mg.
    MassMg(f64),
    /// The chain's length Σ 2 r_i, mm.
    LengthMm(f64),
}

/// A design search.
#[derive(Clone, Debug, PartialEq)]
pub struct DesignConfig {
    /// The base scene (TOML): the chain's length, materials, walls, loss,
    /// impulse and everything the variables do not change.
    pub base: String,
    /// What varies.
    pub variables: Variables,
    /// With [`Variables::Radii`]: a material for each of grains 2…N chosen
    /// from these names ("sic" or the base scene's `[materials]`); empty:
    /// the base scene's materials.
    pub materials: Vec<String>,
    /// What is minimised.
    pub objective: Objective,
    /// Conditions the design must work under: each key with its values;
    /// the objective is the worst over every combination.
    pub robust: Vec<(String, Vec<f64>)>,
    /// What is held fixed.
    pub constraint: Constraint,
    /// Evaluations in all (each one design under every condition).
    pub evaluations: usize,
    /// Particles per swarm.
    pub particles: usize,
    /// Independent swarms (seeds `seed`, `seed + 1`, …), each with an
    /// equal share of the evaluations.
    pub restarts: usize,
    /// The seed.
    pub seed: u64,
    /// The integrator of every run.
    pub method: Method,
    /// End time of every run, µs (runs stop at their first peaks unless
    /// the objective takes maxima over the run).
    pub t_end_us: f64,
}

/// One evaluated design.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// The optimiser's parameters.
    pub x: Vec<f64>,
    /// The swarm (restart) that asked for it first.
    pub restart: usize,
    /// The objective (the worst over the conditions); [`PENALTY`] where a
    /// design failed.
    pub objective: f64,
    /// The radii after the repair, mm (with [`Variables::Radii`] or a
    /// constraint).
    pub radii_mm: Vec<f64>,
    /// The materials per grain, with a material choice.
    pub materials: Vec<String>,
    /// Total mass, mg.
    pub mass_mg: f64,
    /// Length Σ 2 r, mm.
    pub length_mm: f64,
    /// Per condition: T_N, F_N, T_N max, F_N max, wall force (kN), in the
    /// order of [`Observable`]'s names in `history.csv`.
    pub values: Vec<[Option<f64>; 5]>,
    /// "ok", "infeasible", "no-peak" or the error.
    pub status: String,
}

/// The objective of a design that failed or cannot meet the constraint.
pub const PENALTY: f64 = 1e6;

/// A prepared search: the base scene's tree and what the variables touch.
#[derive(Debug)]
pub struct Design {
    config: DesignConfig,
    tree: toml::Table,
    grains: usize,
    /// m_i / r_i³ per grain for each material choice (mass from radius).
    mass_coef: Vec<f64>,
    /// The base chain's radii, mm.
    base_radii: Vec<f64>,
    /// m / r³ of the base's grains (grain 1's is the striker's).
    base_coef: Vec<f64>,
    /// The material name of the base's grain 1 (with a material choice).
    first_material: String,
    conditions: Vec<Vec<(String, f64)>>,
}

impl Design {
    /// Checks `config` and the base scene.
    pub fn new(config: DesignConfig) -> Result<Design> {
        let tree = Scene::parse_tree(&config.base)?;
        let scene = Scene::from_tree(tree.clone())?;
        let chain = scene.chain.build().map_err(hertzchain_study::Error::from)?;
        let grains = chain.len();
        if config.evaluations == 0 || config.particles < 2 || config.restarts == 0 {
            return Err(invalid(
                "evaluations / particles / restarts",
                format!("{} / {} / {}", config.evaluations, config.particles, config.restarts),
                "at least one evaluation, two particles and one swarm",
            ));
        }
        if config.evaluations < config.particles * config.restarts {
            return Err(invalid(
                "evaluations",
                config.evaluations,
                format!(
                    "at least particles × restarts = {} (one generation per swarm)",
                    config.particles * config.restarts
                ),
            ));
        }
        let check_bounds = |name: &str, lo: f64, hi: f64| {
            if lo.is_finite() && hi.is_finite() && lo < hi {
                Ok(())
            } else {
                Err(invalid(
                    name,
                    format!("{lo}:{hi}"),
                    "finite bounds MIN:MAX with MIN < MAX",
                ))
            }
        };
        match &config.variables {
            Variables::Radii { lo, hi } => {
                check_bounds("radius bounds", *lo, *hi)?;
                if !(*lo > 0.0) {
                    return Err(invalid("radius bounds", format!("{lo}:{hi}"), "radii > 0 mm"));
                }
            }
            Variables::Keys(keys) => {
                if keys.is_empty() {
                    return Err(invalid("vary", "(nothing)", "radii, or scene keys with bounds"));
                }
                for k in keys {
                    check_bounds(&k.key, k.lo, k.hi)?;
                    check_key(&tree, &k.key, k.lo)?;
                }
            }
        }
        if !config.materials.is_empty() {
            if !matches!(config.variables, Variables::Radii { .. }) {
                return Err(invalid(
                    "materials",
                    config.materials.join(","),
                    "a material per grain is chosen together with the radii (`vary` radii)",
                ));
            }
            let named = tree.get("materials").and_then(|m| m.as_table());
            for m in &config.materials {
                if m != "sic" && !named.is_some_and(|t| t.contains_key(m)) {
                    return Err(invalid(
                        "materials",
                        m,
                        "\"sic\" or a material the base scene defines under [materials.NAME]",
                    ));
                }
            }
        }
        match config.constraint {
            Constraint::None => {}
            Constraint::MassMg(v) | Constraint::LengthMm(v) if v.is_finite() && v > 0.0 => {}
            Constraint::MassMg(v) | Constraint::LengthMm(v) => {
                return Err(invalid("constraint", v, "a finite mass (mg) or length (mm) > 0"));
            }
        }
        if let (Variables::Keys(_), Constraint::MassMg(_) | Constraint::LengthMm(_)) =
            (&config.variables, config.constraint)
            && get_key(&tree, "chain.radius_mm").is_none()
            && !matches!(
                get_key(&tree, "chain.kind").and_then(|v| v.as_str()),
                Some("tapered" | "inverse" | "monodisperse")
            )
        {
            return Err(invalid(
                "constraint",
                "mass or length",
                "with scene keys as variables, the constraint scales the chain's radius_mm: give a \
                 tapered, inverse or monodisperse chain",
            ));
        }
        let mut conditions: Vec<Vec<(String, f64)>> = vec![Vec::new()];
        for (key, values) in &config.robust {
            if values.is_empty() {
                return Err(invalid(key, "(no values)", "robust conditions list at least one value"));
            }
            check_key(&tree, key, values[0])?;
            conditions = conditions
                .into_iter()
                .flat_map(|c| {
                    values.iter().map(move |&v| {
                        let mut c = c.clone();
                        c.push((key.clone(), v));
                        c
                    })
                })
                .collect();
        }
        // Mass per cubed radius of each material choice (or of the base's
        // grains): built once from the base chain.
        let choices: Vec<String> = if config.materials.is_empty() {
            Vec::new()
        } else {
            config.materials.clone()
        };
        let base_radii = chain.radius_mm().to_vec();
        let base_coef: Vec<f64> = chain
            .mass_mg()
            .iter()
            .zip(chain.radius_mm())
            .map(|(m, r)| m / r.powi(3))
            .collect();
        // Grain 1's material by name: the base's explicit list, else "sic"
        // when the base is all SiC (the default material).
        let first_material = match get_key(&tree, "chain.materials").and_then(|m| m.as_array()) {
            Some(a) => a.first().and_then(|v| v.as_str()).unwrap_or("sic").to_string(),
            None => "sic".to_string(),
        };
        if !choices.is_empty() && get_key(&tree, "material").is_some() {
            return Err(invalid(
                "materials",
                config.materials.join(","),
                "a material choice names every grain's material: drop the base scene's [material] \
                 (or define it under [materials.NAME] and list it)",
            ));
        }
        let mass_coef = if choices.is_empty() {
            base_coef.clone()
        } else {
            let mut v = Vec::new();
            for name in &choices {
                let mut t = tree.clone();
                set_chain(&mut t, &base_radii, &vec![name.clone(); grains])?;
                let c = Scene::from_tree(t)?
                    .chain
                    .build()
                    .map_err(hertzchain_study::Error::from)?;
                v.push(c.mass_mg()[0] / c.radius_mm()[0].powi(3));
            }
            v
        };
        if grains < 2 {
            return Err(invalid(
                "grains",
                grains,
                "a chain of at least two grains (grain 1 is the impact)",
            ));
        }
        Ok(Design {
            config,
            tree,
            grains,
            mass_coef,
            base_radii,
            base_coef,
            first_material,
            conditions,
        })
    }

    /// The search's settings.
    pub fn config(&self) -> &DesignConfig {
        &self.config
    }

    /// Number of grains of every design.
    pub fn grains(&self) -> usize {
        self.grains
    }

    /// The conditions each design runs under (key, value) — one empty
    /// condition without robust ones.
    pub fn conditions(&self) -> &[Vec<(String, f64)>] {
        &self.conditions
    }

    /// Names of the optimiser's parameters (history columns).
    pub fn parameter_names(&self) -> Vec<String> {
        match &self.config.variables {
            Variables::Radii { .. } => {
                let mut v: Vec<String> = (2..=self.grains).map(|i| format!("x_r{i}")).collect();
                if !self.config.materials.is_empty() {
                    v.extend((2..=self.grains).map(|i| format!("x_m{i}")));
                }
                v
            }
            Variables::Keys(keys) => keys.iter().map(|k| k.key.clone()).collect(),
        }
    }

    /// The optimiser's bounds.
    pub fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        match &self.config.variables {
            Variables::Radii { lo, hi } => {
                let m = self.grains - 1;
                let mut l = vec![*lo; m];
                let mut h = vec![*hi; m];
                if !self.config.materials.is_empty() {
                    l.extend(vec![0.0; m]);
                    h.extend(vec![self.config.materials.len() as f64; m]);
                }
                (l, h)
            }
            Variables::Keys(keys) => (keys.iter().map(|k| k.lo).collect(), keys.iter().map(|k| k.hi).collect()),
        }
    }

    /// The material index of a material coordinate.
    fn material_of(&self, x: f64) -> usize {
        (x.max(0.0) as usize).min(self.config.materials.len() - 1)
    }

    /// The scene tree of design `x` (before the robust conditions), its
    /// radii and materials, or why it is infeasible.
    pub fn scene_tree(&self, x: &[f64]) -> std::result::Result<(toml::Table, Vec<f64>, Vec<String>), String> {
        let mut tree = self.tree.clone();
        match &self.config.variables {
            Variables::Radii { lo, hi } => {
                let m = self.grains - 1;
                let (mut mats, coef): (Vec<String>, Vec<f64>) = if self.config.materials.is_empty() {
                    (Vec::new(), self.mass_coef[1..].to_vec())
                } else {
                    (0..m)
                        .map(|i| {
                            let k = self.material_of(x[m + i]);
                            (self.config.materials[k].clone(), self.mass_coef[k])
                        })
                        .unzip()
                };
                // Grain 1 (the striker) is fixed: the constraint falls on
                // the others.
                let (r1, m1) = (self.base_radii[0], self.base_coef[0] * self.base_radii[0].powi(3));
                let rest = match self.config.constraint {
                    Constraint::MassMg(t) => Constraint::MassMg(t - m1),
                    Constraint::LengthMm(l) => Constraint::LengthMm(l - 2.0 * r1),
                    Constraint::None => Constraint::None,
                };
                let mut r = vec![r1];
                r.extend(repair(&x[..m], &coef, *lo, *hi, rest)?);
                if !mats.is_empty() {
                    mats.insert(0, self.first_material.clone());
                }
                set_chain(&mut tree, &r, &mats).map_err(|e| e.to_string())?;
                Ok((tree, r, mats))
            }
            Variables::Keys(keys) => {
                for (k, &v) in keys.iter().zip(x) {
                    let value = match get_key(&self.tree, &k.key) {
                        Some(toml::Value::Integer(_)) => toml::Value::Integer(v.round() as i64),
                        _ => toml::Value::Float(v),
                    };
                    set_key(&mut tree, &k.key, value)?;
                }
                // A constraint scales the first radius (all radii with it).
                if self.config.constraint != Constraint::None {
                    let chain = Scene::from_tree(tree.clone())
                        .map_err(|e| e.to_string())?
                        .chain
                        .build()
                        .map_err(|e| e.to_string())?;
                    let r1 = chain.radius_mm()[0];
                    let s = match self.config.constraint {
                        Constraint::MassMg(m) => (m / chain.mass_mg().iter().sum::<f64>()).cbrt(),
                        Constraint::LengthMm(l) => l / chain.length_mm(),
                        Constraint::None => 1.0,
                    };
                    set_key(&mut tree, "chain.radius_mm", toml::Value::Float(r1 * s))?;
                }
                Ok((tree, Vec::new(), Vec::new()))
            }
        }
    }

    /// Runs design `x` under every condition.
    pub fn evaluate(&self, x: &[f64], restart: usize) -> Evaluation {
        let mut e = Evaluation {
            x: x.to_vec(),
            restart,
            objective: PENALTY,
            radii_mm: Vec::new(),
            materials: Vec::new(),
            mass_mg: f64::NAN,
            length_mm: f64::NAN,
            values: Vec::new(),
            status: "ok".into(),
        };
        let (tree, radii, mats) = match self.scene_tree(x) {
            Ok(t) => t,
            Err(why) => {
                e.status = format!("infeasible: {why}");
                return e;
            }
        };
        e.radii_mm = radii;
        e.materials = mats;
        self.run_conditions(tree, e)
    }

    /// Runs the scene `tree` under every condition into `e`.
    fn run_conditions(&self, tree: toml::Table, mut e: Evaluation) -> Evaluation {
        let maxima = self.config.objective.over_the_run();
        let cfg = RunConfig {
            method: self.config.method,
            t_end_us: self.config.t_end_us,
            until: if maxima { Until::TEnd } else { Until::FirstPeaks },
            maxima,
            ..RunConfig::default()
        };
        let mut worst = f64::NEG_INFINITY;
        for cond in &self.conditions {
            let mut t = tree.clone();
            for (k, v) in cond {
                if let Err(why) = set_key(&mut t, k, toml::Value::Float(*v)) {
                    e.status = why;
                    return e;
                }
            }
            let out = Scene::from_tree(t)
                .and_then(|s| {
                    let chain = s.chain.build().map_err(hertzchain_study::Error::from)?;
                    if e.mass_mg.is_nan() {
                        e.mass_mg = chain.mass_mg().iter().sum();
                        e.length_mm = chain.length_mm();
                    }
                    run(&s.chain, &cfg)
                })
                .map(|o| {
                    // A value that is not a confirmed peak (the largest
                    // before t_end) does not count.
                    let confirmed = |v: Option<f64>, f: Option<hertzchain_study::PeakFlag>| {
                        v.filter(|_| f != Some(hertzchain_study::PeakFlag::Unconfirmed))
                    };
                    let m = o.maxima;
                    [
                        confirmed(o.t_n, o.t_n_flag),
                        confirmed(o.f_n, o.f_n_flag),
                        m.and_then(|m| m.t_n_max),
                        m.and_then(|m| m.f_n_max),
                        m.map(|m| m.f_wall_max_kn),
                    ]
                });
            let vals = match out {
                Ok(v) => v,
                Err(err) => {
                    e.status = format!("failed: {err}");
                    return e;
                }
            };
            e.values.push(vals);
            let mut sum = 0.0;
            for (w, o) in &self.config.objective.terms {
                let v = vals[Observable::ALL
                    .iter()
                    .position(|x| x == o)
                    .expect("every observable is listed")];
                match v {
                    Some(v) if v.is_finite() => sum += w * v,
                    _ => {
                        e.status = "no-peak".into();
                        return e;
                    }
                }
            }
            worst = worst.max(sum);
        }
        e.objective = worst;
        e
    }

    /// The parameters of the uniform taper q from the struck grain's radius
    /// R1 (R1 (1 − q)^{i−1} for grain i, clamped to the bounds; the
    /// constraint's repair then scales grains 2…N).
    pub fn taper_parameters(&self, q: f64) -> Option<Vec<f64>> {
        let Variables::Radii { lo, hi } = self.config.variables else {
            return None;
        };
        let r0 = self.base_radii[0];
        let mut x: Vec<f64> = (1..self.grains)
            .map(|i| (r0 * (1.0 - q).powi(i as i32)).clamp(lo, hi))
            .collect();
        if !self.config.materials.is_empty() {
            // Every grain of the first material choice.
            x.extend(vec![0.0; self.grains - 1]);
        }
        Some(x)
    }
}

/// Refuses a key the scene does not have, or a value it cannot take.
fn check_key(tree: &toml::Table, key: &str, v: f64) -> Result<()> {
    let mut t = tree.clone();
    let value = match get_key(tree, key) {
        Some(toml::Value::Integer(_)) => toml::Value::Integer(v.round() as i64),
        _ => toml::Value::Float(v),
    };
    set_key(&mut t, key, value).map_err(|e| invalid(key, v, e))?;
    Scene::from_tree(t).map_err(|e| invalid(key, v, format!("a scene key the base scene can take: {e}")))?;
    Ok(())
}

/// Writes an explicit chain of radii `r` (and materials, if given) into
/// `tree`'s `[chain]`, keeping the base's materials list where it has one
/// of the right length.
fn set_chain(tree: &mut toml::Table, r: &[f64], mats: &[String]) -> Result<()> {
    let base_mats = get_key(tree, "chain.materials").cloned();
    let mut chain = toml::Table::new();
    chain.insert("kind".into(), toml::Value::String("explicit".into()));
    chain.insert(
        "radii_mm".into(),
        toml::Value::Array(r.iter().map(|&x| toml::Value::Float(x)).collect()),
    );
    if !mats.is_empty() {
        chain.insert(
            "materials".into(),
            toml::Value::Array(mats.iter().map(|m| toml::Value::String(m.clone())).collect()),
        );
    } else if let Some(toml::Value::Array(a)) = base_mats
        && a.len() == r.len()
    {
        chain.insert("materials".into(), toml::Value::Array(a));
    }
    tree.insert("chain".into(), toml::Value::Table(chain));
    Ok(())
}

/// The constraint's repair: radii s·x clamped to [lo, hi], with s found by
/// bisection so that the mass Σ c_i r_i³ (or the length Σ 2 r_i) is the
/// target's (monotone in s).
fn repair(x: &[f64], coef: &[f64], lo: f64, hi: f64, c: Constraint) -> std::result::Result<Vec<f64>, String> {
    let at = |s: f64| -> Vec<f64> { x.iter().map(|&r| (s * r).clamp(lo, hi)).collect() };
    type Measure<'a> = Box<dyn Fn(&[f64]) -> f64 + 'a>;
    let (target, measure): (f64, Measure<'_>) = match c {
        Constraint::None => return Ok(at(1.0)),
        Constraint::MassMg(m) => (
            m,
            Box::new(|r: &[f64]| r.iter().zip(coef).map(|(r, c)| c * r * r * r).sum()),
        ),
        Constraint::LengthMm(l) => (l, Box::new(|r: &[f64]| r.iter().map(|r| 2.0 * r).sum())),
    };
    let (min, max) = (measure(&vec![lo; x.len()]), measure(&vec![hi; x.len()]));
    if !(min <= target && target <= max) {
        return Err(format!(
            "the bounds allow {min:.6e}…{max:.6e} and the constraint asks for {target:.6e}"
        ));
    }
    let x_max = x.iter().copied().fold(0.0, f64::max);
    let x_min = x.iter().copied().fold(f64::INFINITY, f64::min);
    let (mut a, mut b) = (lo / x_max, hi / x_min);
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if measure(&at(m)) < target {
            a = m;
        } else {
            b = m;
        }
        if b - a <= 1e-15 * b {
            break;
        }
    }
    Ok(at(0.5 * (a + b)))
}

/// The file of a search's evaluations.
pub const CHECKPOINT: &str = "evaluations.bin";
const CHECKPOINT_VERSION: u32 = 1;

#[derive(Serialize, Deserialize)]
struct Checkpoint {
    version: u32,
    /// The search's settings, as JSON-like text: a checkpoint of another
    /// search is refused.
    config: String,
    history: Vec<Evaluation>,
}

/// The evaluations so far, keyed by the bits of their parameters.
struct Cache {
    index: HashMap<Vec<u64>, usize>,
    history: Vec<Evaluation>,
    reused: usize,
    dirty: bool,
    last_save: Instant,
}

fn key(x: &[f64]) -> Vec<u64> {
    x.iter().map(|v| v.to_bits()).collect()
}

struct Problem<'a> {
    design: &'a Design,
    cache: &'a Mutex<Cache>,
    restart: usize,
    out: &'a Path,
    progress: &'a (dyn Fn(usize, f64) + Sync),
}

impl CostFunction for Problem<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, x: &Vec<f64>) -> std::result::Result<f64, argmin::core::Error> {
        Ok(self.bulk(std::slice::from_ref(x))?[0])
    }

    fn bulk_cost<P>(&self, params: &[P]) -> std::result::Result<Vec<f64>, argmin::core::Error>
    where
        P: std::borrow::Borrow<Vec<f64>> + argmin::core::SyncAlias,
    {
        let xs: Vec<Vec<f64>> = params.iter().map(|p| p.borrow().clone()).collect();
        self.bulk(&xs)
    }
}

impl Problem<'_> {
    /// Evaluates a generation: the designs the checkpoint lacks in
    /// parallel, then records them in order.
    fn bulk(&self, xs: &[Vec<f64>]) -> std::result::Result<Vec<f64>, argmin::core::Error> {
        use rayon::prelude::*;
        let known: Vec<Option<f64>> = {
            let c = self.cache.lock().expect("no evaluation panics");
            xs.iter()
                .map(|x| c.index.get(&key(x)).map(|&i| c.history[i].objective))
                .collect()
        };
        let fresh: Vec<Option<Evaluation>> = xs
            .par_iter()
            .zip(&known)
            .map(|(x, k)| k.is_none().then(|| self.design.evaluate(x, self.restart)))
            .collect();
        let mut c = self.cache.lock().expect("no evaluation panics");
        let mut costs = Vec::with_capacity(xs.len());
        for ((x, k), f) in xs.iter().zip(known).zip(fresh) {
            match (k, f) {
                (Some(v), _) => {
                    c.reused += 1;
                    costs.push(v);
                }
                (None, Some(e)) => {
                    let kx = key(x);
                    if let Some(&i) = c.index.get(&kx) {
                        // The same design twice in one generation.
                        costs.push(c.history[i].objective);
                        continue;
                    }
                    costs.push(e.objective);
                    let i = c.history.len();
                    c.index.insert(kx, i);
                    c.history.push(e);
                    c.dirty = true;
                }
                (None, None) => unreachable!("every design not in the checkpoint is evaluated"),
            }
        }
        let best = c.history.iter().map(|e| e.objective).fold(f64::INFINITY, f64::min);
        (self.progress)(c.history.len(), best);
        if c.dirty && c.last_save.elapsed() >= Duration::from_secs(2) {
            save(self.out, &self.design.config, &c.history).map_err(argmin::core::Error::new)?;
            c.dirty = false;
            c.last_save = Instant::now();
        }
        Ok(costs)
    }
}

fn fingerprint(config: &DesignConfig) -> String {
    format!("{config:?}")
}

fn save(out: &Path, config: &DesignConfig, history: &[Evaluation]) -> Result<()> {
    let ck = Checkpoint {
        version: CHECKPOINT_VERSION,
        config: fingerprint(config),
        history: history.to_vec(),
    };
    let bytes = bincode::serde::encode_to_vec(&ck, bincode::config::standard()).map_err(|e| Error::Io {
        path: out.join(CHECKPOINT),
        message: e.to_string(),
    })?;
    let tmp = out.join(format!("{CHECKPOINT}.tmp"));
    let io = |p: &Path, e: std::io::Error| Error::Io {
        path: p.to_path_buf(),
        message: e.to_string(),
    };
    std::fs::write(&tmp, bytes).map_err(|e| io(&tmp, e))?;
    std::fs::rename(&tmp, out.join(CHECKPOINT)).map_err(|e| io(&out.join(CHECKPOINT), e))
}

fn load(out: &Path, config: &DesignConfig) -> Result<Vec<Evaluation>> {
    let path = out.join(CHECKPOINT);
    let bytes = match std::fs::read(&path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => {
            return Err(Error::Io {
                path,
                message: e.to_string(),
            });
        }
    };
    let (ck, _): (Checkpoint, usize) =
        bincode::serde::decode_from_slice(&bytes, bincode::config::standard()).map_err(|e| Error::Io {
            path: path.clone(),
            message: format!("the checkpoint is corrupt or of another version ({e}); delete it or pass `force`"),
        })?;
    if ck.version != CHECKPOINT_VERSION || ck.config != fingerprint(config) {
        return Err(Error::Io {
            path,
            message: "the checkpoint belongs to another search (other settings or version): give another `out`, \
                      or `force` to start this one over"
                .into(),
        });
    }
    Ok(ck.history)
}

/// How a search treats a checkpoint already in its folder.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Start {
    /// Refuse to touch it.
    New,
    /// Continue from it (the same search only).
    Resume,
    /// Delete it and start over.
    Over,
}

/// What a search found.
#[derive(Clone, Debug)]
pub struct Found {
    /// The best design.
    pub best: Evaluation,
    /// Every evaluation, in the order they were made.
    pub history: Vec<Evaluation>,
    /// Evaluations taken from the checkpoint instead of run.
    pub reused: usize,
}

/// Runs (or resumes) the search, keeping its checkpoint in `out`;
/// `progress(evaluations, best)` is called after every generation.
/// `seed_x`: a design put into the first swarm (e.g. the best uniform
/// taper), so the search starts from it.
pub fn search(
    design: &Design,
    out: &Path,
    start: Start,
    seed_x: Option<Vec<f64>>,
    progress: &(dyn Fn(usize, f64) + Sync),
) -> Result<Found> {
    std::fs::create_dir_all(out).map_err(|e| Error::Io {
        path: out.to_path_buf(),
        message: e.to_string(),
    })?;
    let path = out.join(CHECKPOINT);
    match start {
        Start::Over => {
            let _ = std::fs::remove_file(&path);
        }
        Start::New if path.exists() => {
            return Err(Error::Io {
                path,
                message: "a search was already made here: pass `resume` to continue it, or `force` to start over"
                    .into(),
            });
        }
        _ => {}
    }
    let history = load(out, &design.config)?;
    let index = history.iter().enumerate().map(|(i, e)| (key(&e.x), i)).collect();
    let cache = Mutex::new(Cache {
        index,
        history,
        reused: 0,
        dirty: false,
        last_save: Instant::now(),
    });
    let cfg = &design.config;
    let per = cfg.evaluations / cfg.restarts;
    let iters = (per / cfg.particles).saturating_sub(1) as u64;
    let (lo, hi) = design.bounds();
    for r in 0..cfg.restarts {
        let problem = Problem {
            design,
            cache: &cache,
            restart: r,
            out,
            progress,
        };
        let seed = cfg.seed.wrapping_add(r as u64);
        let solver = ParticleSwarm::new((lo.clone(), hi.clone()), cfg.particles)
            .with_rng_generator(Xoroshiro128Plus::seed_from_u64(seed));
        let population = match (&seed_x, r) {
            (Some(x0), 0) => Some(seeded_population(&problem, x0, &lo, &hi, cfg.particles, seed)?),
            _ => None,
        };
        Executor::new(problem, solver)
            .configure(|s| {
                let s = s.max_iters(iters);
                match population {
                    Some(p) => s.population(p),
                    None => s,
                }
            })
            .run()
            .map_err(|e| invalid("search", e, "a search whose evaluations can be recorded"))?;
    }
    let c = cache.into_inner().expect("no evaluation panics");
    save(out, &design.config, &c.history)?;
    let best = c
        .history
        .iter()
        .min_by(|a, b| a.objective.total_cmp(&b.objective))
        .cloned()
        .expect("at least one evaluation");
    Ok(Found {
        best,
        history: c.history,
        reused: c.reused,
    })
}

/// A first swarm holding `x0` and particles drawn uniformly in the bounds
/// (velocities up to a tenth of the range), from a generator seeded by
/// `seed` (another stream than the swarm's own).
fn seeded_population(
    problem: &Problem<'_>,
    x0: &[f64],
    lo: &[f64],
    hi: &[f64],
    n: usize,
    seed: u64,
) -> Result<Vec<Particle<Vec<f64>, f64>>> {
    let mut rng = Xoroshiro128Plus::seed_from_u64(seed ^ 0x5EED_5EED_5EED_5EED);
    let mut u = || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
    let mut xs = vec![x0.to_vec()];
    let mut vs = vec![vec![0.0; x0.len()]];
    for _ in 1..n {
        xs.push(lo.iter().zip(hi).map(|(a, b)| a + (b - a) * u()).collect());
        vs.push(
            lo.iter()
                .zip(hi)
                .map(|(a, b)| 0.1 * (b - a) * (2.0 * u() - 1.0))
                .collect(),
        );
    }
    let costs = problem
        .bulk(&xs)
        .map_err(|e| invalid("search", e, "a search whose evaluations can be recorded"))?;
    Ok(xs
        .into_iter()
        .zip(vs)
        .zip(costs)
        .map(|((x, v), c)| Particle::new(x, c, v))
        .collect())
}

/// The uniform taper of the base length from the struck grain's radius R1
/// (grain i of radius R1 (1 − q)^{i−1}, the base's materials) that the
/// constraint allows — with a mass or length budget and R1 fixed exactly
/// one q meets it, found by bisection in [0, `q_max`] — or, without one,
/// the best over q on a grid of 0.01 in [0, `q_max`] refined by
/// golden-section search. The baseline a design is compared with, and the
/// first swarm's seed.
pub fn best_taper(design: &Design, q_max: f64) -> Option<(f64, Evaluation)> {
    use rayon::prelude::*;
    let r1 = design.base_radii[0];
    let n = design.grains;
    let tree_of = |q: f64| -> toml::Table {
        let mut t = design.tree.clone();
        let r: Vec<f64> = (0..n).map(|i| r1 * (1.0 - q).powi(i as i32)).collect();
        set_chain(&mut t, &r, &[]).expect("an explicit chain");
        t
    };
    let eval = |q: f64| -> Evaluation {
        let x = design.taper_parameters(q).unwrap_or_default();
        let r: Vec<f64> = (0..n).map(|i| r1 * (1.0 - q).powi(i as i32)).collect();
        let e = Evaluation {
            x,
            restart: 0,
            objective: PENALTY,
            radii_mm: r,
            materials: Vec::new(),
            mass_mg: f64::NAN,
            length_mm: f64::NAN,
            values: Vec::new(),
            status: "ok".into(),
        };
        design.run_conditions(tree_of(q), e)
    };
    let measure = |q: f64| -> f64 {
        let r: Vec<f64> = (0..n).map(|i| r1 * (1.0 - q).powi(i as i32)).collect();
        match design.config.constraint {
            Constraint::MassMg(_) => r.iter().zip(&design.base_coef).map(|(r, c)| c * r * r * r).sum(),
            Constraint::LengthMm(_) => r.iter().map(|r| 2.0 * r).sum(),
            Constraint::None => 0.0,
        }
    };
    if let Constraint::MassMg(target) | Constraint::LengthMm(target) = design.config.constraint {
        // Mass and length fall as q grows.
        let (mut a, mut b) = (0.0, q_max);
        if !(measure(b) <= target && target <= measure(a)) {
            return None;
        }
        for _ in 0..100 {
            let m = 0.5 * (a + b);
            if measure(m) > target {
                a = m;
            } else {
                b = m;
            }
        }
        let q = 0.5 * (a + b);
        return Some((q, eval(q)));
    }
    let grid: Vec<f64> = (0..=((q_max / 0.01).round() as usize))
        .map(|i| i as f64 * 0.01)
        .collect();
    let evals: Vec<(f64, Evaluation)> = grid.par_iter().map(|&q| (q, eval(q))).collect();
    let (i, _) = evals
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.1.objective.total_cmp(&b.1.1.objective))?;
    let (mut a, mut b) = (evals[i.saturating_sub(1)].0, evals[(i + 1).min(evals.len() - 1)].0);
    let phi = 0.5 * (5f64.sqrt() - 1.0);
    let mut best = evals[i].clone();
    for _ in 0..30 {
        if b - a < 1e-5 {
            break;
        }
        let (c, d) = (b - phi * (b - a), a + phi * (b - a));
        let (ec, ed) = (eval(c), eval(d));
        for (q, e) in [(c, &ec), (d, &ed)] {
            if e.objective < best.1.objective {
                best = (q, e.clone());
            }
        }
        if ec.objective < ed.objective {
            b = d;
        } else {
            a = c;
        }
    }
    Some(best)
}

/// The scene of the base with its chain replaced by an explicit chain of
/// `radii` (the base's materials, or `materials` when given), under the
/// first robust condition.
pub fn scene_of_radii(design: &Design, radii: &[f64], materials: &[String]) -> Result<Scene> {
    let mut t = design.tree.clone();
    set_chain(&mut t, radii, materials)?;
    for (k, v) in &design.conditions[0] {
        set_key(&mut t, k, toml::Value::Float(*v)).map_err(|why| invalid(k, v, why))?;
    }
    Ok(Scene::from_tree(t)?)
}

/// The hard-sphere estimate of T_N for grain masses `masses_mg` and loss ω
/// (independent binary collisions, `hertzchain_hardsphere`).
pub fn hard_sphere_t_n(masses_mg: &[f64], omega: f64) -> Option<f64> {
    let e = hertzchain_hardsphere::restitution_from_omega(omega);
    hertzchain_hardsphere::independent_collisions(masses_mg, &vec![e; masses_mg.len().saturating_sub(1)]).ok()
}

/// The scene text of an evaluated design: `run --scene` on it repeats it
/// (the first robust condition's values applied), with the objective in a
/// comment and the search's integrator as its `[run]`.
pub fn scene_text(design: &Design, e: &Evaluation) -> Result<String> {
    let (mut tree, _, _) = design.scene_tree(&e.x).map_err(|why| invalid("design", "best", why))?;
    for (k, v) in &design.conditions[0] {
        set_key(&mut tree, k, toml::Value::Float(*v)).map_err(|why| invalid(k, v, why))?;
    }
    let mut run = toml::Table::new();
    match design.config.method {
        Method::Rk45(s) => {
            run.insert("integrator".into(), toml::Value::String("rk45".into()));
            run.insert("rtol".into(), toml::Value::Float(s.rtol));
            run.insert("atol".into(), toml::Value::Float(s.atol));
        }
        m => {
            run.insert("integrator".into(), toml::Value::String("verlet".into()));
            if let Method::Verlet { dt_us: Some(dt) } | Method::VerletPlain { dt_us: Some(dt) } = m {
                run.insert("dt_us".into(), toml::Value::Float(dt));
            }
        }
    }
    run.insert("t_end_us".into(), toml::Value::Float(design.config.t_end_us));
    if design.config.objective.over_the_run() {
        run.insert("until".into(), toml::Value::String("t-end".into()));
    }
    tree.insert("run".into(), toml::Value::Table(run));
    let body = toml::to_string(&tree).map_err(|e| invalid("design", "best", e.to_string()))?;
    Ok(format!(
        "# hertzchain optimize: objective {} = {} (worst over {} condition{}), mass {:.6} mg, length {:.6} mm\n{body}",
        design.config.objective.text(),
        e.objective,
        design.conditions.len(),
        if design.conditions.len() == 1 { "" } else { "s" },
        e.mass_mg,
        e.length_mm
    ))
}

/// Writes every evaluation to `path` (CSV): parameters, radii, materials,
/// mass, length, objective, per condition T_N, F_N and wall force, status.
pub fn write_history(design: &Design, history: &[Evaluation], path: &Path) -> Result<()> {
    let io = |e: &dyn std::fmt::Display| Error::Io {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let mut w = csv::Writer::from_path(path).map_err(|e| io(&e))?;
    let mut header = vec!["evaluation".to_string(), "restart".into()];
    header.extend(design.parameter_names());
    let radii = matches!(design.config.variables, Variables::Radii { .. });
    if radii {
        header.extend((1..=design.grains).map(|i| format!("r{i}_mm")));
    }
    if !design.config.materials.is_empty() {
        header.extend((1..=design.grains).map(|i| format!("material{i}")));
    }
    header.extend(["mass_mg", "length_mm", "objective"].map(String::from));
    for k in 0..design.conditions.len() {
        header.extend(Observable::ALL.iter().map(|o| format!("{}_c{k}", o.name())));
    }
    header.push("status".into());
    w.write_record(&header).map_err(|e| io(&e))?;
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
    for (i, e) in history.iter().enumerate() {
        let mut row = vec![i.to_string(), e.restart.to_string()];
        row.extend(e.x.iter().map(|v| v.to_string()));
        if radii {
            row.extend((0..design.grains).map(|j| e.radii_mm.get(j).map_or(String::new(), |r| r.to_string())));
        }
        if !design.config.materials.is_empty() {
            row.extend((0..design.grains).map(|j| e.materials.get(j).cloned().unwrap_or_default()));
        }
        row.extend([e.mass_mg.to_string(), e.length_mm.to_string(), e.objective.to_string()]);
        for k in 0..design.conditions.len() {
            let v = e.values.get(k).copied().unwrap_or([None; 5]);
            row.extend(v.iter().map(|x| opt(*x)));
        }
        row.push(e.status.clone());
        w.write_record(&row).map_err(|e| io(&e))?;
    }
    w.flush().map_err(|e| io(&e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn objectives_parse_and_print() {
        let o = Objective::parse("0.7*f_n + 0.3*t_n").unwrap();
        assert_eq!(o.terms, vec![(0.7, Observable::FN), (0.3, Observable::TN)]);
        assert_eq!(o.text(), "0.7*f_n+0.3*t_n");
        assert_eq!(
            Objective::parse("wall_force").unwrap().terms,
            vec![(1.0, Observable::WallForce)]
        );
        assert!(Objective::parse("f_n_max+t_n").unwrap().over_the_run());
        for bad in ["", "g_n", "-1*f_n", "x*f_n", "f_n+"] {
            assert!(Objective::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn the_swarm_finds_the_best_taper_that_the_one_dimensional_search_finds() {
        // A problem with a known optimum: T_N of an N = 10 chain over its
        // taper q in [0, 0.15] (T_N falls smoothly with q there, so
        // q = 0.15; nearer 0.3 it has fine structure), searched by
        // the swarm through the scene key and by best_taper's grid and
        // golden section on the radii.
        let config = DesignConfig {
            base: "omega = 0.02\n[chain]\nkind = \"tapered\"\ngrains = 10\ntaper = 0.1\n".into(),
            variables: Variables::Keys(vec![KeyRange {
                key: "chain.taper".into(),
                lo: 0.0,
                hi: 0.15,
            }]),
            materials: Vec::new(),
            objective: Objective::parse("t_n").unwrap(),
            robust: Vec::new(),
            constraint: Constraint::None,
            evaluations: 120,
            particles: 8,
            restarts: 1,
            seed: 7,
            method: Method::Rk45(hertzchain_integrate::Rk45Settings::default()),
            t_end_us: 1000.0,
        };
        let design = Design::new(config).unwrap();
        let dir = std::env::temp_dir().join(format!("hertzchain-design-{}", std::process::id()));
        let found = search(&design, &dir, Start::Over, None, &|_, _| {}).unwrap();
        let (q, taper) = best_taper(&design, 0.15).unwrap();
        assert!((found.best.x[0] - 0.15).abs() < 1e-6, "swarm: q = {}", found.best.x[0]);
        assert!((q - 0.15).abs() < 1e-4, "1-D search: q = {q}");
        let rel = (found.best.objective - taper.objective).abs() / taper.objective;
        assert!(rel < 1e-3, "swarm {} vs 1-D {}", found.best.objective, taper.objective);
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn the_repair_meets_the_constraint_within_the_bounds() {
        let x = [5.0, 4.0, 3.0, 0.5];
        let c = [1.0, 1.0, 2.0, 1.0];
        let r = repair(&x, &c, 1.0, 6.0, Constraint::MassMg(300.0)).unwrap();
        let m: f64 = r.iter().zip(&c).map(|(r, c)| c * r * r * r).sum();
        assert!((m - 300.0).abs() < 1e-9, "{m}");
        assert!(r.iter().all(|&v| (1.0..=6.0).contains(&v)), "{r:?}");
        let r = repair(&x, &c, 1.0, 6.0, Constraint::LengthMm(20.0)).unwrap();
        assert!((r.iter().sum::<f64>() * 2.0 - 20.0).abs() < 1e-9);
        assert!(repair(&x, &c, 1.0, 2.0, Constraint::MassMg(1e6)).is_err());
    }
}
