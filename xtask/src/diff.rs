//! `cargo xtask diff --cases N --seed S`: the differential test harness.
//!
//! Draws random scenes from the space the scene file allows — N = 2…40,
//! tapered, inverse, monodisperse, pattern and explicit chains (radii 0.5–6 mm,
//! a seeded disorder in some,
//! SiC or steel per grain), gaps, free ends, the impulse of either sign or
//! initial velocities of every grain, ω = 0…0.3, contact exponents n = 1,
//! 1.25, 2, 2.5 beside Hertz's 3/2 — and runs each with RK45
//! at its default tolerance (with `--estimate-error`), RK45 at rtol =
//! 1e-12 and Verlet at its default step. A case agrees when all three
//! either fail alike or give the same T_N, F_N and peak times to the
//! tolerances below, and when the default run's error estimate brackets its
//! distance from the tight run. Values flagged near the noise floor, and
//! cases where RK45 at 1e-11 and 1e-12 already disagree (a first peak that
//! is a grazing event, ill-conditioned in the scene itself), are counted
//! apart, not as failures. Scenes estimated above a few seconds are skipped.
//!
//! RK45 off the tight run beyond tolerance but within its own error
//! estimate is reported, not failed (chaotic scenes whose first peak comes
//! after many collisions); so is Verlet off the reference (its first-order
//! sliding mode and blended switch), which fails only with `--strict`.
//! Each disagreement is written as a chain specification (JSON) to
//! `target/diff/case-<seed>-<index>.json`; the run exits non-zero if any.

use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

use anyhow::{Result, bail};
use hertzchain_core::{ChainSpec, End, Initial, Material, Shape};
use hertzchain_integrate::{Method, Rk45Settings};
use hertzchain_study::{RunConfig, RunOutcome, Until, estimate_cost, run, run_with_error_estimate};
use rayon::prelude::*;

use crate::harness::Rng;

/// Relative agreement of RK45 at its default tolerance with rtol = 1e-12.
const TOL_RK45: f64 = 2e-5;
/// Relative agreement of Verlet at its default step with RK45 at 1e-12
/// (Verlet is first order where contacts slide: up to ~7e-4 seen there).
const TOL_VERLET: f64 = 1e-3;
/// Peak times: relative, plus an absolute floor in µs. A peak's time is
/// less well conditioned than its value (on a flat maximum a value
/// converged to 1e-9 can leave the time 1e-3 apart), and an unconfirmed
/// peak (a grain leaving at constant speed past a free end) has no time
/// worth comparing.
const TOL_TIME: f64 = 2e-3;
const TOL_TIME_ABS_US: f64 = 1e-2;
/// Scenes estimated above this many seconds (RK45 at 1e-12) are skipped.
const MAX_CASE_S: f64 = 3.0;

