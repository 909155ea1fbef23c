//! Off the paper's path: scenes one input away from Doney & Sen's set-up,
//! where the default integrator was once silently wrong. Each test failed
//! before the fix it names.

use hertzchain_contact::Model;
use hertzchain_core::{ChainSpec, Initial};
use hertzchain_integrate::{Error as IntegrateError, Method, Rk45Settings, run_method};
use hertzchain_study::{EnergyProbe, Error, PeakFlag, RunConfig, RunOutcome, Until, run, run_with_error_estimate};
use hertzchain_tests::rel;

fn with(spec: &ChainSpec, method: Method) -> RunOutcome {
    run(
        spec,
        &RunConfig {
            method,
            ..RunConfig::default()
        },
    )
    .unwrap()
}

fn rk45(rtol: f64) -> Method {
    Method::Rk45(Rk45Settings::with_rtol(rtol))
}

fn verlet() -> Method {
    Method::Verlet { dt_us: None }
}

/// The default RK45 run with its error estimate, as `hertzchain run` makes it.
fn estimated(spec: &ChainSpec) -> RunOutcome {
    let cfg = RunConfig {
        method: Method::Rk45(Rk45Settings::default()),
        ..RunConfig::default()
    };
    run_with_error_estimate(spec, &cfg).unwrap()
}

#[test]
fn impulse_towards_the_wall_is_right_at_every_tolerance() {
    // Grain 1 moves into the left wall first. Contacts that start open with
    // dδ/dt < 0 were put on the unloading branch, and a close that ended
    // inside the event tolerance left them loading at (1 − ω)F: T_N was
    // 0.0504 at rtol 1e-9 and 1e-11 (0.0382 at 1e-10, 1e-12), with hundreds
    // of sliding entries and energy rising to 1.27 E0.
    let mut spec = ChainSpec::doney_sen_tapered(20, 0.1, 0.05);
    spec.initial = Initial::Struck {
        velocity_mm_per_us: -0.01,
    };
    let v = with(&spec, verlet());
    for r in [1e-9, 1e-10, 1e-11, 1e-12] {
        let o = with(&spec, rk45(r));
        assert!(
            rel(o.t_n.value.unwrap(), v.t_n.value.unwrap()) < 1e-6,
            "rtol {r}: T_N {:?} vs {:?}",
            o.t_n.value,
            v.t_n.value
        );
        assert!(
            rel(o.f_n.value.unwrap(), v.f_n.value.unwrap()) < 1e-6,
            "rtol {r}: F_N {:?} vs {:?}",
            o.f_n.value,
            v.f_n.value
        );
        assert_eq!(o.slide_events, Some(0), "rtol {r}");
    }
}

#[test]
fn grains_moving_towards_each_other() {
    // Grains 3 and 4 collide head on in a chain of 6; contact 2–3 starts
    // opening. T_N was 0.184–0.245 at rtol 1e-8…1e-10 against 0.18005.
    let mut spec = ChainSpec::doney_sen_monodisperse(6, 0.05);
    spec.initial = Initial::Velocities {
        velocities_mm_per_us: vec![0.0, 0.0, 0.01, -0.01, 0.0, 0.0],
    };
    let reference = with(&spec, rk45(1e-12));
    let v = with(&spec, verlet());
    assert!(rel(v.t_n.value.unwrap(), reference.t_n.value.unwrap()) < 1e-5);
    for r in [1e-8, 1e-9, 1e-10] {
        let o = with(&spec, rk45(r));
        assert!(
            rel(o.t_n.value.unwrap(), reference.t_n.value.unwrap()) < 1e-5,
            "rtol {r}: T_N {:?} vs {:?}",
            o.t_n.value,
            reference.t_n.value
        );
    }
}

#[test]
fn a_tiny_last_grain_gets_one_answer_from_both_integrators() {
    // N = 20, q = 0.3: the last grain (1.5e-9 of the first's mass) rattles
    // at T_N ≈ 8e-11, below the old floor of 1e-9 T_in, so the first-peak
    // rule took unrelated later maxima: RK45 1.075e-6 at 198.8 µs, Verlet
    // 1.19e-9 at 73.65 µs.
    let spec = ChainSpec::doney_sen_tapered(20, 0.3, 0.05);
    let r = with(&spec, Method::Rk45(Rk45Settings::default()));
    let v = with(&spec, verlet());
    assert!(
        rel(r.t_n.value.unwrap(), v.t_n.value.unwrap()) < 1e-5,
        "{:?} vs {:?}",
        r.t_n.value,
        v.t_n.value
    );
    assert!((r.t_n.time_us.unwrap() - v.t_n.time_us.unwrap()).abs() < 1e-3);
    assert!(r.t_n.time_us.unwrap() < 15.0, "the first rattle, not a later one");
    assert_eq!(r.t_n.flag, None);
}

