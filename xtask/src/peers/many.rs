//! The many-chains rows of `cargo xtask peers`: a disorder ensemble and a
//! design search, as a user runs them (the whole `hertzchain` process), by
//! today's build and by a previous commit built beside it (`git archive`
//! into `target/peers/base-<rev>`, its own target folder), and the
//! ensemble's first realisations by the numba peer (explicit masses and
//! stiffnesses from the library, so it runs the same chains).
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use hertzchain_contact::Model;
use hertzchain_study::scene::Scene;

use super::median;

/// The throughput issue's ensemble: N = 100 SiC grains of 5 mm between
/// walls, 5 % uniform radius disorder, first peaks.
const ENSEMBLE: &str = "[chain]\nkind = \"monodisperse\"\ngrains = 100\nradius_mm = 5.0\n\
                        [disorder]\nradius_rel = 0.05\ndistribution = \"uniform\"\nseed = 1\nensemble = 1000\n";
/// The realisations the numba peer runs (the first of the ensemble's).
const PEER_REALISATIONS: usize = 100;
/// The design search (data/design/sic.toml's problem) and its budget.
const DESIGN: [&str; 14] = [
    "optimize",
    "--scene",
    "data/design/sic.toml",
    "--vary",
    "radii",
    "--radius-mm",
    "0.5:6",
    "--mass-mg",
    "6171.6",
    "--objective",
    "f_n_max",
    "--evaluations",
    "400",
    "--quiet",
];

/// A previous commit's release binary.
pub(super) struct Base {
    pub(super) rev: String,
    bin: PathBuf,
}

/// Builds commit `rev`'s `hertzchain` beside this tree (kept between runs).
pub(super) fn build_base(root: &Path, work: &Path, rev: &str) -> Result<Base> {
    let o = Command::new("git")
        .current_dir(root)
        .args(["rev-parse", "--short=7", &format!("{rev}^{{commit}}")])
        .output()?;
    if !o.status.success() {
        bail!(
            "--base {rev}: not a commit of this repository ({})",
            String::from_utf8_lossy(&o.stderr).trim()
        );
    }
    let short = String::from_utf8(o.stdout)?.trim().to_string();
    let dir = work.join(format!("base-{short}"));
    let src = dir.join("src");
    if !src.join("Cargo.toml").exists() {
        std::fs::create_dir_all(&src)?;
        let mut git = Command::new("git")
            .current_dir(root)
            .args(["archive", &short])
            .stdout(Stdio::piped())
            .spawn()?;
        let tar = Command::new("tar")
            .arg("-x")
            .arg("-C")
            .arg(&src)
            .stdin(git.stdout.take().context("git archive's output")?)
            .status()?;
        if !git.wait()?.success() || !tar.success() {
            let _ = std::fs::remove_dir_all(&src);
            bail!("git archive {short} | tar -x failed");
        }
    }
    eprintln!("peers: building {short}'s hertzchain in {}", dir.display());
    let status = Command::new(env!("CARGO"))
        .current_dir(&src)
        .env("CARGO_TARGET_DIR", dir.join("target"))
        .args(["build", "-q", "--release", "-p", "hertzchain-cli"])
        .status()?;
    if !status.success() {
        bail!("building {short}'s hertzchain failed");
    }
    Ok(Base {
        rev: short,
        bin: dir.join("target/release/hertzchain"),
    })
}

/// One ensemble's per-realisation (T_N, F_N), NaN where a ratio is missing.
type Ratios = Vec<(f64, f64)>;

fn read_ensemble(json: &[u8]) -> Result<Ratios> {
    let v: serde_json::Value = serde_json::from_slice(json)?;
    let rows = v["realisations"]
        .as_array()
        .context("no realisations in the ensemble's JSON")?;
    Ok(rows
        .iter()
        .map(|r| {
            let g = |k: &str| r[k].as_f64().unwrap_or(f64::NAN);
            (g("t_n"), g("f_n"))
        })
        .collect())
}

