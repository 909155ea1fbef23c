//! `hertzchain sweep` and `hertzchain merge`: grids in parallel, checkpoints, shards.

use super::*;

#[derive(clap::Args, Debug)]
pub(crate) struct SweepArgs {
    /// Grains: `N`, `A..=B` or a list (shorthand of `--set chain.grains=…`;
    /// without --scene, N and q must be swept by one or the other).
    #[arg(long, value_name = "N|A..=B|LIST")]
    grains: Option<String>,
    /// Tapering q: `Q`, `START:STOP:STEP` (inclusive) or a list (shorthand
    /// of `--set chain.taper=…`; required without --scene).
    #[arg(long, value_name = "Q|START:STOP:STEP|LIST", allow_hyphen_values = true)]
    taper: Option<String>,
    /// Restitutive loss ω: `W`, `START:STOP:STEP` or a list (shorthand of
    /// `--set omega=…`) [default without --scene: 0, the last axis].
    #[arg(long, value_name = "W|START:STOP:STEP|LIST", allow_hyphen_values = true)]
    omega: Option<String>,
    /// The base scene every point starts from (a scene file without [run]);
    /// default the paper's tapered SiC chain struck at 10 m/s.
    #[arg(long, value_name = "FILE")]
    scene: Option<PathBuf>,
    /// Sweep a scene key: `KEY=VALUES`, KEY a dotted path of the scene file
    /// (`chain.taper`, `omega`, `impulse.velocity_mm_per_us`,
    /// `load.force_kn`, `disorder.seed`, …), VALUES as for --taper (or
    /// `A..=B` for integer keys). Repeat for a grid, the first outermost
    /// (after --grains, --taper, --omega).
    #[arg(long = "set", value_name = "KEY=VALUES", allow_hyphen_values = true)]
    set: Vec<String>,
    /// Inverse chains: the impulse enters the small end.
    #[arg(long)]
    inverse: bool,
    /// Integrator [default: rk45; verlet with --dt].
    #[arg(long, value_name = "NAME", value_parser = crate::method_parser())]
    integrator: Option<Method>,
    /// Verlet step, µs [default: the scene's default].
    #[arg(long, value_name = "US", allow_hyphen_values = true)]
    dt: Option<f64>,
    /// RK45 relative tolerance [default: 1e-9].
    #[arg(long, value_name = "R", allow_hyphen_values = true)]
    rtol: Option<f64>,
    /// RK45 absolute tolerance [default: rtol].
    #[arg(long, value_name = "A", allow_hyphen_values = true)]
    atol: Option<f64>,
    /// End time of each run, µs [default: 1000].
    #[arg(long, value_name = "US", default_value_t = 1000.0, allow_hyphen_values = true)]
    t_end: f64,
    /// Output folder.
    #[arg(long, value_name = "DIR", required_unless_present = "show_point")]
    out: Option<PathBuf>,
    /// Print the full scene (TOML, with the sweep's [run]) of point INDEX
    /// (results.csv row INDEX + 1, from 0) of the sweep in DIR, to rerun it
    /// with `run --scene`; nothing is computed.
    #[arg(long, num_args = 2, value_names = ["DIR", "INDEX"], conflicts_with_all = ["grains", "taper", "omega", "scene", "set", "out"])]
    show_point: Option<Vec<String>>,
    /// Continue the same sweep found in --out, computing only missing points.
    #[arg(long)]
    resume: bool,
    /// Start over even if --out holds a sweep.
    #[arg(long, conflicts_with = "resume")]
    force: bool,
    /// Run only shard K of M (points with index mod M = K), 0 ≤ K < M.
    #[arg(long, value_name = "K/M")]
    shard: Option<String>,
    /// Worker threads [default: all cores].
    #[arg(long, value_name = "N")]
    pub(crate) threads: Option<usize>,
    /// Verlet sweeps: step 8 chains at once in SIMD lanes on this kernel
    /// (auto: the widest this CPU runs), or one chain at a time (scalar).
    /// Results are bit-identical on all but avx512-fast.
    #[arg(long, value_enum, default_value = "auto")]
    kernel: KernelArg,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

#[derive(clap::Args, Debug)]
pub(crate) struct MergeArgs {
    /// Shard folders of one sweep.
    #[arg(required = true, value_name = "DIR")]
    dirs: Vec<PathBuf>,
    /// Output folder.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
}

#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub(crate) enum KernelArg {
    Auto,
    Scalar,
    Portable,
    Avx2,
    Avx512,
    /// AVX-512F with approximate square roots refined by Newton steps:
    /// faster, not bit-identical (paper grid: T_N to 1e-14, F_N to 2.5e-6).
    Avx512Fast,
}

