//! `hertzchain animate`: a series drawn as a moving picture — the grains to
//! scale between their walls, displaced by their (magnified) displacements
//! and coloured by a chosen quantity, with the time and a colour bar; a GIF
//! (the `gif` crate), or an MP4 through ffmpeg when it is on PATH.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, Result, anyhow, bail};
use clap::{Args, ValueEnum};
use hertzchain_study::SeriesSidecar;
use hertzchain_study::scene::Scene;
use plotters::prelude::*;
use plotters::style::colors::colormaps::ViridisRGB;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::plot::register_fonts;
use crate::run::describe;

/// Frames × pixels above which an animation is refused (about 200 s of
/// GIF encoding on one core).
pub(crate) const PIXEL_BUDGET: u64 = 500_000_000;

#[derive(Args, Debug)]
pub(crate) struct AnimateArgs {
    /// A series written by `run --series FILE.csv --grains-out all` (and
    /// `--sensors all` for `--quantity sensor`); the FILE.json written
    /// beside it gives the chain's geometry.
    #[arg(long, value_name = "SERIES.csv")]
    input: PathBuf,
    /// The scene the series was run from, for a series without its
    /// FILE.json beside it.
    #[arg(long, value_name = "FILE.toml")]
    scene: Option<PathBuf>,
    /// The animation to write: FILE.gif, or FILE.mp4 (needs ffmpeg on PATH).
    #[arg(long, value_name = "FILE.gif|FILE.mp4")]
    out: PathBuf,
    /// What colours the grains.
    #[arg(long, value_enum, default_value_t = Quantity::Ke)]
    quantity: Quantity,
    /// Frames per second (a GIF's frame delay is a whole number of
    /// hundredths of a second: 1–50 fps).
    #[arg(long, default_value_t = 20)]
    fps: u32,
    /// Frames, spread evenly over the series' time span (at most one per
    /// row of the series).
    #[arg(long, default_value_t = 100)]
    frames: usize,
    /// Draw displacements this many times larger [default: the largest
    /// displacement drawn as a tenth of the smallest radius]; stated on
    /// every frame.
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    magnify: Option<f64>,
    /// Picture size in pixels.
    #[arg(long, value_name = "WxH", default_value = "1200x360", value_parser = parse_size)]
    size: (u32, u32),
    /// Colour by log10 of the magnitude (six decades below the largest;
    /// the default for `ke`).
    #[arg(long, conflicts_with = "linear")]
    log: bool,
    /// Colour by the value itself (the default for `v` and `sensor`).
    #[arg(long)]
    linear: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

/// The colouring quantity of `--quantity`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub(crate) enum Quantity {
    /// Kinetic energy (log colour by default).
    Ke,
    /// Velocity.
    V,
    /// A sensor grain's force (the mean of its two contact forces).
    Sensor,
}

impl Quantity {
    /// The column prefix, the colour bar's label, and whether log colour is
    /// the default.
    fn column(self) -> (&'static str, &'static str, bool) {
        match self {
            Quantity::Ke => ("ke_j_g", "kinetic energy (J)", true),
            Quantity::V => ("v_mm_per_us_g", "velocity (mm/µs)", false),
            Quantity::Sensor => ("sensor_kn_g", "sensor force (kN)", false),
        }
    }
}

fn parse_size(s: &str) -> std::result::Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("`{s}`: give the size as WIDTHxHEIGHT in pixels, e.g. 1200x360"))?;
    let parse = |t: &str, what: &str| {
        t.trim()
            .parse::<u32>()
            .map_err(|_| format!("`{s}`: the {what} `{t}` is not a whole number of pixels"))
    };
    let (w, h) = (parse(w, "width")?, parse(h, "height")?);
    if !(320..=3840).contains(&w) || !(120..=2160).contains(&h) {
        return Err(format!(
            "`{s}`: width 320–3840 and height 120–2160 pixels are allowed (room for the chain, the time and the \
             colour bar)"
        ));
    }
    Ok((w, h))
}

/// What the picture needs of the chain.
#[derive(Debug)]
struct Geometry {
    radius_mm: Vec<f64>,
    rest_centre_mm: Vec<f64>,
    length_mm: f64,
    left_wall: bool,
    right_wall: bool,
    title: String,
}

