//! `hertzchain plot`: its subcommands (one per figure) and their dispatch
//! to the figures of this module.

use std::path::PathBuf;

use anyhow::Result;
use clap::Subcommand;
use hertzchain_core::ChainSpec;

#[derive(Subcommand, Debug)]
pub(crate) enum PlotCommand {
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
    /// The space–time map of a `run --series` CSV: grain against time,
    /// coloured by a grain quantity (write the series with --grains-out
    /// all).
    Spacetime {
        /// The series CSV.
        #[arg(long, value_name = "FILE.csv")]
        input: PathBuf,
        /// What colours the map: v (velocity), ke (kinetic energy, log
        /// scale by default) or sensor (a sensor grain's force).
        #[arg(long, value_name = "v|ke|sensor", default_value = "v")]
        quantity: String,
        /// Log colour scale (of the magnitude, six decades).
        #[arg(long, conflicts_with = "linear")]
        log: bool,
        /// Linear colour scale.
        #[arg(long)]
        linear: bool,
        /// PNG (or .svg) to write.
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

/// Draws the figure `c` asks for.
pub(crate) fn plot_command(c: &PlotCommand) -> Result<()> {
    match c {
        PlotCommand::Phase {
            input,
            out,
            x,
            y,
            facet,
        } => hertzchain_study::sweep::load_results(input)
            .map_err(anyhow::Error::from)
            .and_then(|c| {
                let facet = facet
                    .as_deref()
                    .or_else(|| (c.config.axis("omega").is_some() && x != "omega" && y != "omega").then_some("omega"));
                super::phase(&c, out, x, y, facet)
            }),
        PlotCommand::Line { input, out, x, y, by } => hertzchain_study::sweep::load_results(input)
            .map_err(anyhow::Error::from)
            .and_then(|c| super::line(&c, out, x, y, by.as_deref())),
        PlotCommand::Series { input, columns, out } => super::series(input, columns.as_deref(), out),
        PlotCommand::Spacetime {
            input,
            quantity,
            log,
            linear,
            out,
        } => super::spacetime(input, quantity, (*log || *linear).then_some(*log), out),
        PlotCommand::Overlay {
            inputs,
            log_y,
            title,
            out,
        } => inputs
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
            .and_then(|c| super::overlay(&c, *log_y, title.as_deref(), out)),
        PlotCommand::Chain {
            grains,
            taper,
            inverse,
            out,
        } => {
            let spec = if *inverse {
                ChainSpec::doney_sen_inverse(*grains, *taper, 0.0)
            } else {
                ChainSpec::doney_sen_tapered(*grains, *taper, 0.0)
            };
            spec.radii_mm()
                .map_err(anyhow::Error::from)
                .and_then(|r| super::chain(&r, out))
        }
    }
}
