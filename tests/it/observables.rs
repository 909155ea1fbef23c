//! The studies' observables against closed forms: the leading wave of a
//! linear chain (Bessel functions), a pair's restitution under the loss
//! law (√(1 − ω)), and sensor grains in static equilibrium.

use hertzchain_integrate::{Method, Rk45Settings};
use hertzchain_study::scene::Scene;
use hertzchain_study::{RunConfig, SeriesSpec, Until, run};
use hertzchain_tests::closed_form::linear_chain_wave;
use hertzchain_tests::rel;

const LINEAR: &str = r#"
[chain]
kind = "monodisperse"
grains = 120
radius_mm = 5.0
[contact]
exponent = 1.0
stiffness_kn_per_mm_n = 50.0
[load]
force_kn = 0.5
[impulse]
velocity_mm_per_us = 0.001
"#;

#[test]
fn the_wave_of_a_linear_chain_has_the_bessel_solutions_speed_peak_and_width() {
    let scene = Scene::parse(LINEAR).unwrap();
    let chain = scene.chain.build().unwrap();
    let (k, m, r) = (50.0, chain.mass_mg()[0], 5.0);
    let omega = 2.0 * (k / m).sqrt();
    let (a, b) = (20, 60);
    // Centres at rest: 2R less the static overlap F0/k.
    let spacing = 2.0 * r - 0.5 / k;
    let (speed, xb, peak, width) = linear_chain_wave(a, b, omega, spacing);
    for (method, tol) in [
        (Method::Rk45(Rk45Settings::new(1e-11, 1e-11).unwrap()), 1e-7),
        (Method::Verlet { dt_us: None }, 1e-5),
    ] {
        let cfg = RunConfig {
            method,
            wave: Some((a as usize, b as usize)),
            ratios: false,
            ..RunConfig::default()
        };
        let out = run(&scene.chain, &cfg).unwrap();
        let w = out.wave.expect("a wave");
        assert!(
            rel(w.speed_mm_per_us, speed) < tol,
            "{method:?}: {} against {speed}",
            w.speed_mm_per_us
        );
        assert!(
            rel(w.time_b_us, xb / omega) < tol,
            "{method:?}: {} against {}",
            w.time_b_us,
            xb / omega
        );
        assert!(
            rel(w.peak_velocity_mm_per_us, 0.001 * peak) < tol,
            "{method:?}: peak {}",
            w.peak_velocity_mm_per_us
        );
        let wg = w.width_grains.expect("a width");
        assert!(rel(wg, width) < 10.0 * tol, "{method:?}: width {wg} against {width}");
        // The largest force between A and B is the static load plus the
        // pulse's (its dynamic part a small fraction of it here), and the
        // run stopped once the pulse had passed B.
        assert!(w.peak_force_kn > 0.5 && w.peak_force_kn < 0.6, "{}", w.peak_force_kn);
        assert_eq!(out.stop_reason, hertzchain_study::Stop::FirstPeaks);
    }
}

#[test]
fn a_wave_between_grains_in_the_wrong_order_or_beyond_the_chain_is_refused() {
    let scene = Scene::parse(LINEAR).unwrap();
    for (a, b) in [(60, 20), (20, 20), (0, 5), (5, 121)] {
        let cfg = RunConfig {
            wave: Some((a, b)),
            ..RunConfig::default()
        };
        let e = run(&scene.chain, &cfg).unwrap_err().to_string();
        assert!(e.contains("wave") && e.contains("1 ≤ A < B ≤ 120"), "{e}");
    }
}

const MONO: &str = "[chain]\nkind = \"monodisperse\"\ngrains = 2\nradius_mm = 2.0";

fn pair(omega: f64, extra: &str) -> Scene {
    Scene::parse(&format!(
        "omega = {omega}\n{extra}\n[left]\nkind = \"free\"\n[right]\nkind = \"free\"\n\
         [impulse]\nvelocity_mm_per_us = 0.004\n"
    ))
    .unwrap()
}

