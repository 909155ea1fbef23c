//! `hertzchain sweep` and `hertzchain merge`: grids in parallel, checkpoints, shards.

use super::*;

#[derive(clap::Args, Debug)]
pub(crate) struct SweepArgs {
    /// Grains: `N`, `A..=B` or a list.
    #[arg(long, value_name = "N|A..=B|LIST")]
    grains: String,
    /// Tapering q: `Q`, `START:STOP:STEP` (inclusive) or a list.
    #[arg(long, value_name = "Q|START:STOP:STEP|LIST", allow_hyphen_values = true)]
    taper: String,
    /// Restitutive loss ω: `W`, `START:STOP:STEP` or a list [default: 0].
    #[arg(
        long,
        value_name = "W|START:STOP:STEP|LIST",
        default_value = "0",
        allow_hyphen_values = true
    )]
    omega: String,
    /// Inverse chains: the impulse enters the small end.
    #[arg(long)]
    inverse: bool,
    /// Integrator [default: rk45; verlet with --dt].
    #[arg(long, value_enum)]
    integrator: Option<IntegratorArg>,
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
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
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
    threads: Option<usize>,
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
    fn lanes(self) -> Result<Option<LaneKernel>> {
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
    let git = std::process::Command::new("git")
        .args(["rev-parse", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string());
    serde_json::json!({
        "hertzchain_version": env!("CARGO_PKG_VERSION"),
        "rustc": env!("HERTZCHAIN_RUSTC_VERSION"),
        "git_commit": git,
    })
}

pub(crate) fn sweep_command(a: &SweepArgs) -> Result<()> {
    use hertzchain_study::sweep::{Shard, SweepConfig, SweepMethod, SweepOptions, run_sweep};
    let default_integrator = if a.dt.is_some() {
        IntegratorArg::Verlet
    } else {
        IntegratorArg::Rk45
    };
    let method = match choose_method(a.integrator.unwrap_or(default_integrator), a.dt, a.rtol, a.atol)? {
        Method::Rk45(s) => SweepMethod::Rk45 {
            rtol: s.rtol,
            atol: s.atol,
        },
        Method::VerletPlain { .. } => {
            bail!("--integrator verlet-plain is for single runs and comparisons; sweeps use verlet or rk45")
        }
        _ => SweepMethod::Verlet { dt_us: a.dt },
    };
    let config = SweepConfig {
        grains: parse_grains(&a.grains)?,
        taper: parse_axis("taper", &a.taper)?,
        omega: parse_axis("omega", &a.omega)?,
        inverse: a.inverse,
        method,
        t_end_us: a.t_end,
    };
    let shard = match &a.shard {
        Some(s) => Shard::parse(s)?,
        None => Shard::ALL,
    };
    if let Some(t) = a.threads {
        if t == 0 {
            bail!("--threads 0: give at least one thread");
        }
        rayon::ThreadPoolBuilder::new().num_threads(t).build_global()?;
    }
    let opts = SweepOptions {
        out: a.out.clone(),
        resume: a.resume,
        force: a.force,
        shard,
        checkpoint_every: std::time::Duration::from_millis(200),
        lanes: a.kernel.lanes()?,
    };
    let mut info = build_info();
    info["lane_kernel"] = match (opts.lanes, &config.method) {
        (Some(k), SweepMethod::Verlet { .. }) => k.name().into(),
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
        eprintln!(
            "{} points computed, {} reused from the checkpoint, {} failed, {:.2} s; wrote {}",
            s.computed,
            s.reused,
            s.failed,
            s.wall_s,
            a.out.join("results.csv").display()
        );
    }
    let total = s.computed + s.reused;
    if total > 0 && s.failed == total {
        bail!(
            "every point of the sweep failed ({total} of {total}); the status column of {} says why",
            a.out.join("results.csv").display()
        );
    }
    if s.failed > 0 {
        eprintln!(
            "warning: {} of {total} points failed (status column of {})",
            s.failed,
            a.out.join("results.csv").display()
        );
    }
    Ok(())
}

pub(crate) fn merge_command(a: &MergeArgs) -> Result<()> {
    let n = hertzchain_study::sweep::merge(&a.dirs, &a.out, build_info())?;
    eprintln!("merged {} folders, {n} points, into {}", a.dirs.len(), a.out.display());
    Ok(())
}
