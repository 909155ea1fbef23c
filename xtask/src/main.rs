//! Project tasks: `cargo xtask <task>`.
//!
//! - `reproduce [--quick] [--check]`: every claim of `data/studies/doney-sen-2005/claims.toml`
//!   and Figs. 1–10 under `data/studies/doney-sen-2005/`, with `REPORT.md`;
//!   `--study NAME|all`: the field's studies (`studies/`), each into
//!   `data/studies/NAME/` (`--quick`: `target/studies-quick/NAME/`).
//! - `accuracy [--check]`: measures the default step's error on T_N and F_N
//!   for a fixed set of scenes against a Richardson-extrapolated reference
//!   and writes `data/bench/accuracy.md` and `.csv`; with `--check`, fails
//!   if any error exceeds 1e-6 relative.
//! - `hardsphere`: Hertz T_N (ω = 0) against the hard-sphere Eq. (12) over
//!   N = 3…20, q = 0…0.1, with one scale factor fitted by least squares in
//!   log T_N; writes `data/studies/doney-sen-2005/hardsphere_vs_hertz.{md,csv}`.
//! - `bench [--quick]`: the work–precision benchmark of the integrators
//!   (`hertzchain bench`), written to `data/bench/work_precision.{csv,md,png}`.
//! - `stress`: the long stress runs (1e8 Verlet steps of energy drift, a
//!   strong taper with both integrators, N = 10 000 to 1 ms), written to
//!   `data/bench/stress.md`.
//! - `slurm`: brings up a one-node Slurm cluster, runs a 4-shard sweep as a
//!   job array (`xtask/slurm/sweep.sbatch`), merges it, checks it equals the
//!   single-process sweep, takes the cluster down (`xtask/slurm/selftest.sh`).
//! - `speed`: time to T_N and F_N, the paper's protocol against the defaults
//!   (`data/bench/speed.md`).
//! - `diff [--cases N] [--seed S]`: the differential test harness (random
//!   scenes through RK45 at two tolerances and Verlet; see `diff.rs`).
//! - `fuzz [--cases N] [--seed S]`: structured fuzzing of scene files
//!   through parsing, validation and a capped run (see `fuzz.rs`).
//! - `gallery`: one figure per feature beyond the paper (precompression,
//!   dashpots, gravity, a sweep over the preload) into `data/gallery/`.
//! - `calibration`: the worked example of `hertzchain calibrate` (a
//!   synthetic gauge trace fitted back; `data/calibrate/`, docs/calibrate.md).
//! - `design`: the worked design study of `hertzchain optimize` (N = 20,
//!   the paper's impact and mass, minimise F_N; SiC, then SiC or steel per
//!   grain) into `data/design/`.
//! - `test`: the test suite — `cargo nextest run --workspace` (installing
//!   cargo-nextest first when it is missing), the documentation's
//!   examples (`cargo test --doc`) and the Python package's tests
//!   (`pytest`, below); arguments after `test` go to nextest.
//! - `pytest`: the Python package alone — a virtual environment in
//!   `target/python-venv` with numpy, pandas, pytest and maturin, `pip
//!   install ./crates/python`, the release CLI it is compared with, then
//!   `pytest tests/python`.
//! - `peers [--repeat R] [--base REV]`: hertzchain against a hand-written
//!   numba velocity Verlet (`bench/peers/vv_numba.py`) on the same chains
//!   at equal work, and a disorder ensemble and a design search against
//!   commit REV built beside (default 2ef0598), in one run
//!   (`data/bench/peers.md`; not run by CI).
//! - `ci`: runs `.ci/run`.
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

mod calibration;
mod claims;
mod design;
mod diff;
mod fuzz;
mod gallery;
mod harness;
mod peers;
mod python;
mod reproduce;
mod speed;
mod studies;

use anyhow::{Context, Result, bail};
use hertzchain_core::ChainSpec;
use hertzchain_study::{RunConfig, RunOutcome, run};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("workspace root")
        .to_path_buf()
}

