//! Edits of the base scene for a design (scene keys, radii and materials)
//! and the repair that meets the mass or length constraint.

use crate::{Result, config::Constraint, invalid};
use hertzchain_study::scene::SceneDoc;

/// Refuses a key the scene does not have, or a value it cannot take.
pub(super) fn check_key(tree: &SceneDoc, key: &str, v: f64) -> Result<()> {
    let mut t = tree.clone();
    let value = match tree.get_str(key) {
        Some(toml::Value::Integer(_)) => toml::Value::Integer(v.round() as i64),
        _ => toml::Value::Float(v),
    };
    t.set_str(key, value).map_err(|e| invalid(key, v, message(e)))?;
    t.into_scene()
        .map_err(|e| invalid(key, v, format!("a scene key the base scene can take: {e}")))?;
    Ok(())
}

/// What a scene edit's error says, without the error kind's prefix.
pub(crate) fn message(e: hertzchain_study::Error) -> String {
    match e {
        hertzchain_study::Error::InvalidScene { message } => message,
        e => e.to_string(),
    }
}

/// Writes an explicit chain of radii `r` (and materials, if given) into
/// `tree`'s `[chain]`, keeping the base's materials list where it has one
/// of the right length.
pub(super) fn set_chain(tree: &mut SceneDoc, r: &[f64], mats: &[String]) -> Result<()> {
    let base_mats = tree.get_str("chain.materials").cloned();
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
    tree.set_str("chain", toml::Value::Table(chain))?;
    Ok(())
}

/// The constraint's repair: radii s·x clamped to [lo, hi], with s found by
/// bisection so that the mass Σ c_i r_i³ (or the length Σ 2 r_i) is the
/// target's (monotone in s).
pub(super) fn repair(
    x: &[f64],
    coef: &[f64],
    lo: f64,
    hi: f64,
    c: Constraint,
) -> std::result::Result<Vec<f64>, String> {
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
