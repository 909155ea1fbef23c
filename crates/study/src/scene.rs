//! Scene files (TOML): everything a chain and a run can be told.
//!
//! ```toml
//! omega = 0.05                    # restitutive loss ω (Eq. 5), default 0
//!
//! [chain]                         # kind = tapered | inverse | monodisperse | explicit
//! kind = "tapered"
//! grains = 20
//! taper = 0.1
//! radius_mm = 5.0                 # grain 1, default 5 mm
//!
//! [material]                      # grain material, default SiC
//! density_mg_per_mm3 = 3.2
//! d_coef_mm2_per_kn = 0.003266    # or youngs_modulus_gpa + poisson_ratio
//!
//! [materials.steel]               # named materials for explicit chains and walls
//! density_mg_per_mm3 = 7.8
//! youngs_modulus_gpa = 200.0
//! poisson_ratio = 0.3
//!
//! [left]                          # kind = wall | free; default a wall of the grain material
//! kind = "wall"
//! material = "steel"
//!
//! [right]
//! kind = "free"
//!
//! [contact]                       # F = k δ^n; default Hertz: n = 1.5, k = √R_eff / D
//! exponent = 1.5                  # 1 ≤ n ≤ 10 (1 linear spring, 2 cone)
//! stiffness_kn_per_mm_n = 2000.0  # optional: one k for every contact, kN/mm^n
//!
//! [disorder]                      # seeded: each radius (or mass) × a draw of mean 1
//! radius_rel = 0.05               # its standard deviation (or mass_rel)
//! distribution = "uniform"        # uniform | normal | lognormal
//! seed = 1
//! ensemble = 100                  # realisations, seeds S, S + 1, … (optional)
//!
//! [load]                          # precompression between the walls (optional):
//! force_kn = 0.01                 # every contact carries F0 at t = 0 …
//! # right_wall_displacement_mm = 0.002   # … or the right wall is pushed in by d
//!
//! [body_force]                    # gravity along the chain (optional): the column
//! acceleration_mm_per_us2 = 9.81e-9   # rests on the wall it points to (right for g > 0)
//!
//! [dissipation]                   # viscous losses (optional), with or without ω:
//! model = "viscous"               # dashpot γ dδ/dt, or "kuwabara-kono": γ δ^{1/2} dδ/dt
//! gamma = 0.05                    # kN·µs/mm (kuwabara-kono: kN·µs/mm^{3/2})
//! drag = 0.0                      # on-site drag −η v on every grain, kN·µs/mm
//!
//! [left.motion]                   # a moving wall (optional; left or right, the end a wall):
//! kind = "sine"                   # u = A sin(2π f t); or "ramp" (u = A t/T, then A), "pulse"
//! amplitude_mm = 1e-5             # (u = A sin²(π t/T), then 0), "table" (t_us, u_mm from (0, 0))
//! frequency_khz = 20.0            # sine only; duration_us: how long (ramp, pulse; optional for sine)
//!
//! [[force]]                       # a force on a grain (optional, repeatable), + towards grain N:
//! grain = 1                       # counted from 1
//! kind = "half-sine"              # F = A sin(π (t − t0)/T) on [t0, t0 + T]; or "step" (A on
//! amplitude_kn = 2.0              # [t0, t0 + T), T optional) or "table" (t_us, f_kn; 0 outside)
//! duration_us = 10.0
//! start_us = 0.0                  # t0, default 0
//!
//! [impulse]                       # velocity_mm_per_us (grain 1) or velocities_mm_per_us (all);
//!                                 # a loaded, weighed or driven chain without one starts at rest
//! velocity_mm_per_us = 0.01
//!
//! [run]
//! integrator = "verlet"           # verlet | rk45 (then rtol, atol)
//! dt_us = 0.001
//! t_end_us = 1000.0
//! until = "first-peaks"           # auto | first-peaks | t-end
//! max_steps = 100000000           # stop cleanly after this many steps
//! ```
//!
//! An explicit chain lists `radii_mm`, optionally `materials` (names, one per
//! grain; "sic" is predefined) and `gaps_mm` (one per contact that exists,
//! wall contacts included, from the left). A pattern chain repeats a unit:
//!
//! ```toml
//! [chain]
//! kind = "pattern"
//! unit = [{ radius_mm = 5.0 }, { radius_mm = 1.5, material = "steel" }]
//! repeat = 8                      # units
//! taper = 0.05                    # each unit (1 − q) × the one before; default 0
//! tail = [{ radius_mm = 2.0 }]    # optional grains after the last unit
//! ```
//!
//! With a drive, T_in of the ratios is the initial kinetic energy plus the
//! work the drive did by the end of the run (a force pulse that is over
//! before the first peaks counts whole); a chain driven from rest reports
//! no ratios. A sine wall drive runs to t_end under `until = "auto"` and
//! reports its transmission ([`crate::TransmissionProbe`]).
//!
//! Unknown keys are errors.