#[test]
fn runs_that_cannot_finish_are_refused_with_the_estimate() {
    // q = 0.9: the last radius is 5e-19 mm and its contact time ~1e-24 µs;
    // RK45 used to run without end even with t_end = 0.001 µs.
    let spec = ChainSpec::doney_sen_tapered(20, 0.9, 0.05);
    let e = run(
        &spec,
        &RunConfig {
            method: Method::Rk45(Rk45Settings::default()),
            t_end_us: 0.001,
            ..RunConfig::default()
        },
    )
    .unwrap_err();
    assert!(
        matches!(e, Error::Integrate(IntegrateError::CannotFinish { .. })),
        "{e}"
    );
    assert!(e.to_string().contains("shortest binary contact time"), "{e}");
}

#[test]
fn a_probe_that_only_records_never_stops_a_run() {
    // EnergyProbe returned Flow::Stop after every state, so a run with it
    // alone ended after 0 steps.
    let chain = ChainSpec::doney_sen_tapered(5, 0.1, 0.0).build().unwrap();
    let model = Model::new(chain.clone()).unwrap();
    let mut probe = EnergyProbe::new(&chain);
    let stats = run_method(&model, Method::Verlet { dt_us: None }, 20.0, &mut probe).unwrap();
    assert!(stats.run.steps > 1000, "{stats:?}");
    assert!(stats.run.stopped_at_us <= 20.0 && stats.run.stopped_at_us > 19.99);
}

#[test]
fn error_estimates_of_first_order_and_floor_runs() {
    // The plain-switch Verlet is first order at ω > 0: its estimate is
    // 2|X(dt) − X(dt/2)| (it was 1×, 3.3e-6 against a true 5.8e-6).
    let spec = ChainSpec::doney_sen_tapered(20, 0.1, 0.05);
    let truth = with(&spec, rk45(1e-12));
    let cfg = |method| RunConfig {
        method,
        ..RunConfig::default()
    };
    let o = run_with_error_estimate(&spec, &cfg(Method::VerletPlain { dt_us: None })).unwrap();
    let true_err = (o.t_n.value.unwrap() - truth.t_n.value.unwrap()).abs();
    let est = o.t_n.err.unwrap();
    assert!(
        est >= 0.7 * true_err && est <= 3.0 * true_err,
        "estimate {est:e}, true {true_err:e}"
    );
    // At rtol = 1e-14 no tighter rerun exists: the bound comes from a
    // looser one and says so.
    let o = run_with_error_estimate(&spec, &cfg(rk45(1e-14))).unwrap();
    assert_eq!(o.error_basis, Some(hertzchain_study::ErrorBasis::LooserBound));
    assert!(o.t_n.err.unwrap() > 0.0);
}

#[test]
fn fixed_steps_end_at_or_before_t_end() {
    // Verlet stopped at 1000.0001 µs when asked for 1000.
    let spec = ChainSpec::doney_sen_tapered(10, 0.1, 0.05);
    let o = run(
        &spec,
        &RunConfig {
            until: Until::TEnd,
            t_end_us: 100.0,
            ..RunConfig::default()
        },
    )
    .unwrap();
    assert!(
        o.stopped_at_us <= 100.0 && o.stopped_at_us > 100.0 - o.dt_us,
        "{}",
        o.stopped_at_us
    );
    assert_eq!(hertzchain_integrate::fixed_steps(1000.0, 1e-3).unwrap(), 1_000_000);
    assert_eq!(hertzchain_integrate::fixed_steps(1.0, 0.3).unwrap(), 3);
}

#[test]
fn two_grains_flag_their_force_ratio() {
    // With N = 2 the struck and the last contact are the same: F_N = 1 by
    // construction, and the outcome says so.
    let spec = ChainSpec::doney_sen_tapered(2, 0.1, 0.05);
    let o = with(&spec, Method::Rk45(Rk45Settings::default()));
    assert_eq!(o.f_n.value, Some(1.0));
    assert_eq!(o.f_n.flag, Some(PeakFlag::SameContact));
}

#[test]
fn a_free_end_plateau_at_t_end_is_flagged_unconfirmed() {
    // The last grain leaves a free end at constant speed: its kinetic
    // energy never falls from its maximum, so the value is reported with a
    // flag instead of as a confirmed first peak.
    let mut spec = ChainSpec::doney_sen_tapered(5, 0.05, 0.0);
    spec.right = hertzchain_core::End::Free;
    let o = with(&spec, Method::Rk45(Rk45Settings::default()));
    assert!(o.t_n.value.is_some());
    assert_eq!(o.t_n.flag, Some(PeakFlag::Unconfirmed));
}

#[test]
fn a_plateau_maximum_survives_rounding_at_the_separation() {
    // Found by `cargo xtask diff` (seed 1, case 643): the last grain
    // rebounds from the right wall and leaves it at constant speed; the
    // overlap left at rounding level after the located opening pushed its
    // speed up by ~1e-12 later, which discarded the maximum, and RK45 at
    // rtol 1e-9 reported the next one (T_N 0.478 at 35.0 µs instead of
    // 0.0750 at 12.9 µs).
    let mut spec = ChainSpec::doney_sen_monodisperse(5, 0.0);
    spec.shape = hertzchain_core::Shape::Monodisperse {
        grains: 5,
        radius_mm: 5.165975294886858,
    };
    spec.left = hertzchain_core::End::Wall {
        material: hertzchain_core::Material::new(7.8, 0.006825).unwrap(),
    };
    spec.initial = Initial::Velocities {
        velocities_mm_per_us: vec![
            -0.017833155350992832,
            0.0,
            0.0,
            -0.015885409778799688,
            0.006802538978969069,
        ],
    };
    let reference = with(&spec, rk45(1e-12));
    let o = with(&spec, Method::Rk45(Rk45Settings::default()));
    assert!(
        rel(o.t_n.value.unwrap(), reference.t_n.value.unwrap()) < 1e-6,
        "{:?} vs {:?}",
        o.t_n.value,
        reference.t_n.value
    );
    assert!(o.t_n.time_us.unwrap() < 20.0);
}

