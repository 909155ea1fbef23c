//! Driven chains (`[left.motion]`, `[right.motion]`, `[[force]]`): exact
//! solutions, the linear dispersion cutoff, the energy ledger, and the two
//! integrators against each other.

use hertzchain_contact::Model;
use hertzchain_core::ChainSpec;
use hertzchain_integrate::{Flow, Method, Observer, Rk45Settings, StepView, run_method};
use hertzchain_study::scene::Scene;
use hertzchain_study::{RunConfig, run};
use hertzchain_tests::rel;

fn scene(text: &str) -> ChainSpec {
    Scene::parse(text).unwrap().chain
}

fn rk45(rtol: f64) -> Method {
    Method::Rk45(Rk45Settings::with_rtol(rtol))
}

/// Calls `f` on every state at a step's end.
struct Each<F: FnMut(&StepView<'_>)>(F);

impl<F: FnMut(&StepView<'_>)> Observer for Each<F> {
    fn observe(&mut self, s: &StepView<'_>) -> Flow {
        if !s.substep {
            (self.0)(s);
        }
        Flow::Continue
    }
}

#[test]
fn a_force_pulse_gives_two_free_grains_its_exact_impulse_and_centroid() {
    // F = A sin(π t / T) on grain 1 of a free pair at rest: afterwards the
    // momentum is J = 2 A T / π and Σ m u = J (t − T/2), whatever the
    // contact does (internal forces cancel).
    let (a, dur) = (0.5, 6.0);
    let spec = scene(&format!(
        "[chain]\nkind = \"monodisperse\"\ngrains = 2\n[left]\nkind = \"free\"\n[right]\nkind = \"free\"\n\
         [[force]]\ngrain = 1\nkind = \"half-sine\"\namplitude_kn = {a}\nduration_us = {dur}\n"
    ));
    let model = Model::new(spec.build().unwrap()).unwrap();
    let m = model.chain().mass_mg().to_vec();
    let j = 2.0 * a * dur / std::f64::consts::PI;
    let t_end = 40.0;
    for (method, tol) in [(rk45(1e-11), 1e-8), (Method::Verlet { dt_us: None }, 1e-9)] {
        let mut last = (0.0, 0.0, 0.0);
        let mut obs = Each(|s: &StepView<'_>| {
            let p: f64 = (0..2).map(|i| m[i] * s.velocity_mm_per_us(i)).sum();
            let x: f64 = (0..2).map(|i| m[i] * s.displacement_mm(i)).sum();
            last = (s.t_us, p, x);
        });
        run_method(&model, method, t_end, &mut obs).unwrap();
        let (t, p, x) = last;
        assert!((t - t_end).abs() < 0.01, "{method:?} stopped at {t}");
        assert!(rel(p, j) < tol, "{method:?}: momentum {p} vs J = {j}");
        assert!(rel(x, j * (t - 0.5 * dur)) < tol.max(1e-6), "{method:?}: Σ m u = {x}");
    }
}

#[test]
fn a_wall_driven_pair_of_linear_oscillators_follows_its_exact_solution() {
    // Two grains between three linear springs k (n = 1, precompressed so
    // that none opens), the left wall at u_w = A sin(ω t). The modes
    // q± = (u1 ± u2)/√2 have Ω+² = k/m and Ω−² = 3k/m and both feel
    // (k A / (m √2)) sin ω t, so from rest
    // q = (k A / (m √2)) / (Ω² − ω²) (sin ω t − (ω/Ω) sin Ω t).
    let (k, amp, f_khz) = (100.0, 1e-4, 20.0);
    let spec = scene(&format!(
        "[chain]\nkind = \"monodisperse\"\ngrains = 2\n[contact]\nexponent = 1.0\nstiffness_kn_per_mm_n = {k}\n\
         [load]\nforce_kn = 1.0\n[left.motion]\nkind = \"sine\"\namplitude_mm = {amp}\nfrequency_khz = {f_khz}\n"
    ));
    let model = Model::new(spec.build().unwrap()).unwrap();
    let m = model.chain().mass_mg()[0];
    let w = 2.0 * std::f64::consts::PI * f_khz * 1e-3;
    let g = k * amp / (m * 2f64.sqrt());
    let mode = |big: f64, t: f64| g / (big * big - w * w) * ((w * t).sin() - w / big * (big * t).sin());
    let (sym, anti) = ((k / m).sqrt(), (3.0 * k / m).sqrt());
    let exact = |t: f64| {
        [
            (mode(sym, t) + mode(anti, t)) / 2f64.sqrt(),
            (mode(sym, t) - mode(anti, t)) / 2f64.sqrt(),
        ]
    };
    let scale = 2.0 * g / (sym * sym - w * w);
    for (method, tol) in [(rk45(1e-11), 1e-7), (Method::Verlet { dt_us: None }, 1e-5)] {
        let mut worst = 0.0f64;
        let mut obs = Each(|s: &StepView<'_>| {
            let e = exact(s.t_us);
            for (i, ei) in e.iter().enumerate() {
                worst = worst.max((s.displacement_mm(i) - ei).abs());
            }
            // The wall is where the drive puts it.
            assert!((s.wall_displacement_mm(false) - amp * (w * s.t_us).sin()).abs() < 1e-15);
        });
        run_method(&model, method, 300.0, &mut obs).unwrap();
        assert!(
            worst < tol * scale,
            "{method:?}: |u − exact| up to {worst:e} of {scale:e}"
        );
    }
}

