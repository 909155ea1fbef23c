//! Figures (plotters): PNG through the bitmap backend with the embedded
//! DejaVu Sans, or SVG when the output's name ends in `.svg`.
use std::path::Path;

use anyhow::{Context, Result, anyhow, bail};
use hertzchain_study::bench::BenchPoint;
use plotters::prelude::*;
use plotters::style::FontStyle;

/// Draws `$body` on a canvas `$root` of `$size` pixels writing `$out`: an
/// SVG file when its name ends in `.svg`, else a PNG. The body is expanded
/// once per backend (it is generic code), so `?` and `return` act on the
/// enclosing function.
macro_rules! on_canvas {
    ($out:expr, $size:expr, |$root:ident| $body:block) => {{
        let out: &std::path::Path = $out;
        let size: (u32, u32) = $size;
        if out.extension().is_some_and(|e| e.eq_ignore_ascii_case("svg")) {
            let $root = SVGBackend::new(out, size).into_drawing_area();
            $body
        } else {
            let $root = BitMapBackend::new(out, size).into_drawing_area();
            $body
        }
    }};
}

/// Registers the embedded font once; text then needs no system fonts.
pub fn register_fonts() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
        let _ = plotters::style::register_font("sans-serif", FontStyle::Bold, dejavu::sans::bold());
    });
}

fn decade_floor(x: f64) -> f64 {
    10f64.powf(x.log10().floor())
}
fn decade_ceil(x: f64) -> f64 {
    10f64.powf(x.log10().ceil())
}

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