/// The scene of case `index` of `seed`.
pub fn scene(seed: u64, index: u64) -> ChainSpec {
    let mut r = Rng(seed.wrapping_mul(0x2545_F491_4F6C_DD1D) ^ index.wrapping_mul(0x9E37_79B9));
    r.next();
    // Small chains are common, long ones rarer (they cost more).
    let n = if r.chance(0.7) { r.int(2, 12) } else { r.int(13, 40) };
    // Tapers keep the radius ratio above ~1e-3, so the cases finish.
    let q_max = (1.0 - (1e-3f64).powf(1.0 / (n.max(2) - 1) as f64)).min(0.3);
    let steel = Material::from_moduli(7.8, 200.0, 0.3).expect("steel");
    let shape = match r.int(0, 3) {
        0 => Shape::Tapered {
            grains: n,
            taper: r.range(0.0, q_max),
            radius_mm: r.range(1.0, 6.0),
        },
        1 => Shape::Inverse {
            grains: n,
            taper: r.range(0.0, q_max.min(0.15)),
            radius_mm: r.range(1.0, 6.0),
        },
        2 if r.chance(0.5) => Shape::Pattern {
            unit_mm: vec![r.range(2.0, 6.0), r.range(0.5, 2.0)],
            repeat: n.div_ceil(2).max(1),
            taper: r.range(0.0, q_max.min(0.1)),
            tail_mm: Vec::new(),
        },
        2 => Shape::Monodisperse {
            grains: n,
            radius_mm: r.range(1.0, 6.0),
        },
        _ => Shape::Explicit {
            radii_mm: (0..n).map(|_| r.range(0.5, 6.0)).collect(),
        },
    };
    let grain_materials = (matches!(shape, Shape::Explicit { .. }) && r.chance(0.5)).then(|| {
        (0..n)
            .map(|_| {
                if r.chance(0.3) {
                    steel
                } else {
                    Material::silicon_carbide()
                }
            })
            .collect()
    });
    let end = |r: &mut Rng| {
        if r.chance(0.2) {
            End::Free
        } else if r.chance(0.2) {
            End::Wall { material: steel }
        } else {
            End::sic_wall()
        }
    };
    let (left, right) = (end(&mut r), end(&mut r));
    let omega = if r.chance(0.3) { 0.0 } else { r.range(0.0, 0.3) };
    let speed = r.range(0.001, 0.03);
    let initial = if r.chance(0.25) {
        let mut v: Vec<f64> = (0..n)
            .map(|_| if r.chance(0.5) { 0.0 } else { r.range(-speed, speed) })
            .collect();
        if v.iter().all(|&x| x == 0.0) {
            v[0] = speed;
        }
        Initial::Velocities {
            velocities_mm_per_us: v,
        }
    } else {
        Initial::Struck {
            velocity_mm_per_us: if r.chance(0.2) { -speed } else { speed },
        }
    };
    let contacts = (n - 1) + usize::from(left.is_wall()) + usize::from(right.is_wall());
    let gaps_mm = r.chance(0.25).then(|| {
        (0..contacts)
            .map(|_| if r.chance(0.4) { r.range(0.0, 2e-3) } else { 0.0 })
            .collect()
    });
    // Other contact laws, with the Hertz prefactor (k keeps its units'
    // scale only for n near 3/2, so the exponents stay moderate).
    let contact = if r.chance(0.2) {
        hertzchain_core::ContactSpec {
            exponent: [1.0, 1.25, 2.0, 2.5][r.int(0, 3)],
            stiffness_kn_per_mm_n: None,
        }
    } else {
        hertzchain_core::ContactSpec::HERTZ
    };
    let disorder = r.chance(0.15).then(|| hertzchain_core::Disorder {
        relative: r.range(0.0, 0.2),
        on_mass: r.chance(0.5),
        distribution: [
            hertzchain_core::Distribution::Uniform,
            hertzchain_core::Distribution::Normal,
            hertzchain_core::Distribution::Lognormal,
        ][r.int(0, 2)],
        seed: r.next(),
    });
    let mut spec = ChainSpec {
        shape,
        material: Material::silicon_carbide(),
        grain_materials,
        left,
        right,
        omega,
        initial,
        gaps_mm,
        contact,
        disorder,
        load: None,
        body_force: None,
        dissipation: None,
        drive: None,
    };
    // A precompression on half the lossless chains that can hold one
    // (walls at both ends, no gaps), from its own generator so the other
    // draws stay those of earlier versions: a static overlap of 1e-6…2e-3
    // of the smallest radius (F0 = k δ0^n with the Hertz prefactor's
    // scale). Not with ω > 0: every reversal of a loaded contact drops its
    // force by ω F0, and the first peaks of the precursor that runs ahead
    // of the pulse are then ill-posed (the integrators pick different
    // ones).
    let mut l = Rng(r.next() ^ 0x10AD_10AD_10AD_10AD);
    if spec.omega == 0.0 && spec.left.is_wall() && spec.right.is_wall() && spec.gaps_mm.is_none() && l.chance(0.5) {
        let r_min = spec
            .radii_mm()
            .map_or(1.0, |r| r.iter().copied().fold(f64::INFINITY, f64::min));
        let delta0 = r_min * 10f64.powf(l.range(-6.0, -2.7));
        let k = (0.5 * r_min).sqrt() / 0.003266;
        spec.load = Some(hertzchain_core::Load::Force {
            force_kn: k * delta0.powf(spec.contact.exponent),
        });
    }
    // A body force on a fifth of the lossless gap-free chains that rest on
    // a wall at one end (its own generator again): the column's weight up
    // to ~10 % of the struck pair's peak force scale (k (0.01 r)^n).
    let mut b = Rng(l.next() ^ 0xB0D1_F0CE_B0D1_F0CE);
    let floor_right = spec.right.is_wall();
    if spec.omega == 0.0
        && spec.gaps_mm.is_none()
        && (spec.left.is_wall() || spec.right.is_wall())
        && b.chance(0.2)
        && let (Ok(radii), Ok(chain)) = (spec.radii_mm(), spec.build())
    {
        let r_min = radii.iter().copied().fold(f64::INFINITY, f64::min);
        let k = (0.5 * r_min).sqrt() / 0.003266;
        let weight = k * (0.01 * r_min).powf(spec.contact.exponent) * 10f64.powf(b.range(-4.0, -1.0));
        let g = weight / chain.mass_mg().iter().sum::<f64>();
        spec.body_force = Some(hertzchain_core::BodyForce {
            acceleration_mm_per_us2: if floor_right { g } else { -g },
        });
    }
    // Viscous dissipation on 15 % of the chains (its own generator): a
    // dashpot of damping ratio ζ = 0.001…0.2 on the first contact's peak
    // stiffness K and reduced mass μ (γ = 2ζ√(Kμ), over √δ_max for
    // Kuwabara–Kono), and on a third of those a drag decaying a grain's
    // speed by ~0.1…5 % per contact time.
    let mut v = Rng(b.next() ^ 0xDA5B_0D1A_DA5B_0D1A);
    if v.chance(0.15)
        && let Ok(chain) = spec.build()
        && let Ok(model) = hertzchain_contact::Model::new(chain)
    {
        let t = model.table();
        let speed = model.chain().velocity0().iter().fold(0.0f64, |a, x| a.max(x.abs()));
        if let Some(c) = (0..t.len()).find(|&c| t.k()[c] > 0.0)
            && let Some(bc) = t.binary(c, speed)
        {
            let scale = 2.0 * (bc.peak_stiffness_kn_per_mm() * t.mu_mg()[c]).sqrt() * v.range(0.001, 0.2);
            let kk = v.chance(0.5);
            let m_min = model.chain().mass_mg().iter().copied().fold(f64::INFINITY, f64::min);
            let drag = if v.chance(0.33) {
                m_min / bc.contact_time_us() * v.range(0.001, 0.05)
            } else {
                0.0
            };
            spec.dissipation = Some(hertzchain_core::Dissipation {
                model: Some(if kk {
                    hertzchain_core::DashpotModel::KuwabaraKono
                } else {
                    hertzchain_core::DashpotModel::Viscous
                }),
                gamma: if kk { scale / bc.delta_max_mm().sqrt() } else { scale },
                drag,
            });
        }
    }
    // A drive on 15 % of the chains (its own generator): a half-sine force
    // on grain 1 whose impulse is 0.1…2 × the struck grain's momentum over
    // 0.2…3 contact times, or, where the left end is a wall, a wall pulse
    // of 0.1…1 × the first collision's δ_max over as long.
    let mut d = Rng(v.next() ^ 0xD21E_D21E_D21E_D21E);
    if d.chance(0.15)
        && let Ok(chain) = spec.build()
        && let Ok(model) = hertzchain_contact::Model::new(chain)
    {
        let t = model.table();
        let speed = model.chain().velocity0().iter().fold(0.0f64, |a, x| a.max(x.abs()));
        let m1 = model.chain().mass_mg()[0];
        if let Some(c) = (0..t.len()).find(|&c| t.k()[c] > 0.0)
            && let Some(bc) = t.binary(c, speed)
        {
            let duration = bc.contact_time_us() * d.range(0.2, 3.0);
            let wall = spec.left.is_wall() && d.chance(0.5);
            spec.drive = Some(if wall {
                hertzchain_core::Drive {
                    left: Some(hertzchain_core::Motion::Pulse {
                        amplitude_mm: bc.delta_max_mm() * d.range(0.1, 1.0),
                        duration_us: duration,
                    }),
                    ..Default::default()
                }
            } else {
                let impulse = m1 * speed * d.range(0.1, 2.0);
                hertzchain_core::Drive {
                    forces: vec![hertzchain_core::Forcing::HalfSine {
                        grain: 1,
                        amplitude_kn: impulse * std::f64::consts::PI / (2.0 * duration),
                        duration_us: duration,
                        start_us: 0.0,
                    }],
                    ..Default::default()
                }
            });
        }
    }
    spec
}