/// RMS of each contact's dynamic force over [t0, ∞), from step ends.
struct Rms {
    t0: f64,
    f0: Vec<f64>,
    sums: Vec<f64>,
    last: Option<(f64, Vec<f64>)>,
    span: f64,
}

impl Observer for Rms {
    fn observe(&mut self, s: &StepView<'_>) -> Flow {
        if s.substep {
            return Flow::Continue;
        }
        let f: Vec<f64> = (0..self.f0.len()).map(|c| s.contact_force_kn(c)).collect();
        if self.last.is_none() {
            self.f0 = f.clone();
        }
        let sq: Vec<f64> = f.iter().zip(&self.f0).map(|(a, b)| (a - b) * (a - b)).collect();
        if let Some((t, q)) = &self.last
            && s.t_us > self.t0
        {
            let dt = s.t_us - t.max(self.t0);
            for c in 0..sq.len() {
                self.sums[c] += 0.5 * (q[c] + sq[c]) * dt;
            }
            self.span += dt;
        }
        self.last = Some((s.t_us, sq));
        Flow::Continue
    }
}

#[test]
fn above_the_cutoff_a_driven_wall_excites_an_evanescent_wave() {
    // A precompressed chain of equal spheres is, for small amplitudes, the
    // monatomic lattice ω(κ) = 2 √(K2/m) |sin(κa/2)|, K2 = n k δ0^{n−1}.
    // Above the cutoff ω_c = 2 √(K2/m) a wall driven at ω excites a wave
    // that decays by e^{−κa} per grain, cosh(κa/2) = ω/ω_c; below it the
    // chain transmits. A light drag lets the start-up transient die out.
    let n = 16;
    let base = |f_khz: f64| {
        scene(&format!(
            "[chain]\nkind = \"monodisperse\"\ngrains = {n}\n[load]\nforce_kn = 0.5\n\
             [dissipation]\ndrag = 20.0\n\
             [left.motion]\nkind = \"sine\"\namplitude_mm = 1e-6\nfrequency_khz = {f_khz}\n"
        ))
    };
    let model = Model::new(base(10.0).build().unwrap()).unwrap();
    let (k, d0) = (model.table().k()[1], model.static_overlap_mm()[1]);
    let m = model.chain().mass_mg()[0];
    let k2 = 1.5 * k * d0.sqrt();
    let f_c = 2.0 * (k2 / m).sqrt() / (2.0 * std::f64::consts::PI) * 1e3; // kHz
    let rms = |f_khz: f64| {
        let model = Model::new(base(f_khz).build().unwrap()).unwrap();
        let mut obs = Rms {
            t0: 1500.0,
            f0: vec![0.0; n + 1],
            sums: vec![0.0; n + 1],
            last: None,
            span: 0.0,
        };
        run_method(&model, rk45(1e-10), 1600.0, &mut obs).unwrap();
        obs.sums.iter().map(|s| (s / obs.span).sqrt()).collect::<Vec<f64>>()
    };
    let above = rms(1.4 * f_c);
    let decay = 2.0 * 1.4f64.acosh();
    for c in 1..5 {
        let measured = (above[c] / above[c + 1]).ln();
        assert!(
            (measured - decay).abs() < 0.03 * decay,
            "contact {c}: κa = {measured}, lattice {decay}"
        );
    }
    // (Far down the chain a floor of ~1e-5 remains: the Hertz law's
    // rectified, zero-frequency part, which propagates.)
    assert!(above[n] < 1e-4 * above[0], "{above:?}");
    let below = rms(0.5 * f_c);
    assert!(below[n] > 0.1 * below[0], "below the cutoff: {below:?}");
}

