//! The RK45 reference: exact oracles, agreement with Verlet, convergence,
//! and a scene in the sliding mode of the loss law.

use hertzchain_contact::{BinaryCollision, Model};
use hertzchain_core::ChainSpec;
use hertzchain_integrate::{Flow, Method, Observer, Reads, Rk45, Rk45Settings, StepView};
use hertzchain_study::{RunConfig, RunOutcome, run};
use hertzchain_tests::{binary_pair, grain_on_wall, rel, simulate_collision_with};

fn rk45(rtol: f64) -> Method {
    Method::Rk45(Rk45Settings::with_rtol(rtol))
}

fn outcome(spec: &ChainSpec, method: Method) -> RunOutcome {
    run(
        spec,
        &RunConfig {
            method,
            ..RunConfig::default()
        },
    )
    .expect("run")
}

#[test]
fn rk45_binary_collisions_to_1e9() {
    for spec in [
        binary_pair(5.0, 0.01, 0.0),
        binary_pair(5.0, 0.01, 0.1),
        binary_pair(1.0, 0.2, 0.3),
        grain_on_wall(5.0, 0.01, 0.0),
        grain_on_wall(5.0, 0.01, 0.1),
    ] {
        let omega = spec.omega;
        let (m, exact, counts) = simulate_collision_with(&spec, |_| rk45(1e-12));
        let tc = exact.contact_time_lossy_us(omega);
        assert!(rel(m.contact_time_us, tc) < 1e-9, "t_c {} vs {tc}", m.contact_time_us);
        assert!(rel(m.delta_max_mm, exact.delta_max_mm()) < 1e-9);
        assert!(
            rel(m.restitution, BinaryCollision::restitution(omega)) < 1e-9,
            "e = {}",
            m.restitution
        );
        let c = counts.unwrap();
        // One opening; with loss, one loading → unloading switch and no sliding.
        assert_eq!(c.open_close_events, 1, "{c:?}");
        assert_eq!(c.unload_events, u64::from(omega > 0.0), "{c:?}");
        assert_eq!(c.slide_events, 0);
    }
}

#[test]
fn rk45_and_verlet_agree_on_the_papers_chains() {
    for spec in [
        ChainSpec::doney_sen_tapered(20, 0.1, 0.0),
        ChainSpec::doney_sen_tapered(20, 0.1, 0.05),
        ChainSpec::doney_sen_tapered(15, 0.0, 0.05),
        ChainSpec::doney_sen_inverse(10, 0.1, 0.1),
    ] {
        let reference = outcome(&spec, rk45(1e-12));
        let tight = outcome(&spec, rk45(1e-10));
        let verlet = outcome(&spec, Method::Verlet { dt_us: None });
        let dt = verlet.dt_us / 8.0;
        let fine = outcome(&spec, Method::Verlet { dt_us: Some(dt) });
        let (t, f) = (reference.t_n.value.unwrap(), reference.f_n.value.unwrap());
        // The reference converges (measured: rtol 1e-12 is within ~2e-9 of
        // rtol 1e-14, rtol 1e-10 within ~5e-8) ...
        assert!(rel(tight.t_n.value.unwrap(), t) < 1e-7 && rel(tight.f_n.value.unwrap(), f) < 1e-7);
        // ... and the independent integrators agree to Verlet's error.
        assert!(
            rel(fine.t_n.value.unwrap(), t) < 2e-8,
            "T_N {:?} vs {t} ({spec:?})",
            fine.t_n.value
        );
        assert!(
            rel(fine.f_n.value.unwrap(), f) < 2e-8,
            "F_N {:?} vs {f}",
            fine.f_n.value
        );
        assert!(rel(verlet.t_n.value.unwrap(), t) < 1e-6 && rel(verlet.f_n.value.unwrap(), f) < 1e-6);
        assert!(rel(fine.t_n.time_us.unwrap(), reference.t_n.time_us.unwrap()) < 1e-8);
    }
}

