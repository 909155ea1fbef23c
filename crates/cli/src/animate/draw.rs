//! One frame: the grains to scale (anti-aliased discs at sub-pixel
//! positions), the walls, the time, the magnification and the colour bar.

use anyhow::{Result, anyhow};
use plotters::prelude::*;
use plotters::style::colors::colormaps::ViridisRGB;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::input::Geometry;
use super::sig3;

/// The colour scale: log10 of the magnitude over six decades, or the
/// value between its extremes.
#[derive(Clone, Copy, Debug)]
pub(super) struct Scale {
    pub(super) log: bool,
    pub(super) lo: f64,
    pub(super) hi: f64,
}

impl Scale {
    pub(super) fn of(values: &[f64], log: bool) -> Scale {
        let peak = values.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        if log {
            let hi = peak.max(f64::MIN_POSITIVE).log10();
            Scale { log, lo: hi - 6.0, hi }
        } else {
            let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let (lo, hi) = if hi > lo { (lo, hi) } else { (lo - 1.0, hi + 1.0) };
            Scale { log, lo, hi }
        }
    }
    pub(super) fn colour(&self, x: f64) -> RGBColor {
        let v = if self.log {
            x.abs().max(f64::MIN_POSITIVE).log10()
        } else {
            x
        };
        ViridisRGB::get_color_normalized(v.clamp(self.lo, self.hi), self.lo, self.hi)
    }
}

/// One frame's drawing: the chain to scale, the time, the magnification
/// and the colour bar.
pub(super) struct Picture<'a> {
    pub(super) geometry: &'a Geometry,
    pub(super) scale: Scale,
    pub(super) label: &'a str,
    pub(super) magnify: f64,
    pub(super) size: (u32, u32),
}

impl Picture<'_> {
    pub(super) fn draw(&self, buf: &mut [u8], t_us: f64, u: &[f64], value: &[f64]) -> Result<()> {
        let (w, h) = self.size;
        let g = self.geometry;
        let root = BitMapBackend::with_buffer(buf, (w, h)).into_drawing_area();
        let e = |e: DrawingAreaErrorKind<_>| anyhow!("draw a frame: {e}");
        root.fill(&WHITE).map_err(e)?;
        let (wf, hf) = (f64::from(w), f64::from(h));
        let font = (h as f64 / 22.0).clamp(12.0, 28.0);
        // Rows: the title and time, the chain, the colour bar.
        let top = 2.6 * font + 8.0;
        let bar_h = (0.6 * font).max(8.0);
        let bottom = bar_h + 2.6 * font + 10.0;
        let margin = 0.04 * wf + 10.0;
        let r_max = g.radius_mm.iter().copied().fold(0.0, f64::max);
        let chain_h = (hf - top - bottom).max(10.0);
        let px = ((wf - 2.0 * margin) / g.length_mm).min(chain_h / (2.0 * r_max));
        let x0 = 0.5 * (wf - px * g.length_mm);
        let yc = top + 0.5 * chain_h;
        let text = |s: &str, x: f64, y: f64, size: f64, pos: Pos| {
            root.draw(&Text::new(
                s.to_string(),
                (x as i32, y as i32),
                ("sans-serif", size).into_font().color(&BLACK).pos(pos),
            ))
        };
        text(&g.title, 0.5 * wf, 6.0, font, Pos::new(HPos::Center, VPos::Top)).map_err(e)?;
        text(
            &format!("t = {t_us:.3} µs"),
            margin,
            8.0 + 1.3 * font,
            font,
            Pos::new(HPos::Left, VPos::Top),
        )
        .map_err(e)?;
        text(
            &format!("displacements ×{}", sig3(self.magnify)),
            wf - margin,
            8.0 + 1.3 * font,
            font,
            Pos::new(HPos::Right, VPos::Top),
        )
        .map_err(e)?;
        // The walls: a bar of the largest grain's height at each end.
        let wall = RGBColor(90, 90, 90);
        let half = r_max * px + 6.0;
        for (present, x) in [(g.left_wall, x0), (g.right_wall, x0 + px * g.length_mm)] {
            if present {
                let (a, b) = if x <= x0 { (x - 8.0, x) } else { (x, x + 8.0) };
                root.draw(&Rectangle::new(
                    [(a as i32, (yc - half) as i32), (b as i32, (yc + half) as i32)],
                    wall.filled(),
                ))
                .map_err(e)?;
            }
        }
        // The colour bar.
        let (bx0, bx1) = (margin, wf - margin);
        let by = hf - bottom + 0.6 * font;
        let cells = 256;
        for k in 0..cells {
            let f0 = k as f64 / cells as f64;
            let f1 = (k + 1) as f64 / cells as f64;
            let v = self.scale.lo + (self.scale.hi - self.scale.lo) * (f0 + f1) / 2.0;
            let colour = ViridisRGB::get_color_normalized(v, self.scale.lo, self.scale.hi);
            root.draw(&Rectangle::new(
                [
                    ((bx0 + f0 * (bx1 - bx0)) as i32, by as i32),
                    ((bx0 + f1 * (bx1 - bx0)).ceil() as i32, (by + bar_h) as i32),
                ],
                colour.filled(),
            ))
            .map_err(e)?;
        }
        let ticks = 5;
        for k in 0..=ticks {
            let f = k as f64 / ticks as f64;
            let v = self.scale.lo + (self.scale.hi - self.scale.lo) * f;
            let hpos = match k {
                0 => HPos::Left,
                k if k == ticks => HPos::Right,
                _ => HPos::Center,
            };
            text(
                &tick(v, self.scale),
                bx0 + f * (bx1 - bx0),
                by + bar_h + 3.0,
                0.8 * font,
                Pos::new(hpos, VPos::Top),
            )
            .map_err(e)?;
        }
        let what = if self.scale.log {
            format!("log10 {}", self.label)
        } else {
            self.label.to_string()
        };
        text(
            &what,
            0.5 * wf,
            by + bar_h + 4.0 + 1.0 * font,
            0.85 * font,
            Pos::new(HPos::Center, VPos::Top),
        )
        .map_err(e)?;
        root.present().map_err(e)?;
        drop(root);
        // The grains, anti-aliased, at their sub-pixel positions.
        for i in 0..g.radius_mm.len() {
            let x = x0 + px * (g.rest_centre_mm[i] + self.magnify * u[i]);
            let c = self.scale.colour(value[i]);
            disc(buf, (w, h), (x, yc), (g.radius_mm[i] * px).max(1.0), [c.0, c.1, c.2]);
        }
        Ok(())
    }
}

