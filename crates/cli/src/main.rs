//! `hertzchain`: simulate impulses in chains of elastic spheres.
mod axes;
mod plot;
mod watch;

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use axes::{parse_axis, parse_grains, parse_numbers_out};
use clap::{ArgGroup, Parser, Subcommand, ValueEnum};
use hertzchain_core::{ChainSpec, End, Initial, Material, Shape, units};
use hertzchain_integrate::{LaneKernel, Method, Rk45Settings};
use hertzchain_study::scene::Scene;
use hertzchain_study::{RunOutcome, SeriesSpec, Until};

#[derive(Parser, Debug)]
#[command(
    name = "hertzchain",
    version,
    about = "Impulses through chains of elastic (Hertz) spheres: T_N, F_N, time series",
    long_about = "Simulates an impulse travelling through a chain of elastic spheres between \
                  rigid walls (Hertz contacts F = k δ^{3/2}, restitutive loss ω of Doney & Sen \
                  2005, Eq. 5) and reports the transmitted kinetic-energy and force ratios. \
                  Units: mm, µs, mg, kN, J."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run one chain and report T_N, F_N and their peak times.
    Run(Box<RunArgs>),
    /// Hard-sphere T_N of Doney & Sen Eqs. (12) and (15) (and the inverse
    /// chain) over a grid of N, q and E_L.
    Hardsphere(HardsphereArgs),
    /// Work–precision benchmark of the integrators: CSV, Markdown table and
    /// a PNG diagram in --out.
    Bench(BenchArgs),
    /// Sweep a grid of (N, q, ω) in parallel into a folder: results.csv,
    /// metadata.json and a checkpoint; resumable (--resume) and shardable.
    Sweep(Box<SweepArgs>),
    /// Join the folders of a sharded sweep into one.
    Merge(MergeArgs),
    /// Draw figures.
    #[command(subcommand)]
    Plot(PlotCommand),
    /// Fit the Weibull law of Eqs. (16)–(17) to a sweep at one N.
    Fit(FitArgs),
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum FitForm {
    /// Eq. (17): B and D quartic in q (percent), C = 3/2, E = 1.
    Paper,
    /// Eq. (16) with constant B, D, C = 3/2, E = 1.
    Weibull,
    /// Eq. (16) with C and E fitted too.
    Free,
}

#[derive(clap::Args, Debug)]
struct FitArgs {
    /// A sweep folder.
    #[arg(long, value_name = "DIR")]
    input: PathBuf,
    /// The N to fit.
    #[arg(long, value_name = "N", default_value_t = 20)]
    grains: usize,
    /// The form.
    #[arg(long, value_enum, default_value_t = FitForm::Paper)]
    form: FitForm,
    /// Instead: one law over every N in the sweep (Eq. 16 with ln A, B, D
    /// polynomials in N of this degree), compared with per-N Weibull fits.
    #[arg(long, value_name = "DEGREE")]
    over_n: Option<usize>,
    /// Also draw the simulation, the fit and their difference (Fig. 10).
    #[arg(long, value_name = "FILE.png")]
    plot: Option<PathBuf>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Table)]
    format: Format,
}

#[derive(Subcommand, Debug)]
enum PlotCommand {
    /// T_N(N, q) and F_N(N, q) heatmaps of a sweep, one row per ω (Figs. 6–7).
    Phase {
        /// A sweep folder.
        #[arg(long, value_name = "DIR")]
        input: PathBuf,
        /// PNG to write.
        #[arg(long, value_name = "FILE.png")]
        out: PathBuf,
    },
    /// The chain's grains between its walls (Fig. 1).
    Chain {
        /// Grains N.
        #[arg(long, default_value_t = 10)]
        grains: usize,
        /// Tapering q.
        #[arg(long, default_value_t = 0.08, allow_hyphen_values = true)]
        taper: f64,
        /// Inverse chain.
        #[arg(long)]
        inverse: bool,
        /// PNG to write.
        #[arg(long, value_name = "FILE.png")]
        out: PathBuf,
    },
    /// A `run --series` CSV against time, one panel per column (Figs. 2–5).
    Series {
        /// The series CSV.
        #[arg(long, value_name = "FILE.csv")]
        input: PathBuf,
        /// Columns to draw [default: every kinetic-energy column].
        #[arg(long, value_name = "LIST")]
        columns: Option<String>,
        /// PNG to write.
        #[arg(long, value_name = "FILE.png")]
        out: PathBuf,
    },
}

