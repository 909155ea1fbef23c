//! A generation of designs at once: with velocity Verlet, every design's
//! conditions go through the SIMD lane batches of `hertzchain-study`
//! ([`run_verlet_batch_measuring`]), which give [`run`](hertzchain_study::run)'s
//! outcomes bit for bit, so the objectives (and the search's path) are those
//! of one design at a time.

use crate::config::Evaluation;
use crate::design::{Design, Prepared};
use hertzchain_integrate::{LaneKernel, Method};
use hertzchain_study::batch::{Measure, PathCounts, SlideTally, run_verlet_batch_measuring};
use hertzchain_study::{Result, RunOutcome, Until};
use rayon::prelude::*;

/// Chains per lane-batched task (as an ensemble's).
const BATCH_CHAINS: usize = 4 * hertzchain_integrate::LANES;

impl Design {
    /// Evaluates the designs `xs` (each as [`Design::evaluate`] would), in
    /// parallel: through the lane batches on the widest kernel the CPU has
    /// when the runs are velocity Verlet's, else one design per task.
    pub fn evaluate_all(&self, xs: &[Vec<f64>], restart: usize) -> Vec<Evaluation> {
        self.evaluate_all_on(xs, restart, Some(LaneKernel::detect()))
    }

    /// [`Self::evaluate_all`] with the lane kernel chosen (`None`: one design
    /// per task, the reference for the batched path).
    pub fn evaluate_all_on(&self, xs: &[Vec<f64>], restart: usize, lanes: Option<LaneKernel>) -> Vec<Evaluation> {
        self.evaluate_all_paths(xs, restart, lanes).0
    }

    /// [`Self::evaluate_all_on`], and how many of the designs' chains (one
    /// per condition) took each path: in a SIMD lane, on their own, or
    /// rerun on their own after a lane met a contact that may slide.
    pub fn evaluate_all_paths(
        &self,
        xs: &[Vec<f64>],
        restart: usize,
        lanes: Option<LaneKernel>,
    ) -> (Vec<Evaluation>, PathCounts) {
        let cfg = self.run_config();
        let alone = |prepared: Vec<Prepared>| {
            let paths = PathCounts {
                scalar: prepared.iter().map(|p| p.specs.len()).sum(),
                ..PathCounts::default()
            };
            let evaluations = prepared.into_par_iter().map(|p| self.run_prepared(p)).collect();
            (evaluations, paths)
        };
        let (Some(kernel), Method::Verlet { dt_us }) = (lanes, cfg.method) else {
            return alone(xs.par_iter().map(|x| self.prepare(x, restart)).collect());
        };
        let measure = Measure {
            maxima: cfg.maxima,
            until: cfg.until,
        };
        let prepared: Vec<Prepared> = xs.par_iter().map(|x| self.prepare(x, restart)).collect();
        let specs: Vec<_> = prepared.iter().flat_map(|p| p.specs.iter().cloned()).collect();
        if measure.until == Until::TEnd && specs.iter().any(|s| s.omega > 0.0) {
            // The batch would run these lossy chains on their own anyway
            // (they nearly always meet the sliding mode past their first
            // peaks): one design per task balances the threads better.
            return alone(prepared);
        }
        // (Chunks small enough to keep every thread busy, large enough to
        // fill the lanes.)
        let per = specs
            .len()
            .div_ceil(2 * rayon::current_num_threads())
            .clamp(hertzchain_integrate::LANES, BATCH_CHAINS);
        // (One generation's batches learn together whether its lossy
        // chains meet the sliding mode.)
        let slides = SlideTally::default();
        let chunks: Vec<(Vec<Result<RunOutcome>>, PathCounts)> = specs
            .par_chunks(per)
            .map(|chunk| {
                let mut out: Vec<Option<Result<RunOutcome>>> = (0..chunk.len()).map(|_| None).collect();
                let mut paths = PathCounts::default();
                run_verlet_batch_measuring(chunk, dt_us, cfg.t_end_us, kernel, measure, &slides, |k, r, path| {
                    out[k] = Some(r);
                    paths.add(path);
                });
                let out = out.into_iter().map(|r| r.expect("every chain of a batch is reported"));
                (out.collect(), paths)
            })
            .collect();
        let mut paths = PathCounts::default();
        for (_, p) in &chunks {
            paths.merge(*p);
        }
        let mut outcomes = chunks.into_iter().flat_map(|(o, _)| o);
        let evaluations = prepared
            .into_iter()
            .map(|p| {
                let mine: Vec<_> = outcomes.by_ref().take(p.specs.len()).collect();
                self.score(p, mine)
            })
            .collect();
        (evaluations, paths)
    }
}