/// Paints a disc of radius `r` pixels centred at `(cx, cy)` into the RGB
/// buffer `buf` of `w × h` pixels: `fill` inside a dark one-pixel rim
/// (discs of 3 pixels or less are all fill), the edge anti-aliased.
fn disc(buf: &mut [u8], (w, h): (u32, u32), (cx, cy): (f64, f64), r: f64, fill: [u8; 3]) {
    const RIM: [f64; 3] = [60.0, 60.0, 60.0];
    let inner = if r > 3.0 { r - 1.2 } else { r };
    let (x0, x1) = (
        (cx - r - 1.0).floor().max(0.0) as u32,
        ((cx + r + 1.0).ceil() as u32).min(w),
    );
    let (y0, y1) = (
        (cy - r - 1.0).floor().max(0.0) as u32,
        ((cy + r + 1.0).ceil() as u32).min(h),
    );
    for py in y0..y1 {
        for qx in x0..x1 {
            let d = ((f64::from(qx) + 0.5 - cx).powi(2) + (f64::from(py) + 0.5 - cy).powi(2)).sqrt();
            let cover = (r + 0.5 - d).clamp(0.0, 1.0);
            if cover == 0.0 {
                continue;
            }
            let body = (inner + 0.5 - d).clamp(0.0, 1.0);
            let k = 3 * (py as usize * w as usize + qx as usize);
            for ch in 0..3 {
                let colour = RIM[ch] + body * (f64::from(fill[ch]) - RIM[ch]);
                let under = f64::from(buf[k + ch]);
                buf[k + ch] = (under + cover * (colour - under)).round() as u8;
            }
        }
    }
}

fn tick(v: f64, scale: Scale) -> String {
    if scale.log {
        format!("{v:.1}")
    } else {
        let span = (scale.hi - scale.lo).abs().max(f64::MIN_POSITIVE);
        if !(1e-3..100.0).contains(&span) {
            format!("{v:.2e}")
        } else {
            let decimals = (2.0 - span.log10().floor()).clamp(0.0, 6.0) as usize;
            format!("{v:.decimals$}")
        }
    }
}
