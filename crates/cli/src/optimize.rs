//! `hertzchain optimize`: search the chain that lets the least through.
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;
use hertzchain_design::{Constraint, Design, DesignConfig, Evaluation, KeyRange, Objective, Variables};

use crate::calibrate::{key_ranges, range};
use crate::{method_from_flags, plot};
use hertzchain_integrate::Method;

#[derive(Args, Debug)]
pub(crate) struct OptimizeArgs {
    /// The base scene: the chain's length, materials, walls, loss and
    /// impulse (what the design variables do not change).
    #[arg(long, value_name = "FILE")]
    scene: PathBuf,
    /// What varies: `radii` (every grain's radius, bounds --radius-mm), or
    /// scene keys with bounds, KEY=MIN:MAX[,KEY=MIN:MAX…] (e.g.
    /// chain.taper=0:0.3).
    #[arg(
        long,
        value_name = "radii|KEY=MIN:MAX,…",
        required = true,
        allow_hyphen_values = true
    )]
    vary: Vec<String>,
    /// Radius bounds of `--vary radii`, mm.
    #[arg(long, value_name = "MIN:MAX", default_value = "1:6", allow_hyphen_values = true)]
    radius_mm: String,
    /// With `--vary radii`: a material per grain chosen from these names
    /// ("sic" or the scene's [materials.NAME]).
    #[arg(long, value_name = "NAME,NAME,…")]
    materials: Option<String>,
    /// What is minimised: f_n, t_n (the paper's first-peak ratios), f_n_max,
    /// t_n_max, wall_force (the largest values over the run; the wall's in
    /// kN) or a weighted sum such as 0.7*f_n_max+0.3*t_n_max.
    #[arg(long, value_name = "OBJ", default_value = "f_n")]
    objective: String,
    /// Conditions the design must work under, KEY=V1,V2,… (repeatable): the
    /// objective is the worst over every combination.
    #[arg(long, value_name = "KEY=V1,V2,…")]
    robust: Vec<String>,
    /// Hold the chain's total mass fixed, mg (radii repaired by one scale
    /// factor, clamped to the bounds).
    #[arg(long, value_name = "M", conflicts_with = "length_mm")]
    mass_mg: Option<f64>,
    /// Hold the chain's length Σ 2 r fixed, mm.
    #[arg(long, value_name = "L")]
    length_mm: Option<f64>,
    /// Evaluations in all.
    #[arg(long, value_name = "E", default_value_t = 4000)]
    evaluations: usize,
    /// The search: swarm (particle swarm), cmaes (CMA-ES, for continuous
    /// variables), or auto (the swarm, which found the better designs in
    /// data/design/ at the same budget).
    #[arg(long, value_name = "auto|cmaes|swarm", default_value = "auto")]
    optimizer: String,
    /// Particles per swarm (--optimizer swarm; CMA-ES takes 4 + ⌊3 ln n⌋
    /// samples per generation for n variables).
    #[arg(long, value_name = "P", default_value_t = 40)]
    particles: usize,
    /// Independent searches (seeds S, S + 1, …), each with an equal share
    /// of the evaluations.
    #[arg(long, value_name = "R", default_value_t = 2)]
    restarts: usize,
    /// Seed of the search.
    #[arg(long, value_name = "S", default_value_t = 1)]
    seed: u64,
    /// Integrator of every run [default: rk45].
    #[arg(long, value_name = "NAME", value_parser = crate::method_parser())]
    integrator: Option<Method>,
    /// Verlet step, µs [default: the scene's].
    #[arg(long, value_name = "US")]
    dt: Option<f64>,
    /// RK45 relative tolerance [default: 1e-9].
    #[arg(long)]
    rtol: Option<f64>,
    /// End time of every run, µs: runs stop at their first peaks, or, with
    /// an objective over the run (f_n_max, t_n_max, wall_force), here.
    #[arg(long, value_name = "US", default_value_t = 300.0)]
    t_end: f64,
    /// Continue the search whose checkpoint is in --out (after an
    /// interruption): the evaluations it holds are not run again.
    #[arg(long, conflicts_with = "force")]
    resume: bool,
    /// Start over, discarding the folder's checkpoint.
    #[arg(long)]
    force: bool,
    /// Output folder: best.toml, history.csv, report.md, convergence.png,
    /// best_chain.png and the checkpoint.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// No progress on stderr.
    #[arg(long)]
    quiet: bool,
}