fn driven_mix(omega: f64) -> String {
    format!(
        "omega = {omega}\n[chain]\nkind = \"tapered\"\ngrains = 12\ntaper = 0.05\n\
         [load]\nforce_kn = 0.02\n[dissipation]\nmodel = \"viscous\"\ngamma = 0.3\ndrag = 0.5\n\
         [left.motion]\nkind = \"pulse\"\namplitude_mm = 2e-4\nduration_us = 15.0\n\
         [right.motion]\nkind = \"ramp\"\namplitude_mm = -5e-5\nduration_us = 30.0\n\
         [[force]]\ngrain = 5\nkind = \"step\"\namplitude_kn = 0.05\nstart_us = 4.0\nduration_us = 10.0\n\
         [[force]]\ngrain = 9\nkind = \"table\"\nt_us = [2.0, 6.0, 12.0]\nf_kn = [0.0, -0.04, 0.0]\n"
    )
}

#[test]
fn the_energy_ledger_balances_and_both_integrators_agree_on_it() {
    // Two moving walls, a step force and a table force on a precompressed
    // chain with dashpots and drag, with and without ω. Measured here
    // (2-core EPYC): residuals ≤ 5e-11 J of 2.5e-4 J; RK45 against Verlet
    // 3e-7 on the work, 1e-5 on the dashpot's loss at ω = 0, 5e-5 on the
    // work at ω = 0.1 (Verlet is first order where contacts slide).
    for (omega, agree) in [(0.0, 2e-5), (0.1, 1e-4)] {
        let mut ledgers = Vec::new();
        for method in [rk45(1e-10), Method::Verlet { dt_us: None }] {
            let cfg = RunConfig {
                method,
                t_end_us: 120.0,
                until: hertzchain_study::Until::TEnd,
                energy: true,
                ..RunConfig::default()
            };
            let o = run(&scene(&driven_mix(omega)), &cfg).unwrap();
            assert!(o.t_n.value.is_none(), "a chain at rest reports no ratios");
            let e = o.energy.unwrap();
            let l = e.ledger;
            let lossy = omega == 0.0 || l.dissipated_omega_j > 0.0;
            assert!(
                lossy && l.work_in_j > 0.0 && l.dissipated_dashpot_j > 0.0 && l.dissipated_drag_j > 0.0,
                "{l:?}"
            );
            let scale = e.energy_initial_j + l.work_in_j;
            assert!(
                l.balance_residual_j.abs() < 1e-6 * scale,
                "{method:?}: {l:?}, scale {scale}"
            );
            ledgers.push(l);
        }
        let (a, b) = (ledgers[0], ledgers[1]);
        for (x, y, what) in [
            (a.work_in_j, b.work_in_j, "work"),
            (a.dissipated_omega_j, b.dissipated_omega_j, "ω loss"),
            (a.dissipated_dashpot_j, b.dissipated_dashpot_j, "dashpot loss"),
            (a.dissipated_drag_j, b.dissipated_drag_j, "drag loss"),
        ] {
            assert!(
                x == y || rel(x, y) < agree,
                "ω = {omega}, {what}: rk45 {x} vs verlet {y}"
            );
        }
    }
}

#[test]
fn rk45_and_verlet_agree_on_a_struck_and_pushed_chain() {
    // An impulse plus a force pulse on grain 1: T_in is the initial
    // kinetic energy plus the pulse's work.
    let text = "omega = 0.05\n[chain]\nkind = \"tapered\"\ngrains = 20\ntaper = 0.1\n\
                [[force]]\ngrain = 1\nkind = \"half-sine\"\namplitude_kn = 2.0\nduration_us = 10.0\n\
                [impulse]\nvelocity_mm_per_us = 0.001\n";
    let out = |method| {
        run(
            &scene(text),
            &RunConfig {
                method,
                ..RunConfig::default()
            },
        )
        .unwrap()
    };
    let (a, b) = (out(rk45(1e-12)), out(Method::Verlet { dt_us: None }));
    let ke0 = 0.5 * scene(text).build().unwrap().mass_mg()[0] * 1e-6;
    assert!(a.t_in_j > 10.0 * ke0, "the pulse's work counts into T_in: {}", a.t_in_j);
    assert!(rel(a.t_in_j, b.t_in_j) < 1e-6, "T_in {} vs {}", a.t_in_j, b.t_in_j);
    assert!(
        rel(a.t_n.value.unwrap(), b.t_n.value.unwrap()) < 1e-6,
        "T_N {:?} vs {:?}",
        a.t_n.value,
        b.t_n.value
    );
    assert!(
        rel(a.f_n.value.unwrap(), b.f_n.value.unwrap()) < 1e-6,
        "F_N {:?} vs {:?}",
        a.f_n.value,
        b.f_n.value
    );
}

