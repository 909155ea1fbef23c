//! A calibration's files: `calibration.json`, `best.toml` (the fitted
//! scene, which reruns to the fitted trace), `fit.csv` (data, start and best
//! per signal at the data's times) and `report.md`.

use crate::{Calibration, Error, Estimate, Problem, Result};
use std::fmt::Write as _;
use std::path::Path;

fn write(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).map_err(|e| Error::Output {
        path: path.display().to_string(),
        message: e.to_string(),
    })
}

/// Writes the calibration's files into `dir` (created if missing);
/// `command` is the line that made it, for the report.
///
/// # Errors
///
/// [`Error::Output`] when a file cannot be written.
pub fn write_outputs(dir: &Path, problem: &Problem, cal: &Calibration, command: &str) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::Output {
        path: dir.display().to_string(),
        message: e.to_string(),
    })?;
    let json = serde_json::to_string_pretty(cal).map_err(|e| Error::Output {
        path: "calibration.json".into(),
        message: e.to_string(),
    })?;
    write(&dir.join("calibration.json"), &(json + "\n"))?;
    write(&dir.join("best.toml"), &best_toml(problem, cal)?)?;
    write(&dir.join("fit.csv"), &fit_csv(cal))?;
    write(&dir.join("report.md"), &report(cal, command))?;
    Ok(())
}

/// The fitted scene: the base with the fitted keys and the run settings of
/// the fit, the shift and scales (not scene keys) in its head comment.
pub(crate) fn best_toml(problem: &Problem, cal: &Calibration) -> Result<String> {
    let doc = problem.scene_doc(&cal.best)?;
    let mut head = String::from(
        "# The scene `hertzchain calibrate` fitted (calibration.json has the intervals).\n\
         # Its run settings are the fit's (RK45 at the fit's tolerance, to its end time).\n",
    );
    if let Some(s) = &cal.time_shift_us {
        let _ = writeln!(
            head,
            "# Trigger offset (not a scene key): t_data = t_sim + {} µs.",
            s.value
        );
    }
    for (col, s) in &cal.signal_scales {
        let _ = writeln!(head, "# Amplitude factor of `{col}` (not a scene key): {}.", s.value);
    }
    Ok(head + &doc.to_toml()?)
}

fn fit_csv(cal: &Calibration) -> String {
    let mut out = String::from("t_us");
    for t in &cal.traces {
        let c = &t.data_column;
        let _ = write!(out, ",{c}_data,{c}_start,{c}_best,{c}_residual");
    }
    out.push('\n');
    for (i, t_us) in cal.t_us.iter().enumerate() {
        let _ = write!(out, "{t_us}");
        for t in &cal.traces {
            let _ = write!(
                out,
                ",{},{},{},{}",
                t.data[i],
                t.start[i],
                t.best[i],
                t.best[i] - t.data[i]
            );
        }
        out.push('\n');
    }
    out
}

fn row(out: &mut String, name: &str, e: &Estimate) {
    let _ = writeln!(
        out,
        "| `{name}` | {:.6e} | {} | {:.6e} | [{:.4e}, {:.4e}] |",
        e.value,
        if e.determined {
            format!("[{:.6e}, {:.6e}]", e.ci95[0], e.ci95[1])
        } else {
            "not determined".into()
        },
        e.start,
        e.bounds[0],
        e.bounds[1]
    );
}

fn report(cal: &Calibration, command: &str) -> String {
    let mut out = String::from("# Calibration\n\n");
    let _ = writeln!(out, "```sh\n{command}\n```\n");
    let _ = writeln!(
        out,
        "{} after {} simulations (RK45 at rtol {:e}, each to {:.6} µs); weighted residual RMS {:.4e}.\n",
        if cal.converged {
            "Converged"
        } else {
            "**Not converged**"
        },
        cal.evaluations,
        cal.rtol,
        cal.t_end_us,
        cal.residual_rms
    );
    out.push_str("| parameter | best | 95 % interval | start | box |\n|---|---|---|---|---|\n");
    for (k, e) in &cal.parameters {
        row(&mut out, k, e);
    }
    if let Some(e) = &cal.time_shift_us {
        row(&mut out, "time_shift_us", e);
    }
    for (k, e) in &cal.signal_scales {
        row(&mut out, &format!("scale of {k}"), e);
    }
    out.push_str("\n| signal | series column | residual RMS (data units) |\n|---|---|---|\n");
    for t in &cal.traces {
        let _ = writeln!(
            out,
            "| `{}` | `{}` | {:.4e} |",
            t.data_column, t.series_column, cal.residual_rms_by_signal[&t.data_column]
        );
    }
    out.push_str("\nCorrelations (determined parameters):\n\n|   |");
    for n in &cal.correlation_order {
        let _ = write!(out, " `{n}` |");
    }
    out.push_str("\n|---|");
    out.push_str(&"---|".repeat(cal.correlation_order.len()));
    out.push('\n');
    for (n, r) in cal.correlation_order.iter().zip(&cal.correlation) {
        let _ = write!(out, "| `{n}` |");
        for c in r {
            let _ = write!(out, " {} |", c.map_or("—".into(), |c| format!("{c:.3}")));
        }
        out.push('\n');
    }
    if !cal.warnings.is_empty() {
        out.push_str("\nWarnings:\n\n");
        for w in &cal.warnings {
            let _ = writeln!(out, "- {w}");
        }
    }
    if !cal.notes.is_empty() {
        out.push_str("\nNotes:\n\n");
        for n in &cal.notes {
            let _ = writeln!(out, "- {n}");
        }
    }
    out.push_str(
        "\nThe intervals are s² (JᵀJ)⁻¹ at the optimum with Student's t: they hold where the model is right \
         and the residuals are independent with one variance per signal's weight; correlated noise or a model \
         that cannot make the trace widens the truth beyond them. `fit.png` shows data, start and best fit, \
         `fit.csv` the same numbers, `best.toml` the fitted scene.\n",
    );
    out
}