/// Project tasks for hertzchain (`cargo xtask <task>`; the module docs
/// list what each writes).
#[derive(clap::Parser)]
#[command(name = "cargo xtask", bin_name = "cargo xtask")]
struct Cli {
    #[command(subcommand)]
    task: Task,
}

#[derive(clap::Subcommand)]
enum Task {
    /// Every claim of data/studies/doney-sen-2005/claims.toml and Figs. 1–10, with REPORT.md.
    Reproduce {
        /// Coarse grids (the same code paths), into target/reproduced-quick.
        #[arg(long)]
        quick: bool,
        /// Fail on a claim that disagrees without an explanation.
        #[arg(long)]
        check: bool,
        /// One of the field's studies under data/studies/ by name, or `all`
        /// (Doney–Sen included) [default: the Doney–Sen paper only].
        #[arg(long, value_name = "NAME")]
        study: Option<String>,
    },
    /// The differential harness: random scenes through RK45 and Verlet.
    Diff {
        /// Scenes drawn.
        #[arg(long, default_value_t = 1000)]
        cases: u64,
        /// The draw's seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Fail on a default off within its own error estimate too.
        #[arg(long)]
        strict: bool,
        /// Show one case in full (its scene and the runs) instead.
        #[arg(long, value_name = "INDEX")]
        case: Option<u64>,
    },
    /// Structured fuzzing of scene files.
    Fuzz {
        /// Inputs drawn.
        #[arg(long, default_value_t = 20_000)]
        cases: u64,
        /// The draw's seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Print one input instead.
        #[arg(long, value_name = "INDEX")]
        show: Option<u64>,
    },
    /// The default step's error on T_N and F_N (data/bench/accuracy.md).
    Accuracy {
        /// Fail if an error exceeds 1e-6 relative.
        #[arg(long)]
        check: bool,
    },
    /// The work–precision benchmark (data/bench/work_precision.*).
    Bench {
        /// Fewer settings.
        #[arg(long)]
        quick: bool,
    },
    /// The long stress runs (data/bench/stress.md).
    Stress,
    /// Time to T_N and F_N, the paper's protocol against the defaults.
    Speed,
    /// A one-node Slurm cluster runs a sharded sweep and checks it.
    Slurm,
    /// Hertz T_N against the hard-sphere Eq. (12).
    Hardsphere,
    /// One figure per feature beyond the paper (data/gallery/).
    Gallery,
    /// The worked design study (data/design/).
    Design,
    /// The worked calibration example (data/calibrate/, docs/calibrate.md).
    Calibration,
    /// Every test: nextest (installed when missing), doc tests, pytest.
    Test {
        /// Arguments for nextest.
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        nextest: Vec<String>,
    },
    /// The Python package's tests alone: its wheel (`cargo xtask wheel`)
    /// installed into a fresh virtual environment without cargo or rustc
    /// on PATH, tested against the CLI.
    Pytest,
    /// The Python package as an abi3 wheel in dist/ (maturin, installed
    /// into target/python-venv when missing): installs without Rust.
    Wheel,
    /// hertzchain against a hand-written numba Verlet (data/bench/peers.md).
    Peers {
        /// Timed repetitions (the median is kept).
        #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u64).range(1..))]
        repeat: u64,
        /// The previous commit the ensemble and design-search rows compare
        /// against (built beside, from `git archive`).
        #[arg(long, default_value = "2ef0598")]
        base: String,
    },
    /// Runs .ci/run.
    Ci,
}

