//! The points of an extrapolating sweep ([`SweepConfig::extrapolate`]):
//! each realisation an ensemble run would extrapolate, through the same
//! batches (`ensemble/extrapolate.rs`), so `sweep` and `run` agree bit for
//! bit.

use super::{
    grid::SweepConfig, points::PointIntegration, points::PointResult, schedule::BATCH_CHAINS, schedule::point_result,
};
use crate::RunConfig;
use crate::batch::{ChainPath, SlideTally};
use crate::scene::SceneDoc;
use hertzchain_core::ChainSpec;
use hertzchain_integrate::LaneKernel;
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};

/// An extrapolating sweep's points: those an ensemble run would
/// extrapolate, in lane batches on `lanes` (None: one run at a time, the
/// same bits), longest chains first, filed as they finish; returns the
/// others, for the sweep's method.
pub(super) fn points(
    config: &SweepConfig,
    doc: &SceneDoc,
    pending: &[usize],
    lanes: Option<LaneKernel>,
    stopped: &(dyn Fn() -> bool + Sync),
    file: &(dyn Fn(PointResult, ChainPath) + Sync),
) -> Vec<usize> {
    use crate::ensemble::extrapolate;
    let cfg = RunConfig {
        method: config.method,
        t_end_us: config.t_end_us,
        ..RunConfig::default()
    };
    let scope: Vec<Option<ChainSpec>> = pending
        .par_iter()
        .map(|&i| {
            let s = config.scene(doc, i).ok()?;
            extrapolate::in_scope(&s.chain, &cfg).then_some(s.chain)
        })
        .collect();
    let alone: Vec<usize> = pending
        .iter()
        .zip(&scope)
        .filter(|p| p.1.is_none())
        .map(|p| *p.0)
        .collect();
    // Longest chains first: the last batches to finish are the short ones.
    let mut batched: Vec<(usize, ChainSpec)> = pending
        .iter()
        .zip(scope)
        .filter_map(|(&i, s)| s.map(|spec| (i, spec)))
        .collect();
    batched.sort_by_key(|p| std::cmp::Reverse(p.1.grains()));
    let (index, specs): (Vec<usize>, Vec<ChainSpec>) = batched.into_iter().unzip();
    let chunks: Vec<(&[usize], &[ChainSpec])> = index.chunks(BATCH_CHAINS).zip(specs.chunks(BATCH_CHAINS)).collect();
    let slides = SlideTally::default();
    let next = AtomicUsize::new(0);
    rayon::broadcast(|_| {
        while !stopped() {
            let Some(&(index, specs)) = chunks.get(next.fetch_add(1, Ordering::Relaxed)) else {
                break;
            };
            for (&i, x) in index.iter().zip(extrapolate::run_batch(specs, &cfg, lanes, &slides)) {
                let mut r = point_result(config, i, x.outcome);
                r.integration = Some(match x.fallback {
                    None => PointIntegration::Extrapolated,
                    Some(why) => PointIntegration::Fallback(why),
                });
                file(r, x.path);
            }
        }
    });
    alone
}
