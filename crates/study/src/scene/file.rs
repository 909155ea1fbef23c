//! The scene file as serde reads it (`SceneFile` and its tables) and its
//! conversion into a chain: materials resolved, shapes and ends built,
//! every value checked with its key named.

use std::collections::BTreeMap;

use hertzchain_core::{ChainSpec, ContactSpec, End, Initial, Material, Shape, units};
use serde::Deserialize;

use super::{RunDef, Scene};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct SceneFile {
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
    #[serde(default)]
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
    pub(super) fn resolve(self) -> std::result::Result<Scene, String> {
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