#[derive(clap::Args, Debug)]
struct SweepArgs {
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
struct MergeArgs {
    /// Shard folders of one sweep.
    #[arg(required = true, value_name = "DIR")]
    dirs: Vec<PathBuf>,
    /// Output folder.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
}

#[derive(clap::Args, Debug)]
struct BenchArgs {
    /// Output folder.
    #[arg(long, value_name = "DIR", default_value = "data/bench")]
    out: PathBuf,
    /// A few settings per integrator and short timing loops.
    #[arg(long)]
    quick: bool,
}

#[derive(clap::Args, Debug)]
struct HardsphereArgs {
    /// Grains: `N`, `A..=B` or a list `3,5,10`.
    #[arg(long, value_name = "N|A..=B|LIST", default_value = "20")]
    grains: String,
    /// Tapering q: `Q`, `START:STOP:STEP` (inclusive) or a list.
    #[arg(
        long,
        value_name = "Q|START:STOP:STEP|LIST",
        default_value = "0.1",
        allow_hyphen_values = true
    )]
    taper: String,
    /// Loss E_L of Eq. (15) (E_L = (1 ∓ q)³ (1 − e)): `E`, `START:STOP:STEP` or a list.
    #[arg(
        long,
        value_name = "E_L|START:STOP:STEP|LIST",
        default_value = "0",
        allow_hyphen_values = true
    )]
    loss: String,
    /// Inverse chain: the impulse enters the small end, r_{i+1} = (1 + q) r_i.
    #[arg(long)]
    inverse: bool,
    /// Output format (one point: a JSON object; a grid: a JSON array).
    #[arg(long, value_enum, default_value_t = GridFormat::Json)]
    format: GridFormat,
    /// Also draw T_N(N, q) heatmaps, one per E_L (Figs. 8–9).
    #[arg(long, value_name = "FILE.png")]
    plot: Option<PathBuf>,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum GridFormat {
    Json,
    Csv,
}

fn hardsphere_command(a: &HardsphereArgs) -> Result<()> {
    let grains = parse_grains(&a.grains)?;
    let tapers = parse_axis("taper", &a.taper)?;
    let losses = parse_axis("loss", &a.loss)?;
    let mut rows = Vec::new();
    let mut plain = Vec::new();
    for &n in &grains {
        for &q in &tapers {
            for &e_l in &losses {
                let t_n = if a.inverse {
                    hertzchain_hardsphere::inverse(n, q, e_l)?
                } else {
                    hertzchain_hardsphere::eq15(n, q, e_l)?
                };
                plain.push((n, q, e_l, t_n));
                rows.push(serde_json::json!({
                    "grains": n, "taper": q, "loss": e_l, "inverse": a.inverse, "t_n": t_n,
                    "model": if e_l == 0.0 { "eq12" } else { "eq15" },
                }));
            }
        }
    }
    if let Some(png) = &a.plot {
        plot::hardsphere(&plain, a.inverse, png)?;
    }
    match a.format {
        GridFormat::Json if rows.len() == 1 => println!("{}", serde_json::to_string_pretty(&rows[0])?),
        GridFormat::Json => println!("{}", serde_json::to_string_pretty(&rows)?),
        GridFormat::Csv => {
            println!("grains,taper,loss,inverse,t_n");
            for r in &rows {
                println!(
                    "{},{},{},{},{}",
                    r["grains"], r["taper"], r["loss"], r["inverse"], r["t_n"]
                );
            }
        }
    }
    Ok(())
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum Format {
    Table,
    Json,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum UntilArg {
    /// First peaks if only ratios are asked for, t-end with --series.
    Auto,
    /// Stop as soon as T_out, F_in and F_out are known.
    FirstPeaks,
    /// Run to --t-end.
    TEnd,
}

/// Default RK45 tolerance ([`Rk45Settings::DEFAULT_RTOL`]).
const DEFAULT_RTOL: f64 = Rk45Settings::DEFAULT_RTOL;

#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
enum IntegratorArg {
    /// Velocity Verlet, second order at ω > 0 (blended loss switch).
    Verlet,
    /// Velocity Verlet with one loss branch per step: the paper's scheme,
    /// first order at ω > 0 (for comparison).
    VerletPlain,
    /// Adaptive Dormand–Prince 5(4) with event location.
    Rk45,
}

#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
enum KernelArg {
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

#[derive(Clone, Copy, Debug, ValueEnum)]
enum EndArg {
    Wall,
    Free,
}

#[derive(clap::Args, Debug)]
#[command(group(ArgGroup::new("chain_flags").multiple(true)
    .args(["grains", "taper", "omega", "inverse", "radius", "density", "d_coef",
           "youngs_modulus", "poisson", "velocity", "left", "right", "exponent", "stiffness"])))]