#[test]
fn a_sine_driven_run_reports_its_transmission_with_either_integrator() {
    let text = "[chain]\nkind = \"monodisperse\"\ngrains = 10\n[load]\nforce_kn = 0.5\n\
                [left.motion]\nkind = \"sine\"\namplitude_mm = 1e-5\nfrequency_khz = 20.0\n\
                [run]\nt_end_us = 300.0\n";
    let s = Scene::parse(text).unwrap();
    let mut got = Vec::new();
    for method in [rk45(1e-11), Method::Verlet { dt_us: None }] {
        let cfg = RunConfig {
            method,
            ..s.run.to_config(None, false).unwrap()
        };
        let o = run(&s.chain, &cfg).unwrap();
        // "auto" runs a sine drive to t_end, and the cost estimate's
        // note says so (it said "it stops at its first peaks").
        assert_eq!(o.stop_reason, hertzchain_study::Stop::TEnd);
        assert!(!hertzchain_study::stops_at_first_peaks(&s.chain, &cfg).unwrap());
        let t = o.transmission.unwrap();
        assert!((t.window_us - 150.0).abs() < 0.02, "{t:?}");
        got.push(t.ratio.unwrap());
    }
    assert!(rel(got[0], got[1]) < 1e-4, "{got:?}");
    // RK45's default converges on it: the mean squares are Simpson's rule
    // on its dense output from exactly the window's start, and its error
    // norm is sized by the motion about the load, not by the static
    // overlap (0.9967697 at rtol 1e-9 against 0.9967674 at 1e-13, 2.3e-6
    // apart, from a trapezoid over its steps and a norm sized by δ0).
    // Verlet at dt = 1e-3 µs is the independent reference (6e-10 from
    // its dt → 0 limit).
    let ratio_of = |method: Method| {
        let cfg = RunConfig {
            method,
            ..s.run.to_config(None, false).unwrap()
        };
        run(&s.chain, &cfg).unwrap().transmission.unwrap().ratio.unwrap()
    };
    let default = ratio_of(Method::Rk45(Rk45Settings::default()));
    let tight = ratio_of(rk45(1e-12));
    let verlet = ratio_of(Method::Verlet { dt_us: Some(1e-3) });
    assert!(rel(default, tight) < 1e-8, "{default} vs {tight}");
    assert!(rel(verlet, tight) < 1e-8, "{verlet} vs {tight}");
    // A struck chain does stop at its first peaks, as predicted.
    let struck = ChainSpec::doney_sen_tapered(10, 0.05, 0.05);
    let cfg = RunConfig::default();
    assert!(hertzchain_study::stops_at_first_peaks(&struck, &cfg).unwrap());
    assert_eq!(
        run(&struck, &cfg).unwrap().stop_reason,
        hertzchain_study::Stop::FirstPeaks
    );
}

#[test]
fn bad_drives_are_refused_with_the_key_and_the_reason() {
    let base = "[chain]\nkind = \"monodisperse\"\ngrains = 3\n";
    let err = |extra: &str| -> String {
        match Scene::parse(&format!("{base}{extra}")) {
            Err(e) => e.to_string(),
            Ok(s) => match s.chain.build() {
                Err(e) => e.to_string(),
                Ok(c) => format!("accepted {:?}", c.drive()),
            },
        }
    };
    let e = err("[left]\nkind = \"free\"\n[left.motion]\nkind = \"ramp\"\namplitude_mm = 1e-3\nduration_us = 1.0\n");
    assert!(e.contains("free end cannot be moved"), "{e}");
    let e = err("[[force]]\ngrain = 4\nkind = \"step\"\namplitude_kn = 1.0\n");
    assert!(e.contains("force[1] grain") && e.contains("has 3"), "{e}");
    let e = err("[right.motion]\nkind = \"table\"\nt_us = [0.0, 2.0, 1.0]\nu_mm = [0.0, 1e-3, 0.0]\n");
    assert!(e.contains("right.motion t_us[2]"), "{e}");
    let e = err("[right.motion]\nkind = \"sine\"\namplitude_mm = 1e-3\nfrequency_khz = -1.0\n");
    assert!(e.contains("right.motion frequency_khz"), "{e}");
    let e = err("[[force]]\ngrain = 1\nkind = \"half-sine\"\namplitude_kn = 1.0\nduration_us = 1.0\nwidth = 2\n");
    assert!(e.contains("width"), "{e}");
}

