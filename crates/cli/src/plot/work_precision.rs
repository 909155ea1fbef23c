//! The work–precision diagram: wall time against the error of T_N and F_N
//! for each integrator setting.

use super::{decade_ceil, decade_floor, register_fonts};
use anyhow::{Context, Result, anyhow};
use hertzchain_study::bench::BenchPoint;
use plotters::prelude::*;
use std::path::Path;

/// Work–precision diagram: error against wall time, one panel per scene,
/// one line per integrator, the default and the paper's protocol marked.
pub fn work_precision(points: &[BenchPoint], out: &Path) -> Result<()> {
    register_fonts();
    let mut scenes: Vec<&str> = points.iter().map(|p| p.scene.as_str()).collect();
    scenes.dedup();
    let cols = 3;
    let rows = scenes.len().div_ceil(cols);
    on_canvas!(out, (1500, 480 * rows as u32), |root| {
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let root = root
            .titled(
                "Work–precision: relative error of T_N and F_N (max of the two) vs wall time",
                ("sans-serif", 26),
            )
            .map_err(|e| anyhow!("{e}"))?;
        let panels = root.split_evenly((rows, cols));
        let floor = 1e-13;
        for (panel, scene) in panels.iter().zip(&scenes) {
            let pts: Vec<&BenchPoint> = points.iter().filter(|p| p.scene == *scene).collect();
            let (tmin, tmax) = pts
                .iter()
                .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.wall_s), b.max(p.wall_s)));
            let emax = pts.iter().map(|p| p.ratio_err().max(floor)).fold(f64::MIN, f64::max);
            let mut chart = ChartBuilder::on(panel)
                .caption(*scene, ("sans-serif", 22))
                .margin(12)
                .x_label_area_size(45)
                .y_label_area_size(70)
                .build_cartesian_2d(
                    (decade_floor(tmin)..decade_ceil(tmax)).log_scale(),
                    (floor..decade_ceil(emax.max(1e-6))).log_scale(),
                )
                .map_err(|e| anyhow!("{e}"))?;
            chart
                .configure_mesh()
                .x_desc("wall time per run (s)")
                .y_desc("relative error")
                .x_label_formatter(&|x| format!("{x:.0e}"))
                .y_label_formatter(&|y| format!("{y:.0e}"))
                .label_style(("sans-serif", 15))
                .draw()
                .map_err(|e| anyhow!("{e}"))?;
            for (integrator, color) in [("verlet", BLUE), ("rk45", RED)] {
                let mut line: Vec<(f64, f64)> = pts
                    .iter()
                    .filter(|p| {
                        p.integrator == integrator && p.setting.starts_with(['d', 'r']) && p.setting != "default"
                    })
                    .map(|p| (p.wall_s, p.ratio_err().max(floor)))
                    .collect();
                line.sort_by(|a, b| a.0.total_cmp(&b.0));
                chart
                    .draw_series(LineSeries::new(line.clone(), color.stroke_width(2)))
                    .map_err(|e| anyhow!("{e}"))?
                    .label(if integrator == "verlet" {
                        "velocity Verlet (dt)"
                    } else {
                        "RK45 (rtol)"
                    })
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
                chart
                    .draw_series(line.iter().map(|&(x, y)| Circle::new((x, y), 4, color.filled())))
                    .map_err(|e| anyhow!("{e}"))?;
            }
            for (setting, color, label) in [
                ("default", GREEN, "Verlet default step"),
                ("paper protocol", BLACK, "paper: dt = 10 ps to 1 ms"),
            ] {
                if let Some(p) = pts.iter().find(|p| p.setting == setting) {
                    chart
                        .draw_series(std::iter::once(TriangleMarker::new(
                            (p.wall_s, p.ratio_err().max(floor)),
                            9,
                            color.filled(),
                        )))
                        .map_err(|e| anyhow!("{e}"))?
                        .label(label)
                        .legend(move |(x, y)| TriangleMarker::new((x + 10, y), 6, color.filled()));
                }
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 14))
                .position(SeriesLabelPosition::UpperRight)
                .draw()
                .map_err(|e| anyhow!("{e}"))?;
        }
        root.present().with_context(|| format!("write {}", out.display()))?;
        Ok(())
    })
}
