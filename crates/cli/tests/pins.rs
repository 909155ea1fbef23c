//! Pins of the solvers' behaviour: what each integrator does on a set of
//! reference scenes, held exactly so that a restructuring which claims to
//! change nothing is shown to change nothing.
//!
//! For every scene below and each of RK45 at its default tolerance, RK45 at
//! rtol 1e-12 and velocity Verlet at its default step, the snapshot
//! `tests/pins/pins.txt` holds
//!
//! - the run as `hertzchain_study::run` reports it (the scene's own `[run]`
//!   settings with the integrator replaced): steps, rejected steps, events,
//!   slide entries, the stop, and the bits of T_N, F_N and their times;
//! - the integrator alone under an observer that reads every state it is
//!   shown (`Reads::All`): every RK45 count (accepted, rejected, right-hand
//!   sides, each kind of event, settled and retried branches) or Verlet's
//!   held-mode entries, the number of states shown and a digest of their
//!   bits (time, displacements, velocities, accelerations, forces, modes,
//!   the drive's power);
//!
//! and, through the real binary, the digests of `results.csv` of the
//! paper's two phase-diagram grids (`hertzchain sweep --grains 3..=20
//! --taper 0:0.1:0.01 --omega 0:0.1:0.01`, RK45 and `--integrator
//! verlet`) and golden copies of `run --format json` (`tests/pins/json/`).
//!
//! A change that moves a pin fails here with the lines that moved. If the
//! change is meant (a fix that changes numbers), re-bless with
//! `UPDATE_PINS=1 cargo test -p hertzchain-cli --test pins` and say in the
//! commit message which pins moved and why.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use hertzchain_contact::Model;
use hertzchain_integrate::{Flow, Method, Observer, Reads, Rk45Settings, StepView, run_method};
use hertzchain_study::scene::Scene;

/// The reference scenes: (name, scene file, end time of the integrator-alone
/// run in µs).
const SCENES: &[(&str, &str, f64)] = &[
    (
        "elastic",
        "[chain]\nkind = \"tapered\"\ngrains = 20\ntaper = 0.1\n",
        60.0,
    ),
    (
        "lossy",
        "omega = 0.05\n[chain]\nkind = \"tapered\"\ngrains = 20\ntaper = 0.1\n",
        60.0,
    ),
    (
        "sliding",
        "omega = 0.1\n[chain]\nkind = \"tapered\"\ngrains = 15\ntaper = 0.2\n",
        60.0,
    ),
    (
        "inverse",
        "omega = 0.05\n[chain]\nkind = \"inverse\"\ngrains = 20\ntaper = 0.1\n",
        80.0,
    ),
    (
        "force-driven",
        "[chain]\nkind = \"tapered\"\ngrains = 20\ntaper = 0.1\n\
         [[force]]\ngrain = 1\nkind = \"half-sine\"\namplitude_kn = 2.0\nduration_us = 10.0\n\
         [run]\nuntil = \"t-end\"\nt_end_us = 80.0\n",
        80.0,
    ),
    (
        "wall-driven",
        "omega = 0.02\n[chain]\nkind = \"monodisperse\"\ngrains = 12\n\
         [left.motion]\nkind = \"ramp\"\namplitude_mm = 0.002\nduration_us = 20.0\n\
         [run]\nuntil = \"t-end\"\nt_end_us = 60.0\n",
        60.0,
    ),
    (
        "loaded",
        "omega = 0.05\n[chain]\nkind = \"tapered\"\ngrains = 15\ntaper = 0.05\n[load]\nforce_kn = 0.05\n\
         [impulse]\nvelocity_mm_per_us = 0.01\n",
        60.0,
    ),
    (
        "dashpot",
        "omega = 0.05\n[chain]\nkind = \"tapered\"\ngrains = 15\ntaper = 0.05\n\
         [dissipation]\nmodel = \"kuwabara-kono\"\ngamma = 2.0\n\
         [run]\nuntil = \"t-end\"\nt_end_us = 60.0\n",
        60.0,
    ),
    (
        "viscous-gravity",
        "[chain]\nkind = \"monodisperse\"\ngrains = 10\n[left]\nkind = \"free\"\n\
         [body_force]\nacceleration_mm_per_us2 = 1e-4\n[dissipation]\nmodel = \"viscous\"\ngamma = 0.2\n\
         [impulse]\nvelocity_mm_per_us = 0.001\n[run]\nuntil = \"t-end\"\nt_end_us = 80.0\n",
        80.0,
    ),
    (
        "gaps",
        "omega = 0.03\n[chain]\nkind = \"explicit\"\nradii_mm = [5.0, 4.0, 4.5, 3.0, 3.5, 2.0]\n\
         gaps_mm = [0.0, 0.001, 0.0, 0.002, 0.0, 0.0, 0.0]\n",
        60.0,
    ),
    (
        "exponent-free-end",
        "omega = 0.03\n[chain]\nkind = \"monodisperse\"\ngrains = 25\n[contact]\nexponent = 2.5\n\
         [right]\nkind = \"free\"\n[run]\nuntil = \"t-end\"\nt_end_us = 60.0\n",
        60.0,
    ),
    (
        "long",
        "omega = 0.02\n[chain]\nkind = \"monodisperse\"\ngrains = 1000\n\
         [run]\nuntil = \"t-end\"\nt_end_us = 100.0\n",
        100.0,
    ),
];

