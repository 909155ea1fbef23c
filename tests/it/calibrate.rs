//! Calibration: RK45's rows at asked times, and a fit that recovers the
//! scene a synthetic measurement was made from (noise and a trigger offset
//! added) within its own 95 % intervals.

use hertzchain_calibrate::{KeyBounds, Problem, Signal, SolverOptions, Trace, calibrate, write_outputs};
use hertzchain_integrate::{Method, Rk45Settings};
use hertzchain_study::scene::{Scene, SceneDoc};
use hertzchain_study::{RunConfig, SeriesSpec, Until, run};

const TRUTH: &str = "[material]\ndensity_mg_per_mm3 = 7.8\nyoungs_modulus_gpa = 200.0\npoisson_ratio = 0.3\n\
     [materials.wall]\ndensity_mg_per_mm3 = 7.8\nyoungs_modulus_gpa = 200.0\npoisson_ratio = 0.3\n\
     [chain]\nkind = \"monodisperse\"\ngrains = 10\nradius_mm = 5.0\n\
     [left]\nkind = \"wall\"\nmaterial = \"wall\"\n[right]\nkind = \"free\"\n\
     [dissipation]\nmodel = \"viscous\"\ngamma = 6.0\n[impulse]\nvelocity_mm_per_us = 0.001\n";

fn series(times: Vec<f64>, sample_us: Option<f64>) -> SeriesSpec {
    SeriesSpec {
        path: None,
        every: 1,
        grains: vec![10],
        contacts: vec![4],
        sensors: vec![5],
        sample_us,
        times,
    }
}

fn rk45(rtol: f64, t_end_us: f64, s: SeriesSpec) -> RunConfig {
    RunConfig {
        method: Method::Rk45(Rk45Settings::with_rtol(rtol)),
        t_end_us,
        until: Until::TEnd,
        ratios: false,
        series: Some(s),
        ..RunConfig::default()
    }
}

#[test]
fn rk45_rows_at_asked_times_are_its_dense_output_bit_for_bit() {
    let chain = Scene::parse(TRUTH).unwrap().chain;
    let uniform = run(&chain, &rk45(1e-9, 60.0, series(vec![], Some(0.5))))
        .unwrap()
        .series
        .unwrap();
    // The same times asked one by one (and time 0: the initial state).
    let times: Vec<f64> = (0..=120).map(|k| k as f64 * 0.5).collect();
    let asked = run(&chain, &rk45(1e-9, 60.0, series(times.clone(), None)))
        .unwrap()
        .series
        .unwrap();
    assert_eq!(asked.columns, uniform.columns);
    assert_eq!(asked.rows(), times.len());
    let t = asked.column("t_us").unwrap();
    assert_eq!(t[0], 0.0);
    assert_eq!(asked.column("v_mm_per_us_g10").unwrap()[0], 0.0);
    // (Both have the initial state's row at 0 µs.)
    assert_eq!(uniform.rows(), asked.rows());
    assert!(
        asked.values == uniform.values,
        "rows at k × 0.5 µs differ from the uniform samples"
    );
    // Rows between steps at times of no grid: the dense output there, to
    // the solver's accuracy (a tighter run's rows at the same times).
    let odd: Vec<f64> = (1..50).map(|k| 1.234567 * k as f64).collect();
    let a = run(&chain, &rk45(1e-9, 62.0, series(odd.clone(), None)))
        .unwrap()
        .series
        .unwrap();
    let b = run(&chain, &rk45(1e-12, 62.0, series(odd.clone(), None)))
        .unwrap()
        .series
        .unwrap();
    let (fa, fb) = (a.column("sensor_kn_g5").unwrap(), b.column("sensor_kn_g5").unwrap());
    let peak = fb.iter().copied().fold(0.0, f64::max);
    assert!(peak > 0.1, "{peak}");
    for (i, (x, y)) in fa.iter().zip(&fb).enumerate() {
        assert!((x - y).abs() < 1e-6 * peak, "t = {}: {x} vs {y}", odd[i]);
        assert!((a.column("t_us").unwrap()[i] - odd[i]).abs() < 1e-12 * odd[i]);
    }
    // Verlet has no dense output to ask.
    let verlet = RunConfig {
        method: Method::Verlet { dt_us: None },
        ..rk45(1e-9, 60.0, series(odd, None))
    };
    let e = run(&chain, &verlet).unwrap_err().to_string();
    assert!(e.contains("RK45"), "{e}");
}

