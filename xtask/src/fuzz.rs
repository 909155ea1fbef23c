//! `cargo xtask fuzz --cases N --seed S`: structured fuzzing of the scene
//! path, in process, on stable Rust.
//!
//! Each case takes one of a few valid scene files and mutates it: one to
//! three values replaced by extremes (0, −0, 1e300, 5e-324, 2⁶³ − 1, NaN,
//! ±inf, negative numbers, wrong types, long arrays), keys dropped or
//! added, sections removed, or the text's bytes damaged. The result goes
//! through the scene parser, validation and a run capped at a few hundred
//! steps. A case passes when nothing panics (caught with `catch_unwind`),
//! every number of an outcome is finite, and every refusal carries a
//! message. Panics are printed with the input that caused them; the run
//! exits non-zero if there are any.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicU64, Ordering};

use anyhow::{Result, bail};
use hertzchain_integrate::{Method, Rk45Settings};
use hertzchain_study::scene::Scene;
use hertzchain_study::{RunConfig, RunOutcome, Until, run};
use rayon::prelude::*;
use toml::Value;

use crate::harness::Rng;

/// Valid scenes the mutations start from.
const BASES: [&str; 6] = [
    "omega = 0.05\n[chain]\nkind = \"tapered\"\ngrains = 20\ntaper = 0.1\n",
    r#"omega = 0.02
[chain]
kind = "explicit"
radii_mm = [5.0, 4.0, 3.0, 2.5]
materials = ["sic", "steel", "sic", "steel"]
gaps_mm = [0.0, 0.001, 0.0, 0.0]
[materials.steel]
density_mg_per_mm3 = 7.8
youngs_modulus_gpa = 200.0
poisson_ratio = 0.3
[left]
kind = "wall"
material = "steel"
[right]
kind = "free"
[impulse]
velocities_mm_per_us = [0.01, 0.0, -0.005, 0.0]
[run]
until = "t-end"
t_end_us = 50.0
"#,
    r#"[chain]
kind = "inverse"
grains = 8
taper = 0.05
radius_mm = 2.0
[material]
density_mg_per_mm3 = 3.2
d_coef_mm2_per_kn = 0.003266
[impulse]
velocity_mm_per_us = 0.02
[run]
integrator = "verlet"
dt_us = 0.001
"#,
    r#"omega = 0.1
[chain]
kind = "monodisperse"
grains = 6
radius_mm = 3.0
[run]
integrator = "rk45"
rtol = 1e-8
"#,
    r#"[chain]
kind = "tapered"
grains = 10
taper = 0.05
[contact]
exponent = 1.5
[load]
force_kn = 0.01
[dissipation]
model = "kuwabara-kono"
gamma = 1.0
drag = 0.01
[disorder]
radius_rel = 0.02
distribution = "normal"
seed = 3
[impulse]
velocity_mm_per_us = 0.01
"#,
    r#"[chain]
kind = "monodisperse"
grains = 6
radius_mm = 3.0
[left]
kind = "free"
[body_force]
acceleration_mm_per_us2 = 1e-4
[dissipation]
model = "viscous"
gamma = 0.5
[impulse]
velocity_mm_per_us = 0.005
[run]
until = "t-end"
t_end_us = 20.0
"#,
];

/// Step cap of every fuzzed run.
const MAX_STEPS: u64 = 400;
/// Larger chains are validated but not run (the step cap bounds steps,
/// not grains).
const MAX_RUN_GRAINS: usize = 5000;

fn extreme(r: &mut Rng) -> Value {
    match r.below(16) {
        0 => Value::Float(0.0),
        1 => Value::Float(-0.0),
        2 => Value::Float(1e300),
        3 => Value::Float(5e-324),
        4 => Value::Integer(i64::MAX),
        5 => Value::Float(f64::NAN),
        6 => Value::Float(f64::INFINITY),
        7 => Value::Float(f64::NEG_INFINITY),
        8 => Value::Float(-1.0),
        9 => Value::Integer(-3),
        10 => Value::String("x".into()),
        11 => Value::Boolean(true),
        12 => Value::Array(vec![Value::Float(1.0); 1 + r.below(300)]),
        13 => Value::Float(1.797_693_134_862_315_7e308),
        14 => Value::Integer(2_147_483_648),
        _ => Value::Integer(r.below(5) as i64),
    }
}