#[test]
fn a_one_step_dip_of_the_force_is_its_first_peak() {
    // Found by `cargo xtask diff` (seed 1, case 1264): contact 4 of an
    // explicit chain with gaps is held for 13 ns at 8.138 µs (the force
    // dips 1.9 %, then recovers); Verlet resolves the dip as one step of
    // partial unloading, which its force-peak finder ignored (it counted
    // only consecutive reduced samples): F_N 0.148 at 12.5 µs against
    // RK45's 0.0236 at 8.138 µs.
    let spec = ChainSpec {
        shape: hertzchain_core::Shape::Explicit {
            radii_mm: vec![
                0.9978443702553121,
                2.8546021160450183,
                2.653807096909996,
                0.6520118187304647,
                2.7999565412155194,
            ],
        },
        omega: 0.1530800767395127,
        initial: Initial::Struck {
            velocity_mm_per_us: 0.011764296431785361,
        },
        gaps_mm: Some(vec![
            0.0019415445925874584,
            0.0011059539903137188,
            0.0,
            0.0,
            0.0007201172546344556,
            0.0,
        ]),
        ..ChainSpec::doney_sen_tapered(5, 0.0, 0.0)
    };
    let r = with(&spec, rk45(1e-12));
    let v = with(&spec, verlet());
    assert!(
        rel(r.f_n.value.unwrap(), v.f_n.value.unwrap()) < 1e-4,
        "{:?} vs {:?}",
        r.f_n.value,
        v.f_n.value
    );
    assert!((r.f_n.time_us.unwrap() - 8.1379).abs() < 1e-3);
}

#[test]
fn verlet_enters_the_sliding_mode_before_its_blend_unloads_a_tiny_grain() {
    // N = 20, q = 0.3, ω = 0.05: grains 18–20 weigh ~1e-6 of grain 1. At
    // 16.902 µs contact 18's rate falls linearly through zero; the blended
    // force unloaded it in part for a step before the rate changed sign
    // (the held-contact solve examined only contacts whose rate had
    // changed sign), and the 4 % force dip kicked the last grains into a
    // cascade of unloads: Verlet F_N 0.0408 at 16.90 µs against RK45's
    // 0.0624 at 20.98 µs. A contact whose extrapolated rate crosses zero
    // inside the coming step is now examined by the solve too.
    let spec = ChainSpec::doney_sen_tapered(20, 0.3, 0.05);
    let r = with(&spec, rk45(1e-10));
    let v = with(&spec, verlet());
    assert!(
        rel(r.f_n.value.unwrap(), v.f_n.value.unwrap()) < 1e-5,
        "{:?} vs {:?}",
        r.f_n.value,
        v.f_n.value
    );
    // The peak sits where the contact starts to slide, on a flat top: its
    // time is the harness tolerance (2e-3 relative) apart at most.
    assert!((r.f_n.time_us.unwrap() - v.f_n.time_us.unwrap()).abs() < 0.04);
    assert!((r.f_n.time_us.unwrap() - 20.977).abs() < 0.01, "{:?}", r.f_n.time_us);
}

#[test]
fn rk45_error_estimate_covers_a_sliding_entry_that_flips_below_the_rerun() {
    // Found by `cargo xtask diff` (seed 11, case 618): a grazing touch of
    // dδ/dt = 0 enters the sliding mode at rtol 1e-9…1e-11 (22 entries)
    // and not below 5e-12 (21): T_N 1.0e-7 off at the default rtol, while
    // the 100× tighter rerun agreed to 7e-9 (estimate ±4.7e-11, actual
    // 6.1e-10).
    let spec = ChainSpec {
        shape: hertzchain_core::Shape::Monodisperse {
            grains: 33,
            radius_mm: 2.869391148480763,
        },
        omega: 0.13402400111674992,
        initial: Initial::Struck {
            velocity_mm_per_us: -0.002671603722907312,
        },
        contact: hertzchain_core::ContactSpec {
            exponent: 1.0,
            stiffness_kn_per_mm_n: None,
        },
        ..ChainSpec::doney_sen_tapered(33, 0.0, 0.0)
    };
    let est = estimated(&spec);
    let tight = with(&spec, rk45(1e-13));
    let actual = (est.t_n.value.unwrap() - tight.t_n.value.unwrap()).abs();
    assert!(est.slide_events.unwrap() > 0);
    assert!(actual <= 3.0 * est.t_n.err.unwrap(), "±{:?} vs {actual:e}", est.t_n.err);
    // The run really is that far off (else the test shows nothing).
    assert!(actual > 1e-8 * tight.t_n.value.unwrap(), "{actual:e}");
}

