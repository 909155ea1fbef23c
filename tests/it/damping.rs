//! Viscous dissipation (`[dissipation]`): dashpots (viscous, Kuwabara–Kono)
//! with the never-tensile clip, on-site drag, and the two integrators.

use hertzchain_contact::Model;
use hertzchain_core::{ChainSpec, ContactSpec, DashpotModel, Dissipation, Initial};
use hertzchain_integrate::{Flow, Method, Observer, Rk45Settings, StepView, run_method};
use hertzchain_study::{RunConfig, run};
use hertzchain_tests::{binary_pair, rel, simulate_collision_with};

fn damped(mut spec: ChainSpec, model: DashpotModel, gamma: f64, drag: f64) -> ChainSpec {
    spec.dissipation = Some(Dissipation {
        model: Some(model),
        gamma,
        drag,
    });
    spec
}

fn rk45(rtol: f64) -> impl Fn(f64) -> Method {
    move |_| Method::Rk45(Rk45Settings::with_rtol(rtol))
}

#[test]
fn a_damped_linear_contact_restitutes_as_the_clipped_oscillator() {
    // Linear spring k and dashpot γ on reduced mass μ: x'' + 2βx' + ω0²x = 0
    // with β = γ/2μ, ω0² = k/μ, ω² = ω0² − β². The force k x + γ x' falls
    // to 0 (the clip) at ωt* = π − arctan(2βω / (ω0² − 2β²)), before the
    // overlap closes, and e = exp(−β t*) exactly (Schwager & Pöschel, PRE
    // 75, 051304 (2007)). Without the clip the contact would pull.
    let k = 50.0;
    for gamma in [2.0, 10.0, 30.0] {
        let mut spec = binary_pair(5.0, 0.01, 0.0);
        spec.contact = ContactSpec {
            exponent: 1.0,
            stiffness_kn_per_mm_n: Some(k),
        };
        let spec = damped(spec, DashpotModel::Viscous, gamma, 0.0);
        let m = Model::new(spec.build().unwrap()).unwrap();
        let mu = m.table().mu_mg()[1];
        let (beta, w0sq) = (gamma / (2.0 * mu), k / mu);
        let w = (w0sq - beta * beta).sqrt();
        let t_star = (std::f64::consts::PI - (2.0 * beta * w / (w0sq - 2.0 * beta * beta)).atan()) / w;
        let e = (-beta * t_star).exp();
        let (r, _, _) = simulate_collision_with(&spec, rk45(1e-12));
        assert!(
            (r.restitution - e).abs() < 1e-7,
            "γ = {gamma}: RK45 e = {} vs {e}",
            r.restitution
        );
        // Verlet stays second order through the dashpot's jump at closing
        // and the clip (both averaged over the kick interval): for γ = 30,
        // 2.6e-8, 6.5e-9, 1.6e-9, 3.9e-10 at t_c/2500 … t_c/20000 (without
        // those averages it was first order, 7.4e-5 … 9.2e-6).
        let (v, _, _) = simulate_collision_with(&spec, |tc| Method::Verlet {
            dt_us: Some(tc / 5000.0),
        });
        assert!(
            (v.restitution - e).abs() < 2e-7, // ~ (π / 5000)², the step's own scale
            "γ = {gamma}: Verlet e = {} vs {e}",
            v.restitution
        );
        assert!(e < 0.99, "γ = {gamma}: the dashpot must matter (e = {e})");
    }
}

