//! The search as argmin's cost function: cached, parallel evaluation of a
//! generation.

use crate::{cache::Cache, cache::key, config::Evaluation, design::Design, store::save};
use argmin::core::CostFunction;
use std::path::Path;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The message of a generation refused because the search was asked to
/// stop.
pub(super) const STOPPED: &str = "the search was asked to stop";

pub(super) struct Problem<'a> {
    pub(crate) design: &'a Design,
    pub(crate) cache: &'a Mutex<Cache>,
    pub(crate) restart: usize,
    pub(crate) out: &'a Path,
    pub(crate) progress: &'a (dyn Fn(usize, f64) + Sync),
    pub(crate) stop: &'a (dyn Fn() -> bool + Sync),
}

impl CostFunction for Problem<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, x: &Vec<f64>) -> std::result::Result<f64, argmin::core::Error> {
        Ok(self.bulk(std::slice::from_ref(x))?[0])
    }

    fn bulk_cost<P>(&self, params: &[P]) -> std::result::Result<Vec<f64>, argmin::core::Error>
    where
        P: std::borrow::Borrow<Vec<f64>> + argmin::core::SyncAlias,
    {
        let xs: Vec<Vec<f64>> = params.iter().map(|p| p.borrow().clone()).collect();
        self.bulk(&xs)
    }
}

impl Problem<'_> {
    /// Evaluates a generation: the designs the checkpoint lacks in
    /// parallel, then records them in order.
    pub(super) fn bulk(&self, xs: &[Vec<f64>]) -> std::result::Result<Vec<f64>, argmin::core::Error> {
        if (self.stop)() {
            return Err(argmin::core::Error::msg(STOPPED));
        }
        let known: Vec<Option<f64>> = {
            let c = self.cache.lock().expect("no evaluation panics");
            xs.iter()
                .map(|x| c.index.get(&key(x)).map(|&i| c.history[i].objective))
                .collect()
        };
        // (The designs the checkpoint lacks, all at once: through the SIMD
        // lanes with Verlet, the same bits as one at a time.)
        let todo: Vec<Vec<f64>> = xs
            .iter()
            .zip(&known)
            .filter(|(_, k)| k.is_none())
            .map(|(x, _)| x.clone())
            .collect();
        let (evaluated, paths) =
            self.design
                .evaluate_all_paths(&todo, self.restart, Some(hertzchain_integrate::LaneKernel::detect()));
        let mut evaluated = evaluated.into_iter();
        let fresh: Vec<Option<Evaluation>> = known
            .iter()
            .map(|k| if k.is_none() { evaluated.next() } else { None })
            .collect();
        let mut c = self.cache.lock().expect("no evaluation panics");
        c.paths.merge(paths);
        let mut costs = Vec::with_capacity(xs.len());
        for ((x, k), f) in xs.iter().zip(known).zip(fresh) {
            match (k, f) {
                (Some(v), _) => {
                    c.reused += 1;
                    costs.push(v);
                }
                (None, Some(e)) => {
                    let kx = key(x);
                    if let Some(&i) = c.index.get(&kx) {
                        // The same design twice in one generation.
                        costs.push(c.history[i].objective);
                        continue;
                    }
                    costs.push(e.objective);
                    let i = c.history.len();
                    c.index.insert(kx, i);
                    c.history.push(e);
                    c.dirty = true;
                }
                (None, None) => unreachable!("every design not in the checkpoint is evaluated"),
            }
        }
        let best = c.history.iter().map(|e| e.objective).fold(f64::INFINITY, f64::min);
        (self.progress)(c.history.len(), best);
        if c.dirty && c.last_save.elapsed() >= Duration::from_secs(2) {
            save(self.out, &self.design.config, &c.history).map_err(argmin::core::Error::new)?;
            c.dirty = false;
            c.last_save = Instant::now();
        }
        Ok(costs)
    }
}
