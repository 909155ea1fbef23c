//! A design search's best objective against the evaluations made.

use super::{decade_ceil, decade_floor, register_fonts};
use anyhow::{Context, Result, anyhow, bail};
use plotters::prelude::*;
use std::path::Path;

/// A design search's convergence: every evaluation's objective (grey) and
/// the best so far (line) against the evaluation count, log scale; the
/// best uniform taper as a dashed level where there is one.
pub fn convergence(objectives: &[f64], what: &str, taper: Option<f64>, out: &Path) -> Result<()> {
    register_fonts();
    let ok: Vec<(f64, f64)> = objectives
        .iter()
        .enumerate()
        .filter(|(_, v)| v.is_finite() && **v > 0.0 && **v < hertzchain_design::PENALTY)
        .map(|(i, v)| (i as f64, *v))
        .collect();
    if ok.is_empty() {
        bail!("no evaluation gave the objective: nothing to draw");
    }
    let mut best = f64::INFINITY;
    let running: Vec<(f64, f64)> = ok
        .iter()
        .map(|&(i, v)| {
            best = best.min(v);
            (i, best)
        })
        .collect();
    let lo = ok
        .iter()
        .map(|p| p.1)
        .fold(f64::INFINITY, f64::min)
        .min(taper.unwrap_or(f64::INFINITY));
    let hi = ok.iter().map(|p| p.1).fold(0.0, f64::max).max(taper.unwrap_or(0.0));
    on_canvas!(out, (1000, 640), |root| {
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let n = objectives.len() as f64;
        let mut chart = ChartBuilder::on(&root)
            .caption(format!("design search: {what}"), ("sans-serif", 26))
            .margin(20)
            .x_label_area_size(50)
            .y_label_area_size(90)
            .build_cartesian_2d(0.0..n, (decade_floor(lo)..decade_ceil(hi)).log_scale())
            .map_err(|e| anyhow!("{e}"))?;
        chart
            .configure_mesh()
            .x_desc("evaluation")
            .y_desc(what.to_string())
            .label_style(("sans-serif", 15))
            .draw()
            .map_err(|e| anyhow!("{e}"))?;
        chart
            .draw_series(ok.iter().map(|&p| Circle::new(p, 2, RGBColor(170, 170, 170).filled())))
            .map_err(|e| anyhow!("{e}"))?
            .label("every evaluation")
            .legend(|(x, y)| Circle::new((x + 10, y), 3, RGBColor(170, 170, 170).filled()));
        chart
            .draw_series(LineSeries::new(running, BLUE.stroke_width(3)))
            .map_err(|e| anyhow!("{e}"))?
            .label("best so far")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(3)));
        if let Some(t) = taper {
            chart
                .draw_series(DashedLineSeries::new(vec![(0.0, t), (n, t)], 8, 6, RED.stroke_width(2)))
                .map_err(|e| anyhow!("{e}"))?
                .label("best uniform taper")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 16))
            .draw()
            .map_err(|e| anyhow!("{e}"))?;
        root.present().with_context(|| format!("write {}", out.display()))?;
        Ok(())
    })
}
