//! A weak impulse down a column compacted by gravity: N = 500 grains of
//! 5 mm SiC standing on the bottom wall (`[body_force]`, g = 1e-6
//! mm/µs²), the top grain struck downwards at 1e-5 mm/µs. Contact j
//! carries the weight of the j grains above it, so the local stiffness
//! grows with depth as F^{(p−1)/p} ∝ h^{(p−1)/p}. `run --wave A,2A` over
//! four doublings of depth measures the leading pulse's speed, its peak
//! grain velocity and its width; their slopes against ln depth are the
//! power laws of Hong, Ji & Kim (1999).

use std::fmt::Write as _;

use anyhow::Result;

use super::{Ctx, Outcome, num, slope};

const R: f64 = 5.0;

fn scene(p: f64) -> String {
    format!(
        "# A weak impulse into the top of a gravity-compacted column.\n\
         [chain]\nkind = \"monodisperse\"\ngrains = 500\nradius_mm = {R}\n\n\
         [contact]\nexponent = {p}\n\n\
         [left]\nkind = \"free\"\n\n\
         [body_force]\nacceleration_mm_per_us2 = 1e-6\n\n\
         [impulse]\nvelocity_mm_per_us = 1e-5\n\n\
         [run]\nt_end_us = 20000.0\n"
    )
}

pub(crate) fn run(ctx: &Ctx) -> Result<Outcome> {
    let mut out = Outcome::default();
    let pairs: &[(usize, usize)] = &[(25, 50), (50, 100), (100, 200), (200, 400)];
    let mut evidence = String::from(
        "The leading pulse between grains A and 2A (RK45 at its default tolerance):\n\n\
         | p | A, 2A | speed, mm/µs | peak velocity at 2A, mm/µs | width, grains |\n|---|---|---|---|---|\n",
    );
    let mut fits = Vec::new();
    for p in [1.5, 2.5] {
        let path = ctx.scene(&format!("column_p{p}"), &scene(p))?;
        let (mut x, mut speed, mut peak, mut width) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for &(a, b) in pairs {
            let w = &ctx.run(&path, &["--wave", &format!("{a},{b}")])?["wave"];
            let (c, v, l) = (
                num(w, &["speed_mm_per_us"])?,
                num(w, &["peak_velocity_mm_per_us"])?,
                num(w, &["width_grains"])?,
            );
            writeln!(evidence, "| {p} | {a}, {b} | {c:.5} | {v:.5e} | {l:.4} |")?;
            // Every quantity against the pair's depth: the pairs double,
            // so ln A and ln 2A give the same slopes.
            x.push((b as f64).ln());
            speed.push(c.ln());
            peak.push(v.ln());
            width.push(l.ln());
        }
        fits.push((p, slope(&x, &speed), slope(&x, &peak), slope(&x, &width)));
    }
    let get = |p: f64| fits.iter().find(|f| f.0 == p).copied().expect("fitted above");
    let (h, f) = (get(1.5), get(2.5));
    out.claim(
        "phase-velocity",
        format!("p = 1.5: h^{:.4} (law 1/6); p = 2.5: h^{:.4} (law 0.3)", h.1, f.1),
        &[("p1_5", &[h.1]), ("p2_5", &[f.1])],
    );
    out.claim(
        "velocity-peak",
        format!("h^{:.4} (law −1/4)", h.2),
        &[("value", &[h.2])],
    );
    out.claim("wavelength", format!("h^{:.4} (law 1/3)", h.3), &[("value", &[h.3])]);
    writeln!(
        evidence,
        "\nFitted over the four doublings: p = 1.5: speed h^{:.4}, peak velocity h^{:.4}, width h^{:.4}; \
         p = 2.5: h^{:.4}, h^{:.4}, h^{:.4}. The source states the peak-velocity and wavelength laws for any p \
         (−(1/4)(1/3 + 1/p) = −0.1833 and 1/3 at p = 2.5); only the phase-velocity law is claimed for p = 2.5 \
         here.",
        h.1, h.2, h.3, f.1, f.2, f.3
    )?;
    if !ctx.quick {
        // Deeper, p = 2.5: the local slopes between depths 400, 800, 1600.
        let deep = scene(2.5)
            .replace("grains = 500", "grains = 2000")
            .replace("t_end_us = 20000.0", "t_end_us = 80000.0");
        let path = ctx.scene("column_p2.5_deep", &deep)?;
        let mut rows = Vec::new();
        for (a, b) in [(200, 400), (400, 800), (800, 1600)] {
            let w = &ctx.run(&path, &["--wave", &format!("{a},{b}")])?["wave"];
            rows.push((
                b as f64,
                num(w, &["peak_velocity_mm_per_us"])?,
                num(w, &["width_grains"])?,
            ));
        }
        let local = |i: usize, q: fn(&(f64, f64, f64)) -> f64| {
            (q(&rows[i + 1]) / q(&rows[i])).ln() / (rows[i + 1].0 / rows[i].0).ln()
        };
        writeln!(
            evidence,
            "In a 2000-grain column at p = 2.5 the local slopes from depth 400 to 800 and 800 to 1600 are \
             {:.4}, {:.4} (peak velocity) and {:.4}, {:.4} (width): whether the two laws are reached deeper, or \
             hold only near p = 3/2, is open.",
            local(0, |r| r.1),
            local(1, |r| r.1),
            local(0, |r| r.2),
            local(1, |r| r.2)
        )?;
    }
    // The figure: the velocity map of the Hertz column's top 250 grains.
    let csv = ctx.p("series_p1.5.csv");
    let path = ctx.scene(
        "column_p1.5_series",
        &scene(1.5).replace("t_end_us = 20000.0", "t_end_us = 2000.0"),
    )?;
    ctx.series_all(&path, &csv, &["--every", "200", "--until", "t-end"])?;
    ctx.spacetime(&mut out, &csv, "spacetime_v.png", "v", "Grain velocity against depth and time (p = 3/2): the pulse speeds up and spreads into an oscillatory train as it goes down")?;
    out.evidence = evidence;
    Ok(out)
}
