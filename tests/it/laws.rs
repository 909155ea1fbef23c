//! Contact laws other than Hertz's: F = k δ^n (n = 1 linear springs,
//! n = 2 cones, n = 2.5), checked against closed forms computed here, not
//! by the crate, and between the two integrators.

use hertzchain_core::{ChainSpec, ContactSpec};
use hertzchain_integrate::{Method, Rk45Settings};
use hertzchain_study::{RunConfig, Until, run};
use hertzchain_tests::{binary_pair, rel, simulate_collision};

fn with_law(mut spec: ChainSpec, n: f64, k: Option<f64>) -> ChainSpec {
    spec.contact = ContactSpec {
        exponent: n,
        stiffness_kn_per_mm_n: k,
    };
    spec
}

#[test]
fn a_linear_contact_lasts_pi_root_mu_over_k() {
    // n = 1: a harmonic half-period, t_c = π √(μ/k) and δ_max = v √(μ/k)
    // whatever the speed; with the loss law e = √(1 − ω) still.
    let k = 2000.0;
    for (v, omega) in [(0.01, 0.0), (0.05, 0.0), (0.01, 0.2)] {
        let spec = with_law(binary_pair(5.0, v, omega), 1.0, Some(k));
        let m = spec.build().unwrap().mass_mg()[0];
        let mu = 0.5 * m;
        let (got, _) = simulate_collision(&spec, 20_000.0);
        let t_load = 0.5 * std::f64::consts::PI * (mu / k).sqrt();
        let tc = t_load + t_load / (1.0 - omega).sqrt();
        assert!(
            rel(got.contact_time_us, tc) < 1e-5,
            "v {v}: t_c {} vs {tc}",
            got.contact_time_us
        );
        assert!(
            rel(got.delta_max_mm, v * (mu / k).sqrt()) < 1e-5,
            "δ_max {}",
            got.delta_max_mm
        );
        assert!(
            rel(got.restitution, (1.0 - omega).sqrt()) < 1e-5,
            "e {}",
            got.restitution
        );
    }
}

#[test]
fn power_law_collisions_match_their_closed_forms() {
    // δ_max = ((n + 1) μ v² / (2k))^{1/(n+1)}; t_c = 2 (δ_max / v) ∫₀¹
    // (1 − x^{n+1})^{−1/2} dx, the integral by quadrature here.
    let integral = |n: f64| {
        let f = |s: f64| {
            let x: f64 = 1.0 - s * s;
            if s == 0.0 {
                2.0 / (n + 1.0f64).sqrt()
            } else {
                2.0 * s / (1.0 - x.powf(n + 1.0)).sqrt()
            }
        };
        let m = 20_000;
        let h = 1.0 / m as f64;
        let mut sum = f(0.0) + f(1.0);
        for i in 1..m {
            sum += if i % 2 == 1 { 4.0 } else { 2.0 } * f(i as f64 * h);
        }
        sum * h / 3.0
    };
    for n in [2.0, 2.5] {
        let v = 0.01;
        let spec = with_law(binary_pair(5.0, v, 0.0), n, None);
        let chain = spec.build().unwrap();
        let mu = 0.5 * chain.mass_mg()[0];
        let k = (2.5f64).sqrt() / 0.003266; // Hertz prefactor of two 5 mm SiC grains
        let d_max = ((n + 1.0) * mu * v * v / (2.0 * k)).powf(1.0 / (n + 1.0));
        let tc = 2.0 * d_max / v * integral(n);
        let (got, _) = simulate_collision(&spec, 20_000.0);
        assert!(
            rel(got.delta_max_mm, d_max) < 1e-5,
            "n = {n}: δ_max {} vs {d_max}",
            got.delta_max_mm
        );
        assert!(
            rel(got.contact_time_us, tc) < 1e-5,
            "n = {n}: t_c {} vs {tc}",
            got.contact_time_us
        );
    }
}

#[test]
fn energy_is_conserved_for_every_exponent_without_loss() {
    for n in [1.0, 2.0, 2.5] {
        let spec = with_law(ChainSpec::doney_sen_tapered(10, 0.05, 0.0), n, None);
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
        let drift = e.energy_max_deviation_j / e.energy_initial_j;
        // Velocity Verlet's energy error on a harmonic contact is bounded by
        // (ω dt)²/8 of its energy; the default step resolves the shortest
        // contact in 1000 steps, ω dt ≤ π/1000 (1.2e-6), and stiffer laws
        // sharpen the peak: allow three times that.
        let bound = 3.0 * (std::f64::consts::PI / 1000.0).powi(2) / 8.0;
        assert!(
            drift < bound,
            "n = {n}: max |E − E0| / E0 = {drift} (bound {bound:.1e})"
        );
        assert!(rel(e.energy_final_j, e.energy_initial_j) < bound);
    }
}

#[test]
fn both_integrators_agree_on_other_laws() {
    for (n, omega) in [(1.0, 0.0), (1.0, 0.05), (2.0, 0.05), (2.5, 0.1)] {
        let spec = with_law(ChainSpec::doney_sen_tapered(12, 0.05, omega), n, None);
        let cfg = |method| RunConfig {
            method,
            ..RunConfig::default()
        };
        let r = run(&spec, &cfg(Method::Rk45(Rk45Settings::with_rtol(1e-12)))).unwrap();
        // Verlet at half its default step (second order: 1.5e-6 at the
        // default step for n = 1, ω = 0).
        let model = hertzchain_contact::Model::new(spec.build().unwrap()).unwrap();
        let dt = hertzchain_integrate::TimeScales::new(&model).unwrap().default_dt_us();
        let v = run(&spec, &cfg(Method::Verlet { dt_us: Some(0.5 * dt) })).unwrap();
        for (what, a, b) in [("T_N", r.t_n.value, v.t_n.value), ("F_N", r.f_n.value, v.f_n.value)] {
            let (a, b) = (a.unwrap(), b.unwrap());
            assert!(
                rel(a, b) < 1e-6,
                "n = {n}, ω = {omega}: {what} {a} (rk45) vs {b} (verlet)"
            );
        }
        // Not the Hertz numbers: the law matters.
        let hertz = run(
            &ChainSpec::doney_sen_tapered(12, 0.05, omega),
            &cfg(Method::Verlet { dt_us: None }),
        )
        .unwrap();
        assert!(rel(hertz.t_n.value.unwrap(), r.t_n.value.unwrap()) > 1e-3);
    }
}

#[test]
fn scene_files_choose_the_law_and_bad_laws_are_refused() {
    use hertzchain_study::scene::Scene;
    let s = Scene::parse(
        "[chain]\nkind = \"monodisperse\"\ngrains = 4\n[contact]\nexponent = 1.0\nstiffness_kn_per_mm_n = 500.0\n",
    )
    .unwrap();
    assert_eq!(s.chain.contact.exponent, 1.0);
    assert_eq!(s.chain.contact.stiffness_kn_per_mm_n, Some(500.0));
    for bad in [
        "exponent = 0.5",
        "exponent = nan",
        "exponent = 1.5\nstiffness_kn_per_mm_n = -1.0",
    ] {
        let s = Scene::parse(&format!(
            "[chain]\nkind = \"monodisperse\"\ngrains = 4\n[contact]\n{bad}\n"
        ))
        .unwrap();
        let e = s.chain.build().unwrap_err().to_string();
        assert!(e.contains("exponent") || e.contains("stiffness"), "{bad}: {e}");
    }
    assert!(Scene::parse("[chain]\nkind = \"monodisperse\"\ngrains = 4\n[contact]\nexponnent = 1.0\n").is_err());
}