/// Smallest positive spacing of a set of axis values (0.01 if there is one value).
fn spacing(v: &[f64]) -> f64 {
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
fn heatmap<DB: DrawingBackend>(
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
fn tick_decimals(lo: f64, hi: f64, labels: usize) -> impl Fn(f64) -> String {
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
struct Swept<'c> {
    ckpt: &'c hertzchain_study::sweep::Checkpoint,
}

impl Swept<'_> {
    /// The axis of `key` (path or short name), or an error listing the axes.
    fn axis(&self, key: &str) -> Result<usize> {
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
    fn others_fixed(&self, used: &[usize]) -> Result<()> {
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
    fn outputs<'a>(&'a self, y: &'a str) -> impl Iterator<Item = (Vec<usize>, Option<f64>)> + 'a {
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
fn axis_label(column: &str) -> String {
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

/// The analogue of Fig. 10: simulated T_N(q, ω), the fit, and their
/// difference at one N.
pub fn fit(points: &[hertzchain_fit::Point], law: &hertzchain_fit::Fit, grains: usize, out: &Path) -> Result<()> {
    register_fonts();
    on_canvas!(out, (1500, 480), |root| {
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let root = root
            .titled(
                &format!(
                    "T_N at N = {grains}: simulation, the {} fit and their difference",
                    match law.form {
                        hertzchain_fit::Form::Paper => "Eq. (17)-form",
                        hertzchain_fit::Form::Weibull => "Weibull (Eq. 16)",
                        hertzchain_fit::Form::Free => "free-exponent Eq. (16)",
                    }
                ),
                ("sans-serif", 26),
            )
            .map_err(|e| anyhow!("{e}"))?;
        let panels = root.split_evenly((1, 3));
        let qs: Vec<f64> = points.iter().map(|p| p.taper).collect();
        let ws: Vec<f64> = points.iter().map(|p| p.omega).collect();
        let (dq, dw) = (spacing(&qs), spacing(&ws));
        let sim: Vec<_> = points.iter().map(|p| (p.taper, p.omega, Some(p.t_n))).collect();
        let fitted: Vec<_> = points
            .iter()
            .map(|p| (p.taper, p.omega, Some(law.eval(p.taper, p.omega))))
            .collect();
        let diff: Vec<_> = points
            .iter()
            .map(|p| (p.taper, p.omega, Some(p.t_n - law.eval(p.taper, p.omega))))
            .collect();
        heatmap(
            &panels[0],
            "simulation",
            "T_N",
            "taper q",
            "loss ω",
            &sim,
            dq,
            dw,
            false,
        )?;
        heatmap(
            &panels[1],
            "fit",
            "T_N of the fit",
            "taper q",
            "loss ω",
            &fitted,
            dq,
            dw,
            false,
        )?;
        heatmap(
            &panels[2],
            "simulation − fit",
            "ΔT_N",
            "taper q",
            "loss ω",
            &diff,
            dq,
            dw,
            false,
        )?;
        root.present().with_context(|| format!("write {}", out.display()))?;
        Ok(())
    })
}

/// Time series of a `hertzchain run --series` CSV (the analogue of Figs.
/// 2–5): one panel per chosen column against `t_us`.
/// A series column's panel title and axis label: the quantity with its
/// unit and the grain or contact it belongs to (`ke_j_g20` → "kinetic
/// energy of grain 20", "kinetic energy (J)").
fn column_label(column: &str) -> (String, String) {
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

/// Hard-sphere T_N(N, q) heatmaps, one panel per loss E_L (Figs. 8–9).
pub fn hardsphere(rows: &[(usize, f64, f64, f64)], inverse: bool, out: &Path) -> Result<()> {
    register_fonts();
    let mut losses: Vec<f64> = rows.iter().map(|r| r.2).collect();
    losses.sort_by(f64::total_cmp);
    losses.dedup();
    let n = losses.len();
    on_canvas!(out, (700 * n.min(3) as u32, 60 + 450 * n.div_ceil(3) as u32), |root| {
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let kind = if inverse {
            "inverse chain, impulse at the small end"
        } else {
            "tapered chain"
        };
        let root = root
            .titled(&format!("Hard-sphere T_N(N, q), {kind}"), ("sans-serif", 26))
            .map_err(|e| anyhow!("{e}"))?;
        let panels = root.split_evenly((n.div_ceil(3), n.min(3)));
        let qs: Vec<f64> = rows.iter().map(|r| r.1).collect();
        let dq = spacing(&qs);
        for (panel, &e_l) in panels.iter().zip(&losses) {
            let cells: Vec<(f64, f64, Option<f64>)> = rows
                .iter()
                .filter(|r| r.2 == e_l)
                .map(|r| (r.1, r.0 as f64, Some(r.3)))
                .collect();
            heatmap(
                panel,
                &format!("E_L = {e_l}"),
                "T_N",
                "taper q",
                "grains N",
                &cells,
                dq,
                1.0,
                true,
            )?;
        }
        root.present().with_context(|| format!("write {}", out.display()))?;
        Ok(())
    })
}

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
fn draw_grains<DB: DrawingBackend>(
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

#[cfg(test)]
mod tests {
    use super::column_label;

    #[test]
    fn colour_bar_ticks_do_not_repeat() {
        // The Fig. 10 difference map spans about −0.0017…0.0012: at three
        // decimals two ticks both read −0.001.
        let f = super::tick_decimals(-0.0017, 0.0012, 6);
        let ticks: Vec<String> = (0..6).map(|i| f(-0.0015 + 0.0005 * i as f64)).collect();
        let mut unique = ticks.clone();
        unique.dedup();
        assert_eq!(unique.len(), ticks.len(), "{ticks:?}");
        assert_eq!(super::tick_decimals(0.0, 0.35, 6)(0.3), "0.30");
    }

    #[test]
    fn series_columns_are_labelled_by_quantity_and_unit() {
        assert_eq!(
            column_label("ke_j_g20"),
            (
                "kinetic energy of grain 20".to_string(),
                "kinetic energy (J)".to_string()
            )
        );
        assert_eq!(column_label("force_kn_c19").1, "contact force (kN)");
        assert_eq!(column_label("force_kn_c19").0, "contact force at contact 19");
        assert_eq!(column_label("e_total_j").1, "total energy (J)");
        assert_eq!(column_label("mystery").0, "mystery");
    }
}