struct RunArgs {
    /// Number of grains N [default: 20].
    #[arg(long, value_name = "N")]
    grains: Option<usize>,
    /// Tapering q: r_{i+1} = (1 − q) r_i (with --inverse, (1 + q) r_i) [default: 0.1].
    #[arg(long, value_name = "Q", allow_hyphen_values = true)]
    taper: Option<f64>,
    /// Restitutive loss ω: unloading force = (1 − ω) × loading force [default: 0.05].
    #[arg(long, value_name = "W", allow_hyphen_values = true)]
    omega: Option<f64>,
    /// Inverse chain: the impulse enters the small end, r_{i+1} = (1 + q) r_i.
    #[arg(long)]
    inverse: bool,
    /// Radius of grain 1 (the struck grain), mm [default: 5].
    #[arg(long, value_name = "MM", allow_hyphen_values = true)]
    radius: Option<f64>,
    /// Density, mg/mm³ [default: 3.2, SiC].
    #[arg(long, value_name = "MG_PER_MM3", allow_hyphen_values = true)]
    density: Option<f64>,
    /// Elastic constant D = (3/2)(1 − σ²)/E, mm²/kN [default: 0.003266, SiC].
    #[arg(long, value_name = "MM2_PER_KN", allow_hyphen_values = true, conflicts_with_all = ["youngs_modulus", "poisson"])]
    d_coef: Option<f64>,
    /// Young's modulus E, GPa (with --poisson, instead of --d-coef).
    #[arg(long, value_name = "GPA", requires = "poisson", allow_hyphen_values = true)]
    youngs_modulus: Option<f64>,
    /// Poisson ratio σ, −1 < σ < 0.5 (with --youngs-modulus).
    #[arg(long, value_name = "SIGMA", requires = "youngs_modulus", allow_hyphen_values = true)]
    poisson: Option<f64>,
    /// Velocity of grain 1 into the chain, mm/µs [default: 0.01 = 10 m/s].
    #[arg(long, value_name = "MM_PER_US", allow_hyphen_values = true)]
    velocity: Option<f64>,
    /// Exponent n of the contact law F = k δ^n, 1 ≤ n ≤ 10 [default: 1.5, Hertz].
    #[arg(long, value_name = "N", allow_hyphen_values = true)]
    exponent: Option<f64>,
    /// One prefactor k of F = k δ^n for every contact, kN/mm^n [default: the
    /// Hertz form √R_eff / D per contact].
    #[arg(long, value_name = "KN_PER_MM_N", allow_hyphen_values = true)]
    stiffness: Option<f64>,
    /// What bounds the chain before grain 1 [default: wall].
    #[arg(long, value_enum)]
    left: Option<EndArg>,
    /// What bounds the chain after grain N [default: wall].
    #[arg(long, value_enum)]
    right: Option<EndArg>,
    /// A TOML scene file describing the chain (instead of the chain flags).
    #[arg(long, value_name = "FILE", conflicts_with = "chain_flags")]
    scene: Option<PathBuf>,

    /// Integrator: the adaptive RK45 reference with event location, or
    /// fixed-step velocity Verlet [default: rk45; verlet with --series or --dt].
    #[arg(long, value_enum)]
    integrator: Option<IntegratorArg>,
    /// RK45 relative tolerance, 1e-14…1e-2 [default: 1e-9].
    #[arg(long, value_name = "R", allow_hyphen_values = true)]
    rtol: Option<f64>,
    /// RK45 absolute tolerance, relative to the scene's displacement and
    /// velocity scales [default: rtol].
    #[arg(long, value_name = "A", allow_hyphen_values = true)]
    atol: Option<f64>,
    /// Verlet time step, µs [default: shortest binary Hertz contact time / 1000].
    #[arg(long, value_name = "US", allow_hyphen_values = true)]
    dt: Option<f64>,
    /// End time, µs [default: 1000].
    #[arg(long, value_name = "US", allow_hyphen_values = true)]
    t_end: Option<f64>,
    /// When to stop [default: auto].
    #[arg(long, value_enum)]
    until: Option<UntilArg>,
    /// Rerun at half the step (Verlet) or a 100× tighter tolerance (RK45) and
    /// report the estimated error of T_N and F_N (`t_n_err`, `f_n_err`).
    #[arg(long)]
    estimate_error: bool,
    /// Also report total energy and the energy dissipated.
    #[arg(long)]
    energy: bool,
    /// Write a time series CSV of the --grains-out grains.
    #[arg(long, value_name = "FILE.csv")]
    series: Option<PathBuf>,
    /// Write every K-th step to the series.
    #[arg(long, value_name = "K", default_value_t = 100, requires = "series")]
    every: u64,
    /// Grains in the series, numbered from 1; `N` means the last grain.
    #[arg(long, value_name = "LIST", default_value = "1,N", requires = "series")]
    grains_out: String,
    /// Contacts in the series (overlap, rate, applied force, mode): 0 is the
    /// left end, j joins grains j and j + 1, `N` the right end.
    #[arg(long, value_name = "LIST", requires = "series")]
    contacts_out: Option<String>,
    /// With --integrator rk45: write the series from the dense output every
    /// this many µs (RK45 steps are not uniform).
    #[arg(long, value_name = "US", requires = "series", allow_hyphen_values = true)]
    sample_us: Option<f64>,
    /// Stop cleanly after K steps (stop reason `max-steps`), reporting what
    /// was measured.
    #[arg(long, value_name = "K")]
    max_steps: Option<u64>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Table)]
    format: Format,
}