#[test]
fn sliding_mode_scene_runs_and_converges() {
    // N = 30, q = 0.2, ω = 0.1: contacts stick at dδ/dt = 0 (Filippov sliding).
    let spec = ChainSpec::doney_sen_tapered(30, 0.2, 0.1);
    let a = outcome(&spec, rk45(1e-10));
    let b = outcome(&spec, rk45(1e-12));
    assert!(a.slide_events.unwrap() > 100, "{:?}", a.slide_events);
    assert!(rel(a.t_n.value.unwrap(), b.t_n.value.unwrap()) < 1e-7);
    assert!(
        rel(a.f_n.value.unwrap(), b.f_n.value.unwrap()) < 1e-8,
        "{:?} vs {:?}",
        a.f_n.value,
        b.f_n.value
    );
    let verlet = outcome(&spec, Method::Verlet { dt_us: None });
    assert!(verlet.slide_events.unwrap() > 100, "{:?}", verlet.slide_events);
    let plain_chain = outcome(
        &ChainSpec::doney_sen_tapered(20, 0.1, 0.05),
        Method::Verlet { dt_us: None },
    );
    assert_eq!(plain_chain.slide_events, Some(0));
    assert!(
        rel(verlet.t_n.value.unwrap(), b.t_n.value.unwrap()) < 1e-6,
        "{:?} vs {:?}",
        verlet.t_n.value,
        b.t_n.value
    );
}

#[test]
fn error_estimates_bracket_the_true_error() {
    use hertzchain_study::run_with_error_estimate;
    for spec in [
        ChainSpec::doney_sen_tapered(20, 0.1, 0.0),
        ChainSpec::doney_sen_tapered(20, 0.1, 0.05),
    ] {
        let truth = outcome(&spec, rk45(1e-13));
        for method in [
            Method::Verlet { dt_us: None },
            Method::Verlet { dt_us: Some(4e-3) },
            rk45(1e-8),
        ] {
            let o = run_with_error_estimate(
                &spec,
                &RunConfig {
                    method,
                    ..RunConfig::default()
                },
            )
            .unwrap();
            for (x, err, t) in [
                (o.t_n.value, o.t_n.err, truth.t_n.value),
                (o.f_n.value, o.f_n.err, truth.f_n.value),
            ] {
                let true_err = (x.unwrap() - t.unwrap()).abs();
                let est = err.unwrap();
                assert!(
                    est >= 0.5 * true_err && est <= 2.0 * true_err + 1e-10 * t.unwrap(),
                    "{method:?}: estimate {est:e} vs true error {true_err:e}"
                );
            }
        }
    }
}

#[test]
fn error_estimate_of_verlet_in_the_sliding_mode_is_first_order() {
    // Where contacts are held Verlet converges about first order, so the
    // estimate from a half-step rerun is 2|X(dt) − X(dt/2)|, not 4/3 of it.
    // F_N here is the force's first peak at a sliding entry of the last
    // contact (17.45 µs), whose Verlet error does not fall smoothly with dt
    // (measured at dt, dt/2, dt/4 from the default: +1.5e-8, −2.7e-8,
    // +9.0e-9 absolute, 7e-6 relative at most): the estimate, 8.4e-8, must
    // bound it without being far above it.
    use hertzchain_study::run_with_error_estimate;
    let spec = ChainSpec::doney_sen_tapered(30, 0.2, 0.1);
    let truth = outcome(&spec, rk45(1e-12)).f_n.value.unwrap();
    let o = run_with_error_estimate(
        &spec,
        &RunConfig {
            method: Method::Verlet { dt_us: None },
            ..RunConfig::default()
        },
    )
    .unwrap();
    assert!(o.slide_events.unwrap() > 0);
    let (true_err, est) = ((o.f_n.value.unwrap() - truth).abs(), o.f_n.err.unwrap());
    assert!(
        est >= true_err && est <= 10.0 * true_err + 1e-6 * truth,
        "estimate {est:e} vs true error {true_err:e}"
    );
}

/// Keeps the last non-substep state's velocities.
struct LastState(Vec<f64>);

