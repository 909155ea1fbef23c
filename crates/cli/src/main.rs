//! `hertzchain`: simulate impulses in chains of elastic spheres.
mod axes;
mod bench;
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
    Plot(PlotCommand),
    /// Fit the Weibull law of Eqs. (16)–(17) to a sweep at one N.
    Fit(FitArgs),
    /// Search the chain that lets the least force or energy through: the
    /// radii (and materials) of every grain, or any scene keys, under a
    /// mass or length budget; resumable.
    Optimize(Box<optimize::OptimizeArgs>),
}

#[derive(Subcommand, Debug)]
enum PlotCommand {
    /// Columns of several series on one axis (e.g. the last grain's kinetic
    /// energy for q = 0, 0.05, 0.1, as in the paper's Figs. 2–3).
    Overlay {
        /// A curve: FILE.csv:COLUMN[:LABEL] (repeatable).
        #[arg(long = "input", value_name = "FILE:COLUMN[:LABEL]", required = true)]
        inputs: Vec<String>,
        /// Log-scale the y axis (values ≤ 0 are dropped).
        #[arg(long)]
        log_y: bool,
        /// The figure's title [default: the first column's quantity].
        #[arg(long)]
        title: Option<String>,
        /// PNG to write.
        #[arg(long, value_name = "FILE.png")]
        out: PathBuf,
    },
    /// T_N and F_N heatmaps of a sweep over two swept keys, one row per value
    /// of a third (default: T_N(N, q), one row per ω: Figs. 6–7).
    Phase {
        /// A sweep folder.
        #[arg(long, value_name = "DIR")]
        input: PathBuf,
        /// PNG to write.
        #[arg(long, value_name = "FILE.png")]
        out: PathBuf,
        /// The swept key across (a path such as load.force_kn, or grains,
        /// taper, omega).
        #[arg(long, value_name = "KEY", default_value = "taper")]
        x: String,
        /// The swept key up.
        #[arg(long, value_name = "KEY", default_value = "grains")]
        y: String,
        /// One row of panels per value of this key [default: omega if swept].
        #[arg(long, value_name = "KEY")]
        facet: Option<String>,
    },
    /// T_N or F_N of a sweep against a swept key, one curve per value of
    /// another.
    Line {
        /// A sweep folder.
        #[arg(long, value_name = "DIR")]
        input: PathBuf,
        /// PNG to write.
        #[arg(long, value_name = "FILE.png")]
        out: PathBuf,
        /// The swept key along the x axis.
        #[arg(long, value_name = "KEY")]
        x: String,
        /// The output drawn: t_n, f_n, or transmission (sine-driven scenes).
        #[arg(long, value_name = "t_n|f_n|transmission", default_value = "t_n")]
        y: String,
        /// One curve per value of this swept key.
        #[arg(long, value_name = "KEY")]
        by: Option<String>,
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

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Run(a) => run_command(a),
        Command::Hardsphere(a) => hardsphere_command(a),
        Command::Bench(a) => bench_command(a),
        Command::Sweep(a) => sweep_command(a),
        Command::Merge(a) => merge_command(a),
        Command::Plot(PlotCommand::Phase {
            input,
            out,
            x,
            y,
            facet,
        }) => hertzchain_study::sweep::load_results(input)
            .map_err(anyhow::Error::from)
            .and_then(|c| {
                let facet = facet
                    .as_deref()
                    .or_else(|| (c.config.axis("omega").is_some() && x != "omega" && y != "omega").then_some("omega"));
                plot::phase(&c, out, x, y, facet)
            }),
        Command::Plot(PlotCommand::Line { input, out, x, y, by }) => hertzchain_study::sweep::load_results(input)
            .map_err(anyhow::Error::from)
            .and_then(|c| plot::line(&c, out, x, y, by.as_deref())),
        Command::Plot(PlotCommand::Series { input, columns, out }) => plot::series(input, columns.as_deref(), out),
        Command::Plot(PlotCommand::Overlay {
            inputs,
            log_y,
            title,
            out,
        }) => inputs
            .iter()
            .map(|i| {
                let mut parts = i.splitn(3, ':');
                let (file, column) = (parts.next().unwrap_or_default(), parts.next());
                let Some(column) = column else {
                    anyhow::bail!("--input {i}: give FILE.csv:COLUMN[:LABEL]");
                };
                let label = parts.next().unwrap_or(column).to_string();
                Ok((PathBuf::from(file), column.to_string(), label))
            })
            .collect::<Result<Vec<_>>>()
            .and_then(|c| plot::overlay(&c, *log_y, title.as_deref(), out)),
        Command::Fit(a) => fit_command(a),
        Command::Optimize(a) => optimize::optimize_command(a),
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
            eprintln!("error: {}", keys::for_cli(&format!("{e:#}")));
            ExitCode::FAILURE
        }
    }
}