#[test]
fn a_synthetic_gauge_trace_gives_back_its_scene_within_the_intervals() {
    // The measurement: a gauge in bead 5 and a vibrometer on the last bead
    // of a steel chain with E = 200 GPa and a γ = 6 kN·µs/mm dashpot, the
    // recorder's clock 3.7 µs late, noise 1 % of the gauge's peak and
    // 1e-5 mm/µs.
    let (shift, dt) = (3.7, 0.5);
    let t_data: Vec<f64> = (0..300).map(|k| k as f64 * dt).collect();
    let t_sim: Vec<f64> = t_data.iter().map(|t| t - shift).filter(|&t| t > 0.0).collect();
    let before = t_data.len() - t_sim.len();
    let truth = Scene::parse(TRUTH).unwrap().chain;
    let table = run(&truth, &rk45(1e-12, 150.0, series(t_sim, None)))
        .unwrap()
        .series
        .unwrap();
    let (gauge, vib) = (
        table.column("sensor_kn_g5").unwrap(),
        table.column("v_mm_per_us_g10").unwrap(),
    );
    let mut noise = hertzchain_tests::noise::Gauss(0x9E37_79B9_7F4A_7C15);
    let mut csv = String::from("time_us,gauge_kn,vib_mm_per_us\n");
    for (k, t) in t_data.iter().enumerate() {
        let (g, v) = if k < before {
            (0.0, 0.0)
        } else {
            (gauge[k - before], vib[k - before])
        };
        csv += &format!(
            "{t},{},{}\n",
            g + 0.0014 * noise.next_normal(),
            v + 1e-5 * noise.next_normal()
        );
    }
    let dir = std::env::temp_dir().join(format!("hertzchain-calibrate-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("gauge.csv"), csv).unwrap();
    // The fit starts well away: E 160 GPa, γ 1, no offset; the left wall's
    // modulus is varied too, though the struck grain never returns to it.
    let base = SceneDoc::parse(
        &TRUTH
            .replacen("youngs_modulus_gpa = 200.0", "youngs_modulus_gpa = 160.0", 1)
            .replace("gamma = 6.0", "gamma = 1.0"),
    )
    .unwrap();
    let signal = |d: &str, s: &str| Signal {
        data_column: d.into(),
        series_column: s.into(),
        weight: None,
        scale: None,
    };
    let key = |k: &str, lo: f64, hi: f64| KeyBounds { key: k.into(), lo, hi };
    let problem = Problem::new(
        base,
        Trace::read(&dir.join("gauge.csv"), "time_us").unwrap(),
        vec![
            signal("gauge_kn", "sensor_kn_g5"),
            signal("vib_mm_per_us", "v_mm_per_us_g10"),
        ],
        vec![
            key("material.youngs_modulus_gpa", 150.0, 250.0),
            key("dissipation.gamma", 0.0, 20.0),
            key("materials.wall.youngs_modulus_gpa", 100.0, 300.0),
        ],
        Some((-10.0, 10.0)),
        1e-10,
    )
    .unwrap();
    let fit = calibrate(&problem, SolverOptions::default(), &|_| {}, &|| false).unwrap();
    assert!(fit.converged, "{:?}", fit.warnings);
    for (name, est, truth) in [
        ("E", &fit.parameters["material.youngs_modulus_gpa"], 200.0),
        ("γ", &fit.parameters["dissipation.gamma"], 6.0),
        ("shift", fit.time_shift_us.as_ref().unwrap(), shift),
    ] {
        let half = 0.5 * (est.ci95[1] - est.ci95[0]);
        eprintln!(
            "{name}: {} ± {half:.3e} (truth {truth}: off by {:.3e}, {:.2} half-widths)",
            est.value,
            est.value - truth,
            (est.value - truth).abs() / half
        );
        assert!(est.determined, "{name}");
        assert!(est.ci95[0] <= truth && truth <= est.ci95[1], "{name}: {est:?}");
        // The interval is informative: well inside the box.
        assert!(half < 0.05 * (est.bounds[1] - est.bounds[0]), "{name}: {est:?}");
    }
    let wall = &fit.parameters["materials.wall.youngs_modulus_gpa"];
    assert!(!wall.determined && wall.ci95 == wall.bounds, "{wall:?}");
    assert!(
        fit.warnings
            .iter()
            .any(|w| w.contains("materials.wall.youngs_modulus_gpa"))
    );
    // The residuals are the noise: each signal's RMS near its σ.
    assert!((fit.residual_rms_by_signal["gauge_kn"] / 0.0014 - 1.0).abs() < 0.15);
    assert!((fit.residual_rms_by_signal["vib_mm_per_us"] / 1e-5 - 1.0).abs() < 0.15);
    // best.toml reruns to the fitted trace bit for bit.
    write_outputs(&dir, &problem, &fit, "test").unwrap();
    let best = Scene::parse(&std::fs::read_to_string(dir.join("best.toml")).unwrap()).unwrap();
    let s = fit.time_shift_us.as_ref().unwrap().value;
    let times: Vec<f64> = fit.t_us.iter().map(|t| t - s).filter(|&t| t > 0.0).collect();
    let cfg = best.run.to_config(Some(series(times, None)), false).unwrap();
    let again = run(&best.chain, &RunConfig { ratios: false, ..cfg })
        .unwrap()
        .series
        .unwrap();
    let g = again.column("sensor_kn_g5").unwrap();
    let k = fit.t_us.len() - g.len();
    assert_eq!(&fit.traces[0].best[k..], &g[..]);
    let json = std::fs::read_to_string(dir.join("calibration.json")).unwrap();
    for needle in [
        "\"ci95\"",
        "\"determined\": false",
        "\"correlation\"",
        "\"time_shift_us\"",
        "\"evaluations\"",
    ] {
        assert!(json.contains(needle), "{needle}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
