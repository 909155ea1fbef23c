//! The work–precision benchmark: run time against error for every
//! integrator setting on a fixed set of scenes.
//!
//! Errors are relative to the tightest RK45 run (rtol = atol = 1e-13); wall
//! times are the fastest of repeated runs on this machine.

use std::time::Instant;

use hertzchain_core::ChainSpec;
use hertzchain_integrate::{Method, Rk45Settings};
use serde::Serialize;

use crate::{Result, RunConfig, RunOutcome, Until, run};

/// One scene of the benchmark.
#[derive(Clone, Debug)]
pub struct BenchScene {
    /// Short name, e.g. "N=20 q=0.1 ω=0.05".
    pub name: String,
    /// The chain.
    pub spec: ChainSpec,
    /// "paper" (the paper's chains, which choose the defaults) or
    /// "physics" (a force law or scene beyond the paper).
    pub group: &'static str,
}

/// The benchmark's scenes (the paper's chains plus one inverse chain).
pub fn standard_scenes() -> Vec<BenchScene> {
    let s = |name: &str, spec| BenchScene {
        name: name.to_string(),
        spec,
        group: "paper",
    };
    vec![
        s("N=20 q=0 ω=0", ChainSpec::doney_sen_tapered(20, 0.0, 0.0)),
        s("N=20 q=0.1 ω=0", ChainSpec::doney_sen_tapered(20, 0.1, 0.0)),
        s("N=20 q=0.1 ω=0.05", ChainSpec::doney_sen_tapered(20, 0.1, 0.05)),
        s("N=40 q=0.05 ω=0.02", ChainSpec::doney_sen_tapered(40, 0.05, 0.02)),
        s("inverse N=20 q=0.1 ω=0.05", ChainSpec::doney_sen_inverse(20, 0.1, 0.05)),
    ]
}

/// One scene per force law and scene feature beyond the paper: the
/// exponents n = 1 and 2.5, a precompression, a viscous and a
/// Kuwabara–Kono dashpot, a column under gravity and a force pulse.
pub fn physics_scenes() -> Vec<BenchScene> {
    let s = |name: &str, text: &str| BenchScene {
        name: name.to_string(),
        spec: crate::scene::Scene::parse(text).expect("a valid built-in scene").chain,
        group: "physics",
    };
    let paper = "[chain]\nkind = \"tapered\"\ngrains = 20\ntaper = 0.1\n";
    vec![
        s(
            "n=1 N=20 q=0.1 ω=0.05",
            &format!("omega = 0.05\n{paper}[contact]\nexponent = 1.0\n"),
        ),
        s("n=2.5 N=20 q=0.1 ω=0", &format!("{paper}[contact]\nexponent = 2.5\n")),
        s(
            "F0=0.01 kN N=20 q=0.1 ω=0.05",
            &format!("omega = 0.05\n{paper}[load]\nforce_kn = 0.01\n[impulse]\nvelocity_mm_per_us = 0.01\n"),
        ),
        s(
            "viscous γ=0.2 N=20 q=0.1",
            &format!("{paper}[dissipation]\nmodel = \"viscous\"\ngamma = 0.2\n"),
        ),
        s(
            "Kuwabara–Kono γ=2 N=15 q=0.05",
            "[chain]\nkind = \"tapered\"\ngrains = 15\ntaper = 0.05\n[dissipation]\nmodel = \"kuwabara-kono\"\ngamma = 2.0\n",
        ),
        s(
            "column g=1e-4 N=10",
            "[chain]\nkind = \"monodisperse\"\ngrains = 10\n[left]\nkind = \"free\"\n[body_force]\n\
             acceleration_mm_per_us2 = 1e-4\n[impulse]\nvelocity_mm_per_us = 0.001\n",
        ),
        s(
            "force pulse N=20 q=0.1 ω=0.05",
            &format!(
                "omega = 0.05\n{paper}[[force]]\ngrain = 1\nkind = \"half-sine\"\namplitude_kn = 2.0\n\
                 duration_us = 10.0\n[impulse]\nvelocity_mm_per_us = 0.001\n"
            ),
        ),
    ]
}

/// One measured point of the diagram.
#[derive(Clone, Debug, Serialize)]
pub struct BenchPoint {
    /// Scene name.
    pub scene: String,
    /// The scene's group ([`BenchScene::group`]).
    pub group: &'static str,
    /// "verlet" or "rk45".
    pub integrator: String,
    /// The setting: "dt=…" (µs), "rtol=…", "default" or "paper protocol".
    pub setting: String,
    /// Verlet step (µs) or RK45 rtol.
    pub parameter: f64,
    /// Fastest wall time of one run, s.
    pub wall_s: f64,
    /// Steps of one run.
    pub steps: u64,
    /// Relative error of T_N.
    pub t_n_rel_err: f64,
    /// Relative error of F_N.
    pub f_n_rel_err: f64,
    /// Relative error of the time of T_out.
    pub t_out_time_rel_err: f64,
    /// Relative error of the time of F_out.
    pub f_out_time_rel_err: f64,
    /// Largest |E − E₀|/E₀ up to the stop (ω = 0 scenes only).
    pub energy_rel_err: Option<f64>,
}

impl BenchPoint {
    /// The larger of the T_N and F_N errors.
    pub fn ratio_err(&self) -> f64 {
        self.t_n_rel_err.max(self.f_n_rel_err)
    }
}

/// Which settings to measure.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BenchSize {
    /// A few settings and short timing loops (CI).
    Quick,
    /// The full ranges, the paper's protocol included.
    Full,
}

