//! `Design`: a checked search problem, turning a vector of design variables
//! into scenes and evaluating them.

use crate::edit::message;
use crate::{
    Result, config::Constraint, config::Variables, edit::check_key, edit::repair, edit::set_chain, invalid,
    objective::Observable,
};
use crate::{config::DesignConfig, config::Evaluation, config::PENALTY, config::Status};
use hertzchain_core::ChainSpec;
use hertzchain_study::scene::SceneDoc;
use hertzchain_study::{RunConfig, RunOutcome, Until, run};

/// A design's record and the chains of its conditions, before they run
/// ([`Design::prepare`]).
#[derive(Debug)]
pub(crate) struct Prepared {
    pub(crate) e: Evaluation,
    pub(crate) specs: Vec<ChainSpec>,
    /// The status after the chains' runs: a condition that could not be
    /// built ends the evaluation there.
    pub(crate) then: Option<Status>,
}

/// A prepared search: the base scene's tree and what the variables touch.
#[derive(Debug)]
pub struct Design {
    pub(crate) config: DesignConfig,
    pub(crate) tree: SceneDoc,
    pub(crate) grains: usize,
    /// m_i / r_i³ per grain for each material choice (mass from radius).
    mass_coef: Vec<f64>,
    /// The base chain's radii, mm.
    pub(crate) base_radii: Vec<f64>,
    /// m / r³ of the base's grains (grain 1's is the striker's).
    pub(crate) base_coef: Vec<f64>,
    /// The material name of the base's grain 1 (with a material choice).
    first_material: String,
    pub(crate) conditions: Vec<Vec<(String, f64)>>,
}

impl Design {
    /// Checks `config` and the base scene.
    pub fn new(config: DesignConfig) -> Result<Design> {
        let tree = SceneDoc::parse(&config.base)?;
        let scene = tree.scene()?;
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
            let named = tree.table().get("materials").and_then(|m| m.as_table());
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
            && tree.get_str("chain.radius_mm").is_none()
            && !matches!(
                tree.get_str("chain.kind").and_then(|v| v.as_str()),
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
        let first_material = match tree.get_str("chain.materials").and_then(|m| m.as_array()) {
            Some(a) => a.first().and_then(|v| v.as_str()).unwrap_or("sic").to_string(),
            None => "sic".to_string(),
        };
        if !choices.is_empty() && tree.get_str("material").is_some() {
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
                let c = t.into_scene()?.chain.build().map_err(hertzchain_study::Error::from)?;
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
    pub fn scene_tree(&self, x: &[f64]) -> std::result::Result<(SceneDoc, Vec<f64>, Vec<String>), String> {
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
                    let value = match self.tree.get_str(&k.key) {
                        Some(toml::Value::Integer(_)) => toml::Value::Integer(v.round() as i64),
                        _ => toml::Value::Float(v),
                    };
                    tree.set_str(&k.key, value).map_err(message)?;
                }
                // A constraint scales the first radius (all radii with it).
                if self.config.constraint != Constraint::None {
                    let chain = tree
                        .scene()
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
                    tree.set_str("chain.radius_mm", toml::Value::Float(r1 * s))
                        .map_err(message)?;
                }
                Ok((tree, Vec::new(), Vec::new()))
            }
        }
    }

    /// Runs design `x` under every condition.
    pub fn evaluate(&self, x: &[f64], restart: usize) -> Evaluation {
        self.run_prepared(self.prepare(x, restart))
    }

    /// Runs `p`'s chains one at a time and scores them.
    pub(crate) fn run_prepared(&self, p: Prepared) -> Evaluation {
        let cfg = self.run_config();
        let outcomes = p.specs.iter().map(|s| run(s, &cfg)).collect();
        self.score(p, outcomes)
    }