pub(crate) fn optimize_command(a: &OptimizeArgs) -> Result<()> {
    let base = std::fs::read_to_string(&a.scene).with_context(|| format!("read {}", a.scene.display()))?;
    let variables = if a.vary.len() == 1 && a.vary[0].trim() == "radii" {
        let (lo, hi) = range(&a.radius_mm, "--radius-mm")?;
        Variables::Radii { lo, hi }
    } else {
        if a.vary.iter().any(|v| v.trim() == "radii") {
            bail!("--vary radii varies every radius: give it alone, not with scene keys");
        }
        Variables::Keys(
            key_ranges(&a.vary)?
                .into_iter()
                .map(|(key, lo, hi)| KeyRange { key, lo, hi })
                .collect(),
        )
    };
    let mut robust = Vec::new();
    for r in &a.robust {
        let (k, vs) = r
            .split_once('=')
            .with_context(|| format!("--robust {r}: give KEY=V1,V2,…"))?;
        let values = vs
            .split(',')
            .map(|v| v.trim().parse::<f64>())
            .collect::<std::result::Result<Vec<_>, _>>()
            .with_context(|| format!("--robust {r}: the values must be numbers"))?;
        robust.push((k.trim().to_string(), values));
    }
    let constraint = match (a.mass_mg, a.length_mm) {
        (Some(m), _) => Constraint::MassMg(m),
        (_, Some(l)) => Constraint::LengthMm(l),
        _ => Constraint::None,
    };
    let method = method_from_flags(a.integrator, a.dt, a.rtol, None)?;
    if matches!(method, hertzchain_integrate::Method::VerletPlain { .. }) {
        bail!("--integrator verlet-plain is for single runs and comparisons; use verlet or rk45");
    }
    let materials: Vec<String> = a
        .materials
        .as_deref()
        .map(|m| m.split(',').map(|s| s.trim().to_string()).collect())
        .unwrap_or_default();
    let optimizer = hertzchain_design::Optimizer::parse(&a.optimizer).with_context(|| {
        format!(
            "--optimizer {}: use auto (the particle swarm), swarm or cmaes",
            a.optimizer
        )
    })?;
    let config = DesignConfig {
        base,
        variables,
        materials,
        objective: Objective::parse(&a.objective)?,
        robust,
        constraint,
        evaluations: a.evaluations,
        optimizer,
        particles: a.particles,
        restarts: a.restarts,
        seed: a.seed,
        method,
        t_end_us: a.t_end,
    };
    let design = Design::new(config)?;
    let start = Instant::now();
    // The best uniform taper under the same constraint: the baseline, and
    // the first swarm's seed.
    let taper = hertzchain_design::best_taper(&design, 0.4);
    if let Some((q, e)) = &taper
        && !a.quiet
    {
        eprintln!("best uniform taper: q = {q:.5}, objective {}", e.objective);
    }
    // Ctrl-C stops the search before its next generation, the checkpoint
    // saved (exit status 130; --resume goes on).
    let interrupt = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let _ = signal_hook::flag::register(signal_hook::consts::SIGINT, std::sync::Arc::clone(&interrupt));
    let quiet = a.quiet;
    let progress = move |n: usize, best: f64| {
        if !quiet {
            eprint!("\r{n} evaluations, best {best:.9e}   ");
        }
    };
    let found = hertzchain_design::search(
        &design,
        &a.out,
        if a.force {
            hertzchain_design::Start::Over
        } else if a.resume {
            hertzchain_design::Start::Resume
        } else {
            hertzchain_design::Start::New
        },
        taper.as_ref().and_then(|(q, _)| design.taper_parameters(*q)),
        &progress,
        &|| interrupt.load(std::sync::atomic::Ordering::Relaxed),
    )?;
    if !a.quiet {
        eprintln!();
    }
    let wall = start.elapsed().as_secs_f64();
    let best = &found.best;
    if best.objective >= hertzchain_design::PENALTY {
        bail!(
            "no design gave the objective (every one failed: {}); check the bounds and the constraint",
            best.status
        );
    }
    std::fs::write(a.out.join("best.toml"), hertzchain_design::scene_text(&design, best)?)?;
    hertzchain_design::write_history(&design, &found.history, &a.out.join("history.csv"))?;
    plot::convergence(
        &found.history.iter().map(|e| e.objective).collect::<Vec<_>>(),
        &design.config().objective.text(),
        taper.as_ref().map(|t| t.1.objective),
        &a.out.join("convergence.png"),
    )?;
    let mut rows = vec![(
        format!("optimum: {} = {:.6}", design.config().objective.text(), best.objective),
        best,
    )];
    if let Some((q, e)) = &taper {
        rows.push((format!("best uniform taper q = {q:.4}: {:.6}", e.objective), e));
    }
    if !best.radii_mm.is_empty() {
        // Each design's force between grains N − 1 and N over the run, to
        // draw beside the chains.
        let series = rows
            .iter()
            .map(|(_, e)| force_series(&design, e))
            .collect::<Result<Vec<_>>>()?;
        plot::chains(
            &rows
                .iter()
                .zip(series)
                .map(|((l, e), s)| (l.clone(), e.radii_mm.clone(), e.materials.clone(), s))
                .collect::<Vec<_>>(),
            &a.out.join("best_chain.png"),
        )?;
    }
    let report = report(&design, a, &found, taper.as_ref(), wall)?;
    std::fs::write(a.out.join("report.md"), &report)?;
    println!(
        "best {} = {} ({} evaluations, {} repeated proposals answered from the history, {wall:.1} s); wrote {}/{{best.toml,history.csv,report.md,convergence.png{}}}",
        design.config().objective.text(),
        best.objective,
        found.history.len(),
        found.reused,
        a.out.display(),
        if best.radii_mm.is_empty() {
            ""
        } else {
            ",best_chain.png"
        }
    );
    Ok(())
}