fn config(method: Method) -> RunConfig {
    RunConfig {
        method,
        until: Until::FirstPeaks,
        ..RunConfig::default()
    }
}

/// What one case came to.
#[derive(Debug)]
enum Verdict {
    Agree,
    Skipped,
    /// Flagged near the noise floor or ill-conditioned: not compared.
    Uncompared(String),
    /// RK45 at its default tolerance is off beyond the tolerance, but its
    /// own error estimate says so (chaotic many-collision scenes at late
    /// first peaks): honest, not silently wrong.
    Estimated(String),
    /// Verlet at its default step disagrees with the converged reference
    /// (its first-order sliding mode, or a blended loss switch at a grazing
    /// touch of dδ/dt = 0); a failure only with `--strict`.
    VerletOff(String),
    Disagree(String),
}

fn rel(a: f64, b: f64) -> f64 {
    if a == b {
        0.0
    } else {
        (a - b).abs() / a.abs().max(b.abs())
    }
}

fn compare(what: &str, a: &RunOutcome, b: &RunOutcome, tol: f64) -> Option<String> {
    let pairs = [
        ("T_N", a.t_n.value, b.t_n.value, tol),
        ("F_N", a.f_n.value, b.f_n.value, tol),
        ("F_in", a.f_in_kn, b.f_in_kn, tol),
    ];
    for (name, x, y, tol) in pairs {
        match (x, y) {
            (Some(x), Some(y)) if rel(x, y) > tol => {
                return Some(format!("{what}: {name} {x:.9e} vs {y:.9e} (rel {:.1e})", rel(x, y)));
            }
            (Some(_), None) | (None, Some(_)) => return Some(format!("{what}: {name} {x:?} vs {y:?}")),
            _ => {}
        }
    }
    let confirmed = |f: Option<hertzchain_study::PeakFlag>| f != Some(hertzchain_study::PeakFlag::Unconfirmed);
    for (name, x, y, ok) in [
        (
            "t(T_out)",
            a.t_n.time_us,
            b.t_n.time_us,
            confirmed(a.t_n.flag) && confirmed(b.t_n.flag),
        ),
        (
            "t(F_out)",
            a.f_n.time_us,
            b.f_n.time_us,
            confirmed(a.f_n.flag) && confirmed(b.f_n.flag),
        ),
    ] {
        if !ok {
            continue;
        }
        if let (Some(x), Some(y)) = (x, y)
            && (x - y).abs() > TOL_TIME * x.abs().max(y.abs()) + TOL_TIME_ABS_US
        {
            return Some(format!("{what}: {name} {x:.6} vs {y:.6} µs"));
        }
    }
    None
}