#[test]
fn t_in_under_a_drive_still_acting_does_not_depend_on_when_the_run_stops() {
    // A step force that never ends: T_in = KE0 + W was taken at the end of
    // the run, so T_N was 0.27481314 (RK45 default), 0.27482231 (rtol
    // 1e-12), 0.27482359 (Verlet) and 0.27300120 (run to 60 µs). T_in is
    // now the work up to T_out's peak, interpolated to its time.
    let text = "[chain]\nkind = \"tapered\"\ngrains = 8\ntaper = 0.05\n\
                [[force]]\ngrain = 1\nkind = \"step\"\namplitude_kn = 0.05\n\
                [impulse]\nvelocity_mm_per_us = 0.01\n";
    let s = Scene::parse(text).unwrap();
    let at = |method: Method, until: hertzchain_study::Until, t_end_us: f64| {
        let cfg = RunConfig {
            method,
            until,
            t_end_us,
            ..s.run.to_config(None, false).unwrap()
        };
        run(&s.chain, &cfg).unwrap()
    };
    use hertzchain_study::Until;
    let reference = at(rk45(1e-12), Until::Auto, 1000.0);
    let runs = [
        (
            "rk45 default",
            at(Method::Rk45(Rk45Settings::default()), Until::Auto, 1000.0),
            1e-7,
        ),
        (
            "rk45 to 60 µs",
            at(Method::Rk45(Rk45Settings::default()), Until::TEnd, 60.0),
            1e-7,
        ),
        (
            "verlet dt 1e-4",
            at(Method::Verlet { dt_us: Some(1e-4) }, Until::Auto, 1000.0),
            1e-7,
        ),
        // (Verlet's default step: its own error on T_out, ~4e-7.)
        (
            "verlet default",
            at(Method::Verlet { dt_us: None }, Until::Auto, 1000.0),
            1e-6,
        ),
        (
            "verlet to 60 µs",
            at(Method::Verlet { dt_us: None }, Until::TEnd, 60.0),
            1e-6,
        ),
    ];
    let t_n = |o: &hertzchain_study::RunOutcome| o.t_n.value.unwrap();
    for (name, o, tol) in &runs {
        assert!(
            rel(o.t_in_j, reference.t_in_j) < 1e-7,
            "{name}: T_in {} vs {}",
            o.t_in_j,
            reference.t_in_j
        );
        assert!(
            rel(t_n(o), t_n(&reference)) < *tol,
            "{name}: T_N {} vs {}",
            t_n(o),
            t_n(&reference)
        );
    }
    // T_in includes the work done by the time of the peak.
    assert!(reference.t_in_j > s.chain.build().unwrap().initial_kinetic_energy_j());
}