#[test]
fn hertz_dashpots_follow_their_speed_laws() {
    // Small losses on a Hertz contact: a viscous dashpot loses more the
    // slower the impact (1 − e ∝ γ t_c / μ ∝ v^{−1/5}); Kuwabara–Kono
    // (γ δ^{1/2} dδ/dt) the faster (1 − e ∝ v^{1/5}; Brilliantov et al.,
    // PRE 53, 5382 (1996)). Log slopes over a factor 16 in speed.
    for (model, gamma, slope) in [
        (DashpotModel::Viscous, 0.05, -0.2),
        (DashpotModel::KuwabaraKono, 0.5, 0.2),
    ] {
        let loss = |v: f64| {
            let spec = damped(binary_pair(5.0, v, 0.0), model, gamma, 0.0);
            let (r, _, _) = simulate_collision_with(&spec, rk45(1e-12));
            1.0 - r.restitution
        };
        let (lo, hi) = (loss(0.002), loss(0.032));
        assert!(
            lo > 1e-5 && lo < 0.05 && hi > 1e-5 && hi < 0.05,
            "{model:?}: 1 − e = {lo:e}, {hi:e}"
        );
        let measured = (hi / lo).ln() / 16f64.ln();
        assert!(
            (measured - slope).abs() < 0.02,
            "{model:?}: slope {measured} vs {slope}"
        );
    }
}

/// The velocity of grain 0 at every state.
struct Speed(Vec<(f64, f64)>);
impl Observer for Speed {
    fn observe(&mut self, s: &StepView<'_>) -> Flow {
        self.0.push((s.t_us, s.velocity_mm_per_us(0)));
        Flow::Continue
    }
}

#[test]
fn drag_decays_a_free_grain_exponentially() {
    // One grain moving away from its wall under drag η: v = v0 exp(−η t/m).
    let mut spec = hertzchain_tests::grain_on_wall(2.0, -0.01, 0.0);
    spec.dissipation = Some(Dissipation {
        model: None,
        gamma: 0.0,
        drag: 0.5,
    });
    let model = Model::new(spec.build().unwrap()).unwrap();
    let m = model.chain().mass_mg()[0];
    for (method, tol) in [
        (Method::Rk45(Rk45Settings::with_rtol(1e-12)), 1e-9),
        (Method::Verlet { dt_us: Some(0.01) }, 1e-6),
    ] {
        let mut s = Speed(vec![]);
        run_method(&model, method, 2.0 * m / 0.5, &mut s).unwrap();
        let worst =
            s.0.iter()
                .map(|&(t, v)| (v / (-0.01 * (-0.5 * t / m).exp()) - 1.0).abs())
                .fold(0.0, f64::max);
        assert!(worst < tol, "{method:?}: {worst:e}");
    }
}

#[test]
fn rk45_and_verlet_agree_on_a_damped_chain() {
    // N = 20, q = 0.1 with dashpots (each model) and drag, ω = 0 and 0.05.
    for (model, gamma) in [(DashpotModel::Viscous, 0.2), (DashpotModel::KuwabaraKono, 2.0)] {
        for omega in [0.0, 0.05] {
            let spec = damped(ChainSpec::doney_sen_tapered(20, 0.1, omega), model, gamma, 0.01);
            let with = |method| {
                run(
                    &spec,
                    &RunConfig {
                        method,
                        ..RunConfig::default()
                    },
                )
                .unwrap()
            };
            let r = with(Method::Rk45(Rk45Settings::with_rtol(1e-12)));
            let v = with(Method::Verlet { dt_us: Some(5e-4) });
            for (name, a, b) in [("T_N", r.t_n.value, v.t_n.value), ("F_N", r.f_n.value, v.f_n.value)] {
                assert!(
                    rel(a.unwrap(), b.unwrap()) < 1e-6,
                    "{model:?} ω = {omega}: {name} {a:?} vs {b:?}"
                );
            }
            let plain = run(&ChainSpec::doney_sen_tapered(20, 0.1, omega), &RunConfig::default()).unwrap();
            assert!(
                r.t_n.value.unwrap() < plain.t_n.value.unwrap() * 0.99,
                "{model:?}: the damping must cost energy"
            );
        }
    }
}

#[test]
fn bad_dissipation_is_refused() {
    for d in [
        Dissipation {
            model: None,
            gamma: 1.0,
            drag: 0.0,
        },
        Dissipation {
            model: Some(DashpotModel::Viscous),
            gamma: -1.0,
            drag: 0.0,
        },
        Dissipation {
            model: None,
            gamma: 0.0,
            drag: f64::NAN,
        },
    ] {
        let mut spec = ChainSpec::doney_sen_tapered(5, 0.1, 0.0);
        spec.dissipation = Some(d);
        let e = spec.build().map(|_| ()).expect_err(&format!("{d:?} accepted"));
        assert!(e.to_string().contains("dissipation"), "{e}");
    }
    let _ = Initial::Struck {
        velocity_mm_per_us: 0.0,
    };
}

