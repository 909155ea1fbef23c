//! The files derived from a checkpoint: `results.csv`, `ensemble.csv` and
//! `metadata.json`.

use super::{
    METADATA, RESULTS, checkpoint::Checkpoint, checkpoint::io_err, checkpoint::write_derived, points::PointResult,
};
use crate::Result;
use std::path::Path;
use std::time::SystemTime;

fn fmt_opt(x: Option<f64>) -> String {
    x.map_or(String::new(), |v| v.to_string())
}

/// Writes `results.csv` for the points the checkpoint holds, in grid order.
pub fn write_results(ckpt: &Checkpoint, dir: &Path) -> Result<()> {
    let path = dir.join(RESULTS);
    let mut w = csv::Writer::from_writer(Vec::new());
    let outputs = [
        "t_n",
        "f_n",
        "f_n_compression",
        "t_out_time_us",
        "f_in_time_us",
        "f_out_time_us",
        "steps",
        "dt_us",
        "t_n_flag",
        "f_n_flag",
        "status",
    ];
    let axes = &ckpt.config.axes;
    // A sweep of driven scenes has a transmission column too.
    let transmission = ckpt.results.iter().flatten().any(|r| r.transmission.is_some());
    // An extrapolating sweep says how each point was computed.
    let integration = ckpt.config.extrapolate;
    let header = axes
        .iter()
        .map(|a| a.column())
        .chain(outputs)
        .chain(transmission.then_some("transmission"))
        .chain(integration.then_some("integration"));
    w.write_record(header).map_err(|e| io_err(&path, e))?;
    for r in ckpt.results.iter().flatten() {
        let c = ckpt.config.coords(r.index);
        let coords = axes.iter().zip(&c).map(|(a, &j)| a.values.text(j));
        let extra = transmission.then(|| fmt_opt(r.transmission));
        let how = integration.then(|| super::PointIntegration::text(r.integration.as_ref()));
        w.write_record(
            coords
                .chain([
                    fmt_opt(r.t_n),
                    fmt_opt(r.f_n),
                    fmt_opt(r.f_n_compression),
                    fmt_opt(r.t_out_time_us),
                    fmt_opt(r.f_in_time_us),
                    fmt_opt(r.f_out_time_us),
                    r.steps.to_string(),
                    r.dt_us.to_string(),
                    r.t_n_flag.map_or(String::new(), |f| f.to_string()),
                    r.f_n_flag.map_or(String::new(), |f| f.to_string()),
                    r.status.to_string(),
                ])
                .chain(extra)
                .chain(how),
        )
        .map_err(|e| io_err(&path, e))?;
    }
    let bytes = w.into_inner().map_err(|e| io_err(&path, e))?;
    write_derived(&path, &bytes)?;
    if ckpt.config.ensemble {
        write_ensemble(ckpt, dir)?;
    }
    Ok(())
}

/// File of an ensemble sweep's statistics.
pub const ENSEMBLE: &str = "ensemble.csv";

/// Writes `ensemble.csv`: per point of the axes before the realisations,
/// the statistics ([`crate::ensemble::Stats`]) of T_N and F_N over the
/// realisations that gave them, for the points whose realisations are all
/// in the folder.
fn write_ensemble(ckpt: &Checkpoint, dir: &Path) -> Result<()> {
    use crate::ensemble::Stats;
    let path = dir.join(ENSEMBLE);
    let axes = &ckpt.config.axes;
    let m = axes.last().map_or(1, |a| a.values.len());
    let outer = &axes[..axes.len().saturating_sub(1)];
    let mut w = csv::Writer::from_writer(Vec::new());
    let stats = ["count", "mean", "sd", "se", "q05", "q50", "q95"];
    let header = outer.iter().map(|a| a.column().to_string()).chain(
        ["t_n", "f_n"]
            .iter()
            .flat_map(|r| stats.iter().map(move |s| format!("{r}_{s}"))),
    );
    w.write_record(header.chain(["failed".to_string()]))
        .map_err(|e| io_err(&path, e))?;
    for (g, group) in ckpt.results.chunks(m).enumerate() {
        if group.iter().any(|r| r.is_none()) {
            continue;
        }
        let rows: Vec<&PointResult> = group.iter().flatten().collect();
        let c = ckpt.config.coords(g * m);
        let mut rec: Vec<String> = outer.iter().zip(&c).map(|(a, &j)| a.values.text(j)).collect();
        for pick in [|r: &PointResult| r.t_n, |r: &PointResult| r.f_n] {
            let v: Vec<f64> = rows.iter().filter_map(|r| pick(r)).collect();
            match Stats::of(&v) {
                Some(s) => rec.extend([s.count as f64, s.mean, s.sd, s.se, s.q05, s.q50, s.q95].map(|x| x.to_string())),
                None => rec.extend(
                    ["0".to_string()]
                        .into_iter()
                        .chain(std::iter::repeat_n(String::new(), 6)),
                ),
            }
        }
        rec.push(rows.iter().filter(|r| !r.status.is_ok()).count().to_string());
        w.write_record(rec).map_err(|e| io_err(&path, e))?;
    }
    let bytes = w.into_inner().map_err(|e| io_err(&path, e))?;
    write_derived(&path, &bytes)
}

pub(super) fn write_metadata(
    ckpt: &Checkpoint,
    dir: &Path,
    started: SystemTime,
    wall_s: f64,
    extra: serde_json::Value,
    paths: Option<crate::batch::PathCounts>,
) -> Result<()> {
    let mut meta = serde_json::json!({
        "config": ckpt.config,
        "shard": ckpt.shard,
        "points": ckpt.config.len(),
        "points_in_folder": ckpt.results.iter().flatten().count(),
        "threads": rayon::current_num_threads(),
        "started": humantime::format_rfc3339_seconds(started).to_string(),
        "finished": humantime::format_rfc3339_seconds(SystemTime::now()).to_string(),
        "wall_s": wall_s,
        "build": extra,
    });
    // How this call's points ran: in SIMD lanes, on their own, or rerun on
    // their own after a lane met a contact that may slide.
    if let Some(p) = paths {
        meta["paths_this_run"] = serde_json::json!(p);
    }
    // An extrapolating sweep: how many of the folder's points were
    // extrapolated, and how many fell back to RK45.
    if ckpt.config.extrapolate {
        let held = || ckpt.results.iter().flatten().map(|r| r.integration.as_ref());
        let extrapolated = held()
            .filter(|p| matches!(p, Some(super::PointIntegration::Extrapolated)))
            .count();
        let fallback = held()
            .filter(|p| matches!(p, Some(super::PointIntegration::Fallback(_))))
            .count();
        meta["integration"] = serde_json::json!({
            "extrapolated": extrapolated,
            "rk45_fallback": fallback,
            "rk45": held().count() - extrapolated - fallback,
        });
    }
    let path = dir.join(METADATA);
    let text = serde_json::to_string_pretty(&meta).map_err(|e| io_err(&path, e))?;
    write_derived(&path, text.as_bytes())
}