impl KernelArg {
    pub(crate) fn lanes(self) -> Result<Option<LaneKernel>> {
        let k = match self {
            KernelArg::Auto => return Ok(Some(LaneKernel::detect())),
            KernelArg::Scalar => return Ok(None),
            KernelArg::Portable => LaneKernel::Portable,
            KernelArg::Avx2 => LaneKernel::Avx2,
            KernelArg::Avx512 => LaneKernel::Avx512,
            KernelArg::Avx512Fast => LaneKernel::Avx512Fast,
        };
        if !k.available() {
            bail!(
                "--kernel {}: this CPU does not support it (the widest it runs is {}; use auto)",
                k.name(),
                LaneKernel::detect().name()
            );
        }
        Ok(Some(k))
    }
}

/// Build facts for metadata.json.
pub(crate) fn build_info() -> serde_json::Value {
    let git = Some(env!("HERTZCHAIN_GIT_COMMIT")).filter(|c| !c.is_empty());
    serde_json::json!({
        "hertzchain_version": env!("CARGO_PKG_VERSION"),
        "rustc": env!("HERTZCHAIN_RUSTC_VERSION"),
        "git_commit": git,
    })
}

/// Integer-valued scene keys (by their last part), swept as integers when
/// the base scene does not say.
const INTEGER_KEYS: [&str; 4] = ["grains", "repeat", "seed", "max_steps"];

/// The sweep the flags describe: the base scene, then the axes of
/// --grains/--taper/--omega and of each --set in order.
fn sweep_config(a: &SweepArgs, method: Method) -> Result<hertzchain_study::sweep::SweepConfig> {
    use hertzchain_study::sweep::{Axis, AxisValues, SweepConfig};
    if a.inverse && a.scene.is_some() {
        bail!("--inverse with --scene: say kind = \"inverse\" in the scene's [chain]");
    }
    let scene = match &a.scene {
        None => SweepConfig::paper(vec![], vec![], vec![], a.inverse, method, a.t_end).scene,
        Some(path) => std::fs::read_to_string(path).with_context(|| format!("read {}", path.display()))?,
    };
    let mut config = SweepConfig {
        scene,
        axes: Vec::new(),
        method,
        t_end_us: a.t_end,
        ensemble: false,
        extrapolate: false,
    };
    if let Some(g) = &a.grains {
        config.axes.push(Axis::new(
            "grains",
            AxisValues::Int(parse_grains(g)?.iter().map(|&n| n as i64).collect()),
        ));
    }
    for (key, v) in [("taper", &a.taper), ("omega", &a.omega)] {
        if let Some(v) = v {
            config.axes.push(Axis::new(key, AxisValues::Real(parse_axis(key, v)?)));
        }
    }
    let doc = hertzchain_study::scene::SceneDoc::parse(&config.scene).map_err(|e| match &a.scene {
        Some(p) => anyhow::anyhow!("{}: {e}", p.display()),
        None => e.into(),
    })?;
    for set in &a.set {
        let Some((key, values)) = set.split_once('=') else {
            bail!("--set {set}: give KEY=VALUES, e.g. --set chain.taper=0:0.1:0.01 or --set load.force_kn=0.01,0.1");
        };
        let key = key.trim();
        let last = key.rsplit('.').next().unwrap_or(key);
        let integer = match doc.get_str(key) {
            Some(v) => v.is_integer(),
            None => INTEGER_KEYS.contains(&last),
        };
        let values = if integer {
            AxisValues::Int(
                parse_grains(values)
                    .with_context(|| format!("--set {set}: {key} takes integers"))?
                    .iter()
                    .map(|&n| n as i64)
                    .collect(),
            )
        } else {
            AxisValues::Real(parse_axis(key, values).with_context(|| format!("--set {set}"))?)
        };
        config.axes.push(Axis::new(key, values));
    }
    if a.scene.is_none() {
        // The paper's chain: N and q must be swept (the base scene's are
        // placeholders); ω is 0 unless swept.
        for key in ["grains", "taper"] {
            if config.axis(key).is_none() {
                bail!("give --{key} (or --set chain.{key}=…), or a base scene with --scene");
            }
        }
        if config.axis("omega").is_none() {
            config.axes.push(Axis::new("omega", AxisValues::Real(vec![0.0])));
        }
    }
    config.expand_ensemble()?;
    config.validate()?;
    Ok(config)
}

