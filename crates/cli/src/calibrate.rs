//! `hertzchain calibrate`: fit a scene to a measured trace.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;
use hertzchain_calibrate::{KeyBounds, Problem, Progress, Signal, SolverOptions, Trace};

use crate::plot;

#[derive(Args, Debug)]
pub(crate) struct CalibrateArgs {
    /// The base scene: everything the fit does not vary.
    #[arg(long, value_name = "FILE")]
    scene: PathBuf,
    /// The measured trace: a CSV file with a header row.
    #[arg(long, value_name = "FILE.csv")]
    data: PathBuf,
    /// The data's time column, µs.
    #[arg(long, value_name = "NAME", default_value = "t_us")]
    time_column: String,
    /// A compared signal, DATA_COLUMN=SERIES_COLUMN (repeatable): a data
    /// column against a series column (force_kn_cJ, sensor_kn_gI,
    /// v_mm_per_us_gI, u_mm_gI, ke_j_gI, f_net_kn_gI, delta_mm_cJ,
    /// rate_mm_per_us_cJ).
    #[arg(long, value_name = "DATA=SERIES", required = true)]
    signal: Vec<String>,
    /// What is fitted: KEY=MIN:MAX (repeatable, or a comma list), any
    /// real-valued scene key within bounds.
    #[arg(long, value_name = "KEY=MIN:MAX,…", allow_hyphen_values = true)]
    vary: Vec<String>,
    /// Also fit a trigger offset within MIN:MAX µs (t_data = t_sim + shift).
    #[arg(long, value_name = "MIN:MAX", allow_hyphen_values = true)]
    time_shift_us: Option<String>,
    /// Weights of the signals' residuals, DATA_COLUMN=W[,…] [default: 1 /
    /// RMS of each signal's data].
    #[arg(long, value_name = "DATA=W,…")]
    weights: Vec<String>,
    /// Fit an amplitude factor of a signal within MIN:MAX,
    /// DATA_COLUMN=MIN:MAX (repeatable: a gauge of uncertain calibration).
    #[arg(long, value_name = "DATA=MIN:MAX")]
    signal_scale: Vec<String>,
    /// RK45's tolerance in every run.
    #[arg(long, default_value = "1e-10")]
    rtol: f64,
    /// Descents, from the best points of the scan.
    #[arg(long, default_value_t = 3)]
    starts: usize,
    /// Points of the coarse scan [default: 8 per parameter, 8…64].
    #[arg(long)]
    scan: Option<usize>,
    /// Simulations in all, at most.
    #[arg(long, default_value_t = 2000)]
    max_evaluations: usize,
    /// Output folder: calibration.json, best.toml, fit.png, fit.csv, report.md.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// No progress on stderr.
    #[arg(long)]
    quiet: bool,
}

/// MIN:MAX of `what`, both finite numbers.
pub(crate) fn range(text: &str, what: &str) -> Result<(f64, f64)> {
    let (a, b) = text
        .split_once(':')
        .with_context(|| format!("{what} = {text}: give MIN:MAX"))?;
    let num = |s: &str, which: &str| -> Result<f64> {
        s.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .with_context(|| format!("{what} = {text}: {which} is not a finite number"))
    };
    Ok((num(a, "MIN")?, num(b, "MAX")?))
}

/// Every KEY=MIN:MAX of the `--vary` values (each repeatable and a comma
/// list), in order: the one parser of `calibrate` and `optimize`.
pub(crate) fn key_ranges(values: &[String]) -> Result<Vec<(String, f64, f64)>> {
    let mut out = Vec::new();
    for part in values.iter().flat_map(|v| v.split(',')) {
        let part = part.trim();
        if part.is_empty() {
            continue;
        }
        let (k, r) = part
            .split_once('=')
            .with_context(|| format!("--vary {part}: give KEY=MIN:MAX"))?;
        let (lo, hi) = range(r, &format!("--vary {}", k.trim()))?;
        out.push((k.trim().to_string(), lo, hi));
    }
    Ok(out)
}

/// NAME=VALUE pairs of a repeatable, comma-listed flag.
fn pairs<'a>(values: &'a [String], flag: &str, form: &str) -> Result<Vec<(&'a str, &'a str)>> {
    values
        .iter()
        .flat_map(|v| v.split(','))
        .filter(|p| !p.trim().is_empty())
        .map(|p| {
            p.split_once('=')
                .map(|(a, b)| (a.trim(), b.trim()))
                .with_context(|| format!("{flag} {p}: give {form}"))
        })
        .collect()
}

