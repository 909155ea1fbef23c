//! Exact results: binary Hertz collisions, energy conservation, scale
//! invariance, convergence order.

use hertzchain_core::{ChainSpec, Initial, Shape};
use hertzchain_study::{RunConfig, RunOutcome, Until, run};
use hertzchain_tests::{binary_pair, grain_on_wall, rel, simulate_collision};

/// (scene, ω) → contact time, δ_max and e match the closed forms to 1e-5.
fn check_collision(spec: ChainSpec) {
    let omega = spec.omega;
    let (m, exact) = simulate_collision(&spec, 20_000.0);
    let tc = exact.contact_time_lossy_us(omega);
    let e = hertzchain_contact::BinaryCollision::restitution(omega);
    assert!(
        rel(m.contact_time_us, tc) < 1e-5,
        "t_c {} vs {tc} ({spec:?})",
        m.contact_time_us
    );
    assert!(
        rel(m.delta_max_mm, exact.delta_max_mm()) < 1e-5,
        "δ_max {} vs {}",
        m.delta_max_mm,
        exact.delta_max_mm()
    );
    assert!(rel(m.restitution, e) < 1e-5, "e {} vs {e} (ω = {omega})", m.restitution);
}

#[test]
fn binary_collision_elastic() {
    check_collision(binary_pair(5.0, 0.01, 0.0));
    check_collision(binary_pair(0.5, 0.3, 0.0));
}

#[test]
fn binary_collision_lossy_restitution_is_sqrt_one_minus_omega() {
    for omega in [0.05, 0.1, 0.3] {
        check_collision(binary_pair(5.0, 0.01, omega));
    }
}

#[test]
fn grain_on_wall_collision() {
    for omega in [0.0, 0.1] {
        check_collision(grain_on_wall(5.0, 0.01, omega));
    }
}

#[test]
fn published_binary_numbers() {
    // PHYSICS-CHECKS.md: SiC, R = 5 mm, v = 0.01: grain–grain t_c ≈ 10.1 µs,
    // grain–wall t_c ≈ 11.6 µs, measured from the simulation.
    let (g, _) = simulate_collision(&binary_pair(5.0, 0.01, 0.0), 5000.0);
    let (w, _) = simulate_collision(&grain_on_wall(5.0, 0.01, 0.0), 5000.0);
    assert!((g.contact_time_us - 10.1).abs() < 0.05, "{}", g.contact_time_us);
    assert!((w.contact_time_us - 11.6).abs() < 0.05, "{}", w.contact_time_us);
}

fn ratios(spec: &ChainSpec, dt: Option<f64>) -> RunOutcome {
    run(
        spec,
        &RunConfig {
            method: hertzchain_integrate::Method::Verlet { dt_us: dt },
            ..RunConfig::default()
        },
    )
    .expect("run")
}

#[test]
fn energy_is_conserved_without_loss() {
    // N = 20, q = 0.1, ω = 0 over the paper's 1000 µs at the default step.
    let spec = ChainSpec::doney_sen_tapered(20, 0.1, 0.0);
    let out = run(
        &spec,
        &RunConfig {
            energy: true,
            until: Until::TEnd,
            ..RunConfig::default()
        },
    )
    .unwrap();
    let e = out.energy.unwrap();
    // A fixed-step run ends on the last step at or before t_end.
    assert!(out.stopped_at_us <= 1000.0 && out.stopped_at_us > 1000.0 - out.dt_us);
    let drift = e.energy_max_deviation_j / e.energy_initial_j;
    assert!(drift < 2e-6, "max |E − E0| / E0 = {drift}");
    assert!(rel(e.energy_final_j, e.energy_initial_j) < 2e-6);
}

#[test]
fn lossy_chain_dissipates() {
    let spec = ChainSpec::doney_sen_tapered(10, 0.05, 0.05);
    let out = run(
        &spec,
        &RunConfig {
            energy: true,
            until: Until::TEnd,
            t_end_us: 300.0,
            ..RunConfig::default()
        },
    )
    .unwrap();
    let e = out.energy.unwrap();
    assert!(e.dissipated_j > 0.01 * e.energy_initial_j, "{e:?}");
    assert!(e.energy_final_j > 0.0 && e.energy_final_j < e.energy_initial_j);
}

