//! `hertzchain animate`: a series drawn as a moving picture — the grains to
//! scale between their walls, displaced by their (magnified) displacements
//! and coloured by a chosen quantity, with the time and a colour bar; a GIF
//! (the `gif` crate), or an MP4 through ffmpeg when it is on PATH.

use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, Result, anyhow, bail};

mod draw;
mod input;
mod sink;

use clap::{Args, ValueEnum};
use draw::{Picture, Scale};
use input::{Frames, geometry};
use sink::{Sink, open_sink};

use crate::plot::register_fonts;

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