/// The force between grains N − 1 and N of design `e` at every step to
/// the search's end time (the first condition).
fn force_series(design: &Design, e: &Evaluation) -> Result<Vec<(f64, f64)>> {
    use hertzchain_integrate::{Flow, Observer, StepView};
    struct Record(Vec<(f64, f64)>);
    impl Observer for Record {
        fn observe(&mut self, s: &StepView<'_>) -> Flow {
            if !s.substep {
                self.0.push((s.t_us, s.contact_force_kn(s.grains() - 1)));
            }
            Flow::Continue
        }
    }
    let spec = hertzchain_design::scene_of_radii(design, &e.radii_mm, &e.materials)?.chain;
    let cfg = hertzchain_study::RunConfig {
        method: design.config().method,
        t_end_us: design.config().t_end_us,
        until: hertzchain_study::Until::TEnd,
        ..Default::default()
    };
    let mut rec = Record(Vec::new());
    hertzchain_study::run_observed(&spec, &cfg, &mut rec)?;
    Ok(rec.0)
}

fn omega_of(design: &Design) -> f64 {
    hertzchain_study::scene::Scene::parse(&design.config().base).map_or(0.0, |s| s.chain.omega)
}

fn masses(design: &Design, e: &Evaluation) -> Option<Vec<f64>> {
    let (tree, _, _) = design.scene_tree(&e.x).ok()?;
    let chain = tree.into_scene().ok()?.chain.build().ok()?;
    Some(chain.mass_mg().to_vec())
}