impl Geometry {
    fn from_sidecar(s: &SeriesSidecar) -> Geometry {
        Geometry {
            radius_mm: s.radius_mm.clone(),
            rest_centre_mm: s.rest_centre_mm.clone(),
            length_mm: s.length_mm,
            left_wall: s.left.is_wall(),
            right_wall: s.right.is_wall(),
            title: describe(&s.scene),
        }
    }
}

/// The series' columns that the picture uses, row by row.
#[derive(Debug)]
struct Frames {
    t_us: Vec<f64>,
    /// Row-major: row r, grain g at `r * n + g`.
    u_mm: Vec<f64>,
    value: Vec<f64>,
    n: usize,
}

impl Frames {
    fn read(input: &Path, n: usize, quantity: Quantity) -> Result<Frames> {
        let (prefix, _, _) = quantity.column();
        let mut rd = csv::Reader::from_path(input).with_context(|| format!("read {}", input.display()))?;
        let header: Vec<String> = rd.headers()?.iter().map(String::from).collect();
        if header.first().map(String::as_str) != Some("t_us") {
            bail!(
                "{}: not a hertzchain series (the first column must be t_us)",
                input.display()
            );
        }
        let find = |col: &str| header.iter().position(|h| h == col);
        let mut u_cols = Vec::with_capacity(n);
        let mut v_cols = Vec::with_capacity(n);
        let mut missing = Vec::new();
        for g in 1..=n {
            match (find(&format!("u_mm_g{g}")), find(&format!("{prefix}{g}"))) {
                (Some(u), Some(v)) => {
                    u_cols.push(u);
                    v_cols.push(v);
                }
                _ => missing.push(g),
            }
        }
        if !missing.is_empty() {
            let recorded = n - missing.len();
            bail!(
                "{}: an animation draws every grain, and this series has {recorded} of the chain's {n} grains{} \
                 (missing: {}): write it with --grains-out all{}",
                input.display(),
                if quantity == Quantity::Sensor {
                    " with their sensor columns"
                } else {
                    ""
                },
                list_short(&missing),
                if quantity == Quantity::Sensor {
                    " --sensors all"
                } else {
                    ""
                }
            );
        }
        let mut f = Frames {
            t_us: Vec::new(),
            u_mm: Vec::new(),
            value: Vec::new(),
            n,
        };
        for (row, rec) in rd.records().enumerate() {
            let rec = rec.with_context(|| format!("{}: row {}", input.display(), row + 2))?;
            let num = |i: usize| -> Result<f64> {
                let text = rec.get(i).unwrap_or("");
                let x: f64 = text.parse().map_err(|_| {
                    anyhow!(
                        "{}: row {}, column {}: `{text}` is not a number",
                        input.display(),
                        row + 2,
                        header[i]
                    )
                })?;
                if !x.is_finite() {
                    bail!(
                        "{}: row {}, column {}: {x} is not finite",
                        input.display(),
                        row + 2,
                        header[i]
                    );
                }
                Ok(x)
            };
            let t = num(0)?;
            if f.t_us.last().is_some_and(|&last| t <= last) {
                bail!(
                    "{}: row {}: times must increase (t_us = {t} after {})",
                    input.display(),
                    row + 2,
                    f.t_us[f.t_us.len() - 1]
                );
            }
            f.t_us.push(t);
            for g in 0..n {
                f.u_mm.push(num(u_cols[g])?);
                f.value.push(num(v_cols[g])?);
            }
        }
        if f.t_us.len() < 2 {
            bail!(
                "{}: an animation needs at least two rows of the series, it has {}",
                input.display(),
                f.t_us.len()
            );
        }
        Ok(f)
    }

    fn rows(&self) -> usize {
        self.t_us.len()
    }

