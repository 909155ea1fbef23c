//! Several columns of several series files in one panel (Figs. 2–3).

use super::{decade_ceil, decade_floor, phase::tick_decimals, register_fonts, series::column_label};
use anyhow::{Context, Result, anyhow, bail};
use plotters::prelude::*;
use std::path::Path;

/// Several series' columns on one axis (the paper's Figs. 2–3 overlay the
/// tapers): each curve `(file, column, label)`, the y axis log-scaled with
/// `log_y` (values ≤ 0 dropped there), labelled by the first column's
/// quantity and unit.
pub fn overlay(
    curves: &[(std::path::PathBuf, String, String)],
    log_y: bool,
    title: Option<&str>,
    out: &Path,
) -> Result<()> {
    register_fonts();
    if curves.is_empty() {
        bail!("give at least one --input FILE:COLUMN[:LABEL]");
    }
    let mut data: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for (file, column, label) in curves {
        let mut rd = csv::Reader::from_path(file).with_context(|| format!("read {}", file.display()))?;
        let header: Vec<String> = rd.headers()?.iter().map(String::from).collect();
        let Some(k) = header.iter().position(|h| h == column) else {
            bail!("{}: no column {column} (it has {})", file.display(), header.join(", "));
        };
        let mut pts = Vec::new();
        for rec in rd.records() {
            let rec = rec?;
            let t: f64 = rec[0].parse().with_context(|| format!("bad time `{}`", &rec[0]))?;
            let y: f64 = rec[k].parse().with_context(|| format!("bad value `{}`", &rec[k]))?;
            if !log_y || y > 0.0 {
                pts.push((t, y));
            }
        }
        data.push((label.clone(), pts));
    }
    let all: Vec<(f64, f64)> = data.iter().flat_map(|d| d.1.iter().copied()).collect();
    if all.is_empty() {
        bail!("nothing to draw");
    }
    let (x0, x1) = all
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.0), b.max(p.0)));
    // (Time from the start, also where a log axis dropped the first values.)
    let x0 = if x0 > 0.0 { 0.0 } else { x0 };
    let (y0, y1) = all
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.1), b.max(p.1)));
    let (name, quantity) = column_label(&curves[0].1);
    on_canvas!(out, (1100, 700), |root| {
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let caption = title.map_or(name, String::from);
        let colors = [BLUE, RED, RGBColor(0, 140, 0), MAGENTA, RGBColor(200, 120, 0)];
        macro_rules! draw {
            ($chart:expr, $yfmt:expr) => {{
                let mut chart = $chart;
                chart
                    .configure_mesh()
                    .x_desc("time (µs)")
                    .y_desc(quantity.as_str())
                    .y_label_formatter($yfmt)
                    .label_style(("sans-serif", 15))
                    .draw()
                    .map_err(|e| anyhow!("{e}"))?;
                for (k, (label, pts)) in data.iter().enumerate() {
                    let c = colors[k % colors.len()];
                    chart
                        // (1 px: thicker polylines get miter spikes at the sharp
                        // dips a log axis makes of near-zero values.)
                        .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(1)))
                        .map_err(|e| anyhow!("{e}"))?
                        .label(label.clone())
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
                }
                chart
                    .configure_series_labels()
                    .position(SeriesLabelPosition::UpperRight)
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .label_font(("sans-serif", 16))
                    .draw()
                    .map_err(|e| anyhow!("{e}"))?;
            }};
        }
        let mut builder = ChartBuilder::on(&root);
        builder
            .caption(caption, ("sans-serif", 24))
            .margin(20)
            .x_label_area_size(50)
            .y_label_area_size(100);
        if log_y {
            let lo = (y1 * 1e-6).max(y0);
            // Values far below the axis would be drawn as lines through it:
            // hold them at its bottom.
            let floor = decade_floor(lo);
            for d in &mut data {
                for p in &mut d.1 {
                    p.1 = p.1.max(floor);
                }
            }
            // Decades as 1e-5, not the rounding of their logarithm.
            let fmt = |v: &f64| format!("{:.0e}", v);
            draw!(
                builder
                    .build_cartesian_2d(x0..x1, (decade_floor(lo)..decade_ceil(y1)).log_scale())
                    .map_err(|e| anyhow!("{e}"))?,
                &fmt
            );
        } else {
            let pad = 0.05 * (y1 - y0).max(1e-300);
            let ticks = tick_decimals(y0 - pad, y1 + pad, 10);
            let fmt = |v: &f64| ticks(*v);
            draw!(
                builder
                    .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))
                    .map_err(|e| anyhow!("{e}"))?,
                &fmt
            );
        }
        root.present().with_context(|| format!("write {}", out.display()))?;
        Ok(())
    })
}
