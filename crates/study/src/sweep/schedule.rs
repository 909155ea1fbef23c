//! Running a sweep: points one by one or in lane batches on the rayon pool,
//! longest first, filed into the checkpoint as they finish; interrupts,
//! resume and shards.

use super::{
    CHECKPOINT, METADATA, RESULTS, checkpoint::Checkpoint, checkpoint::DURABLE_AFTER, checkpoint::io_err,
    files::ENSEMBLE, files::write_metadata, files::write_results, grid::SweepConfig, points::PointIntegration,
    points::PointResult, points::PointStatus, points::Shard,
};
use crate::batch::{ChainPath, LaneClass, PathCounts, SlideTally};
use crate::scene::SceneDoc;
use crate::{Error, Result, RunConfig, run};
use hertzchain_core::ChainSpec;
use hertzchain_integrate::{LaneKernel, Method};
use rayon::prelude::*;
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant, SystemTime};

/// How to run a sweep.
#[derive(Clone, Debug)]
pub struct SweepOptions {
    /// Output folder.
    pub out: PathBuf,
    /// Continue a matching sweep found in `out`.
    pub resume: bool,
    /// Start over even if `out` holds another sweep.
    pub force: bool,
    /// The part of the grid to run.
    pub shard: Shard,
    /// Minimum time between checkpoints.
    pub checkpoint_every: Duration,
    /// Verlet sweeps: step chains in SIMD lanes on this kernel
    /// ([`crate::batch`], bit-identical results); `None` runs chains one
    /// by one.
    pub lanes: Option<LaneKernel>,
    /// Set from elsewhere (a signal, a notebook's Ctrl-C) to stop soon:
    /// points not yet started are skipped, the checkpoint keeps what was
    /// done and the call returns [`Error::Interrupted`]; `None` never
    /// stops.
    pub interrupt: Option<Arc<AtomicBool>>,
    /// Worker threads of a pool of the sweep's own; `None` uses rayon's
    /// global pool (all cores unless configured).
    pub threads: Option<usize>,
}

/// What a finished sweep reports.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepSummary {
    /// Points computed by this call.
    pub computed: usize,
    /// Points already in the checkpoint.
    pub reused: usize,
    /// Points that failed (recorded with their error).
    pub failed: usize,
    /// Wall time of this call, s.
    pub wall_s: f64,
    /// The paths this call's points took (a Verlet sweep's lane batches;
    /// every point of another sweep runs on its own).
    pub paths: PathCounts,
    /// An extrapolating sweep ([`SweepConfig::extrapolate`]): of the
    /// folder's points, how many were extrapolated and how many fell back
    /// to RK45 (the rest ran on the sweep's method); None for another sweep.
    pub extrapolated: Option<(usize, usize)>,
}

pub(super) fn compute(config: &SweepConfig, doc: &SceneDoc, index: usize) -> PointResult {
    let cfg = RunConfig {
        method: config.method,
        t_end_us: config.t_end_us,
        ..RunConfig::default()
    };
    let r = config.scene(doc, index).and_then(|s| run(&s.chain, &cfg));
    point_result(config, index, r)
}

/// Chains per lane-batched task: enough to keep the lanes full, few enough
/// to balance the threads.
pub(super) const BATCH_CHAINS: usize = 4 * hertzchain_integrate::LANES;

fn compute_batch(
    config: &SweepConfig,
    doc: &SceneDoc,
    indices: &[usize],
    kernel: LaneKernel,
    slides: &SlideTally,
    mut send: impl FnMut(PointResult, ChainPath),
) {
    let Method::Verlet { dt_us } = config.method else {
        unreachable!("lane batches run Verlet sweeps only");
    };
    let mut specs: Vec<ChainSpec> = Vec::with_capacity(indices.len());
    let mut at = Vec::with_capacity(indices.len());
    for &i in indices {
        match config.scene(doc, i) {
            Ok(s) => {
                specs.push(s.chain);
                at.push(i);
            }
            Err(e) => send(point_result(config, i, Err(e)), ChainPath::Scalar),
        }
    }
    let measure = crate::batch::Measure::default();
    crate::batch::run_verlet_batch_measuring(&specs, dt_us, config.t_end_us, kernel, measure, slides, |k, r, path| {
        send(point_result(config, at[k], r), path);
    });
}