    /// Displacement and value of every grain at time `t` (linear between
    /// the rows around it).
    fn at(&self, t: f64, u: &mut Vec<f64>, value: &mut Vec<f64>) {
        let k = self.t_us.partition_point(|&x| x <= t).clamp(1, self.rows() - 1);
        let (t0, t1) = (self.t_us[k - 1], self.t_us[k]);
        let w = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
        u.clear();
        value.clear();
        for g in 0..self.n {
            let a = (k - 1) * self.n + g;
            let b = k * self.n + g;
            // Displacements from the first row (a loaded start's static
            // compression is not motion).
            u.push((1.0 - w) * self.u_mm[a] + w * self.u_mm[b] - self.u_mm[g]);
            value.push((1.0 - w) * self.value[a] + w * self.value[b]);
        }
    }
}

fn list_short(v: &[usize]) -> String {
    let text: Vec<String> = v.iter().take(8).map(|g| g.to_string()).collect();
    if v.len() > 8 {
        format!("{}, … ({} in all)", text.join(", "), v.len())
    } else {
        text.join(", ")
    }
}

/// The colour scale: log10 of the magnitude over six decades, or the
/// value between its extremes.
#[derive(Clone, Copy, Debug)]
struct Scale {
    log: bool,
    lo: f64,
    hi: f64,
}

impl Scale {
    fn of(values: &[f64], log: bool) -> Scale {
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
    fn colour(&self, x: f64) -> RGBColor {
        let v = if self.log {
            x.abs().max(f64::MIN_POSITIVE).log10()
        } else {
            x
        };
        ViridisRGB::get_color_normalized(v.clamp(self.lo, self.hi), self.lo, self.hi)
    }
}

/// Where the animation goes.
enum Sink {
    Gif(Box<GifSink>),
    Ffmpeg(std::process::Child),
}

/// A GIF with one global palette for every frame (so colours do not
/// flicker between frames): the colour map in 200 steps and 56 greys, each
/// pixel mapped to its nearest entry (memoised: a frame has few colours).
struct GifSink {
    encoder: gif::Encoder<std::fs::File>,
    delay: u16,
    palette: Vec<[u8; 3]>,
    nearest: std::collections::HashMap<[u8; 3], u8>,
    indices: Vec<u8>,
}

impl GifSink {
    fn palette() -> Vec<[u8; 3]> {
        let mut p: Vec<[u8; 3]> = (0..200)
            .map(|k| {
                let c = ViridisRGB::get_color_normalized(k as f64, 0.0, 199.0);
                [c.0, c.1, c.2]
            })
            .collect();
        p.extend((0..56).map(|k| {
            let g = (k as f64 * 255.0 / 55.0).round() as u8;
            [g, g, g]
        }));
        p
    }