impl hertzchain_integrate::Observer for LastState {
    fn observe(&mut self, s: &hertzchain_integrate::StepView<'_>) -> hertzchain_integrate::Flow {
        if !s.substep {
            self.0.clear();
            self.0.extend((0..s.grains()).map(|i| s.velocity_mm_per_us(i)));
        }
        hertzchain_integrate::Flow::Continue
    }
}

#[test]
fn verlet_converges_to_the_rk45_sliding_limit() {
    // By 17.3 µs the tail of N = 30, q = 0.2, ω = 0.1 has entered the
    // sliding mode several times. The RK45 reference (Filippov forces,
    // branch consistency settled after every step) is converged in rtol; the
    // Verlet with its sliding solve must approach it as dt shrinks.
    // Measured: largest velocity difference 6.5e-6 (dt = 2.2e-6 µs),
    // 6.9e-9 (2.2e-7), 4.1e-10 (5.4e-8) of the largest velocity; the
    // blended force alone: 1.3e-4, 8.5e-6, 2.7e-7.
    let spec = ChainSpec::doney_sen_tapered(30, 0.2, 0.1);
    let chain = spec.build().expect("chain");
    let model = hertzchain_contact::Model::new(chain.clone()).unwrap();
    let t_end = 17.3;
    let last = |method| {
        let mut s = LastState(Vec::new());
        let stats = hertzchain_integrate::run_method(&model, method, t_end, &mut s).expect("run");
        (s.0, stats)
    };
    let (rk, stats) = last(rk45(1e-11));
    assert!(stats.rk45.unwrap().slide_events >= 5, "{:?}", stats.rk45);
    let (rk_tight, _) = last(rk45(1e-12));
    let diff = |a: &[f64], b: &[f64]| {
        let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max) / scale
    };
    assert!(
        diff(&rk, &rk_tight) < 1e-8,
        "RK45 rtol 1e-11 vs 1e-12: {:.2e}",
        diff(&rk, &rk_tight)
    );
    let coarse = diff(
        &last(Method::Verlet {
            dt_us: Some(t_end / 8e6),
        })
        .0,
        &rk_tight,
    );
    let fine = diff(
        &last(Method::Verlet {
            dt_us: Some(t_end / 3.2e7),
        })
        .0,
        &rk_tight,
    );
    assert!(
        fine < 1e-6 && fine < coarse / 4.0,
        "Verlet: {coarse:.2e} at dt, {fine:.2e} at dt/4"
    );
}

/// Largest velocity difference between two states, relative to the
/// largest velocity of `b`.
fn velocity_diff(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max) / scale
}

/// Velocities at `t_end` of a run of `method`.
fn velocities_at(model: &hertzchain_contact::Model, method: Method, t_end: f64) -> Vec<f64> {
    let mut s = LastState(Vec::new());
    hertzchain_integrate::run_method(model, method, t_end, &mut s).expect("run");
    s.0
}

/// Velocities at `t_end` of the RK45 with the smooth loss switch of width `w`.
fn regularized_at(model: &hertzchain_contact::Model, w: f64, t_end: f64) -> Vec<f64> {
    let mut r = hertzchain_integrate::Rk45::new(model, Rk45Settings::with_rtol(1e-10))
        .and_then(|r| r.with_regularized_loss(w))
        .expect("regularised integrator");
    let mut s = LastState(Vec::new());
    r.run(t_end, &mut s).expect("run");
    s.0
}

#[test]
fn smooth_loss_switch_converges_to_the_filippov_reference() {
    // An independent oracle for the sliding mode: with the loss switch
    // smoothed over a width w of relative velocity there are no branches to
    // choose, and the solution tends to the Filippov one as w → 0, at first
    // order. Measured at 17.3 µs of N = 30, q = 0.2, ω = 0.1 (several slides
    // by then): 1.98e-4 at w = 1e-4, 5.97e-5 at w = 3e-5 (≈ 2 w).
    let chain = ChainSpec::doney_sen_tapered(30, 0.2, 0.1).build().expect("chain");
    let model = hertzchain_contact::Model::new(chain.clone()).unwrap();
    let t_end = 17.3;
    let filippov = velocities_at(&model, rk45(1e-12), t_end);
    let wide = velocity_diff(&regularized_at(&model, 1e-4, t_end), &filippov);
    let narrow = velocity_diff(&regularized_at(&model, 3e-5, t_end), &filippov);
    assert!(
        wide < 4e-4 && narrow < 1.2e-4,
        "w = 1e-4: {wide:.2e}, w = 3e-5: {narrow:.2e}"
    );
    assert!(narrow < wide / 2.5, "not first order in w: {wide:.2e} → {narrow:.2e}");
}

