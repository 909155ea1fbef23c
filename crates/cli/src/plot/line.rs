//! A sweep's result against one of its axes, one line per value of another.

use super::{decade_ceil, decade_floor, phase::Swept, phase::axis_label, register_fonts};
use anyhow::{Context, Result, anyhow, bail};
use plotters::prelude::*;
use std::path::Path;

/// T_N or F_N of a sweep against one swept key, one curve per value of
/// another (`by`); log scale for the ratio.
pub fn line(ckpt: &hertzchain_study::sweep::Checkpoint, out: &Path, x: &str, y: &str, by: Option<&str>) -> Result<()> {
    register_fonts();
    let sw = Swept { ckpt };
    let kx = sw.axis(x)?;
    let kb = match by {
        Some(b) => Some(sw.axis(b)?),
        None => None,
    };
    if kb == Some(kx) {
        bail!("--x and --by must be different axes");
    }
    if !matches!(y, "t_n" | "f_n" | "transmission") {
        bail!("--y {y}: give t_n, f_n or transmission (a sweep of sine-driven scenes)");
    }
    let axes = &ckpt.config.axes;
    // An ensemble sweep's realisations (its last axis) are averaged: the
    // curve is the mean, with bars of ± one standard deviation.
    let ens = ckpt.config.ensemble.then(|| axes.len() - 1);
    if ens.is_some() && (ens == Some(kx) || ens == kb) {
        bail!("the realisations of an ensemble sweep are averaged, not drawn as an axis");
    }
    sw.others_fixed(&[Some(kx), kb, ens].into_iter().flatten().collect::<Vec<_>>())?;
    let groups: Vec<Option<usize>> = match kb {
        Some(k) => (0..axes[k].values.len()).map(Some).collect(),
        None => vec![None],
    };
    let mut curves: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    let mut bars: Vec<Vec<(f64, f64, f64)>> = Vec::new();
    for g in &groups {
        let mut by_x: std::collections::BTreeMap<usize, Vec<f64>> = std::collections::BTreeMap::new();
        for (co, v) in sw
            .outputs(y)
            .filter(|(co, _)| kb.zip(*g).is_none_or(|(k, j)| co[k] == j))
        {
            if let Some(v) = v {
                by_x.entry(co[kx]).or_default().push(v);
            }
        }
        let mut pts = Vec::new();
        let mut bar = Vec::new();
        for (j, vals) in by_x {
            let x = axes[kx].values.real(j);
            let Some(st) = hertzchain_study::ensemble::Stats::of(&vals) else {
                continue;
            };
            if st.mean > 0.0 {
                pts.push((x, st.mean));
                if ens.is_some() {
                    bar.push((x, (st.mean - st.sd).max(st.mean * 1e-3), st.mean + st.sd));
                }
            }
        }
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        bars.push(bar);
        let name = match (kb, g) {
            (Some(k), Some(j)) => format!("{} = {}", axis_label(axes[k].column()), axes[k].values.text(*j)),
            _ => y.to_uppercase(),
        };
        curves.push((name, pts));
    }
    let all: Vec<(f64, f64)> = curves.iter().flat_map(|c| c.1.iter().copied()).collect();
    if all.is_empty() {
        bail!("the sweep has no positive {y} values to draw");
    }
    let (x0, x1) = all
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.0), b.max(p.0)));
    let (y0, y1) = all
        .iter()
        .chain(
            bars.iter()
                .flatten()
                .flat_map(|&(x, lo, hi)| [(x, lo), (x, hi)])
                .collect::<Vec<_>>()
                .iter(),
        )
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.1), b.max(p.1)));
    let pad = if x1 > x0 { 0.02 * (x1 - x0) } else { 0.5 };
    on_canvas!(out, (1000, 700), |root| {
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let label = match y {
            "t_n" => "T_N",
            "f_n" => "F_N",
            _ => "transmission (RMS far-end / driven-wall force)",
        };
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("{label} against {}", axis_label(axes[kx].column())),
                ("sans-serif", 26),
            )
            .margin(16)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d((x0 - pad)..(x1 + pad), (decade_floor(y0)..decade_ceil(y1)).log_scale())
            .map_err(|e| anyhow!("{e}"))?;
        chart
            .configure_mesh()
            .x_desc(axis_label(axes[kx].column()))
            .y_desc(label)
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .label_style(("sans-serif", 16))
            .draw()
            .map_err(|e| anyhow!("{e}"))?;
        for (i, (name, pts)) in curves.iter().enumerate() {
            let color = Palette99::pick(i).to_rgba();
            chart
                .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
                .map_err(|e| anyhow!("{e}"))?
                .label(name.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled())))
                .map_err(|e| anyhow!("{e}"))?;
            chart
                .draw_series(
                    bars[i]
                        .iter()
                        .map(|&(x, lo, hi)| PathElement::new(vec![(x, lo), (x, hi)], color.stroke_width(2))),
                )
                .map_err(|e| anyhow!("{e}"))?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(|e| anyhow!("{e}"))?;
        root.present().with_context(|| format!("write {}", out.display()))?;
        Ok(())
    })
}
