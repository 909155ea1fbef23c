//! Where the frames go: a GIF (one palette, only changed pixels after the
//! first frame) or ffmpeg's stdin for an MP4.

use std::path::Path;
use std::process::{Command, Stdio};

use anyhow::{Context, Result, anyhow, bail};
use plotters::style::colors::colormaps::ViridisRGB;

/// Where the animation goes.
pub(super) enum Sink {
    Gif(Box<GifSink>),
    Ffmpeg(std::process::Child),
}

/// A GIF with one global palette for every frame (so colours do not
/// flicker between frames): the colour map in 200 steps and 55 greys, each
/// pixel mapped to its nearest entry (memoised: a frame has few colours).
/// After the first frame, a pixel that has not changed is transparent
/// (index [`GifSink::CLEAR`]) over the frame before: long runs that the
/// encoder packs into little.
pub(super) struct GifSink {
    pub(super) encoder: gif::Encoder<std::fs::File>,
    pub(super) delay: u16,
    pub(super) palette: Vec<[u8; 3]>,
    pub(super) nearest: std::collections::HashMap<[u8; 3], u8>,
    pub(super) indices: Vec<u8>,
    pub(super) previous: Vec<u8>,
}

impl GifSink {
    /// The transparent index.
    const CLEAR: u8 = 255;

    pub(super) fn palette() -> Vec<[u8; 3]> {
        let mut p: Vec<[u8; 3]> = (0..200)
            .map(|k| {
                let c = ViridisRGB::get_color_normalized(k as f64, 0.0, 199.0);
                [c.0, c.1, c.2]
            })
            .collect();
        p.extend((0..55).map(|k| {
            let g = (k as f64 * 255.0 / 54.0).round() as u8;
            [g, g, g]
        }));
        // (The transparent entry, never a nearest colour.)
        p.push([255, 0, 255]);
        p
    }

    pub(super) fn frame(&mut self, (w, h): (u32, u32), rgb: &[u8]) -> Result<(), gif::EncodingError> {
        self.indices.clear();
        let palette = &self.palette[..Self::CLEAR as usize];
        for px in rgb.chunks_exact(3) {
            let key = [px[0], px[1], px[2]];
            let index = *self.nearest.entry(key).or_insert_with(|| {
                let d = |c: &[u8; 3]| -> i32 { (0..3).map(|i| (i32::from(c[i]) - i32::from(key[i])).pow(2)).sum() };
                (0..palette.len()).min_by_key(|&i| d(&palette[i])).unwrap_or(0) as u8
            });
            self.indices.push(index);
        }
        let first = self.previous.is_empty();
        let mut pixels = self.indices.clone();
        if !first {
            for (p, &before) in pixels.iter_mut().zip(&self.previous) {
                if *p == before {
                    *p = Self::CLEAR;
                }
            }
        }
        std::mem::swap(&mut self.previous, &mut self.indices);
        let mut frame = gif::Frame::from_indexed_pixels(w as u16, h as u16, pixels, (!first).then_some(Self::CLEAR));
        frame.delay = self.delay;
        frame.dispose = gif::DisposalMethod::Keep;
        self.encoder.write_frame(&frame)
    }
}

pub(super) fn open_sink(out: &Path, ext: &str, fps: u32, (w, h): (u32, u32)) -> Result<Sink> {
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
            previous: Vec::new(),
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
