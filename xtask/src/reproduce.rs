//! `cargo xtask reproduce [--quick] [--check]`: regenerates the paper's
//! figures and numbers under `data/studies/doney-sen-2005/` with the hertzchain binary,
//! and writes `REPORT.md` with each claim of `data/studies/doney-sen-2005/claims.toml` beside
//! the paper's value. `--check` fails when a claim disagrees without an
//! explanation in the claims file, or when a listed claim is not computed.
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use hertzchain_core::ChainSpec;
use serde_json::Value;

use crate::claims::{Claim, ClaimsFile, VALUE, claims_table};
use crate::studies::Series;

pub(crate) struct Bin {
    pub(crate) path: PathBuf,
    pub(crate) out: PathBuf,
}

impl Bin {
    /// Builds the release binary under `root` and writes into `out`
    /// (created if missing).
    pub(crate) fn release(root: &Path, out: PathBuf) -> Result<Bin> {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        if !Command::new(cargo)
            .current_dir(root)
            .args(["build", "-q", "--release", "-p", "hertzchain-cli"])
            .status()?
            .success()
        {
            bail!("building hertzchain failed");
        }
        std::fs::create_dir_all(&out)?;
        Ok(Bin {
            path: root.join("target/release/hertzchain"),
            out,
        })
    }

    /// The test profile's binary (dev, opt-level 3: what the tests just
    /// built, so no release build of its own) under `root`.
    pub(crate) fn test_profile(root: &Path) -> Result<PathBuf> {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        if !Command::new(cargo)
            .current_dir(root)
            .args(["build", "-q", "-p", "hertzchain-cli"])
            .status()?
            .success()
        {
            bail!("building hertzchain failed");
        }
        Ok(root.join("target/debug/hertzchain"))
    }

    pub(crate) fn run(&self, args: &[&str]) -> Result<String> {
        let o = Command::new(&self.path)
            .args(args)
            .output()
            .with_context(|| format!("run {args:?}"))?;
        if !o.status.success() {
            bail!("hertzchain {}: {}", args.join(" "), String::from_utf8_lossy(&o.stderr));
        }
        Ok(String::from_utf8(o.stdout)?)
    }
    pub(crate) fn json(&self, args: &[&str]) -> Result<Value> {
        let mut a = args.to_vec();
        a.extend(["--format", "json"]);
        Ok(serde_json::from_str(&self.run(&a)?)?)
    }
    pub(crate) fn p(&self, name: &str) -> String {
        self.out.join(name).to_string_lossy().into_owned()
    }
}

/// Index of the largest value.
fn argmax(x: &[f64]) -> usize {
    (0..x.len()).fold(0, |b, i| if x[i] > x[b] { i } else { b })
}

fn num(v: &Value, k: &str) -> Result<f64> {
    v[k].as_f64().with_context(|| format!("no `{k}` in {v}"))
}