pub(crate) fn calibrate_command(a: &CalibrateArgs) -> Result<()> {
    let text = std::fs::read_to_string(&a.scene).with_context(|| format!("read {}", a.scene.display()))?;
    let base = hertzchain_study::scene::SceneDoc::parse(&text).with_context(|| a.scene.display().to_string())?;
    let trace = Trace::read(&a.data, &a.time_column)?;
    let mut signals: Vec<Signal> = pairs(&a.signal, "--signal", "DATA_COLUMN=SERIES_COLUMN")?
        .into_iter()
        .map(|(d, s)| Signal {
            data_column: d.into(),
            series_column: s.into(),
            weight: None,
            scale: None,
        })
        .collect();
    let find = |signals: &mut Vec<Signal>, col: &str, flag: &str| -> Result<usize> {
        signals
            .iter()
            .position(|s| s.data_column == col)
            .with_context(|| format!("{flag} {col}: no --signal compares the data column `{col}`"))
    };
    for (col, w) in pairs(&a.weights, "--weights", "DATA_COLUMN=W")? {
        let i = find(&mut signals, col, "--weights")?;
        signals[i].weight = Some(
            w.parse()
                .ok()
                .filter(|w: &f64| w.is_finite() && *w > 0.0)
                .with_context(|| format!("--weights {col}={w}: give a finite weight > 0"))?,
        );
    }
    for (col, r) in pairs(&a.signal_scale, "--signal-scale", "DATA_COLUMN=MIN:MAX")? {
        let i = find(&mut signals, col, "--signal-scale")?;
        signals[i].scale = Some(range(r, &format!("--signal-scale {col}"))?);
    }
    let keys = key_ranges(&a.vary)?
        .into_iter()
        .map(|(key, lo, hi)| KeyBounds { key, lo, hi })
        .collect();
    let shift = match &a.time_shift_us {
        Some(r) => Some(range(r, "--time-shift-us")?),
        None => None,
    };
    let problem = Problem::new(base, trace, signals, keys, shift, a.rtol)?;
    for n in problem.notes() {
        eprintln!("note: {n}");
    }
    let interrupt = Arc::new(AtomicBool::new(false));
    let _ = signal_hook::flag::register(signal_hook::consts::SIGINT, Arc::clone(&interrupt));
    let started = Instant::now();
    let quiet = a.quiet;
    let progress = move |p: Progress| {
        if quiet {
            return;
        }
        match p {
            Progress::Scanned { points, best_cost } => {
                eprintln!("scan: {points} points, best cost {best_cost:.6e}");
            }
            Progress::Step {
                start,
                iteration,
                cost,
                evaluations,
            } => eprintln!("descent {start}, iteration {iteration}: cost {cost:.9e} ({evaluations} simulations)"),
        }
    };
    let stop = {
        let i = Arc::clone(&interrupt);
        move || i.load(Ordering::Relaxed)
    };
    let options = SolverOptions {
        max_evaluations: a.max_evaluations,
        scan: a.scan.unwrap_or(0),
        starts: a.starts,
        ..SolverOptions::default()
    };
    if a.starts == 0 {
        bail!("--starts 0: give at least 1 descent");
    }
    let cal = hertzchain_calibrate::calibrate(&problem, options, &progress, &stop)?;
    let command = std::iter::once("hertzchain".to_string())
        .chain(std::env::args().skip(1))
        .collect::<Vec<_>>()
        .join(" ");
    hertzchain_calibrate::write_outputs(&a.out, &problem, &cal, &command)?;
    plot::calibration(&cal, &a.out.join("fit.png"))?;
    for w in &cal.warnings {
        eprintln!("warning: {w}");
    }
    let mut names: Vec<(&String, &hertzchain_calibrate::Estimate)> = cal.parameters.iter().collect();
    let shift_name = "time_shift_us".to_string();
    if let Some(s) = &cal.time_shift_us {
        names.push((&shift_name, s));
    }
    let scales: Vec<(String, &hertzchain_calibrate::Estimate)> = cal
        .signal_scales
        .iter()
        .map(|(k, e)| (format!("scale of {k}"), e))
        .collect();
    for (k, e) in names.into_iter().map(|(k, e)| (k.clone(), e)).chain(scales) {
        if e.determined {
            println!("{k:<34} {:.9e}  95 % [{:.6e}, {:.6e}]", e.value, e.ci95[0], e.ci95[1]);
        } else {
            println!("{k:<34} {:.9e}  not determined by the data", e.value);
        }
    }
    println!(
        "{} in {:.1} s, {} simulations; weighted residual RMS {:.4e}; wrote {}",
        if cal.converged { "converged" } else { "NOT converged" },
        started.elapsed().as_secs_f64(),
        cal.evaluations,
        cal.residual_rms,
        a.out.display()
    );
    if cal.interrupted {
        return Err(Interrupted.into());
    }
    Ok(())
}

/// A calibration stopped by Ctrl-C (exit status 130), its outputs written.
#[derive(Debug)]
pub(crate) struct Interrupted;

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "interrupted: the outputs hold the best fit found so far (calibration.json: converged false)"
        )
    }
}

impl std::error::Error for Interrupted {}