/// Cases whose default run's error estimate exceeded its promise, so that
/// its ratios come from a tightened rerun (`rtol_used`), and those still
/// flagged unconverged at the floor.
static TIGHTENED: AtomicU64 = AtomicU64::new(0);
static UNCONVERGED: AtomicU64 = AtomicU64::new(0);

fn case(spec: &ChainSpec) -> Verdict {
    let tight = config(Method::Rk45(Rk45Settings::with_rtol(1e-12)));
    match estimate_cost(spec, &tight) {
        Ok(e) if e.seconds <= MAX_CASE_S => {}
        _ => return Verdict::Skipped,
    }
    let def = run_with_error_estimate(spec, &config(Method::Rk45(Rk45Settings::default())));
    if let Ok(d) = &def {
        if d.rtol_used.is_some() {
            TIGHTENED.fetch_add(1, Ordering::Relaxed);
        }
        if [d.t_n.flag, d.f_n.flag].contains(&Some(hertzchain_study::PeakFlag::Unconverged)) {
            UNCONVERGED.fetch_add(1, Ordering::Relaxed);
        }
    }
    let reference = run(spec, &tight);
    let verlet = run(spec, &config(Method::Verlet { dt_us: None }));
    // A default tightened below the reference's tolerance is judged
    // against the floor's (rtol 1e-14): the reference at 1e-12 is then the
    // less accurate of the two.
    let reference = match &def {
        Ok(d) if d.rtol_used.is_some_and(|r| r <= 1e-12) => {
            run(spec, &config(Method::Rk45(Rk45Settings::with_rtol(1e-14))))
        }
        _ => reference,
    };
    let (def, reference, verlet) = match (def, reference, verlet) {
        (Ok(a), Ok(b), Ok(c)) => (a, b, c),
        (Err(a), Err(b), Err(c)) => {
            // Refusals must agree in kind (the same validation).
            let (a, b, c) = (a.to_string(), b.to_string(), c.to_string());
            let head = |s: &str| s.split(':').next().unwrap_or("").to_string();
            return if head(&a) == head(&b) {
                let _ = c;
                Verdict::Agree
            } else {
                Verdict::Disagree(format!("refusals differ: `{a}` / `{b}`"))
            };
        }
        (a, b, c) => {
            let show = |r: &hertzchain_study::Result<RunOutcome>| match r {
                Ok(_) => "ok".to_string(),
                Err(e) => e.to_string(),
            };
            return Verdict::Disagree(format!(
                "rk45 default: {}; rk45 1e-12: {}; verlet: {}",
                show(&a),
                show(&b),
                show(&c)
            ));
        }
    };
    if [def.t_n.flag, def.f_n.flag, reference.t_n.flag, reference.f_n.flag]
        .iter()
        .flatten()
        .any(|f| *f == hertzchain_study::PeakFlag::NearNoise)
    {
        return Verdict::Uncompared("near-noise".into());
    }
    // The default said it has not converged: flagged, not silently wrong.
    if [def.t_n.flag, def.f_n.flag].contains(&Some(hertzchain_study::PeakFlag::Unconverged)) {
        return Verdict::Uncompared("flagged unconverged".into());
    }
    // A value that is the largest before t_end rather than a peak (a free
    // last grain settling into its drift, sooner with damping) is not a
    // first peak: where runs differ over one, they are not compared.
    let unconfirmed = [
        def.t_n.flag,
        def.f_n.flag,
        reference.t_n.flag,
        reference.f_n.flag,
        verlet.t_n.flag,
        verlet.f_n.flag,
    ]
    .iter()
    .flatten()
    .any(|f| *f == hertzchain_study::PeakFlag::Unconfirmed);
    // Whether the default run's error estimate covers its distance from
    // the tight run (to a factor 3, above rounding).
    let bracketed = |x: Option<f64>, err: Option<f64>, truth: Option<f64>| match (x, err, truth) {
        (Some(x), Some(err), Some(truth)) => (x - truth).abs() <= 3.0 * err + 1e-8 * truth.abs(),
        (None, _, None) => true,
        _ => false,
    };
    let honest = bracketed(def.t_n.value, def.t_n.err, reference.t_n.value)
        && bracketed(def.f_n.value, def.f_n.err, reference.f_n.value);
    if let Some(d) = compare("rk45 default vs 1e-12", &def, &reference, TOL_RK45) {
        if unconfirmed {
            return Verdict::Uncompared(format!("unconfirmed peak: {d}"));
        }
        // Conditioning: does RK45 itself converge between 1e-11 and 1e-12?
        let mid = run(spec, &config(Method::Rk45(Rk45Settings::with_rtol(1e-11))));
        return match mid {
            Ok(m) if compare("", &m, &reference, 1e-7).is_some() => {
                Verdict::Uncompared(format!("ill-conditioned: {d}"))
            }
            _ if honest => Verdict::Estimated(d),
            _ => Verdict::Disagree(d),
        };
    }
    if let Some(d) = compare("verlet vs rk45 1e-12", &verlet, &reference, TOL_VERLET) {
        if unconfirmed {
            return Verdict::Uncompared(format!("unconfirmed peak: {d}"));
        }
        let mid = run(spec, &config(Method::Rk45(Rk45Settings::with_rtol(1e-11))));
        return match mid {
            Ok(m) if compare("", &m, &reference, 1e-7).is_some() => {
                Verdict::Uncompared(format!("ill-conditioned: {d}"))
            }
            _ => Verdict::VerletOff(d),
        };
    }
    // The error estimate brackets the default run's distance from the
    // tight one (to a factor 3, above rounding).
    // (An unconfirmed value is the largest before the run stopped, on a
    // drift: it moves with where each run stops, which no estimate of the
    // integration error covers.)
    for (name, x, err, truth) in [
        ("T_N", def.t_n.value, def.t_n.err, reference.t_n.value),
        ("F_N", def.f_n.value, def.f_n.err, reference.f_n.value),
    ] {
        if let (Some(x), Some(err), Some(truth)) = (x, err, truth) {
            if unconfirmed {
                continue;
            }
            let actual = (x - truth).abs();
            if actual > 3.0 * err + 1e-8 * truth.abs() {
                let d = format!("error estimate of {name}: ±{err:.2e}, actual {actual:.2e} (rk45 default vs 1e-12)");
                // Is the reference itself converged? (On a flat maximum of a
                // tiny precursor, rtol 1e-11 to 1e-13 can move the value
                // more than the default run is off.)
                let value = |o: RunOutcome| if name == "T_N" { o.t_n.value } else { o.f_n.value };
                let mid = run(spec, &config(Method::Rk45(Rk45Settings::with_rtol(1e-11))));
                let moved = mid.ok().and_then(value);
                // A tightened default: does its tolerance changed by 0.1 %
                // (another step sequence, the same accuracy) give the same
                // value? Where it does not, the scene moves with the step
                // sequence itself.
                let wobble = def
                    .rtol_used
                    .and_then(|r| run(spec, &config(Method::Rk45(Rk45Settings::with_rtol(1.001 * r)))).ok())
                    .and_then(value)
                    .is_some_and(|m| (m - x).abs() > 0.3 * actual);
                return match moved {
                    _ if wobble => Verdict::Uncompared(format!("ill-conditioned (the step sequence moves it): {d}")),
                    Some(m) if (m - truth).abs() > 0.3 * actual => Verdict::Uncompared(format!("ill-conditioned: {d}")),
                    _ => Verdict::Disagree(d),
                };
            }
        }
    }
    Verdict::Agree
}