/// Paths to every leaf of a TOML tree.
fn leaves(v: &Value, path: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    match v {
        Value::Table(t) => {
            for (k, x) in t {
                path.push(k.clone());
                leaves(x, path, out);
                path.pop();
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                path.push(format!("#{i}"));
                leaves(x, path, out);
                path.pop();
            }
            out.push(path.clone());
        }
        _ => out.push(path.clone()),
    }
}

fn at<'a>(v: &'a mut Value, path: &[String]) -> Option<&'a mut Value> {
    let mut cur = v;
    for p in path {
        cur = match (cur, p.strip_prefix('#')) {
            (Value::Array(a), Some(i)) => a.get_mut(i.parse::<usize>().ok()?)?,
            (Value::Table(t), None) => t.get_mut(p)?,
            _ => return None,
        };
    }
    Some(cur)
}

/// The text of case `index`.
pub fn input(seed: u64, index: u64) -> String {
    let mut r = Rng(seed.wrapping_mul(0x2545_F491_4F6C_DD1D) ^ index.wrapping_mul(0x9E37_79B9));
    r.next();
    let base = BASES[r.below(BASES.len())];
    if r.chance(0.15) {
        // Damaged bytes.
        let mut b: Vec<u8> = base.bytes().collect();
        for _ in 0..1 + r.below(4) {
            let i = r.below(b.len());
            match r.below(3) {
                0 => b[i] = (r.next() % 128) as u8,
                1 => {
                    b.remove(i);
                }
                _ => b.insert(i, b"=[]\"#.9e-"[r.below(9)]),
            }
        }
        return String::from_utf8_lossy(&b).into_owned();
    }
    let mut tree: Value = toml::from_str(base).expect("valid base scene");
    for _ in 0..1 + r.below(3) {
        let mut paths = Vec::new();
        leaves(&tree, &mut Vec::new(), &mut paths);
        let path = paths[r.below(paths.len())].clone();
        match r.below(10) {
            0 => {
                // Drop the key (or the whole section).
                let cut = if r.chance(0.3) && path.len() > 1 {
                    1
                } else {
                    path.len() - 1
                };
                let (parent, last) = (&path[..cut], &path[cut]);
                if let Some(Value::Table(t)) = at(&mut tree, parent) {
                    t.remove(last);
                }
            }
            1 => {
                // An unknown key.
                if let Some(Value::Table(t)) = at(&mut tree, &path[..path.len() - 1]) {
                    t.insert("unknown_key".into(), Value::Integer(1));
                }
            }
            _ => {
                if let Some(v) = at(&mut tree, &path) {
                    // Mostly a value of the same type (it reaches
                    // validation), sometimes any value (the parser).
                    *v = match (&*v, r.chance(0.8)) {
                        (Value::Float(x), true) => Value::Float(match r.below(10) {
                            0 => 0.0,
                            1 => -0.0,
                            2 => 1e300,
                            3 => 5e-324,
                            4 => f64::NAN,
                            5 => f64::INFINITY,
                            6 => -x,
                            7 => 1.797_693_134_862_315_7e308,
                            8 => x * 10f64.powi(r.below(40) as i32 - 20),
                            _ => x * (1.0 + 0.5 * (r.below(100) as f64 / 100.0 - 0.5)),
                        }),
                        (Value::Integer(_), true) => Value::Integer(match r.below(7) {
                            0 => 0,
                            1 => 1,
                            2 => i64::MAX,
                            3 => 2_147_483_648,
                            4 => 1_000_001,
                            5 => -3,
                            _ => r.below(60) as i64,
                        }),
                        (Value::String(_), true) => Value::String(
                            [
                                "", "sic", "steel", "x", "free", "wall", "t-end", "verlet", "explicit", "tapered",
                            ][r.below(10)]
                            .to_string(),
                        ),
                        _ => extreme(&mut r),
                    };
                }
            }
        }
    }
    toml::to_string(&tree).unwrap_or_default()
}

/// What one case came to.
enum Outcome {
    ParseRefused,
    Refused,
    Ran,
    Skipped,
    Bad(String),
}

fn finite(o: &RunOutcome) -> Result<(), String> {
    let mut bad = Vec::new();
    for (name, x) in [
        ("t_n", o.t_n.value),
        ("f_n", o.f_n.value),
        ("t_out_j", o.t_out_j),
        ("f_in_kn", o.f_in_kn),
        ("f_out_kn", o.f_out_kn),
        ("t_out_time_us", o.t_n.time_us),
        ("f_in_time_us", o.f_in_time_us),
        ("f_out_time_us", o.f_n.time_us),
        ("f_n_compression", o.f_n_compression),
        ("t_in_j", Some(o.t_in_j)),
        ("dt_us", Some(o.dt_us)),
        ("stopped_at_us", Some(o.stopped_at_us)),
    ] {
        if let Some(x) = x
            && !x.is_finite()
        {
            bad.push(format!("{name} = {x}"));
        }
    }
    if bad.is_empty() { Ok(()) } else { Err(bad.join(", ")) }
}

