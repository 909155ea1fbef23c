//! The real `hertzchain` binary: output keys, files, and clear errors for
//! bad input (stderr, non-zero exit, never a panic).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn hertzchain(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hertzchain"))
        .args(args)
        .output()
        .expect("run hertzchain")
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hertzchain-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn scene(name: &str, text: &str) -> String {
    let p = tmp(name);
    std::fs::write(&p, text).unwrap();
    p.to_string_lossy().into_owned()
}

/// Fails with a message on stderr that contains every `needles` entry.
fn check_error(args: &[&str], needles: &[&str]) {
    let out = hertzchain(args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success(),
        "{args:?} succeeded; stdout: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    assert!(out.stdout.is_empty(), "{args:?} wrote to stdout");
    assert!(!stderr.contains("panicked"), "{args:?} panicked: {stderr}");
    for n in needles {
        assert!(stderr.contains(n), "{args:?}: stderr lacks `{n}`:\n{stderr}");
    }
}

#[test]
fn bad_flags_get_clear_errors() {
    check_error(&["run", "--grains", "1"], &["grains = 1", "at least 2"]);
    check_error(&["run", "--taper", "1"], &["taper = 1", "0 ≤ q < 1"]);
    check_error(&["run", "--taper", "-0.1"], &["taper = -0.1"]);
    check_error(&["run", "--inverse", "--taper", "-0.2"], &["taper = -0.2", "q ≥ 0"]);
    check_error(&["run", "--inverse", "--grains", "3000", "--taper", "1"], &["finite"]);
    check_error(&["run", "--radius", "0"], &["radius_mm = 0"]);
    check_error(&["run", "--radius", "NaN"], &["radius_mm = NaN"]);
    check_error(&["run", "--density", "-3"], &["density_mg_per_mm3 = -3"]);
    check_error(&["run", "--d-coef", "0"], &["d_coef_mm2_per_kn = 0"]);
    check_error(
        &["run", "--youngs-modulus", "400", "--poisson", "0.5"],
        &["poisson_ratio = 0.5", "−1 < σ < 0.5"],
    );
    check_error(
        &["run", "--youngs-modulus", "400", "--poisson", "-1.2"],
        &["poisson_ratio = -1.2"],
    );
    check_error(&["run", "--omega", "1"], &["omega = 1", "0 ≤ ω < 1"]);
    check_error(&["run", "--velocity", "0"], &["v0 = 0"]);
    check_error(&["run", "--dt", "0"], &["dt = 0", "> 0"]);
    check_error(&["run", "--dt", "-1e-3"], &["dt = -0.001"]);
    check_error(&["run", "--dt", "0.5"], &["stability limit", "use dt ≤"]);
    check_error(&["run", "--t-end", "-5"], &["t_end = -5"]);
    check_error(&["run", "--t-end", "1"], &["no first peak", "raise --t-end"]);
    check_error(&["run", "--grains", "abc"], &["invalid value 'abc'"]);
    check_error(&["run", "--scene", "x.toml", "--grains", "5"], &["cannot be used with"]);
    check_error(
        &[
            "run",
            "--series",
            &tmp("s.csv").to_string_lossy(),
            "--grains-out",
            "1,99",
        ],
        &["grains-out = 99", "1…20"],
    );
}

#[test]
fn bad_scenes_get_clear_errors() {
    let chain = "[chain]\nkind = \"tapered\"\ngrains = 5\ntaper = 0.1\n";
    let s = scene("unknown.toml", &format!("omgea = 0.1\n{chain}"));
    check_error(&["run", "--scene", &s], &["unknown field `omgea`", "line 1"]);
    let s = scene("unknown2.toml", &format!("{chain}[run]\ndt = 0.001\n"));
    check_error(&["run", "--scene", &s], &["unknown field `dt`", "line 6"]);
    let s = scene(
        "malformed.toml",
        "[chain]\nkind = \"tapered\"\ngrains = 5\ntaper = = 0.1\n",
    );
    check_error(&["run", "--scene", &s], &["line 4", "column"]);
    let s = scene(
        "overlap.toml",
        "[chain]\nkind = \"explicit\"\nradii_mm = [5.0, 4.0, 3.0]\ngaps_mm = [0.0, -0.01, 0.0, 0.0]\n",
    );
    check_error(&["run", "--scene", &s], &["initial overlap", "grain 1 – grain 2"]);
    let s = scene(
        "gaps.toml",
        "[chain]\nkind = \"explicit\"\nradii_mm = [5.0, 4.0]\ngaps_mm = [0.0]\n",
    );
    check_error(&["run", "--scene", &s], &["gaps_mm has 1 entries", "3"]);
    check_error(
        &["run", "--scene", "/nonexistent/scene.toml"],
        &["/nonexistent/scene.toml"],
    );
}

#[test]
fn json_has_the_documented_keys() {
    let out = hertzchain(&[
        "run", "--grains", "10", "--taper", "0.05", "--omega", "0.02", "--energy", "--format", "json",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    for key in [
        "t_n",
        "f_n",
        "t_in_j",
        "t_out_j",
        "t_out_time_us",
        "f_in_kn",
        "f_out_kn",
        "f_in_time_us",
        "f_out_time_us",
        "dt_us",
        "steps",
        "integrator",
        "stopped_at_us",
        "energy_initial_j",
        "energy_final_j",
        "dissipated_j",
    ] {
        assert!(v.get(key).is_some(), "missing `{key}` in {text}");
    }
    let t_n = v["t_n"].as_f64().unwrap();
    assert!(t_n > 0.0 && t_n < 1.0);
    assert!((v["t_out_j"].as_f64().unwrap() / v["t_in_j"].as_f64().unwrap() - t_n).abs() < 1e-12);
    assert!(!text.contains("NaN"));
    // The default integrator is the RK45 reference at rtol 1e-9.
    assert_eq!(v["integrator"], "rk45");
}

#[test]
fn scene_file_and_flags_agree() {
    let s = scene(
        "paper.toml",
        "omega = 0.05\n[chain]\nkind = \"tapered\"\ngrains = 12\ntaper = 0.08\n[run]\nuntil = \"first-peaks\"\n",
    );
    let a = hertzchain(&["run", "--scene", &s, "--format", "json"]);
    let b = hertzchain(&[
        "run", "--grains", "12", "--taper", "0.08", "--omega", "0.05", "--format", "json",
    ]);
    assert!(a.status.success() && b.status.success());
    assert_eq!(a.stdout, b.stdout);
}

#[test]
fn series_csv_has_units_in_its_columns() {
    let path = tmp("series.csv");
    let p = path.to_string_lossy();
    let out = hertzchain(&[
        "run", "--grains", "5", "--series", &p, "--every", "50", "--t-end", "200", "--energy",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    assert_eq!(
        header,
        "t_us,u_mm_g1,v_mm_per_us_g1,ke_j_g1,f_net_kn_g1,u_mm_g5,v_mm_per_us_g5,ke_j_g5,f_net_kn_g5,ke_total_j,pe_j,e_total_j,work_in_j,dissipated_omega_j,dissipated_dashpot_j,dissipated_drag_j"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert!(rows.len() > 10);
    // The first row is the initial state: grain 1 at v0, grain 5 at rest.
    assert_eq!(rows[0][0], 0.0);
    assert_eq!(rows[0][2], 0.01);
    assert_eq!(rows[0][6], 0.0);
    // A series runs to t_end by default.
    assert!(rows.last().unwrap()[0] > 199.0);
    // A name ending in .svg gives the same figure as SVG: its labels are
    // text, its curves paths.
    let (png, svg) = (tmp("series.png"), tmp("series.svg"));
    for fig in [&png, &svg] {
        let out = hertzchain(&[
            "plot",
            "series",
            "--input",
            &p,
            "--out",
            &fig.to_string_lossy(),
            "--columns",
            "ke_j_g5,f_net_kn_g1",
        ]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    }
    assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG");
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg"), "{}", &text[..text.len().min(200)]);
    for label in ["kinetic energy of grain 5", "net force (kN)", "time (µs)"] {
        assert!(text.contains(label), "{label} missing from the SVG");
    }
    assert!(text.contains("<polyline") || text.contains("<path"));
    check_error(
        &[
            "plot",
            "series",
            "--input",
            &p,
            "--out",
            &png.to_string_lossy(),
            "--columns",
            "nope",
        ],
        &["`nope` is not a column"],
    );
}

#[test]
fn hardsphere_closed_forms() {
    let out = hertzchain(&["hardsphere", "--grains", "11", "--taper", "0.1"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let want = (4.0 * 0.729 / (1.729f64 * 1.729)).powi(10);
    assert!((v["t_n"].as_f64().unwrap() - want).abs() < 1e-14);
    assert_eq!(v["grains"], 11);
    let out = hertzchain(&[
        "hardsphere",
        "--grains",
        "3..=25",
        "--taper",
        "0:0.2:0.01",
        "--format",
        "csv",
    ]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(text.lines().count(), 1 + 23 * 21);
    let png = tmp("fig8.png");
    let out = hertzchain(&[
        "hardsphere",
        "--grains",
        "3..=6",
        "--taper",
        "0:0.1:0.05",
        "--loss",
        "0,0.05",
        "--plot",
        &png.to_string_lossy(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG");
    let fig1 = tmp("fig1.png");
    assert!(
        hertzchain(&["plot", "chain", "--out", &fig1.to_string_lossy()])
            .status
            .success()
    );
    assert_eq!(&std::fs::read(&fig1).unwrap()[1..4], b"PNG");
    check_error(
        &["plot", "chain", "--grains", "1", "--out", &fig1.to_string_lossy()],
        &["grains = 1"],
    );
    check_error(&["hardsphere", "--taper", "1"], &["taper = 1"]);
    check_error(&["hardsphere", "--grains", "1"], &["grains = 1"]);
    check_error(&["hardsphere", "--loss", "-0.1"], &["E_L = -0.1"]);
    check_error(&["hardsphere", "--taper", "0.2:0.1:0.01"], &["range is empty"]);
    check_error(&["hardsphere", "--taper", "0:0.1:0"], &["step must be > 0"]);
}

#[test]
fn rk45_and_error_estimate_from_the_command_line() {
    let out = hertzchain(&[
        "run",
        "--grains",
        "8",
        "--integrator",
        "rk45",
        "--rtol",
        "1e-9",
        "--estimate-error",
        "--format",
        "json",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["integrator"], "rk45");
    for key in ["t_n_err", "f_n_err", "events", "rejected_steps"] {
        assert!(v[key].is_number(), "missing `{key}`");
    }
    // A plain RK45 run checks itself (the same estimate, unasked); one
    // told not to runs once and says nothing of its error; Verlet's default
    // does not double itself.
    let json = |args: &[&str]| -> serde_json::Value {
        let out = hertzchain(args);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let plain = json(&["run", "--grains", "8", "--format", "json"]);
    assert_eq!(plain["integrator"], "rk45");
    assert_eq!(plain["t_n_err"], v["t_n_err"]);
    assert_eq!(plain["t_n"], v["t_n"]);
    assert_eq!(plain["error_basis"], "tighter-tolerance");
    let once = json(&["run", "--grains", "8", "--no-estimate-error", "--format", "json"]);
    assert_eq!(once["t_n"], v["t_n"]);
    assert!(
        once.get("t_n_err").is_none() && once.get("error_basis").is_none(),
        "{once}"
    );
    let verlet = json(&["run", "--grains", "8", "--integrator", "verlet", "--format", "json"]);
    assert!(verlet.get("t_n_err").is_none(), "{verlet}");
    check_error(
        &["run", "--estimate-error", "--no-estimate-error"],
        &["--estimate-error", "--no-estimate-error", "cannot be used with"],
    );
    check_error(
        &["run", "--integrator", "rk45", "--rtol", "0"],
        &["rtol = 0", "1e-14 ≤ rtol ≤ 1e-2"],
    );
    check_error(
        &["run", "--integrator", "rk45", "--dt", "0.001"],
        &["--dt sets the Verlet step"],
    );
    check_error(
        &["run", "--integrator", "verlet", "--rtol", "1e-8"],
        &["--integrator rk45"],
    );
}

#[test]
fn quick_work_precision_benchmark_writes_its_files() {
    let dir = tmp("bench");
    let out = hertzchain(&["bench", "--quick", "--out", &dir.to_string_lossy()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let csv = std::fs::read_to_string(dir.join("work_precision.csv")).unwrap();
    let mut lines = csv.lines();
    assert!(
        lines
            .next()
            .unwrap()
            .starts_with("scene,group,integrator,setting,parameter,wall_s,steps,t_n_rel_err")
    );
    // (5 paper + 7 physics scenes) × (default + 3 Verlet steps + 3 RK45
    // tolerances).
    assert_eq!(lines.count(), 12 * 7);
    let md = std::fs::read_to_string(dir.join("work_precision.md")).unwrap();
    assert!(md.contains("Cheapest Verlet setting") || md.contains("No Verlet setting"));
    let png = std::fs::read(dir.join("work_precision.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
}

const GRID: [&str; 6] = ["--grains", "3..=12", "--taper", "0:0.1:0.02", "--omega", "0:0.05:0.01"];

fn sweep(extra: &[&str]) -> Output {
    let mut args = vec!["sweep", "--quiet"];
    args.extend(GRID);
    args.extend(extra);
    hertzchain(&args)
}

#[test]
fn sweep_is_deterministic_shardable_and_survives_sigkill() {
    let base = tmp("sweep-base");
    let _ = std::fs::remove_dir_all(&base);
    let out = sweep(&["--out", &base.to_string_lossy()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let reference = std::fs::read(base.join("results.csv")).unwrap();
    assert_eq!(String::from_utf8_lossy(&reference).lines().count(), 1 + 10 * 6 * 6);
    let meta: serde_json::Value = serde_json::from_slice(&std::fs::read(base.join("metadata.json")).unwrap()).unwrap();
    for key in ["config", "threads", "started", "finished", "wall_s", "build"] {
        assert!(meta.get(key).is_some(), "metadata lacks {key}");
    }

    // One thread gives the same bytes, and so do three on any machine (the
    // pool is the size asked for, the calling thread one of it).
    let on_threads = |name: &str, threads: &str| {
        let dir = tmp(name);
        let _ = std::fs::remove_dir_all(&dir);
        assert!(
            sweep(&["--out", &dir.to_string_lossy(), "--threads", threads])
                .status
                .success()
        );
        let m: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("metadata.json")).unwrap()).unwrap();
        (dir, m["threads"].as_u64())
    };
    let (one, threads) = on_threads("sweep-one", "1");
    assert_eq!(std::fs::read(one.join("results.csv")).unwrap(), reference);
    assert_eq!(threads, Some(1));
    let (three, threads) = on_threads("sweep-three", "3");
    assert_eq!(threads, Some(3));
    assert_eq!(std::fs::read(three.join("results.csv")).unwrap(), reference);

    // Three shards merged give the same bytes.
    let mut dirs = Vec::new();
    for k in 0..3 {
        let d = tmp(&format!("sweep-shard{k}"));
        let _ = std::fs::remove_dir_all(&d);
        assert!(
            sweep(&["--out", &d.to_string_lossy(), "--shard", &format!("{k}/3")])
                .status
                .success()
        );
        dirs.push(d.to_string_lossy().into_owned());
    }
    let merged = tmp("sweep-merged");
    let mut args = vec!["merge".to_string()];
    args.extend(dirs.iter().cloned());
    args.extend(["--out".to_string(), merged.to_string_lossy().into_owned()]);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let out = hertzchain(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(std::fs::read(merged.join("results.csv")).unwrap(), reference);
    let png = tmp("phase.png");
    let out = hertzchain(&[
        "plot",
        "phase",
        "--input",
        &merged.to_string_lossy(),
        "--out",
        &png.to_string_lossy(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG");
    check_error(
        &[
            "plot",
            "phase",
            "--input",
            "/nonexistent",
            "--out",
            &png.to_string_lossy(),
        ],
        &["hertzchain sweep"],
    );
    check_error(
        &["merge", &dirs[0], &dirs[1], "--out", &merged.to_string_lossy()],
        &["points are missing"],
    );
    check_error(
        &[
            "merge",
            &dirs[0],
            &base.to_string_lossy(),
            "--out",
            &merged.to_string_lossy(),
        ],
        &["different sweep"],
    );

    // SIGKILL in the middle of a longer sweep, then --resume.
    const LONG: [&str; 6] = ["--grains", "3..=30", "--taper", "0:0.1:0.01", "--omega", "0:0.1:0.01"];
    let full = tmp("sweep-long");
    let _ = std::fs::remove_dir_all(&full);
    let mut args = vec!["sweep", "--quiet", "--out"];
    let fs_ = full.to_string_lossy().into_owned();
    args.push(&fs_);
    args.extend(LONG);
    assert!(hertzchain(&args).status.success());
    let reference = std::fs::read(full.join("results.csv")).unwrap();
    let killed = tmp("sweep-killed");
    let _ = std::fs::remove_dir_all(&killed);
    let k = killed.to_string_lossy().into_owned();
    let mut args = vec!["sweep", "--quiet", "--threads", "1", "--out", &k];
    args.extend(LONG);
    let mut child = Command::new(env!("CARGO_BIN_EXE_hertzchain"))
        .args(&args)
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    while !killed.join("checkpoint.bin").exists() && t0.elapsed().as_secs() < 30 {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    std::thread::sleep(std::time::Duration::from_millis(400));
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    assert!(
        !killed.join("results.csv").exists(),
        "the sweep finished before it was killed"
    );
    let mut again = vec!["sweep", "--out", &k];
    again.extend(LONG);
    check_error(&again, &["--resume"]);
    let mut resume = vec!["sweep", "--quiet", "--resume", "--out", &k];
    resume.extend(LONG);
    let out = hertzchain(&resume);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(std::fs::read(killed.join("results.csv")).unwrap(), reference);
}

#[test]
fn bad_sweeps_get_clear_errors() {
    let d = tmp("sweep-bad");
    let _ = std::fs::remove_dir_all(&d);
    let ds = d.to_string_lossy().into_owned();
    check_error(
        &["sweep", "--grains", "10..=3", "--taper", "0", "--out", &ds],
        &["range is empty"],
    );
    check_error(
        &["sweep", "--grains", "3", "--taper", "0.1:0:0.01", "--out", &ds],
        &["range is empty"],
    );
    check_error(
        &["sweep", "--grains", "3", "--taper", "0:0.1:0", "--out", &ds],
        &["step must be > 0"],
    );
    check_error(
        &["sweep", "--grains", "3", "--taper", "0", "--shard", "3/3", "--out", &ds],
        &["0 ≤ K < M"],
    );
    // A corrupt checkpoint is reported, never reused.
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(d.join("checkpoint.bin"), b"not a checkpoint").unwrap();
    check_error(
        &["sweep", "--grains", "3", "--taper", "0", "--out", &ds, "--resume"],
        &["corrupt or truncated", "--force"],
    );
    let out = hertzchain(&[
        "sweep", "--quiet", "--grains", "3", "--taper", "0", "--out", &ds, "--force",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // A point that fails is recorded and does not stop the others.
    let f = tmp("sweep-fail");
    let _ = std::fs::remove_dir_all(&f);
    let out = hertzchain(&[
        "sweep",
        "--quiet",
        "--grains",
        "1,3",
        "--taper",
        "0",
        "--out",
        &f.to_string_lossy(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let csv = std::fs::read_to_string(f.join("results.csv")).unwrap();
    assert!(csv.lines().nth(1).unwrap().contains("error: grains = 1"), "{csv}");
    assert!(csv.lines().nth(2).unwrap().ends_with(",ok"), "{csv}");
}

#[test]
fn fit_reads_a_sweep() {
    let d = tmp("sweep-fit");
    let _ = std::fs::remove_dir_all(&d);
    let ds = d.to_string_lossy().into_owned();
    let out = hertzchain(&[
        "sweep",
        "--quiet",
        "--grains",
        "10",
        "--taper",
        "0:0.1:0.02",
        "--omega",
        "0:0.1:0.02",
        "--out",
        &ds,
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let png = tmp("fig10.png");
    let ps = png.to_string_lossy().into_owned();
    let out = hertzchain(&[
        "fit", "--input", &ds, "--grains", "10", "--form", "weibull", "--format", "json", "--plot", &ps,
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in [
        "a",
        "b",
        "d",
        "c_exponent",
        "e_exponent",
        "rms_log_residual",
        "max_abs_residual",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    let a = v["a"].as_f64().unwrap();
    assert!(a > 0.2 && a < 0.6, "A = {a}");
    assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG");
    check_error(&["fit", "--input", &ds, "--grains", "7"], &["no points with N = 7"]);
    // One N cannot determine an N-dependence.
    check_error(
        &["fit", "--input", &ds, "--over-n", "1"],
        &["coefficients but the data determine only"],
    );
    // One q value cannot determine B: a clear error, not garbage.
    let one = tmp("sweep-fit-one");
    let _ = std::fs::remove_dir_all(&one);
    let os = one.to_string_lossy().into_owned();
    assert!(
        hertzchain(&[
            "sweep",
            "--quiet",
            "--grains",
            "10",
            "--taper",
            "0.05",
            "--omega",
            "0:0.1:0.02",
            "--out",
            &os
        ])
        .status
        .success()
    );
    check_error(
        &["fit", "--input", &os, "--grains", "10", "--form", "weibull"],
        &["coefficients but the data determine only"],
    );
}

#[test]
fn verlet_sweeps_give_the_same_bytes_on_every_kernel_and_thread_count() {
    let grid = [
        "sweep",
        "--quiet",
        "--grains",
        "3..=12",
        "--taper",
        "0:0.1:0.05",
        "--omega",
        "0:0.1:0.05",
        "--integrator",
        "verlet",
    ];
    // Results and metadata, or the error text when the CPU lacks the kernel.
    let run = |extra: &[&str], name: &str| -> Result<(Vec<u8>, serde_json::Value), String> {
        let d = tmp(name);
        let _ = std::fs::remove_dir_all(&d);
        let mut args = grid.to_vec();
        let ds = d.to_string_lossy().into_owned();
        args.extend(["--out", &ds]);
        args.extend(extra);
        let out = hertzchain(&args);
        if !out.status.success() {
            return Err(String::from_utf8_lossy(&out.stderr).into_owned());
        }
        let meta = serde_json::from_slice(&std::fs::read(d.join("metadata.json")).unwrap()).unwrap();
        Ok((std::fs::read(d.join("results.csv")).unwrap(), meta))
    };
    let (reference, meta) = run(&["--kernel", "scalar"], "kernel-scalar").unwrap();
    assert_eq!(meta["build"]["lane_kernel"], "none");
    // The metadata says which path the points took.
    let paths = |m: &serde_json::Value| {
        let p = &m["paths_this_run"];
        [&p["lanes"], &p["scalar"], &p["rerun"]].map(|x| x.as_u64().unwrap())
    };
    assert_eq!(paths(&meta), [0, 90, 0]);
    for (k, threads) in [("auto", "2"), ("portable", "1"), ("avx2", "2"), ("avx512", "1")] {
        match run(&["--kernel", k, "--threads", threads], &format!("kernel-{k}")) {
            Ok((bytes, meta)) => {
                assert_eq!(bytes, reference, "--kernel {k} --threads {threads}");
                assert_ne!(meta["build"]["lane_kernel"], "none");
                let [lanes, scalar, rerun] = paths(&meta);
                assert!(lanes > 60 && scalar == 0 && lanes + rerun == 90, "{:?}", paths(&meta));
            }
            Err(e) => assert!(
                e.contains("this CPU does not support it") && !["auto", "portable"].contains(&k),
                "--kernel {k}: {e}"
            ),
        }
    }
}

#[test]
fn off_path_outputs_say_what_they_are() {
    // Small ratios keep their digits in the table (T_out was printed as
    // 0.000000000 J).
    let out = hertzchain(&["run", "--grains", "30", "--taper", "0.2", "--omega", "0.1"]);
    assert!(out.status.success());
    let table = String::from_utf8_lossy(&out.stdout);
    let t_n = table.lines().find(|l| l.starts_with("T_N")).unwrap();
    assert!(t_n.contains("e-7") && !t_n.contains("0.000000000"), "{t_n}");
    // The force's first peak and, beside it, the later compression maximum.
    assert!(table.contains("F_N (δ max)"), "{table}");

    // A sweep whose every point fails exits non-zero and says so, even quietly.
    let dir = tmp("all-failed");
    let out = hertzchain(&[
        "sweep",
        "--quiet",
        "--force",
        "--grains",
        "5",
        "--taper",
        "0:0.3:0.1",
        "--t-end",
        "0.1",
        "--out",
        &dir.to_string_lossy(),
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("every point of the sweep failed (4 of 4)"));
    // Grid values keep the decimals they were written with.
    let csv = std::fs::read_to_string(dir.join("results.csv")).unwrap();
    assert!(
        csv.contains("\n5,0.3,0,") && !csv.contains("0.30000000000000004"),
        "{csv}"
    );

    // A series run that ends before a peak is not an error: the missing
    // ratio is null.
    let series = tmp("short.csv");
    let out = hertzchain(&[
        "run",
        "--grains",
        "120",
        "--taper",
        "0",
        "--omega",
        "0",
        "--right",
        "free",
        "--t-end",
        "60",
        "--series",
        &series.to_string_lossy(),
        "--format",
        "json",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["t_n"].is_null() && v["f_in_kn"].is_number(), "{v}");
    // Without a series the same run is an error that says what to raise.
    check_error(
        &[
            "run", "--grains", "120", "--taper", "0", "--omega", "0", "--right", "free", "--t-end", "60",
        ],
        &["no first peak", "raise --t-end"],
    );

    // A step budget stops a run cleanly with what it measured.
    let out = hertzchain(&["run", "--max-steps", "50", "--format", "json"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["stop_reason"], "max-steps");
    assert_eq!(v["steps"], 50);
}

#[test]
fn per_contact_series_from_both_integrators() {
    // The applied force equals k δ^{3/2} on loading, (1 − ω) k δ^{3/2} on
    // unloading and lies between while sliding; summed with the next
    // contact it gives m a of the last grain. RK45 series come from the
    // dense output at a uniform interval.
    for (name, extra) in [
        ("c-verlet.csv", vec!["--every", "20"]),
        ("c-rk45.csv", vec!["--integrator", "rk45", "--sample-us", "0.05"]),
    ] {
        let path = tmp(name);
        let p = path.to_string_lossy().into_owned();
        let mut args = vec![
            "run",
            "--grains",
            "20",
            "--taper",
            "0.1",
            "--omega",
            "0.06",
            "--t-end",
            "60",
            "--series",
            &p,
            "--grains-out",
            "20",
            "--contacts-out",
            "19,N",
        ];
        args.extend(extra);
        let out = hertzchain(&args);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let text = std::fs::read_to_string(&path).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let col = |name: &str| {
            header
                .iter()
                .position(|h| *h == name)
                .unwrap_or_else(|| panic!("{name}"))
        };
        let (d, f, m, f20) = (
            col("delta_mm_c19"),
            col("force_kn_c19"),
            col("mode_c19"),
            col("force_kn_c20"),
        );
        let fnet = col("f_net_kn_g20");
        // k of contact 19: √(R19 R20 / (R19 + R20)) / D.
        let r19 = 5.0 * 0.9f64.powi(18);
        let r20 = 5.0 * 0.9f64.powi(19);
        let k = (r19 * r20 / (r19 + r20)).sqrt() / 0.003266;
        let mut seen = [0usize; 4];
        let mut rows = 0;
        for line in lines {
            let x: Vec<f64> = line.split(',').map(|v| v.parse().unwrap()).collect();
            let (delta, force, mode) = (x[d], x[f], x[m] as usize);
            let loading = if delta > 0.0 { k * delta.powf(1.5) } else { 0.0 };
            let tol = 1e-9 * loading + 1e-15;
            match mode {
                0 => assert!(force < 1e-290, "{name}: open contact with force {force}"),
                1 => assert!((force - loading).abs() <= tol, "{name}: loading {force} vs {loading}"),
                2 => assert!(
                    force >= 0.94 * loading - tol && force < loading,
                    "{name}: unloading {force}"
                ),
                3 => assert!(
                    force >= 0.94 * loading - tol && force <= loading + tol,
                    "{name}: sliding {force}"
                ),
                _ => panic!("mode {mode}"),
            }
            seen[mode] += 1;
            // Net force on the last grain: its left contact minus the wall's.
            assert!(
                (x[fnet] - (force - x[f20])).abs() <= 1e-12 * force.max(x[f20]) + 1e-15,
                "{name}"
            );
            rows += 1;
        }
        assert!(rows > 100, "{name}: {rows} rows");
        assert!(seen[1] > 0 && seen[0] > 0, "{name}: modes seen {seen:?}");
    }
}

#[test]
fn a_loaded_chain_at_rest_runs_to_t_end_and_bad_loads_are_refused() {
    // No [impulse] with a [load]: the chain starts at rest, runs to t_end
    // and says there are no ratios (it is not an error).
    let s = scene(
        "rest.toml",
        "[chain]\nkind = \"tapered\"\ngrains = 6\ntaper = 0.1\n[load]\nforce_kn = 0.05\n[run]\nt_end_us = 50.0\n",
    );
    let out = hertzchain(&["run", "--scene", &s]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(
        text.contains("nothing was struck") && text.contains("precompressed by 0.05 kN"),
        "{text}"
    );
    let json = hertzchain(&["run", "--scene", &s, "--format", "json"]);
    let v: serde_json::Value = serde_json::from_slice(&json.stdout).unwrap();
    assert!(v["t_n"].is_null() && v["stop_reason"] == "t-end", "{v}");
    // Refusals name the value and what is allowed, on stderr, exit ≠ 0.
    for (args, says) in [
        (vec!["run", "--load-kn", "-1"], "load force_kn = -1"),
        (
            vec!["run", "--load-kn", "0.05", "--right", "free"],
            "a wall at both ends",
        ),
        (vec!["run", "--load-kn", "1e6"], "lower the load"),
    ] {
        let out = hertzchain(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains(says), "{args:?}: {err}");
    }
    let both = scene(
        "both.toml",
        "[chain]\nkind = \"tapered\"\ngrains = 6\ntaper = 0.1\n[load]\nforce_kn = 0.05\nright_wall_displacement_mm = 0.01\n",
    );
    let out = hertzchain(&["run", "--scene", &both]);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("exactly one of force_kn"));
}

#[test]
fn sweeps_over_scene_keys() {
    let dir = |name: &str| {
        let d = tmp(name);
        let _ = std::fs::remove_dir_all(&d);
        d.to_string_lossy().into_owned()
    };
    let sweep = |args: &[&str]| {
        let mut all = vec!["sweep", "--quiet"];
        all.extend(args);
        let out = hertzchain(&all);
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    };
    // The paper's flags are shorthand of --set: the same bytes.
    let (a, b) = (dir("set-short"), dir("set-long"));
    sweep(&[
        "--grains",
        "3..=6",
        "--taper",
        "0:0.1:0.05",
        "--omega",
        "0,0.05",
        "--out",
        &a,
    ]);
    sweep(&[
        "--grains",
        "3..=6",
        "--set",
        "chain.taper=0:0.1:0.05",
        "--set",
        "omega=0,0.05",
        "--out",
        &b,
    ]);
    let short = std::fs::read(format!("{a}/results.csv")).unwrap();
    assert_eq!(short, std::fs::read(format!("{b}/results.csv")).unwrap());
    assert!(String::from_utf8_lossy(&short).starts_with("grains,taper,omega,t_n,"));
    // Any key of a base scene: one column per key, named by its path, first
    // axis outermost.
    let base = scene(
        "sweep-base.toml",
        "[chain]\nkind = \"tapered\"\ngrains = 8\ntaper = 0.05\n[contact]\nexponent = 1.5\n[load]\nforce_kn = 0.01\n\
         [impulse]\nvelocity_mm_per_us = 0.01\n",
    );
    let c = dir("set-scene");
    sweep(&[
        "--scene",
        &base,
        "--set",
        "load.force_kn=0.001,0.01",
        "--set",
        "contact.exponent=1.5,2",
        "--out",
        &c,
    ]);
    let csv = std::fs::read_to_string(format!("{c}/results.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert!(rows[0].starts_with("load.force_kn,contact.exponent,t_n,"), "{csv}");
    assert_eq!(rows.len(), 5);
    assert!(
        rows[2].starts_with("0.001,2,") && rows[3].starts_with("0.01,1.5,"),
        "{csv}"
    );
    // The swept values reach the run: no two points agree.
    let t_n: Vec<&str> = rows[1..].iter().map(|r| r.split(',').nth(2).unwrap()).collect();
    for i in 0..t_n.len() {
        for j in 0..i {
            assert_ne!(t_n[i], t_n[j], "{csv}");
        }
    }
    // --show-point prints a scene that `run --scene` repeats to the bit.
    let shown = hertzchain(&["sweep", "--show-point", &c, "2"]);
    assert!(shown.status.success(), "{}", String::from_utf8_lossy(&shown.stderr));
    let point = scene("sweep-point.toml", &String::from_utf8_lossy(&shown.stdout));
    let rerun = hertzchain(&["run", "--scene", &point, "--format", "json"]);
    assert!(rerun.status.success(), "{}", String::from_utf8_lossy(&rerun.stderr));
    // (Compared as written: serde_json's parser may round the last digit.)
    let json = String::from_utf8_lossy(&rerun.stdout);
    assert!(json.contains(&format!("\"t_n\": {},", t_n[2])), "{json} vs {}", t_n[2]);
    // Keys that do not exist, or do not fit the chain, are refused with the
    // keys that do; so are values of the wrong type and malformed --set.
    check_error(
        &[
            "sweep",
            "--scene",
            &base,
            "--set",
            "chain.tapr=0.1",
            "--out",
            &dir("bad1"),
        ],
        &["tapr", "expected one of", "taper"],
    );
    check_error(
        &[
            "sweep",
            "--scene",
            &base,
            "--set",
            "chain.radii_mm=1",
            "--out",
            &dir("bad2"),
        ],
        &["radii_mm", "grains"],
    );
    check_error(
        &[
            "sweep",
            "--scene",
            &base,
            "--set",
            "chain.grains=2.5",
            "--out",
            &dir("bad3"),
        ],
        &["chain.grains takes integers"],
    );
    check_error(
        &["sweep", "--scene", &base, "--set", "omega", "--out", &dir("bad4")],
        &["KEY=VALUES"],
    );
    check_error(&["sweep", "--grains", "3", "--out", &dir("bad5")], &["--taper"]);
    check_error(&["sweep", "--show-point", &c, "9"], &["from 0 to 3"]);
    // Plots by key: any two swept keys as a phase diagram, curves by key.
    let png = tmp("set-phase.png");
    let pngs = png.to_string_lossy().into_owned();
    for args in [
        vec![
            "plot",
            "phase",
            "--input",
            &c,
            "--out",
            &pngs,
            "--x",
            "contact.exponent",
            "--y",
            "load.force_kn",
        ],
        vec![
            "plot",
            "line",
            "--input",
            &c,
            "--out",
            &pngs,
            "--x",
            "load.force_kn",
            "--by",
            "contact.exponent",
        ],
    ] {
        let _ = std::fs::remove_file(&png);
        let out = hertzchain(&args);
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(std::fs::metadata(&png).unwrap().len() > 10_000);
    }
    check_error(
        &["plot", "phase", "--input", &c, "--out", &pngs, "--x", "taper"],
        &["not an axis", "load.force_kn, contact.exponent"],
    );
    check_error(
        &["plot", "line", "--input", &c, "--out", &pngs, "--x", "load.force_kn"],
        &["contact.exponent has 2 values"],
    );
}

#[test]
fn ensemble_sweeps_summarise_their_realisations_and_shard() {
    // `ensemble = M` in the base scene becomes the innermost disorder.seed
    // axis; ensemble.csv holds the statistics per point of the other axes,
    // equal to `run`'s ensemble of the same scene, and shards merged give
    // the one-go bytes of both files.
    let text = "[chain]\nkind = \"tapered\"\ngrains = 12\ntaper = 0.05\n\
                [disorder]\nradius_rel = 0.05\ndistribution = \"normal\"\nseed = 3\nensemble = 6\n";
    let base = scene("ens-base.toml", text);
    let dir = |name: &str| {
        let d = tmp(name);
        let _ = std::fs::remove_dir_all(&d);
        d.to_string_lossy().into_owned()
    };
    let (one, s0, s1, merged) = (dir("ens-one"), dir("ens-s0"), dir("ens-s1"), dir("ens-merged"));
    let sweep = |out: &str, extra: &[&str]| {
        let mut args = vec![
            "sweep",
            "--quiet",
            "--scene",
            &base,
            "--set",
            "chain.taper=0,0.05",
            "--out",
            out,
        ];
        args.extend(extra);
        let o = hertzchain(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    for (extra, out) in [
        (&[][..], &one),
        (&["--shard", "0/2"][..], &s0),
        (&["--shard", "1/2"][..], &s1),
    ] {
        sweep(out, extra);
    }
    let o = hertzchain(&["merge", &s0, &s1, "--out", &merged]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["results.csv", "ensemble.csv"] {
        assert_eq!(
            std::fs::read(format!("{one}/{f}")).unwrap(),
            std::fs::read(format!("{merged}/{f}")).unwrap(),
            "{f}"
        );
    }
    let results = std::fs::read_to_string(format!("{one}/results.csv")).unwrap();
    assert!(results.starts_with("taper,disorder.seed,t_n,"), "{results}");
    assert_eq!(results.lines().count(), 1 + 2 * 6);
    let ens = std::fs::read_to_string(format!("{one}/ensemble.csv")).unwrap();
    let row: Vec<&str> = ens.lines().nth(2).unwrap().split(',').collect();
    assert_eq!(row[0], "0.05");
    assert_eq!(row[1], "6");
    // An elastic ensemble left to the default integrator is extrapolated by
    // `sweep` as by `run`: the same numbers, bit for bit, and results.csv
    // says how each point was computed (kept through shards, a merge and a
    // resume); named, RK45 gives `run --integrator rk45`'s.
    let run = hertzchain(&["run", "--scene", &base, "--format", "json"]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let json = String::from_utf8_lossy(&run.stdout);
    assert!(json.contains("\"integration\": \"extrapolated\""), "{json}");
    assert!(json.contains(&format!("\"mean\": {},", row[2])), "{json} vs {ens}");
    assert!(
        results.lines().next().unwrap().ends_with(",status,integration"),
        "{results}"
    );
    assert!(
        results.lines().skip(1).all(|l| l.ends_with(",ok,extrapolated")),
        "{results}"
    );
    let resume = [
        "sweep",
        "--scene",
        &base,
        "--set",
        "chain.taper=0,0.05",
        "--out",
        &one,
        "--resume",
    ];
    let o = hertzchain(&resume);
    let said = String::from_utf8_lossy(&o.stderr);
    assert!(
        said.contains("0 points computed, 12 reused") && said.contains("12 of the folder's points extrapolated,"),
        "{said}"
    );
    assert_eq!(std::fs::read_to_string(format!("{one}/results.csv")).unwrap(), results);
    // Resumed with an integrator named, it would mix methods: refused, saying why.
    check_error(
        &[&resume[..], &["--integrator", "rk45"]].concat(),
        &["extrapolates its ensemble", "without an integrator"],
    );
    // --show-point of an extrapolated realisation: a one-realisation
    // ensemble, which `run` extrapolates to the same bits.
    let shown = hertzchain(&["sweep", "--show-point", &one, "8"]);
    let point = scene("ens-point.toml", &String::from_utf8_lossy(&shown.stdout));
    let run = hertzchain(&["run", "--scene", &point, "--format", "json"]);
    let json: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    let row8: Vec<&str> = results.lines().nth(9).unwrap().split(',').collect();
    for (k, col) in [("t_n", 2), ("f_n", 3)] {
        let got = json["realisations"][0][k].as_f64().unwrap();
        assert_eq!(got, row8[col].parse::<f64>().unwrap(), "{k}: {json}");
    }
    let rk = dir("ens-rk45");
    sweep(&rk, &["--integrator", "rk45"]);
    let rk_results = std::fs::read_to_string(format!("{rk}/results.csv")).unwrap();
    assert!(rk_results.lines().next().unwrap().ends_with(",status"), "{rk_results}");
    let rk_ens = std::fs::read_to_string(format!("{rk}/ensemble.csv")).unwrap();
    let rk_row: Vec<&str> = rk_ens.lines().nth(2).unwrap().split(',').collect();
    let run = hertzchain(&["run", "--scene", &base, "--format", "json", "--integrator", "rk45"]);
    let json = String::from_utf8_lossy(&run.stdout);
    assert!(
        json.contains(&format!("\"mean\": {},", rk_row[2])),
        "{json} vs {rk_ens}"
    );
    let (x, r): (f64, f64) = (row[2].parse().unwrap(), rk_row[2].parse().unwrap());
    assert!(x != r && (x - r).abs() < 1e-6 * r, "extrapolated {x} vs RK45 {r}");
    // Plotted by key, the realisations are averaged (mean ± sd bars).
    let png = tmp("ens-line.png");
    let pngs = png.to_string_lossy().into_owned();
    let o = hertzchain(&["plot", "line", "--input", &one, "--x", "taper", "--out", &pngs]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(std::fs::metadata(&png).unwrap().len() > 10_000);
    // A swept seed and an ensemble do not mix.
    check_error(
        &[
            "sweep",
            "--scene",
            &base,
            "--set",
            "disorder.seed=1..=3",
            "--out",
            &dir("ens-bad"),
        ],
        &["sweep the seed or give `ensemble`"],
    );
}

#[test]
fn an_ensemble_of_chains_at_rest_says_nothing_was_struck() {
    // A loaded chain without an impulse starts at rest; struck, the same
    // ensemble gives its ratios.
    let text = "[chain]\nkind = \"monodisperse\"\ngrains = 8\n[load]\nforce_kn = 0.05\n\
                [disorder]\nradius_rel = 0.05\ndistribution = \"uniform\"\nseed = 3\nensemble = 3\n\
                [run]\nt_end_us = 20.0\n";
    let at_rest = scene("ens-at-rest", text);
    let o = hertzchain(&["run", "--scene", &at_rest]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("nothing was struck"), "{out}");
    assert!(!out.contains("not found in any realisation"), "{out}");
    let struck = scene(
        "ens-struck",
        &format!("{text}[impulse]\nvelocity_mm_per_us = 0.01\n").replace("t_end_us = 20.0", "t_end_us = 1000.0"),
    );
    let o = hertzchain(&["run", "--scene", &struck]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && out.contains("T_N ") && !out.contains("nothing was struck"),
        "{out}"
    );
}

#[test]
fn a_verlet_ensemble_runs_in_lanes_with_the_same_numbers_and_says_so() {
    let base = scene(
        "ens-lanes",
        "omega = 0.05\n[chain]\nkind = \"monodisperse\"\ngrains = 16\n\
         [disorder]\nradius_rel = 0.05\ndistribution = \"uniform\"\nseed = 3\nensemble = 20\n",
    );
    let json = |kernel: &str| {
        let o = hertzchain(&[
            "run",
            "--scene",
            &base,
            "--integrator",
            "verlet",
            "--kernel",
            kernel,
            "--format",
            "json",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap()
    };
    let (lanes, alone) = (json("auto"), json("scalar"));
    let paths = |v: &serde_json::Value| -> Vec<String> {
        v["realisations"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r["path"].as_str().unwrap().to_string())
            .collect()
    };
    assert!(paths(&lanes).iter().any(|p| p == "lanes"), "{:?}", paths(&lanes));
    assert!(paths(&alone).iter().all(|p| p == "scalar"));
    let strip = |mut v: serde_json::Value| {
        for r in v["realisations"].as_array_mut().unwrap() {
            r.as_object_mut().unwrap().remove("path");
        }
        v
    };
    assert_eq!(strip(lanes), strip(alone));
    let table = hertzchain(&["run", "--scene", &base, "--integrator", "verlet"]);
    let text = String::from_utf8_lossy(&table.stdout);
    assert!(text.contains("in SIMD lanes ("), "{text}");
    check_error(&["run", "--kernel", "scalar"], &["--kernel", "ensemble", "one chain"]);
}

#[test]
fn an_ensemble_sweep_survives_sigkill() {
    // 11 tapers × 150 realisations: killed mid-way, resumed, the bytes of
    // results.csv and ensemble.csv are those of an uninterrupted run.
    let base = scene(
        "ens-kill.toml",
        "[chain]\nkind = \"tapered\"\ngrains = 16\ntaper = 0.05\n\
         [disorder]\nradius_rel = 0.03\ndistribution = \"uniform\"\nseed = 11\nensemble = 150\n",
    );
    let grid = ["--scene", base.as_str(), "--set", "chain.taper=0:0.1:0.01"];
    let full = tmp("ens-kill-full");
    let _ = std::fs::remove_dir_all(&full);
    let fs_ = full.to_string_lossy().into_owned();
    let mut args = vec!["sweep", "--quiet", "--out", &fs_];
    args.extend(grid);
    assert!(hertzchain(&args).status.success());
    let killed = tmp("ens-killed");
    let _ = std::fs::remove_dir_all(&killed);
    let k = killed.to_string_lossy().into_owned();
    let mut args = vec!["sweep", "--quiet", "--threads", "1", "--out", &k];
    args.extend(grid);
    let mut child = Command::new(env!("CARGO_BIN_EXE_hertzchain"))
        .args(&args)
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    while !killed.join("checkpoint.bin").exists() && t0.elapsed().as_secs() < 30 {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    std::thread::sleep(std::time::Duration::from_millis(300));
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    assert!(
        !killed.join("results.csv").exists(),
        "the sweep finished before it was killed"
    );
    let mut resume = vec!["sweep", "--quiet", "--resume", "--out", &k];
    resume.extend(grid);
    let out = hertzchain(&resume);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for f in ["results.csv", "ensemble.csv"] {
        assert_eq!(
            std::fs::read(killed.join(f)).unwrap(),
            std::fs::read(full.join(f)).unwrap(),
            "{f}"
        );
    }
}

/// Sends Ctrl-C (SIGINT) to `child` and returns its stderr, once it has
/// exited with status 130.
fn interrupt(child: std::process::Child) -> String {
    let sent = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let done = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&done.stderr).into_owned();
    assert_eq!(done.status.code(), Some(130), "{stderr}");
    stderr
}

/// Waits (up to a minute) until `path` exists.
fn wait_for(path: &Path) {
    let t0 = std::time::Instant::now();
    while !path.exists() && t0.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
}

/// Two search folders hold the same best.toml and history.csv, byte for
/// byte.
fn same_search(a: &Path, b: &Path) {
    for f in ["best.toml", "history.csv"] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f}"
        );
    }
}

fn optimize(out: &Path, extra: &[&str]) -> Output {
    let base = scene(
        "optimize-base.toml",
        "omega = 0.05\n[chain]\nkind = \"tapered\"\ngrains = 8\ntaper = 0.1\n",
    );
    let o = out.to_string_lossy().into_owned();
    let mut args = vec![
        "optimize",
        "--quiet",
        "--scene",
        &base,
        "--vary",
        "radii",
        "--radius-mm",
        "1:6",
        "--mass-mg",
        "4000",
        "--out",
        &o,
    ];
    args.extend(extra);
    hertzchain(&args)
}

#[test]
fn optimize_beats_the_taper_reproduces_its_best_and_resumes_after_sigkill() {
    let a = tmp("opt-a");
    let _ = std::fs::remove_dir_all(&a);
    let small = [
        "--evaluations",
        "240",
        "--particles",
        "12",
        "--restarts",
        "2",
        "--seed",
        "3",
    ];
    let out = optimize(&a, &small);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for f in [
        "best.toml",
        "history.csv",
        "report.md",
        "convergence.png",
        "best_chain.png",
    ] {
        assert!(a.join(f).exists(), "{f} missing");
    }
    // The same seed gives the same search, byte for byte.
    let b = tmp("opt-b");
    let _ = std::fs::remove_dir_all(&b);
    assert!(optimize(&b, &small).status.success());
    for f in ["best.toml", "history.csv"] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f}"
        );
    }
    // Every feasible design meets the mass budget; the best is no worse
    // than the uniform taper of that mass (the first swarm starts from it).
    let history = std::fs::read_to_string(a.join("history.csv")).unwrap();
    let mut lines = history.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (mass, obj, status) = (col("mass_mg"), col("objective"), col("status"));
    let mut best = f64::INFINITY;
    let mut rows = 0;
    for l in lines {
        let v: Vec<&str> = l.split(',').collect();
        if v[status] == "ok" {
            let m: f64 = v[mass].parse().unwrap();
            assert!((m - 4000.0).abs() < 1e-9 * 4000.0, "mass {m}");
            best = best.min(v[obj].parse().unwrap());
        }
        rows += 1;
    }
    assert!(rows >= 200, "{rows} evaluations");
    let report = std::fs::read_to_string(a.join("report.md")).unwrap();
    let taper: f64 = report
        .lines()
        .find(|l| l.starts_with("| best uniform taper"))
        .and_then(|l| l.split('|').nth(2))
        .and_then(|x| x.trim().parse().ok())
        .expect("the report gives the taper's objective");
    assert!(best <= taper, "optimum {best} vs taper {taper}");
    // `run --scene best.toml` repeats the best design's F_N exactly.
    let run = hertzchain(&[
        "run",
        "--scene",
        &a.join("best.toml").to_string_lossy(),
        "--format",
        "json",
    ]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let j: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(j["f_n"].as_f64().unwrap(), best);
    // A second search in the same folder is refused without --resume.
    check_error(
        &[
            "optimize",
            "--scene",
            &tmp("optimize-base.toml").to_string_lossy(),
            "--vary",
            "radii",
            "--radius-mm",
            "1:6",
            "--mass-mg",
            "4000",
            "--out",
            &a.to_string_lossy(),
        ],
        &["--resume", "--force"],
    );

    // SIGKILL in the middle of a longer search, then --resume: the same
    // history and best as an uninterrupted search.
    let long = [
        "--evaluations",
        "6000",
        "--particles",
        "30",
        "--restarts",
        "1",
        "--seed",
        "5",
    ];
    let full = tmp("opt-full");
    let _ = std::fs::remove_dir_all(&full);
    assert!(optimize(&full, &long).status.success());
    let killed = tmp("opt-killed");
    let _ = std::fs::remove_dir_all(&killed);
    let base = tmp("optimize-base.toml").to_string_lossy().into_owned();
    let k = killed.to_string_lossy().into_owned();
    let mut args = vec![
        "optimize",
        "--quiet",
        "--scene",
        &base,
        "--vary",
        "radii",
        "--radius-mm",
        "1:6",
        "--mass-mg",
        "4000",
        "--out",
        &k,
    ];
    args.extend(long);
    let mut child = Command::new(env!("CARGO_BIN_EXE_hertzchain"))
        .args(&args)
        .spawn()
        .unwrap();
    wait_for(&killed.join("evaluations.bin"));
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    assert!(
        !killed.join("history.csv").exists(),
        "the search finished before it was killed"
    );
    let out = optimize(&killed, &[&long[..], &["--resume"]].concat());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    same_search(&full, &killed);

    // Ctrl-C (SIGINT) stops before the next generation with the checkpoint
    // saved and exit status 130; --resume then gives the same bytes.
    let stopped = tmp("opt-sigint");
    let _ = std::fs::remove_dir_all(&stopped);
    let k = stopped.to_string_lossy().into_owned();
    let at = args.iter().position(|x| *x == "--out").unwrap() + 1;
    args[at] = &k;
    let child = Command::new(env!("CARGO_BIN_EXE_hertzchain"))
        .args(&args)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    wait_for(&stopped.join("evaluations.bin"));
    let stderr = interrupt(child);
    assert!(
        stderr.contains("interrupted after") && stderr.contains("resume"),
        "{stderr}"
    );
    assert!(!stopped.join("history.csv").exists());
    let out = optimize(&stopped, &[&long[..], &["--resume"]].concat());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    same_search(&full, &stopped);
}

#[test]
fn bad_searches_get_clear_errors() {
    let d = tmp("opt-bad");
    let ds = d.to_string_lossy().into_owned();
    let base = scene(
        "optimize-bad.toml",
        "[chain]\nkind = \"tapered\"\ngrains = 6\ntaper = 0.1\n",
    );
    let run = |extra: &[&str]| {
        let mut a = vec!["optimize", "--scene", &base, "--out", &ds, "--force"];
        a.extend(extra);
        a.iter().map(|s| s.to_string()).collect::<Vec<_>>()
    };
    let check = |extra: &[&str], needles: &[&str]| {
        let a = run(extra);
        check_error(&a.iter().map(String::as_str).collect::<Vec<_>>(), needles);
    };
    check(
        &["--vary", "radii", "--radius-mm", "5:1"],
        &["radius bounds", "MIN < MAX"],
    );
    check(&["--vary", "radii", "--objective", "g_n"], &["objective", "wall_force"]);
    check(
        &["--vary", "radii", "--mass-mg", "1e9"],
        &["no design gave the objective"],
    );
    check(&["--vary", "chain.tapr=0:0.3"], &["tapr"]);
    check(
        &["--vary", "radii", "--optimizer", "annealing"],
        &["--optimizer annealing", "auto", "swarm", "cmaes"],
    );
    check(
        &["--vary", "radii", "--materials", "gold"],
        &["gold", "[materials.NAME]"],
    );
    check(
        &["--vary", "radii", "--evaluations", "5"],
        &["evaluations", "particles × restarts"],
    );
}

#[test]
fn maxima_cover_the_whole_run_and_bound_the_first_peaks() {
    let out = hertzchain(&[
        "run", "--maxima", "--until", "t-end", "--t-end", "300", "--format", "json",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let f = |k: &str| j[k].as_f64().unwrap_or_else(|| panic!("{k} missing: {j}"));
    // The largest values over the run are at least the first peaks, and the
    // ratios are theirs.
    assert!(f("f_out_max_kn") >= f("f_out_kn") * (1.0 - 1e-9));
    assert!(f("t_out_max_j") >= f("t_out_j") * (1.0 - 1e-9));
    assert!((f("f_n_max") - f("f_out_max_kn") / f("f_in_max_kn")).abs() < 1e-15);
    assert!((f("t_n_max") - f("t_out_max_j") / f("t_in_j")).abs() < 1e-15);
    assert!(f("f_wall_max_kn") > 0.0 && f("f_wall_max_time_us") > f("f_out_time_us"));
    assert_eq!(f("stopped_at_us"), 300.0);
}

#[test]
fn overlay_draws_several_series_and_names_a_missing_column() {
    let a = tmp("overlay-a.csv");
    let b = tmp("overlay-b.csv");
    for (p, q) in [(&a, "0"), (&b, "0.1")] {
        let out = hertzchain(&[
            "run",
            "--grains",
            "6",
            "--taper",
            q,
            "--series",
            &p.to_string_lossy(),
            "--every",
            "50",
            "--grains-out",
            "N",
            "--t-end",
            "100",
        ]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    }
    let png = tmp("overlay.png");
    let (ia, ib) = (
        format!("{}:ke_j_g6:q = 0", a.to_string_lossy()),
        format!("{}:ke_j_g6:q = 0.1", b.to_string_lossy()),
    );
    let out = hertzchain(&[
        "plot",
        "overlay",
        "--log-y",
        "--input",
        &ia,
        "--input",
        &ib,
        "--out",
        &png.to_string_lossy(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG");
    let bad = format!("{}:ke_j_g7", a.to_string_lossy());
    check_error(
        &["plot", "overlay", "--input", &bad, "--out", &png.to_string_lossy()],
        &["no column ke_j_g7"],
    );
    check_error(
        &[
            "plot",
            "overlay",
            "--input",
            &a.to_string_lossy(),
            "--out",
            &png.to_string_lossy(),
        ],
        &["FILE.csv:COLUMN"],
    );
}

#[test]
fn an_rk45_series_without_an_interval_samples_the_verlet_grid_and_says_so() {
    // Was refused ("needs --sample-us"); now the RK45 series takes the time
    // grid a Verlet series of the scene would have, and says its interval.
    let chain = [
        "run", "--grains", "10", "--taper", "0.05", "--omega", "0.05", "--t-end", "40",
    ];
    let (rk, vv) = (tmp("rk45-series.csv"), tmp("verlet-series.csv"));
    let run = |extra: &[&str], path: &Path| {
        let mut args: Vec<&str> = chain.to_vec();
        args.extend(extra);
        args.extend(["--series", path.to_str().unwrap()]);
        let out = hertzchain(&args);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        (
            String::from_utf8_lossy(&out.stderr).into_owned(),
            std::fs::read_to_string(path).unwrap(),
        )
    };
    let (note, rk_csv) = run(&["--integrator", "rk45"], &rk);
    let (_, vv_csv) = run(&["--integrator", "verlet"], &vv);
    assert!(
        note.contains("samples the dense output every") && note.contains("--sample-us"),
        "{note}"
    );
    let times = |csv: &str| -> Vec<f64> {
        csv.lines()
            .skip(1)
            .map(|l| l.split(',').next().unwrap().parse().unwrap())
            .collect()
    };
    let (a, b) = (times(&rk_csv), times(&vv_csv));
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert!((x - y).abs() < 1e-9 * y.max(1.0), "{x} vs {y}");
    }
    // The same trajectory, sampled by two integrators: the first grain's
    // velocity agrees to Verlet's error.
    let v1 = |csv: &str| -> Vec<f64> {
        csv.lines()
            .skip(1)
            .map(|l| l.split(',').nth(2).unwrap().parse().unwrap())
            .collect()
    };
    for (x, y) in v1(&rk_csv).iter().zip(&v1(&vv_csv)) {
        assert!((x - y).abs() < 1e-5, "{x} vs {y}");
    }
}

#[test]
fn a_step_budget_runs_what_t_end_alone_would_refuse() {
    // N = 40, q = 0.3: 6.8e12 default Verlet steps to 1 ms.
    let args = ["run", "--grains", "40", "--taper", "0.3", "--integrator", "verlet"];
    check_error(&args, &["too many", "--max-steps"]);
    let mut capped = args.to_vec();
    capped.extend(["--max-steps", "5000", "--format", "json"]);
    let out = hertzchain(&capped);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["stop_reason"], "max-steps");
    assert_eq!(v["steps"], 5000);
}

#[test]
fn the_studies_observables_from_the_command_line_and_their_refusals() {
    let mono = scene(
        "wave.toml",
        "[chain]\nkind = \"monodisperse\"\ngrains = 30\n[right]\nkind = \"free\"\n[impulse]\nvelocity_mm_per_us = 0.01\n",
    );
    let out = hertzchain(&["run", "--scene", &mono, "--wave", "5,25", "--format", "json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let w = &v["wave"];
    // A Hertz solitary wave of a 5 mm SiC chain struck at 10 m/s moves at
    // about 2 mm/µs and is about 1.6 spacings wide at half height.
    let speed = w["speed_mm_per_us"].as_f64().unwrap();
    assert!((1.9..2.2).contains(&speed), "{w}");
    assert!(
        w["width_grains"].as_f64().is_some() && w["peak_force_kn"].as_f64().unwrap() > 0.0,
        "{w}"
    );
    check_error(
        &["run", "--scene", &mono, "--wave", "25,5"],
        &["--wave 25,5", "1 ≤ A < B ≤ 30"],
    );
    check_error(
        &["run", "--scene", &mono, "--wave", "5,31"],
        &["--wave 5,31", "1 ≤ A < B ≤ 30"],
    );
    check_error(&["run", "--scene", &mono, "--wave", "5"], &["--wave 5", "two grains"]);
    check_error(
        &["run", "--scene", &mono, "--restitution"],
        &["restitution", "two bodies"],
    );
    let pair = scene(
        "pair.toml",
        "omega = 0.36\n[chain]\nkind = \"monodisperse\"\ngrains = 2\n[left]\nkind = \"free\"\n[right]\nkind = \"free\"\n",
    );
    let out = hertzchain(&[
        "run",
        "--scene",
        &pair,
        "--restitution",
        "--format",
        "json",
        "--rtol",
        "1e-12",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!((v["restitution"].as_f64().unwrap() - 0.8).abs() < 1e-9, "{v}");
    // Every grain and a sensor per grain, then the space–time map.
    let csv = tmp("all.csv");
    let out = hertzchain(&[
        "run",
        "--scene",
        &mono,
        "--series",
        csv.to_str().unwrap(),
        "--grains-out",
        "all",
        "--sensors",
        "all",
        "--t-end",
        "60",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let header = std::fs::read_to_string(&csv)
        .unwrap()
        .lines()
        .next()
        .unwrap()
        .to_string();
    assert!(
        header.contains("v_mm_per_us_g30") && header.contains("sensor_kn_g30"),
        "{header}"
    );
    let png = tmp("spacetime.png");
    for q in ["v", "ke", "sensor"] {
        let out = hertzchain(&[
            "plot",
            "spacetime",
            "--input",
            csv.to_str().unwrap(),
            "--quantity",
            q,
            "--out",
            png.to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{q}: {}", String::from_utf8_lossy(&out.stderr));
        assert!(std::fs::metadata(&png).unwrap().len() > 10_000);
    }
    let one = tmp("one.csv");
    let out = hertzchain(&[
        "run",
        "--scene",
        &mono,
        "--series",
        one.to_str().unwrap(),
        "--grains-out",
        "1",
        "--t-end",
        "5",
    ]);
    assert!(out.status.success());
    check_error(
        &[
            "plot",
            "spacetime",
            "--input",
            one.to_str().unwrap(),
            "--out",
            png.to_str().unwrap(),
        ],
        &["at least two grains", "--grains-out all"],
    );
}

#[test]
fn calibrate_fits_a_trace_and_refuses_bad_input_by_name() {
    // A trace the scene makes itself (an RK45 series of its sensor), fitted
    // from a start 20 % off in the striker's speed, the clock 2 µs late.
    let base = "[chain]\nkind = \"monodisperse\"\ngrains = 6\n[right]\nkind = \"free\"\n\
                [impulse]\nvelocity_mm_per_us = 0.012\n";
    let truth = scene("cal-truth.toml", &base.replace("0.012", "0.01"));
    let series = tmp("cal-series.csv");
    let out = hertzchain(&[
        "run",
        "--scene",
        &truth,
        "--integrator",
        "rk45",
        "--rtol",
        "1e-11",
        "--series",
        series.to_str().unwrap(),
        "--sample-us",
        "0.25",
        "--sensors",
        "3",
        "--grains-out",
        "6",
        "--t-end",
        "40",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&series).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let (t, g) = (0, header.iter().position(|h| *h == "sensor_kn_g3").unwrap());
    let mut csv = String::from("time_us,gauge_kn,bad\n");
    for l in lines {
        let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
        csv += &format!("{},{},x\n", v[t] + 2.0, v[g]);
    }
    let data = scene("cal-data.csv", &csv);
    let start = scene("cal-base.toml", base);
    let dir = tmp("cal-out");
    let d = dir.to_str().unwrap();
    let args = |extra: &[&'static str]| -> Vec<String> {
        let mut a: Vec<String> = [
            "calibrate",
            "--scene",
            &start,
            "--data",
            &data,
            "--time-column",
            "time_us",
            "--out",
            d,
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    // A fit that must succeed, and its calibration.json.
    let fit = |data: &str, extra: &[&str]| -> serde_json::Value {
        let mut a = vec![
            "calibrate",
            "--scene",
            &start,
            "--data",
            data,
            "--time-column",
            "time_us",
            "--out",
            d,
        ];
        a.extend_from_slice(extra);
        a.extend([
            "--quiet",
            "--signal",
            "gauge_kn=sensor_kn_g3",
            "--vary",
            "impulse.velocity_mm_per_us=0.005:0.02",
        ]);
        let out = hertzchain(&a);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        serde_json::from_str(&std::fs::read_to_string(dir.join("calibration.json")).unwrap()).unwrap()
    };
    let json = fit(&data, &["--time-shift-us", "-5:5"]);
    let v = &json["parameters"]["impulse.velocity_mm_per_us"];
    let (lo, hi) = (v["ci95"][0].as_f64().unwrap(), v["ci95"][1].as_f64().unwrap());
    // (Data without noise: the fit is the scene to the solvers' accuracy,
    // and the interval as narrow as their disagreement.)
    let value = v["value"].as_f64().unwrap();
    assert!(
        (value - 0.01).abs() < 1e-8 && lo <= value && value <= hi && hi - lo < 1e-6,
        "{v}"
    );
    let s = &json["time_shift_us"]["value"];
    assert!((s.as_f64().unwrap() - 2.0).abs() < 1e-3, "{s}");
    assert_eq!(json["converged"], true);
    for f in ["best.toml", "fit.png", "fit.csv", "report.md"] {
        assert!(dir.join(f).exists(), "{f}");
    }
    let fail = |extra: &[&'static str], needles: &[&str]| {
        let a = args(extra);
        check_error(&a.iter().map(String::as_str).collect::<Vec<_>>(), needles);
    };
    let vary = ["--vary", "impulse.velocity_mm_per_us=0.005:0.02"];
    let sig = ["--signal", "gauge_kn=sensor_kn_g3"];
    fail(
        &[&sig[..], &["--vary", "impulse.velocity_mm_per_us=0.02:0.005"]].concat(),
        &["--vary", "MIN < MAX"],
    );
    fail(
        &[&sig[..], &["--vary", "chain.grains=3:9"]].concat(),
        &["chain.grains", "integer"],
    );
    fail(
        &[&sig[..], &["--vary", "chain.nothing=0:1"]].concat(),
        &["chain.nothing"],
    );
    fail(
        &[&sig[..], &["--vary", "material.youngs_modulus_gpa=100:300"]].concat(),
        &["material.youngs_modulus_gpa"],
    );
    fail(
        &[&["--signal", "gauge=sensor_kn_g3"][..], &vary[..]].concat(),
        &["--signal", "gauge", "gauge_kn"],
    );
    fail(
        &[&["--signal", "bad=sensor_kn_g3"][..], &vary[..]].concat(),
        &["bad", "finite numbers"],
    );
    fail(
        &[&["--signal", "gauge_kn=sensor_kn_g9"][..], &vary[..]].concat(),
        &["sensor_kn_g9", "1…6"],
    );
    fail(
        &[&["--signal", "gauge_kn=speed"][..], &vary[..]].concat(),
        &["speed", "a series column"],
    );
    fail(
        &[&sig[..], &vary[..], &["--time-shift-us", "5:-5"]].concat(),
        &["--time-shift-us", "MIN < MAX"],
    );
    fail(
        &[&sig[..], &vary[..], &["--weights", "other=2"]].concat(),
        &["--weights other"],
    );
    fail(
        &[&sig[..], &vary[..], &["--rtol", "1e-3"]].concat(),
        &["--rtol", "1e-6"],
    );
    fail(&sig, &["--vary", "at least one"]);
    fail(
        &[&sig[..], &["--vary", "dissipation.gamma=-1:1"]].concat(),
        &["dissipation.gamma", "-1"],
    );
    // Refused with another scene or data file (`time_us` unless `t_us`).
    let refused = |scene: &str, data: &str, time: &str, vary: &str, needles: &[&str]| {
        let mut a = vec![
            "calibrate",
            "--scene",
            scene,
            "--data",
            data,
            "--out",
            d,
            "--signal",
            "gauge_kn=sensor_kn_g3",
        ];
        if time != "t_us" {
            a.extend(["--time-column", time]);
        }
        a.extend(["--vary", vary]);
        check_error(&a, needles);
    };
    // A material given by D: its Young's modulus is refused by name.
    let by_d = scene(
        "cal-by-d.toml",
        &format!("{base}[material]\ndensity_mg_per_mm3 = 3.2\nd_coef_mm2_per_kn = 0.003266\n"),
    );
    refused(
        &by_d,
        &data,
        "time_us",
        "material.youngs_modulus_gpa=100:300",
        &["d_coef_mm2_per_kn", "material.d_coef_mm2_per_kn"],
    );
    // A gauge 10 % hot: its amplitude factor is fitted back, the speed too.
    let hot: String = csv
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if i == 0 {
                return format!("{l}\n");
            }
            let v: Vec<&str> = l.split(',').collect();
            format!("{},{},x\n", v[0], 1.1 * v[1].parse::<f64>().unwrap())
        })
        .collect();
    let hot_data = scene("cal-hot.csv", &hot);
    let json = fit(
        &hot_data,
        &["--time-shift-us", "-5:5", "--signal-scale", "gauge_kn=0.5:2"],
    );
    let k = json["signal_scales"]["gauge_kn"]["value"].as_f64().unwrap();
    let v = json["parameters"]["impulse.velocity_mm_per_us"]["value"]
        .as_f64()
        .unwrap();
    assert!(
        (k - 1.1).abs() < 1e-6 && (v - 0.01).abs() < 1e-8,
        "scale {k}, speed {v}"
    );
    // The data file's own faults.
    let bad_time = scene("cal-bad-time.csv", "time_us,gauge_kn\n0,1\n0,2\n");
    let speed = "impulse.velocity_mm_per_us=0.005:0.02";
    refused(&start, &bad_time, "time_us", speed, &["not increasing"]);
    refused(&start, &data, "t_us", speed, &["no time column `t_us`", "time_us"]);
    // Negative bounds parse in optimize too (one parser).
    let out = hertzchain(&[
        "optimize",
        "--scene",
        &start,
        "--vary",
        "omega=-1:6",
        "--out",
        d,
        "--evaluations",
        "1",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("unexpected argument"), "{stderr}");
}

#[test]
fn an_interrupted_calibration_writes_its_best_so_far() {
    // A fit long enough to interrupt (a 60-grain chain, 300 µs of data):
    // Ctrl-C ends it between simulations with its files written.
    let base = scene(
        "cal-long.toml",
        "[chain]\nkind = \"monodisperse\"\ngrains = 60\n[impulse]\nvelocity_mm_per_us = 0.01\n",
    );
    let mut csv = String::from("t_us,gauge_kn\n");
    for k in 0..300 {
        csv += &format!("{k},{}\n", if (100..140).contains(&k) { 1.0 } else { 0.0 });
    }
    let data = scene("cal-long.csv", &csv);
    let dir = tmp("cal-long-out");
    let _ = std::fs::remove_dir_all(&dir);
    let child = Command::new(env!("CARGO_BIN_EXE_hertzchain"))
        .args([
            "calibrate",
            "--scene",
            &base,
            "--data",
            &data,
            "--signal",
            "gauge_kn=sensor_kn_g30",
            "--vary",
            "impulse.velocity_mm_per_us=0.001:0.05",
            "--time-shift-us",
            "-20:20",
            "--max-evaluations",
            "1000000",
            "--scan",
            "400",
            "--quiet",
            "--out",
            dir.to_str().unwrap(),
        ])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let stderr = interrupt(child);
    assert!(stderr.contains("interrupted"), "{stderr}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("calibration.json")).unwrap()).unwrap();
    assert_eq!(json["interrupted"], true);
    assert_eq!(json["converged"], false);
    assert!(json["parameters"]["impulse.velocity_mm_per_us"]["value"].is_number());
    assert!(dir.join("best.toml").exists() && dir.join("fit.png").exists());
}

/// The pictures of a GIF as shown (each frame's opaque pixels over the
/// picture before), as RGBA buffers, and its size.
fn gif_frames(path: &Path) -> (u16, u16, Vec<Vec<u8>>) {
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut d = options.read_info(std::fs::File::open(path).unwrap()).unwrap();
    let (w, h) = (d.width(), d.height());
    let mut shown = vec![0u8; 4 * w as usize * h as usize];
    let mut frames = Vec::new();
    while let Some(f) = d.read_next_frame().unwrap() {
        assert_eq!(
            (f.width, f.height, f.left, f.top),
            (w, h, 0, 0),
            "every frame covers the picture"
        );
        for (s, p) in shown.chunks_exact_mut(4).zip(f.buffer.chunks_exact(4)) {
            if p[3] != 0 {
                s.copy_from_slice(p);
            }
        }
        assert!(shown.chunks_exact(4).all(|p| p[3] == 255), "no pixel is left unpainted");
        frames.push(shown.clone());
    }
    (w, h, frames)
}

#[test]
fn animate_draws_the_paper_chain_from_its_series_and_refuses_what_it_cannot_draw() {
    let csv = tmp("anim.csv");
    let csv_s = csv.to_str().unwrap();
    let out = hertzchain(&[
        "run",
        "--grains",
        "20",
        "--taper",
        "0.1",
        "--until",
        "t-end",
        "--t-end",
        "60",
        "--series",
        csv_s,
        "--grains-out",
        "all",
        "--sensors",
        "all",
        "--sample-us",
        "0.5",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // The sidecar: the grains as built, touching, centres 2 r apart.
    let side: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(tmp("anim.json")).unwrap()).unwrap();
    assert_eq!(side["format"], "hertzchain-series-1");
    assert_eq!(side["series"], "anim.csv");
    let r: Vec<f64> = serde_json::from_value(side["radius_mm"].clone()).unwrap();
    let x: Vec<f64> = serde_json::from_value(side["rest_centre_mm"].clone()).unwrap();
    assert_eq!(r.len(), 20);
    assert_eq!(r[0], 5.0);
    assert!((r[19] - 5.0 * 0.9f64.powi(19)).abs() < 1e-12);
    assert_eq!(x[0], 5.0);
    for i in 1..20 {
        assert!((x[i] - x[i - 1] - r[i - 1] - r[i]).abs() < 1e-12);
    }
    let length = side["length_mm"].as_f64().unwrap();
    assert!((length - 2.0 * r.iter().sum::<f64>()).abs() < 1e-12);
    assert_eq!(side["scene"]["shape"]["kind"], "tapered", "{}", side["scene"]);
    assert_eq!(side["scene"]["shape"]["grains"], 20);

    let gif = tmp("anim.gif");
    let gif_s = gif.to_str().unwrap();
    let a = hertzchain(&[
        "animate", "--input", csv_s, "--out", gif_s, "--frames", "24", "--size", "480x160", "--quiet",
    ]);
    assert!(a.status.success(), "{}", String::from_utf8_lossy(&a.stderr));
    let (w, h, frames) = gif_frames(&gif);
    assert_eq!((w, h), (480, 160));
    assert_eq!(frames.len(), 24);
    let mut distinct = frames.clone();
    distinct.sort();
    distinct.dedup();
    assert!(distinct.len() >= 20, "{} distinct frames of 24", distinct.len());
    // At t = 0 only the struck grain moves: one grain's colour is the top
    // of the scale (viridis yellow), and by the last frame the pulse has
    // spread over many grains.
    let yellowish = |f: &[u8]| {
        f.chunks_exact(4)
            .filter(|p| p[0] > 200 && p[1] > 200 && p[2] < 80)
            .count()
    };
    assert!(
        yellowish(&frames[0]) > 100,
        "the struck grain is drawn at the top of the colour scale"
    );
    let stderr = String::from_utf8_lossy(&a.stderr);
    assert!(
        stderr.contains("24 frames") && stderr.contains("displacements ×"),
        "{stderr}"
    );

    // Every quantity and a stated magnification draw; so does --scene for
    // a series without its sidecar.
    let a = hertzchain(&[
        "animate",
        "--input",
        csv_s,
        "--out",
        gif_s,
        "--frames",
        "5",
        "--size",
        "480x160",
        "--quiet",
        "--quantity",
        "sensor",
        "--magnify",
        "10",
    ]);
    assert!(a.status.success(), "{}", String::from_utf8_lossy(&a.stderr));
    assert!(String::from_utf8_lossy(&a.stderr).contains("displacements ×10.0"));
    let bare = tmp("anim-bare.csv");
    std::fs::copy(&csv, &bare).unwrap();
    let bare_s = bare.to_str().unwrap();
    check_error(
        &["animate", "--input", bare_s, "--out", gif_s],
        &["anim-bare.json", "--scene FILE.toml"],
    );
    let s = scene("anim.toml", "[chain]\nkind = \"tapered\"\ngrains = 20\ntaper = 0.1\n");
    let a = hertzchain(&[
        "animate", "--input", bare_s, "--scene", &s, "--out", gif_s, "--frames", "5", "--size", "480x160", "--quiet",
    ]);
    assert!(a.status.success(), "{}", String::from_utf8_lossy(&a.stderr));

    // Refusals, before anything is drawn.
    let part = tmp("anim-part.csv");
    let part_s = part.to_str().unwrap();
    let out = hertzchain(&["run", "--grains", "20", "--series", part_s]);
    assert!(out.status.success());
    check_error(
        &["animate", "--input", part_s, "--out", gif_s],
        &["2 of the chain's 20 grains", "missing: 2, 3", "--grains-out all"],
    );
    let out = hertzchain(&["run", "--grains", "20", "--series", part_s, "--grains-out", "all"]);
    assert!(out.status.success());
    check_error(
        &["animate", "--input", part_s, "--out", gif_s, "--quantity", "sensor"],
        &["sensor columns", "--grains-out all --sensors all"],
    );
    check_error(
        &["animate", "--input", csv_s, "--out", "x.png"],
        &["--out x.png", "FILE.gif", "FILE.mp4"],
    );
    check_error(
        &[
            "animate",
            "--input",
            csv_s,
            "--out",
            gif_s,
            "--frames",
            "5000",
            "--size",
            "3840x2160",
        ],
        &["--frames 5000", "fewer frames or a smaller size"],
    );
    check_error(
        &["animate", "--input", csv_s, "--out", gif_s, "--size", "10x10"],
        &["width 320–3840"],
    );
    check_error(
        &["animate", "--input", csv_s, "--out", gif_s, "--fps", "60"],
        &["--fps 60", "1–50"],
    );
    check_error(
        &["animate", "--input", csv_s, "--out", gif_s, "--magnify", "-1"],
        &["--magnify -1"],
    );
    check_error(&["run", "--series", "x.json"], &["FILE.csv"]);
    // An MP4 needs ffmpeg; without it on PATH the refusal says so.
    let mp4 = tmp("anim.mp4");
    let out = Command::new(env!("CARGO_BIN_EXE_hertzchain"))
        .args(["animate", "--input", csv_s, "--out", mp4.to_str().unwrap()])
        .env("PATH", "")
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("needs ffmpeg on PATH"));
    assert!(!mp4.exists(), "no partial file is left");

    // Ctrl-C stops a long animation with status 130 and leaves no file.
    let long = tmp("anim-long.gif");
    let child = Command::new(env!("CARGO_BIN_EXE_hertzchain"))
        .args(["animate", "--input", csv_s, "--out", long.to_str().unwrap(), "--quiet"])
        .args(["--frames", "121", "--size", "3840x1000"])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    wait_for(&long);
    std::thread::sleep(std::time::Duration::from_millis(200));
    let stderr = interrupt(child);
    assert!(stderr.contains("interrupted after"), "{stderr}");
    assert!(!long.exists(), "the partial animation is removed");
}

#[test]
fn a_series_sidecar_places_grains_across_their_gaps() {
    let csv = tmp("gaps-series.csv");
    let s = scene(
        "gaps-series.toml",
        "[chain]\nkind = \"explicit\"\nradii_mm = [5.0, 4.0, 3.0]\ngaps_mm = [0.1, 0.2, 0.0, 0.3]\n[run]\nt_end_us = 5.0\n",
    );
    let out = hertzchain(&[
        "run",
        "--scene",
        &s,
        "--series",
        csv.to_str().unwrap(),
        "--grains-out",
        "all",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let side: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(tmp("gaps-series.json")).unwrap()).unwrap();
    let x: Vec<f64> = serde_json::from_value(side["rest_centre_mm"].clone()).unwrap();
    let want = [5.1, 14.3, 21.3];
    for (a, b) in x.iter().zip(want) {
        assert!((a - b).abs() < 1e-12, "{x:?}");
    }
    assert!((side["length_mm"].as_f64().unwrap() - 24.6).abs() < 1e-12);
    assert_eq!(side["left"]["kind"], "wall", "{}", side["left"]);
}

#[test]
fn a_reader_that_closes_the_pipe_ends_the_output_without_a_panic() {
    // (`hertzchain hardsphere … | head -1`: the pipe closed before the
    // output is written.)
    let mut child = Command::new(env!("CARGO_BIN_EXE_hertzchain"))
        .args(["run", "--grains", "10", "--taper", "0.1", "--format", "json"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("run hertzchain");
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(out.status.code(), Some(141), "{stderr}");
}
