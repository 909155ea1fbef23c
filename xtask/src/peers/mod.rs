//! `cargo xtask peers [--repeat R]`: hertzchain against a hand-written
//! numba velocity Verlet (`bench/peers/vv_numba.py`) on the same chains in
//! one run, at equal work (both stop at the first peaks) and with each one's
//! error against RK45 at rtol 1e-12. Writes `data/bench/peers.md`.
//!
//! Two chain sets: the 54 elastic chains N = 3…20, q = 0, 0.05, 0.1, and
//! the paper's grid (2178 chains, N = 3…20, q and ω = 0…0.1 by 0.01).
//! Contenders run alternately, R times each (medians reported): the peer
//! (its own timer around the set, after a warm-up that compiles the kernel:
//! no interpreter start, no JIT), and `hertzchain sweep` as a user runs it
//! (the whole process, start and files included) on both cores and on one.
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::{Context, Result, bail};

mod many;

struct Set {
    name: &'static str,
    /// Settings chosen to meet the peer's error on this set (the table
    /// shows whether they do, measured in the same run).
    matched: [(&'static str, &'static [&'static str]); 2],
    grains: &'static str,
    taper: &'static str,
    omega: &'static str,
    /// The same chains in the peer's syntax.
    peer: [&'static str; 3],
    /// Timings of each code per repetition, back to back, of which the
    /// repetition takes the median: a set of a few milliseconds is timed
    /// several times, so that one sample of a noisy moment does not decide
    /// it, the peer's and hertzchain's within the same second.
    inner: usize,
}

const SETS: [Set; 2] = [
    Set {
        name: "54 elastic chains (N = 3…20, q = 0, 0.05, 0.1, ω = 0)",
        matched: [
            ("hertzchain sweep --rtol 3e-9, 2 threads", &["--rtol", "3e-9"]),
            (
                "hertzchain sweep --dt 1e-3 (Verlet lanes at the peer's step), 2 threads",
                &["--dt", "1e-3"],
            ),
        ],
        grains: "3..=20",
        taper: "0,0.05,0.1",
        omega: "0",
        peer: ["3..20", "0,0.05,0.1", "0"],
        inner: 5,
    },
    Set {
        name: "the paper's grid (2178 chains, N = 3…20, q, ω = 0…0.1 by 0.01)",
        matched: [
            ("hertzchain sweep --rtol 1e-7, 2 threads", &["--rtol", "1e-7"]),
            (
                "hertzchain sweep --dt 0.01 (Verlet lanes), 2 threads",
                &["--dt", "0.01"],
            ),
        ],
        grains: "3..=20",
        taper: "0:0.1:0.01",
        omega: "0:0.1:0.01",
        peer: [
            "3..20",
            "0,0.01,0.02,0.03,0.04,0.05,0.06,0.07,0.08,0.09,0.1",
            "0,0.01,0.02,0.03,0.04,0.05,0.06,0.07,0.08,0.09,0.1",
        ],
        inner: 1,
    },
];

/// (N, q, ω) → (T_N, F_N), q and ω rounded to the grid.
type Results = std::collections::BTreeMap<(i64, i64, i64), (f64, f64)>;

fn key(n: f64, q: f64, w: f64) -> (i64, i64, i64) {
    (n as i64, (q * 1e4).round() as i64, (w * 1e4).round() as i64)
}

fn read_results(dir: &Path) -> Result<Results> {
    let text = std::fs::read_to_string(dir.join("results.csv"))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().context("empty results.csv")?.split(',').collect();
    if header[..5] != ["grains", "taper", "omega", "t_n", "f_n"] {
        bail!("unexpected results.csv header {header:?}");
    }
    let mut out = Results::new();
    for l in lines {
        let v: Vec<f64> = l.split(',').take(5).map(|x| x.parse().unwrap_or(f64::NAN)).collect();
        out.insert(key(v[0], v[1], v[2]), (v[3], v[4]));
    }
    Ok(out)
}

fn max_errors(got: &Results, reference: &Results) -> Result<(f64, f64)> {
    let (mut et, mut ef) = (0.0f64, 0.0f64);
    for (k, (t, f)) in reference {
        let (tg, fg) = got.get(k).with_context(|| format!("point {k:?} missing"))?;
        // A missing value (NaN) makes the error NaN: reported, not hidden.
        et = et.max((tg - t).abs());
        ef = ef.max((fg - f).abs());
        if tg.is_nan() || fg.is_nan() {
            return Ok((f64::NAN, f64::NAN));
        }
    }
    Ok((et, ef))
}

/// The wall time of the peer's first timed pass, s, from the JSON line
/// it prints last on stderr.
/// The median of the peer's timings of its set (`--repeat`), s.
fn peer_wall_s(stderr: &[u8]) -> Result<f64> {
    let stderr = String::from_utf8_lossy(stderr);
    let last = stderr
        .lines()
        .rev()
        .find(|l| l.starts_with('{'))
        .context("the peer printed no timing")?;
    let timing: serde_json::Value = serde_json::from_str(last)?;
    let mut walls: Vec<f64> = (timing["wall_s"].as_array().context("peer wall_s")?.iter())
        .map(|w| w.as_f64().context("peer wall_s"))
        .collect::<Result<_>>()?;
    if walls.is_empty() {
        bail!("the peer printed no timing");
    }
    Ok(median(&mut walls))
}

/// The sweep's own wall time, s: `wall_s` of the metadata.json in `out`.
fn own_wall_s(out: &Path) -> Result<f64> {
    let text = std::fs::read_to_string(out.join("metadata.json"))?;
    let v: serde_json::Value = serde_json::from_str(&text)?;
    v["wall_s"].as_f64().context("metadata.json has no wall_s")
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

pub fn peers(root: &Path, repeat: usize, base: &str) -> Result<()> {
    let python = crate::python::venv_python(root)?;
    crate::python::pip_install(&python, &["numba", "numpy"])?;
    let bin = crate::reproduce::Bin::release(root, root.join("target/peers"))?.path;
    let work = root.join("target/peers");
    let base = many::build_base(root, &work, base)?;
    let peer_script = root.join("bench/peers/vv_numba.py");
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let kernel = hertzchain_integrate::LaneKernel::detect().name();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut md = String::new();
    let inner = SETS[0].inner;
    writeln!(
        md,
        "# hertzchain against a hand-written numba Verlet\n\n\
         `cargo xtask peers` (this file is its output): {cpu}, {cores} cores, lane kernel {kernel}; \
         {repeat} alternating repetitions, medians (on the 54 chains each repetition times each code \
         {inner} times back to back and takes the median). The peer is `bench/peers/vv_numba.py` \
         (velocity Verlet at dt = 1e-3 µs, one thread, the paper's per-step loss branch, stopped at \
         the first peaks: equal work), timed by its own clock around the set after a warm-up \
         (no interpreter start, no compilation); hertzchain is timed as a user runs it, the whole \
         `hertzchain sweep` process (start, checkpoint, results.csv included). Errors are the largest \
         |ΔT_N| and |ΔF_N| over the set against `hertzchain sweep --rtol 1e-12`.\n"
    )?;
    let defaults: [(&str, Vec<&str>); 4] = [
        ("hertzchain sweep (RK45, rtol 1e-9: the default), 2 threads", vec![]),
        ("hertzchain sweep (RK45 default), 1 thread", vec!["--threads", "1"]),
        (
            "hertzchain sweep --integrator verlet (SIMD lanes, default step), 2 threads",
            vec!["--integrator", "verlet"],
        ),
        (
            "hertzchain sweep --integrator verlet, 1 thread",
            vec!["--integrator", "verlet", "--threads", "1"],
        ),
    ];
    let mut grid_walls = None;
    for (si, set) in SETS.iter().enumerate() {
        eprintln!("peers: {}", set.name);
        let mut contenders = defaults.to_vec();
        contenders.extend(set.matched.iter().map(|(name, args)| (*name, args.to_vec())));
        // (The process's wall, and the sweep's own: metadata.json's wall_s.)
        let sweep = |out: &PathBuf, extra: &[&str]| -> Result<(f64, f64)> {
            let t0 = Instant::now();
            let o = Command::new(&bin)
                .args([
                    "sweep", "--grains", set.grains, "--taper", set.taper, "--omega", set.omega,
                ])
                .args(extra)
                .arg("--out")
                .arg(out)
                .args(["--force", "--quiet"])
                .output()?;
            let wall = t0.elapsed().as_secs_f64();
            if !o.status.success() {
                bail!("hertzchain sweep {extra:?}: {}", String::from_utf8_lossy(&o.stderr));
            }
            Ok((wall, own_wall_s(out)?))
        };
        let ref_dir = work.join("reference");
        sweep(&ref_dir, &["--rtol", "1e-12"])?;
        let reference = read_results(&ref_dir)?;
        let peer_dir = work.join("peer");
        std::fs::create_dir_all(&peer_dir)?;
        let mut peer_times = Vec::new();
        let mut peer_results = Results::new();
        let mut times: Vec<Vec<f64>> = vec![Vec::new(); contenders.len()];
        let mut own: Vec<Vec<f64>> = vec![Vec::new(); contenders.len()];
        let mut errors = vec![(0.0, 0.0); contenders.len()];
        for rep in 0..repeat {
            let o = Command::new(&python)
                .arg(&peer_script)
                .args(["--chains", set.peer[0], "--taper", set.peer[1], "--omega", set.peer[2]])
                .args(["--repeat", &set.inner.to_string()])
                .output()?;
            if !o.status.success() {
                bail!("the numba peer failed: {}", String::from_utf8_lossy(&o.stderr));
            }
            for l in String::from_utf8(o.stdout)?.lines() {
                let v: serde_json::Value = serde_json::from_str(l)?;
                let g = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
                peer_results.insert(key(g("grains"), g("taper"), g("omega")), (g("t_n"), g("f_n")));
            }
            peer_times.push(peer_wall_s(&o.stderr)?);
            for (c, (_, extra)) in contenders.iter().enumerate() {
                let out = work.join(format!("c{c}"));
                let (mut walls, mut owns) = (Vec::new(), Vec::new());
                for _ in 0..set.inner {
                    let (wall, own_s) = sweep(&out, extra)?;
                    walls.push(wall);
                    owns.push(own_s);
                }
                times[c].push(median(&mut walls));
                own[c].push(median(&mut owns));
                if rep == 0 {
                    errors[c] = max_errors(&read_results(&out)?, &reference)?;
                }
            }
        }
        let (pe_t, pe_f) = max_errors(&peer_results, &reference)?;
        let peer = median(&mut peer_times);
        writeln!(md, "## {}\n", set.name)?;
        writeln!(
            md,
            "| code | wall (median) | own clock (median) | max abs error T_N | max abs error F_N | speed-up over the peer | by the own clocks |\n|---|---|---|---|---|---|---|"
        )?;
        writeln!(
            md,
            "| numba velocity Verlet, dt = 1e-3 µs, 1 thread (`bench/peers/vv_numba.py`) | – | {:.4} s | {pe_t:.1e} | {pe_f:.1e} | 1 | 1 |",
            peer
        )?;
        let walls: Vec<f64> = times.iter_mut().map(|t| median(t)).collect();
        let owns: Vec<f64> = own.iter_mut().map(|t| median(t)).collect();
        if si == 1 {
            // (Contender 0 is RK45's default, 2 the Verlet lanes' on 2 threads.)
            grid_walls = Some((walls.clone(), owns.clone(), work.join("c2")));
        }
        for (c, (name, _)) in contenders.iter().enumerate() {
            let t = walls[c];
            writeln!(
                md,
                "| {name} | {t:.4} s | {:.4} s | {:.1e} | {:.1e} | {:.1}× | {:.1}× |",
                owns[c],
                errors[c].0,
                errors[c].1,
                peer / t,
                peer / owns[c]
            )?;
        }
        writeln!(md)?;
    }
    writeln!(
        md,
        "A speed-up at a larger error than the peer's is not a like-for-like figure: read the two \
         error columns with it. The first four hertzchain rows are its defaults; the last two of each \
         set use settings chosen to meet the peer's error on that set (equal or better error, read \
         off the same run). Both codes stop at the first peaks (the equal-work rule); the 1-thread \
         rows are the per-core figure. The speed-up over the peer divides the peer's own clock by \
         hertzchain's whole process; the last column divides it by hertzchain's own clock (the sweep \
         call's `wall_s` in metadata.json: the checkpoint, its fsync and results.csv included; the \
         process's start, argument parsing and exit, as the peer's interpreter start, left out), the \
         like-for-like of the two."
    )?;
    // The machine's floor for the paper's grid: the kernel alone (ns per
    // lane-contact update, criterion) times the contact updates the grid
    // needs at Verlet's default step, over the cores.
    if let Some((walls, owns, verlet_dir)) = grid_walls {
        let (floor_s, lines) = floor(root, kernel, cores, &verlet_dir)?;
        writeln!(md, "\n## The paper's grid against the machine's floor\n")?;
        writeln!(md, "{lines}")?;
        writeln!(
            md,
            "| hertzchain sweep on the grid (2 threads) | wall | × the floor | own clock | × the floor |\n\
             |---|---|---|---|---|\n\
             | Verlet lanes, default step | {:.4} s | {:.2} | {:.4} s | {:.2} |\n\
             | RK45, default | {:.4} s | {:.2} | {:.4} s | {:.2} |\n",
            walls[2],
            walls[2] / floor_s,
            owns[2],
            owns[2] / floor_s,
            walls[0],
            walls[0] / floor_s,
            owns[0],
            owns[0] / floor_s
        )?;
        writeln!(
            md,
            "The floor counts only the contact updates of each chain's own N + 1 contacts at \
             the kernel's benchmark speed: no probes, no refills, no ghost grains of a shorter chain \
             in a batch, no process start or files. RK45 takes another path (far fewer, costlier \
             steps) and is shown against the same floor for scale."
        )?;
    }
    writeln!(md)?;
    md.push_str(&many::many(root, &work, &bin, &python, &base, repeat)?);
    let path = root.join("data/bench/peers.md");
    std::fs::write(&path, &md)?;
    print!("{md}");
    eprintln!("wrote {}", path.display());
    Ok(())
}

/// The paper grid's floor, s, and the lines that say how it was measured:
/// criterion's median of the lane kernel (`lanes/<kernel>_omega0/20` for
/// elastic chains, `…_omega0.05/20` for lossy ones) per contact update,
/// times Σ steps × (N + 1) of the Verlet sweep in `verlet_dir`, over `cores`.
fn floor(root: &Path, kernel: &str, cores: usize, verlet_dir: &Path) -> Result<(f64, String)> {
    let ids = [format!("{kernel}_omega0"), format!("{kernel}_omega0.05")];
    let filter = format!("^lanes/({}|{})/20$", ids[0], ids[1]);
    eprintln!("peers: the kernel benchmark ({filter})");
    let status = Command::new(env!("CARGO"))
        .current_dir(root)
        .args([
            "bench",
            "-p",
            "hertzchain-integrate",
            "--bench",
            "verlet",
            "--",
            "--noplot",
            &filter,
        ])
        .status()?;
    if !status.success() {
        bail!("cargo bench failed");
    }
    let ns_per_update = |id: &str| -> Result<f64> {
        let dir = root.join("target/criterion/lanes").join(id).join("20/new");
        let est: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("estimates.json"))?)?;
        let bench: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("benchmark.json"))?)?;
        let ns = est["median"]["point_estimate"].as_f64().context("criterion median")?;
        let elements = bench["throughput"]["Elements"]
            .as_f64()
            .context("criterion throughput")?;
        Ok(ns / elements)
    };
    let (ns_elastic, ns_lossy) = (ns_per_update(&ids[0])?, ns_per_update(&ids[1])?);
    // (N, q, ω) → steps; the key's ω is in hundredths.
    let steps = crate::reproduce::read_column(&verlet_dir.join("results.csv"), "steps")?;
    let (mut elastic, mut lossy) = (0.0, 0.0);
    for (&(n, _, w), &k) in &steps {
        let updates = k * (f64::from(n) + 1.0);
        if w > 0 {
            lossy += updates;
        } else {
            elastic += updates;
        }
    }
    let floor_s = (elastic * ns_elastic + lossy * ns_lossy) * 1e-9 / cores as f64;
    let lines = format!(
        "Kernel alone (`cargo bench -p hertzchain-integrate --bench verlet -- lanes/`, criterion median, \
         this CPU's widest exact kernel `{kernel}`): {ns_elastic:.3} ns per lane-contact update elastic, \
         {ns_lossy:.3} ns lossy. The grid at Verlet's default step needs {elastic:.3e} elastic and \
         {lossy:.3e} lossy contact updates (Σ steps × (N + 1) from the sweep's results.csv), so the \
         floor on {cores} cores is **{:.4} s**.\n",
        floor_s
    );
    Ok((floor_s, lines))
}