fn chain_from_flags(a: &RunArgs) -> Result<ChainSpec> {
    let grains = a.grains.unwrap_or(20);
    let taper = a.taper.unwrap_or(0.1);
    let radius_mm = a.radius.unwrap_or(units::PAPER_RADIUS_MM);
    let density = a.density.unwrap_or(units::SIC_DENSITY_MG_PER_MM3);
    let material = match (a.d_coef, a.youngs_modulus, a.poisson) {
        (_, Some(e), Some(s)) => Material::from_moduli(density, e, s)?,
        (d, _, _) => Material::new(density, d.unwrap_or(units::SIC_D_COEF_MM2_PER_KN))?,
    };
    let shape = if a.inverse {
        Shape::Inverse {
            grains,
            taper,
            radius_mm,
        }
    } else {
        Shape::Tapered {
            grains,
            taper,
            radius_mm,
        }
    };
    let end = |e: Option<EndArg>| match e {
        None | Some(EndArg::Wall) => End::Wall { material },
        Some(EndArg::Free) => End::Free,
    };
    Ok(ChainSpec {
        shape,
        material,
        grain_materials: None,
        left: end(a.left),
        right: end(a.right),
        omega: a.omega.unwrap_or(0.05),
        initial: Initial::Struck {
            velocity_mm_per_us: a.velocity.unwrap_or(units::PAPER_VELOCITY_MM_PER_US),
        },
        gaps_mm: None,
        contact: hertzchain_core::ContactSpec {
            exponent: a.exponent.unwrap_or(1.5),
            stiffness_kn_per_mm_n: a.stiffness,
        },
        disorder: None,
    })
}

/// The integrator from `--integrator`, `--dt`, `--rtol`, `--atol`; a flag
/// that belongs to the other integrator is an error.
fn choose_method(integrator: IntegratorArg, dt: Option<f64>, rtol: Option<f64>, atol: Option<f64>) -> Result<Method> {
    Ok(match integrator {
        IntegratorArg::Verlet => {
            if rtol.is_some() || atol.is_some() {
                bail!("--rtol and --atol set the RK45 tolerances; add --integrator rk45 (Verlet takes --dt)");
            }
            Method::Verlet { dt_us: dt }
        }
        IntegratorArg::VerletPlain => {
            if rtol.is_some() || atol.is_some() {
                bail!("--rtol and --atol set the RK45 tolerances; add --integrator rk45 (Verlet takes --dt)");
            }
            Method::VerletPlain { dt_us: dt }
        }
        IntegratorArg::Rk45 => {
            if dt.is_some() {
                bail!("--dt sets the Verlet step; the RK45 integrator adapts its step to --rtol/--atol");
            }
            let rtol = rtol.unwrap_or(DEFAULT_RTOL);
            Method::Rk45(Rk45Settings::new(rtol, atol.unwrap_or(rtol)))
        }
    })
}

