//! `cargo xtask calibration`: the worked example of `hertzchain calibrate`
//! (docs/calibrate.md), regenerated into `data/calibrate/`.
//!
//! A synthetic experiment: a steel chain of 10 beads (E = 200 GPa, a
//! γ = 6 kN·µs/mm dashpot) struck at 1 m/s, a force gauge in bead 5 and a
//! vibrometer on bead 10, the recorder's clock 3.7 µs late, seeded noise
//! of 1 % of the gauge's peak and 1e-5 mm/µs. The fit starts at E = 160
//! GPa, γ = 1, no offset, and also varies the left wall's modulus, which
//! the trace cannot see.
use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};

use crate::reproduce::Bin;

/// The scene that makes the measurement.
pub(crate) const TRUTH: &str = "[material]\ndensity_mg_per_mm3 = 7.8\nyoungs_modulus_gpa = 200.0\npoisson_ratio = 0.3\n\n\
     [materials.wall]\ndensity_mg_per_mm3 = 7.8\nyoungs_modulus_gpa = 200.0\npoisson_ratio = 0.3\n\n\
     [chain]\nkind = \"monodisperse\"\ngrains = 10\nradius_mm = 5.0\n\n\
     [left]\nkind = \"wall\"\nmaterial = \"wall\"\n\n[right]\nkind = \"free\"\n\n\
     [dissipation]\nmodel = \"viscous\"\ngamma = 6.0\n\n[impulse]\nvelocity_mm_per_us = 0.001\n";

pub fn calibration(root: &Path) -> Result<()> {
    let out = root.join("data/calibrate");
    let b = Bin::release(root, out.clone())?;
    let (shift, dt, rows) = (3.7, 0.5, 300);
    std::fs::write(out.join("truth.toml"), TRUTH)?;
    let base = TRUTH
        .replacen("youngs_modulus_gpa = 200.0", "youngs_modulus_gpa = 160.0", 1)
        .replace("gamma = 6.0", "gamma = 1.0");
    std::fs::write(out.join("base.toml"), &base)?;
    // The truth's trace on the simulation's clock, from RK45 at 1e-12.
    let series = b.p("truth_series.csv");
    b.run(&[
        "run",
        "--scene",
        &b.p("truth.toml"),
        "--integrator",
        "rk45",
        "--rtol",
        "1e-12",
        "--series",
        &series,
        "--sample-us",
        "0.1",
        "--sensors",
        "5",
        "--grains-out",
        "10",
        "--t-end",
        "150",
    ])?;
    let text = std::fs::read_to_string(&series)?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().context("empty series")?.split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).context(name.to_string());
    let (ct, cg, cv) = (col("t_us")?, col("sensor_kn_g5")?, col("v_mm_per_us_g10")?);
    let samples: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap_or(f64::NAN)).collect())
        .collect();
    std::fs::remove_file(&series)?;
    // The recorder samples every 0.5 µs of its own clock, t_data = t_sim +
    // 3.7 µs: a row of the 0.1 µs series (the clock offset is a multiple).
    let mut noise = hertzchain_tests::noise::Gauss(0x9E37_79B9_7F4A_7C15);
    let mut csv = String::from("time_us,gauge_kn,vib_mm_per_us\n");
    for k in 0..rows {
        let t = k as f64 * dt;
        let t_sim = t - shift;
        let (g, v) = if t_sim < 0.0 {
            (0.0, 0.0)
        } else {
            let i = (t_sim / 0.1).round() as usize;
            let s = samples.get(i).context("the series is too short")?;
            anyhow::ensure!(
                (s[ct] - t_sim).abs() < 1e-9,
                "sample {i} is at {} µs, not {t_sim}",
                s[ct]
            );
            (s[cg], s[cv])
        };
        let _ = writeln!(
            csv,
            "{t},{},{}",
            g + 0.0014 * noise.next_normal(),
            v + 1e-5 * noise.next_normal()
        );
    }
    std::fs::write(out.join("gauge.csv"), csv)?;
    let report = b.run(&[
        "calibrate",
        "--scene",
        &b.p("base.toml"),
        "--data",
        &b.p("gauge.csv"),
        "--time-column",
        "time_us",
        "--signal",
        "gauge_kn=sensor_kn_g5",
        "--signal",
        "vib_mm_per_us=v_mm_per_us_g10",
        "--vary",
        "material.youngs_modulus_gpa=150:250",
        "--vary",
        "dissipation.gamma=0:20",
        "--vary",
        "materials.wall.youngs_modulus_gpa=100:300",
        "--time-shift-us",
        "-10:10",
        "--out",
        &b.p("example"),
        "--quiet",
    ])?;
    print!("{report}");
    // The report's command line names the files as the example's folder
    // does, not by this machine's paths.
    let md = out.join("example/report.md");
    let text = std::fs::read_to_string(&md)?.replace(&format!("{}/", out.display()), "data/calibrate/");
    std::fs::write(&md, text)?;
    println!("wrote {}", out.display());
    Ok(())
}