/// The integrators each scene is pinned under.
fn methods() -> [(&'static str, Method); 3] {
    [
        ("rk45", Method::Rk45(Rk45Settings::default())),
        ("rk45-tight", Method::Rk45(Rk45Settings::with_rtol(1e-12))),
        ("verlet", Method::Verlet { dt_us: None }),
    ]
}

/// 64-bit FNV-1a: a digest of bytes (detects change; not cryptographic).
#[derive(Clone, Copy)]
struct Fnv(u64);

impl Fnv {
    fn new() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
    fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 ^= u64::from(x);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    fn f(&mut self, x: f64) {
        self.bytes(&x.to_bits().to_le_bytes());
    }
}

/// Digests every state it is shown, reading all of it.
struct Digest {
    hash: Fnv,
    states: u64,
}

impl Observer for Digest {
    fn observe(&mut self, s: &StepView<'_>) -> Flow {
        let h = &mut self.hash;
        h.f(s.t_us);
        h.bytes(&s.step.to_le_bytes());
        h.bytes(&[u8::from(s.substep), u8::from(s.sample)]);
        let n = s.grains();
        for i in 0..n {
            h.f(s.displacement_mm(i));
            h.f(s.velocity_mm_per_us(i));
            h.f(s.acceleration(i));
        }
        for c in 0..=n {
            h.f(s.contact_force_kn(c));
            h.bytes(&[s.contact_mode(c).code()]);
        }
        h.f(s.wall_displacement_mm(false));
        h.f(s.wall_displacement_mm(true));
        h.f(s.drive_power);
        self.states += 1;
        Flow::Continue
    }
    fn substep_reads(&self) -> Reads {
        Reads::All
    }
}

fn bits(x: Option<f64>) -> String {
    x.map_or("none".into(), |x| format!("{:016x}", x.to_bits()))
}

/// The pinned lines of one scene under one method.
fn pin_scene(out: &mut String, name: &str, text: &str, t_end_us: f64, label: &str, method: Method) {
    let scene = Scene::parse(text).unwrap_or_else(|e| panic!("scene {name}: {e}"));
    // The run as the study layer makes it.
    let mut cfg = scene.run.to_config(None, false).unwrap();
    cfg.method = method;
    let r = hertzchain_study::run(&scene.chain, &cfg).unwrap_or_else(|e| panic!("{name} {label}: {e}"));
    let opt = |x: Option<u64>| x.map_or("none".into(), |x| x.to_string());
    writeln!(
        out,
        "{name} {label} run: steps={} rejected={} events={} slides={} stop={:?} stopped={} t_n={} f_n={} \
         t_out_time={} f_in_time={} f_out_time={} t_n_flag={:?} f_n_flag={:?}",
        r.steps,
        opt(r.rejected_steps),
        opt(r.events),
        opt(r.slide_events),
        r.stop_reason,
        bits(Some(r.stopped_at_us)),
        bits(r.t_n.value),
        bits(r.f_n.value),
        bits(r.t_n.time_us),
        bits(r.f_in_time_us),
        bits(r.f_n.time_us),
        r.t_n.flag,
        r.f_n.flag,
    )
    .unwrap();
    // The integrator alone, every state read.
    let model = Model::new(scene.chain.build().unwrap()).unwrap();
    let mut d = Digest {
        hash: Fnv::new(),
        states: 0,
    };
    let ms = run_method(&model, method, t_end_us, &mut d).unwrap_or_else(|e| panic!("{name} {label}: {e}"));
    write!(
        out,
        "{name} {label} all: steps={} stopped={} dt={} states={} digest={:016x}",
        ms.run.steps,
        bits(Some(ms.run.stopped_at_us)),
        bits(Some(ms.run.dt_us)),
        d.states,
        d.hash.0
    )
    .unwrap();
    if let Some(c) = ms.rk45 {
        write!(
            out,
            " accepted={} rejected={} rhs={} open_close={} unload={} reload={} slide={} slide_exit={} settled={} \
             retried={}",
            c.accepted,
            c.rejected,
            c.rhs_evaluations,
            c.open_close_events,
            c.unload_events,
            c.reload_events,
            c.slide_events,
            c.slide_exit_events,
            c.settled,
            c.retried
        )
        .unwrap();
    }
    if let Some(h) = ms.held {
        write!(out, " held={h} held_unsolved={}", ms.held_unsolved).unwrap();
    }
    out.push('\n');
}

fn pins_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/pins")
}

