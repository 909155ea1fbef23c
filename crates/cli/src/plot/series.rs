//! Time series of a series CSV, one panel per column.

use super::{phase::tick_decimals, register_fonts};
use anyhow::{Context, Result, anyhow};
use plotters::prelude::*;
use std::path::Path;

/// Time series of a `hertzchain run --series` CSV (the analogue of Figs.
/// 2–5): one panel per chosen column against `t_us`.
/// A series column's panel title and axis label: the quantity with its
/// unit and the grain or contact it belongs to (`ke_j_g20` → "kinetic
/// energy of grain 20", "kinetic energy (J)").
pub(super) fn column_label(column: &str) -> (String, String) {
    const NAMES: [(&str, &str, &str); 16] = [
        ("u_mm_g", "displacement", "mm"),
        ("v_mm_per_us_g", "velocity", "mm/µs"),
        ("ke_j_g", "kinetic energy", "J"),
        ("f_net_kn_g", "net force", "kN"),
        ("delta_mm_c", "overlap δ", "mm"),
        ("rate_mm_per_us_c", "overlap rate dδ/dt", "mm/µs"),
        ("force_kn_c", "contact force", "kN"),
        ("mode_c", "branch (0 open, 1 loading, 2 unloading, 3 sliding)", "code"),
        ("ke_total_j", "total kinetic energy", "J"),
        ("pe_j", "stored energy (elastic, and a body force's)", "J"),
        ("e_total_j", "total energy", "J"),
        ("work_in_j", "work done by the drive", "J"),
        ("dissipated_omega_j", "energy lost to ω", "J"),
        ("dissipated_dashpot_j", "energy lost to dashpots", "J"),
        ("dissipated_drag_j", "energy lost to drag", "J"),
        ("t_us", "time", "µs"),
    ];
    for (prefix, name, unit) in NAMES {
        if let Some(rest) = column.strip_prefix(prefix) {
            let whose = match (prefix.ends_with("_g"), prefix.ends_with("_c"), rest) {
                (true, _, g) if !g.is_empty() => format!(" of grain {g}"),
                (_, true, c) if !c.is_empty() => format!(" at contact {c}"),
                _ => String::new(),
            };
            let quantity = if unit == "code" {
                name.to_string()
            } else {
                format!("{name} ({unit})")
            };
            return (format!("{name}{whose}"), quantity);
        }
    }
    (column.to_string(), column.to_string())
}

pub fn series(input: &Path, columns: Option<&str>, out: &Path) -> Result<()> {
    register_fonts();
    let mut rd = csv::Reader::from_path(input).with_context(|| format!("read {}", input.display()))?;
    let header: Vec<String> = rd.headers()?.iter().map(String::from).collect();
    if header.first().map(String::as_str) != Some("t_us") {
        anyhow::bail!(
            "{}: not a hertzchain series (the first column must be t_us)",
            input.display()
        );
    }
    let wanted: Vec<usize> = match columns {
        Some(list) => list
            .split(',')
            .map(|c| {
                header.iter().position(|h| h == c.trim()).with_context(|| {
                    format!(
                        "--columns: `{c}` is not a column of {} (columns: {})",
                        input.display(),
                        header[1..].join(", ")
                    )
                })
            })
            .collect::<Result<_>>()?,
        None => (1..header.len()).filter(|&i| header[i].starts_with("ke_j_g")).collect(),
    };
    if wanted.is_empty() {
        anyhow::bail!("no columns to draw: pass --columns");
    }
    let mut data: Vec<Vec<(f64, f64)>> = vec![Vec::new(); wanted.len()];
    for rec in rd.records() {
        let rec = rec?;
        let t: f64 = rec[0].parse().with_context(|| format!("bad time `{}`", &rec[0]))?;
        for (k, &i) in wanted.iter().enumerate() {
            let y: f64 = rec[i].parse().with_context(|| format!("bad value `{}`", &rec[i]))?;
            data[k].push((t, y));
        }
    }
    on_canvas!(out, (1200, 60 + 300 * wanted.len() as u32), |root| {
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let panels = root.split_evenly((wanted.len(), 1));
        for ((panel, &i), pts) in panels.iter().zip(&wanted).zip(&data) {
            let (t0, t1) = pts
                .iter()
                .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.0), b.max(p.0)));
            let (y0, y1) = pts
                .iter()
                .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.1), b.max(p.1)));
            let pad = ((y1 - y0) * 0.05).max(1e-300);
            let (title, quantity) = column_label(&header[i]);
            let yticks = tick_decimals(y0 - pad, y1 + pad, 10);
            let mut chart = ChartBuilder::on(panel)
                .caption(&title, ("sans-serif", 20))
                .margin(10)
                .x_label_area_size(40)
                .y_label_area_size(90)
                .build_cartesian_2d(t0..t1.max(t0 + 1e-12), y0 - pad..y1 + pad)
                .map_err(|e| anyhow!("{e}"))?;
            chart
                .configure_mesh()
                .x_desc("time (µs)")
                .y_desc(quantity.as_str())
                .y_label_formatter(&|y| yticks(*y))
                .label_style(("sans-serif", 14))
                .draw()
                .map_err(|e| anyhow!("{e}"))?;
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), BLUE.stroke_width(2)))
                .map_err(|e| anyhow!("{e}"))?;
        }
        root.present().with_context(|| format!("write {}", out.display()))?;
        Ok(())
    })
}