/// Runs the harness.
pub fn diff(root: &Path, cases: u64, seed: u64, strict: bool, one: Option<u64>) -> Result<()> {
    if let Some(index) = one {
        // One case in full: its scene and the three runs.
        let spec = scene(seed, index);
        println!("{}", serde_json::to_string_pretty(&spec)?);
        for (name, m) in [
            ("rk45 default", Method::Rk45(Rk45Settings::default())),
            ("rk45 1e-11", Method::Rk45(Rk45Settings::with_rtol(1e-11))),
            ("rk45 1e-12", Method::Rk45(Rk45Settings::with_rtol(1e-12))),
            ("verlet", Method::Verlet { dt_us: None }),
        ] {
            match run(&spec, &config(m)) {
                Ok(o) => println!(
                    "{name:>13}: T_N {:?} at {:?}, F_N {:?} at {:?}, F_in at {:?}, flags {:?} {:?}",
                    o.t_n.value, o.t_n.time_us, o.f_n.value, o.f_n.time_us, o.f_in_time_us, o.t_n.flag, o.f_n.flag
                ),
                Err(e) => println!("{name:>13}: error: {e}"),
            }
        }
        match run_with_error_estimate(&spec, &config(Method::Rk45(Rk45Settings::default()))) {
            Ok(o) => println!(
                "rk45 estimated: T_N {:?} ± {:?}, F_N {:?} ± {:?}, flags {:?} {:?}, rtol_used {:?}",
                o.t_n.value, o.t_n.err, o.f_n.value, o.f_n.err, o.t_n.flag, o.f_n.flag, o.rtol_used
            ),
            Err(e) => println!("rk45 estimated: error: {e}"),
        }
        println!("verdict: {:?}", case(&spec));
        return Ok(());
    }
    let out = root.join("target/diff");
    std::fs::create_dir_all(&out)?;
    let start = std::time::Instant::now();
    let done = Mutex::new(0u64);
    let verdicts: Vec<(u64, Verdict)> = (0..cases)
        .into_par_iter()
        .map(|i| {
            let spec = scene(seed, i);
            let v = case(&spec);
            if let Verdict::Disagree(d) | Verdict::VerletOff(d) = &v {
                let path = out.join(format!("case-{seed}-{i}.json"));
                let text = serde_json::json!({"seed": seed, "index": i, "why": d, "spec": spec});
                let _ = std::fs::write(&path, serde_json::to_string_pretty(&text).unwrap_or_default());
            }
            let mut n = done.lock().expect("counter");
            *n += 1;
            if (*n).is_multiple_of(500) {
                eprintln!("  {n} of {cases} cases, {:.0} s", start.elapsed().as_secs_f64());
            }
            (i, v)
        })
        .collect();
    let count = |f: fn(&Verdict) -> bool| verdicts.iter().filter(|(_, v)| f(v)).count();
    let agree = count(|v| matches!(v, Verdict::Agree));
    let skipped = count(|v| matches!(v, Verdict::Skipped));
    let uncompared = count(|v| matches!(v, Verdict::Uncompared(_)));
    let estimated = count(|v| matches!(v, Verdict::Estimated(_)));
    let verlet_off = count(|v| matches!(v, Verdict::VerletOff(_)));
    let bad: Vec<&(u64, Verdict)> = verdicts
        .iter()
        .filter(|(_, v)| matches!(v, Verdict::Disagree(_)) || (strict && matches!(v, Verdict::VerletOff(_))))
        .collect();
    for (i, v) in verdicts.iter() {
        match v {
            Verdict::Uncompared(why) if why.starts_with("ill") => eprintln!("  case {i}: {why}"),
            Verdict::Estimated(why) => eprintln!("  case {i}: off beyond tolerance, within its error estimate: {why}"),
            Verdict::VerletOff(why) => eprintln!("  case {i}: {why}  (target/diff/case-{seed}-{i}.json)"),
            Verdict::Disagree(why) => eprintln!("DISAGREE case {i}: {why}  (target/diff/case-{seed}-{i}.json)"),
            _ => {}
        }
    }
    println!(
        "diff: {cases} cases (seed {seed}) in {:.1} s: {agree} agree, {} disagree, {estimated} RK45 off but \
         within its own error estimate, {verlet_off} Verlet off the reference{}, {uncompared} not compared \
         (near the noise floor or ill-conditioned), {skipped} skipped (estimated > {MAX_CASE_S} s)",
        start.elapsed().as_secs_f64(),
        bad.len(),
        if strict { " (failures: --strict)" } else { "" }
    );
    println!(
        "diff: {} default runs tightened (their error estimate above the promise: ratios from rtol_used), {} of \
         them flagged unconverged",
        TIGHTENED.load(Ordering::Relaxed),
        UNCONVERGED.load(Ordering::Relaxed)
    );
    if !bad.is_empty() {
        bail!("{} cases disagree; their scenes are in {}", bad.len(), out.display());
    }
    Ok(())
}