pub(crate) fn sweep_command(a: &SweepArgs) -> Result<()> {
    use hertzchain_study::sweep::{Shard, SweepOptions, run_sweep};
    if let Some([dir, index]) = a.show_point.as_deref() {
        let ckpt = hertzchain_study::sweep::load_results(std::path::Path::new(dir))?;
        let n = ckpt.config.len();
        let i: usize = index
            .parse()
            .ok()
            .filter(|&i| i < n)
            .with_context(|| format!("--show-point {dir} {index}: give a point index from 0 to {}", n - 1))?;
        println!("# point {i} of the sweep in {dir}: {}", ckpt.config.describe(i));
        let extrapolated = ckpt.results[i]
            .as_ref()
            .is_some_and(|r| r.integration == Some(hertzchain_study::sweep::PointIntegration::Extrapolated));
        print!("{}", ckpt.config.scene_text_as(i, extrapolated)?);
        return Ok(());
    }
    let out = a.out.clone().context("give --out DIR")?;
    let method = method_from_flags(a.integrator, a.dt, a.rtol, a.atol)?;
    if matches!(method, Method::VerletPlain { .. }) {
        bail!("--integrator verlet-plain is for single runs and comparisons; sweeps use verlet or rk45");
    }
    let mut config = sweep_config(a, method)?;
    // An ensemble left to the default integrator is extrapolated where an
    // ensemble run would be, so that `sweep` gives `run`'s numbers.
    config.extrapolate =
        config.ensemble && a.integrator.is_none() && a.dt.is_none() && a.rtol.is_none() && a.atol.is_none();
    let shard = match &a.shard {
        Some(s) => Shard::parse(s)?,
        None => Shard::ALL,
    };
    // (The pool of `--threads N` was started with the process.)
    if a.threads == Some(0) {
        bail!("--threads 0: give at least one thread");
    }
    let opts = SweepOptions {
        out: out.clone(),
        resume: a.resume,
        force: a.force,
        shard,
        checkpoint_every: std::time::Duration::from_millis(200),
        lanes: a.kernel.lanes()?,
        interrupt: None,
        threads: None,
    };
    let mut info = build_info();
    info["lane_kernel"] = match (opts.lanes, &config.method) {
        (Some(k), Method::Verlet { .. }) => k.name().into(),
        (Some(k), _) if config.extrapolate => k.name().into(),
        _ => "none".into(),
    };
    let bar = if a.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        let b = indicatif::ProgressBar::new(0);
        b.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} points  {per_sec}  ETA {eta}")
                .expect("valid template"),
        );
        b
    };
    let s = run_sweep(&config, &opts, info, |done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    })?;
    bar.finish_and_clear();
    if !a.quiet {
        // (Which path the points took, where any ran in the lanes.)
        let p = s.paths;
        let paths = if p.lanes + p.rerun > 0 {
            format!(
                " ({} in SIMD lanes, {} on their own, {} rerun on their own after a lane met a contact that may slide)",
                p.lanes, p.scalar, p.rerun
            )
        } else {
            String::new()
        };
        // (An ensemble left to the default integrator: how its realisations ran.)
        let how = match s.extrapolated {
            Some((x, 0)) => format!(", {x} of the folder's points extrapolated"),
            Some((x, f)) => {
                format!(", {x} of the folder's points extrapolated ({f} fell back to RK45: see results.csv)")
            }
            None => String::new(),
        };
        eprintln!(
            "{} points computed{paths}, {} reused from the checkpoint, {} failed{how}, {:.2} s; wrote {}",
            s.computed,
            s.reused,
            s.failed,
            s.wall_s,
            out.join("results.csv").display()
        );
    }
    let total = s.computed + s.reused;
    if total > 0 && s.failed == total {
        bail!(
            "every point of the sweep failed ({total} of {total}); the status column of {} says why",
            out.join("results.csv").display()
        );
    }
    if s.failed > 0 {
        eprintln!(
            "warning: {} of {total} points failed (status column of {})",
            s.failed,
            out.join("results.csv").display()
        );
    }
    Ok(())
}

pub(crate) fn merge_command(a: &MergeArgs) -> Result<()> {
    let n = hertzchain_study::sweep::merge(&a.dirs, &a.out, build_info())?;
    eprintln!("merged {} folders, {n} points, into {}", a.dirs.len(), a.out.display());
    Ok(())
}