#[test]
fn a_pairs_restitution_under_the_loss_law_is_the_square_root_of_one_less_omega() {
    // Unloading at (1 − ω) of the loading force returns (1 − ω) of the
    // stored energy: e = √(1 − ω), exactly, at any speed.
    for omega in [0.0, 0.05, 0.3] {
        for method in [
            Method::Rk45(Rk45Settings::new(1e-12, 1e-12).unwrap()),
            Method::Verlet { dt_us: None },
        ] {
            let s = pair(omega, MONO);
            let cfg = RunConfig {
                method,
                restitution: true,
                ..RunConfig::default()
            };
            let out = run(&s.chain, &cfg).unwrap();
            let e = out.restitution.expect("separated");
            let exact = (1.0 - omega).sqrt();
            let tol = if matches!(method, Method::Rk45(_)) { 1e-9 } else { 1e-5 };
            assert!(
                (e - exact).abs() < tol,
                "ω = {omega}, {method:?}: e = {e} against {exact}"
            );
        }
    }
}

#[test]
fn restitution_needs_two_bodies_that_part() {
    // Four bodies (two grains between walls).
    let s = Scene::parse("[chain]\nkind = \"monodisperse\"\ngrains = 2\n").unwrap();
    let cfg = RunConfig {
        restitution: true,
        ..RunConfig::default()
    };
    let e = run(&s.chain, &cfg).unwrap_err().to_string();
    assert!(e.contains("restitution") && e.contains("two bodies"), "{e}");
    // Two bodies that never meet within t_end.
    let s = pair(
        0.0,
        "[chain]\nkind = \"explicit\"\nradii_mm = [2.0, 2.0]\ngaps_mm = [5.0]",
    );
    let cfg = RunConfig {
        restitution: true,
        t_end_us: 10.0,
        ..RunConfig::default()
    };
    let e = run(&s.chain, &cfg).unwrap_err().to_string();
    assert!(e.contains("did not separate"), "{e}");
}

#[test]
fn a_sensor_grain_reads_the_mean_of_its_two_contact_forces() {
    // A loaded chain at rest: every contact carries F0, so does every
    // sensor; a column under gravity on its floor: the contacts above and
    // below grain j from the top carry (j − 1) m g and j m g.
    let s =
        Scene::parse("[chain]\nkind = \"monodisperse\"\ngrains = 6\n[load]\nforce_kn = 0.2\n[run]\nt_end_us = 5.0\n")
            .unwrap();
    let cfg = RunConfig {
        series: Some(SeriesSpec {
            path: None,
            every: 10,
            grains: vec![1],
            contacts: vec![],
            sensors: vec![1, 3, 6],
            sample_us: None,
            times: vec![],
        }),
        method: Method::Verlet { dt_us: None },
        until: Until::TEnd,
        t_end_us: 5.0,
        ..RunConfig::default()
    };
    let t = run(&s.chain, &cfg).unwrap().series.unwrap();
    for g in [1, 3, 6] {
        let col = t.column(&format!("sensor_kn_g{g}")).unwrap();
        assert!(col.iter().all(|f| rel(*f, 0.2) < 1e-12), "grain {g}: {:?}", &col[..3]);
    }
    let s = Scene::parse(
        "[chain]\nkind = \"monodisperse\"\ngrains = 5\n[left]\nkind = \"free\"\n\
         [body_force]\nacceleration_mm_per_us2 = 9.81e-9\n",
    )
    .unwrap();
    let chain = s.chain.build().unwrap();
    let mg = chain.mass_mg()[0] * 9.81e-9;
    let cfg = RunConfig {
        series: cfg.series.map(|s| SeriesSpec {
            sensors: vec![1, 3, 5],
            ..s
        }),
        ..cfg
    };
    let t = run(&s.chain, &cfg).unwrap().series.unwrap();
    for g in [1, 3, 5] {
        let col = t.column(&format!("sensor_kn_g{g}")).unwrap();
        let exact = (f64::from(g) - 0.5) * mg;
        assert!(
            col.iter().all(|f| rel(*f, exact) < 1e-9),
            "grain {g}: {} against {exact}",
            col[0]
        );
    }
}
