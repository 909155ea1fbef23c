//! The space–time map of a series: grain × time, coloured by a grain
//! quantity (velocity, kinetic energy or a sensor's force).

use super::{phase::heatmap, register_fonts};
use anyhow::{Context, Result, anyhow, bail};
use plotters::prelude::*;
use std::path::Path;

/// At most this many time columns are drawn; longer series are binned,
/// each bin showing its largest magnitude (so no pulse falls between
/// columns).
const MAX_COLUMNS: usize = 800;

/// What a space–time map colours by: the column prefix, the quantity, the
/// colour bar's label, and whether a log scale is the default.
pub fn quantity(name: &str) -> Result<(&'static str, &'static str, &'static str, bool)> {
    Ok(match name {
        "v" => ("v_mm_per_us_g", "velocity", "v (mm/µs)", false),
        "ke" => ("ke_j_g", "kinetic energy", "KE (J)", true),
        "sensor" => ("sensor_kn_g", "sensor force", "F (kN)", false),
        other => bail!("--quantity {other}: use v (velocity), ke (kinetic energy) or sensor (a sensor grain's force)"),
    })
}

/// A series CSV opened for reading, and its header (refused unless its
/// first column is `t_us`).
pub(crate) fn open_series(input: &Path) -> Result<(csv::Reader<std::fs::File>, Vec<String>)> {
    let mut rd = csv::Reader::from_path(input).with_context(|| format!("read {}", input.display()))?;
    let header: Vec<String> = rd.headers()?.iter().map(String::from).collect();
    if header.first().map(String::as_str) != Some("t_us") {
        bail!(
            "{}: not a hertzchain series (the first column must be t_us)",
            input.display()
        );
    }
    Ok((rd, header))
}

/// Draws `input`'s grains against time, coloured by `name` (`v`, `ke` or
/// `sensor`); `log` overrides the quantity's default scale (log10 of the
/// magnitude, six decades below the largest).
pub fn spacetime(input: &Path, name: &str, log: Option<bool>, out: &Path) -> Result<()> {
    register_fonts();
    let (prefix, what, label, log_default) = quantity(name)?;
    let log = log.unwrap_or(log_default);
    let (mut rd, header) = open_series(input)?;
    let mut grains: Vec<(usize, usize)> = header
        .iter()
        .enumerate()
        .filter_map(|(i, h)| h.strip_prefix(prefix).and_then(|g| g.parse().ok()).map(|g| (g, i)))
        .collect();
    grains.sort_unstable();
    if grains.len() < 2 {
        bail!(
            "{}: a space–time map needs at least two grains with `{prefix}I` columns, this series has {} (write \
             the series with --grains-out all{})",
            input.display(),
            grains.len(),
            if name == "sensor" { " --sensors all" } else { "" }
        );
    }
    let mut t = Vec::new();
    let mut rows: Vec<Vec<f64>> = Vec::new();
    for rec in rd.records() {
        let rec = rec?;
        t.push(
            rec[0]
                .parse::<f64>()
                .with_context(|| format!("bad time `{}`", &rec[0]))?,
        );
        rows.push(
            grains
                .iter()
                .map(|&(_, i)| {
                    rec[i]
                        .parse::<f64>()
                        .with_context(|| format!("bad value `{}`", &rec[i]))
                })
                .collect::<Result<_>>()?,
        );
    }
    if t.len() < 2 {
        bail!(
            "{}: a space–time map needs at least two rows of the series",
            input.display()
        );
    }
    let bins = t.len().min(MAX_COLUMNS);
    let per = t.len().div_ceil(bins);
    let (t0, t1) = (t[0], t[t.len() - 1]);
    let peak = rows.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs()));
    let floor = peak * 1e-6;
    let mut cells = Vec::with_capacity(bins * grains.len());
    let columns = rows.chunks(per).len();
    let dx = (t1 - t0) / columns as f64;
    for (b, chunk) in rows.chunks(per).enumerate() {
        let tb = t0 + (b as f64 + 0.5) * dx;
        for (k, &(g, _)) in grains.iter().enumerate() {
            let x = chunk
                .iter()
                .map(|r| r[k])
                .fold(0.0f64, |m, x| if x.abs() > m.abs() { x } else { m });
            let value = if log {
                x.abs().max(floor).max(f64::MIN_POSITIVE).log10()
            } else {
                x
            };
            cells.push((tb, g as f64, Some(value)));
        }
    }
    let bar = if log {
        format!("log10 |{label}|")
    } else {
        label.to_string()
    };
    let n = grains.len() as u32;
    let height = (160 + 8 * n).clamp(420, 1000);
    on_canvas!(out, (1200, height), |root| {
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        heatmap(
            &root,
            &format!("{what} along the chain"),
            &bar,
            "time (µs)",
            "grain",
            &cells,
            // (A hair wider than the bins, so no background shows between
            // columns.)
            dx * 1.01,
            1.0,
            true,
        )?;
        root.present().with_context(|| format!("write {}", out.display()))?;
        Ok(())
    })
}
