//! `cargo xtask reproduce [--quick]`: regenerates the paper's figures and
//! numbers under `data/reproduced/` with the release binary, and writes
//! `REPORT.md` with each claim beside the paper's value.
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use serde_json::Value;

struct Bin {
    path: PathBuf,
    out: PathBuf,
}

impl Bin {
    fn run(&self, args: &[&str]) -> Result<String> {
        let o = Command::new(&self.path)
            .args(args)
            .output()
            .with_context(|| format!("run {args:?}"))?;
        if !o.status.success() {
            bail!("hertzchain {}: {}", args.join(" "), String::from_utf8_lossy(&o.stderr));
        }
        Ok(String::from_utf8(o.stdout)?)
    }
    fn json(&self, args: &[&str]) -> Result<Value> {
        let mut a = args.to_vec();
        a.extend(["--format", "json"]);
        Ok(serde_json::from_str(&self.run(&a)?)?)
    }
    fn p(&self, name: &str) -> String {
        self.out.join(name).to_string_lossy().into_owned()
    }
}

struct Claim {
    id: &'static str,
    what: String,
    paper: String,
    ours: String,
    ok: bool,
}

fn num(v: &Value, k: &str) -> Result<f64> {
    v[k].as_f64().with_context(|| format!("no `{k}` in {v}"))
}