#[test]
fn a_step_budget_runs_a_chain_too_stiff_to_reach_t_end() {
    // Forty grains at q = 0.3: the default Verlet step would need 6.8e12
    // steps to reach 1000 µs, beyond the bound. Without a budget the run
    // is refused; a budget the user set was refused too ("too many
    // steps"), where it should run to the budget.
    let spec = ChainSpec::doney_sen_tapered(40, 0.3, 0.0);
    let cfg = |method, max_steps| RunConfig {
        method,
        max_steps,
        until: Until::TEnd,
        ..RunConfig::default()
    };
    match run(&spec, &cfg(verlet(), None)) {
        Err(Error::Integrate(IntegrateError::TooManySteps { steps })) => assert!(steps > 1e12, "{steps}"),
        other => panic!("an unbounded run past the step bound must be refused: {other:?}"),
    }
    assert!(hertzchain_study::estimate_cost(&spec, &cfg(verlet(), None)).is_err());
    for method in [verlet(), rk45(1e-9)] {
        let out = run(&spec, &cfg(method, Some(2000))).unwrap();
        assert_eq!(out.stop_reason, hertzchain_study::Stop::MaxSteps, "{method}");
        assert_eq!(out.steps, 2000, "{method}");
        assert!(out.stopped_at_us > 0.0 && out.stopped_at_us < 1000.0);
        let e = hertzchain_study::estimate_cost(&spec, &cfg(method, Some(2000))).unwrap();
        assert_eq!(e.steps, 2000.0, "{method}");
    }
}

#[test]
fn a_grain_flying_free_after_its_last_contact_keeps_its_plateau_maximum_at_any_tolerance() {
    // `cargo xtask diff --seed 101 --case 1886`: the last grain leaves its
    // contacts under a dashpot and flies at constant speed; the contact
    // left at rounding level pushed its kinetic energy up by ~1e-9 after
    // the maximum, which dropped the maximum at rtol 1e-11 and 1e-12
    // (T_N 0.00178 at 26.09 µs, a later, smaller one) but not at the
    // default (0.0711 at 14.32 µs).
    let text = "omega = 0.261928652053418\n[chain]\nkind = \"monodisperse\"\ngrains = 8\n\
                radius_mm = 3.6657493072344036\n[right]\nkind = \"wall\"\nmaterial = \"st\"\n\
                [materials.st]\ndensity_mg_per_mm3 = 7.8\nd_coef_mm2_per_kn = 0.006825\n\
                [dissipation]\nmodel = \"viscous\"\ngamma = 90.21941222402191\n\
                [impulse]\nvelocities_mm_per_us = [0.0, 0.002385363179722726, 0.0, 0.0, \
                0.00901011511516851, -0.0010621826859261475, -0.004416688776108634, -0.003104121356114855]\n\
                [run]\nt_end_us = 100.0\n";
    let spec = hertzchain_study::scene::Scene::parse(text).unwrap().chain;
    let default = with(&spec, Method::Rk45(Rk45Settings::default()));
    for method in [rk45(1e-11), rk45(1e-12), verlet()] {
        let o = with(&spec, method);
        let (a, b) = (o.t_n.value.unwrap(), default.t_n.value.unwrap());
        assert!(rel(a, b) < 1e-5, "{method:?}: T_N {a} vs {b}");
        assert!((o.t_n.time_us.unwrap() - 14.32).abs() < 0.02, "{:?}", o.t_n.time_us);
    }
}

#[test]
fn a_default_whose_error_estimate_exceeds_its_promise_is_tightened_and_says_so() {
    // `cargo xtask diff --seed 1` (its first 1500 cases): a force-driven
    // inverse chain with free ends and a viscous dashpot, whose plain
    // default T_N is 2.7e-5 off rtol 1e-12 — beyond the 2e-5 it promises —
    // and whose estimate says so.
    let text = "[chain]\nkind = \"inverse\"\ngrains = 10\ntaper = 0.019161962343074206\n\
                radius_mm = 5.462197642218191\n[left]\nkind = \"free\"\n[right]\nkind = \"free\"\n\
                [dissipation]\nmodel = \"viscous\"\ngamma = 56.803499200447895\n\
                [[force]]\ngrain = 1\nkind = \"half-sine\"\namplitude_kn = 5.143826178687946\n\
                duration_us = 24.135270263861507\n\
                [impulse]\nvelocities_mm_per_us = [-0.013159472908783667, -0.02181234737415819, 0.0, \
                0.00011978187901581783, 0.00042859182465246337, 0.0, 0.015082603749048056, 0.02289542936321415, \
                0.0, 0.0]\n";
    let spec = hertzchain_study::scene::Scene::parse(text).unwrap().chain;
    let cfg = RunConfig {
        method: Method::Rk45(Rk45Settings::default()),
        until: Until::FirstPeaks,
        ..RunConfig::default()
    };
    let plain = run(&spec, &cfg).unwrap();
    let reference = run(
        &spec,
        &RunConfig {
            method: rk45(1e-12),
            ..cfg.clone()
        },
    )
    .unwrap();
    let t_ref = reference.t_n.value.unwrap();
    let promise = hertzchain_study::rk45_promise(1e-9);
    // (Still what the plain default finds: the case stays a case.)
    assert!(
        rel(plain.t_n.value.unwrap(), t_ref) > promise,
        "{:?} vs {t_ref}",
        plain.t_n
    );
    assert_eq!(plain.rtol_used, None);
    let estimated = run_with_error_estimate(&spec, &cfg).unwrap();
    let used = estimated.rtol_used.expect("tightened");
    assert!(used < 1e-9, "{used}");
    let t = estimated.t_n;
    assert!(rel(t.value.unwrap(), t_ref) < promise, "{t:?} vs {t_ref}");
    // The estimate now meets the promise and brackets the distance.
    assert!(t.err.unwrap() <= promise * t_ref, "{t:?}");
    assert!(
        (t.value.unwrap() - t_ref).abs() <= 3.0 * t.err.unwrap() + 1e-8 * t_ref,
        "{t:?}"
    );
    assert_ne!(t.flag, Some(PeakFlag::Unconverged));
    // A run whose estimate meets its promise keeps its own tolerance.
    let paper = ChainSpec::doney_sen_tapered(20, 0.1, 0.05);
    assert_eq!(run_with_error_estimate(&paper, &cfg).unwrap().rtol_used, None);
}

