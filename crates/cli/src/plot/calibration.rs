//! A calibration's fit: per signal the data, the start's and the best
//! fit's simulations against time, and the residuals beneath.

use super::register_fonts;
use anyhow::{Context, Result, anyhow};
use plotters::prelude::*;
use std::path::Path;

/// The range of `v` with a margin (a flat signal gets a unit one).
fn span<'a>(v: impl Iterator<Item = &'a f64>) -> (f64, f64) {
    let (lo, hi) = v.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
    let pad = if hi > lo {
        0.06 * (hi - lo)
    } else {
        1.0f64.max(hi.abs()) * 0.1
    };
    (lo - pad, hi + pad)
}

/// An axis label of `v` on an axis reaching `m` in magnitude: exponent
/// notation for small or large values, so no two labels read alike.
fn label(v: f64, m: f64) -> String {
    if m > 0.0 && !(1e-2..1e4).contains(&m) {
        format!("{v:.1e}")
    } else {
        format!("{v}")
    }
}

/// Draws `cal`'s traces into `out` (PNG, or SVG by its name).
pub fn calibration(cal: &hertzchain_calibrate::Calibration, out: &Path) -> Result<()> {
    register_fonts();
    let n = cal.traces.len().max(1);
    let t = &cal.t_us;
    let (t0, t1) = (t[0], t[t.len() - 1]);
    on_canvas!(out, (1100, 520 * n as u32), |root| {
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let panels = root.split_evenly((n, 1));
        for (tr, area) in cal.traces.iter().zip(panels) {
            let (top, bottom) = area.split_vertically(area.dim_in_pixel().1 * 68 / 100);
            let (lo, hi) = span(tr.data.iter().chain(&tr.best).chain(&tr.start));
            let mut chart = ChartBuilder::on(&top)
                .caption(
                    format!(
                        "{} against {} (residual RMS {:.3e})",
                        tr.data_column,
                        tr.series_column,
                        cal.residual_rms_by_signal
                            .get(&tr.data_column)
                            .copied()
                            .unwrap_or(f64::NAN)
                    ),
                    ("sans-serif", 22),
                )
                .margin(14)
                .x_label_area_size(10)
                .y_label_area_size(90)
                .build_cartesian_2d(t0..t1, lo..hi)
                .map_err(|e| anyhow!("{e}"))?;
            let big = lo.abs().max(hi.abs());
            chart
                .configure_mesh()
                .y_desc(tr.data_column.clone())
                .y_label_formatter(&|v| label(*v, big))
                .x_labels(0)
                .label_style(("sans-serif", 15))
                .draw()
                .map_err(|e| anyhow!("{e}"))?;
            chart
                .draw_series(
                    t.iter()
                        .zip(&tr.data)
                        .map(|(&x, &y)| Circle::new((x, y), 2, RGBColor(120, 120, 120).filled())),
                )
                .map_err(|e| anyhow!("{e}"))?
                .label("data")
                .legend(|(x, y)| Circle::new((x + 10, y), 3, RGBColor(120, 120, 120).filled()));
            chart
                .draw_series(DashedLineSeries::new(
                    t.iter().copied().zip(tr.start.iter().copied()),
                    8,
                    5,
                    RED.stroke_width(2),
                ))
                .map_err(|e| anyhow!("{e}"))?
                .label("start")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(2)));
            chart
                .draw_series(LineSeries::new(
                    t.iter().copied().zip(tr.best.iter().copied()),
                    BLUE.stroke_width(2),
                ))
                .map_err(|e| anyhow!("{e}"))?
                .label("best fit")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2)));
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 15))
                .draw()
                .map_err(|e| anyhow!("{e}"))?;
            let res: Vec<f64> = tr.best.iter().zip(&tr.data).map(|(b, d)| b - d).collect();
            let (rlo, rhi) = span(res.iter());
            let m = rlo.abs().max(rhi.abs());
            let mut chart = ChartBuilder::on(&bottom)
                .margin(14)
                .x_label_area_size(45)
                .y_label_area_size(90)
                .build_cartesian_2d(t0..t1, -m..m)
                .map_err(|e| anyhow!("{e}"))?;
            chart
                .configure_mesh()
                .x_desc("t_data (µs)")
                .y_desc("best − data")
                .y_label_formatter(&|v| label(*v, m))
                .label_style(("sans-serif", 15))
                .draw()
                .map_err(|e| anyhow!("{e}"))?;
            chart
                .draw_series(LineSeries::new(vec![(t0, 0.0), (t1, 0.0)], BLACK.stroke_width(1)))
                .map_err(|e| anyhow!("{e}"))?;
            chart
                .draw_series(t.iter().zip(&res).map(|(&x, &y)| Circle::new((x, y), 2, BLUE.filled())))
                .map_err(|e| anyhow!("{e}"))?;
        }
        root.present().with_context(|| format!("write {}", out.display()))?;
        Ok(())
    })
}