#[test]
fn verlet_holds_sliding_contacts_and_converges_where_chatter_does_not() {
    // By 19.9 µs a run of neighbouring contacts slides together. Measured
    // (velocity difference to RK45 rtol 1e-12, relative to the largest
    // velocity): Verlet with the held-contact solve 6.7e-3, 7.5e-4, 1.5e-4 at
    // dt = 19.9/8e6, /3.2e7, /1.28e8 µs; without it (the blended force
    // chattering) 1.6e-2, 8.8e-3, 6.1e-3, which stalls. The
    // smooth-switch oracle lands on the RK45 state (9.3e-4 at w = 3e-4,
    // 3.1e-4 at w = 1e-4) and 6.5e-3 from the chattering limit:
    // `sliding_limit_against_the_smooth_switch_oracle` (ignored; 4 min).
    let chain = ChainSpec::doney_sen_tapered(30, 0.2, 0.1).build().expect("chain");
    let model = hertzchain_contact::Model::new(chain.clone()).unwrap();
    let t_end = 19.9;
    let reference = velocities_at(&model, rk45(1e-12), t_end);
    let run = |steps: f64, solve: bool| {
        let mut v = hertzchain_integrate::Verlet::new(&model, t_end / steps).expect("verlet");
        if !solve {
            v = v.without_sliding_solve();
        }
        let mut s = LastState(Vec::new());
        v.run(t_end, &mut s).expect("run");
        velocity_diff(&s.0, &reference)
    };
    let (coarse, fine) = (run(8e6, true), run(3.2e7, true));
    assert!(fine < 2e-3 && fine < coarse / 3.0, "held: {coarse:.2e} → {fine:.2e}");
    let chatter = run(3.2e7, false);
    assert!(chatter > 4.0 * fine, "chatter {chatter:.2e} vs held {fine:.2e}");
}

#[test]
#[ignore = "4 minutes: the smooth-switch oracle at small widths"]
fn sliding_limit_against_the_smooth_switch_oracle() {
    let chain = ChainSpec::doney_sen_tapered(30, 0.2, 0.1).build().expect("chain");
    let model = hertzchain_contact::Model::new(chain.clone()).unwrap();
    let t_end = 19.9;
    let filippov = velocities_at(&model, rk45(1e-12), t_end);
    let mut chatter = hertzchain_integrate::Verlet::new(&model, t_end / 1e8)
        .expect("verlet")
        .without_sliding_solve();
    let mut s = LastState(Vec::new());
    chatter.run(t_end, &mut s).expect("run");
    for w in [3e-4, 1e-4] {
        let smooth = regularized_at(&model, w, t_end);
        let (to_filippov, to_chatter) = (velocity_diff(&smooth, &filippov), velocity_diff(&smooth, &s.0));
        eprintln!("w = {w:e}: {to_filippov:.3e} from RK45 (Filippov), {to_chatter:.3e} from chattering Verlet");
        assert!(to_filippov < 4.0 * w && to_chatter > 5.0 * to_filippov);
    }
}