#[test]
fn a_grain_leaving_its_last_contact_under_a_clipped_dashpot_keeps_its_first_peak() {
    // `cargo xtask diff --seed 1 --case 954` (and 2507): where a contact's
    // force is clipped to 0 inside an adaptive step, the grain flies free
    // (its acceleration exactly 0) while the dense output still climbs onto
    // the plateau by ~1e-7; the peak finder dropped its candidate and found
    // no later rise. RK45 at its default then gave T_N 0.0058 at 25.3 µs
    // (a later peak) where rtol 1e-11, 1e-12 and Verlet find 0.1218 at
    // 3.46 µs, and on case 2507 no T_N at all.
    let text = "omega = 0.22276870242593336\n[chain]\nkind = \"inverse\"\ngrains = 6\n\
                taper = 0.011839982911494185\nradius_mm = 1.3785643275786206\n\
                [left]\nkind = \"wall\"\nmaterial = \"st\"\n\
                [materials.st]\ndensity_mg_per_mm3 = 7.8\nd_coef_mm2_per_kn = 0.006825\n\
                [dissipation]\nmodel = \"kuwabara-kono\"\ngamma = 120.87773227446169\n\
                [impulse]\nvelocities_mm_per_us = [0.0, 0.006497205747030176, -0.005734528734617286, 0.0, \
                -0.01075246303456378, 0.00909250986883605]\n";
    let spec = hertzchain_study::scene::Scene::parse(text).unwrap().chain;
    let t_ref = with(&spec, rk45(1e-12)).t_n.value.unwrap();
    let plain = with(&spec, Method::Rk45(Rk45Settings::default())).t_n;
    assert!(rel(plain.value.unwrap(), t_ref) < 2e-5, "{plain:?} vs {t_ref}");
    assert!((plain.time_us.unwrap() - 3.46).abs() < 0.05, "{plain:?}");
    let three = "omega = 0.17735820583734027\n[chain]\nkind = \"inverse\"\ngrains = 3\n\
                 taper = 0.12144728280907502\nradius_mm = 4.469856612992696\n\
                 [disorder]\nradius_rel = 0.14541685917215177\ndistribution = \"lognormal\"\n\
                 seed = 4829837943772974865\n[left]\nkind = \"free\"\n\
                 [dissipation]\nmodel = \"viscous\"\ngamma = 93.2081226589841\n\
                 [impulse]\nvelocities_mm_per_us = [0.0, 0.0, 0.00597910122869964]\n";
    let spec = hertzchain_study::scene::Scene::parse(three).unwrap().chain;
    let t_ref = with(&spec, rk45(1e-12)).t_n.value.unwrap();
    let plain = with(&spec, Method::Rk45(Rk45Settings::default())).t_n;
    assert!(
        rel(plain.value.expect("a first peak"), t_ref) < 2e-5,
        "{plain:?} vs {t_ref}"
    );
}

#[test]
fn an_rk45_run_beyond_a_day_of_steps_is_refused_unless_a_budget_ends_it() {
    // `--taper 0.5` (N = 20): the last contact's contact time is 4e-7 µs,
    // and RK45 was announced at ≈ 1.2e11 steps (11 days) and started.
    let spec = ChainSpec::doney_sen_tapered(20, 0.5, 0.05);
    let cfg = RunConfig::default();
    match run(&spec, &cfg) {
        Err(Error::Integrate(IntegrateError::Rk45TooManySteps { steps, contact, .. })) => {
            assert!(steps > hertzchain_integrate::MAX_RK45_STEPS, "{steps}");
            assert_eq!(contact, 19);
        }
        other => panic!("{other:?}"),
    }
    // The cost estimate refuses alike (no "long run" note before the refusal).
    assert!(hertzchain_study::estimate_cost(&spec, &cfg).is_err());
    let capped = RunConfig {
        max_steps: Some(1000),
        ..cfg.clone()
    };
    let out = run(&spec, &capped).unwrap();
    assert_eq!(out.stop_reason, hertzchain_study::Stop::MaxSteps);
    assert_eq!(out.steps, 1000);
    // The paper's chains are far inside the bound.
    assert!(run(&ChainSpec::doney_sen_tapered(20, 0.1, 0.05), &cfg).is_ok());
}

