//! T_N and F_N (and the maxima over the run) of many chains with the
//! lane-batched Verlet ([`VerletLanes`]): up to [`LANES`] chains step
//! together, each lane has the probes [`run`](crate::run) would feed (its
//! [`RatioProbe`](crate::RatioProbe), and the [`MaxProbe`](crate::MaxProbe),
//! a driven chain's transmission and range guard where the run has them;
//! `flight`), and a lane whose run is over (its peaks known, or t_end) is
//! refilled with the next chain at once. A chain whose lane meets a contact
//! that may slide ([`VerletLanes::sliding`]) is rerun on the scalar
//! integrator, which solves the sliding mode. Results are bit-identical to
//! [`run`](crate::run) with
//! [`Method::Verlet`](hertzchain_integrate::Method::Verlet) and the
//! batch's [`Measure`].

use hertzchain_contact::Model;
use hertzchain_core::ChainSpec;
use hertzchain_integrate::{LANES, LaneKernel, VerletLanes};

use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicUsize, Ordering};

use crate::{Error, Result, RunConfig, RunOutcome, Until};
use flight::{InFlight, Seen, observe, out_of_range, outcome};

mod flight;

/// The path one chain took through a batch.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ChainPath {
    /// Stepped in a SIMD lane ([`VerletLanes`]).
    Lanes,
    /// Run on its own ([`crate::run`]): a chain the lanes do not step
    /// (another contact law, a lossy chain run to t_end, loaded, driven or
    /// under a drag), or any chain of a run that is not batched.
    #[default]
    Scalar,
    /// Stepped in a lane until it met a contact that may slide, then rerun
    /// on its own from the start (the outcome is the scalar run's; the
    /// lane's steps were spent for nothing).
    Rerun,
}

/// How many chains took each [`ChainPath`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct PathCounts {
    /// [`ChainPath::Lanes`].
    pub lanes: usize,
    /// [`ChainPath::Scalar`].
    pub scalar: usize,
    /// [`ChainPath::Rerun`].
    pub rerun: usize,
}

impl PathCounts {
    /// Counts one chain that took `path`.
    pub fn add(&mut self, path: ChainPath) {
        match path {
            ChainPath::Lanes => self.lanes += 1,
            ChainPath::Scalar => self.scalar += 1,
            ChainPath::Rerun => self.rerun += 1,
        }
    }

    /// Adds `other`'s counts.
    pub fn merge(&mut self, other: PathCounts) {
        self.lanes += other.lanes;
        self.scalar += other.scalar;
        self.rerun += other.rerun;
    }

    /// Chains counted.
    pub fn total(&self) -> usize {
        self.lanes + self.scalar + self.rerun
    }
}

/// The lossy chains that left their lanes so far, and how many of them met
/// a contact that may slide (and were rerun on their own): shared by the
/// batches of one run (a sweep, an ensemble, a design search) so that they
/// learn it once. It only schedules: the results are the same bits.
#[derive(Debug, Default)]
pub struct SlideTally {
    lossy: AtomicUsize,
    rerun: AtomicUsize,
}