#[test]
fn rk45_redoes_steps_that_hide_a_switch_and_its_reversal() {
    // N = 16, q = 0.1, ω = 0.09: contact 15 unloads at 32.705 µs and starts
    // to slide 6 ns later. At rtol = 1e-9 both fell inside one step between
    // the event probes; settling the branch only at the step's end (40 ns
    // late) moved F_N by 9e-4 (0.430217 against 0.430616). Steps whose end
    // has a newly inconsistent branch are now redone shorter.
    let spec = ChainSpec::doney_sen_tapered(16, 0.1, 0.09);
    let loose = outcome(&spec, rk45(1e-9));
    let tight = outcome(&spec, rk45(1e-12));
    assert!(
        rel(loose.f_n.value.unwrap(), tight.f_n.value.unwrap()) < 1e-7,
        "F_N {:?} vs {:?}",
        loose.f_n.value,
        tight.f_n.value
    );
    // The fixed-step integrator, with its own sliding solve, agrees.
    let verlet = outcome(&spec, Method::Verlet { dt_us: Some(5e-4) });
    assert!(
        rel(verlet.f_n.value.unwrap(), tight.f_n.value.unwrap()) < 1e-7,
        "{:?}",
        verlet.f_n.value
    );
}

/// The first maximum of one contact's applied force, from the samples an
/// integrator hands over (the signal must fall 1e-4 below it).
struct ForceMax {
    contact: usize,
    best: (f64, f64),
    done: bool,
}

impl Observer for ForceMax {
    fn observe(&mut self, s: &StepView<'_>) -> Flow {
        let f = s.contact_force_kn(self.contact);
        if f > self.best.1 {
            self.best = (s.t_us, f);
        } else if f < self.best.1 * (1.0 - 1e-4) && self.best.1 > 1e-6 {
            self.done = true;
            return Flow::Stop;
        }
        Flow::Continue
    }
}

#[test]
fn the_force_peak_at_a_sliding_entry_is_the_smooth_switch_limit() {
    // N = 30, q = 0.2, ω = 0.1: the last contact reaches dδ/dt = 0 at
    // 17.45 µs and is held; the force as applied drops there, and F_out is
    // its left limit, the loading value. The smooth switch has no jump: its
    // force's first maximum tends to that value as the width w → 0
    // (measured: relative distance 1.8e-4 at w = 1e-3, 1.7e-5 at 1e-4).
    let spec = ChainSpec::doney_sen_tapered(30, 0.2, 0.1);
    let filippov = outcome(&spec, rk45(1e-12));
    let f_out = filippov.f_out_kn.unwrap();
    assert!((filippov.f_n.time_us.unwrap() - 17.4532).abs() < 1e-3);
    let chain = spec.build().unwrap();
    let model = hertzchain_contact::Model::new(chain.clone()).unwrap();
    let smooth = |w: f64| {
        let mut r = hertzchain_integrate::Rk45::new(&model, Rk45Settings::with_rtol(1e-10))
            .and_then(|r| r.with_regularized_loss(w))
            .unwrap();
        let mut m = ForceMax {
            contact: 29,
            best: (0.0, 0.0),
            done: false,
        };
        r.run(25.0, &mut m).unwrap();
        assert!(m.done);
        m.best
    };
    let (t_wide, wide) = smooth(1e-3);
    let (t_narrow, narrow) = smooth(1e-4);
    let (e_wide, e_narrow) = (rel(wide, f_out), rel(narrow, f_out));
    eprintln!(
        "F_out {f_out:e}: w = 1e-3 {wide:e} at {t_wide} ({e_wide:.2e}), w = 1e-4 {narrow:e} at {t_narrow} ({e_narrow:.2e})"
    );
    assert!(
        e_narrow < 1e-3 && e_narrow < e_wide / 3.0,
        "{e_wide:.2e} → {e_narrow:.2e}"
    );
    assert!((t_narrow - 17.4532).abs() < 0.05);
    // The compression maximum is a different, later and larger value.
    assert!(filippov.f_out_compression_time_us.unwrap() > 20.0);
    assert!(filippov.f_out_compression_kn.unwrap() > 5.0 * f_out);
}