#[test]
fn a_sliding_contact_next_to_a_viscous_close_does_not_stall() {
    // `cargo xtask diff --seed 101 --case 4789`: contact 6 slides while
    // contact 7 closes under a γ = 170 viscous dashpot. The dashpot's jump
    // came at δ > 0, before the close was located (the search locates a
    // close only once δ passes d_tiny), so the held force of contact 6
    // jumped past F without an event that explains it: its switch to
    // loading was found at the jump, settled back to sliding, over and
    // over, until the step size fell to 7e-15 µs (RK45 default and 1e-12
    // both failed; Verlet ran). The jump now falls on the located close.
    let spec = ChainSpec {
        shape: hertzchain_core::Shape::Inverse {
            grains: 11,
            taper: 0.14337007237524152,
            radius_mm: 4.678254920470512,
        },
        right: hertzchain_core::End::Free,
        omega: 0.2954061141323937,
        initial: Initial::Velocities {
            velocities_mm_per_us: vec![
                0.007283987793129144,
                0.0,
                0.0,
                0.013008813231701971,
                0.0023782516108514333,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
            ],
        },
        gaps_mm: Some(vec![
            0.0,
            0.0,
            0.0,
            0.0006867723162230662,
            0.0,
            0.000897362392367691,
            0.0006168431063308049,
            0.0,
            0.0,
            0.001382068233336593,
            0.0,
        ]),
        dissipation: Some(hertzchain_core::Dissipation {
            model: Some(hertzchain_core::DashpotModel::Viscous),
            gamma: 169.9505554006423,
            drag: 0.0,
        }),
        ..ChainSpec::doney_sen_tapered(11, 0.0, 0.0)
    };
    let verlet = with(&spec, verlet());
    for method in [Method::Rk45(Rk45Settings::default()), rk45(1e-11), rk45(1e-12)] {
        let o = run(
            &spec,
            &RunConfig {
                method,
                ..RunConfig::default()
            },
        )
        .unwrap_or_else(|e| panic!("{method:?}: {e}"));
        let (t, tv) = (o.t_n.value.unwrap(), verlet.t_n.value.unwrap());
        let (f, fv) = (o.f_n.value.unwrap(), verlet.f_n.value.unwrap());
        assert!(rel(t, tv) < 1e-5, "{method:?}: T_N {t} vs Verlet {tv}");
        assert!(rel(f, fv) < 1e-5, "{method:?}: F_N {f} vs Verlet {fv}");
    }
    // The estimate's tighter rerun runs through too.
    let e = estimated(&spec);
    assert!(e.t_n.err.is_some(), "{:?}", e.t_n);
}

#[test]
fn a_contact_that_opens_at_the_start_closes_on_its_located_touch() {
    // `cargo xtask diff --seed 777 --case 6404`: four grains touching at
    // rest spacing, contact 3 opening at t = 0 (grains 3 and 4 part). It
    // had no event, so its side was unknown and its viscous dashpot
    // (γ = 6.17) came on at δ = 0⁺ inside a step when it closed again at
    // 6.7172 µs. Contact 2, held in the sliding mode, met the dashpot's
    // jump (γ dδ/dt = 0.064 kN) before the touch was located; the search
    // found contact 2's switch at the jump, the shortened step ended at
    // δ₃ = 0 exactly, the branch settled back, over and over: at rtol
    // 1e-11 the step fell to 2e-16 µs. A contact that starts touching and
    // opening now starts on the open side, as after an event.
    let spec = ChainSpec {
        shape: hertzchain_core::Shape::Inverse {
            grains: 4,
            taper: 0.06053862403124767,
            radius_mm: 1.4342347147467862,
        },
        left: hertzchain_core::End::Wall {
            material: hertzchain_core::Material {
                density_mg_per_mm3: 7.8,
                d_coef_mm2_per_kn: 0.006825,
            },
        },
        omega: 0.21755277710563295,
        initial: Initial::Velocities {
            velocities_mm_per_us: vec![0.0, -0.004746582785684735, -0.008168219875507567, 0.012073901703129747],
        },
        dissipation: Some(hertzchain_core::Dissipation {
            model: Some(hertzchain_core::DashpotModel::Viscous),
            gamma: 6.167417463924952,
            drag: 0.4881524073814958,
        }),
        ..ChainSpec::doney_sen_tapered(4, 0.0, 0.0)
    };
    let reference = with(&spec, rk45(1e-12));
    let (tr, fr) = (reference.t_n.value.unwrap(), reference.f_n.value.unwrap());
    for method in [Method::Rk45(Rk45Settings::default()), rk45(1e-11), verlet()] {
        let o = with(&spec, method);
        let (t, f) = (o.t_n.value.unwrap(), o.f_n.value.unwrap());
        assert!(rel(t, tr) < 2e-6, "{method:?}: T_N {t} vs {tr}");
        assert!(rel(f, fr) < 2e-6, "{method:?}: F_N {f} vs {fr}");
    }
    let e = estimated(&spec);
    assert!(e.t_n.err.is_some(), "{:?}", e.t_n);
}

