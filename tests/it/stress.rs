//! Numerical stability, stress-tested at CI size: where the integrators
//! break they must break loudly, and extreme scenes must stay correct.

use hertzchain_core::{ChainSpec, Initial};
use hertzchain_integrate::{Error as IntegrateError, Method, Rk45Settings, TimeScales};
use hertzchain_study::{Error, RunConfig, Until, run};
use hertzchain_tests::rel;

fn verlet(spec: &ChainSpec, dt: Option<f64>) -> Result<hertzchain_study::RunOutcome, Error> {
    run(
        spec,
        &RunConfig {
            method: Method::Verlet { dt_us: dt },
            ..RunConfig::default()
        },
    )
}

#[test]
fn dt_sweep_past_the_stability_limit_never_returns_nan() {
    let spec = ChainSpec::doney_sen_tapered(20, 0.1, 0.05);
    let chain = spec.build().unwrap();
    let scales = TimeScales::new(&hertzchain_contact::Model::new(chain.clone()).unwrap()).unwrap();
    let limit = scales.stability_limit_us;
    for factor in [1e-3, 1e-2, 0.1, 0.3, 0.9, 1.1, 3.0, 100.0] {
        let dt = factor * limit;
        match verlet(&spec, Some(dt)) {
            Ok(o) => {
                assert!(factor <= 1.0, "dt = {factor} × limit was accepted");
                for x in [o.t_n.value, o.f_n.value] {
                    assert!(x.is_none_or(f64::is_finite), "non-finite result at dt = {dt}");
                }
            }
            Err(Error::Integrate(IntegrateError::AboveStabilityLimit { limit_us, safe_us, .. })) => {
                assert!(factor > 1.0, "dt = {factor} × limit was refused");
                assert_eq!(limit_us, limit);
                assert!(safe_us < limit_us);
            }
            Err(Error::Integrate(IntegrateError::Unstable { .. })) => assert!(factor > 0.1),
            Err(e) => panic!("unexpected error at dt = {dt}: {e}"),
        }
    }
}

#[test]
fn impact_speeds_from_1e_6_to_1_mm_per_us() {
    let base = verlet(&ChainSpec::doney_sen_tapered(15, 0.08, 0.03), None).unwrap();
    for v in [1e-6, 1e-3, 1.0] {
        let mut s = ChainSpec::doney_sen_tapered(15, 0.08, 0.03);
        s.initial = Initial::Struck { velocity_mm_per_us: v };
        let o = verlet(&s, None).unwrap();
        assert!(rel(o.t_n.value.unwrap(), base.t_n.value.unwrap()) < 1e-9, "v0 = {v}");
        assert!(rel(o.f_n.value.unwrap(), base.f_n.value.unwrap()) < 1e-9, "v0 = {v}");
    }
}

#[test]
fn strong_taper_tiny_end_grains() {
    // q = 0.3, N = 12: the last grain is 7.7e-6 of the first's mass. The two
    // independent integrators agree on T_N and F_N at ω = 0 and on T_N at
    // ω = 0.05. (At ω = 0.05 they disagree on which maximum of the last
    // contact's overlap is the first peak: RK45 finds that contact sliding
    // at dδ/dt = 0 and loading again, Verlet a dip; see README, "Known
    // weakness".)
    for omega in [0.0, 0.05] {
        let spec = ChainSpec::doney_sen_tapered(12, 0.3, omega);
        let v = verlet(&spec, None).unwrap();
        let r = run(
            &spec,
            &RunConfig {
                method: Method::Rk45(Rk45Settings::with_rtol(1e-11)),
                ..RunConfig::default()
            },
        )
        .unwrap();
        assert!(
            rel(v.t_n.value.unwrap(), r.t_n.value.unwrap()) < 1e-6,
            "ω = {omega}: {:?} vs {:?}",
            v.t_n.value,
            r.t_n.value
        );
        if omega == 0.0 {
            assert!(
                rel(v.f_n.value.unwrap(), r.f_n.value.unwrap()) < 1e-6,
                "{:?} vs {:?}",
                v.f_n.value,
                r.f_n.value
            );
        }
    }
}

#[test]
fn long_chain_conserves_energy() {
    // N = 10 000 monodisperse grains, 100 µs (the wave crosses ~20 grains),
    // velocity Verlet (symplectic; its active window skips the grains at rest).
    let spec = ChainSpec::doney_sen_monodisperse(10_000, 0.0);
    let o = run(
        &spec,
        &RunConfig {
            method: hertzchain_integrate::Method::Verlet { dt_us: None },
            energy: true,
            until: Until::TEnd,
            t_end_us: 100.0,
            ratios: false,
            ..RunConfig::default()
        },
    )
    .unwrap();
    let e = o.energy.unwrap();
    assert!(e.energy_max_deviation_j / e.energy_initial_j < 1e-6, "{e:?}");
}

#[test]
fn inputs_that_once_panicked_or_ran_unannounced_are_refused() {
    use hertzchain_study::scene::Scene;
    // Found by fuzzing scene files (4000 mutated scenes): a grain count of
    // 2⁶³ − 1 panicked with "capacity overflow", 2³¹ allocated 2 GB and
    // ran on; D = 1.8e308 made the stiffness underflow and panicked in the
    // ratio probe ("grains 1–2 touch").
    for grains in ["9223372036854775807", "2147483648"] {
        let s = Scene::parse(&format!("[chain]\nkind = \"monodisperse\"\ngrains = {grains}\n")).unwrap();
        let e = run(&s.chain, &RunConfig::default()).unwrap_err().to_string();
        assert!(
            e.contains(&format!("grains = {grains}")) && e.contains("at most 1000000"),
            "{e}"
        );
    }
    let radii = vec!["5.0"; 40].join(", ");
    let s = Scene::parse(&format!(
        "[chain]\nkind = \"explicit\"\nradii_mm = [{radii}]\n[material]\ndensity_mg_per_mm3 = 3.2\n\
         d_coef_mm2_per_kn = 1.7976931348623157e308\n"
    ))
    .unwrap();
    for method in [Method::Verlet { dt_us: None }, Method::Rk45(Rk45Settings::default())] {
        let e = run(
            &s.chain,
            &RunConfig {
                method,
                ..RunConfig::default()
            },
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("stiffness") && e.contains("underflow"), "{e}");
    }
}

#[test]
fn an_impact_beyond_the_elastic_range_is_refused() {
    // At 100 mm/µs (100 km/s) the first collision of the paper's grains
    // would overlap them by 51 mm, ten times the radius: refused, naming
    // the contact. 1 mm/µs (1.4 mm overlap) still runs.
    let mut s = ChainSpec::doney_sen_tapered(20, 0.1, 0.05);
    s.initial = Initial::Struck {
        velocity_mm_per_us: 100.0,
    };
    let e = verlet(&s, None).unwrap_err().to_string();
    assert!(
        e.contains("grain 1 – grain 2") && e.contains("more than the smaller radius"),
        "{e}"
    );
    s.initial = Initial::Struck {
        velocity_mm_per_us: 1.0,
    };
    assert!(verlet(&s, None).is_ok());
}
