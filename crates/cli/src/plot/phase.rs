//! Phase diagrams: heat maps of a sweep's results over two of its axes
//! (Figs. 6–7), faceted by a third.

use super::register_fonts;
use anyhow::{Context, Result, anyhow, bail};
use plotters::prelude::*;
use std::path::Path;

/// Smallest positive spacing of a set of axis values (0.01 if there is one value).
pub(super) fn spacing(v: &[f64]) -> f64 {
    let mut s: Vec<f64> = v.to_vec();
    s.sort_by(f64::total_cmp);
    let d = s
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|d| *d > 0.0)
        .fold(f64::INFINITY, f64::min);
    if d.is_finite() { d } else { 0.01 }
}

/// A heatmap with a colour bar: `cells` are (x, y, value), drawn as boxes
/// of size dx × dy; missing values are grey.
#[allow(clippy::too_many_arguments)]
pub(super) fn heatmap<DB: DrawingBackend>(
    panel: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    bar_desc: &str,
    x_desc: &str,
    y_desc: &str,
    cells: &[(f64, f64, Option<f64>)],
    dx: f64,
    dy: f64,
    integer_y: bool,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    use plotters::style::colors::colormaps::ViridisRGB;
    let width = panel.dim_in_pixel().0;
    let (area, bar) = panel.split_horizontally(width - 110);
    let (x0, x1) = cells
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), c| (a.min(c.0), b.max(c.0)));
    let (y0, y1) = cells
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), c| (a.min(c.1), b.max(c.1)));
    let (vmin, vmax) = cells
        .iter()
        .filter_map(|c| c.2)
        .fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(v), b.max(v)));
    let (vmin, vmax) = if vmin <= vmax {
        (vmin, vmax.max(vmin + 1e-12))
    } else {
        (0.0, 1.0)
    };
    let mut chart = ChartBuilder::on(&area)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(45)
        .y_label_area_size(55)
        .build_cartesian_2d(x0 - dx / 2.0..x1 + dx / 2.0, y0 - dy / 2.0..y1 + dy / 2.0)
        .map_err(|e| anyhow!("{e}"))?;
    // Whole-number axes label whole numbers only (a single N would
    // otherwise read "5 5 5 5").
    let yfmt = |y: &f64| {
        if !integer_y {
            format!("{y:.2}")
        } else if (y - y.round()).abs() < 1e-6 {
            format!("{y:.0}")
        } else {
            String::new()
        }
    };
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_labels(6)
        .y_label_formatter(&yfmt)
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    chart
        .draw_series(cells.iter().map(|&(x, y, v)| {
            let color = match v {
                Some(v) => ViridisRGB::get_color_normalized(v, vmin, vmax),
                None => RGBColor(200, 200, 200),
            };
            Rectangle::new(
                [(x - dx / 2.0, y - dy / 2.0), (x + dx / 2.0, y + dy / 2.0)],
                color.filled(),
            )
        }))
        .map_err(|e| anyhow!("{e}"))?;
    let mut cb = ChartBuilder::on(&bar)
        .caption(bar_desc, ("sans-serif", 14))
        .margin_top(14)
        .margin_bottom(55)
        .margin_right(10)
        .margin_left(10)
        .right_y_label_area_size(78)
        .build_cartesian_2d(0.0..1.0, vmin..vmax)
        .map_err(|e| anyhow!("{e}"))?;
    // The bar first, then its labels, so no rectangle covers a label.
    let k = 100;
    cb.draw_series((0..k).map(|i| {
        let lo = vmin + (vmax - vmin) * i as f64 / k as f64;
        let hi = vmin + (vmax - vmin) * (i + 1) as f64 / k as f64;
        Rectangle::new(
            [(0.0, lo), (1.0, hi)],
            ViridisRGB::get_color_normalized(lo, vmin, vmax).filled(),
        )
    }))
    .map_err(|e| anyhow!("{e}"))?;
    let ticks = tick_decimals(vmin, vmax, 6);
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .set_tick_mark_size(LabelAreaPosition::Right, 6)
        .y_labels(6)
        .y_label_formatter(&|y| ticks(*y))
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    Ok(())
}

/// A tick formatter for `labels` ticks over [lo, hi] with as many decimals
/// as their spacing needs (so neighbouring ticks never print alike), in
/// scientific notation for very small or large values.
pub(super) fn tick_decimals(lo: f64, hi: f64, labels: usize) -> impl Fn(f64) -> String {
    let spacing = ((hi - lo) / labels.max(1) as f64).abs().max(f64::MIN_POSITIVE);
    let big = lo.abs().max(hi.abs());
    let scientific = !(1e-3..1e5).contains(&big);
    let decimals = (-(spacing.log10().floor() as i32)).clamp(0, 10) as usize;
    move |y: f64| {
        if y == 0.0 {
            "0".to_string()
        } else if scientific {
            format!("{y:.2e}")
        } else {
            format!("{y:.decimals$}")
        }
    }
}

/// The value of each swept key at every finished point of a sweep, and its
/// T_N and F_N: what the sweep plots draw from.
pub(super) struct Swept<'c> {
    pub(super) ckpt: &'c hertzchain_study::sweep::Checkpoint,
}