#[test]
fn verlet_joins_a_held_neighbour_where_the_loading_force_cannot_stop_a_contact() {
    // `cargo xtask diff --seed 777 --case 6240` (linear springs, ω = 0.29,
    // grain 1 struck towards its wall). Contact 8 is held in the sliding
    // mode; contact 9 comes to rest beside it, and with contact 8's held
    // force even its loading force compresses it further. Verlet's blend
    // still extrapolated a rate crossing and unloaded it in part, which
    // pushed its rate up again: it chattered between the branches for
    // 0.022 µs (77 steps) before it entered the joint hold, and the force's
    // first peak came that late (3.7474 µs against RK45's 3.7255). It now
    // loads there and enters the box LCP at its upper bound, which holds
    // the pair together at once.
    let text = "omega = 0.2882660970521397\n[chain]\nkind = \"tapered\"\ngrains = 10\n\
                taper = 0.09271753615130061\nradius_mm = 1.3604188859004003\n\
                [contact]\nexponent = 1.0\n[impulse]\nvelocity_mm_per_us = -0.012545565529528447\n";
    let spec = hertzchain_study::scene::Scene::parse(text).unwrap().chain;
    let reference = with(&spec, rk45(1e-12)).f_n;
    let v = with(&spec, verlet()).f_n;
    let (t, tr) = (v.time_us.unwrap(), reference.time_us.unwrap());
    assert!((t - tr).abs() < 1e-3, "Verlet's F_out at {t} µs, RK45's at {tr} µs");
    assert!(
        rel(v.value.unwrap(), reference.value.unwrap()) < 1e-5,
        "{v:?} vs {reference:?}"
    );
}

#[test]
fn an_error_estimate_counts_the_tighter_runs_own_scatter() {
    // `cargo xtask diff --seed 2027 --case 3243`: a loaded inverse chain
    // struck at several grains. Its T_N moves with the step sequence at
    // ~3e-7: the rerun at rtol 1e-11 (100× tighter) came within 9e-16 of
    // the default, while both are 5e-13 from rtol 1e-12 and a rerun at
    // 1.001e-11 is 3.9e-13 away. The estimate said ±9e-16; with the
    // tighter run's scatter it brackets the distance.
    let text = "[chain]\nkind = \"inverse\"\ngrains = 20\ntaper = 0.08796312265619818\n\
                radius_mm = 2.070170590878079\n[load]\nforce_kn = 0.00690143758084829\n\
                [impulse]\nvelocities_mm_per_us = [0.0, 0.0009896925911792726, 0.012081778855481694, \
                0.00293530360109958, 0.0, 0.0, -0.01170180320676411, -0.013914255393057542, \
                0.0018094834375476654, 0.0, 0.0, 0.0, 0.0, 0.0, 0.011569045664789761, 0.0, 0.0, 0.0, \
                -0.006724181161976459, 0.0]\n";
    let spec = hertzchain_study::scene::Scene::parse(text).unwrap().chain;
    let truth = with(&spec, rk45(1e-13)).t_n.value.unwrap();
    let t = estimated(&spec).t_n;
    let (x, err) = (t.value.unwrap(), t.err.unwrap());
    assert!((x - truth).abs() > 1e-13, "the default is off: {x} vs {truth}");
    assert!((x - truth).abs() <= 3.0 * err, "{x} ± {err} vs {truth}");
    // Still far inside the default's promise: no tightening.
    assert!(err < 1e-5 * x, "{t:?}");
}