/// `points` cut into batches in order: the first `small` of one lane-width
/// each, then of [`BATCH_CHAINS`].
fn graded_chunks<T>(points: &[T], small: usize) -> Vec<&[T]> {
    let lanes = hertzchain_integrate::LANES;
    let head = (small * lanes).min(points.len());
    let (first, rest) = points.split_at(head);
    first.chunks(lanes).chain(rest.chunks(BATCH_CHAINS)).collect()
}

/// Where the workers file finished points: the checkpoint, the count, the
/// periodic save and the caller's progress callback.
struct Sink<'a, P> {
    ckpt: Checkpoint,
    done: usize,
    total: usize,
    last_save: Instant,
    every: Duration,
    /// Whether saves wait for the disk from the start (a resumed sweep),
    /// and when the sweep started (they do from [`DURABLE_AFTER`] on).
    durable: bool,
    start: Instant,
    out: &'a Path,
    save_error: Option<Error>,
    paths: PathCounts,
    progress: P,
}

impl<P: FnMut(usize, usize)> Sink<'_, P> {
    fn file(&mut self, r: PointResult, path: ChainPath) {
        self.paths.add(path);
        let i = r.index;
        self.ckpt.results[i] = Some(r);
        self.done += 1;
        (self.progress)(self.done, self.total);
        if self.last_save.elapsed() >= self.every {
            if let Err(e) = self.ckpt.save_as(self.out, self.durable()) {
                self.save_error.get_or_insert(e);
            }
            self.last_save = Instant::now();
        }
    }
}

impl<P> Sink<'_, P> {
    /// Whether a save now waits for the disk.
    fn durable(&self) -> bool {
        self.durable || self.start.elapsed() >= DURABLE_AFTER
    }
}

/// The points in the order to start them: most grains first (a run's cost
/// grows with its grain count), grid order among equals. A point whose
/// scene fails counts as free (it fails at once when run).
fn longest_first(config: &SweepConfig, doc: &SceneDoc, pending: &[usize]) -> Vec<usize> {
    let grains: Vec<usize> = pending
        .par_iter()
        .map(|&i| config.scene(doc, i).map_or(0, |s| s.chain.grains()))
        .collect();
    let mut order: Vec<usize> = (0..pending.len()).collect();
    order.sort_by_key(|&k| std::cmp::Reverse(grains[k]));
    order.into_iter().map(|k| pending[k]).collect()
}

pub(super) fn point_result(config: &SweepConfig, index: usize, r: Result<crate::RunOutcome>) -> PointResult {
    match r {
        Ok(o) => {
            let transmission = o.transmission.and_then(|t| t.ratio);
            let status = if (o.t_n.value.is_some() && o.f_n.value.is_some()) || transmission.is_some() {
                PointStatus::Ok
            } else {
                PointStatus::NoFirstPeak {
                    t_end_us: config.t_end_us,
                }
            };
            PointResult {
                index,
                t_n: o.t_n.value,
                f_n: o.f_n.value,
                f_n_compression: o.f_n_compression,
                t_n_flag: o.t_n.flag,
                f_n_flag: o.f_n.flag,
                t_out_time_us: o.t_n.time_us,
                f_in_time_us: o.f_in_time_us,
                f_out_time_us: o.f_n.time_us,
                steps: o.steps,
                dt_us: o.dt_us,
                transmission,
                status,
                integration: None,
            }
        }
        Err(e) => PointResult {
            index,
            t_n: None,
            f_n: None,
            f_n_compression: None,
            t_n_flag: None,
            f_n_flag: None,
            t_out_time_us: None,
            f_in_time_us: None,
            f_out_time_us: None,
            steps: 0,
            dt_us: 0.0,
            transmission: None,
            status: PointStatus::Failed { error: e.to_string() },
            integration: None,
        },
    }
}