#[test]
fn force_ratio_has_no_jump_where_the_last_contact_starts_to_slide() {
    // N = 20, q = 0.1: from ω = 0.06 the last contact is held at its first
    // maximum of compression. The old rule (the compression maximum) jumped
    // from 0.1895 at ω = 0.05 to 0.3472 at 0.06; the force's first peak
    // falls smoothly with ω, as the energy ratio does.
    let mut last: Option<(f64, f64)> = None;
    for k in 2..=10 {
        let w = k as f64 / 100.0;
        let o = outcome(
            &ChainSpec::doney_sen_tapered(20, 0.1, w),
            Method::Rk45(Rk45Settings::default()),
        );
        let (f, t) = (o.f_n.value.unwrap(), o.t_n.value.unwrap());
        if let Some((f0, t0)) = last {
            assert!(f < f0 && f > 0.85 * f0, "ω = {w}: F_N {f0} → {f}");
            assert!(t < t0);
        }
        last = Some((f, t));
    }
}

/// Records, at every state, the last grain's velocity and acceleration and
/// the listed contacts' overlap, rate, force and mode, and a contact it does
/// not list; asks for those contacts inside steps, or for everything.
struct SubstepRecord {
    contacts: Vec<usize>,
    whole: bool,
    unlisted: usize,
    seen: Vec<Vec<u64>>,
    unlisted_force: Vec<u64>,
}

impl Observer for SubstepRecord {
    fn observe(&mut self, s: &StepView<'_>) -> Flow {
        let last = s.grains() - 1;
        let mut row = vec![
            s.t_us.to_bits(),
            s.velocity_mm_per_us(last).to_bits(),
            s.acceleration(last).to_bits(),
        ];
        for &c in &self.contacts {
            row.extend([s.overlap_mm(c), s.overlap_rate(c), s.contact_force_kn(c)].map(f64::to_bits));
            row.push(s.contact_mode(c).code() as u64);
        }
        self.seen.push(row);
        self.unlisted_force.push(s.contact_force_kn(self.unlisted).to_bits());
        Flow::Continue
    }
    fn substep_reads(&self) -> Reads {
        if self.whole {
            Reads::All
        } else {
            Reads::Contacts(self.contacts.clone())
        }
    }
}

#[test]
fn substeps_filled_for_a_few_contacts_give_their_values_bit_for_bit() {
    // RK45 fills only the contacts an observer reads inside a step (the
    // ratio probe's). Their values must be the whole state's, bit for bit,
    // elastic and lossy, with contacts that slide (N = 30, q = 0.2,
    // ω = 0.1: the solve over held runs takes the whole-state path) and an
    // inverse chain.
    for spec in [
        ChainSpec::doney_sen_tapered(12, 0.05, 0.0),
        ChainSpec::doney_sen_tapered(20, 0.1, 0.05),
        ChainSpec::doney_sen_tapered(30, 0.2, 0.1),
        ChainSpec::doney_sen_inverse(10, 0.1, 0.05),
    ] {
        let model = Model::new(spec.build().unwrap()).unwrap();
        let n = model.chain().len();
        let record = |whole: bool| {
            let mut r = SubstepRecord {
                contacts: vec![1, n - 1, n],
                whole,
                unlisted: n / 2,
                seen: Vec::new(),
                unlisted_force: Vec::new(),
            };
            let mut rk = Rk45::new(&model, Rk45Settings::default()).unwrap();
            rk.run(80.0, &mut r).unwrap();
            r
        };
        let (few, whole) = (record(false), record(true));
        assert!(few.seen.len() > 1000, "{} states", few.seen.len());
        assert_eq!(few.seen, whole.seen, "N = {n}");
        // (The few-contact path ran: an unlisted contact's force inside a
        // step is stale there.)
        assert_ne!(few.unlisted_force, whole.unlisted_force, "N = {n}");
    }
}

/// Every value an observer can read, bit for bit, at every observation.
struct WholeRecord {
    reads: Reads,
    seen: Vec<Vec<u64>>,
}

impl Observer for WholeRecord {
    fn observe(&mut self, s: &StepView<'_>) -> Flow {
        let mut row = vec![s.t_us.to_bits()];
        for g in 0..s.grains() {
            row.extend([s.displacement_mm(g), s.velocity_mm_per_us(g), s.acceleration(g)].map(f64::to_bits));
        }
        for c in 0..=s.grains() {
            row.extend([s.overlap_mm(c), s.overlap_rate(c), s.contact_force_kn(c)].map(f64::to_bits));
            row.push(s.contact_mode(c).code() as u64);
        }
        self.seen.push(row);
        Flow::Continue
    }
    fn substep_reads(&self) -> Reads {
        self.reads.clone()
    }
}