pub fn reproduce(root: &Path, quick: bool, check: bool) -> Result<()> {
    let defs = ClaimsFile::parse(&std::fs::read_to_string(
        root.join("data/studies/doney-sen-2005/claims.toml"),
    )?)
    .context("data/studies/doney-sen-2005/claims.toml")?;
    // Quick mode shares the test profile's build (dev, opt-level 3); the full
    // reproduction builds in release.
    let path = crate::studies::build(root, quick)?;
    // Wall time from here: the build is not part of the reproduction.
    let t0 = Instant::now();
    // The quick run (CI) must not overwrite the committed full reproduction.
    let out = if quick {
        root.join("target/reproduced-quick")
    } else {
        root.join("data/studies/doney-sen-2005")
    };
    std::fs::create_dir_all(&out)?;
    let b = Bin { path, out: out.clone() };
    let mut claims = Vec::new();
    let mut evidence = String::new();
    // (Each claim's measured quantities; what agreeing means is in the
    // claims file: `crate::claims`.)
    let mut claim = |id: &'static str, ours: String, measured: &[(&'static str, &[f64])]| {
        claims.push(Claim {
            id,
            ours,
            measured: measured.iter().map(|&(q, x)| (q, x.to_vec())).collect(),
        })
    };

    // Geometry and input.
    let len: f64 = ChainSpec::doney_sen_tapered(10, 0.08, 0.0)
        .radii_mm()?
        .iter()
        .map(|r| 2.0 * r)
        .sum();
    claim("fig1-length", format!("{len:.2} mm"), &[(VALUE, &[len])]);
    let radii = ChainSpec::doney_sen_tapered(15, 0.1, 0.05).radii_mm()?;
    claim(
        "fig4-radii",
        radii[10..]
            .iter()
            .map(|r| format!("{r:.3}"))
            .collect::<Vec<_>>()
            .join(", ")
            + " mm",
        &[(VALUE, &radii[10..])],
    );
    let r = b.json(&["run", "--grains", "20", "--taper", "0", "--omega", "0"])?;
    let t = num(&r, "t_n")?;
    claim("monodisperse-a", format!("{t:.5}"), &[(VALUE, &[t])]);
    let tin = num(&r, "t_in_j")?;
    claim("t-in", format!("{tin:.6} J"), &[(VALUE, &[tin])]);
    let r = b.json(&["run", "--grains", "20", "--taper", "0.1", "--omega", "0.04"])?;
    let f = num(&r, "f_n")?;
    claim("force-80-percent", format!("{f:.4}"), &[(VALUE, &[f])]);
    let r = b.json(&["run", "--grains", "20", "--taper", "0.1", "--omega", "0.05"])?;
    let ta = num(&r, "t_out_time_us")?;
    claim("first-arrival", format!("{ta:.2} µs"), &[(VALUE, &[ta])]);
    let hs = b.json(&["hardsphere", "--grains", "10", "--taper", "0", "--loss", "0"])?;
    let h = num(&hs, "t_n")?;
    claim("eq12-eq15-limits", format!("{h}"), &[(VALUE, &[h])]);

    // The monodisperse wave (Sec. II.A): every grain and the energy split.
    let all = b.p("n15_q0_all_grains.csv");
    let grains: Vec<String> = (1..=15).map(|g| g.to_string()).collect();
    b.run(&[
        "run",
        "--grains",
        "15",
        "--taper",
        "0",
        "--omega",
        "0.05",
        "--series",
        &all,
        "--every",
        "5",
        "--grains-out",
        &grains.join(","),
        "--t-end",
        "150",
        "--energy",
    ])?;
    let s = Series::read(&all)?;
    let t = s.column("t_us")?;
    let ke: Vec<Vec<f64>> = (1..=15)
        .map(|g| s.column(&format!("ke_j_g{g}")))
        .collect::<Result<_>>()?;
    let i13 = argmax(&ke[12]);
    claim("grain13-peak", format!("{:.2} µs", t[i13]), &[(VALUE, &[t[i13]])]);
    let (pe, e) = (s.column("pe_j")?, s.column("e_total_j")?);
    let window: Vec<usize> = (0..t.len()).filter(|&i| (40.0..=120.0).contains(&t[i])).collect();
    let ipe = window
        .iter()
        .copied()
        .fold(window[0], |m, i| if pe[i] > pe[m] { i } else { m });
    let share = pe[ipe] / e[ipe];
    claim(
        "potential-maximum",
        format!("{:.2} µs, {:.1} % of the energy", t[ipe], 100.0 * share),
        &[("time", &[t[ipe]]), ("share", &[share])],
    );
    let tail: Vec<f64> = (0..t.len()).map(|i| (10..15).map(|g| ke[g][i]).sum()).collect();
    let on: Vec<f64> = (0..t.len()).filter(|&i| tail[i] > 1e-3 * tin).map(|i| t[i]).collect();
    let (w0, w1) = (on[0], on[on.len() - 1]);
    claim(
        "window-40-120",
        format!("{w0:.1}–{w1:.1} µs"),
        &[("start", &[w0]), ("end", &[w1])],
    );
    // Width at an interior grain's peak (grain 8 of 15).
    let i8 = argmax(&ke[7]);
    let tot: f64 = ke.iter().map(|k| k[i8]).sum();
    let frac: Vec<f64> = ke.iter().map(|k| k[i8] / tot).collect();
    let three = frac[6] + frac[7] + frac[8];
    // The next layer (grains 6 and 10) carries a measurable share; the grain
    // beyond the front (11) essentially none.
    let (behind, ahead, beyond) = (frac[5], frac[9], frac[10]);
    claim(
        "solitary-wave-width",
        format!(
            "at grain 8's peak ({:.1} µs): grains 7–9 hold {:.1} %; grains 6 and 10 {behind:.1e} and {ahead:.1e}; grain 11 {beyond:.0e}",
            t[i8],
            100.0 * three
        ),
        &[
            ("three_grains", &[three]),
            ("next_layer", &[behind.min(ahead)]),
            ("beyond", &[beyond]),
        ],
    );

    // The late spike (Appendix): last grain's kinetic energy to 300 µs.
    let omegas: Vec<f64> = (0..=10).map(|k| k as f64 / 100.0).collect();
    let spike_ns: &[usize] = if quick { &[15, 20] } else { &[15, 16, 17, 18, 19, 20] };
    let mut spike_rows = String::new();
    let mut largest = Vec::new();
    let mut fig3_spike = None;
    for &n in spike_ns {
        let mut last_with = None;
        for &w in &omegas {
            let csv = b.p("late_spike.csv");
            b.run(&[
                "run",
                "--grains",
                &n.to_string(),
                "--taper",
                "0.1",
                "--omega",
                &w.to_string(),
                "--series",
                &csv,
                "--every",
                "20",
                "--grains-out",
                "N",
                "--t-end",
                "300",
            ])?;
            let s = Series::read(&csv)?;
            let (t, k) = (s.column("t_us")?, s.column(&format!("ke_j_g{n}"))?);
            let first = b.json(&[
                "run",
                "--grains",
                &n.to_string(),
                "--taper",
                "0.1",
                "--omega",
                &w.to_string(),
            ])?;
            let (t_first, k_first) = (num(&first, "t_out_time_us")?, num(&first, "t_n")? * tin);
            let late: Vec<usize> = (0..t.len()).filter(|&i| t[i] > t_first + 30.0).collect();
            let il = late
                .iter()
                .copied()
                .fold(late[0], |m, i| if k[i] > k[m] { i } else { m });
            let ratio = k[il] / k_first;
            // "Much stronger": the later maximum exceeds the first by 10 %;
            // the effect exists up to the first ω where it does not.
            if ratio > 1.1 && last_with.is_none_or(|l: f64| (w - l - 0.01).abs() < 1e-9) {
                last_with = Some(w);
            }
            if n == 20 && w == 0.05 {
                fig3_spike = Some((t[il], ratio));
            }
            writeln!(
                spike_rows,
                "| {n} | {w:.2} | {t_first:.1} | {:.1} | {ratio:.2} |",
                t[il]
            )?;
        }
        largest.push((n, last_with));
    }
    std::fs::remove_file(b.p("late_spike.csv")).ok();
    let (ts, ratio) = fig3_spike.context("N = 20, ω = 0.05 was not run")?;
    claim(
        "late-spike",
        format!("{ts:.1} µs, {ratio:.2} × the first arrival"),
        &[("time", &[ts]), ("over_first", &[ratio])],
    );
    claim(
        "late-spike-omega",
        largest
            .iter()
            .map(|(n, w)| format!("N = {n}: {}", w.map_or("none".into(), |w| format!("ω ≤ {w:.2}"))))
            .collect::<Vec<_>>()
            .join("; "),
        &[(
            VALUE,
            &largest.iter().map(|(_, w)| w.unwrap_or(f64::NAN)).collect::<Vec<_>>(),
        )],
    );
    evidence.push_str(
        "### The late spike and the first-peak rule\n\n\
         T_N and F_N use the *first* maximum, as the paper's normalisation does. The table gives, for q = 0.1, \
         the first arrival at the last grain and the largest later maximum of its kinetic energy (to 300 µs, \
         from 30 µs after the first arrival), as a multiple of the first; above 1 the first-peak rule and \
         the global maximum differ.\n\n\
         | N | ω | first arrival (µs) | later maximum at (µs) | later / first |\n|---|---|---|---|---|\n",
    );
    evidence.push_str(&spike_rows);

    // The paper's own integration error at ω > 0.
    let reference = b.json(&[
        "run",
        "--grains",
        "20",
        "--taper",
        "0.1",
        "--omega",
        "0.05",
        "--integrator",
        "rk45",
        "--rtol",
        "1e-12",
    ])?;
    let (t_ref, f_ref) = (num(&reference, "t_n")?, num(&reference, "f_n")?);
    writeln!(
        evidence,
        "\n### The paper's step at ω > 0\n\n\
         N = 20, q = 0.1, ω = 0.05, against RK45 at rtol = 1e-12 (T_N = {t_ref:.10}, F_N = {f_ref:.10}). \
         The paper's scheme applies one loss branch per step (`--integrator verlet-plain`), which is first \
         order at ω > 0; hertzchain's Verlet blends the branches over the step.\n\n\
         | integrator | dt (µs) | rel. error T_N | rel. error F_N |\n|---|---|---|---|"
    )?;
    for (integ, dt) in [
        ("verlet-plain", "1e-5"),
        ("verlet-plain", "1e-3"),
        ("verlet", "1e-3"),
        ("verlet", "1e-5"),
    ] {
        let r = b.json(&[
            "run",
            "--grains",
            "20",
            "--taper",
            "0.1",
            "--omega",
            "0.05",
            "--integrator",
            integ,
            "--dt",
            dt,
        ])?;
        writeln!(
            evidence,
            "| {integ} | {dt} | {:.2e} | {:.2e} |",
            (num(&r, "t_n")? / t_ref - 1.0).abs(),
            (num(&r, "f_n")? / f_ref - 1.0).abs()
        )?;
    }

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
        // The three tapers on one log axis, as the paper draws them.
        let fig = if n == 15 { 2 } else { 3 };
        let inputs: Vec<String> = qs
            .iter()
            .map(|q| format!("{}:ke_j_g{n}:q = {q}", b.p(&format!("fig{fig}_n{n}_q{q}.csv"))))
            .collect();
        let mut args = vec!["plot", "overlay", "--log-y"];
        for i in &inputs {
            args.extend(["--input", i.as_str()]);
        }
        let title = format!("Fig. {fig}: kinetic energy of grain {n}, N = {n}, ω = 0.05");
        let png = b.p(&format!("fig{fig}_n{n}_overlay.png"));
        args.extend(["--title", title.as_str(), "--out", png.as_str()]);
        b.run(&args)?;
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
        // Head and tail on one axis, as the paper draws them.
        let head = format!("{csv5}:f_net_kn_g1:grain 1 (struck)");
        let tail = format!("{csv5}:f_net_kn_g15:grain 15 (last)");
        let title = format!("Fig. 5: net force on the first and last grains, N = 15, q = {q}, ω = 0.05");
        b.run(&[
            "plot",
            "overlay",
            "--input",
            &head,
            "--input",
            &tail,
            "--title",
            &title,
            "--out",
            &csv5.replace(".csv", ".png"),
        ])?;
    }
    b.run(&[
        "plot",
        "chain",
        "--grains",
        "10",
        "--taper",
        "0.08",
        "--out",
        &b.p("fig1_chain.png"),
    ])?;

    // Figures 6–7: the phase diagrams, and the accuracy they are computed at.
    let sweep = b.p("sweep");
    let (taper, omega) = if quick {
        ("0:0.1:0.02", "0:0.1:0.05")
    } else {
        ("0:0.1:0.01", "0:0.1:0.01")
    };
    let grid = ["--grains", "3..=20", "--taper", taper, "--omega", omega];
    let t_sweep = Instant::now();
    b.run(&[&["sweep", "--quiet", "--force"][..], &grid, &["--out", &sweep]].concat())?;
    let sweep_wall = t_sweep.elapsed().as_secs_f64();
    b.run(&["plot", "phase", "--input", &sweep, "--out", &b.p("fig6_fig7_phase.png")])?;
    // The heatmaps also as SVG, for a paper's vector figures.
    b.run(&["plot", "phase", "--input", &sweep, "--out", &b.p("fig6_fig7_phase.svg")])?;
    let grid_rows = read_results(&out.join("sweep/results.csv"))?;
    let tight = b.p("sweep_rtol1e-12");
    b.run(
        &[
            &["sweep", "--quiet", "--force"][..],
            &grid,
            &["--integrator", "rk45", "--rtol", "1e-12", "--out", &tight],
        ]
        .concat(),
    )?;
    let tight_rows = read_results(&out.join("sweep_rtol1e-12/results.csv"))?;
    let (mut dt_max, mut df_max, mut df_over) = (0.0f64, 0.0f64, 0usize);
    for (k, (tn, fnn)) in &grid_rows {
        let (tt, ft) = tight_rows.get(k).context("grids differ")?;
        dt_max = dt_max.max((tn / tt - 1.0).abs());
        let df = (fnn / ft - 1.0).abs();
        df_max = df_max.max(df);
        if df > 1e-6 {
            df_over += 1;
        }
    }
    let accuracy = format!(
        "{} chains by RK45 at rtol = 1e-9 in {sweep_wall:.2} s; against rtol = 1e-12, the largest relative \
         difference of T_N is {dt_max:.1e} and {df_over} F_N values differ by more than 1e-6 (largest {df_max:.1e})",
        grid_rows.len()
    );
    // F_N is the first peak of the force as applied; where the last contact
    // is held in the sliding mode at its first compression maximum, the
    // compression-based value (kept as f_n_compression) is a later peak.
    let compression = read_column(&out.join("sweep/results.csv"), "f_n_compression")?;
    let differing: Vec<&(u32, i64, i64)> = grid_rows
        .iter()
        .filter(|(k, (_, f))| compression.get(*k).is_some_and(|c| (c / f - 1.0).abs() > 1e-6))
        .map(|(k, _)| k)
        .collect();
    let differ = differing.len();
    let span = |pick: fn(&(u32, i64, i64)) -> i64| {
        let (lo, hi) = differing
            .iter()
            .fold((i64::MAX, i64::MIN), |(a, b), k| (a.min(pick(k)), b.max(pick(k))));
        (lo, hi)
    };
    let ((n_lo, n_hi), (q_lo, q_hi), (w_lo, w_hi)) = (span(|k| k.0 as i64), span(|k| k.1), span(|k| k.2));
    let patch = if differ == 0 {
        "nowhere".to_string()
    } else {
        format!(
            "all at N = {n_lo}…{n_hi}, q = {:.2}…{:.2}, ω = {:.2}…{:.2}",
            q_lo as f64 / 100.0,
            q_hi as f64 / 100.0,
            w_lo as f64 / 100.0,
            w_hi as f64 / 100.0
        )
    };
    writeln!(
        evidence,
        "\n### F_N: the force's first peak, and the compression maximum\n\n\
         F_in and F_out are the first maxima in time of the contact force as the dynamics applies it, \
         loading, unloading or sliding; where the force jumps down (a switch to unloading, or an entry into \
         the sliding mode at dδ/dt = 0) the peak is the left limit, the loading value k δ^(3/2). Where the \
         last contact reaches its first compression maximum and its neighbours then hold it in the sliding \
         mode, the force drops at once and the overlap grows again later: the first maximum of the overlap \
         (`f_n_compression` in the JSON and results.csv, the rule used before) is then a later, larger \
         peak. Over the {} chains of the phase diagrams the two differ (by more than 1e-6) at {differ}, \
         {patch}: the patch where the F_N maps once jumped up ×1.5–2. The force's first peak falls smoothly \
         with ω there, as T_N does (q = 0.1):\n\n\
         | N | ω | T_N | F_N (force) | F_N (compression) |\n|---|---|---|---|---|",
        grid_rows.len()
    )?;
    for n in [16u32, 20] {
        for k in 4..=10 {
            let w = k as f64 / 100.0;
            let kk = key(n, 0.1, w);
            if let (Some((t, f)), Some(c)) = (grid_rows.get(&kk), compression.get(&kk)) {
                writeln!(evidence, "| {n} | {w:.2} | {t:.6} | {f:.6} | {c:.6} |")?;
            }
        }
    }
    // "In general, the magnitude of F_N appears to be twice that of T_N."
    let mut ratios: Vec<f64> = grid_rows.values().map(|(t, f)| f / t).collect();
    ratios.sort_by(f64::total_cmp);
    let median = ratios[ratios.len() / 2];
    let (lo, hi) = (ratios[ratios.len() / 10], ratios[ratios.len() * 9 / 10]);
    let at = |n: u32, q: f64, w: f64| -> Result<f64> {
        let (t, f) = grid_rows
            .get(&key(n, q, w))
            .with_context(|| format!("no N={n} q={q} ω={w} in the grid"))?;
        Ok(f / t)
    };
    claim(
        "f-twice-t",
        format!(
            "median {median:.2} (10–90 %: {lo:.2}–{hi:.2}); {:.2} at N = 20, q = 0, ω = 0; {:.2} at N = 20, q = 0.1, ω = 0",
            at(20, 0.0, 0.0)?,
            at(20, 0.1, 0.0)?
        ),
        &[(VALUE, &[median])],
    );
    let tn = |n: u32, q: f64| -> Result<f64> {
        Ok(grid_rows
            .get(&key(n, q, 0.0))
            .with_context(|| format!("no N={n} q={q} ω=0"))?
            .0)
    };
    let g: Vec<f64> = [0.04, 0.06, 0.08, 0.1]
        .iter()
        .map(|&q| Ok((tn(20, q)? / tn(20, 0.0)?).ln() / (q * q)))
        .collect::<Result<_>>()?;
    let (gmin, gmax) = (
        g.iter().copied().fold(f64::INFINITY, f64::min),
        g.iter().copied().fold(0.0f64, |a, x| a.max(x.abs())),
    );
    let spread = gmax / gmin.abs();
    claim(
        "gaussian-in-q",
        format!(
            "ln(T_N(q)/T_N(0))/q² = {} at q = 0.04, 0.06, 0.08, 0.1 (max/min {spread:.2})",
            g.iter().map(|x| format!("{x:.1}")).collect::<Vec<_>>().join(", ")
        ),
        &[(VALUE, &[spread])],
    );
    let dec: Vec<f64> = [5, 10, 15]
        .iter()
        .map(|&n| Ok((tn(n, 0.1)? / tn(n + 5, 0.1)?).ln()))
        .collect::<Result<_>>()?;
    let dspread = dec.iter().copied().fold(0.0f64, f64::max) / dec.iter().copied().fold(f64::INFINITY, f64::min);
    claim(
        "exponential-in-n",
        format!(
            "decrements {} (max/min {dspread:.2})",
            dec.iter().map(|x| format!("{x:.3}")).collect::<Vec<_>>().join(", ")
        ),
        &[(VALUE, &[dspread])],
    );
    let hs = |q: &str| -> Result<f64> {
        num(
            &b.json(&["hardsphere", "--grains", "20", "--taper", q, "--loss", "0"])?,
            "t_n",
        )
    };
    let (r0, r1) = (tn(20, 0.0)? / hs("0")?, tn(20, 0.1)? / hs("0.1")?);
    claim(
        "hard-sphere-normalization",
        format!("Hertz / Eq. 12 = {r0:.3} at q = 0, {r1:.3} at q = 0.1"),
        &[(VALUE, &[r1 / r0])],
    );

    // Figures 8–9: hard-sphere surfaces, data and plot.
    let kinds: [(&str, &[&str]); 2] = [
        ("fig8_hardsphere", &["--loss", "0,0.05,0.1"]),
        ("fig9_inverse", &["--inverse"]),
    ];
    for (name, kind) in kinds {
        let mut args = vec!["hardsphere", "--grains", "3..=25", "--taper", "0:0.2:0.01"];
        args.extend(kind);
        let csv = b.run(&[&args[..], &["--format", "csv"]].concat())?;
        std::fs::write(out.join(format!("{name}.csv")), csv)?;
        b.run(&[&args[..], &["--plot", &b.p(&format!("{name}.png"))]].concat())?;
    }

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
    // Fig. 10 as PNG and SVG; the fit is the same both times.
    let mut fit = serde_json::Value::Null;
    for fig in ["fig10_fit.png", "fig10_fit.svg"] {
        fit = b.json(&["fit", "--input", &s20, "--grains", "20", "--plot", &b.p(fig)])?;
    }
    let a = num(&fit, "a")?;
    claim("eq17-a", format!("{a:.5}"), &[(VALUE, &[a])]);
    let pr = fit["published_eq17"]["rms_log_residual"]
        .as_f64()
        .context("no published_eq17.rms_log_residual")?;
    claim("eq17-published", format!("{pr:.2e}"), &[(VALUE, &[pr])]);
    let free = b.json(&["fit", "--input", &s20, "--grains", "20", "--form", "free"])?;
    let (c, e) = (num(&free, "c_exponent")?, num(&free, "e_exponent")?);
    claim(
        "eq17-exponents",
        format!("C = {c:.3}, E = {e:.3}"),
        &[("c", &[c]), ("e", &[e])],
    );

    // The report.
    let wall = t0.elapsed().as_secs_f64();
    let (table, problems, disagree) = claims_table(&defs, &claims);
    let made = format!(
        "Generated by `cargo xtask reproduce{}` in {wall:.1} s (after the build) on {} threads. Ratios: {accuracy}. \
         Time series: velocity Verlet at the default step (shortest binary contact time / 1000). \
         Claims and tolerances: [`claims.toml`](claims.toml).",
        if quick { " --quick" } else { "" },
        std::thread::available_parallelism().map_or(1, |n| n.get())
    );
    let figures: Vec<(String, String)> = [
        ("fig1_chain.png", "Fig. 1 analogue: the N = 10, q = 8 % chain"),
        (
            "fig2_n15_overlay.png",
            "Fig. 2 analogue: last-grain kinetic energy, N = 15, q = 0, 0.05, 0.1, ω = 0.05",
        ),
        (
            "fig3_n20_overlay.png",
            "Fig. 3 analogue: last-grain kinetic energy, N = 20, q = 0, 0.05, 0.1, ω = 0.05",
        ),
        ("fig4_q0.png", "Fig. 4(a)–(c) analogue: grains 11–15, N = 15, q = 0"),
        ("fig4_q0.1.png", "Fig. 4(d)–(f) analogue: grains 11–15, N = 15, q = 0.1"),
        ("fig5_q0.png", "Fig. 5 analogue: head and tail forces, N = 15, q = 0"),
        (
            "fig5_q0.1.png",
            "Fig. 5 analogue: head and tail forces, N = 15, q = 0.1",
        ),
        (
            "fig6_fig7_phase.png",
            "Figs. 6–7 analogue: T_N(N, q) and F_N(N, q) per ω",
        ),
        (
            "fig8_hardsphere.png",
            "Fig. 8 analogue: hard-sphere T_N (Eq. 15) of tapered chains",
        ),
        ("fig9_inverse.png", "Fig. 9 analogue: hard-sphere T_N of inverse chains"),
        (
            "fig10_fit.png",
            "Fig. 10 analogue: simulation, Eq. 17 form refitted, difference (N = 20)",
        ),
    ]
    .iter()
    .map(|&(n, c)| (n.to_string(), c.to_string()))
    .collect();
    crate::studies::write_report(
        &out,
        &defs,
        &made,
        &table,
        &disagree,
        &evidence,
        &figures,
        "The data behind the figures are the CSVs beside them (regenerated, not committed); the hard-sphere \
         estimate against the Hertz dynamics is in `hardsphere_vs_hertz.md` (`cargo xtask hardsphere`).\n",
    )?;
    println!(
        "reproduced {} claims ({} disagree, {} explained) and 10 figures in {wall:.1} s (after the build); wrote {}",
        claims.len(),
        disagree.len(),
        disagree.len() - problems.iter().filter(|p| p.contains("no explanation")).count(),
        out.join("REPORT.md").display()
    );
    println!("accuracy: {accuracy}");
    if check && !problems.is_empty() {
        bail!("reproduce --check:\n  {}", problems.join("\n  "));
    }
    for p in &problems {
        eprintln!("warning: {p}");
    }
    Ok(())
}