fn report(
    design: &Design,
    a: &OptimizeArgs,
    found: &hertzchain_design::Found,
    taper: Option<&(f64, Evaluation)>,
    wall: f64,
) -> Result<String> {
    let cfg = design.config();
    let best = &found.best;
    let mut md = String::new();
    writeln!(md, "# Design search\n")?;
    writeln!(
        md,
        "`hertzchain optimize --scene {} --vary {} --objective {}{}{} --evaluations {} --optimizer {} --particles {} --restarts {} --seed {}`\n",
        a.scene.display(),
        a.vary.join(","),
        cfg.objective.text(),
        match cfg.constraint {
            Constraint::MassMg(m) => format!(" --mass-mg {m}"),
            Constraint::LengthMm(l) => format!(" --length-mm {l}"),
            Constraint::None => String::new(),
        },
        a.robust.iter().map(|r| format!(" --robust {r}")).collect::<String>(),
        cfg.evaluations,
        cfg.optimizer.name(),
        cfg.particles,
        cfg.restarts,
        cfg.seed
    )?;
    writeln!(
        md,
        "{} evaluations ({} repeated proposals answered from the history or the checkpoint), {} conditions each, {:.1} s on this machine; \
         {} failed or infeasible; this run's {} chains: {} in SIMD lanes, {} on their own, {} rerun on their \
         own after a lane met a contact that may slide. {}; {}.\n",
        found.history.len(),
        found.reused,
        design.conditions().len(),
        wall,
        found.history.iter().filter(|e| !e.status.is_ok()).count(),
        found.paths.total(),
        found.paths.lanes,
        found.paths.scalar,
        found.paths.rerun,
        match cfg.optimizer {
            hertzchain_design::Optimizer::Swarm =>
                format!("Particle swarm (argmin), {} swarms of {}", cfg.restarts, cfg.particles),
            hertzchain_design::Optimizer::Cmaes => format!(
                "CMA-ES, {} restarts of {} samples per generation",
                cfg.restarts,
                hertzchain_design::cmaes_population(design.parameter_names().len())
            ),
        },
        match cfg.method {
            hertzchain_integrate::Method::Rk45(s) => format!("RK45 at rtol {:e}", s.rtol),
            _ => "Verlet".to_string(),
        }
    )?;
    writeln!(
        md,
        "| design | objective | T_N | F_N | T_N max | F_N max | wall force max (kN) | mass (mg) | length (mm) | hard-sphere T_N |"
    )?;
    writeln!(md, "|---|---|---|---|---|---|---|---|---|---|")?;
    let omega = omega_of(design);
    let line = |name: &str, e: &Evaluation| -> String {
        let f = |v: Option<f64>| {
            v.map_or("—".to_string(), |v| {
                if v.abs() < 1e-3 {
                    format!("{v:.4e}")
                } else {
                    format!("{v:.6}")
                }
            })
        };
        let v = e.values.first().copied().unwrap_or([None; 5]);
        let hs = masses(design, e).and_then(|m| hertzchain_design::hard_sphere_t_n(&m, omega));
        format!(
            "| {name} | {} | {} | {} | {} | {} | {} | {:.4} | {:.4} | {} |",
            f(Some(e.objective)),
            f(v[0]),
            f(v[1]),
            f(v[2]),
            f(v[3]),
            f(v[4]),
            e.mass_mg,
            e.length_mm,
            f(hs)
        )
    };
    writeln!(md, "{}", line("optimum", best))?;
    if let Some((q, e)) = taper {
        writeln!(md, "{}", line(&format!("best uniform taper (q = {q:.4})"), e))?;
    }
    if design.conditions().len() > 1 {
        writeln!(
            md,
            "\n(The ratios and the wall force under the first condition; the objective is the worst over {} conditions.)",
            design.conditions().len()
        )?;
    }
    if let Some((_, e)) = taper {
        writeln!(
            md,
            "\nThe optimum's objective is {:.4} × the best uniform taper's ({:.1} % lower).",
            best.objective / e.objective,
            100.0 * (1.0 - best.objective / e.objective)
        )?;
    }
    if !best.radii_mm.is_empty() {
        let r = &best.radii_mm;
        let turns = r.windows(3).filter(|w| (w[1] - w[0]) * (w[2] - w[1]) < 0.0).count();
        writeln!(
            md,
            "\nRadii of the optimum (mm), grain 1 first: {}.\n\nThe radius sequence changes direction {turns} times \
             over {} grains ({}).",
            r.iter().map(|x| format!("{x:.4}")).collect::<Vec<_>>().join(", "),
            r.len(),
            if turns == 0 {
                "a monotone, graded chain"
            } else if turns * 3 >= r.len() {
                "alternating large and small grains: a decorated chain"
            } else {
                "graded with a few reversals"
            }
        )?;
        if !best.materials.is_empty() {
            writeln!(md, "\nMaterials of the optimum: {}.", best.materials.join(", "))?;
        }
        writeln!(md, "\n![the chains](best_chain.png)")?;
    }
    writeln!(md, "\n![convergence](convergence.png)")?;
    Ok(md)
}
