//! Several designed chains drawn to scale, each with its force history.

use super::{chain::draw_grains, register_fonts};
use anyhow::{Context, Result, anyhow};
use plotters::prelude::*;
use std::path::Path;

/// One row of [`chains`]: a label, radii (mm), materials, and the force
/// between grains N − 1 and N over time (µs, kN).
pub type ChainRow = (String, Vec<f64>, Vec<String>, Vec<(f64, f64)>);

/// Chains drawn to scale, one row each (a label, radii in mm, and the
/// material of each grain when they differ: one colour per material), and
/// below them each chain's force between grains N − 1 and N over time.
pub fn chains(rows: &[ChainRow], out: &Path) -> Result<()> {
    register_fonts();
    let length = rows
        .iter()
        .map(|r| r.1.iter().map(|x| 2.0 * x).sum::<f64>())
        .fold(0.0, f64::max);
    let rmax = rows.iter().flat_map(|r| r.1.iter().copied()).fold(0.0, f64::max);
    on_canvas!(out, (1400, 260 * rows.len() as u32 + 420), |root| {
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let (top, bottom) = root.split_vertically(260 * rows.len() as u32);
        let palette = [BLUE, RED, RGBColor(0, 140, 0), RGBColor(200, 120, 0), MAGENTA];
        let line_colors = [BLUE, RED, RGBColor(0, 140, 0), MAGENTA];
        let mut names: Vec<String> = rows.iter().flat_map(|r| r.2.iter().cloned()).collect();
        names.sort();
        names.dedup();
        for (area, (label, radii, mats, _)) in top.split_evenly((rows.len(), 1)).iter().zip(rows) {
            let pad = 0.04 * length;
            let mut chart = ChartBuilder::on(area)
                .caption(
                    if names.len() > 1 {
                        format!("{label} (colours: {})", names.join(", "))
                    } else {
                        label.clone()
                    },
                    ("sans-serif", 20),
                )
                .margin(12)
                .x_label_area_size(35)
                .build_cartesian_2d(-pad..length + pad, -1.3 * rmax..1.3 * rmax)
                .map_err(|e| anyhow!("{e}"))?;
            chart
                .configure_mesh()
                .disable_mesh()
                .disable_y_axis()
                .x_desc("position along the chain (mm)")
                .label_style(("sans-serif", 14))
                .draw()
                .map_err(|e| anyhow!("{e}"))?;
            draw_grains(&mut chart, radii, length + 2.0 * pad, |i| {
                mats.get(i)
                    .and_then(|m| names.iter().position(|n| n == m))
                    .map_or(BLUE, |k| palette[k % palette.len()])
            })?;
        }
        let t_max = rows
            .iter()
            .flat_map(|r| r.3.iter().map(|p| p.0))
            .fold(0.0, f64::max)
            .max(1e-9);
        let f_max = rows
            .iter()
            .flat_map(|r| r.3.iter().map(|p| p.1))
            .fold(0.0, f64::max)
            .max(1e-12);
        let mut chart = ChartBuilder::on(&bottom)
            .caption("force between grains N − 1 and N", ("sans-serif", 20))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(80)
            .build_cartesian_2d(0.0..t_max, 0.0..1.05 * f_max)
            .map_err(|e| anyhow!("{e}"))?;
        chart
            .configure_mesh()
            .x_desc("time (µs)")
            .y_desc("force (kN)")
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(|e| anyhow!("{e}"))?;
        for (k, (label, _, _, series)) in rows.iter().enumerate() {
            let c = line_colors[k % line_colors.len()];
            chart
                .draw_series(LineSeries::new(series.iter().copied(), c.stroke_width(2)))
                .map_err(|e| anyhow!("{e}"))?
                .label(label.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 15))
            .draw()
            .map_err(|e| anyhow!("{e}"))?;
        root.present().with_context(|| format!("write {}", out.display()))?;
        Ok(())
    })
}