impl SlideTally {
    fn left_lane(&self, rerun: bool) {
        self.lossy.fetch_add(1, Ordering::Relaxed);
        if rerun {
            self.rerun.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Whether the run's lossy chains mostly meet the sliding mode, so
    /// that the next ones are better run on their own from the start: the
    /// results are the same bits either way, and a rerun costs its lane's
    /// steps as well (a sweep of N = 20…30, q = 0.15…0.2, ω = 0.05…0.12,
    /// where 527 of 528 chains slide: 143 s through the lanes against 91 s
    /// one at a time).
    pub fn most_rerun(&self) -> bool {
        let rerun = self.rerun.load(Ordering::Relaxed);
        rerun >= 4 && 2 * rerun > self.lossy.load(Ordering::Relaxed)
    }
}

/// What a batch measures besides T_N and F_N, and when its chains stop.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Measure {
    /// The maxima over the run ([`crate::MaxProbe`], `RunConfig::maxima`).
    pub maxima: bool,
    /// When each chain's run stops (`RunConfig::until`): under
    /// [`Until::Auto`] a struck chain stops at its first peaks, one at rest
    /// under a load or a drive, or driven by a sine, runs to t_end.
    pub until: Until,
}

impl Measure {
    /// The configuration of the run a lane stands in for.
    pub fn run_config(&self, dt_us: Option<f64>, t_end_us: f64) -> RunConfig {
        RunConfig {
            maxima: self.maxima,
            method: hertzchain_integrate::Method::Verlet { dt_us },
            t_end_us,
            until: self.until,
            ..RunConfig::default()
        }
    }
}

/// Runs every chain of `specs` to its first peaks (or `t_end_us`) with
/// velocity Verlet at step `dt_us` (None: each chain's default step), in
/// batches of [`LANES`] on `kernel`. `done(i, result, path)` is called for
/// chain `i` as soon as it finishes, in completion order, with the path it
/// took ([`ChainPath::Scalar`] where a chain cannot run in a lane or met a
/// contact that may slide).
pub fn run_verlet_batch(
    specs: &[ChainSpec],
    dt_us: Option<f64>,
    t_end_us: f64,
    kernel: LaneKernel,
    done: impl FnMut(usize, Result<RunOutcome>, ChainPath),
) {
    run_verlet_batch_measuring(
        specs,
        dt_us,
        t_end_us,
        kernel,
        Measure::default(),
        &SlideTally::default(),
        done,
    );
}

/// [`run_verlet_batch`] measuring `measure`: each outcome is that of
/// [`run`](crate::run) with [`Measure::run_config`], bit for bit. `slides` is shared by the batches
/// of one run: once most of its lossy chains have met a contact that may
/// slide, the next lossy ones run on their own from the start.
pub fn run_verlet_batch_measuring(
    specs: &[ChainSpec],
    dt_us: Option<f64>,
    t_end_us: f64,
    kernel: LaneKernel,
    measure: Measure,
    slides: &SlideTally,
    done: impl FnMut(usize, Result<RunOutcome>, ChainPath),
) {
    let steps = vec![dt_us; specs.len()];
    run_verlet_batch_stepped(specs, &steps, t_end_us, kernel, measure, slides, done);
}

/// [`run_verlet_batch_measuring`] with each chain's own step: chain `i` at
/// `dts[i]` (None: its default step); `dts` is as long as `specs`.
pub fn run_verlet_batch_stepped(
    specs: &[ChainSpec],
    dts: &[Option<f64>],
    t_end_us: f64,
    kernel: LaneKernel,
    measure: Measure,
    slides: &SlideTally,
    mut done: impl FnMut(usize, Result<RunOutcome>, ChainPath),
) {
    assert_eq!(dts.len(), specs.len(), "one step per chain");
    if !(t_end_us.is_finite() && t_end_us >= 0.0) {
        for i in 0..specs.len() {
            done(
                i,
                Err(hertzchain_integrate::Error::InvalidEndTime { t_end_us }.into()),
                ChainPath::Scalar,
            );
        }
        return;
    }
    let built: Vec<Option<Model>> = specs
        .iter()
        .enumerate()
        .map(
            |(i, s)| match s.build().map_err(Error::from).and_then(|c| Ok(Model::new(c)?)) {
                Ok(m) => Some(m),
                Err(e) => {
                    done(i, Err(e), ChainPath::Scalar);
                    None
                }
            },
        )
        .collect();
    let max_n = built.iter().flatten().map(|m| m.len()).max().unwrap_or(0);
    if max_n == 0 {
        return;
    }
    let mut lanes = VerletLanes::new(max_n, kernel);
    let mut flight: [Option<InFlight>; LANES] = Default::default();
    let mut next = 0usize;

    // Loads the next runnable chain into `lane`; reports chains that cannot start.
    let mut refill = |lane: usize,
                      lanes: &mut VerletLanes,
                      flight: &mut [Option<InFlight>; LANES],
                      done: &mut dyn FnMut(usize, Result<RunOutcome>, ChainPath)| {
        while next < built.len() {
            let job = next;
            next += 1;
            let Some(model) = &built[job] else {
                continue;
            };
            let dt_us = dts[job];
            let cfg = measure.run_config(dt_us, t_end_us);
            if !takes_lane(model, measure)
                || (model.table().lossy() && slides.most_rerun())
                || crate::run::certainly_out_of_range(model, &cfg).is_some()
            {
                // The lanes step the laws with a product form only, lossy
                // chains without a load (and while most of them do not meet
                // a sliding contact); a drive refused before its run starts
                // is refused by the run.
                done(
                    job,
                    rerun_scalar(&specs[job], dt_us, t_end_us, measure),
                    ChainPath::Scalar,
                );
                continue;
            }
            match InFlight::start(job, model, lane, lanes, &cfg, dt_us) {
                Ok(mut f) => {
                    // The scalar run shows the probes t = 0 first.
                    let seen = observe(lanes, lane, &mut f, true);
                    if seen == Seen::OutOfRange || (seen == Seen::Known && f.stop_when_known) {
                        let r = match seen {
                            Seen::OutOfRange => Err(out_of_range(model, &f)),
                            _ => Ok(outcome(lanes, lane, &f, crate::Stop::FirstPeaks, dt_us)),
                        };
                        done(job, r, ChainPath::Lanes);
                        lanes.clear(lane);
                        continue;
                    }
                    if f.last_step == 0 {
                        done(
                            job,
                            Ok(outcome(lanes, lane, &f, crate::Stop::TEnd, dt_us)),
                            ChainPath::Lanes,
                        );
                        lanes.clear(lane);
                        continue;
                    }
                    flight[lane] = Some(f);
                    return;
                }
                Err(e) => {
                    lanes.clear(lane);
                    done(job, Err(e), ChainPath::Lanes);
                }
            }
        }
        lanes.clear(lane);
        flight[lane] = None;
    };

    for lane in 0..LANES {
        refill(lane, &mut lanes, &mut flight, &mut done);
    }
    while flight.iter().any(Option::is_some) {
        lanes.step();
        // (One pass over the rows for every driven lane's range guard.)
        let beyond = match flight.iter().flatten().any(|f| f.range.is_some()) {
            true => lanes.beyond_range(),
            false => [false; LANES],
        };
        for lane in 0..LANES {
            let Some(f) = &mut flight[lane] else {
                continue;
            };
            if lanes.sliding(lane) {
                // A contact may be held in the sliding mode, which only the
                // scalar Verlet solves: that chain runs there instead.
                let job = f.job;
                slides.left_lane(true);
                flight[lane] = None;
                lanes.clear(lane);
                done(
                    job,
                    rerun_scalar(&specs[job], dts[job], t_end_us, measure),
                    ChainPath::Rerun,
                );
                refill(lane, &mut lanes, &mut flight, &mut done);
                continue;
            }
            let step = lanes.steps(lane);
            let checked = |stop: crate::Stop| lanes.check(lane).map(|_| stop).map_err(Error::from);
            let finished: Option<Result<crate::Stop>> = if lanes.check_due(lane)
                && let Err(e) = lanes.check(lane)
            {
                Some(Err(e.into()))
            } else {
                match observe(&lanes, lane, f, beyond[lane]) {
                    // (As the scalar run: its energy check, then the drive's error.)
                    Seen::OutOfRange => Some(checked(crate::Stop::TEnd).and_then(|_| {
                        let model = built[f.job].as_ref().expect("a built chain is in flight");
                        Err(out_of_range(model, f))
                    })),
                    Seen::Known if f.stop_when_known => Some(checked(crate::Stop::FirstPeaks)),
                    _ if step >= f.last_step => Some(checked(crate::Stop::TEnd)),
                    _ => None,
                }
            };
            if let Some(r) = finished {
                let f = flight[lane].take().expect("in flight");
                if f.lossy {
                    slides.left_lane(false);
                }
                done(
                    f.job,
                    r.map(|reason| outcome(&lanes, lane, &f, reason, dts[f.job])),
                    ChainPath::Lanes,
                );
                refill(lane, &mut lanes, &mut flight, &mut done);
            }
        }
    }
}

/// Whether the lanes step `model`'s chain as the scalar Verlet does: a
/// contact law with a product form (n = 1, 3/2, 2, 5/2, 3), with any
/// dashpot, drag or drive (the lanes' sliding test carries their shares of
/// a held contact's relative acceleration). A precompression and a body
/// force are in, without a loss: a lossy loaded chain starts with every
/// contact loaded at dδ/dt = 0, which passes the lanes' sliding test at
/// the first step, so its lane's work would be thrown away (64
/// realisations of a 30-grain column at ω = 0.05: 0.54 s through the
/// lanes, 0.43 s one at a time).
pub(crate) fn lanes_step(model: &Model) -> bool {
    let lossy_plain = !(model.table().lossy() && model.preloaded());
    model.table().law().has_product_form() && lossy_plain
}

/// Whether a batch measuring `measure` steps `model`'s chain in a lane
/// ([`lanes_step`]); the other chains run on their own at once.
pub(crate) fn takes_lane(model: &Model, measure: Measure) -> bool {
    // A lossy chain run past its first peaks nearly always meets the
    // sliding mode, which would throw its lane's work away (a design
    // search at ω = 0.05 to 300 µs: 42 s through the lanes, 28 s one at a
    // time): it runs on its own from the start.
    // (The decision does not depend on t_end.)
    let past_peaks = !crate::run::stops_when_known(model, &measure.run_config(None, 0.0));
    let slides = past_peaks && model.table().lossy();
    !slides && lanes_step(model)
}

/// How [`run_verlet_batch_measuring`] would run `spec`'s chain, so that a
/// caller can schedule the others one by one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LaneClass {
    /// On its own (also a chain that does not build: it fails on its own).
    Alone,
    /// In a lane, without a restitutive loss (it cannot meet the sliding
    /// mode).
    Elastic,
    /// In a lane, lossy: on its own once the run's [`SlideTally`] says
    /// that most lossy chains meet the sliding mode.
    Lossy,
}