fn scaled(n: usize, q: f64, omega: f64, r1: f64, v0: f64) -> ChainSpec {
    let mut s = ChainSpec::doney_sen_tapered(n, q, omega);
    s.shape = Shape::Tapered {
        grains: n,
        taper: q,
        radius_mm: r1,
    };
    s.initial = Initial::Struck { velocity_mm_per_us: v0 };
    s
}

#[test]
fn t_n_and_f_n_are_scale_invariant() {
    for (n, q, omega) in [(20, 0.1, 0.0), (12, 0.05, 0.05)] {
        let base = ratios(&scaled(n, q, omega, 5.0, 0.01), None);
        for (r1, v0) in [(10.0, 0.01), (5.0, 0.1), (0.01, 1e-4)] {
            // The default step scales exactly like the dynamics (R · v^{−1/5}),
            // so the discrete runs agree to rounding.
            let o = ratios(&scaled(n, q, omega, r1, v0), None);
            let (t, f) = (o.t_n.value.unwrap(), o.f_n.value.unwrap());
            assert!(
                rel(t, base.t_n.value.unwrap()) < 1e-9,
                "T_N {t} vs {:?} at R1 = {r1}, v0 = {v0}",
                base.t_n.value
            );
            assert!(
                rel(f, base.f_n.value.unwrap()) < 1e-9,
                "F_N {f} vs {:?}",
                base.f_n.value
            );
            let scale_t = (r1 / 5.0) * (v0 / 0.01f64).powf(-0.2);
            assert!(rel(o.t_n.time_us.unwrap(), scale_t * base.t_n.time_us.unwrap()) < 1e-9);
        }
        // With one fixed step for all, they agree to the integrator's error.
        let dt = 1e-3;
        let a = ratios(&scaled(n, q, omega, 5.0, 0.01), Some(dt));
        let b = ratios(&scaled(n, q, omega, 10.0, 0.01), Some(dt));
        let c = ratios(&scaled(n, q, omega, 5.0, 0.1), Some(dt));
        for o in [b, c] {
            assert!(
                rel(o.t_n.value.unwrap(), a.t_n.value.unwrap()) < 1e-5,
                "{:?} vs {:?}",
                o.t_n.value,
                a.t_n.value
            );
            assert!(
                rel(o.f_n.value.unwrap(), a.f_n.value.unwrap()) < 1e-5,
                "{:?} vs {:?}",
                o.f_n.value,
                a.f_n.value
            );
        }
    }
}

/// Slope of log(error) against log(dt) by least squares.
fn observed_order(dts: &[f64], errs: &[f64]) -> f64 {
    let x: Vec<f64> = dts.iter().map(|d| d.ln()).collect();
    let y: Vec<f64> = errs.iter().map(|e| e.ln()).collect();
    let (mx, my) = (
        x.iter().sum::<f64>() / x.len() as f64,
        y.iter().sum::<f64>() / y.len() as f64,
    );
    let sxy: f64 = x.iter().zip(&y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    sxy / sxx
}

#[test]
fn verlet_is_second_order_with_and_without_loss() {
    for omega in [0.0, 0.05] {
        let spec = ChainSpec::doney_sen_tapered(20, 0.1, omega);
        let reference = ratios(&spec, Some(6.25e-5)).t_n.value.unwrap();
        let dts = [4e-3, 2e-3, 1e-3, 5e-4];
        let errs: Vec<f64> = dts
            .iter()
            .map(|&dt| rel(ratios(&spec, Some(dt)).t_n.value.unwrap(), reference))
            .collect();
        let p = observed_order(&dts, &errs);
        assert!(
            p > 1.8 && p < 2.8,
            "ω = {omega}: observed order {p:.2}, errors {errs:?}"
        );
    }
}