/// The largest and median relative errors of T_N and F_N of `got` (the
/// first `got.len()` realisations) against `reference`; NaN if any is
/// missing.
fn rel_errors(got: &Ratios, reference: &Ratios) -> [f64; 4] {
    let mut t = Vec::new();
    let mut f = Vec::new();
    for ((tg, fg), (tr, fr)) in got.iter().zip(reference) {
        t.push(((tg - tr) / tr).abs());
        f.push(((fg - fr) / fr).abs());
    }
    let max = |v: &[f64]| {
        v.iter()
            .fold(0.0f64, |m, &x| if x.is_nan() { f64::NAN } else { m.max(x) })
    };
    let (mt, mf) = (max(&t), max(&f));
    [mt, median(&mut t), mf, median(&mut f)]
}

/// Runs `bin` with `args` (and `threads` rayon threads), returning its
/// stdout and the process's wall time.
fn timed(bin: &Path, args: &[&str], threads: Option<usize>, dir: &Path) -> Result<(Vec<u8>, f64)> {
    let mut c = Command::new(bin);
    c.current_dir(dir).args(args);
    if let Some(t) = threads {
        c.env("RAYON_NUM_THREADS", t.to_string());
    }
    let t0 = Instant::now();
    let o = c.output()?;
    let wall = t0.elapsed().as_secs_f64();
    if !o.status.success() {
        bail!(
            "{} {}: {}",
            bin.display(),
            args.join(" "),
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let mut out = o.stdout;
    out.extend_from_slice(&o.stderr);
    Ok((out, wall))
}

/// The first realisations of `scene` as the peer's explicit chains (masses
/// and contact prefactors from the library's own model), one JSON object a
/// line.
fn peer_chains(scene: &Scene, count: usize) -> Result<String> {
    let d = scene.chain.disorder.context("the ensemble's scene has no disorder")?;
    let mut lines = String::new();
    for i in 0..count as u64 {
        let mut spec = scene.chain.clone();
        spec.disorder = Some(hertzchain_core::Disorder {
            seed: d.seed.wrapping_add(i),
            ..d
        });
        let model = Model::new(spec.build()?)?;
        let row = serde_json::json!({
            "m": model.chain().mass_mg(),
            "k": model.table().k(),
            "omega": spec.omega,
        });
        writeln!(lines, "{row}")?;
    }
    Ok(lines)
}

/// The ensemble's and the design search's tables.
pub(super) fn many(root: &Path, work: &Path, bin: &Path, python: &Path, base: &Base, repeat: usize) -> Result<String> {
    let dir = work.join("many");
    std::fs::create_dir_all(&dir)?;
    let scene_path = dir.join("ensemble.toml");
    std::fs::write(&scene_path, ENSEMBLE)?;
    let scene = Scene::parse(ENSEMBLE)?;
    let size = scene.ensemble.context("the ensemble's size")? as usize;
    let chains = dir.join("chains.jsonl");
    std::fs::write(&chains, peer_chains(&scene, PEER_REALISATIONS)?)?;
    let scene_arg = scene_path.to_str().context("a UTF-8 path")?;
    let run = |extra: &[&str]| -> Vec<String> {
        let mut a: Vec<String> = ["run", "--scene", scene_arg, "--format", "json"]
            .map(String::from)
            .to_vec();
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    eprintln!("peers: the ensemble's reference (rtol 1e-12)");
    let reference = {
        let args = run(&["--rtol", "1e-12", "--atol", "1e-12"]);
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = Command::new(bin).args(&args).output()?;
        if !o.status.success() {
            bail!("the ensemble's reference: {}", String::from_utf8_lossy(&o.stderr));
        }
        read_ensemble(&o.stdout)?
    };
    struct Contender {
        name: String,
        bin: PathBuf,
        args: Vec<String>,
        threads: Option<usize>,
    }
    let today = |name: &str, extra: &[&str], threads: Option<usize>| Contender {
        name: name.into(),
        bin: bin.to_path_buf(),
        args: run(extra),
        threads,
    };
    let contenders = [
        Contender {
            name: format!("hertzchain {} (RK45, rtol 1e-9: its default), 2 threads", base.rev),
            bin: base.bin.clone(),
            args: run(&[]),
            threads: None,
        },
        today(
            "hertzchain today (the default: Richardson-extrapolated Verlet, SIMD lanes at 2 and 4 × the default step), \
             2 threads",
            &[],
            None,
        ),
        today("hertzchain today (the default), 1 thread", &[], Some(1)),
        today(
            "hertzchain today --integrator rk45 (rtol 1e-9, the ensembles' default before), 2 threads",
            &["--integrator", "rk45"],
            None,
        ),
        today(
            "hertzchain today --integrator verlet (SIMD lanes, default step), 2 threads",
            &["--integrator", "verlet"],
            None,
        ),
        today(
            "hertzchain today --integrator verlet --dt 4e-3 (SIMD lanes, matched to RK45's error), 2 threads",
            &["--integrator", "verlet", "--dt", "4e-3"],
            None,
        ),
    ];
    let mut times = vec![Vec::new(); contenders.len()];
    let mut errors = vec![[f64::NAN; 4]; contenders.len()];
    let (mut peer_times, mut peer_errors) = (Vec::new(), [f64::NAN; 4]);
    let peer_script = root.join("bench/peers/vv_numba.py");
    for rep in 0..repeat {
        eprintln!("peers: the ensemble, repetition {}", rep + 1);
        let o = Command::new(python)
            .arg(&peer_script)
            .arg("--chains-file")
            .arg(&chains)
            .output()?;
        if !o.status.success() {
            bail!("the numba peer failed: {}", String::from_utf8_lossy(&o.stderr));
        }
        let mut got = vec![(f64::NAN, f64::NAN); PEER_REALISATIONS];
        for l in String::from_utf8(o.stdout)?.lines() {
            let v: serde_json::Value = serde_json::from_str(l)?;
            let i = v["index"].as_u64().context("the peer's row index")? as usize;
            let g = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
            if i < got.len() {
                got[i] = (g("t_n"), g("f_n"));
            }
        }
        peer_errors = rel_errors(&got, &reference);
        peer_times.push(super::peer_wall_s(&o.stderr)?);
        // (Each repetition starts at another contender: a run just after
        // another long one was measured up to 10 % slower on this machine,
        // the same binary either way.)
        for c in (0..contenders.len()).map(|i| (i + rep) % contenders.len()) {
            let k = &contenders[c];
            let args: Vec<&str> = k.args.iter().map(String::as_str).collect();
            let (out, wall) = timed(&k.bin, &args, k.threads, root)?;
            times[c].push(wall);
            if rep == 0 {
                errors[c] = rel_errors(&read_ensemble(&out)?, &reference);
            }
        }
    }
    let walls: Vec<f64> = times.iter_mut().map(|t| median(t)).collect();
    let base_per = walls[0] / size as f64;
    let peer_wall = median(&mut peer_times);
    let peer_per = peer_wall / PEER_REALISATIONS as f64;
    let mut md = String::new();
    writeln!(
        md,
        "## Many chains: a disorder ensemble\n\n\
         The scene ({size} realisations of N = 100 SiC grains of 5 mm between walls, 5 % uniform radius \
         disorder, first peaks), run as `hertzchain run --scene ensemble.toml --format json` (the whole \
         process), by today's build and by commit {rev} built beside it, each repetition starting at another contender; the numba peer runs the first \
         {PEER_REALISATIONS} realisations (their masses and contact prefactors written out by the library, so \
         the same chains) at dt = 1e-3 µs on one thread, timed by its own clock. Errors are relative, per \
         realisation, against today's `--rtol 1e-12 --atol 1e-12` on the same ensemble. The speed-up is \
         per realisation over {rev}'s default and over the peer.\n\n\
         ```toml\n{ENSEMBLE}```\n\n\
         | code | realisations | wall (median) | per realisation | T_N err max / median | F_N err max / median | speed-up over {rev} | over the peer |\n\
         |---|---|---|---|---|---|---|---|",
        rev = base.rev
    )?;
    let row = |md: &mut String, name: &str, n: usize, wall: f64, e: [f64; 4]| -> Result<()> {
        let per = wall / n as f64;
        writeln!(
            md,
            "| {name} | {n} | {wall:.3} s | {:.2} ms | {:.1e} / {:.1e} | {:.1e} / {:.1e} | {:.2}× | {:.1}× |",
            per * 1e3,
            e[0],
            e[1],
            e[2],
            e[3],
            base_per / per,
            peer_per / per
        )?;
        Ok(())
    };
    row(
        &mut md,
        "numba velocity Verlet, dt = 1e-3 µs, 1 thread (`bench/peers/vv_numba.py --chains-file`)",
        PEER_REALISATIONS,
        peer_wall,
        peer_errors,
    )?;
    for (c, k) in contenders.iter().enumerate() {
        row(&mut md, &k.name, size, walls[c], errors[c])?;
    }
    writeln!(md)?;
    md.push_str(&design(root, bin, base, repeat)?);
    Ok(md)
}

/// The design search's table: the same search (optimizer, seed, budget) by
/// both builds, its best objective and evaluations done.
fn design(root: &Path, bin: &Path, base: &Base, repeat: usize) -> Result<String> {
    let dir = root.join("target/peers/many");
    let contenders = [
        (format!("hertzchain {}", base.rev), base.bin.as_path()),
        ("hertzchain today".into(), bin),
    ];
    let mut times = vec![Vec::new(); 2];
    let mut best = vec![String::new(); 2];
    for rep in 0..repeat {
        eprintln!("peers: the design search, repetition {}", rep + 1);
        // (Alternating which build goes first, as for the ensemble.)
        for c in [rep % 2, (rep + 1) % 2] {
            let b = contenders[c].1;
            let out = dir.join(format!("design{c}"));
            let mut args: Vec<&str> = DESIGN.to_vec();
            let out_s = out.to_str().context("a UTF-8 path")?;
            args.extend(["--out", out_s, "--force"]);
            let (text, wall) = timed(b, &args, None, root)?;
            times[c].push(wall);
            let text = String::from_utf8_lossy(&text);
            let line = text
                .lines()
                .find(|l| l.starts_with("best "))
                .with_context(|| format!("no summary line from the design search: {text}"))?;
            // "best f_n_max = V (E evaluations, …": the value and the count.
            let summary = summary(line).with_context(|| format!("an unexpected summary line: {line}"))?;
            if rep == 0 {
                best[c] = summary;
            } else if best[c] != summary {
                bail!("the design search is not deterministic: {} then {summary}", best[c]);
            }
        }
    }
    let walls: Vec<f64> = times.iter_mut().map(|t| median(t)).collect();
    let mut md = String::new();
    writeln!(
        md,
        "## Many chains: a design search\n\n\
         `hertzchain {}` (the particle swarm, its default seed, N = 20, 300 µs a run, RK45 default), the \
         whole process, by both builds.\n\n\
         | code | result (its summary line) | wall (median) | speed-up over {} |\n|---|---|---|---|",
        DESIGN.join(" "),
        base.rev
    )?;
    for (c, (name, _)) in contenders.iter().enumerate() {
        writeln!(
            md,
            "| {name}, 2 threads | {} | {:.3} s | {:.2}× |",
            best[c].replace('|', "\\|"),
            walls[c],
            walls[0] / walls[c]
        )?;
    }
    let same = best[0] == best[1];
    writeln!(
        md,
        "\nThe best objective and the evaluations done are {} in both builds.\n",
        if same { "the same" } else { "**not** the same" }
    )?;
    Ok(md)
}

/// "best OBJ = V (E evaluations, …" → "OBJ = V, E evaluations".
fn summary(line: &str) -> Option<String> {
    let rest = line.strip_prefix("best ")?;
    let (value, rest) = rest.split_once(" (")?;
    let evaluations = rest.split_once(" evaluations")?.0;
    Some(format!("{value}, {evaluations} evaluations"))
}