#[test]
fn a_viscous_jump_at_a_located_close_does_not_stall_rk45() {
    // Found by `cargo xtask diff` (seed 7, case 3591): grains 1–2 close at
    // 27.248 µs at 3.4e-3 mm/µs, the viscous dashpot jumps to 0.21 kN. The
    // close was located a hair before δ = 0, so the jump fell inside the
    // next step, which rtol 1e-11 (the error estimate's rerun) could not
    // pass: "step size fell to 1.9e-15 µs".
    let mut spec = ChainSpec::doney_sen_tapered(8, 0.2937486469278129, 0.13722069778429768);
    spec.shape = hertzchain_core::Shape::Tapered {
        grains: 8,
        taper: 0.2937486469278129,
        radius_mm: 5.316424937716602,
    };
    spec.initial = Initial::Struck {
        velocity_mm_per_us: 0.0077041636508870595,
    };
    let spec = damped(spec, DashpotModel::Viscous, 61.31053536381143, 0.0);
    let cfg = RunConfig {
        method: Method::Rk45(Rk45Settings::default()),
        ..RunConfig::default()
    };
    let est = hertzchain_study::run_with_error_estimate(&spec, &cfg).unwrap();
    let tight = run(
        &spec,
        &RunConfig {
            method: Method::Rk45(Rk45Settings::with_rtol(1e-12)),
            ..RunConfig::default()
        },
    )
    .unwrap();
    let actual = (est.t_n.value.unwrap() - tight.t_n.value.unwrap()).abs();
    assert!(actual <= 3.0 * est.t_n.err.unwrap(), "±{:?} vs {actual:e}", est.t_n.err);
}

#[test]
fn verlet_stays_second_order_where_a_viscous_dashpot_closes_early_in_a_step() {
    // Two free grains close a gap under a viscous dashpot. The dashpot
    // jumps on at the close; where that falls in the first half of a step
    // the share of the kick before t_{n+1/2} must still be given (it was
    // clipped away: the grains' speeds were then 7e-5 off at dt = 2e-3,
    // halving with dt), and a contact that touches and closes at t = 0 must
    // not be given it twice (`cargo xtask diff` seed 303 case 1245).
    let two = |gap: f64, v2: f64| ChainSpec {
        shape: hertzchain_core::Shape::Explicit {
            radii_mm: vec![2.0, 1.5],
        },
        left: hertzchain_core::End::Free,
        right: hertzchain_core::End::Free,
        initial: Initial::Velocities {
            velocities_mm_per_us: vec![0.01, v2],
        },
        gaps_mm: Some(vec![gap]),
        ..damped(
            ChainSpec::doney_sen_tapered(2, 0.0, 0.0),
            DashpotModel::Viscous,
            5.0,
            0.0,
        )
    };
    // The speed of grain 2 after the pair has parted, by method.
    let speed = |spec: &ChainSpec, method: Method| {
        struct Last(f64);
        impl Observer for Last {
            fn observe(&mut self, s: &StepView<'_>) -> Flow {
                self.0 = s.velocity_mm_per_us(1);
                Flow::Continue
            }
        }
        let mut last = Last(f64::NAN);
        run_method(&Model::new(spec.build().unwrap()).unwrap(), method, 50.0, &mut last).unwrap();
        last.0
    };
    for spec in [two(0.0123, 0.0), two(0.0, 0.002)] {
        let reference = speed(&spec, Method::Rk45(Rk45Settings::with_rtol(1e-12)));
        let err: Vec<f64> = [2e-3, 1e-3, 5e-4]
            .iter()
            .map(|&dt| rel(speed(&spec, Method::Verlet { dt_us: Some(dt) }), reference))
            .collect();
        assert!(err[0] < 3e-7, "{err:?}");
        for w in err.windows(2) {
            assert!(w[0] > 3.0 * w[1], "not second order in dt: {err:?}");
        }
    }
}