    /// What every condition's run measures: the first peaks, or the maxima
    /// over a run to t_end.
    pub(crate) fn run_config(&self) -> RunConfig {
        let maxima = self.config.objective.over_the_run();
        RunConfig {
            method: self.config.method,
            t_end_us: self.config.t_end_us,
            until: if maxima { Until::TEnd } else { Until::FirstPeaks },
            maxima,
            ..RunConfig::default()
        }
    }

    /// Design `x`'s record and the chains of its conditions, in order, up to
    /// the first that cannot be built (whose status [`Self::score`] gives
    /// once the conditions before it ran).
    pub(crate) fn prepare(&self, x: &[f64], restart: usize) -> Prepared {
        let mut e = Evaluation {
            x: x.to_vec(),
            restart,
            objective: PENALTY,
            radii_mm: Vec::new(),
            materials: Vec::new(),
            mass_mg: f64::NAN,
            length_mm: f64::NAN,
            values: Vec::new(),
            status: Status::Ok,
        };
        let (tree, radii, mats) = match self.scene_tree(x) {
            Ok(t) => t,
            Err(why) => {
                return Prepared {
                    e,
                    specs: Vec::new(),
                    then: Some(Status::Infeasible(why)),
                };
            }
        };
        e.radii_mm = radii;
        e.materials = mats;
        self.prepare_tree(tree, e)
    }

    /// Runs the scene `tree` under every condition into `e`.
    pub(super) fn run_conditions(&self, tree: SceneDoc, e: Evaluation) -> Evaluation {
        self.run_prepared(self.prepare_tree(tree, e))
    }

    /// [`Self::prepare`] from the scene `tree` of a design recorded in `e`.
    fn prepare_tree(&self, tree: SceneDoc, mut e: Evaluation) -> Prepared {
        let mut specs = Vec::with_capacity(self.conditions.len());
        for cond in &self.conditions {
            let mut t = tree.clone();
            for (k, v) in cond {
                if let Err(why) = t.set_str(k, toml::Value::Float(*v)) {
                    return Prepared {
                        e,
                        specs,
                        then: Some(Status::Refused(message(why))),
                    };
                }
            }
            let built = t.into_scene().and_then(|s| {
                let chain = s.chain.build().map_err(hertzchain_study::Error::from)?;
                Ok((s.chain, chain))
            });
            match built {
                Ok((spec, chain)) => {
                    if e.mass_mg.is_nan() {
                        e.mass_mg = chain.mass_mg().iter().sum();
                        e.length_mm = chain.length_mm();
                    }
                    specs.push(spec);
                }
                Err(err) => {
                    return Prepared {
                        e,
                        specs,
                        then: Some(Status::Failed(err.to_string())),
                    };
                }
            }
        }
        Prepared { e, specs, then: None }
    }

    /// The evaluation from the runs of `p`'s chains, condition by condition
    /// (the first failure or missing peak ends it).
    pub(crate) fn score(&self, p: Prepared, outcomes: Vec<hertzchain_study::Result<RunOutcome>>) -> Evaluation {
        let Prepared { mut e, then, .. } = p;
        let mut worst = f64::NEG_INFINITY;
        for out in outcomes {
            // A value that is not a confirmed peak (the largest before
            // t_end) does not count.
            let confirmed = |v: Option<f64>, f: Option<hertzchain_study::PeakFlag>| {
                v.filter(|_| f != Some(hertzchain_study::PeakFlag::Unconfirmed))
            };
            let vals = match out {
                Ok(o) => {
                    let m = o.maxima;
                    [
                        confirmed(o.t_n.value, o.t_n.flag),
                        confirmed(o.f_n.value, o.f_n.flag),
                        m.and_then(|m| m.t_n_max),
                        m.and_then(|m| m.f_n_max),
                        m.map(|m| m.f_wall_max_kn),
                    ]
                }
                Err(err) => {
                    e.status = Status::Failed(err.to_string());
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
                        e.status = Status::NoPeak;
                        return e;
                    }
                }
            }
            worst = worst.max(sum);
        }
        if let Some(status) = then {
            e.status = status;
            return e;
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
