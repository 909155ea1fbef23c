//! What a design search minimises: the observables of a run (T_N, F_N,
//! their maxima, the far wall's force) and their weighted, worst-case
//! combination.

use crate::{Result, invalid};
use serde::{Deserialize, Serialize};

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

    /// Every observable, in the order of [`crate::Evaluation::values`] and
    /// `history.csv`.
    pub const ALL: [Observable; 5] = [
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

    pub(super) fn over_the_run(&self) -> bool {
        self.terms.iter().any(|t| t.1.over_the_run())
    }
}
