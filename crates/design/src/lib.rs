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

mod baseline;
mod cache;
mod cmaes;
mod config;
mod design;
mod edit;
mod lanes;
mod objective;
mod output;
mod problem;
mod search;
mod store;

pub use baseline::best_taper;
pub use cache::CHECKPOINT;
pub use cmaes::population as cmaes_population;
pub use config::{Constraint, DesignConfig, Evaluation, KeyRange, Optimizer, PENALTY, Status, Variables};
pub use design::Design;
pub use objective::{Objective, Observable};
pub use output::{hard_sphere_t_n, scene_of_radii, scene_text, write_history};
pub use search::{Found, Start, search};

use std::path::PathBuf;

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
    /// The search was asked to stop; its checkpoint holds every
    /// evaluation made.
    #[error("interrupted after {done} evaluations: the checkpoint in {out} keeps them all; resume to go on")]
    Interrupted {
        /// Evaluations made (and saved).
        done: usize,
        /// The search's folder.
        out: PathBuf,
    },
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

pub(crate) fn invalid(name: &str, value: impl std::fmt::Display, allowed: impl Into<String>) -> Error {
    Error::Invalid {
        name: name.into(),
        value: value.to_string(),
        allowed: allowed.into(),
    }
}

#[cfg(test)]
mod tests {

    use super::*;
    use edit::repair;
    use hertzchain_integrate::Method;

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
    fn both_searches_find_the_best_taper_that_the_one_dimensional_search_finds() {
        // A problem with a known optimum: T_N of an N = 10 chain over its
        // taper q in [0, 0.15] (T_N falls smoothly with q there, so
        // q = 0.15; nearer 0.3 it has fine structure), searched by
        // the swarm through the scene key and by best_taper's grid and
        // golden section on the radii.
        for optimizer in [Optimizer::Swarm, Optimizer::Cmaes] {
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
                optimizer,
                particles: 8,
                restarts: 1,
                seed: 7,
                method: Method::Rk45(hertzchain_integrate::Rk45Settings::default()),
                t_end_us: 1000.0,
            };
            let design = Design::new(config).unwrap();
            let dir = std::env::temp_dir().join(format!("hertzchain-design-{}-{optimizer:?}", std::process::id()));
            let found = search(&design, &dir, Start::Over, None, &|_, _| {}, &|| false).unwrap();
            let (q, taper) = best_taper(&design, 0.15).unwrap();
            assert!(
                (found.best.x[0] - 0.15).abs() < 1e-6,
                "{optimizer:?}: q = {}",
                found.best.x[0]
            );
            assert!((q - 0.15).abs() < 1e-4, "1-D search: q = {q}");
            let rel = (found.best.objective - taper.objective).abs() / taper.objective;
            assert!(
                rel < 1e-3,
                "{optimizer:?} {} vs 1-D {}",
                found.best.objective,
                taper.objective
            );
            let _ = std::fs::remove_dir_all(dir);
        }
    }

    #[test]
    fn a_verlet_generation_in_the_lanes_equals_one_design_at_a_time() {
        // Maxima over a run to t_end (lossless, two impact speeds) and first
        // peaks (two losses, some of which the lanes hand back where a
        // contact may slide), two robust conditions per design: every
        // evaluation is the one-at-a-time one, bit for bit.
        for (objective, omega, robust) in [
            ("f_n_max", 0.0, ("impulse.velocity_mm_per_us", vec![0.01, 0.02])),
            ("0.5*f_n+0.5*t_n", 0.05, ("omega", vec![0.0, 0.08])),
        ] {
            let config = DesignConfig {
                base: format!("omega = {omega}\n[chain]\nkind = \"tapered\"\ngrains = 12\ntaper = 0.1\n"),
                variables: Variables::Keys(vec![
                    KeyRange {
                        key: "chain.taper".into(),
                        lo: 0.0,
                        hi: 0.2,
                    },
                    KeyRange {
                        key: "chain.grains".into(),
                        lo: 4.0,
                        hi: 16.0,
                    },
                ]),
                materials: Vec::new(),
                objective: Objective::parse(objective).unwrap(),
                robust: vec![(robust.0.into(), robust.1)],
                constraint: Constraint::None,
                evaluations: 10,
                optimizer: Optimizer::Swarm,
                particles: 4,
                restarts: 1,
                seed: 1,
                method: Method::Verlet { dt_us: None },
                t_end_us: 60.0,
            };
            let design = Design::new(config).unwrap();
            let xs: Vec<Vec<f64>> = (0..20)
                .map(|i| vec![0.01 * i as f64, 4.0 + (i * 7 % 13) as f64])
                .collect();
            let (lanes, paths) = design.evaluate_all_paths(&xs, 0, Some(hertzchain_integrate::LaneKernel::detect()));
            let (alone, alone_paths) = design.evaluate_all_paths(&xs, 0, None);
            assert_eq!(lanes, alone, "{objective}");
            // One chain per design and condition, each counted once; the
            // batched path runs some in the lanes, the reference none.
            assert_eq!(alone_paths.scalar, 2 * xs.len(), "{objective}: {alone_paths:?}");
            assert_eq!(alone_paths.total(), alone_paths.scalar);
            assert_eq!(paths.total(), 2 * xs.len(), "{objective}: {paths:?}");
            assert!(paths.lanes >= xs.len(), "{objective}: {paths:?}");
            assert!(
                lanes.iter().filter(|e| e.status == Status::Ok).count() >= 15,
                "{objective}: {lanes:?}"
            );
        }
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