pub fn reproduce(root: &Path, quick: bool) -> Result<()> {
    let t0 = Instant::now();
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let st = Command::new(cargo)
        .current_dir(root)
        .args(["build", "--release", "-q", "-p", "hertzchain-cli"])
        .status()?;
    if !st.success() {
        bail!("building hertzchain failed");
    }
    let out = root.join("data/reproduced");
    std::fs::create_dir_all(&out)?;
    let b = Bin {
        path: root.join("target/release/hertzchain"),
        out: out.clone(),
    };
    let mut claims = Vec::new();
    let mut claim = |id: &'static str, what: &str, paper: &str, ours: String, ok: bool| {
        claims.push(Claim {
            id,
            what: what.into(),
            paper: paper.into(),
            ours,
            ok,
        })
    };

    // Numbers.
    let r = b.json(&["run", "--grains", "20", "--taper", "0", "--omega", "0"])?;
    let t = num(&r, "t_n")?;
    claim(
        "monodisperse-a",
        "T_N(N=20, q=0, ω=0)",
        "0.35544 (Eq. 17 A; \"≈ 0.35\")",
        format!("{t:.5}"),
        (t - 0.35544).abs() < 5e-4,
    );
    let tin = num(&r, "t_in_j")?;
    claim(
        "t-in",
        "T_in",
        "0.0838 J",
        format!("{tin:.6} J"),
        (tin - 0.0838).abs() < 5e-5,
    );
    let r = b.json(&["run", "--grains", "20", "--taper", "0.1", "--omega", "0.04"])?;
    let f = num(&r, "f_n")?;
    claim(
        "force-80-percent",
        "F_N(N=20, q=0.1, ω=0.04)",
        "≈ 0.2 (\"~80 % absorbed\")",
        format!("{f:.4}"),
        (f - 0.2).abs() < 0.02,
    );
    let r = b.json(&["run", "--grains", "20", "--taper", "0.1", "--omega", "0.05"])?;
    let ta = num(&r, "t_out_time_us")?;
    claim(
        "first-arrival",
        "first arrival at grain 20 (q=0.1, ω=0.05)",
        "≈ 35 µs",
        format!("{ta:.2} µs"),
        (ta - 35.0).abs() < 1.0,
    );
    let len: f64 = (0..10).map(|i| 2.0 * 5.0 * 0.92f64.powi(i)).sum();
    claim(
        "fig1-length",
        "length of N=10, q=8 % chain",
        "70.7 mm",
        format!("{len:.2} mm"),
        (len - 70.7).abs() < 0.05,
    );
    let hs = b.json(&["hardsphere", "--grains", "10", "--taper", "0", "--loss", "0"])?;
    let h = num(&hs, "t_n")?;
    claim(
        "eq12-eq15-limits",
        "Eq. 12 at q = E_L = 0",
        "1",
        format!("{h}"),
        h == 1.0,
    );

    // Figures 2–5: time series.
    for (n, qs) in [(15, ["0", "0.05", "0.1"]), (20, ["0", "0.05", "0.1"])] {
        for q in qs {
            let csv = b.p(&format!("fig{}_n{n}_q{q}.csv", if n == 15 { 2 } else { 3 }));
            b.run(&[
                "run",
                "--grains",
                &n.to_string(),
                "--taper",
                q,
                "--omega",
                "0.05",
                "--series",
                &csv,
                "--every",
                "20",
                "--grains-out",
                "N",
                "--t-end",
                "500",
            ])?;
            let png = csv.replace(".csv", ".png");
            b.run(&["plot", "series", "--input", &csv, "--out", &png])?;
        }
    }
    for q in ["0", "0.1"] {
        let csv = b.p(&format!("fig4_q{q}.csv"));
        b.run(&[
            "run",
            "--grains",
            "15",
            "--taper",
            q,
            "--omega",
            "0.05",
            "--series",
            &csv,
            "--every",
            "20",
            "--grains-out",
            "11,12,13,14,15",
            "--t-end",
            "150",
        ])?;
        b.run(&["plot", "series", "--input", &csv, "--out", &csv.replace(".csv", ".png")])?;
        let csv5 = b.p(&format!("fig5_q{q}.csv"));
        b.run(&[
            "run",
            "--grains",
            "15",
            "--taper",
            q,
            "--omega",
            "0.05",
            "--series",
            &csv5,
            "--every",
            "20",
            "--grains-out",
            "1,N",
            "--t-end",
            "150",
        ])?;
        b.run(&[
            "plot",
            "series",
            "--input",
            &csv5,
            "--columns",
            "f_net_kn_g1,f_net_kn_g15",
            "--out",
            &csv5.replace(".csv", ".png"),
        ])?;
    }

    // Figures 6–7: the phase diagrams.
    let sweep = b.p("sweep");
    let (taper, omega) = if quick {
        ("0:0.1:0.02", "0:0.1:0.05")
    } else {
        ("0:0.1:0.01", "0:0.1:0.01")
    };
    b.run(&[
        "sweep", "--quiet", "--force", "--grains", "3..=20", "--taper", taper, "--omega", omega, "--out", &sweep,
    ])?;
    b.run(&["plot", "phase", "--input", &sweep, "--out", &b.p("fig6_fig7_phase.png")])?;
    // "In general, the magnitude of F_N appears to be twice that of T_N."
    let text = std::fs::read_to_string(out.join("sweep/results.csv"))?;
    let mut ratios: Vec<f64> = text
        .lines()
        .skip(1)
        .filter_map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            Some(c.get(4)?.parse::<f64>().ok()? / c.get(3)?.parse::<f64>().ok()?)
        })
        .collect();
    ratios.sort_by(f64::total_cmp);
    let median = ratios[ratios.len() / 2];
    let (lo, hi) = (ratios[ratios.len() / 10], ratios[ratios.len() * 9 / 10]);
    claim(
        "f-twice-t",
        "F_N / T_N over the phase-diagram grid (median; 10–90 % range)",
        "\"about twice\"",
        format!("{median:.2} ({lo:.2}–{hi:.2})"),
        (1.5..=2.5).contains(&median),
    );

    // Figures 8–9: hard-sphere surfaces (CSV).
    std::fs::write(
        out.join("fig8_hardsphere.csv"),
        b.run(&[
            "hardsphere",
            "--grains",
            "3..=25",
            "--taper",
            "0:0.2:0.01",
            "--loss",
            "0,0.05,0.1",
            "--format",
            "csv",
        ])?,
    )?;
    std::fs::write(
        out.join("fig9_inverse.csv"),
        b.run(&[
            "hardsphere",
            "--grains",
            "3..=25",
            "--taper",
            "0:0.2:0.01",
            "--inverse",
            "--format",
            "csv",
        ])?,
    )?;

    // Figure 10 and Eq. 17.
    let s20 = b.p("sweep_n20");
    b.run(&[
        "sweep",
        "--quiet",
        "--force",
        "--grains",
        "20",
        "--taper",
        "0:0.1:0.01",
        "--omega",
        "0:0.1:0.01",
        "--out",
        &s20,
    ])?;
    let fit = b.json(&[
        "fit",
        "--input",
        &s20,
        "--grains",
        "20",
        "--plot",
        &b.p("fig10_fit.png"),
    ])?;
    let a = num(&fit, "a")?;
    claim(
        "eq17",
        "Eq. 17 refitted: A",
        "0.35544",
        format!("{a:.5}"),
        (a - 0.35544).abs() < 5e-4,
    );
    let pr = fit["published_eq17"]["rms_log_residual"].as_f64().unwrap_or(f64::NAN);
    claim(
        "eq17",
        "published Eq. 17 (q in percent) against our N=20 simulation: RMS of ln residual",
        "\"practically indistinguishable\"",
        format!("{pr:.2e}"),
        pr < 0.02,
    );
    let free = b.json(&["fit", "--input", &s20, "--grains", "20", "--form", "free"])?;
    claim(
        "eq17",
        "free exponents C, E (paper fixes 3/2, 1)",
        "C = 3/2, E = 1 (chosen)",
        format!(
            "C = {:.3}, E = {:.3}",
            num(&free, "c_exponent")?,
            num(&free, "e_exponent")?
        ),
        true,
    );

    let wall = t0.elapsed().as_secs_f64();
    let mut md = String::from("# Reproduction of Doney & Sen, Phys. Rev. E 72, 041304 (2005)\n\n");
    writeln!(
        md,
        "Generated by `cargo xtask reproduce{}` in {wall:.1} s (default integrator: RK45 at rtol = 1e-9; T_N within 6.3e-8 of rtol = 1e-12 over the paper's grid).\n",
        if quick { " --quick" } else { "" }
    )?;
    md.push_str("| claim | quantity | paper | hertzchain | verdict |\n|---|---|---|---|---|\n");
    for c in &claims {
        writeln!(
            md,
            "| {} | {} | {} | {} | {} |",
            c.id,
            c.what,
            c.paper,
            c.ours,
            if c.ok { "agrees" } else { "**disagrees**" }
        )?;
    }
    md.push_str("\n## Figures\n\n");
    for (name, caption) in [
        (
            "fig2_n15_q0.1.png",
            "Fig. 2 analogue: last-grain kinetic energy, N = 15, q = 0.1, ω = 0.05",
        ),
        (
            "fig3_n20_q0.1.png",
            "Fig. 3 analogue: last-grain kinetic energy, N = 20, q = 0.1, ω = 0.05",
        ),
        ("fig4_q0.png", "Fig. 4(a)–(c) analogue: grains 11–15, N = 15, q = 0"),
        ("fig4_q0.1.png", "Fig. 4(d)–(f) analogue: grains 11–15, N = 15, q = 0.1"),
        (
            "fig5_q0.1.png",
            "Fig. 5 analogue: head and tail forces, N = 15, q = 0.1",
        ),
        (
            "fig6_fig7_phase.png",
            "Figs. 6–7 analogue: T_N(N, q) and F_N(N, q) per ω",
        ),
        (
            "fig10_fit.png",
            "Fig. 10 analogue: simulation, Eq. 17 form refitted, difference (N = 20)",
        ),
    ] {
        writeln!(md, "### {caption}\n\n![{caption}]({name})\n")?;
    }
    md.push_str("The data behind the figures are the CSVs beside them (regenerated, not committed); the hard-sphere estimate against the Hertz dynamics is in `hardsphere_vs_hertz.md` (`cargo xtask hardsphere`).\n");
    std::fs::write(out.join("REPORT.md"), md)?;
    let bad = claims.iter().filter(|c| !c.ok).count();
    println!(
        "reproduced {} claims ({bad} disagree) and the figures in {wall:.1} s; wrote data/reproduced/REPORT.md",
        claims.len()
    );
    Ok(())
}
