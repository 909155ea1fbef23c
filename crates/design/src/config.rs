//! What a search is told (`DesignConfig`: base scene, variables, constraint,
//! objective, robust conditions, budget) and what it records of each design
//! (`Evaluation`).

use crate::objective::Objective;
use hertzchain_integrate::Method;
use serde::{Deserialize, Serialize};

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

/// The search strategy.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Optimizer {
    /// CMA-ES ([`crate::cmaes`]), for continuous variables (radii, scene
    /// keys); its population is 4 + ⌊3 ln n⌋ for n variables.
    Cmaes,
    /// argmin's particle swarm (`particles` per swarm): the default (on
    /// the design study's searches it found better designs than CMA-ES at
    /// the same budget: data/design/README.md).
    Swarm,
}

impl Optimizer {
    /// The names `parse` takes.
    pub const NAMES: [&'static str; 3] = ["auto", "cmaes", "swarm"];

    /// The strategy called `name` (`auto`: the swarm).
    pub fn parse(name: &str) -> Option<Optimizer> {
        match name {
            "auto" | "swarm" => Some(Optimizer::Swarm),
            "cmaes" => Some(Optimizer::Cmaes),
            _ => None,
        }
    }

    /// Its name.
    pub fn name(self) -> &'static str {
        match self {
            Optimizer::Cmaes => "cmaes",
            Optimizer::Swarm => "swarm",
        }
    }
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
    /// The search strategy.
    pub optimizer: Optimizer,
    /// Particles per swarm ([`Optimizer::Swarm`]).
    pub particles: usize,
    /// Independent searches (seeds `seed`, `seed + 1`, …), each with an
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
    /// Whether the design ran, and why not.
    pub status: Status,
}

/// How the evaluation of a design ended. Written to `history.csv` and the
/// checkpoint as its text ([`Status`]'s `Display`: "ok", "no-peak",
/// "infeasible: …", "failed: …", or a refused condition's message).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(into = "String", from = "String")]
pub enum Status {
    /// Every condition ran and gave every observable of the objective.
    Ok,
    /// The parameters admit no chain (a repair or constraint failed): why.
    Infeasible(String),
    /// A condition's value could not be set in the scene: the message.
    Refused(String),
    /// A run failed: the error.
    Failed(String),
    /// A run gave no confirmed peak for a term of the objective.
    NoPeak,
}

impl Status {
    /// Whether the design was evaluated in full.
    pub fn is_ok(&self) -> bool {
        matches!(self, Status::Ok)
    }
}

impl std::fmt::Display for Status {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Status::Ok => f.write_str("ok"),
            Status::Infeasible(why) => write!(f, "infeasible: {why}"),
            Status::Refused(why) => f.write_str(why),
            Status::Failed(err) => write!(f, "failed: {err}"),
            Status::NoPeak => f.write_str("no-peak"),
        }
    }
}

impl From<Status> for String {
    fn from(s: Status) -> String {
        s.to_string()
    }
}

impl From<String> for Status {
    /// The inverse of `Display` (a checkpoint's text).
    fn from(s: String) -> Status {
        match s.as_str() {
            "ok" => Status::Ok,
            "no-peak" => Status::NoPeak,
            _ => {
                if let Some(why) = s.strip_prefix("infeasible: ") {
                    Status::Infeasible(why.into())
                } else if let Some(err) = s.strip_prefix("failed: ") {
                    Status::Failed(err.into())
                } else {
                    Status::Refused(s)
                }
            }
        }
    }
}

/// The objective of a design that failed or cannot meet the constraint.
pub const PENALTY: f64 = 1e6;