#[test]
fn a_drive_that_presses_grains_through_each_other_ends_in_an_error_naming_it() {
    // A 60 mm ramp into five 5 mm grains between walls exited 0 with
    // overlaps of 12 mm, forces of 2e4 kN and E_final 4.2e5 J; a 1e6 kN
    // step force likewise.
    let base = "[chain]\nkind = \"monodisperse\"\ngrains = 5\n[run]\nt_end_us = 100.0\n";
    // The 60 mm ramp is refused before the run: the chain between the
    // walls takes 30 mm within the law's range (six contacts of limit
    // 5 mm), so some contact must pass its limit by t = 50 µs.
    let s = Scene::parse(&format!(
        "{base}[left.motion]\nkind = \"ramp\"\namplitude_mm = 60.0\nduration_us = 50.0\n"
    ))
    .unwrap();
    for method in [Method::Rk45(Rk45Settings::default()), Method::Verlet { dt_us: None }] {
        let cfg = RunConfig {
            method,
            ..s.run.to_config(None, false).unwrap()
        };
        match run(&s.chain, &cfg) {
            Err(e @ hertzchain_study::Error::DriveCertainlyOutOfRange { .. }) => {
                let text = e.to_string();
                assert!(text.contains("left.motion (ramp)") && text.contains("60 mm"), "{text}");
                assert!(text.contains("t = 50 µs") && text.contains("(30 mm"), "{text}");
            }
            other => panic!("{method:?}: {other:?}"),
        }
    }
    // A faster ramp within that total presses the first contact past its
    // limit before the others take their share: stopped where it crosses.
    let ramp = "[left.motion]\nkind = \"ramp\"\namplitude_mm = 25.0\nduration_us = 5.0\n";
    let force = "[[force]]\ngrain = 1\nkind = \"step\"\namplitude_kn = 1e6\n";
    for (drive, key) in [
        (ramp, "left.motion (ramp)"),
        (force, "[[force]] no. 1 (step on grain 1)"),
    ] {
        let s = Scene::parse(&format!("{base}{drive}")).unwrap();
        for method in [Method::Rk45(Rk45Settings::default()), Method::Verlet { dt_us: None }] {
            let cfg = RunConfig {
                method,
                energy: true,
                ..s.run.to_config(None, false).unwrap()
            };
            match run(&s.chain, &cfg) {
                Err(hertzchain_study::Error::DriveOutOfRange {
                    drive,
                    t_us,
                    overlap_mm,
                    limit_mm,
                    ..
                }) => {
                    assert_eq!(drive, key);
                    assert_eq!(limit_mm, 5.0);
                    // Caught at the step that crossed, not after.
                    assert!(overlap_mm > limit_mm && overlap_mm < 1.2 * limit_mm, "{overlap_mm}");
                    assert!(t_us > 0.0 && t_us < 100.0, "{t_us}");
                }
                other => panic!("{drive} with {method:?}: {other:?}"),
            }
        }
    }
    // A slow piston spread over many contacts stays in range and runs.
    let piston = "[chain]\nkind = \"monodisperse\"\ngrains = 40\n[run]\nt_end_us = 400.0\n\
                  [left.motion]\nkind = \"ramp\"\namplitude_mm = 2.0\nduration_us = 400.0\n";
    let s = Scene::parse(piston).unwrap();
    for method in [Method::Rk45(Rk45Settings::default()), Method::Verlet { dt_us: None }] {
        let cfg = RunConfig {
            method,
            ..s.run.to_config(None, false).unwrap()
        };
        let out = run(&s.chain, &cfg).unwrap();
        assert_eq!(out.stop_reason, hertzchain_study::Stop::TEnd);
        assert!(out.stopped_at_us > 399.9, "{}", out.stopped_at_us);
    }
}

#[test]
fn a_walls_work_across_the_corners_of_its_motion_is_second_order_in_verlets_step() {
    // A table motion (corners at 3, 6 and 12 µs): the trapezoid rule on the
    // power at the step ends took one of the wall's two velocities for the
    // whole step at each corner, so Verlet's work_in_j was 0.7 % high at
    // its default step and the ledger's residual halved with dt (1.4e-7,
    // 6.9e-8 J at dt = 5e-3, 2.5e-3 µs, where the corners fall on step ends).
    let text = "[chain]\nkind = \"monodisperse\"\ngrains = 10\n\
                [left.motion]\nkind = \"table\"\nt_us = [0.0, 3.0, 6.0, 12.0]\nu_mm = [0.0, 2e-3, 2e-3, 0.0]\n\
                [run]\nt_end_us = 60.0\n";
    let s = Scene::parse(text).unwrap();
    let ledger = |method: Method| {
        let cfg = RunConfig {
            method,
            energy: true,
            ..s.run.to_config(None, false).unwrap()
        };
        run(&s.chain, &cfg).unwrap().energy.unwrap().ledger
    };
    let reference = ledger(rk45(1e-12));
    assert!(reference.balance_residual_j.abs() < 1e-12, "{reference:?}");
    let default = ledger(Method::Verlet { dt_us: None });
    assert!(
        rel(default.work_in_j, reference.work_in_j) < 2e-5,
        "{default:?} vs {reference:?}"
    );
    let coarse = ledger(Method::Verlet { dt_us: Some(5e-3) });
    let fine = ledger(Method::Verlet { dt_us: Some(2.5e-3) });
    let order = (coarse.balance_residual_j / fine.balance_residual_j).abs().log2();
    assert!(order > 1.7, "order {order}: {coarse:?} {fine:?}");
    assert!(coarse.balance_residual_j.abs() < 1e-10, "{coarse:?}");
    assert!(rel(fine.work_in_j, reference.work_in_j) < 1e-6, "{fine:?}");
}
