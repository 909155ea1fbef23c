//! A search's outputs: a design's scene file, its hard-sphere estimate and
//! the history CSV.

use crate::edit::message;
use crate::{
    Error, Result, config::Evaluation, config::Variables, design::Design, edit::set_chain, invalid,
    objective::Observable,
};
use hertzchain_integrate::Method;
use hertzchain_study::scene::Scene;
use std::path::Path;

/// The scene of the base with its chain replaced by an explicit chain of
/// `radii` (the base's materials, or `materials` when given), under the
/// first robust condition.
pub fn scene_of_radii(design: &Design, radii: &[f64], materials: &[String]) -> Result<Scene> {
    let mut t = design.tree.clone();
    set_chain(&mut t, radii, materials)?;
    for (k, v) in &design.conditions[0] {
        t.set_str(k, toml::Value::Float(*v))
            .map_err(|why| invalid(k, v, message(why)))?;
    }
    Ok(t.into_scene()?)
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
        tree.set_str(k, toml::Value::Float(*v))
            .map_err(|why| invalid(k, v, message(why)))?;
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
    tree.set_str("run", toml::Value::Table(run))?;
    let body = tree.to_toml().map_err(|e| invalid("design", "best", message(e)))?;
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
        row.push(e.status.to_string());
        w.write_record(&row).map_err(|e| io(&e))?;
    }
    w.flush().map_err(|e| io(&e))
}