    fn frame(&mut self, (w, h): (u32, u32), rgb: &[u8]) -> Result<(), gif::EncodingError> {
        self.indices.clear();
        for px in rgb.chunks_exact(3) {
            let key = [px[0], px[1], px[2]];
            let palette = &self.palette;
            let index = *self.nearest.entry(key).or_insert_with(|| {
                let d = |c: &[u8; 3]| -> i32 { (0..3).map(|i| (i32::from(c[i]) - i32::from(key[i])).pow(2)).sum() };
                (0..palette.len()).min_by_key(|&i| d(&palette[i])).unwrap_or(0) as u8
            });
            self.indices.push(index);
        }
        let mut frame = gif::Frame::from_indexed_pixels(w as u16, h as u16, self.indices.as_slice(), None);
        frame.delay = self.delay;
        self.encoder.write_frame(&frame)
    }
}

pub(crate) fn animate_command(a: &AnimateArgs) -> Result<()> {
    let ext = a
        .out
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    if ext != "gif" && ext != "mp4" {
        bail!(
            "--out {}: an animation is written as FILE.gif, or FILE.mp4 when ffmpeg is on PATH",
            a.out.display()
        );
    }
    if !(1..=50).contains(&a.fps) {
        bail!(
            "--fps {}: 1–50 frames per second are allowed (a GIF's frame delay is a whole number of hundredths of a second)",
            a.fps
        );
    }
    if a.frames < 2 {
        bail!("--frames {}: an animation needs at least 2 frames", a.frames);
    }
    if let Some(m) = a.magnify
        && !(m.is_finite() && m > 0.0)
    {
        bail!("--magnify {m}: the displacements are drawn M times larger, M > 0 (1 draws them to scale)");
    }
    let (w, h) = a.size;
    let pixels = a.frames as u64 * u64::from(w) * u64::from(h);
    if pixels > PIXEL_BUDGET {
        bail!(
            "--frames {} at --size {w}x{h} is {pixels:.3e} pixels, more than the {PIXEL_BUDGET:.0e} an animation may \
             have: give fewer frames or a smaller size",
            a.frames,
            pixels = pixels as f64,
            PIXEL_BUDGET = PIXEL_BUDGET as f64
        );
    }
    let geometry = geometry(&a.input, a.scene.as_deref())?;
    let n = geometry.radius_mm.len();
    let data = Frames::read(&a.input, n, a.quantity)?;
    let frames = a.frames.min(data.rows());
    if frames < a.frames {
        eprintln!(
            "note: the series has {} rows, so the animation has {frames} frames (one per row), not {}",
            data.rows(),
            a.frames
        );
    }
    let (_, label, log_default) = a.quantity.column();
    let log = if a.log {
        true
    } else if a.linear {
        false
    } else {
        log_default
    };
    let scale = Scale::of(&data.value, log);
    let r_min = geometry.radius_mm.iter().copied().fold(f64::INFINITY, f64::min);
    let largest = (0..data.rows())
        .flat_map(|r| (0..n).map(move |g| (r, g)))
        .fold(0.0f64, |m, (r, g)| m.max((data.u_mm[r * n + g] - data.u_mm[g]).abs()));
    let magnify = match a.magnify {
        Some(m) => m,
        None if largest > 0.0 => 0.1 * r_min / largest,
        None => 1.0,
    };
    let mut sink = open_sink(&a.out, &ext, a.fps, (w, h))?;
    let interrupt = Arc::new(AtomicBool::new(false));
    let _ = signal_hook::flag::register(signal_hook::consts::SIGINT, Arc::clone(&interrupt));
    let bar = if a.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        let b = indicatif::ProgressBar::new(frames as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} frames  ETA {eta}")
                .expect("a valid template"),
        );
        b
    };
    register_fonts();
    let picture = Picture {
        geometry: &geometry,
        scale,
        label,
        magnify,
        size: (w, h),
    };
    let (t0, t1) = (data.t_us[0], data.t_us[data.rows() - 1]);
    let mut buf = vec![0u8; 3 * w as usize * h as usize];
    let (mut u, mut value) = (Vec::new(), Vec::new());
    let result = (|| -> Result<()> {
        for k in 0..frames {
            if interrupt.load(Ordering::Relaxed) {
                return Err(Interrupted { done: k, frames }.into());
            }
            let t = t0 + (t1 - t0) * k as f64 / (frames - 1) as f64;
            data.at(t, &mut u, &mut value);
            picture.draw(&mut buf, t, &u, &value)?;
            match &mut sink {
                Sink::Gif(gif) => gif
                    .frame((w, h), &buf)
                    .map_err(|e| anyhow!("write {}: {e}", a.out.display()))?,
                Sink::Ffmpeg(child) => {
                    let stdin = child.stdin.as_mut().expect("ffmpeg's stdin is piped");
                    stdin
                        .write_all(&buf)
                        .map_err(|e| anyhow!("ffmpeg stopped taking frames ({e}); its message is above"))?;
                }
            }
            bar.inc(1);
        }
        Ok(())
    })();
    bar.finish_and_clear();
    let finished = match sink {
        Sink::Gif(gif) => gif
            .encoder
            .into_inner()
            .map(drop)
            .map_err(|e| anyhow!("write {}: {e}", a.out.display())),
        Sink::Ffmpeg(mut child) => {
            drop(child.stdin.take());
            let status = child.wait().context("ffmpeg did not finish")?;
            if status.success() || result.is_err() {
                Ok(())
            } else {
                Err(anyhow!(
                    "ffmpeg failed ({status}) writing {}; its message is above",
                    a.out.display()
                ))
            }
        }
    };
    if let Err(e) = result.and(finished) {
        // (No half-written animation is left behind.)
        let _ = std::fs::remove_file(&a.out);
        return Err(e);
    }
    eprintln!(
        "{}: {frames} frames at {} fps, t = {t0:.4}…{t1:.4} µs, displacements ×{}, colour {}{label}",
        a.out.display(),
        a.fps,
        sig3(magnify),
        if log { "log10 " } else { "" }
    );
    Ok(())
}