fn cfg(method: Method, until: Until, energy: bool) -> RunConfig {
    RunConfig {
        method,
        until,
        energy,
        ..RunConfig::default()
    }
}

fn timed(spec: &ChainSpec, c: &RunConfig, budget_s: f64) -> Result<(RunOutcome, f64)> {
    let mut best = f64::INFINITY;
    let mut total = 0.0;
    let mut out;
    let mut reps = 0;
    loop {
        let t0 = Instant::now();
        out = run(spec, c)?;
        let dt = t0.elapsed().as_secs_f64();
        best = best.min(dt);
        total += dt;
        reps += 1;
        if total >= budget_s || reps >= 20 {
            return Ok((out, best));
        }
    }
}

fn rel(a: Option<f64>, b: Option<f64>) -> f64 {
    match (a, b) {
        (Some(a), Some(b)) if b != 0.0 => (a / b - 1.0).abs(),
        _ => f64::INFINITY,
    }
}

/// Runs the benchmark; `progress` is told about each point.
pub fn work_precision(size: BenchSize, mut progress: impl FnMut(&BenchPoint)) -> Result<Vec<BenchPoint>> {
    let (dts, rtols, budget): (Vec<f64>, Vec<f64>, f64) = match size {
        BenchSize::Quick => (vec![1e-2, 1e-3, 1e-4], vec![1e-5, 1e-8, 1e-11], 0.02),
        BenchSize::Full => (
            vec![1e-2, 5e-3, 2e-3, 1e-3, 5e-4, 2e-4, 1e-4, 5e-5, 2e-5, 1e-5],
            vec![1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12],
            0.3,
        ),
    };
    let mut points = Vec::new();
    for scene in standard_scenes().into_iter().chain(physics_scenes()) {
        let reference = run(
            &scene.spec,
            &cfg(Method::Rk45(Rk45Settings::with_rtol(1e-13)), Until::Auto, false),
        )?;
        let lossless = scene.spec.omega == 0.0;
        let mut settings: Vec<(String, &str, f64, Method, Until)> = Vec::new();
        settings.push((
            "default".into(),
            "verlet",
            f64::NAN,
            Method::Verlet { dt_us: None },
            Until::Auto,
        ));
        for &dt in &dts {
            settings.push((
                format!("dt={dt:e}"),
                "verlet",
                dt,
                Method::Verlet { dt_us: Some(dt) },
                Until::Auto,
            ));
        }
        if size == BenchSize::Full && scene.group == "paper" {
            // Doney & Sen's protocol: Verlet, dt = 10 ps, 10⁸ steps to 1 ms.
            settings.push((
                "paper protocol".into(),
                "verlet",
                1e-5,
                Method::Verlet { dt_us: Some(1e-5) },
                Until::TEnd,
            ));
        }
        for &r in &rtols {
            settings.push((
                format!("rtol={r:e}"),
                "rk45",
                r,
                Method::Rk45(Rk45Settings::with_rtol(r)),
                Until::Auto,
            ));
        }
        for (setting, integrator, parameter, method, until) in settings {
            let c = cfg(method, until, false);
            let (out, wall) = match timed(&scene.spec, &c, if until == Until::TEnd { 0.0 } else { budget }) {
                Ok(x) => x,
                // A refused setting (above the stability limit) is no point.
                Err(crate::Error::Integrate(_)) => continue,
                Err(e) => return Err(e),
            };
            let energy_rel_err = if lossless && until != Until::TEnd {
                let e = run(&scene.spec, &cfg(method, until, true))?
                    .energy
                    .expect("energy requested");
                Some(e.energy_max_deviation_j / e.energy_initial_j)
            } else {
                None
            };
            let p = BenchPoint {
                scene: scene.name.clone(),
                group: scene.group,
                integrator: integrator.into(),
                setting,
                parameter: if parameter.is_nan() { out.dt_us } else { parameter },
                wall_s: wall,
                steps: out.steps,
                t_n_rel_err: rel(out.t_n.value, reference.t_n.value),
                f_n_rel_err: rel(out.f_n.value, reference.f_n.value),
                t_out_time_rel_err: rel(out.t_n.time_us, reference.t_n.time_us),
                f_out_time_rel_err: rel(out.f_n.time_us, reference.f_n.time_us),
                energy_rel_err,
            };
            progress(&p);
            points.push(p);
        }
    }
    Ok(points)
}

/// The cheapest setting of `integrator` (by total wall time over all
/// scenes of `group`) whose T_N and F_N errors are ≤ `target` in every
/// scene of the group.
pub fn cheapest_meeting(points: &[BenchPoint], group: &str, integrator: &str, target: f64) -> Option<(String, f64)> {
    let points: Vec<BenchPoint> = points.iter().filter(|p| p.group == group).cloned().collect();
    let points = &points[..];
    let mut settings: Vec<&str> = points
        .iter()
        .filter(|p| p.integrator == integrator && p.setting != "default" && p.setting != "paper protocol")
        .map(|p| p.setting.as_str())
        .collect();
    settings.sort();
    settings.dedup();
    let scenes = {
        let mut s: Vec<&str> = points.iter().map(|p| p.scene.as_str()).collect();
        s.dedup();
        s.len()
    };
    settings
        .into_iter()
        .filter_map(|s| {
            let pts: Vec<&BenchPoint> = points
                .iter()
                .filter(|p| p.integrator == integrator && p.setting == s)
                .collect();
            (pts.len() == scenes && pts.iter().all(|p| p.ratio_err() <= target))
                .then(|| (s.to_string(), pts.iter().map(|p| p.wall_s).sum::<f64>()))
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
}
