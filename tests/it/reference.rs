//! The RK45 reference: exact oracles, agreement with Verlet, convergence,
//! and a scene in the sliding mode of the loss law.

use hertzchain_contact::BinaryCollision;
use hertzchain_core::ChainSpec;
use hertzchain_integrate::{Method, Rk45Settings};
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
        let (t, f) = (reference.t_n.unwrap(), reference.f_n.unwrap());
        // The reference converges (measured: rtol 1e-12 is within ~2e-9 of
        // rtol 1e-14, rtol 1e-10 within ~5e-8) ...
        assert!(rel(tight.t_n.unwrap(), t) < 1e-7 && rel(tight.f_n.unwrap(), f) < 1e-7);
        // ... and the independent integrators agree to Verlet's error.
        assert!(rel(fine.t_n.unwrap(), t) < 2e-8, "T_N {:?} vs {t} ({spec:?})", fine.t_n);
        assert!(rel(fine.f_n.unwrap(), f) < 2e-8, "F_N {:?} vs {f}", fine.f_n);
        assert!(rel(verlet.t_n.unwrap(), t) < 1e-6 && rel(verlet.f_n.unwrap(), f) < 1e-6);
        assert!(rel(fine.t_out_time_us.unwrap(), reference.t_out_time_us.unwrap()) < 1e-8);
    }
}

#[test]
fn sliding_mode_scene_runs_and_converges() {
    // N = 30, q = 0.2, ω = 0.1: contacts stick at dδ/dt = 0 (Filippov sliding).
    let spec = ChainSpec::doney_sen_tapered(30, 0.2, 0.1);
    let a = outcome(&spec, rk45(1e-10));
    let b = outcome(&spec, rk45(1e-12));
    assert!(a.slide_events.unwrap() > 100, "{:?}", a.slide_events);
    assert!(rel(a.t_n.unwrap(), b.t_n.unwrap()) < 1e-7);
    assert!(rel(a.f_n.unwrap(), b.f_n.unwrap()) < 1e-8, "{:?} vs {:?}", a.f_n, b.f_n);
    let verlet = outcome(&spec, Method::Verlet { dt_us: None });
    assert!(
        rel(verlet.t_n.unwrap(), b.t_n.unwrap()) < 1e-6,
        "{:?} vs {:?}",
        verlet.t_n,
        b.t_n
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
            for (x, err, t) in [(o.t_n, o.t_n_err, truth.t_n), (o.f_n, o.f_n_err, truth.f_n)] {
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
    // blended Verlet must approach it as dt shrinks. Measured: largest
    // velocity difference 1.3e-4 (dt = 2.2e-6 µs), 8.5e-6 (2.2e-7),
    // 2.7e-7 (5.4e-8) of the largest velocity.
    let spec = ChainSpec::doney_sen_tapered(30, 0.2, 0.1);
    let chain = spec.build().expect("chain");
    let table = hertzchain_contact::ContactTable::new(&chain);
    let t_end = 17.3;
    let last = |method| {
        let mut s = LastState(Vec::new());
        let stats = hertzchain_integrate::run_method(&chain, &table, method, t_end, &mut s).expect("run");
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
        fine < 5e-5 && fine < coarse / 4.0,
        "Verlet: {coarse:.2e} at dt, {fine:.2e} at dt/4"
    );
}