fn blessing() -> bool {
    std::env::var_os("UPDATE_PINS").is_some_and(|v| v != "0")
}

/// Compares `actual` with the snapshot at `path`, or writes it there when
/// blessing; a mismatch lists the lines that differ.
fn check_snapshot(path: &Path, actual: &str) {
    if blessing() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, actual).unwrap();
        return;
    }
    let expected =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e} (bless with UPDATE_PINS=1)", path.display()));
    if expected == actual {
        return;
    }
    let (e, a): (Vec<&str>, Vec<&str>) = (expected.lines().collect(), actual.lines().collect());
    let mut report = String::new();
    for i in 0..e.len().max(a.len()) {
        let (x, y) = (
            e.get(i).copied().unwrap_or("<none>"),
            a.get(i).copied().unwrap_or("<none>"),
        );
        if x != y {
            writeln!(report, "- {x}\n+ {y}").unwrap();
        }
    }
    panic!(
        "{} moved ({} lines differ):\n{report}\nIf the change is meant, re-bless with UPDATE_PINS=1 and say why in \
         the commit.",
        path.display(),
        report.lines().count() / 2
    );
}

#[test]
fn solver_pins_hold() {
    let mut out = String::new();
    for &(name, text, t_end) in SCENES {
        for (label, method) in methods() {
            pin_scene(&mut out, name, text, t_end, label, method);
        }
    }
    check_snapshot(&pins_dir().join("pins.txt"), &out);
}