fn one(text: &str) -> Outcome {
    let scene = match Scene::parse(text) {
        Ok(s) => s,
        Err(m) if m.to_string().trim().is_empty() => return Outcome::Bad("a parse refusal without a message".into()),
        Err(_) => return Outcome::ParseRefused,
    };
    if scene.chain.grains() > MAX_RUN_GRAINS {
        // Validation only: building must refuse or succeed, never panic.
        return match scene.chain.build() {
            Ok(_) => Outcome::Skipped,
            Err(e) if e.to_string().is_empty() => Outcome::Bad("a refusal without a message".into()),
            Err(_) => Outcome::Refused,
        };
    }
    let method = match scene.run.integrator {
        Some(Method::Verlet { .. }) => Method::Verlet { dt_us: scene.run.dt_us },
        _ => match Rk45Settings::new(
            scene.run.rtol.unwrap_or(Rk45Settings::DEFAULT_RTOL),
            scene.run.atol.or(scene.run.rtol).unwrap_or(Rk45Settings::DEFAULT_RTOL),
        ) {
            Ok(settings) => Method::Rk45(settings),
            Err(e) if e.to_string().trim().is_empty() => return Outcome::Bad("a refusal without a message".into()),
            Err(_) => return Outcome::Refused,
        },
    };
    let cfg = RunConfig {
        method,
        t_end_us: scene.run.t_end_us.unwrap_or(1000.0),
        until: scene.run.until.unwrap_or(Until::Auto),
        max_steps: Some(MAX_STEPS),
        ..RunConfig::default()
    };
    match run(&scene.chain, &cfg) {
        Ok(o) => match finite(&o) {
            Ok(()) => Outcome::Ran,
            Err(m) => Outcome::Bad(format!("non-finite output: {m}")),
        },
        Err(e) if e.to_string().trim().is_empty() => Outcome::Bad("a refusal without a message".into()),
        Err(_) => Outcome::Refused,
    }
}

/// Runs the fuzzer.
pub fn fuzz(cases: u64, seed: u64, show: Option<u64>) -> Result<()> {
    if let Some(index) = show {
        println!("{}", input(seed, index));
        return Ok(());
    }
    // Panics are counted, not printed by the default hook.
    std::panic::set_hook(Box::new(|_| {}));
    let start = std::time::Instant::now();
    let counts: [AtomicU64; 4] = Default::default();
    let bad: Vec<(u64, String)> = (0..cases)
        .into_par_iter()
        .filter_map(|i| {
            let text = input(seed, i);
            let result = catch_unwind(AssertUnwindSafe(|| one(&text)));
            let verdict = match result {
                Ok(v) => v,
                Err(p) => {
                    let msg = p
                        .downcast_ref::<String>()
                        .cloned()
                        .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                        .unwrap_or_default();
                    Outcome::Bad(format!("panic: {msg}"))
                }
            };
            let k = match verdict {
                Outcome::ParseRefused => 0,
                Outcome::Refused => 1,
                Outcome::Ran => 2,
                Outcome::Skipped => 3,
                Outcome::Bad(m) => return Some((i, m)),
            };
            counts[k].fetch_add(1, Ordering::Relaxed);
            None
        })
        .collect();
    let _ = std::panic::take_hook();
    for (i, m) in &bad {
        eprintln!(
            "case {i}: {m}\n--- input (cargo xtask fuzz --seed {seed} --show {i}) ---\n{}",
            input(seed, *i)
        );
    }
    let c = |k: usize| counts[k].load(Ordering::Relaxed);
    println!(
        "fuzz: {cases} cases (seed {seed}) in {:.1} s: {} refused by the parser, {} refused by validation or \
         the run, {} ran (≤ {MAX_STEPS} steps), {} validated only (> {MAX_RUN_GRAINS} grains); {} panics or \
         non-finite outputs",
        start.elapsed().as_secs_f64(),
        c(0),
        c(1),
        c(2),
        c(3),
        bad.len()
    );
    if !bad.is_empty() {
        bail!("{} cases failed", bad.len());
    }
    Ok(())
}