fn main() -> Result<()> {
    let cli = <Cli as clap::Parser>::parse();
    match cli.task {
        Task::Accuracy { check } => accuracy(check),
        Task::Hardsphere => hardsphere_vs_hertz(),
        Task::Stress => stress(),
        Task::Speed => speed::speed(&root()),
        Task::Diff {
            cases,
            seed,
            strict,
            case,
        } => diff::diff(&root(), cases, seed, strict, case),
        Task::Fuzz { cases, seed, show } => fuzz::fuzz(cases, seed, show),
        Task::Gallery => gallery::gallery(&root()),
        Task::Design => design::design(&root()),
        Task::Calibration => calibration::calibration(&root()),
        Task::Reproduce { quick, check, study } => match study {
            None => reproduce::reproduce(&root(), quick, check),
            Some(name) => studies::reproduce(&root(), &name, quick, check),
        },
        Task::Slurm => {
            let status = Command::new("bash")
                .arg(root().join("xtask/slurm/selftest.sh"))
                .status()?;
            if !status.success() {
                bail!("the Slurm selftest failed");
            }
            Ok(())
        }
        Task::Bench { quick } => {
            // The work–precision benchmark needs optimised code: run the
            // release binary.
            let mut cmd = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
            cmd.current_dir(root()).args([
                "run",
                "--release",
                "-q",
                "-p",
                "hertzchain-cli",
                "--",
                "bench",
                "--out",
                "data/bench",
            ]);
            if quick {
                cmd.arg("--quick");
            }
            if !cmd.status()?.success() {
                bail!("hertzchain bench failed");
            }
            Ok(())
        }
        Task::Test { nextest } => test(&nextest),
        Task::Pytest => python::pytest(),
        Task::Wheel => python::wheel(&root()).map(|w| eprintln!("wrote {}", w.display())),
        Task::Peers { repeat, base } => peers::peers(&root(), repeat as usize, &base),
        Task::Ci => {
            let status = Command::new("bash").arg(root().join(".ci/run")).status()?;
            if !status.success() {
                bail!(".ci/run failed");
            }
            Ok(())
        }
    }
}

