//! The studies' observables against closed forms: the leading wave of a
//! linear chain (Bessel functions), a pair's restitution under the loss
//! law (√(1 − ω)), and sensor grains in static equilibrium.

use hertzchain_integrate::{Method, Rk45Settings};
use hertzchain_study::scene::Scene;
use hertzchain_study::{RunConfig, SeriesSpec, Until, run};
use hertzchain_tests::rel;

/// J_n(x) by the trapezoid rule on Bessel's integral (1/π) ∫₀^π cos(nτ −
/// x sin τ) dτ: the integrand is smooth and periodic, so the rule converges
/// geometrically once its points outnumber n + x.
fn bessel_j(n: i32, x: f64) -> f64 {
    let m = 4000;
    let h = std::f64::consts::PI / m as f64;
    let f = |t: f64| (f64::from(n) * t - x * t.sin()).cos();
    let inner: f64 = (1..m).map(|i| f(i as f64 * h)).sum();
    (inner + 0.5 * (f(0.0) + f(std::f64::consts::PI))) * h / std::f64::consts::PI
}

/// The velocity of grain j (from 1) of a linear chain (spring k, mass m)
/// behind a fixed wall when grain 1 is struck at v0, in units of v0, at
/// x = ω t with ω = 2 √(k/m): by the image method (grain −1 struck at −v0
/// keeps the wall's grain 0 at rest) v_j = J_{2j−2}(x) − J_{2j+2}(x).
fn linear_velocity(j: i32, x: f64) -> f64 {
    bessel_j(2 * j - 2, x) - bessel_j(2 * j + 2, x)
}

/// The first maximum of `f` above `floor` on x ∈ (from, 400): a scan in
/// steps of 0.01, then bisection on the centred difference.
fn first_max(f: &dyn Fn(f64) -> f64, floor: f64, from: f64) -> f64 {
    let slope = |x: f64| f(x + 1e-6) - f(x - 1e-6);
    let mut x = from;
    while x < 400.0 {
        if slope(x) > 0.0 && slope(x + 0.01) <= 0.0 && f(x) > floor {
            let (mut lo, mut hi) = (x, x + 0.01);
            for _ in 0..50 {
                let mid = 0.5 * (lo + hi);
                if slope(mid) > 0.0 { lo = mid } else { hi = mid }
            }
            return 0.5 * (lo + hi);
        }
        x += 0.01;
    }
    panic!("no maximum");
}

/// The first x from `from` stepping by `step` (either way) where `f` falls
/// to `level`, refined by bisection.
fn crossing(f: &dyn Fn(f64) -> f64, level: f64, from: f64, step: f64) -> f64 {
    let mut x = from;
    while f(x + step) > level {
        x += step;
    }
    let (mut a, mut b) = (x, x + step);
    for _ in 0..60 {
        let mid = 0.5 * (a + b);
        if f(mid) > level { a = mid } else { b = mid }
    }
    0.5 * (a + b)
}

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
    // (J_ν's first maximum lies beyond ν: the scans start a little before
    // the orders 2A − 2 and 2B − 2, where the functions are still tiny.)
    let xa = first_max(&|x| linear_velocity(a, x), 1e-3, f64::from(2 * a - 8));
    let xb = first_max(&|x| linear_velocity(b, x), 1e-3, f64::from(2 * b - 8));
    let peak = linear_velocity(b, xb);
    let half = |x: f64| linear_velocity(b, x);
    let (x0, x1) = (
        crossing(&half, 0.5 * peak, xb, -0.01),
        crossing(&half, 0.5 * peak, xb, 0.01),
    );
    // Centres at rest: 2R less the static overlap F0/k.
    let spacing = 2.0 * r - 0.5 / k;
    let speed = f64::from(b - a) * spacing * omega / (xb - xa);
    let width = (x1 - x0) / omega * speed / spacing;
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
