//! `hertzchain`: simulate impulses in chains of elastic spheres.
mod animate;
mod axes;
mod bench;
mod calibrate;
mod fit;
mod hardsphere;
mod keys;
mod optimize;
mod plot;
mod run;
mod sweep;
mod watch;

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use axes::{parse_axis, parse_grains, parse_numbers_out};
use bench::{BenchArgs, bench_command};
use clap::{ArgGroup, Parser, Subcommand, ValueEnum};
use fit::{FitArgs, fit_command};
use hardsphere::{HardsphereArgs, hardsphere_command};
use hertzchain_core::{ChainSpec, End, Initial, Material, Shape, units};
use hertzchain_integrate::{LaneKernel, Method};
use hertzchain_study::scene::Scene;
use hertzchain_study::{RunOutcome, SeriesSpec, Until};
use run::{Interrupted, RunArgs, run_command};
use sweep::{MergeArgs, SweepArgs, merge_command, sweep_command};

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
    Plot(plot::PlotCommand),
    /// Fit the Weibull law of Eqs. (16)–(17) to a sweep at one N.
    Fit(FitArgs),
    /// Search the chain that lets the least force or energy through: the
    /// radii (and materials) of every grain, or any scene keys, under a
    /// mass or length budget; resumable.
    Optimize(Box<optimize::OptimizeArgs>),
    /// Fit a scene to a measured trace (any real scene keys, a trigger
    /// offset, gauge factors) by bounded least squares, with 95 % intervals.
    Calibrate(Box<calibrate::CalibrateArgs>),
    /// Animate a series: the grains to scale between their walls, moving
    /// with their (magnified) displacements and coloured by kinetic energy,
    /// velocity or a sensor's force; a GIF, or an MP4 through ffmpeg.
    Animate(Box<animate::AnimateArgs>),
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum Format {
    Table,
    Json,
}

/// `--integrator NAME`: one of [`Method::NAMES`], into its method with
/// the default settings (`--dt`, `--rtol`, `--atol` set the rest through
/// the study layer's run settings).
fn method_parser() -> impl clap::builder::TypedValueParser<Value = Method> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
    let help = |name: &str| match name {
        "verlet" => "Velocity Verlet, second order at ω > 0 (blended loss switch)",
        "verlet-plain" => {
            "Velocity Verlet with one loss branch per step: the paper's scheme, first order at ω > 0 (for comparison)"
        }
        _ => "Adaptive Dormand–Prince 5(4) with event location",
    };
    PossibleValuesParser::new(Method::NAMES.map(|n| PossibleValue::new(n).help(help(n))))
        .map(|name| Method::named(&name).expect("a name clap checked against Method::NAMES"))
}

/// The integrator that `--integrator`, `--dt`, `--rtol` and `--atol` name,
/// by the study layer's rules (a flag of the other integrator is refused).
fn method_from_flags(
    integrator: Option<Method>,
    dt_us: Option<f64>,
    rtol: Option<f64>,
    atol: Option<f64>,
) -> Result<Method> {
    let run = hertzchain_study::scene::RunDef {
        integrator,
        dt_us,
        rtol,
        atol,
        ..Default::default()
    };
    Ok(run.to_config(None, false)?.method)
}

/// A reader that closes the pipe early (`hertzchain run … | head`) ends the
/// output: the process exits quietly with status 141, as one stopped by
/// SIGPIPE does, instead of panicking on its next line.
fn quiet_on_closed_pipe() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let payload = info.payload();
        let msg = (payload.downcast_ref::<String>().map(String::as_str))
            .or_else(|| payload.downcast_ref::<&str>().copied())
            .unwrap_or("");
        if msg.starts_with("failed printing to stdout") && msg.contains("Broken pipe") {
            std::process::exit(141);
        }
        default(info);
    }));
}

/// Starts the worker threads every command's parallel work runs on, the
/// calling thread one of them: it works beside the others instead of
/// sleeping while they do (on two cores, two threads rather than three).
/// `threads`: `sweep --threads`; else `RAYON_NUM_THREADS` or one per core.
fn start_pool(threads: Option<usize>) -> anyhow::Result<()> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .use_current_thread()
        .build_global()
        .context("the worker threads could not start")
}

fn main() -> ExitCode {
    quiet_on_closed_pipe();
    let cli = Cli::parse();
    let threads = match &cli.command {
        // (`--threads 0` is refused by the sweep itself.)
        Command::Sweep(a) => a.threads.filter(|&t| t > 0),
        _ => None,
    };
    let result = start_pool(threads).and_then(|()| match &cli.command {
        Command::Run(a) => run_command(a),
        Command::Hardsphere(a) => hardsphere_command(a),
        Command::Bench(a) => bench_command(a),
        Command::Sweep(a) => sweep_command(a),
        Command::Merge(a) => merge_command(a),
        Command::Plot(c) => plot::plot_command(c),
        Command::Fit(a) => fit_command(a),
        Command::Optimize(a) => optimize::optimize_command(a),
        Command::Calibrate(a) => calibrate::calibrate_command(a),
        Command::Animate(a) => animate::animate_command(a),
    });
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e)
            if e.downcast_ref::<Interrupted>().is_some()
                || e.downcast_ref::<calibrate::Interrupted>().is_some()
                || e.downcast_ref::<animate::Interrupted>().is_some()
                || matches!(
                    e.downcast_ref::<hertzchain_design::Error>(),
                    Some(hertzchain_design::Error::Interrupted { .. })
                ) =>
        {
            eprintln!("{e}");
            ExitCode::from(130)
        }
        Err(e) => {
            eprintln!("error: {}", keys::for_cli(&format!("{e:#}")));
            ExitCode::FAILURE
        }
    }
}
