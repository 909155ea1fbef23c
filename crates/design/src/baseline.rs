//! The baseline a design is compared with: the best uniform taper of the
//! same mass or length.

use crate::{config::Constraint, config::Evaluation, config::PENALTY, design::Design, edit::set_chain};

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
    let tree_of = |q: f64| -> hertzchain_study::scene::SceneDoc {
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
            status: crate::Status::Ok,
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