/// Runs (or resumes) a sweep into `opts.out`. `progress(done, total)` is
/// called as points finish.
pub fn run_sweep(
    config: &SweepConfig,
    opts: &SweepOptions,
    metadata_extra: serde_json::Value,
    mut progress: impl FnMut(usize, usize) + Send,
) -> Result<SweepSummary> {
    config.validate()?;
    let start = Instant::now();
    let started = SystemTime::now();
    fs::create_dir_all(&opts.out).map_err(|e| io_err(&opts.out, e))?;
    let existing = if opts.force { None } else { Checkpoint::load(&opts.out)? };
    let existing_checkpoint = existing.is_some();
    let ckpt = match existing {
        Some(c) if c.config == *config && c.shard == opts.shard => {
            if !opts.resume {
                return Err(Error::InvalidSetting {
                    name: "out".into(),
                    value: opts.out.display().to_string(),
                    allowed: "this folder already holds this sweep: add `resume` to continue it, or \
                              `force` to start over"
                        .into(),
                });
            }
            c
        }
        Some(c) => {
            // (The one difference a resume with or without a named
            // integrator makes: say which way the folder's sweep went.)
            let only_extrapolation = c.shard == opts.shard
                && SweepConfig {
                    extrapolate: config.extrapolate,
                    ..c.config.clone()
                } == *config;
            let why = match (only_extrapolation, c.config.extrapolate) {
                (true, true) => {
                    "this folder's sweep extrapolates its ensemble (it was started with no integrator \
                                 named): resume it without an integrator, or use another folder, or `force` to \
                                 overwrite it"
                }
                (true, false) => {
                    "this folder's sweep runs its ensemble on the integrator it was started with: \
                                  resume it with that integrator named, or use another folder, or `force` to \
                                  overwrite it"
                }
                _ => {
                    "this folder holds a different sweep (other axes, settings or shard); use another folder, \
                      or `force` to overwrite it"
                }
            };
            return Err(Error::InvalidSetting {
                name: "out".into(),
                value: opts.out.display().to_string(),
                allowed: why.into(),
            });
        }
        None => Checkpoint::new(config.clone(), opts.shard),
    };
    let pending = ckpt.missing();
    let owned = (0..config.len()).filter(|&i| opts.shard.owns(i)).count();
    let reused = owned - pending.len();
    // A folder taken over with --force drops the other sweep's files at
    // once, so that an interrupted run never leaves its checkpoint beside
    // another sweep's results. This sweep's first checkpoint is the first
    // periodic one (or the last); a resumed one is on disk already.
    if opts.force {
        for name in [CHECKPOINT, RESULTS, ENSEMBLE, METADATA] {
            let path = opts.out.join(name);
            match fs::remove_file(&path) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(io_err(&path, e)),
                _ => {}
            }
        }
    }
    progress(reused, owned);
    let doc = config.doc()?;
    let pool = match opts.threads {
        Some(0) => {
            return Err(Error::InvalidSetting {
                name: "threads".into(),
                value: "0".into(),
                allowed: "give at least one thread".into(),
            });
        }
        Some(t) => Some(
            rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .build()
                .map_err(|e| Error::InvalidSetting {
                    name: "threads".into(),
                    value: t.to_string(),
                    allowed: format!("a pool of that size could not start: {e}"),
                })?,
        ),
        None => None,
    };
    // The workers file their own results: the calling thread sleeps until
    // the pool is done instead of waking (and taking a core from a worker)
    // for every point.
    let sink = Mutex::new(Sink {
        ckpt,
        done: reused,
        total: owned,
        last_save: Instant::now(),
        durable: existing_checkpoint,
        start,
        every: opts.checkpoint_every,
        out: &opts.out,
        save_error: None,
        paths: PathCounts::default(),
        progress,
    });
    let file = |r: PointResult, path: ChainPath| sink.lock().unwrap_or_else(PoisonError::into_inner).file(r, path);
    let stop = opts.interrupt.clone();
    let stopped = move || stop.as_ref().is_some_and(|f| f.load(Ordering::Relaxed));
    let lanes = opts.lanes.filter(|_| matches!(config.method, Method::Verlet { .. }));
    let doc = &doc;
    let work = || {
        // With lanes: the points a lane steps in batches, then the others
        // one by one (a batch of chains that run on their own would keep
        // a core on BATCH_CHAINS of them while the other idles).
        let alone: Vec<usize> = match lanes {
            _ if config.extrapolate => super::extrapolated::points(config, doc, &pending, opts.lanes, &stopped, &file),
            Some(kernel) => {
                let class: Vec<(LaneClass, usize)> = pending
                    .par_iter()
                    .map(|&i| {
                        config.scene(doc, i).map_or((LaneClass::Alone, 0), |s| {
                            (crate::batch::lane_class(&s.chain, Default::default()), s.chain.grains())
                        })
                    })
                    .collect();
                // Longest chains first (grid order among equals), as one by
                // one: the last batches to finish are the short ones.
                let mut batched: Vec<(usize, LaneClass, usize)> = pending
                    .iter()
                    .zip(&class)
                    .filter(|p| p.1.0 != LaneClass::Alone)
                    .map(|(&i, &(c, n))| (i, c, n))
                    .collect();
                batched.sort_by_key(|p| std::cmp::Reverse(p.2));
                // Once most lossy chains have met the sliding mode, the
                // lossy points of the batches not yet started join the
                // points run one by one (a batch would run them on its own
                // core, one after another). The batches are taken in order,
                // the first ones small, so that the tally learns early.
                let slides = SlideTally::default();
                let deferred = Mutex::new(Vec::new());
                let run_chunk = |chunk: &[(usize, LaneClass, usize)]| {
                    let defer = slides.most_rerun();
                    let (later, now): (Vec<&(usize, LaneClass, usize)>, Vec<_>) =
                        chunk.iter().partition(|p| defer && p.1 == LaneClass::Lossy);
                    deferred
                        .lock()
                        .unwrap_or_else(PoisonError::into_inner)
                        .extend(later.iter().map(|p| p.0));
                    let now: Vec<usize> = now.iter().map(|p| p.0).collect();
                    compute_batch(config, doc, &now, kernel, &slides, file);
                };
                let chunks = graded_chunks(&batched, 2 * rayon::current_num_threads());
                let next = AtomicUsize::new(0);
                rayon::broadcast(|_| {
                    while !stopped() {
                        let Some(chunk) = chunks.get(next.fetch_add(1, Ordering::Relaxed)) else {
                            break;
                        };
                        run_chunk(chunk);
                    }
                });
                let mut alone = deferred.into_inner().unwrap_or_else(PoisonError::into_inner);
                alone.extend(
                    pending
                        .iter()
                        .zip(&class)
                        .filter(|p| p.1.0 == LaneClass::Alone)
                        .map(|p| *p.0),
                );
                alone
            }
            None => pending.clone(),
        };
        // Longest chains first, each worker taking the next point as it
        // frees: the last points to finish are the short ones, so the
        // cores stay busy to the end.
        let order = longest_first(config, doc, &alone);
        let next = AtomicUsize::new(0);
        rayon::broadcast(|_| {
            while !stopped() {
                let Some(&i) = order.get(next.fetch_add(1, Ordering::Relaxed)) else {
                    break;
                };
                file(compute(config, doc, i), ChainPath::Scalar);
            }
        });
    };
    match pool {
        Some(p) => p.install(work),
        None => work(),
    }
    let sink = sink.into_inner().unwrap_or_else(PoisonError::into_inner);
    let durable = sink.durable();
    let Sink {
        ckpt,
        done,
        save_error,
        paths,
        ..
    } = sink;
    if let Some(e) = save_error {
        return Err(e);
    }
    ckpt.save_as(&opts.out, durable)?;
    if done < owned {
        return Err(Error::Interrupted { done, total: owned });
    }
    write_results(&ckpt, &opts.out)?;
    let failed = ckpt.results.iter().flatten().filter(|r| !r.status.is_ok()).count();
    let wall_s = start.elapsed().as_secs_f64();
    write_metadata(&ckpt, &opts.out, started, wall_s, metadata_extra, Some(paths))?;
    let extrapolated = config.extrapolate.then(|| {
        let how = || ckpt.results.iter().flatten().filter_map(|r| r.integration.as_ref());
        (
            how().filter(|p| **p == PointIntegration::Extrapolated).count(),
            how().filter(|p| matches!(p, PointIntegration::Fallback(_))).count(),
        )
    });
    Ok(SweepSummary {
        computed: pending.len(),
        reused,
        failed,
        wall_s,
        paths,
        extrapolated,
    })
}