/// The chain's geometry: from the series' FILE.json, else from `--scene`.
fn geometry(input: &Path, scene: Option<&Path>) -> Result<Geometry> {
    let sidecar = SeriesSidecar::path_of(input);
    if let Some(path) = scene {
        let s = Scene::load(path)?;
        let chain = s.chain.build()?;
        let spec = hertzchain_study::SeriesSpec {
            path: Some(input.to_path_buf()),
            every: 1,
            grains: Vec::new(),
            contacts: Vec::new(),
            sensors: Vec::new(),
            sample_us: None,
            times: Vec::new(),
        };
        return Ok(Geometry::from_sidecar(&SeriesSidecar::new(&s.chain, &chain, &spec, "")));
    }
    if !sidecar.exists() {
        bail!(
            "{}: no {} beside the series to give the chain's geometry (every `run --series FILE.csv` writes one): \
             give the scene it was run from with --scene FILE.toml",
            input.display(),
            sidecar.display()
        );
    }
    Ok(Geometry::from_sidecar(&SeriesSidecar::load(&sidecar)?))
}

fn open_sink(out: &Path, ext: &str, fps: u32, (w, h): (u32, u32)) -> Result<Sink> {
    if ext == "gif" {
        let file = std::fs::File::create(out).with_context(|| format!("write {}", out.display()))?;
        let palette = GifSink::palette();
        let flat: Vec<u8> = palette.iter().flatten().copied().collect();
        let mut encoder =
            gif::Encoder::new(file, w as u16, h as u16, &flat).map_err(|e| anyhow!("write {}: {e}", out.display()))?;
        encoder
            .set_repeat(gif::Repeat::Infinite)
            .map_err(|e| anyhow!("write {}: {e}", out.display()))?;
        return Ok(Sink::Gif(Box::new(GifSink {
            encoder,
            delay: (100.0 / f64::from(fps)).round() as u16,
            palette,
            nearest: std::collections::HashMap::new(),
            indices: Vec::new(),
        })));
    }
    let found = Command::new("ffmpeg")
        .arg("-version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !found {
        bail!(
            "--out {}: writing an MP4 needs ffmpeg on PATH, and there is none: install ffmpeg, or write a GIF \
             (--out FILE.gif)",
            out.display()
        );
    }
    let child = Command::new("ffmpeg")
        .args(["-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s"])
        .arg(format!("{w}x{h}"))
        .arg("-r")
        .arg(fps.to_string())
        .args([
            "-i",
            "-",
            "-vf",
            "pad=ceil(iw/2)*2:ceil(ih/2)*2",
            "-pix_fmt",
            "yuv420p",
            "-c:v",
            "libx264",
        ])
        .arg(out)
        .stdin(Stdio::piped())
        .spawn()
        .context("ffmpeg could not start")?;
    Ok(Sink::Ffmpeg(child))
}

/// One frame's drawing: the chain to scale, the time, the magnification
/// and the colour bar.
struct Picture<'a> {
    geometry: &'a Geometry,
    scale: Scale,
    label: &'a str,
    magnify: f64,
    size: (u32, u32),
}

impl Picture<'_> {
    fn draw(&self, buf: &mut [u8], t_us: f64, u: &[f64], value: &[f64]) -> Result<()> {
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

fn sig3(x: f64) -> String {
    if (0.01..1e5).contains(&x.abs()) {
        let decimals = (2.0 - x.abs().log10().floor()).max(0.0) as usize;
        format!("{x:.decimals$}")
    } else {
        format!("{x:.2e}")
    }
}

/// An animation stopped by Ctrl-C (exit status 130); its partial file is
/// removed.
#[derive(Debug)]
pub(crate) struct Interrupted {
    done: usize,
    frames: usize,
}

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "interrupted after {} of {} frames: no animation was written (a partial file is removed)",
            self.done, self.frames
        )
    }
}

impl std::error::Error for Interrupted {}