fn run_command(a: &RunArgs) -> Result<()> {
    let (spec, file_run, ensemble) = match &a.scene {
        Some(path) => {
            let s = Scene::load(path)?;
            (s.chain, s.run, s.ensemble)
        }
        None => (chain_from_flags(a)?, Default::default(), None),
    };
    let n = spec.grains();
    let series = match &a.series {
        Some(path) => Some(SeriesSpec {
            path: path.clone(),
            every: a.every,
            grains: parse_numbers_out("grains-out", "grain", &a.grains_out, 1, n)?,
            contacts: match &a.contacts_out {
                Some(list) => parse_numbers_out("contacts-out", "contact", list, 0, n)?,
                None => Vec::new(),
            },
            sample_us: a.sample_us,
        }),
        None => None,
    };
    // The flags over the scene file's [run]; study turns the result into
    // a typed run (and holds the defaults).
    let flags = hertzchain_study::scene::RunDef {
        integrator: a.integrator.map(|i| match i {
            IntegratorArg::Verlet => hertzchain_study::Integrator::Verlet,
            IntegratorArg::VerletPlain => hertzchain_study::Integrator::VerletPlain,
            IntegratorArg::Rk45 => hertzchain_study::Integrator::Rk45,
        }),
        dt_us: a.dt,
        rtol: a.rtol,
        atol: a.atol,
        t_end_us: a.t_end,
        until: a.until.map(|u| match u {
            UntilArg::Auto => Until::Auto,
            UntilArg::FirstPeaks => Until::FirstPeaks,
            UntilArg::TEnd => Until::TEnd,
        }),
        max_steps: a.max_steps,
    };
    let cfg = file_run
        .overlay(&flags)
        .to_config(series, a.energy)
        .map_err(|e| match e {
            // The message already names the flag and what to do.
            hertzchain_study::Error::InvalidSetting { allowed, .. } => anyhow::anyhow!(allowed),
            e => e.into(),
        })?;
    if let Some(m) = ensemble {
        if cfg.series.is_some() || a.estimate_error {
            bail!("an ensemble ([disorder] ensemble = M) reports ratios: drop --series and --estimate-error");
        }
        let e = hertzchain_study::ensemble::run_ensemble(&spec, &cfg, m)?;
        match a.format {
            Format::Json => println!("{}", serde_json::to_string_pretty(&e)?),
            Format::Table => {
                println!("chain          {}", describe(&spec));
                println!(
                    "ensemble       {m} realisations (seeds {}…{}), {} failed",
                    e.realisations.first().map_or(0, |r| r.seed),
                    e.realisations.last().map_or(0, |r| r.seed),
                    e.failed
                );
                println!("               mean          sd            se            5 %           50 %          95 %");
                for (name, st) in [("T_N", e.t_n), ("F_N", e.f_n)] {
                    match st {
                        Some(s) => println!(
                            "{name:<14} {:<13} {:<13} {:<13} {:<13} {:<13} {:<13}",
                            sig9(s.mean),
                            sig9(s.sd),
                            sig9(s.se),
                            sig9(s.q05),
                            sig9(s.q50),
                            sig9(s.q95)
                        ),
                        None => println!("{name:<14} not found in any realisation"),
                    }
                }
            }
        }
        return Ok(());
    }
    // A long run says so before it starts and shows its progress.
    let long = match hertzchain_study::estimate_cost(&spec, &cfg) {
        Ok(e) if e.seconds > watch::LONG_RUN_S => {
            let early = cfg.series.is_none() && cfg.until != Until::TEnd;
            eprintln!("{}", watch::announce(&e, cfg.method.name(), early));
            true
        }
        _ => false,
    };
    let mut w = watch::RunWatch::new(cfg.t_end_us, long);
    let out = if a.estimate_error {
        hertzchain_study::run_with_error_estimate_observed(&spec, &cfg, &mut w)
    } else {
        hertzchain_study::run_observed(&spec, &cfg, &mut w)
    };
    w.finish();
    let out = out?;
    if out.stop_reason.halted() {
        match a.format {
            Format::Json => println!("{}", serde_json::to_string_pretty(&out)?),
            Format::Table => print_table(&spec, &out),
        }
        if out.stop_reason == hertzchain_study::Stop::Interrupted {
            return Err(Interrupted {
                t_us: out.stopped_at_us,
            }
            .into());
        }
        return Ok(());
    }
    // A run that only measures ratios must find them; one that writes a
    // series or runs to t_end reports what it found.
    let ratios_only = cfg.series.is_none() && cfg.until != Until::TEnd;
    let missing = [
        (out.t_out_j.is_none(), "the last grain's kinetic energy"),
        (out.f_in_kn.is_none(), "the contact force between grains 1 and 2"),
        (out.f_out_kn.is_none(), "the contact force between grains N−1 and N"),
    ];
    if ratios_only && let Some((_, what)) = missing.iter().find(|(m, _)| *m) {
        bail!(
            "{what} had no first peak (above the noise floor, 1e-6 of the input amplitude) before \
             t_end = {} µs; raise --t-end",
            cfg.t_end_us
        );
    }
    match a.format {
        Format::Json => println!("{}", serde_json::to_string_pretty(&out)?),
        Format::Table => print_table(&spec, &out),
    }
    Ok(())
}

/// A run stopped by Ctrl-C (exit status 130, after its partial results).
#[derive(Debug)]
struct Interrupted {
    t_us: f64,
}

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "interrupted at t = {:.4} µs: the results above are what was measured so far (a series is \
             complete to its last row)",
            self.t_us
        )
    }
}

impl std::error::Error for Interrupted {}

fn describe(spec: &ChainSpec) -> String {
    let shape = match &spec.shape {
        Shape::Tapered {
            grains,
            taper,
            radius_mm,
        } => format!("tapered, N = {grains}, q = {taper}, R1 = {radius_mm} mm"),
        Shape::Inverse {
            grains,
            taper,
            radius_mm,
        } => format!("inverse, N = {grains}, q = {taper}, R1 = {radius_mm} mm"),
        Shape::Monodisperse { grains, radius_mm } => {
            format!("monodisperse, N = {grains}, R = {radius_mm} mm")
        }
        Shape::Explicit { radii_mm } => format!("explicit, N = {}", radii_mm.len()),
        Shape::Pattern {
            unit_mm, repeat, taper, ..
        } => format!(
            "pattern, N = {}: {repeat} × a unit of {} (taper {taper} per unit)",
            spec.grains(),
            unit_mm.len()
        ),
    };
    let shape = match &spec.disorder {
        Some(d) => format!(
            "{shape}, disorder {:?} {} {} (seed {})",
            d.distribution,
            d.relative,
            if d.on_mass { "of the masses" } else { "of the radii" },
            d.seed
        ),
        None => shape,
    };
    let law = &spec.contact;
    if law.is_hertz() {
        format!("{shape}, ω = {}", spec.omega)
    } else {
        let k = law
            .stiffness_kn_per_mm_n
            .map_or("√R_eff / D".to_string(), |k| format!("{k} kN/mm^{}", law.exponent));
        format!("{shape}, ω = {}, F = k δ^{} (k = {k})", spec.omega, law.exponent)
    }
}

