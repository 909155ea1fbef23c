//! `search`: CMA-ES ([`crate::cmaes`]) or argmin's particle swarm, with
//! restarts and a seeded start, resumable from the checkpoint.

use crate::{
    Error, Optimizer, Result, cache::CHECKPOINT, cache::Cache, cache::key, config::Evaluation, design::Design, invalid,
    problem::Problem, store::load, store::save,
};
use argmin::core::Executor;
use argmin::solver::particleswarm::{Particle, ParticleSwarm};
use rand_xoshiro::Xoroshiro128Plus;
use rand_xoshiro::rand_core::{RngCore, SeedableRng};
use std::path::Path;
use std::sync::Mutex;
use std::time::Instant;

/// How a search treats a checkpoint already in its folder.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Start {
    /// Refuse to touch it.
    New,
    /// Continue from it (the same search only).
    Resume,
    /// Delete it and start over.
    Over,
}

/// What a search found.
#[derive(Clone, Debug)]
pub struct Found {
    /// The best design.
    pub best: Evaluation,
    /// Every evaluation, in the order they were made.
    pub history: Vec<Evaluation>,
    /// Proposals answered from the history instead of run: a design evaluated
    /// earlier in this run (the swarm proposed it again) or read from the
    /// checkpoint.
    pub reused: usize,
    /// How many chains of this run's evaluations (one per condition) ran
    /// in SIMD lanes, on their own, or rerun on their own after a lane met
    /// a contact that may slide.
    pub paths: hertzchain_study::batch::PathCounts,
}

/// Runs (or resumes) the search, keeping its checkpoint in `out`;
/// `progress(evaluations, best)` is called after every generation.
/// `seed_x`: a design put into the first swarm (e.g. the best uniform
/// taper), so the search starts from it. `stop()` is asked before every
/// generation: once it answers true the search saves its checkpoint and
/// returns [`Error::Interrupted`] (resume to go on; nothing is lost).
pub fn search(
    design: &Design,
    out: &Path,
    start: Start,
    seed_x: Option<Vec<f64>>,
    progress: &(dyn Fn(usize, f64) + Sync),
    stop: &(dyn Fn() -> bool + Sync),
) -> Result<Found> {
    std::fs::create_dir_all(out).map_err(|e| Error::Io {
        path: out.to_path_buf(),
        message: e.to_string(),
    })?;
    let path = out.join(CHECKPOINT);
    match start {
        Start::Over => {
            let _ = std::fs::remove_file(&path);
        }
        Start::New if path.exists() => {
            return Err(Error::Io {
                path,
                message: "a search was already made here: pass `resume` to continue it, or `force` to start over"
                    .into(),
            });
        }
        _ => {}
    }
    let history = load(out, &design.config)?;
    let index = history.iter().enumerate().map(|(i, e)| (key(&e.x), i)).collect();
    let cache = Mutex::new(Cache {
        index,
        history,
        reused: 0,
        paths: Default::default(),
        dirty: false,
        last_save: Instant::now(),
    });
    let cfg = &design.config;
    let per = cfg.evaluations / cfg.restarts;
    let iters = (per / cfg.particles).saturating_sub(1) as u64;
    let (lo, hi) = design.bounds();
    for r in 0..cfg.restarts {
        let problem = Problem {
            design,
            cache: &cache,
            restart: r,
            out,
            progress,
            stop,
        };
        let seed = cfg.seed.wrapping_add(r as u64);
        if cfg.optimizer == Optimizer::Cmaes {
            // (Each restart from its own seed; the first from the seed
            // design, the others from a uniform point of the box.)
            let generations = per / crate::cmaes::population(lo.len());
            let x0 = if r == 0 { seed_x.as_deref() } else { None };
            let ran = crate::cmaes::minimise(&lo, &hi, x0, generations, seed, &mut |xs| problem.bulk(xs));
            match ran {
                Ok(()) => continue,
                Err(_) if stop() => return Err(interrupted(out, design, &cache)?),
                Err(e) => return Err(invalid("search", e, "a search whose evaluations can be recorded")),
            }
        }
        let solver = ParticleSwarm::new((lo.clone(), hi.clone()), cfg.particles)
            .with_rng_generator(Xoroshiro128Plus::seed_from_u64(seed));
        let population = match (&seed_x, r) {
            (Some(x0), 0) => match seeded_population(&problem, x0, &lo, &hi, cfg.particles, seed) {
                Ok(p) => Some(p),
                Err(_) if stop() => return Err(interrupted(out, design, &cache)?),
                Err(e) => return Err(e),
            },
            _ => None,
        };
        let ran = Executor::new(problem, solver)
            .configure(|s| {
                let s = s.max_iters(iters);
                match population {
                    Some(p) => s.population(p),
                    None => s,
                }
            })
            .run();
        match ran {
            Ok(_) => {}
            Err(_) if stop() => return Err(interrupted(out, design, &cache)?),
            Err(e) => return Err(invalid("search", e, "a search whose evaluations can be recorded")),
        }
    }
    let c = cache.into_inner().expect("no evaluation panics");
    save(out, &design.config, &c.history)?;
    let best = c
        .history
        .iter()
        .min_by(|a, b| a.objective.total_cmp(&b.objective))
        .cloned()
        .expect("at least one evaluation");
    Ok(Found {
        best,
        history: c.history,
        reused: c.reused,
        paths: c.paths,
    })
}

/// Saves the checkpoint of an interrupted search and says how far it got.
fn interrupted(out: &Path, design: &Design, cache: &Mutex<Cache>) -> Result<Error> {
    let c = cache.lock().expect("no evaluation panics");
    save(out, &design.config, &c.history)?;
    Ok(Error::Interrupted {
        done: c.history.len(),
        out: out.to_path_buf(),
    })
}

/// A first swarm holding `x0` and particles drawn uniformly in the bounds
/// (velocities up to a tenth of the range), from a generator seeded by
/// `seed` (another stream than the swarm's own).
fn seeded_population(
    problem: &Problem<'_>,
    x0: &[f64],
    lo: &[f64],
    hi: &[f64],
    n: usize,
    seed: u64,
) -> Result<Vec<Particle<Vec<f64>, f64>>> {
    let mut rng = Xoroshiro128Plus::seed_from_u64(seed ^ 0x5EED_5EED_5EED_5EED);
    let mut u = || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
    let mut xs = vec![x0.to_vec()];
    let mut vs = vec![vec![0.0; x0.len()]];
    for _ in 1..n {
        xs.push(lo.iter().zip(hi).map(|(a, b)| a + (b - a) * u()).collect());
        vs.push(
            lo.iter()
                .zip(hi)
                .map(|(a, b)| 0.1 * (b - a) * (2.0 * u() - 1.0))
                .collect(),
        );
    }
    let costs = problem
        .bulk(&xs)
        .map_err(|e| invalid("search", e, "a search whose evaluations can be recorded"))?;
    Ok(xs
        .into_iter()
        .zip(vs)
        .zip(costs)
        .map(|((x, v), c)| Particle::new(x, c, v))
        .collect())
}