/// The [`LaneClass`] of `spec`'s chain in a batch measuring `measure`.
pub fn lane_class(spec: &ChainSpec, measure: Measure) -> LaneClass {
    match spec.build().ok().and_then(|c| Model::new(c).ok()) {
        Some(m) if takes_lane(&m, measure) => {
            if m.table().lossy() {
                LaneClass::Lossy
            } else {
                LaneClass::Elastic
            }
        }
        _ => LaneClass::Alone,
    }
}

/// The scalar run a lane stands in for.
fn rerun_scalar(spec: &ChainSpec, dt_us: Option<f64>, t_end_us: f64, measure: Measure) -> Result<RunOutcome> {
    crate::run(spec, &measure.run_config(dt_us, t_end_us))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{RunConfig, Until, run};
    use hertzchain_core::Shape;
    use hertzchain_integrate::Method;

    fn scalar(spec: &ChainSpec, dt_us: Option<f64>, t_end_us: f64) -> Result<RunOutcome> {
        run(
            spec,
            &RunConfig {
                method: Method::Verlet { dt_us },
                t_end_us,
                until: Until::FirstPeaks,
                ..RunConfig::default()
            },
        )
    }

    fn specs() -> Vec<ChainSpec> {
        let mut v = Vec::new();
        for (k, n) in [3usize, 7, 12, 20, 5, 16].into_iter().enumerate() {
            for (j, (q, w)) in [(0.0, 0.0), (0.1, 0.05), (0.05, 0.1), (0.08, 0.0)]
                .into_iter()
                .enumerate()
            {
                let mut s = ChainSpec::doney_sen_tapered(n, q, w);
                if (k + j) % 5 == 0 {
                    s.shape = Shape::Inverse {
                        grains: n,
                        taper: q,
                        radius_mm: 5.0,
                    };
                }
                if (k + j) % 7 == 3 {
                    s.gaps_mm = Some((0..=n).map(|c| if c % 2 == 1 { 2e-4 } else { 0.0 }).collect());
                }
                v.push(s);
            }
        }
        v
    }

    /// Makes `s` a column with a free top under the body acceleration `g`,
    /// its top grain struck.
    fn make_column(s: &mut ChainSpec, g: f64) {
        s.left = hertzchain_core::End::Free;
        s.body_force = Some(hertzchain_core::BodyForce {
            acceleration_mm_per_us2: g,
        });
        s.initial = hertzchain_core::Initial::Struck {
            velocity_mm_per_us: 1e-4,
        };
    }

    #[test]
    fn every_kernel_matches_the_scalar_integrator_bit_for_bit() {
        // Mixed batches run the blended force pass; a batch of elastic
        // chains only runs the cheaper elastic pass.
        let all = specs();
        let elastic: Vec<ChainSpec> = all.iter().filter(|s| s.omega == 0.0).cloned().collect();
        assert!(elastic.len() >= 8);
        kernels_match(&all);
        kernels_match(&elastic);
    }

    /// Runs `specs` in lane batches on every kernel the CPU has, asserting
    /// each outcome is the scalar integrator's; each kernel's paths.
    fn paths_on_every_kernel(specs: &[ChainSpec]) -> Vec<(LaneKernel, Vec<ChainPath>)> {
        let expected: Vec<RunOutcome> = specs.iter().map(|s| scalar(s, None, 1000.0).unwrap()).collect();
        let mut out = Vec::new();
        for kernel in [LaneKernel::Portable, LaneKernel::Avx2, LaneKernel::Avx512] {
            if !kernel.available() {
                continue;
            }
            let mut paths = vec![ChainPath::Scalar; specs.len()];
            run_verlet_batch(specs, None, 1000.0, kernel, |i, r, path| {
                assert_eq!(r.as_ref().ok(), Some(&expected[i]), "chain {i} on {}", kernel.name());
                paths[i] = path;
            });
            out.push((kernel, paths));
        }
        out
    }

    fn kernels_match(specs: &[ChainSpec]) {
        let specs = specs.to_vec();
        let expected: Vec<RunOutcome> = specs.iter().map(|s| scalar(s, None, 1000.0).unwrap()).collect();
        for kernel in [LaneKernel::Portable, LaneKernel::Avx2, LaneKernel::Avx512] {
            if !kernel.available() {
                continue;
            }
            let mut got: Vec<Option<RunOutcome>> = vec![None; specs.len()];
            let mut order = Vec::new();
            run_verlet_batch(&specs, None, 1000.0, kernel, |i, r, _| {
                order.push(i);
                got[i] = Some(r.unwrap());
            });
            for (i, (g, e)) in got.iter().zip(&expected).enumerate() {
                assert_eq!(g.as_ref(), Some(e), "chain {i} on {}", kernel.name());
            }
            // Lanes finish out of order and are refilled as they finish.
            assert!(order.windows(2).any(|w| w[0] > w[1]), "{order:?}");
        }
    }

    #[test]
    fn force_exponents_run_in_the_lanes_bit_for_bit() {
        // F = k δ^n for n = 1, 2, 5/2, 3 beside Hertz chains in one batch,
        // with and without loss, the Hertz prefactors or one stiffness for
        // every contact, one with a dashpot and one driven: every outcome is
        // the scalar integrator's on every kernel; the exponents with a
        // product form run in the lanes (lossy ones until a contact may
        // slide), n = 1.7 and 4 (`powf`) on their own.
        use hertzchain_core::{DashpotModel, Dissipation, Drive, Forcing};
        let mut specs = Vec::new();
        for (i, n) in [1.0, 2.0, 1.5, 2.5, 3.0, 1.7, 4.0].into_iter().enumerate() {
            for (j, (grains, w)) in [(4usize, 0.0), (9, 0.05), (15, 0.0), (6, 0.1)].into_iter().enumerate() {
                let mut s = ChainSpec::doney_sen_tapered(grains, 0.05, w);
                s.contact.exponent = n;
                if (i + j) % 3 == 1 {
                    s.contact.stiffness_kn_per_mm_n = Some(400.0);
                }
                if j == 2 && i % 2 == 0 {
                    s.dissipation = Some(Dissipation {
                        model: Some(DashpotModel::Viscous),
                        gamma: 2.0,
                        drag: 0.0,
                    });
                }
                if j == 2 && i % 2 == 1 {
                    s.drive = Some(Drive {
                        forces: vec![Forcing::HalfSine {
                            grain: 2,
                            amplitude_kn: 1.0,
                            duration_us: 10.0,
                            start_us: 5.0,
                        }],
                        ..Drive::default()
                    });
                }
                specs.push(s);
            }
        }
        for (kernel, paths) in paths_on_every_kernel(&specs) {
            let mut lossy_in_lanes = 0;
            for (i, s) in specs.iter().enumerate() {
                let n = s.contact.exponent;
                if n == 1.7 || n == 4.0 {
                    assert_eq!(paths[i], ChainPath::Scalar, "chain {i} (n = {n}) on {}", kernel.name());
                } else if s.omega == 0.0 {
                    assert_eq!(paths[i], ChainPath::Lanes, "chain {i} (n = {n}) on {}", kernel.name());
                } else {
                    lossy_in_lanes += usize::from(paths[i] == ChainPath::Lanes && n != 1.5);
                }
            }
            assert!(
                lossy_in_lanes >= 2,
                "{lossy_in_lanes} lossy chains of n ≠ 3/2 through on {}",
                kernel.name()
            );
        }
        // Alone in a batch (the law passes only), and run to t_end with the maxima.
        let laws: Vec<ChainSpec> = specs.iter().filter(|s| s.contact.exponent != 1.5).cloned().collect();
        paths_on_every_kernel(&laws);
        let measure = Measure {
            maxima: true,
            until: Until::TEnd,
        };
        // (Lossy chains run to t_end run on their own.)
        assert!(in_lanes_as_run(&laws, measure, 100.0) >= 8);
    }

    #[test]
    fn a_batch_whose_lossy_chains_mostly_slide_runs_the_rest_on_their_own() {
        // Strongly tapered lossy chains nearly all meet the sliding mode:
        // after the first reruns the batch runs its remaining lossy chains
        // on their own from the start (the same bits, without a lane's
        // steps thrown away first); elastic ones stay in the lanes.
        let mut specs = Vec::new();
        for n in [8usize, 9, 10] {
            for q in [0.15, 0.2] {
                for w in [0.06, 0.08, 0.1, 0.12] {
                    specs.push(ChainSpec::doney_sen_tapered(n, q, w));
                }
            }
        }
        specs.push(ChainSpec::doney_sen_tapered(10, 0.2, 0.0));
        for (kernel, paths) in paths_on_every_kernel(&specs) {
            let count = |p: ChainPath| paths.iter().filter(|&&x| x == p).count();
            let (rerun, alone) = (count(ChainPath::Rerun), count(ChainPath::Scalar));
            assert!(
                (4..=10).contains(&rerun) && alone >= 12,
                "{rerun} rerun, {alone} alone on {}",
                kernel.name()
            );
            assert_eq!(
                paths[specs.len() - 1],
                ChainPath::Lanes,
                "the elastic chain on {}",
                kernel.name()
            );
        }
    }

    #[test]
    fn precompressed_chains_run_in_the_lanes_bit_for_bit() {
        // Loaded by a static force or by the right wall's displacement,
        // with and without loss, beside unloaded chains in one batch (a
        // lossy loaded chain runs on its own from the start: its loaded
        // contacts at rest pass the lanes' sliding test at once).
        use hertzchain_core::Load;
        let mut specs = Vec::new();
        for (i, (grains, w)) in [(5usize, 0.0), (11, 0.0), (8, 0.05), (16, 0.0), (3, 0.1), (13, 0.0)]
            .into_iter()
            .enumerate()
        {
            let mut s = ChainSpec::doney_sen_tapered(grains, 0.04, w);
            s.load = match i % 3 {
                0 => Some(Load::Force {
                    force_kn: 0.05 * (i + 1) as f64,
                }),
                1 => Some(Load::RightWallDisplacement { displacement_mm: 2e-3 }),
                _ => None,
            };
            specs.push(s);
        }
        for (kernel, paths) in paths_on_every_kernel(&specs) {
            let loaded_in_lanes = (0..specs.len())
                .filter(|&i| paths[i] == ChainPath::Lanes && specs[i].load.is_some())
                .count();
            assert!(
                loaded_in_lanes >= 3,
                "{loaded_in_lanes} loaded chains in the lanes on {}",
                kernel.name()
            );
            for i in (0..specs.len()).filter(|&i| specs[i].load.is_some() && specs[i].omega > 0.0) {
                assert_eq!(
                    paths[i],
                    ChainPath::Scalar,
                    "lossy loaded chain {i} on {}",
                    kernel.name()
                );
            }
        }
    }

    #[test]
    fn columns_under_a_body_force_run_in_the_lanes_bit_for_bit() {
        // Columns with a free top under gravity (with and without loss)
        // beside a chain without one, in one batch: each lane gives the
        // scalar integrator's outcome, and a lane's ghost grains feel no
        // body force.
        let mut specs = Vec::new();
        for (i, (grains, w, n)) in [
            (12usize, 0.0, 1.5),
            (7, 0.05, 1.5),
            (20, 0.0, 1.5),
            (5, 0.0, 1.5),
            (9, 0.1, 1.5),
        ]
        .into_iter()
        .enumerate()
        {
            let mut s = ChainSpec::doney_sen_tapered(grains, 0.0, w);
            s.contact.exponent = n;
            if i != 3 {
                make_column(&mut s, 1e-6 * (i + 1) as f64);
            }
            specs.push(s);
        }
        for (kernel, paths) in paths_on_every_kernel(&specs) {
            let in_lanes = (0..specs.len())
                .filter(|&i| paths[i] == ChainPath::Lanes && specs[i].body_force.is_some())
                .count();
            assert!(in_lanes >= 2, "{in_lanes} columns in the lanes on {}", kernel.name());
            // A lossy column runs on its own from the start (not a lane's
            // steps thrown away).
            for i in (0..specs.len()).filter(|&i| specs[i].body_force.is_some() && specs[i].omega > 0.0) {
                assert_eq!(paths[i], ChainPath::Scalar, "lossy column {i} on {}", kernel.name());
            }
        }
    }

    /// Runs `specs` in lane batches measuring `measure` up to `t_end_us`,
    /// asserting each outcome is [`run`]'s with the same settings; how many
    /// chains stayed in the lanes.
    fn in_lanes_as_run(specs: &[ChainSpec], measure: Measure, t_end_us: f64) -> usize {
        paths_as_run(specs, measure, t_end_us, LaneKernel::detect())
            .iter()
            .filter(|&&p| p == ChainPath::Lanes)
            .count()
    }

    /// [`in_lanes_as_run`] on `kernel`, errors compared by their text; the
    /// path of each chain.
    fn paths_as_run(specs: &[ChainSpec], measure: Measure, t_end_us: f64, kernel: LaneKernel) -> Vec<ChainPath> {
        let cfg = measure.run_config(None, t_end_us);
        let mut paths = vec![ChainPath::Scalar; specs.len()];
        run_verlet_batch_measuring(
            specs,
            None,
            t_end_us,
            kernel,
            measure,
            &SlideTally::default(),
            |i, r, path| {
                let want = run(&specs[i], &cfg).map_err(|e| e.to_string());
                let got = r.map_err(|e| e.to_string());
                assert_eq!(got, want, "chain {i}, {measure:?} on {}", kernel.name());
                if let Ok(got) = got {
                    assert_eq!(got.maxima.is_some(), measure.maxima && specs[i].grains() >= 2);
                }
                paths[i] = path;
            },
        );
        paths
    }

    #[test]
    fn maxima_and_runs_to_t_end_match_the_scalar_integrator_bit_for_bit() {
        // The maxima over a run to t_end (a design search's objectives) and
        // over a run to the first peaks, lossless and lossy, loaded or not.
        let mut specs = specs();
        specs.truncate(12);
        specs[2].load = Some(hertzchain_core::Load::Force { force_kn: 0.1 });
        for measure in [
            Measure {
                maxima: true,
                until: Until::TEnd,
            },
            Measure {
                maxima: true,
                until: Until::FirstPeaks,
            },
            Measure {
                maxima: false,
                until: Until::TEnd,
            },
        ] {
            let in_lanes = in_lanes_as_run(&specs, measure, 80.0);
            // (Lossy chains run to t_end run on their own.)
            assert!(in_lanes >= 5, "{in_lanes} chains in the lanes, {measure:?}");
        }
    }

    #[test]
    fn a_drag_runs_in_the_lanes_where_lossless_bit_for_bit() {
        // A drag on every grain (with gravity on one column), lossless and
        // lossy, and a dashpot, beside plain chains: every outcome is the
        // scalar integrator's; the lossless drag and the dashpot run in the
        // lanes, the lossy drag on its own.
        use hertzchain_core::{DashpotModel, Dissipation};
        let mut specs = Vec::new();
        for (i, (grains, w)) in [(10usize, 0.0), (6, 0.0), (14, 0.05), (8, 0.0), (12, 0.0), (5, 0.0)]
            .into_iter()
            .enumerate()
        {
            let mut s = ChainSpec::doney_sen_tapered(grains, 0.05, w);
            s.dissipation = match i {
                0..=2 => Some(Dissipation {
                    model: None,
                    gamma: 0.0,
                    drag: 0.02 * (i + 1) as f64,
                }),
                3 => Some(Dissipation {
                    model: Some(DashpotModel::Viscous),
                    gamma: 5.0,
                    drag: 0.0,
                }),
                _ => None,
            };
            if i == 1 {
                make_column(&mut s, 1e-6);
            }
            specs.push(s);
        }
        for (kernel, paths) in paths_on_every_kernel(&specs) {
            assert_eq!(paths[0], ChainPath::Lanes, "{}", kernel.name());
            assert_eq!(paths[1], ChainPath::Lanes, "{}", kernel.name());
            assert_ne!(
                paths[2],
                ChainPath::Scalar,
                "a lossy chain under drag, {}",
                kernel.name()
            );
            assert_eq!(paths[3], ChainPath::Lanes, "a dashpot, {}", kernel.name());
        }
    }

    /// Chains with viscous and Kuwabara–Kono dashpots of several strengths,
    /// tapered, with gaps that close during the run (a close since the last
    /// step moves its share of the impulse between the half kicks), one
    /// under a drag, one a column under gravity, beside plain, lossy and
    /// lossy-dashpot chains.
    fn dashpot_specs() -> Vec<ChainSpec> {
        use hertzchain_core::{DashpotModel, Dissipation};
        let mut specs = Vec::new();
        let rows = [
            (12usize, 0.05, 0.0, Some((DashpotModel::Viscous, 2.0)), 0.0),
            (7, 0.0, 0.0, Some((DashpotModel::KuwabaraKono, 40.0)), 0.0),
            (16, 0.08, 0.0, Some((DashpotModel::Viscous, 20.0)), 0.0),
            (9, 0.03, 0.05, None, 0.0),
            (5, 0.0, 0.0, Some((DashpotModel::KuwabaraKono, 400.0)), 0.0),
            (14, 0.04, 0.0, Some((DashpotModel::Viscous, 5.0)), 0.03),
            (10, 0.06, 0.1, Some((DashpotModel::Viscous, 5.0)), 0.0),
            (20, 0.02, 0.0, None, 0.0),
            (11, 0.0, 0.0, Some((DashpotModel::KuwabaraKono, 10.0)), 0.0),
            (8, 0.02, 0.05, Some((DashpotModel::KuwabaraKono, 40.0)), 0.0),
            (13, 0.0, 0.08, Some((DashpotModel::Viscous, 1.0)), 0.0),
            (15, 0.1, 0.05, Some((DashpotModel::Viscous, 0.5)), 0.0),
            (6, 0.05, 0.12, Some((DashpotModel::KuwabaraKono, 100.0)), 0.0),
        ];
        for (i, (grains, q, w, dashpot, drag)) in rows.into_iter().enumerate() {
            let mut s = ChainSpec::doney_sen_tapered(grains, q, w);
            if dashpot.is_some() || drag > 0.0 {
                s.dissipation = Some(Dissipation {
                    model: dashpot.map(|d| d.0),
                    gamma: dashpot.map_or(0.0, |d| d.1),
                    drag,
                });
            }
            if i % 3 == 0 {
                s.gaps_mm = Some((0..=grains).map(|c| if c % 2 == 1 { 3e-4 } else { 0.0 }).collect());
            }
            if i == 8 {
                make_column(&mut s, 2e-6);
            }
            specs.push(s);
        }
        specs
    }

    #[test]
    fn dashpots_run_in_the_lanes_bit_for_bit() {
        // Lossless dashpots stay in their lanes; lossy ones too until a
        // contact may slide (then they are rerun: the sliding test reads
        // the forces with their dashpots).
        let specs = dashpot_specs();
        let dashpot = |s: &ChainSpec| s.dissipation.is_some_and(|d| d.model.is_some() && d.gamma > 0.0);
        let lossless_dashpot = |s: &ChainSpec| s.omega == 0.0 && dashpot(s);
        for (kernel, paths) in paths_on_every_kernel(&specs) {
            let mut lossy_in_lanes = 0;
            for (i, s) in specs.iter().enumerate() {
                if lossless_dashpot(s) {
                    assert_eq!(paths[i], ChainPath::Lanes, "dashpot chain {i} on {}", kernel.name());
                } else if dashpot(s) {
                    assert_ne!(
                        paths[i],
                        ChainPath::Scalar,
                        "lossy dashpot chain {i} on {}",
                        kernel.name()
                    );
                    lossy_in_lanes += usize::from(paths[i] == ChainPath::Lanes);
                }
            }
            assert!(
                lossy_in_lanes >= 2,
                "{lossy_in_lanes} lossy dashpot chains through on {}",
                kernel.name()
            );
        }
        // Alone in a batch (the dashpot pass only), and run to t_end with
        // the maxima (a design search's objectives).
        let only: Vec<ChainSpec> = specs.iter().filter(|s| lossless_dashpot(s)).cloned().collect();
        assert!(only.len() >= 6);
        for (kernel, paths) in paths_on_every_kernel(&only) {
            assert!(paths.iter().all(|&p| p == ChainPath::Lanes), "{}", kernel.name());
        }
        let measure = Measure {
            maxima: true,
            until: Until::TEnd,
        };
        let in_lanes = in_lanes_as_run(&specs, measure, 120.0);
        assert!(in_lanes >= 7, "{in_lanes} chains in the lanes to t_end");
    }

    /// Driven chains: struck and driven by a wall pulse, a force on a
    /// grain, a right-wall piston (the whole chain stepped from the
    /// start), with a dashpot, under a drag, a column; at rest and driven
    /// by a sine (run to t_end, the transmission measured) or a step force
    /// (no ratios); one squeezed out of the contact law's range during the
    /// run and one before it starts (both errors); a lossy driven chain; and
    /// a precompressed chain at rest, beside plain chains.
    fn driven_specs() -> Vec<ChainSpec> {
        use hertzchain_core::{DashpotModel, Dissipation, Drive, Forcing, Initial, Motion};
        // (The right wall pushed in and back: it does work on the chain.)
        let pulse = Motion::Pulse {
            amplitude_mm: -2e-4,
            duration_us: 15.0,
        };
        let half_sine = |grain: usize, amplitude_kn: f64| Forcing::HalfSine {
            grain,
            amplitude_kn,
            duration_us: 10.0,
            start_us: 5.0,
        };
        let mut specs = Vec::new();
        for i in 0..17 {
            let grains = [10usize, 7, 12, 16, 9, 8, 11, 6, 14, 10, 5, 13, 9, 12, 8, 20, 16][i];
            let mut s = ChainSpec::doney_sen_tapered(grains, 0.01 * (i % 6) as f64, 0.0);
            let mut drive = Drive::default();
            match i {
                0 => drive.right = Some(pulse.clone()),
                1 => drive.forces.push(half_sine(3, 2.0)),
                2 => {
                    // (A piston: the right wall pushed in.)
                    drive.right = Some(Motion::Ramp {
                        amplitude_mm: -5e-4,
                        duration_us: 40.0,
                    })
                }
                3 => {
                    drive.right = Some(pulse.clone());
                    s.dissipation = Some(Dissipation {
                        model: Some(DashpotModel::Viscous),
                        gamma: 5.0,
                        drag: 0.0,
                    });
                }
                4 => {
                    drive.forces.push(half_sine(2, 1.0));
                    drive.forces.push(half_sine(5, -0.5));
                    s.dissipation = Some(Dissipation {
                        model: None,
                        gamma: 0.0,
                        drag: 0.02,
                    });
                }
                5 => {
                    make_column(&mut s, 2e-6);
                    drive.forces.push(half_sine(1, 0.5));
                }
                6 => {
                    // At rest, shaken by the left wall.
                    s.initial = Initial::Struck {
                        velocity_mm_per_us: 0.0,
                    };
                    drive.left = Some(Motion::Sine {
                        amplitude_mm: 1e-5,
                        frequency_khz: 20.0,
                        duration_us: None,
                    });
                }
                7 => {
                    s.initial = Initial::Struck {
                        velocity_mm_per_us: 0.0,
                    };
                    drive.forces.push(Forcing::Step {
                        grain: 2,
                        amplitude_kn: 1.0,
                        duration_us: Some(30.0),
                        start_us: 0.0,
                    });
                }
                8 => {
                    // Struck and shaken by the right wall.
                    drive.right = Some(Motion::Sine {
                        amplitude_mm: 2e-5,
                        frequency_khz: 10.0,
                        duration_us: Some(60.0),
                    });
                }
                9 => {
                    // Squeezed past the contact law's range while it runs.
                    drive.forces.push(Forcing::Step {
                        grain: 4,
                        amplitude_kn: 2e6,
                        duration_us: None,
                        start_us: 0.0,
                    });
                }
                10 => {
                    // The walls must meet before t_end: refused at the start.
                    s.initial = Initial::Struck {
                        velocity_mm_per_us: 0.0,
                    };
                    drive.right = Some(Motion::Ramp {
                        amplitude_mm: -1e3,
                        duration_us: 10.0,
                    });
                }
                11 => {
                    s.omega = 0.05;
                    drive.right = Some(pulse.clone());
                }
                15 | 16 => {
                    // Lossy, struck and pushed on from behind by a constant
                    // force: the contacts behind the pulse come to rest
                    // under it in the sliding mode (the force is part of
                    // what holds them, which the lanes' test must carry).
                    s.omega = 0.1;
                    s.left = hertzchain_core::End::Free;
                    drive.forces.push(Forcing::Step {
                        grain: 1,
                        amplitude_kn: if i == 15 { 2.0 } else { 0.5 },
                        duration_us: None,
                        start_us: 0.0,
                    });
                }
                14 => {
                    // Precompressed at rest, undriven: no ratios either.
                    s.load = Some(hertzchain_core::Load::Force { force_kn: 0.2 });
                    s.initial = Initial::Struck {
                        velocity_mm_per_us: 0.0,
                    };
                }
                _ => {}
            }
            if !(drive.left.is_none() && drive.right.is_none() && drive.forces.is_empty()) {
                s.drive = Some(drive);
            }
            specs.push(s);
        }
        specs
    }

    #[test]
    fn drives_run_in_the_lanes_bit_for_bit() {
        let specs = driven_specs();
        let measures = [
            Measure::default(),
            Measure {
                maxima: true,
                until: Until::FirstPeaks,
            },
            Measure {
                maxima: true,
                until: Until::TEnd,
            },
        ];
        for kernel in [LaneKernel::Portable, LaneKernel::Avx2, LaneKernel::Avx512] {
            if !kernel.available() {
                continue;
            }
            for measure in measures {
                let paths = paths_as_run(&specs, measure, 150.0, kernel);
                for (i, s) in specs.iter().enumerate() {
                    let want = match (s.drive.is_some(), s.omega > 0.0, i) {
                        // (Refused before it starts, by the run.)
                        (_, _, 10) => ChainPath::Scalar,
                        // (Lossy and run to t_end: on its own.)
                        (true, true, _) if measure.until == Until::TEnd => ChainPath::Scalar,
                        // (In a lane until a contact may slide.)
                        (true, true, _) if paths[i] == ChainPath::Rerun => ChainPath::Rerun,
                        (true, _, _) | (false, false, 14) => ChainPath::Lanes,
                        _ => paths[i],
                    };
                    assert_eq!(paths[i], want, "chain {i}, {measure:?} on {}", kernel.name());
                }
                if measure.until != Until::TEnd {
                    // (The pushed chains meet the sliding mode, flagged in their lanes.)
                    assert_eq!(paths[15], ChainPath::Rerun, "{measure:?} on {}", kernel.name());
                    assert_eq!(paths[16], ChainPath::Rerun, "{measure:?} on {}", kernel.name());
                }
            }
        }
        // The oracle's own sense: the scenes do what they are for.
        let cfg = Measure::default().run_config(None, 150.0);
        let out = |i: usize| run(&specs[i], &cfg);
        // (The force's work and the piston's are in T_in.)
        let ke0 = |i: usize| specs[i].build().unwrap().initial_kinetic_energy_j();
        let forced = out(1).unwrap();
        assert!(forced.t_in_j > 1.1 * ke0(1), "{} J, {} J", forced.t_in_j, ke0(1));
        assert!(out(2).unwrap().t_in_j > ke0(2));
        assert!(forced.t_n.value.is_some() && out(0).unwrap().t_n.value.is_some());
        let shaken = out(6).unwrap();
        assert!(shaken.t_n.value.is_none() && shaken.transmission.is_some() && shaken.stop_reason == crate::Stop::TEnd);
        assert!(out(7).unwrap().t_n.value.is_none() && out(14).unwrap().t_n.value.is_none());
        assert!(
            matches!(out(9), Err(Error::DriveOutOfRange { .. })),
            "{:?}",
            out(9).err()
        );
        assert!(matches!(out(10), Err(Error::DriveCertainlyOutOfRange { .. })));
    }

    #[test]
    fn batch_size_and_composition_do_not_change_results() {
        // The same chains in batches of 1, 3 and all (so different lane
        // neighbours, a different batch N_max and different refill order).
        let specs = specs();
        let all = {
            let mut v: Vec<Option<RunOutcome>> = vec![None; specs.len()];
            run_verlet_batch(&specs, None, 1000.0, LaneKernel::detect(), |i, r, _| {
                v[i] = Some(r.unwrap())
            });
            v
        };
        for size in [1usize, 3] {
            // Reverse order within chunks too.
            for (c, chunk) in specs.chunks(size).enumerate() {
                let rev: Vec<ChainSpec> = chunk.iter().rev().cloned().collect();
                run_verlet_batch(&rev, None, 1000.0, LaneKernel::detect(), |i, r, _| {
                    let global = c * size + (chunk.len() - 1 - i);
                    assert_eq!(Some(r.unwrap()), all[global], "chain {global} in batches of {size}");
                });
            }
        }
    }

    #[test]
    fn the_fast_kernel_agrees_to_1e12() {
        if !LaneKernel::Avx512Fast.available() {
            return;
        }
        let specs = specs();
        let mut worst = 0.0f64;
        run_verlet_batch(&specs, None, 1000.0, LaneKernel::Avx512Fast, |i, r, _| {
            let (g, e) = (r.unwrap(), scalar(&specs[i], None, 1000.0).unwrap());
            assert_eq!(g.steps, e.steps, "chain {i}: the same first peaks");
            for (a, b) in [
                (g.t_n.value, e.t_n.value),
                (g.f_n.value, e.f_n.value),
                (g.t_n.time_us, e.t_n.time_us),
                (g.f_n.time_us, e.f_n.time_us),
            ] {
                let (a, b) = (a.unwrap(), b.unwrap());
                worst = worst.max((a / b - 1.0).abs());
            }
        });
        eprintln!("avx512-fast: largest relative difference {worst:.2e}");
        assert!(worst < 1e-12, "largest relative difference {worst:.2e}");
        assert!(worst > 0.0, "the fast kernel is not the exact one");
    }

    #[test]
    fn end_time_errors_and_fixed_steps_match_too() {
        let mut specs = specs();
        specs.truncate(10);
        let mut bad = ChainSpec::doney_sen_tapered(5, 0.0, 0.0);
        bad.omega = 2.0;
        specs.push(bad);
        // A short end time leaves some peaks unknown; a fixed step is used for all.
        for (dt, t_end) in [(Some(2e-3), 1000.0), (None, 12.0)] {
            let mut got: Vec<Option<Result<RunOutcome>>> = (0..specs.len()).map(|_| None).collect();
            run_verlet_batch(&specs, dt, t_end, LaneKernel::detect(), |i, r, _| got[i] = Some(r));
            for (i, s) in specs.iter().enumerate() {
                let e = scalar(s, dt, t_end);
                let g = got[i].take().expect("reported");
                match (&g, &e) {
                    (Ok(a), Ok(b)) => assert_eq!(a, b, "chain {i}"),
                    (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string()),
                    _ => panic!("chain {i}: batch {g:?}, scalar {e:?}"),
                }
            }
        }
    }
}