/// The test suite on a machine with only the Rust toolchain: installs
/// cargo-nextest when it is missing, runs every test of the workspace
/// through it, then the documentation's examples (which nextest does not
/// run).
fn test(extra: &[String]) -> Result<()> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let have = Command::new(&cargo)
        .args(["nextest", "--version"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !have {
        eprintln!("cargo-nextest is missing: installing it (cargo install cargo-nextest --locked)");
        if !Command::new(&cargo)
            .args(["install", "cargo-nextest", "--locked"])
            .status()?
            .success()
        {
            bail!("cargo install cargo-nextest failed; `cargo test --workspace` runs the same tests without it");
        }
    }
    // (The Python extension is built by maturin and tested by pytest.)
    let mut args = vec![
        "nextest".to_string(),
        "run".into(),
        "--workspace".into(),
        "--exclude".into(),
        "hertzchain-python".into(),
    ];
    args.extend(extra.iter().cloned());
    if !Command::new(&cargo).current_dir(root()).args(&args).status()?.success() {
        bail!("tests failed");
    }
    if !Command::new(&cargo)
        .current_dir(root())
        .args([
            "test",
            "--doc",
            "--workspace",
            "--exclude",
            "hertzchain-python",
            "--quiet",
        ])
        .status()?
        .success()
    {
        bail!("documentation examples failed");
    }
    python::pytest()
}

/// The Python package's tests in a virtual environment of their own
/// (`target/python-venv`): installs the test requirements and the package
/// from `crates/python` (maturin builds it, release), builds the CLI the
/// tests compare with (the test profile's), runs `pytest tests/python`.
fn ratios(spec: &ChainSpec, dt: Option<f64>) -> Result<RunOutcome> {
    let out = run(
        spec,
        &RunConfig {
            method: hertzchain_integrate::Method::Verlet { dt_us: dt },
            ..RunConfig::default()
        },
    )?;
    if out.t_n.value.is_none() || out.f_n.value.is_none() {
        bail!("no first peaks for {spec:?}");
    }
    Ok(out)
}

/// The accuracy target of the default step.
const TARGET: f64 = 1e-6;

fn accuracy(check: bool) -> Result<()> {
    let scenes: Vec<(&str, ChainSpec)> = vec![
        ("N=20 q=0 ω=0", ChainSpec::doney_sen_tapered(20, 0.0, 0.0)),
        ("N=20 q=0.1 ω=0", ChainSpec::doney_sen_tapered(20, 0.1, 0.0)),
        ("N=20 q=0.1 ω=0.05", ChainSpec::doney_sen_tapered(20, 0.1, 0.05)),
        ("N=20 q=0.1 ω=0.04", ChainSpec::doney_sen_tapered(20, 0.1, 0.04)),
        ("N=40 q=0.05 ω=0.02", ChainSpec::doney_sen_tapered(40, 0.05, 0.02)),
        ("N=3 q=0.1 ω=0", ChainSpec::doney_sen_tapered(3, 0.1, 0.0)),
        ("N=10 q=0.05 ω=0.1", ChainSpec::doney_sen_tapered(10, 0.05, 0.1)),
        ("N=20 q=0 ω=0.05", ChainSpec::doney_sen_tapered(20, 0.0, 0.05)),
        ("inverse N=20 q=0.1 ω=0", ChainSpec::doney_sen_inverse(20, 0.1, 0.0)),
        ("inverse N=20 q=0.1 ω=0.1", ChainSpec::doney_sen_inverse(20, 0.1, 0.1)),
    ];
    let mut md = String::from(
        "# Accuracy of the default Verlet step\n\n\
         Generated by `cargo xtask accuracy`. Reference: Richardson extrapolation \
         (second order) of runs at dt/16 and dt/32; `ref spread` is how far the dt/32 run \
         lies from it, an upper bound on the reference's own error.\n\n\
         | scene | default dt (µs) | steps | T_N | rel. error T_N | F_N | rel. error F_N | ref spread |\n\
         |---|---|---|---|---|---|---|---|\n",
    );
    let mut csv = String::from("scene,dt_us,steps,t_n,t_n_rel_err,f_n,f_n_rel_err,ref_spread\n");
    let mut worst: f64 = 0.0;
    for (name, spec) in &scenes {
        let d = ratios(spec, None)?;
        let a = ratios(spec, Some(d.dt_us / 16.0))?;
        let b = ratios(spec, Some(d.dt_us / 32.0))?;
        let rich = |x: f64, y: f64| y + (y - x) / 3.0;
        let t_ref = rich(a.t_n.value.unwrap(), b.t_n.value.unwrap());
        let f_ref = rich(a.f_n.value.unwrap(), b.f_n.value.unwrap());
        let et = (d.t_n.value.unwrap() / t_ref - 1.0).abs();
        let ef = (d.f_n.value.unwrap() / f_ref - 1.0).abs();
        let spread = (b.t_n.value.unwrap() / t_ref - 1.0)
            .abs()
            .max((b.f_n.value.unwrap() / f_ref - 1.0).abs());
        worst = worst.max(et).max(ef);
        writeln!(
            md,
            "| {name} | {:.4e} | {} | {:.9} | {et:.1e} | {:.9} | {ef:.1e} | {spread:.0e} |",
            d.dt_us,
            d.steps,
            d.t_n.value.unwrap(),
            d.f_n.value.unwrap()
        )?;
        writeln!(
            csv,
            "{name},{},{},{},{et},{},{ef},{spread}",
            d.dt_us,
            d.steps,
            d.t_n.value.unwrap(),
            d.f_n.value.unwrap()
        )?;
        eprintln!("{name}: T_N err {et:.1e}, F_N err {ef:.1e}");
    }
    writeln!(md, "\nLargest relative error: {worst:.1e} (target {TARGET:.0e}).")?;
    let dir = root().join("data/bench");
    std::fs::create_dir_all(&dir)?;
    std::fs::write(dir.join("accuracy.md"), md).context("write accuracy.md")?;
    std::fs::write(dir.join("accuracy.csv"), csv).context("write accuracy.csv")?;
    println!("largest relative error {worst:.1e}; wrote data/bench/accuracy.md");
    if check && worst > TARGET {
        bail!("the default step misses the {TARGET:.0e} target: {worst:.1e}");
    }
    Ok(())
}

fn hardsphere_vs_hertz() -> Result<()> {
    let ns: Vec<usize> = (3..=20).collect();
    let qs: Vec<f64> = (0..=10).map(|k| k as f64 * 0.01).collect();
    let mut rows = Vec::new();
    for &n in &ns {
        for &q in &qs {
            let hertz = ratios(&ChainSpec::doney_sen_tapered(n, q, 0.0), None)?
                .t_n
                .value
                .unwrap();
            let hard = hertzchain_hardsphere::eq12(n, q)?;
            rows.push((n, q, hertz, hard));
        }
    }
    // One factor c minimising Σ (ln T_hertz − ln(c T_hard))²: ln c = mean of ln ratios.
    let ln_c = rows.iter().map(|r| (r.2 / r.3).ln()).sum::<f64>() / rows.len() as f64;
    let c = ln_c.exp();
    let mut csv = String::from("grains,taper,t_n_hertz,t_n_hard_sphere,scaled_hard_sphere,rel_diff\n");
    let mut worst = (0.0f64, 0usize, 0.0f64);
    let mut rms = 0.0;
    for &(n, q, h, s) in &rows {
        let d = h / (c * s) - 1.0;
        rms += d * d;
        if d.abs() > worst.0.abs() {
            worst = (d, n, q);
        }
        writeln!(csv, "{n},{q},{h},{s},{},{d}", c * s)?;
    }
    let rms = (rms / rows.len() as f64).sqrt();
    let mut md = format!(
        "# Hertz dynamics against the scaled hard-sphere estimate\n\n\
         Generated by `cargo xtask hardsphere`: T_N of the Hertz chain (ω = 0, default step) and \
         c × Eq. (12) over N = 3…20, q = 0…0.1, with c fitted by least squares in ln T_N.\n\n\
         Fitted c = {c:.4}; relative difference T_Hertz/(c T_hard) − 1: RMS {rms:.3}, largest \
         {:.3} at N = {}, q = {}.\n\n| N \\ q |",
        worst.0, worst.1, worst.2
    );
    for q in &qs {
        write!(md, " {q:.2} |")?;
    }
    md.push_str("\n|---|");
    md.push_str(&"---|".repeat(qs.len()));
    md.push('\n');
    for &n in &ns {
        write!(md, "| {n} |")?;
        for &q in &qs {
            let r = rows.iter().find(|r| r.0 == n && r.1 == q).unwrap();
            write!(md, " {:+.2} |", r.2 / (c * r.3) - 1.0)?;
        }
        md.push('\n');
    }
    let dir = root().join("data/studies/doney-sen-2005");
    std::fs::create_dir_all(&dir)?;
    std::fs::write(dir.join("hardsphere_vs_hertz.md"), md)?;
    std::fs::write(dir.join("hardsphere_vs_hertz.csv"), csv)?;
    println!(
        "c = {c:.4}, RMS relative difference {rms:.3}, largest {:.3} at N = {}, q = {}",
        worst.0, worst.1, worst.2
    );
    Ok(())
}

fn stress() -> Result<()> {
    use hertzchain_integrate::{Method, Rk45Settings};
    use hertzchain_study::Until;
    use std::time::Instant;
    let mut md = String::from(
        "# Stress runs\n\nGenerated by `cargo xtask stress` (dev profile, opt-level 3).\n\n\
         | run | integrator | steps | wall (s) | result |\n|---|---|---|---|---|\n",
    );
    let mut row =
        |name: &str, spec: &ChainSpec, method: Method, until: Until, t_end: f64, energy: bool| -> Result<()> {
            let t0 = Instant::now();
            let r = run(
                spec,
                &RunConfig {
                    method,
                    until,
                    t_end_us: t_end,
                    energy,
                    ratios: until != Until::TEnd || !energy,
                    ..RunConfig::default()
                },
            );
            let wall = t0.elapsed().as_secs_f64();
            let (steps, result) = match r {
                Ok(o) => {
                    let mut s = String::new();
                    if let (Some(t), Some(f)) = (o.t_n.value, o.f_n.value) {
                        write!(s, "T_N = {t:.9e}, F_N = {f:.9e}")?;
                    }
                    if let Some(e) = o.energy {
                        write!(
                            s,
                            "{}max abs(E − E0)/E0 = {:.2e}",
                            if s.is_empty() { "" } else { "; " },
                            e.energy_max_deviation_j / e.energy_initial_j
                        )?;
                    }
                    (o.steps.to_string(), s)
                }
                Err(e) => ("—".into(), format!("refused: {e}")),
            };
            eprintln!("{name}: {result} ({wall:.1} s)");
            writeln!(md, "| {name} | {} | {steps} | {wall:.2} | {result} |", method.name())?;
            Ok(())
        };
    let paper = ChainSpec::doney_sen_tapered(20, 0.1, 0.0);
    row(
        "energy drift, N=20 q=0.1 ω=0, dt = 1e-5 µs to 1 ms (1e8 steps)",
        &paper,
        Method::Verlet { dt_us: Some(1e-5) },
        Until::TEnd,
        1000.0,
        true,
    )?;
    row(
        "energy drift, same chain, default dt to 1 ms",
        &paper,
        Method::Verlet { dt_us: None },
        Until::TEnd,
        1000.0,
        true,
    )?;
    let taper = ChainSpec::doney_sen_tapered(20, 0.3, 0.0);
    row(
        "strong taper N=20 q=0.3 ω=0 (mass ratio 1.5e-9)",
        &taper,
        Method::Verlet { dt_us: None },
        Until::Auto,
        1000.0,
        false,
    )?;
    row(
        "strong taper N=20 q=0.3 ω=0 (mass ratio 1.5e-9)",
        &taper,
        Method::Rk45(Rk45Settings::with_rtol(1e-10)),
        Until::Auto,
        1000.0,
        false,
    )?;
    let long = ChainSpec::doney_sen_monodisperse(10_000, 0.0);
    row(
        "N = 10 000 monodisperse, ω = 0, to 1 ms",
        &long,
        Method::Verlet { dt_us: None },
        Until::TEnd,
        1000.0,
        true,
    )?;
    let dir = root().join("data/bench");
    std::fs::create_dir_all(&dir)?;
    std::fs::write(dir.join("stress.md"), md)?;
    println!("wrote data/bench/stress.md");
    Ok(())
}

#[cfg(test)]
mod cli_tests {
    use super::{Cli, Task};
    use clap::{CommandFactory, Parser};

    fn parse(args: &[&str]) -> Result<Task, clap::Error> {
        Cli::try_parse_from(std::iter::once("xtask").chain(args.iter().copied())).map(|c| c.task)
    }

    #[test]
    fn every_flag_ci_and_the_docs_use_parses_and_unknown_ones_are_refused() {
        Cli::command().debug_assert();
        for args in [
            &["reproduce", "--quick", "--check"][..],
            &["reproduce", "--quick", "--study", "all", "--check"],
            &["reproduce", "--study", "nesterenko-solitary-wave"],
            &["diff", "--cases", "1500", "--seed", "1"],
            &["diff", "--strict", "--case", "7"],
            &["fuzz", "--cases", "20000", "--seed", "1"],
            &["fuzz", "--show", "3"],
            &["accuracy", "--check"],
            &["bench", "--quick"],
            &["peers", "--repeat", "3"],
            &["peers", "--base", "HEAD~1"],
            &["test", "--no-fail-fast", "pins"],
            &["stress"],
            &["ci"],
        ] {
            assert!(parse(args).is_ok(), "{args:?}: {}", parse(args).err().unwrap());
        }
        assert!(matches!(
            parse(&["diff", "--cases", "5"]),
            Ok(Task::Diff {
                cases: 5,
                seed: 1,
                strict: false,
                case: None
            })
        ));
        for args in [
            &["reproduce", "--study"][..],
            &["diff", "--cases", "many"],
            &["peers", "--repeat", "0"],
            &["frob"],
        ] {
            assert!(parse(args).is_err(), "{args:?} was accepted");
        }
    }
}