#[test]
fn the_active_window_steps_the_chain_bit_for_bit_as_the_whole_chain() {
    // RK45 steps only the grains the pulse has reached (the state ahead of
    // it is exactly zero). Every value an observer reads must be the whole
    // chain's, bit for bit: elastic, lossy with sliding contacts, inverse, a
    // free end, another exponent, gaps, a decorated pattern, an impulse
    // into the wall, every grain moving, and a precompressed chain (whose
    // window is the whole chain from the start).
    let scenes = [
        "[chain]\nkind = \"tapered\"\ngrains = 40\ntaper = 0.05\n",
        "omega = 0.1\n[chain]\nkind = \"tapered\"\ngrains = 30\ntaper = 0.2\n",
        "omega = 0.05\n[chain]\nkind = \"inverse\"\ngrains = 20\ntaper = 0.1\n",
        "omega = 0.02\n[chain]\nkind = \"monodisperse\"\ngrains = 60\n[right]\nkind = \"free\"\n",
        "omega = 0.03\n[chain]\nkind = \"monodisperse\"\ngrains = 25\n[contact]\nexponent = 2.5\n",
        "[chain]\nkind = \"explicit\"\nradii_mm = [5.0, 4.0, 4.5, 3.0, 3.5, 2.0]\n\
         gaps_mm = [0.0, 0.001, 0.0, 0.002, 0.0, 0.0, 0.0]\n",
        "omega = 0.05\n[materials.steel]\ndensity_mg_per_mm3 = 7.8\nyoungs_modulus_gpa = 200.0\n\
         poisson_ratio = 0.3\n[chain]\nkind = \"pattern\"\n\
         unit = [{ radius_mm = 5.0 }, { radius_mm = 1.5, material = \"steel\" }]\nrepeat = 10\n",
        "omega = 0.05\n[chain]\nkind = \"tapered\"\ngrains = 30\ntaper = 0.05\n\
         [impulse]\nvelocity_mm_per_us = -0.01\n",
        "[chain]\nkind = \"monodisperse\"\ngrains = 12\n\
         [impulse]\nvelocities_mm_per_us = [0.01, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -0.005]\n",
        "omega = 0.05\n[chain]\nkind = \"tapered\"\ngrains = 15\ntaper = 0.05\n[load]\nforce_kn = 0.05\n\
         [impulse]\nvelocity_mm_per_us = 0.01\n",
    ];
    let mut windowed = 0;
    for text in scenes {
        let scene = hertzchain_study::scene::Scene::parse(text).unwrap();
        let model = Model::new(scene.chain.build().unwrap()).unwrap();
        let n = model.chain().len();
        for reads in [Reads::All, Reads::Contacts(vec![1, n - 1, n])] {
            let record = |full: bool| {
                let mut r = WholeRecord {
                    reads: reads.clone(),
                    seen: Vec::new(),
                };
                let rk = Rk45::new(&model, Rk45Settings::default()).unwrap();
                let mut rk = if full { rk.full_width() } else { rk };
                // (Stopped early once, to see the window, then run on.)
                rk.run(3.0, &mut r).unwrap();
                let early = rk.window_grains();
                rk.run(60.0, &mut r).unwrap();
                (r.seen, early, rk.counts())
            };
            let (win, early, counts) = record(false);
            let (full, early_full, counts_full) = record(true);
            assert_eq!(early_full, n);
            assert!(win.len() > 100, "{} states", win.len());
            assert!(win == full, "the window changed what observers see in\n{text}");
            assert_eq!(counts, counts_full, "{text}");
            if early < n {
                windowed += 1;
            }
        }
    }
    // (The window ran: it was short of the chain early on in most scenes.)
    assert!(windowed >= 12, "{windowed} windowed runs");
}