use std::collections::BTreeMap;
use std::path::Path;

use hertzchain_core::{ChainSpec, ContactSpec, End, Initial, Material, Shape, units};
use serde::Deserialize;

use hertzchain_integrate::{Method, Rk45Settings};

use crate::{Error, Result, RunConfig, SeriesSpec, Until};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    #[serde(default)]
    omega: f64,
    chain: ChainDef,
    material: Option<MaterialDef>,
    #[serde(default)]
    materials: BTreeMap<String, MaterialDef>,
    left: Option<EndDef>,
    right: Option<EndDef>,
    impulse: Option<ImpulseDef>,
    run: Option<RunDef>,
    #[serde(default)]
    contact: ContactSpec,
    disorder: Option<DisorderDef>,
    load: Option<LoadDef>,
    body_force: Option<hertzchain_core::BodyForce>,
    dissipation: Option<hertzchain_core::Dissipation>,
    #[serde(default)]
    force: Vec<hertzchain_core::Forcing>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct LoadDef {
    force_kn: Option<f64>,
    right_wall_displacement_mm: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DisorderDef {
    radius_rel: Option<f64>,
    mass_rel: Option<f64>,
    distribution: hertzchain_core::Distribution,
    #[serde(default)]
    seed: u64,
    ensemble: Option<u32>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct UnitGrain {
    radius_mm: f64,
    material: Option<String>,
}

fn wall_kind() -> EndKind {
    EndKind::Wall
}

fn paper_radius() -> f64 {
    units::PAPER_RADIUS_MM
}

#[derive(Debug, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
enum ChainDef {
    Tapered {
        grains: usize,
        taper: f64,
        #[serde(default = "paper_radius")]
        radius_mm: f64,
    },
    Inverse {
        grains: usize,
        taper: f64,
        #[serde(default = "paper_radius")]
        radius_mm: f64,
    },
    Monodisperse {
        grains: usize,
        #[serde(default = "paper_radius")]
        radius_mm: f64,
    },
    Explicit {
        radii_mm: Vec<f64>,
        materials: Option<Vec<String>>,
        gaps_mm: Option<Vec<f64>>,
    },
    Pattern {
        unit: Vec<UnitGrain>,
        repeat: usize,
        #[serde(default)]
        taper: f64,
        #[serde(default)]
        tail: Vec<UnitGrain>,
    },
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct MaterialDef {
    density_mg_per_mm3: f64,
    d_coef_mm2_per_kn: Option<f64>,
    youngs_modulus_gpa: Option<f64>,
    poisson_ratio: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
enum EndKind {
    Wall,
    Free,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct EndDef {
    #[serde(default = "wall_kind")]
    kind: EndKind,
    material: Option<String>,
    motion: Option<hertzchain_core::Motion>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ImpulseDef {
    velocity_mm_per_us: Option<f64>,
    velocities_mm_per_us: Option<Vec<f64>>,
}

/// Run settings a scene file may carry; command-line flags override them.
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunDef {
    /// The integrator: "verlet", "verlet-plain" or "rk45".
    pub integrator: Option<crate::Integrator>,
    /// Verlet step, µs.
    pub dt_us: Option<f64>,
    /// RK45 relative tolerance.
    pub rtol: Option<f64>,
    /// RK45 absolute tolerance (relative to the scene's scales).
    pub atol: Option<f64>,
    /// End time, µs.
    pub t_end_us: Option<f64>,
    /// When to stop.
    pub until: Option<Until>,
    /// Stop cleanly after this many steps.
    pub max_steps: Option<u64>,
}

impl RunDef {
    /// These settings with every field that `over` sets replaced by its
    /// value (command-line flags over a scene file's `[run]`).
    pub fn overlay(&self, over: &RunDef) -> RunDef {
        RunDef {
            integrator: over.integrator.or(self.integrator),
            dt_us: over.dt_us.or(self.dt_us),
            rtol: over.rtol.or(self.rtol),
            atol: over.atol.or(self.atol),
            t_end_us: over.t_end_us.or(self.t_end_us),
            until: over.until.or(self.until),
            max_steps: over.max_steps.or(self.max_steps),
        }
    }

    /// The typed run these settings describe, with a time series and
    /// energy bookkeeping if asked.
    ///
    /// The defaults, stated once: RK45 at rtol = atol =
    /// [`Rk45Settings::DEFAULT_RTOL`]; velocity Verlet at its default step
    /// instead when a step is given or a series is written without
    /// `sample_us` (uniform samples come from fixed steps); t_end = 1000 µs
    /// (the paper's 1 ms); stop at the first peaks unless a series is
    /// written; no step budget.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidSetting`] for settings of the other integrator
    /// (`rtol`/`atol` with Verlet, `dt` with RK45), an RK45 series without
    /// a sample interval, a sample interval with Verlet, `max_steps = 0`.
    pub fn to_config(&self, series: Option<SeriesSpec>, energy: bool) -> Result<RunConfig> {
        let bad = |name: &str, value: String, allowed: &str| Error::InvalidSetting {
            name: name.into(),
            value,
            allowed: allowed.into(),
        };
        let sampled = series.as_ref().is_some_and(|s| s.sample_us.is_some());
        let fixed_step = self.dt_us.is_some() || (series.is_some() && !sampled);
        let integrator = self.integrator.unwrap_or(if fixed_step {
            crate::Integrator::Verlet
        } else {
            crate::Integrator::Rk45
        });
        let method = match integrator {
            crate::Integrator::Rk45 => {
                if let Some(dt) = self.dt_us {
                    return Err(bad(
                        "--dt",
                        dt.to_string(),
                        "--dt sets the Verlet step; the RK45 integrator adapts its step to --rtol/--atol",
                    ));
                }
                if series.is_some() && !sampled {
                    return Err(bad(
                        "--series",
                        "rk45".into(),
                        "--series with --integrator rk45 needs --sample-us US (the interval of the samples taken \
                         from its dense output; its steps are not uniform), e.g. --sample-us 0.01",
                    ));
                }
                let rtol = self.rtol.unwrap_or(Rk45Settings::DEFAULT_RTOL);
                Method::Rk45(Rk45Settings::new(rtol, self.atol.unwrap_or(rtol)))
            }
            verlet => {
                if let Some(r) = self.rtol.or(self.atol) {
                    return Err(bad(
                        "--rtol/--atol",
                        r.to_string(),
                        "--rtol and --atol set the RK45 tolerances; add --integrator rk45 (Verlet takes --dt)",
                    ));
                }
                if sampled {
                    return Err(bad(
                        "--sample-us",
                        "verlet".into(),
                        "--sample-us samples the RK45 dense output; a Verlet series takes every K-th step (--every K)",
                    ));
                }
                if verlet == crate::Integrator::VerletPlain {
                    Method::VerletPlain { dt_us: self.dt_us }
                } else {
                    Method::Verlet { dt_us: self.dt_us }
                }
            }
        };
        if self.max_steps == Some(0) {
            return Err(bad("--max-steps", "0".into(), "give a budget of at least one step"));
        }
        Ok(RunConfig {
            method,
            t_end_us: self.t_end_us.unwrap_or(units::PAPER_T_END_US),
            until: self.until.unwrap_or_default(),
            ratios: true,
            energy,
            series,
            max_steps: self.max_steps,
            maxima: false,
        })
    }
}

/// A parsed scene: the chain and the run settings it names.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// The chain.
    pub chain: ChainSpec,
    /// Run settings from the file's `[run]` table.
    pub run: RunDef,
    /// `[disorder] ensemble = M`: run M realisations, seeds S, S + 1, …
    pub ensemble: Option<u32>,
}

impl Scene {
    /// Reads and parses a scene file.
    pub fn load(path: &Path) -> Result<Scene> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::Scene {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Scene::parse_text(&text).map_err(|message| Error::Scene {
            path: path.to_path_buf(),
            message,
        })
    }

    /// Parses scene text; the error ([`Error::InvalidScene`]) names the
    /// key, line and column.
    ///
    /// ```
    /// use hertzchain_study::{run, scene::Scene};
    ///
    /// let scene = Scene::parse(
    ///     "omega = 0.05\n[chain]\nkind = \"tapered\"\ngrains = 10\ntaper = 0.05\n[run]\nintegrator = \"rk45\"\n",
    /// )?;
    /// let out = run(&scene.chain, &scene.run.to_config(None, false)?)?;
    /// assert!(out.t_n.unwrap() > 0.0 && out.t_n.unwrap() < 1.0);
    /// // Unknown keys are errors that name the key and its line.
    /// let e = Scene::parse("omgea = 0.1\n[chain]\nkind = \"tapered\"\ngrains = 3\ntaper = 0.1\n").unwrap_err();
    /// assert!(e.to_string().contains("omgea") && e.to_string().contains("line 1"));
    /// # Ok::<(), hertzchain_study::Error>(())
    /// ```
    pub fn parse(text: &str) -> Result<Scene> {
        Scene::parse_text(text).map_err(|message| Error::InvalidScene { message })
    }

    fn parse_text(text: &str) -> std::result::Result<Scene, String> {
        let file: SceneFile = toml::from_str(text).map_err(|e| e.to_string().trim_end().to_string())?;
        file.resolve()
    }

    /// The value tree of scene text (checked to be a scene), for a sweep
    /// that sets keys in it ([`set_key`], [`Scene::from_tree`]).
    pub fn parse_tree(text: &str) -> Result<toml::Table> {
        Scene::parse(text)?;
        toml::from_str(text).map_err(|e| Error::InvalidScene {
            message: e.to_string().trim_end().to_string(),
        })
    }

    /// The scene a value tree describes (the same checks as [`Scene::parse`]).
    pub fn from_tree(tree: toml::Table) -> Result<Scene> {
        let file: SceneFile =
            toml::Value::Table(tree)
                .try_into()
                .map_err(|e: toml::de::Error| Error::InvalidScene {
                    message: e.to_string().trim_end().to_string(),
                })?;
        file.resolve().map_err(|message| Error::InvalidScene { message })
    }
}

/// The value at the dotted `key` of a scene's value tree, if any.
pub fn get_key<'t>(tree: &'t toml::Table, key: &str) -> Option<&'t toml::Value> {
    let mut parts = key.split('.');
    let mut v = tree.get(parts.next()?)?;
    for p in parts {
        v = v.as_table()?.get(p)?;
    }
    Some(v)
}

/// Sets the dotted `key` (`chain.taper`, `omega`, `load.force_kn`, …) of a
/// scene's value tree to `value`, creating the tables on its path; a path
/// through a value that is not a table is refused. Whether the key exists
/// in a scene is for [`Scene::from_tree`] to say (unknown keys are errors
/// that list the known ones).
pub fn set_key(tree: &mut toml::Table, key: &str, value: toml::Value) -> std::result::Result<(), String> {
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(format!(
            "`{key}` is not a scene key: give a dotted path such as chain.taper or omega"
        ));
    }
    let mut table = tree;
    for (depth, part) in parts[..parts.len() - 1].iter().enumerate() {
        let entry = table
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        table = match entry {
            toml::Value::Table(t) => t,
            _ => {
                return Err(format!(
                    "`{key}`: `{}` is a value, not a table of keys",
                    parts[..=depth].join(".")
                ));
            }
        };
    }
    table.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}

impl MaterialDef {
    fn resolve(&self, name: &str) -> std::result::Result<Material, String> {
        let m = match (self.d_coef_mm2_per_kn, self.youngs_modulus_gpa, self.poisson_ratio) {
            (Some(d), None, None) => Material::new(self.density_mg_per_mm3, d),
            (None, Some(e), Some(s)) => Material::from_moduli(self.density_mg_per_mm3, e, s),
            _ => {
                return Err(format!(
                    "material `{name}`: give either d_coef_mm2_per_kn, or youngs_modulus_gpa \
                     together with poisson_ratio (not both, not neither)"
                ));
            }
        };
        m.map_err(|e| format!("material `{name}`: {e}"))
    }
}

impl SceneFile {
    fn resolve(self) -> std::result::Result<Scene, String> {
        let material = match &self.material {
            Some(m) => m.resolve("material")?,
            None => Material::silicon_carbide(),
        };
        let mut named = BTreeMap::new();
        named.insert("sic".to_string(), Material::silicon_carbide());
        for (name, def) in &self.materials {
            named.insert(name.clone(), def.resolve(name)?);
        }
        let lookup = |name: &str| {
            named.get(name).copied().ok_or_else(|| {
                format!(
                    "unknown material `{name}`: define it under [materials.{name}] (known: {})",
                    named.keys().cloned().collect::<Vec<_>>().join(", ")
                )
            })
        };
        let mut grain_materials = None;
        let mut gaps = None;
        let shape = match self.chain {
            ChainDef::Tapered {
                grains,
                taper,
                radius_mm,
            } => Shape::Tapered {
                grains,
                taper,
                radius_mm,
            },
            ChainDef::Inverse {
                grains,
                taper,
                radius_mm,
            } => Shape::Inverse {
                grains,
                taper,
                radius_mm,
            },
            ChainDef::Monodisperse { grains, radius_mm } => Shape::Monodisperse { grains, radius_mm },
            ChainDef::Explicit {
                radii_mm,
                materials,
                gaps_mm,
            } => {
                if let Some(names) = materials {
                    grain_materials = Some(
                        names
                            .iter()
                            .map(|n| lookup(n))
                            .collect::<std::result::Result<Vec<_>, _>>()?,
                    );
                }
                gaps = gaps_mm;
                Shape::Explicit { radii_mm }
            }
            ChainDef::Pattern {
                unit,
                repeat,
                taper,
                tail,
            } => {
                // Materials named in the unit or tail give every grain its
                // own; the rest take the chain's material.
                if unit.iter().chain(&tail).any(|g| g.material.is_some()) {
                    let pick = |g: &UnitGrain| g.material.as_deref().map_or(Ok(material), lookup);
                    let unit_m = unit.iter().map(pick).collect::<std::result::Result<Vec<_>, _>>()?;
                    let tail_m = tail.iter().map(pick).collect::<std::result::Result<Vec<_>, _>>()?;
                    let total = unit.len().saturating_mul(repeat).saturating_add(tail.len());
                    if total <= hertzchain_core::MAX_GRAINS {
                        let mut all = Vec::with_capacity(total);
                        for _ in 0..repeat {
                            all.extend_from_slice(&unit_m);
                        }
                        all.extend_from_slice(&tail_m);
                        grain_materials = Some(all);
                    }
                }
                Shape::Pattern {
                    unit_mm: unit.iter().map(|g| g.radius_mm).collect(),
                    repeat,
                    taper,
                    tail_mm: tail.iter().map(|g| g.radius_mm).collect(),
                }
            }
        };
        let first = grain_materials.as_ref().map_or(material, |m: &Vec<Material>| m[0]);
        let last = grain_materials
            .as_ref()
            .map_or(material, |m: &Vec<Material>| m[m.len() - 1]);
        let end = |def: &Option<EndDef>, default: Material| -> std::result::Result<End, String> {
            match def {
                None => Ok(End::Wall { material: default }),
                Some(EndDef {
                    kind: EndKind::Free,
                    material: Some(_),
                    ..
                }) => Err("a free end has no material".to_string()),
                Some(EndDef {
                    kind: EndKind::Free,
                    motion: Some(_),
                    ..
                }) => Err("a free end cannot be moved: only a wall has a [left.motion] or [right.motion]".to_string()),
                Some(EndDef {
                    kind: EndKind::Free, ..
                }) => Ok(End::Free),
                Some(EndDef {
                    kind: EndKind::Wall,
                    material,
                    ..
                }) => Ok(End::Wall {
                    material: match material {
                        Some(n) => lookup(n)?,
                        None => default,
                    },
                }),
            }
        };
        let left = end(&self.left, first)?;
        let right = end(&self.right, last)?;
        let load = match self.load {
            None => None,
            Some(LoadDef {
                force_kn: Some(f),
                right_wall_displacement_mm: None,
            }) => Some(hertzchain_core::Load::Force { force_kn: f }),
            Some(LoadDef {
                force_kn: None,
                right_wall_displacement_mm: Some(d),
            }) => Some(hertzchain_core::Load::RightWallDisplacement { displacement_mm: d }),
            Some(_) => {
                return Err(
                    "[load]: give exactly one of force_kn (the static force on every contact) \
                            or right_wall_displacement_mm (the right wall pushed in)"
                        .to_string(),
                );
            }
        };
        let drive = hertzchain_core::Drive {
            left: self.left.as_ref().and_then(|e| e.motion.clone()),
            right: self.right.as_ref().and_then(|e| e.motion.clone()),
            forces: self.force.clone(),
        };
        let drive = (!drive.is_empty()).then_some(drive);
        let initial = match self.impulse {
            // A loaded, weighed or driven chain without an [impulse] starts
            // at rest.
            None if load.is_some() || self.body_force.is_some() || drive.is_some() => Initial::Struck {
                velocity_mm_per_us: 0.0,
            },
            None => Initial::Struck {
                velocity_mm_per_us: units::PAPER_VELOCITY_MM_PER_US,
            },
            Some(ImpulseDef {
                velocity_mm_per_us: Some(v),
                velocities_mm_per_us: None,
            }) => Initial::Struck { velocity_mm_per_us: v },
            Some(ImpulseDef {
                velocity_mm_per_us: None,
                velocities_mm_per_us: Some(v),
            }) => Initial::Velocities {
                velocities_mm_per_us: v,
            },
            Some(_) => {
                return Err("[impulse]: give exactly one of velocity_mm_per_us (grain 1) \
                            or velocities_mm_per_us (one per grain)"
                    .to_string());
            }
        };
        let (disorder, ensemble) = match self.disorder {
            None => (None, None),
            Some(d) => {
                let (relative, on_mass) = match (d.radius_rel, d.mass_rel) {
                    (Some(r), None) => (r, false),
                    (None, Some(m)) => (m, true),
                    _ => {
                        return Err(
                            "[disorder]: give exactly one of radius_rel (radii) or mass_rel (masses)".to_string(),
                        );
                    }
                };
                if d.ensemble == Some(0) {
                    return Err("[disorder]: ensemble = 0; give at least one realisation".to_string());
                }
                (
                    Some(hertzchain_core::Disorder {
                        relative,
                        on_mass,
                        distribution: d.distribution,
                        seed: d.seed,
                    }),
                    d.ensemble,
                )
            }
        };
        Ok(Scene {
            chain: ChainSpec {
                shape,
                material,
                grain_materials,
                left,
                right,
                omega: self.omega,
                initial,
                gaps_mm: gaps,
                contact: self.contact,
                disorder,
                load,
                body_force: self.body_force,
                dissipation: self.dissipation,
                drive,
            },
            run: self.run.unwrap_or_default(),
            ensemble,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimal_scene_is_the_paper_chain() {
        let s = Scene::parse("[chain]\nkind = \"tapered\"\ngrains = 20\ntaper = 0.1\n").unwrap();
        assert_eq!(s.chain, ChainSpec::doney_sen_tapered(20, 0.1, 0.0));
    }

    #[test]
    fn explicit_scene_with_materials() {
        let s = Scene::parse(
            r#"
omega = 0.02
[chain]
kind = "explicit"
radii_mm = [5.0, 4.0, 3.0]
materials = ["sic", "steel", "sic"]
gaps_mm = [0.0, 0.1, 0.0]
[materials.steel]
density_mg_per_mm3 = 7.8
youngs_modulus_gpa = 200.0
poisson_ratio = 0.3
[left]
kind = "wall"
material = "steel"
[right]
kind = "free"
[impulse]
velocities_mm_per_us = [0.01, 0.0, -0.01]
[run]
dt_us = 0.002
until = "t-end"
"#,
        )
        .unwrap();
        let chain = s.chain.build().unwrap();
        assert_eq!(chain.len(), 3);
        assert_eq!(chain.right(), End::Free);
        assert!((chain.material()[1].density_mg_per_mm3 - 7.8).abs() < 1e-15);
        assert_eq!(chain.gap_mm(), &[0.0, 0.1, 0.0, 0.0]);
        assert_eq!(s.run.until, Some(Until::TEnd));
    }

    fn err(text: &str) -> String {
        Scene::parse(text).unwrap_err().to_string()
    }

    #[test]
    fn errors_name_the_problem() {
        let e = err("omgea = 0.1\n[chain]\nkind = \"tapered\"\ngrains = 3\ntaper = 0.1\n");
        assert!(e.contains("omgea") && e.contains("line 1"), "{e}");
        let e = err("[chain]\nkind = \"tapered\"\ngrains = 3\ntaper = 0.1\nradius = 2\n");
        assert!(e.contains("radius"), "{e}");
        let e = err("[chain]\nkind = \"tapered\"\ngrains = = 3\n");
        assert!(e.contains("line 3"), "{e}");
        let e = err("[chain]\nkind = \"conical\"\ngrains = 3\n");
        assert!(e.contains("conical"), "{e}");
        let e = err("[chain]\nkind = \"monodisperse\"\ngrains = 3\n[left]\nkind = \"wall\"\nmaterial = \"gold\"\n");
        assert!(e.contains("gold"), "{e}");
        let e = err("[chain]\nkind = \"monodisperse\"\ngrains = 3\n[material]\ndensity_mg_per_mm3 = 3.0\n");
        assert!(e.contains("d_coef_mm2_per_kn"), "{e}");
    }
}