#[test]
fn a_contact_that_starts_across_a_gap_closes_on_its_located_touch() {
    // `cargo xtask diff --seed 4242 --case 5194`: 30 grains (a pattern
    // chain), gaps, F = k δ², a viscous dashpot (γ = 44), ω = 0.24.
    // Contact 13 starts open across a 0.98 µm gap and so had no event;
    // when it first closed at 34.0017 µs its dashpot came on at δ = 0⁺
    // inside a step, before the touch was located, and contact 12, held in
    // the sliding mode, met the jump: a Zeno stall at rtol 1e-11 and 1e-12
    // (step 2e-15 µs). A contact that starts open now starts on the open
    // side.
    let gaps = [
        0.0013373802612493965,
        0.0,
        0.0,
        0.0006586883192125306,
        0.0,
        0.001676335420019171,
        0.0012084264850374588,
        0.0,
        0.0,
        0.0002782891418501252,
        0.0012903257066038019,
        0.0016086625298195538,
        0.0,
        0.0009764486987915233,
        0.0,
        0.0,
        0.0010833108079344245,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0012356589228770785,
        0.0,
        0.0017996552537581931,
        0.0008108040750589107,
        0.0,
        0.0,
        0.0012769066636823556,
        0.0008637976594165666,
    ];
    let mut v = vec![0.0; 30];
    for (i, x) in [
        (0, -0.0007907195342182751),
        (2, 0.0014480949672720338),
        (4, -0.0026562937825015598),
        (6, 0.0015768765375628931),
        (9, 0.0051822779981339105),
        (12, -0.001872803139710084),
        (13, -0.0008507937686590859),
        (14, -0.0008715901978677077),
        (17, -0.00029140455720587464),
        (18, 0.0014209812810528476),
        (20, 0.00013825002552488985),
        (22, -0.004565844201288328),
        (23, 0.0035804590793386713),
        (25, -0.0038575909326673775),
        (28, -0.0016615229476002438),
    ] {
        v[i] = x;
    }
    let spec = ChainSpec {
        shape: hertzchain_core::Shape::Pattern {
            unit_mm: vec![5.449990329679018, 1.8483431973079025],
            repeat: 15,
            taper: 0.07592696018821676,
            tail_mm: Vec::new(),
        },
        left: hertzchain_core::End::Wall {
            material: hertzchain_core::Material {
                density_mg_per_mm3: 7.8,
                d_coef_mm2_per_kn: 0.006825,
            },
        },
        omega: 0.241988306076513,
        initial: Initial::Velocities {
            velocities_mm_per_us: v,
        },
        gaps_mm: Some(gaps.to_vec()),
        contact: hertzchain_core::ContactSpec {
            exponent: 2.0,
            stiffness_kn_per_mm_n: None,
        },
        dissipation: Some(hertzchain_core::Dissipation {
            model: Some(hertzchain_core::DashpotModel::Viscous),
            gamma: 44.04037654172763,
            drag: 0.0,
        }),
        ..ChainSpec::doney_sen_tapered(30, 0.0, 0.0)
    };
    // Past the stall, to 40 µs: the tight tolerances run and agree. (The
    // default runs too; its energy at 40 µs is 1 % apart, where grains
    // rattle across gaps and the trajectories part.)
    let energy = |method: Method| {
        let cfg = RunConfig {
            method,
            t_end_us: 40.0,
            until: Until::TEnd,
            energy: true,
            ..RunConfig::default()
        };
        let o = run(&spec, &cfg).unwrap_or_else(|e| panic!("{method:?}: {e}"));
        assert_eq!(o.stop_reason, hertzchain_study::Stop::TEnd, "{method:?}");
        o.energy.unwrap().energy_final_j
    };
    let tight = energy(rk45(1e-12));
    let e = energy(rk45(1e-11));
    assert!(rel(e, tight) < 1e-7, "E(40 µs) {e} at 1e-11 vs {tight}");
    energy(Method::Rk45(Rk45Settings::default()));
}

#[test]
fn verlet_gives_a_viscous_close_its_missed_impulse_before_the_velocities_are_read() {
    // `cargo xtask diff --seed 2027 --case 1785`: grain 15 closes on grain
    // 16 (γ = 55.6) at 0.5706 µs, early in a step. The kick after the close
    // carries the dashpot's impulse since the close (up to 1.5 kicks); given
    // over both half kicks, the velocities at the step's end lagged by half
    // of the missed part and caught up a step later. Grain 16's energy then
    // rose for one step while both its accelerations were negative, and the
    // peak finder took that as T_N's first peak: 9.2e-4 at 0.57 µs against
    // 3.9e-4 at 17.71 µs.
    let text = "omega = 0.15965892532238954\n[chain]\nkind = \"pattern\"\n\
                unit = [{ radius_mm = 4.641369636025573 }, { radius_mm = 1.7050294234563694 }]\n\
                repeat = 8\ntaper = 0.04331485656458357\n\
                [materials.st]\ndensity_mg_per_mm3 = 7.8\nd_coef_mm2_per_kn = 0.006825\n\
                [left]\nkind = \"wall\"\nmaterial = \"st\"\n[right]\nkind = \"wall\"\nmaterial = \"st\"\n\
                [dissipation]\nmodel = \"viscous\"\ngamma = 55.55362780361433\n\
                [impulse]\nvelocities_mm_per_us = [0.0, 0.0, 0.0016451474957704815, 0.006515809049052933, \
                0.010156116440768113, 0.0, 0.00480968637182096, 0.004607201915278938, 0.0, 0.0, 0.0, 0.0, 0.0, \
                -0.003524660237316013, 0.004830800369990031, 0.008479624400131443]\n";
    let spec = hertzchain_study::scene::Scene::parse(text).unwrap().chain;
    let reference = with(&spec, rk45(1e-12)).t_n;
    for dt in [None, Some(8e-4)] {
        let v = with(&spec, Method::Verlet { dt_us: dt }).t_n;
        assert!(
            (v.time_us.unwrap() - reference.time_us.unwrap()).abs() < 1e-3,
            "dt {dt:?}: {v:?} vs {reference:?}"
        );
        assert!(
            rel(v.value.unwrap(), reference.value.unwrap()) < 1e-6,
            "dt {dt:?}: {v:?} vs {reference:?}"
        );
    }
}