/// `x` with 9 significant digits: fixed point from 1e-3 to 1e7, else
/// scientific.
fn sig9(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || !x.is_finite() {
        format!("{x}")
    } else if (1e-3..1e7).contains(&a) {
        let decimals = (8 - a.log10().floor() as i32).max(0) as usize;
        format!("{x:.decimals$}")
    } else {
        format!("{x:.8e}")
    }
}

fn print_table(spec: &ChainSpec, o: &RunOutcome) {
    let f = |x: Option<f64>| x.map_or("not reached by t_end".to_string(), sig9);
    let t = |x: Option<f64>| x.map_or("—".to_string(), |x| format!("{x:.4}"));
    let flag = |x: Option<hertzchain_study::PeakFlag>| x.map_or(String::new(), |f| format!("   [{f}]"));
    println!("chain          {}", describe(spec));
    println!(
        "T_N            {}   (T_out = {} J at {} µs; T_in = {} J){}",
        f(o.t_n),
        f(o.t_out_j),
        t(o.t_out_time_us),
        sig9(o.t_in_j),
        flag(o.t_n_flag)
    );
    println!(
        "F_N            {}   (F_out = {} kN at {} µs; F_in = {} kN at {} µs){}",
        f(o.f_n),
        f(o.f_out_kn),
        t(o.f_out_time_us),
        f(o.f_in_kn),
        t(o.f_in_time_us),
        flag(o.f_n_flag)
    );
    if let (Some(fc), Some(fnc)) = (o.f_out_compression_kn, o.f_n_compression)
        && o.f_out_kn.is_some_and(|f| (f - fc).abs() > 1e-9 * fc)
    {
        println!(
            "F_N (δ max)    {}   (the contact's first compression maximum: {} kN at {} µs)",
            sig9(fnc),
            sig9(fc),
            t(o.f_out_compression_time_us)
        );
    }
    for (which, fl) in [("T_N", o.t_n_flag), ("F_N", o.f_n_flag)] {
        let note = match fl {
            Some(hertzchain_study::PeakFlag::NearNoise) => {
                "lies within 10× of the noise floor: a rattle of a tiny grain, sensitive to any change of the scene"
            }
            Some(hertzchain_study::PeakFlag::Unconfirmed) => {
                "is the largest value before t_end, not a confirmed peak (the signal had not fallen from it)"
            }
            Some(hertzchain_study::PeakFlag::SameContact) => {
                "is 1 by construction: with N = 2, grains 1–2 are both the struck and the last contact"
            }
            _ => continue,
        };
        println!("note           {which} {note}");
    }
    if let (Some(te), Some(fe)) = (o.t_n_err, o.f_n_err) {
        let how = match o.error_basis {
            Some(hertzchain_study::ErrorBasis::LooserBound) => {
                "an upper bound from a 100× looser rerun: rtol is at its floor"
            }
            _ => "from a refined rerun",
        };
        println!("error est.     T_N ± {te:.2e}, F_N ± {fe:.2e} ({how})");
    }
    println!(
        "integrator     {}, dt = {:.6e} µs, {} steps, stopped at {:.4} µs ({})",
        o.integrator, o.dt_us, o.steps, o.stopped_at_us, o.stop_reason
    );
    if let (Some(ev), Some(rej)) = (o.events, o.rejected_steps) {
        println!(
            "events         {ev} located ({} sliding-mode entries), {rej} rejected steps",
            o.slide_events.unwrap_or(0)
        );
    }
    if o.events.is_none()
        && let Some(held) = o.slide_events
        && held > 0
    {
        println!(
            "sliding        {held} held-contact entries (Verlet converges about first order in this mode; rk45 is the reference)"
        );
    }
    if let Some(e) = &o.energy {
        println!(
            "energy         E0 = {:.9} J, E_final = {:.9} J, dissipated = {:.9} J, max |E − E0| = {:.3e} J",
            e.energy_initial_j, e.energy_final_j, e.dissipated_j, e.energy_max_deviation_j
        );
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Run(a) => run_command(a),
        Command::Hardsphere(a) => hardsphere_command(a),
        Command::Bench(a) => bench_command(a),
        Command::Sweep(a) => sweep_command(a),
        Command::Merge(a) => merge_command(a),
        Command::Plot(PlotCommand::Phase { input, out }) => hertzchain_study::sweep::load_results(input)
            .map_err(anyhow::Error::from)
            .and_then(|c| plot::phase(&c, out)),
        Command::Plot(PlotCommand::Series { input, columns, out }) => plot::series(input, columns.as_deref(), out),
        Command::Fit(a) => fit_command(a),
        Command::Plot(PlotCommand::Chain {
            grains,
            taper,
            inverse,
            out,
        }) => {
            let spec = if *inverse {
                ChainSpec::doney_sen_inverse(*grains, *taper, 0.0)
            } else {
                ChainSpec::doney_sen_tapered(*grains, *taper, 0.0)
            };
            spec.radii_mm()
                .map_err(anyhow::Error::from)
                .and_then(|r| plot::chain(&r, out))
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.downcast_ref::<Interrupted>().is_some() => {
            eprintln!("{e}");
            ExitCode::from(130)
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn bench_command(a: &BenchArgs) -> Result<()> {
    use hertzchain_study::bench::{BenchSize, cheapest_meeting, work_precision};
    let size = if a.quick { BenchSize::Quick } else { BenchSize::Full };
    let points = work_precision(size, |p| {
        eprintln!(
            "{:<28} {:<6} {:<16} {:>10.3e} s  T_N {:.1e}  F_N {:.1e}",
            p.scene, p.integrator, p.setting, p.wall_s, p.t_n_rel_err, p.f_n_rel_err
        )
    })?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("create {}", a.out.display()))?;
    let csv_path = a.out.join("work_precision.csv");
    let mut w = csv::Writer::from_path(&csv_path).with_context(|| format!("write {}", csv_path.display()))?;
    for p in &points {
        w.serialize(p)?;
    }
    w.flush()?;
    let mut md = String::from(
        "# Work–precision of hertzchain's integrators\n\n\
         Generated by `cargo xtask bench` (`hertzchain bench`). Errors are relative to RK45 at \
         rtol = atol = 1e-13; wall time is the fastest of repeated runs, each stopping at the first \
         peaks (the paper's protocol runs to 1 ms). One machine, one run: compare ratios within it.\n\n\
         ![work-precision](work_precision.png)\n\n",
    );
    for (integrator, what) in [("verlet", "Verlet"), ("rk45", "RK45")] {
        match cheapest_meeting(&points, integrator, 1e-6) {
            Some((s, t)) => writeln!(
                md,
                "- Cheapest {what} setting meeting 1e-6 on T_N and F_N in every scene: `{s}` ({t:.3e} s over all scenes)."
            )?,
            None => writeln!(md, "- No {what} setting met 1e-6 on T_N and F_N in every scene.")?,
        }
    }
    md.push_str(
        "\n| scene | integrator | setting | wall (s) | steps | err T_N | err F_N | err t(T_out) | err t(F_out) | energy err |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
    );
    for p in &points {
        writeln!(
            md,
            "| {} | {} | {} | {:.3e} | {} | {:.1e} | {:.1e} | {:.1e} | {:.1e} | {} |",
            p.scene,
            p.integrator,
            p.setting,
            p.wall_s,
            p.steps,
            p.t_n_rel_err,
            p.f_n_rel_err,
            p.t_out_time_rel_err,
            p.f_out_time_rel_err,
            p.energy_rel_err.map_or("—".to_string(), |e| format!("{e:.1e}"))
        )?;
    }
    std::fs::write(a.out.join("work_precision.md"), md)?;
    plot::work_precision(&points, &a.out.join("work_precision.png"))?;
    println!("wrote {}/work_precision.{{csv,md,png}}", a.out.display());
    Ok(())
}

/// Build facts for metadata.json.
fn build_info() -> serde_json::Value {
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

fn sweep_command(a: &SweepArgs) -> Result<()> {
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

fn merge_command(a: &MergeArgs) -> Result<()> {
    let n = hertzchain_study::sweep::merge(&a.dirs, &a.out, build_info())?;
    eprintln!("merged {} folders, {n} points, into {}", a.dirs.len(), a.out.display());
    Ok(())
}

fn fit_command(a: &FitArgs) -> Result<()> {
    use hertzchain_fit::{Fit, Form, Point, fit};
    let ckpt = hertzchain_study::sweep::load_results(&a.input)?;
    if let Some(degree) = a.over_n {
        return fit_over_n_command(&ckpt, degree, a.format);
    }
    let mut points = Vec::new();
    let mut failed = 0;
    for r in ckpt.results.iter().flatten() {
        let p = ckpt.config.point(r.index);
        if p.grains != a.grains {
            continue;
        }
        match r.t_n {
            Some(t_n) => points.push(Point {
                taper: p.taper,
                omega: p.omega,
                t_n,
            }),
            None => failed += 1,
        }
    }
    if points.is_empty() {
        bail!(
            "{} holds no points with N = {} (grains in the sweep: {:?})",
            a.input.display(),
            a.grains,
            ckpt.config.grains
        );
    }
    if failed > 0 {
        bail!(
            "{failed} points with N = {} have no T_N (see status in results.csv); the fit needs all",
            a.grains
        );
    }
    let form = match a.form {
        FitForm::Paper => Form::Paper,
        FitForm::Weibull => Form::Weibull,
        FitForm::Free => Form::Free,
    };
    let ours = fit(&points, form)?;
    let mut published = Fit::published_eq17();
    published.score(&points);
    if let Some(png) = &a.plot {
        plot::fit(&points, &ours, a.grains, png)?;
    }
    match a.format {
        Format::Json => {
            let v = serde_json::json!({
                "grains": a.grains,
                "form": ours.form,
                "a": ours.a,
                "b": ours.b,
                "d": ours.d,
                "c_exponent": ours.c_exponent,
                "e_exponent": ours.e_exponent,
                "rank": ours.rank,
                "condition_number": ours.condition,
                "points": ours.points,
                "rms_log_residual": ours.rms_log_residual,
                "max_log_residual": ours.max_log_residual,
                "rms_abs_residual": ours.rms_abs_residual,
                "max_abs_residual": ours.max_abs_residual,
                "published_eq17": {
                    "a": published.a, "b": published.b, "d": published.d,
                    "rms_log_residual": published.rms_log_residual,
                    "max_abs_residual": published.max_abs_residual,
                },
            });
            println!("{}", serde_json::to_string_pretty(&v)?);
        }
        Format::Table => {
            let list = |c: &[f64]| c.iter().map(|x| format!("{x:+.5e}")).collect::<Vec<_>>().join(" ");
            println!(
                "fit            {:?} form, N = {}, {} points, rank {}, condition {:.3e}",
                ours.form, a.grains, ours.points, ours.rank, ours.condition
            );
            println!("A              {:.6}   (Eq. 17: {:.5})", ours.a, published.a);
            println!("B (s^0…)       {}", list(&ours.b));
            println!("  Eq. 17       {}", list(&published.b));
            println!("D (s^0…)       {}", list(&ours.d));
            println!("  Eq. 17       {}", list(&published.d));
            println!(
                "C, E           {:.6}, {:.6}   (s = 100 q, q in percent)",
                ours.c_exponent, ours.e_exponent
            );
            println!(
                "residuals      ours: RMS ln {:.3e}, max |ΔT_N| {:.3e};  Eq. 17 on this data: RMS ln {:.3e}, max |ΔT_N| {:.3e}",
                ours.rms_log_residual, ours.max_abs_residual, published.rms_log_residual, published.max_abs_residual
            );
        }
    }
    Ok(())
}

fn fit_over_n_command(ckpt: &hertzchain_study::sweep::Checkpoint, degree: usize, format: Format) -> Result<()> {
    use hertzchain_fit::{Form, Point, PointN, fit, fit_over_n};
    let mut all = Vec::new();
    for r in ckpt.results.iter().flatten() {
        let p = ckpt.config.point(r.index);
        let t_n = r.t_n.with_context(|| {
            format!(
                "N = {}, q = {}, ω = {} has no T_N ({})",
                p.grains, p.taper, p.omega, r.status
            )
        })?;
        all.push(PointN {
            grains: p.grains,
            taper: p.taper,
            omega: p.omega,
            t_n,
        });
    }
    let joint = fit_over_n(&all, degree)?;
    let mut per_n = Vec::new();
    for &n in &ckpt.config.grains {
        let pts: Vec<Point> = all
            .iter()
            .filter(|p| p.grains == n)
            .map(|p| Point {
                taper: p.taper,
                omega: p.omega,
                t_n: p.t_n,
            })
            .collect();
        let f = fit(&pts, Form::Weibull)?;
        let joint_rms = (pts
            .iter()
            .map(|p| (p.t_n.ln() - joint.eval(n, p.taper, p.omega).ln()).powi(2))
            .sum::<f64>()
            / pts.len() as f64)
            .sqrt();
        per_n.push((n, f.rms_log_residual, joint_rms));
    }
    match format {
        Format::Json => println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "degree": degree, "ln_a": joint.ln_a, "b": joint.b, "d": joint.d,
                "rank": joint.rank, "condition_number": joint.condition, "points": joint.points,
                "rms_log_residual": joint.rms_log_residual, "max_abs_residual": joint.max_abs_residual,
                "per_n": per_n.iter().map(|(n, own, j)| serde_json::json!({"grains": n, "weibull_rms_log": own, "joint_rms_log": j})).collect::<Vec<_>>(),
            }))?
        ),
        Format::Table => {
            println!(
                "one law over N = {:?} (ln A, B, D of degree {degree} in N/10): {} points, RMS ln {:.3e}, max |ΔT_N| {:.3e}",
                ckpt.config.grains, joint.points, joint.rms_log_residual, joint.max_abs_residual
            );
            println!("  N   per-N Weibull RMS ln   joint-law RMS ln");
            for (n, own, j) in &per_n {
                println!("{n:>3}   {own:>20.3e}   {j:>16.3e}");
            }
        }
    }
    Ok(())
}