/// (N, q, ω) in hundredths → (T_N, F_N).
type Grid = std::collections::HashMap<(u32, i64, i64), (f64, f64)>;

/// Grid key with q and ω in hundredths.
fn key(n: u32, q: f64, w: f64) -> (u32, i64, i64) {
    (n, (q * 100.0).round() as i64, (w * 100.0).round() as i64)
}

/// (N, q, ω) → (T_N, F_N) from a sweep's results.csv.
fn read_results(path: &Path) -> Result<Grid> {
    let (t, f) = (read_column(path, "t_n")?, read_column(path, "f_n")?);
    Ok(t.into_iter()
        .filter_map(|(k, t)| f.get(&k).map(|&f| (k, (t, f))))
        .collect())
}

/// (N, q, ω) → one numeric column of a sweep's results.csv (rows where it
/// is empty are left out).
pub(crate) fn read_column(path: &Path, name: &str) -> Result<Grid1> {
    let text = std::fs::read_to_string(path).with_context(|| format!("read {}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().context("empty results")?.split(',').collect();
    let col = |n: &str| {
        header
            .iter()
            .position(|h| *h == n)
            .with_context(|| format!("no column {n}"))
    };
    let (cn, cq, cw, cx) = (col("grains")?, col("taper")?, col("omega")?, col(name)?);
    let mut m = std::collections::HashMap::new();
    for l in lines {
        let c: Vec<&str> = l.split(',').collect();
        if let Ok(x) = c[cx].parse::<f64>() {
            m.insert(key(c[cn].parse()?, c[cq].parse()?, c[cw].parse()?), x);
        }
    }
    Ok(m)
}

pub(crate) type Grid1 = std::collections::HashMap<(u32, i64, i64), f64>;
