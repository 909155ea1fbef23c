//! A chain drawn to scale between its walls (Fig. 1).

use super::register_fonts;
use anyhow::{Context, Result, anyhow};
use plotters::prelude::*;
use std::path::Path;

/// The chain itself (Fig. 1): grains as circles between two walls.
pub fn chain(radii: &[f64], out: &Path) -> Result<()> {
    register_fonts();
    let length: f64 = radii.iter().map(|r| 2.0 * r).sum();
    let rmax = radii.iter().copied().fold(0.0f64, f64::max);
    on_canvas!(out, (1400, 420), |root| {
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let pad = 0.08 * length;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!(
                    "N = {}, L = {length:.1} mm, R1 = {:.2} mm, R_N = {:.2} mm",
                    radii.len(),
                    radii[0],
                    radii[radii.len() - 1]
                ),
                ("sans-serif", 24),
            )
            .margin(20)
            .x_label_area_size(45)
            .build_cartesian_2d(-pad..length + pad, -1.6 * rmax..1.6 * rmax)
            .map_err(|e| anyhow!("{e}"))?;
        chart
            .configure_mesh()
            .disable_mesh()
            .disable_y_axis()
            .x_desc("z (mm)")
            .label_style(("sans-serif", 15))
            .draw()
            .map_err(|e| anyhow!("{e}"))?;
        draw_grains(
            &mut chart,
            radii,
            length + 2.0 * pad,
            |i| if i == 0 { RED } else { BLUE },
        )?;
        for x in [0.0, length] {
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [
                        (x - 0.01 * length * if x == 0.0 { 1.0 } else { -1.0 }, -1.4 * rmax),
                        (x, 1.4 * rmax),
                    ],
                    BLACK.filled(),
                )))
                .map_err(|e| anyhow!("{e}"))?;
        }
        root.present().with_context(|| format!("write {}", out.display()))?;
        Ok(())
    })
}

/// Draws grains of `radii` as touching circles from z = 0 along the x axis
/// of `chart` (whose x range spans `span_mm`), grain i in `color(i)`; the
/// pixel radius follows the x scale, so circles keep their aspect.
pub(super) fn draw_grains<DB: DrawingBackend>(
    chart: &mut ChartContext<
        '_,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    radii: &[f64],
    span_mm: f64,
    color: impl Fn(usize) -> RGBColor,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let (w, _) = chart.plotting_area().dim_in_pixel();
    let scale = w as f64 / span_mm;
    let mut z = 0.0;
    for (i, &r) in radii.iter().enumerate() {
        chart
            .draw_series(std::iter::once(Circle::new(
                (z + r, 0.0),
                (r * scale).max(1.0) as i32,
                color(i).stroke_width(2),
            )))
            .map_err(|e| anyhow!("{e}"))?;
        z += 2.0 * r;
    }
    Ok(())
}