impl Swept<'_> {
    /// The axis of `key` (path or short name), or an error listing the axes.
    pub(super) fn axis(&self, key: &str) -> Result<usize> {
        let axes = &self.ckpt.config.axes;
        let want = hertzchain_study::sweep::Axis::path(key);
        axes.iter().position(|a| a.key == want).ok_or_else(|| {
            anyhow!(
                "`{key}` is not an axis of this sweep; its axes: {}",
                axes.iter().map(|a| a.column()).collect::<Vec<_>>().join(", ")
            )
        })
    }
    /// Every axis but `used` must have one value (or be drawn).
    pub(super) fn others_fixed(&self, used: &[usize]) -> Result<()> {
        for (k, a) in self.ckpt.config.axes.iter().enumerate() {
            if !used.contains(&k) && a.values.len() > 1 {
                bail!(
                    "axis {} has {} values and is not drawn: give it as an axis of the plot (--x, --y, --facet or --by)",
                    a.column(),
                    a.values.len()
                );
            }
        }
        Ok(())
    }
    fn values(&self, k: usize) -> Vec<f64> {
        let a = &self.ckpt.config.axes[k].values;
        (0..a.len()).map(|i| a.real(i)).collect()
    }
    /// (coordinate indices, T_N, F_N) of each finished point.
    fn rows(&self) -> impl Iterator<Item = (Vec<usize>, Option<f64>, Option<f64>)> + '_ {
        self.ckpt
            .results
            .iter()
            .flatten()
            .map(|r| (self.ckpt.config.coords(r.index), r.t_n, r.f_n))
    }
    /// Each point's coordinates and the output `y` (t_n, f_n or
    /// transmission).
    pub(super) fn outputs<'a>(&'a self, y: &'a str) -> impl Iterator<Item = (Vec<usize>, Option<f64>)> + 'a {
        self.ckpt.results.iter().flatten().map(move |r| {
            let v = match y {
                "t_n" => r.t_n,
                "f_n" => r.f_n,
                _ => r.transmission,
            };
            (self.ckpt.config.coords(r.index), v)
        })
    }
}

/// An axis label: the paper's symbols for its three axes, else the key.
pub(super) fn axis_label(column: &str) -> String {
    match column {
        "grains" => "grains N".into(),
        "taper" => "taper q".into(),
        "omega" => "ω".into(),
        other => other.into(),
    }
}

/// Phase diagrams of a sweep: T_N and F_N over two swept keys as heatmaps
/// with colour bars, one row per value of a third (default: q across, N
/// up, one row per ω — Doney & Sen Figs. 6 and 7).
pub fn phase(
    ckpt: &hertzchain_study::sweep::Checkpoint,
    out: &Path,
    x: &str,
    y: &str,
    facet: Option<&str>,
) -> Result<()> {
    register_fonts();
    let sw = Swept { ckpt };
    let (kx, ky) = (sw.axis(x)?, sw.axis(y)?);
    let kf = match facet {
        Some(f) => Some(sw.axis(f)?),
        None => None,
    };
    if kx == ky || kf == Some(kx) || kf == Some(ky) {
        bail!("--x, --y and --facet must be three different axes");
    }
    let used: Vec<usize> = [Some(kx), Some(ky), kf].into_iter().flatten().collect();
    sw.others_fixed(&used)?;
    let axes = &ckpt.config.axes;
    let facets: Vec<Option<usize>> = match kf {
        Some(k) => (0..axes[k].values.len()).map(Some).collect(),
        None => vec![None],
    };
    let rows = facets.len();
    on_canvas!(out, (1400, 60 + 400 * rows as u32), |root| {
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let title = if (axes[kx].column(), axes[ky].column()) == ("taper", "grains") {
            let kind = if ckpt.config.is_inverse() {
                "inverse chains"
            } else {
                "tapered chains"
            };
            format!("Transmitted kinetic energy T_N and force F_N, {kind}")
        } else {
            format!(
                "T_N and F_N over {} and {}",
                axis_label(axes[kx].column()),
                axis_label(axes[ky].column())
            )
        };
        let root = root.titled(&title, ("sans-serif", 28)).map_err(|e| anyhow!("{e}"))?;
        let panels = root.split_evenly((rows, 2));
        let (dx, dy) = (spacing(&sw.values(kx)), spacing(&sw.values(ky)));
        let integer_y = matches!(axes[ky].values, hertzchain_study::sweep::AxisValues::Int(_));
        for (r, f) in facets.iter().enumerate() {
            let at = match (kf, f) {
                (Some(k), Some(j)) => format!(" at {} = {}", axis_label(axes[k].column()), axes[k].values.text(*j)),
                _ => String::new(),
            };
            for (c, which) in ["T_N", "F_N"].into_iter().enumerate() {
                let cells: Vec<(f64, f64, Option<f64>)> = sw
                    .rows()
                    .filter(|(co, _, _)| kf.zip(*f).is_none_or(|(k, j)| co[k] == j))
                    .map(|(co, t, fv)| {
                        (
                            axes[kx].values.real(co[kx]),
                            axes[ky].values.real(co[ky]),
                            if c == 0 { t } else { fv },
                        )
                    })
                    .collect();
                heatmap(
                    &panels[r * 2 + c],
                    &format!("{which}{at}"),
                    which,
                    &axis_label(axes[kx].column()),
                    &axis_label(axes[ky].column()),
                    &cells,
                    dx,
                    dy,
                    integer_y,
                )?;
            }
        }
        root.present().with_context(|| format!("write {}", out.display()))?;
        Ok(())
    })
}
