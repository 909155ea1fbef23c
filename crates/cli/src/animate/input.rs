//! What an animation reads: the chain's geometry (the series' FILE.json,
//! or a scene) and the series' displacements and colouring values.

use std::path::Path;

use anyhow::{Context, Result, anyhow, bail};
use hertzchain_study::SeriesSidecar;
use hertzchain_study::scene::Scene;

use super::Quantity;
use crate::run::describe;

/// What the picture needs of the chain.
#[derive(Debug)]
pub(super) struct Geometry {
    pub(super) radius_mm: Vec<f64>,
    pub(super) rest_centre_mm: Vec<f64>,
    pub(super) length_mm: f64,
    pub(super) left_wall: bool,
    pub(super) right_wall: bool,
    pub(super) title: String,
}

impl Geometry {
    pub(super) fn from_sidecar(s: &SeriesSidecar) -> Geometry {
        Geometry {
            radius_mm: s.radius_mm.clone(),
            rest_centre_mm: s.rest_centre_mm.clone(),
            length_mm: s.length_mm,
            left_wall: s.left.is_wall(),
            right_wall: s.right.is_wall(),
            title: describe(&s.scene),
        }
    }
}

/// The series' columns that the picture uses, row by row.
#[derive(Debug)]
pub(super) struct Frames {
    pub(super) t_us: Vec<f64>,
    /// Row-major: row r, grain g at `r * n + g`.
    pub(super) u_mm: Vec<f64>,
    pub(super) value: Vec<f64>,
    pub(super) n: usize,
}

impl Frames {
    pub(super) fn read(input: &Path, n: usize, quantity: Quantity) -> Result<Frames> {
        let (prefix, _, _) = quantity.column();
        let (mut rd, header) = crate::plot::open_series(input)?;
        let find = |col: &str| header.iter().position(|h| h == col);
        let mut u_cols = Vec::with_capacity(n);
        let mut v_cols = Vec::with_capacity(n);
        let mut missing = Vec::new();
        for g in 1..=n {
            match (find(&format!("u_mm_g{g}")), find(&format!("{prefix}{g}"))) {
                (Some(u), Some(v)) => {
                    u_cols.push(u);
                    v_cols.push(v);
                }
                _ => missing.push(g),
            }
        }
        if !missing.is_empty() {
            let recorded = n - missing.len();
            bail!(
                "{}: an animation draws every grain, and this series has {recorded} of the chain's {n} grains{} \
                 (missing: {}): write it with --grains-out all{}",
                input.display(),
                if quantity == Quantity::Sensor {
                    " with their sensor columns"
                } else {
                    ""
                },
                list_short(&missing),
                if quantity == Quantity::Sensor {
                    " --sensors all"
                } else {
                    ""
                }
            );
        }
        let mut f = Frames {
            t_us: Vec::new(),
            u_mm: Vec::new(),
            value: Vec::new(),
            n,
        };
        for (row, rec) in rd.records().enumerate() {
            let rec = rec.with_context(|| format!("{}: row {}", input.display(), row + 2))?;
            let num = |i: usize| -> Result<f64> {
                let text = rec.get(i).unwrap_or("");
                let x: f64 = text.parse().map_err(|_| {
                    anyhow!(
                        "{}: row {}, column {}: `{text}` is not a number",
                        input.display(),
                        row + 2,
                        header[i]
                    )
                })?;
                if !x.is_finite() {
                    bail!(
                        "{}: row {}, column {}: {x} is not finite",
                        input.display(),
                        row + 2,
                        header[i]
                    );
                }
                Ok(x)
            };
            let t = num(0)?;
            if f.t_us.last().is_some_and(|&last| t <= last) {
                bail!(
                    "{}: row {}: times must increase (t_us = {t} after {})",
                    input.display(),
                    row + 2,
                    f.t_us[f.t_us.len() - 1]
                );
            }
            f.t_us.push(t);
            for g in 0..n {
                f.u_mm.push(num(u_cols[g])?);
                f.value.push(num(v_cols[g])?);
            }
        }
        if f.t_us.len() < 2 {
            bail!(
                "{}: an animation needs at least two rows of the series, it has {}",
                input.display(),
                f.t_us.len()
            );
        }
        Ok(f)
    }

    pub(super) fn rows(&self) -> usize {
        self.t_us.len()
    }

    /// Displacement and value of every grain at time `t` (linear between
    /// the rows around it).
    pub(super) fn at(&self, t: f64, u: &mut Vec<f64>, value: &mut Vec<f64>) {
        let k = self.t_us.partition_point(|&x| x <= t).clamp(1, self.rows() - 1);
        let (t0, t1) = (self.t_us[k - 1], self.t_us[k]);
        let w = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
        u.clear();
        value.clear();
        for g in 0..self.n {
            let a = (k - 1) * self.n + g;
            let b = k * self.n + g;
            // Displacements from the first row (a loaded start's static
            // compression is not motion).
            u.push((1.0 - w) * self.u_mm[a] + w * self.u_mm[b] - self.u_mm[g]);
            value.push((1.0 - w) * self.value[a] + w * self.value[b]);
        }
    }
}

fn list_short(v: &[usize]) -> String {
    let text: Vec<String> = v.iter().take(8).map(|g| g.to_string()).collect();
    if v.len() > 8 {
        format!("{}, … ({} in all)", text.join(", "), v.len())
    } else {
        text.join(", ")
    }
}

/// The chain's geometry: from the series' FILE.json, else from `--scene`.
pub(super) fn geometry(input: &Path, scene: Option<&Path>) -> Result<Geometry> {
    let sidecar = SeriesSidecar::path_of(input);
    if let Some(path) = scene {
        let s = Scene::load(path)?;
        let chain = s.chain.build()?;
        let spec = hertzchain_study::SeriesSpec {
            path: Some(input.to_path_buf()),
            every: 1,
            grains: Vec::new(),
            contacts: Vec::new(),
            sensors: Vec::new(),
            sample_us: None,
            times: Vec::new(),
        };
        return Ok(Geometry::from_sidecar(&SeriesSidecar::new(&s.chain, &chain, &spec, "")));
    }
    if !sidecar.exists() {
        bail!(
            "{}: no {} beside the series to give the chain's geometry (every `run --series FILE.csv` writes one): \
             give the scene it was run from with --scene FILE.toml",
            input.display(),
            sidecar.display()
        );
    }
    Ok(Geometry::from_sidecar(&SeriesSidecar::load(&sidecar)?))
}