fn hertzchain(args: &[&str]) -> std::process::Output {
    let out = Command::new(env!("CARGO_BIN_EXE_hertzchain"))
        .args(args)
        .output()
        .expect("run hertzchain");
    assert!(
        out.status.success(),
        "hertzchain {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hertzchain-pins-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn paper_grids_keep_their_bytes() {
    let dir = scratch("grids");
    let mut out = String::new();
    for (label, extra) in [("rk45", &[][..]), ("verlet", &["--integrator", "verlet"][..])] {
        let grid = dir.join(label);
        let grid_s = grid.to_string_lossy().into_owned();
        let mut args = vec![
            "sweep",
            "--grains",
            "3..=20",
            "--taper",
            "0:0.1:0.01",
            "--omega",
            "0:0.1:0.01",
            "--out",
            &grid_s,
            "--quiet",
        ];
        args.extend_from_slice(extra);
        hertzchain(&args);
        let csv = std::fs::read(grid.join("results.csv")).unwrap();
        let mut h = Fnv::new();
        h.bytes(&csv);
        let rows = csv.iter().filter(|&&b| b == b'\n').count();
        writeln!(
            out,
            "paper grid {label}: rows={rows} bytes={} digest={:016x}",
            csv.len(),
            h.0
        )
        .unwrap();
    }
    let _ = std::fs::remove_dir_all(&dir);
    check_snapshot(&pins_dir().join("grids.txt"), &out);
}

#[test]
fn run_json_matches_its_golden() {
    let dir = scratch("json");
    let cases: [(&str, Vec<String>); 6] = [
        (
            "fig3",
            ["run", "--grains", "20", "--taper", "0.1", "--omega", "0.05"]
                .map(String::from)
                .to_vec(),
        ),
        (
            "fig3-verlet",
            [
                "run",
                "--grains",
                "20",
                "--taper",
                "0.1",
                "--omega",
                "0.05",
                "--integrator",
                "verlet",
            ]
            .map(String::from)
            .to_vec(),
        ),
        (
            "inverse-estimate-error",
            [
                "run",
                "--inverse",
                "--grains",
                "10",
                "--taper",
                "0.05",
                "--omega",
                "0.02",
                "--estimate-error",
            ]
            .map(String::from)
            .to_vec(),
        ),
        (
            "loaded-energy-maxima",
            scene_args(&dir, "loaded", &["--energy", "--maxima"]),
        ),
        ("dashpot-energy", scene_args(&dir, "dashpot", &["--energy"])),
        (
            "force-driven-energy",
            scene_args(&dir, "force-driven", &["--energy", "--maxima"]),
        ),
    ];
    for (name, mut args) in cases {
        args.extend(["--format", "json"].map(String::from));
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let out = hertzchain(&refs);
        let text = String::from_utf8(out.stdout).unwrap();
        check_snapshot(&pins_dir().join("json").join(format!("{name}.json")), &text);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `run --scene FILE` for the pinned scene `name`, with `extra` flags.
fn scene_args(dir: &Path, name: &str, extra: &[&str]) -> Vec<String> {
    let text = SCENES.iter().find(|s| s.0 == name).unwrap().1;
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    let mut args = vec!["run".to_string(), "--scene".into(), path.to_string_lossy().into_owned()];
    args.extend(extra.iter().map(|s| s.to_string()));
    args
}

#[test]
fn checkpoints_written_before_the_one_method_type_resume() {
    // Sweeps checkpointed by the release before `Method` became the one
    // integrator type (format version 4, fixtures written by it) resume
    // without recomputing and write the same results.csv.
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/checkpoint-v4");
    for (name, extra) in [
        ("rk45", &[][..]),
        ("verlet", &["--integrator", "verlet", "--dt", "0.001"][..]),
    ] {
        let dir = scratch(&format!("v4-{name}"));
        for f in ["checkpoint.bin", "results.csv"] {
            std::fs::copy(fixtures.join(name).join(f), dir.join(f)).unwrap();
        }
        let dir_s = dir.to_string_lossy().into_owned();
        let mut args = vec![
            "sweep", "--grains", "3,4", "--taper", "0.05", "--omega", "0.02", "--out", &dir_s, "--resume",
        ];
        args.extend_from_slice(extra);
        let out = hertzchain(&args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains("0 points computed, 2 reused"), "{name}: {stderr}");
        assert_eq!(
            std::fs::read(dir.join("results.csv")).unwrap(),
            std::fs::read(fixtures.join(name).join("results.csv")).unwrap(),
            "{name}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
