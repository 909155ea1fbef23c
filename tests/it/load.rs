//! Precompressed chains (`[load]`): the static equilibrium, rest, the
//! long-wave sound speed, and the two integrators against each other.

use hertzchain_contact::Model;
use hertzchain_core::{ChainSpec, Initial, Load, Material};
use hertzchain_integrate::{Flow, Method, Observer, Rk45Settings, StepView, run_method};
use hertzchain_study::{RunConfig, run};
use hertzchain_tests::rel;

/// Records the largest |v| of every grain, and each watched grain's first
/// velocity maximum above half its largest value (after the run).
struct Track {
    watch: Vec<usize>,
    samples: Vec<(f64, Vec<f64>)>,
    vmax: f64,
}

impl Observer for Track {
    fn observe(&mut self, s: &StepView<'_>) -> Flow {
        let n = s.grains();
        for i in 0..n {
            self.vmax = self.vmax.max(s.velocity_mm_per_us(i).abs());
        }
        if !self.watch.is_empty() {
            self.samples
                .push((s.t_us, self.watch.iter().map(|&g| s.velocity_mm_per_us(g)).collect()));
        }
        Flow::Continue
    }
}

fn loaded(load: Load, v0: f64) -> ChainSpec {
    let steel = Material::from_moduli(7.8, 200.0, 0.3).unwrap();
    let mut spec = ChainSpec::doney_sen_tapered(10, 0.1, 0.0);
    let mut mats = vec![Material::silicon_carbide(); 10];
    mats[3] = steel;
    mats[7] = steel;
    spec.grain_materials = Some(mats);
    spec.initial = Initial::Struck { velocity_mm_per_us: v0 };
    spec.load = Some(load);
    spec
}

#[test]
fn equilibrium_is_exact_and_a_loaded_chain_left_alone_stays_at_rest() {
    for load in [
        Load::Force { force_kn: 0.05 },
        Load::RightWallDisplacement { displacement_mm: 0.01 },
    ] {
        let model = Model::new(loaded(load, 0.0).build().unwrap()).unwrap();
        let (t, d0) = (model.table(), model.static_overlap_mm());
        let f0 = model.static_force_kn();
        // Every contact carries F0 (mixed SiC/steel grains and walls: each
        // its own k), to rounding.
        for c in 0..t.len() {
            assert!(rel(t.law().force(t.k()[c], d0[c]), f0) < 4e-16, "contact {c}");
        }
        if let Load::RightWallDisplacement { displacement_mm } = load {
            assert!(rel(d0.iter().sum::<f64>(), displacement_mm) < 1e-14);
        } else {
            assert_eq!(f0, 0.05);
        }
        // Left alone it stays at rest for 500 µs: Verlet to rounding (|v|
        // below 1e-12 of the paper's 0.01 mm/µs); RK45 to its tolerance
        // (its displacement error, atol × δ0, moves the small grains: |v|
        // ∝ rtol, 1.6e-10, 1.6e-12, 1.7e-14 mm/µs at rtol 1e-9, 1e-11, 1e-13
        // on the SiC chain), here below 1e3 rtol of the speed the stored
        // energy would give the chain's mass.
        let v_load = (2.0 * model.initial_potential_j() / model.chain().mass_mg().iter().sum::<f64>()).sqrt();
        for (method, bound) in [
            (Method::Verlet { dt_us: None }, 1e-14),
            (
                Method::Rk45(Rk45Settings::default()),
                1e3 * Rk45Settings::DEFAULT_RTOL * v_load,
            ),
        ] {
            let mut track = Track {
                watch: vec![],
                samples: vec![],
                vmax: 0.0,
            };
            run_method(&model, method, 500.0, &mut track).unwrap();
            assert!(
                track.vmax < bound,
                "{load:?} {method:?}: |v| up to {:e} (bound {bound:e})",
                track.vmax
            );
        }
    }
}

#[test]
fn a_small_pulse_on_a_precompressed_chain_travels_at_the_long_wave_speed() {
    // 100 equal SiC spheres (R = 5 mm) under F0 = 1 kN, struck at 1e-6
    // mm/µs (dynamic overlaps ~1e-5 of δ0: the linear regime). Long-wave
    // sound speed c0 = a √(K2/m), K2 = n k δ0^{n−1}, a = 2R − δ0. The pulse
    // peak lags the sound front by a term ∝ j^{1/3} (the Airy asymptotics
    // of the lattice's Bessel-function response), so the speed is fitted
    // from three grains as t_j = j a / c + C j^{1/3}.
    let mut spec = ChainSpec::doney_sen_monodisperse(100, 0.0);
    spec.initial = Initial::Struck {
        velocity_mm_per_us: 1e-6,
    };
    spec.load = Some(Load::Force { force_kn: 1.0 });
    let model = Model::new(spec.build().unwrap()).unwrap();
    let k = model.table().k()[50];
    let d0 = model.static_overlap_mm()[50];
    let m = model.chain().mass_mg()[50];
    let a = 2.0 * 5.0 - d0;
    let c0 = a * (1.5 * k * d0.sqrt() / m).sqrt();
    let watch = [19usize, 39, 79];
    let mut track = Track {
        watch: watch.to_vec(),
        samples: vec![],
        vmax: 0.0,
    };
    let settings = Rk45Settings {
        sample_us: Some(0.01),
        ..Rk45Settings::default()
    };
    run_method(&model, Method::Rk45(settings), 400.0, &mut track).unwrap();
    let first_peak = |w: usize| {
        let top = track.samples.iter().map(|s| s.1[w]).fold(0.0f64, f64::max);
        let s = &track.samples;
        (1..s.len() - 1)
            .find(|&i| s[i].1[w] > 0.5 * top && s[i].1[w] >= s[i - 1].1[w] && s[i].1[w] >= s[i + 1].1[w])
            .map(|i| s[i].0)
            .unwrap()
    };
    let t: Vec<f64> = (0..3).map(first_peak).collect();
    let j: Vec<f64> = watch.iter().map(|&g| (g + 1) as f64).collect();
    // Solve t2 − t1 = (j2 − j1) x + C (j2^{1/3} − j1^{1/3}), likewise 3 − 2.
    let (p1, q1, r1) = (j[1] - j[0], j[1].cbrt() - j[0].cbrt(), t[1] - t[0]);
    let (p2, q2, r2) = (j[2] - j[1], j[2].cbrt() - j[1].cbrt(), t[2] - t[1]);
    let x = (r1 * q2 - r2 * q1) / (p1 * q2 - p2 * q1);
    let c = a / x;
    assert!(
        rel(c, c0) < 0.01,
        "fitted speed {c} mm/µs, c0 = {c0} mm/µs (peaks at {t:?} µs)"
    );
    // Without the precompression the same pulse is a solitary wave of a
    // sonic vacuum, far slower at this amplitude: the load sets the speed.
    assert!(c0 > 2.0);
}

#[test]
fn rk45_and_verlet_agree_on_a_precompressed_chain() {
    // N = 20, q = 0.1, F0 = 0.05 kN with a 10 m/s impulse, ω = 0; ratios
    // of the dynamic forces F(δ) − F0. (With ω > 0 every reversal of a
    // loaded contact drops its force by ω F0, so the linear precursor that
    // runs ahead of the pulse makes the first peaks ill-posed: not tested.)
    for omega in [0.0] {
        let mut spec = ChainSpec::doney_sen_tapered(20, 0.1, omega);
        spec.load = Some(Load::Force { force_kn: 0.05 });
        let with = |method| {
            run(
                &spec,
                &RunConfig {
                    method,
                    ..RunConfig::default()
                },
            )
            .unwrap()
        };
        let r = with(Method::Rk45(Rk45Settings::with_rtol(1e-12)));
        let v = with(Method::Verlet { dt_us: Some(1e-3) });
        for (name, a, b) in [("T_N", r.t_n.value, v.t_n.value), ("F_N", r.f_n.value, v.f_n.value)] {
            assert!(rel(a.unwrap(), b.unwrap()) < 1e-6, "ω = {omega}: {name} {a:?} vs {b:?}");
        }
        // The load changes the answer (else the test shows nothing).
        let free = run(&ChainSpec::doney_sen_tapered(20, 0.1, omega), &RunConfig::default()).unwrap();
        assert!(rel(free.t_n.value.unwrap(), r.t_n.value.unwrap()) > 1e-2);
    }
}

#[test]
fn loads_the_chain_cannot_hold_are_refused() {
    let mut spec = ChainSpec::doney_sen_tapered(5, 0.1, 0.0);
    for (load, right_free, gaps) in [
        (Load::Force { force_kn: -1.0 }, false, false),
        (Load::Force { force_kn: f64::NAN }, false, false),
        (Load::Force { force_kn: 0.05 }, true, false),
        (Load::Force { force_kn: 0.05 }, false, true),
        (Load::Force { force_kn: 1e6 }, false, false),
        (Load::RightWallDisplacement { displacement_mm: 0.0 }, false, false),
    ] {
        spec.load = Some(load);
        spec.right = if right_free {
            hertzchain_core::End::Free
        } else {
            hertzchain_core::End::sic_wall()
        };
        spec.gaps_mm = gaps.then(|| vec![0.0, 1e-3, 0.0, 0.0, 0.0, 0.0]);
        let built = spec
            .build()
            .map_err(|e| e.to_string())
            .and_then(|c| Model::new(c).map_err(|e| e.to_string()));
        let e = built.expect_err(&format!("{load:?} accepted"));
        assert!(e.contains("load") || e.contains("static force"), "{e}");
    }
}

fn column(g: f64, v0: f64) -> ChainSpec {
    // Ten equal SiC spheres (R = 5 mm) resting on the wall g points to, the
    // other end free.
    let mut spec = ChainSpec::doney_sen_monodisperse(10, 0.0);
    if g > 0.0 {
        spec.left = hertzchain_core::End::Free;
    } else {
        spec.right = hertzchain_core::End::Free;
    }
    spec.body_force = Some(hertzchain_core::BodyForce {
        acceleration_mm_per_us2: g,
    });
    spec.initial = Initial::Struck { velocity_mm_per_us: v0 };
    spec
}

#[test]
fn a_column_under_gravity_rests_at_its_static_overlaps() {
    // The j-th contact from the top carries the weight of the j grains
    // above it: δ_j = (j m g / k_j)^{2/3}, k_j that contact's stiffness (the
    // last one is the floor). Both directions of g.
    for g in [1e-4, -1e-4] {
        let model = Model::new(column(g, 0.0).build().unwrap()).unwrap();
        let (t, d0) = (model.table(), model.static_overlap_mm());
        let m = model.chain().mass_mg()[0];
        let n = model.chain().len();
        for j in 1..=n {
            // Contact j from the top: c = j counted from the left for g > 0,
            // c = N − j for g < 0.
            let c = if g > 0.0 { j } else { n - j };
            let want = (j as f64 * m * g.abs() / t.k()[c]).powf(2.0 / 3.0);
            assert!(rel(d0[c], want) < 1e-14, "g = {g}, contact {c}: {} vs {want}", d0[c]);
        }
        let top = if g > 0.0 { 0 } else { n };
        assert_eq!(d0[top], 0.0, "the free top has no contact");
        let v_load = (2.0 * model.initial_potential_j() / model.chain().mass_mg().iter().sum::<f64>()).sqrt();
        for (method, bound) in [
            (Method::Verlet { dt_us: None }, 1e-14),
            (
                Method::Rk45(Rk45Settings::default()),
                1e3 * Rk45Settings::DEFAULT_RTOL * v_load,
            ),
        ] {
            let mut track = Track {
                watch: vec![],
                samples: vec![],
                vmax: 0.0,
            };
            run_method(&model, method, 500.0, &mut track).unwrap();
            assert!(
                track.vmax < bound,
                "g = {g}, {method:?}: |v| up to {:e} (bound {bound:e})",
                track.vmax
            );
        }
    }
}

#[test]
fn a_struck_column_conserves_energy_with_its_weight_and_both_integrators_agree() {
    // The column struck at its top at 10 m/s under g = 1e-4 mm/µs² (its
    // weight ~5 % of the pulse's force): at ω = 0 the total energy, the
    // body force's potential −g Σ m u included, is conserved to Verlet's
    // O(dt²) and RK45 and Verlet agree on T_N and F_N.
    let spec = column(1e-4, 0.01);
    let with = |method, energy| {
        run(
            &spec,
            &RunConfig {
                method,
                energy,
                until: if energy {
                    hertzchain_study::Until::TEnd
                } else {
                    hertzchain_study::Until::Auto
                },
                t_end_us: if energy { 200.0 } else { 1000.0 },
                ..RunConfig::default()
            },
        )
        .unwrap()
    };
    let e = with(Method::Verlet { dt_us: None }, true).energy.unwrap();
    let drift = e.energy_max_deviation_j / e.energy_initial_j;
    assert!(drift < 1e-6, "{e:?}");
    let r = with(Method::Rk45(Rk45Settings::with_rtol(1e-12)), false);
    let v = with(Method::Verlet { dt_us: Some(1e-3) }, false);
    for (name, a, b) in [("T_N", r.t_n.value, v.t_n.value), ("F_N", r.f_n.value, v.f_n.value)] {
        assert!(rel(a.unwrap(), b.unwrap()) < 1e-6, "{name} {a:?} vs {b:?}");
    }
    // The weight changes the answer (else the test shows nothing).
    let mut free = spec.clone();
    free.body_force = None;
    let unweighted = run(&free, &RunConfig::default()).unwrap();
    assert!(
        rel(unweighted.t_n.value.unwrap(), r.t_n.value.unwrap()) > 1e-3,
        "{:?} vs {:?}",
        unweighted.t_n.value,
        r.t_n.value
    );
}

#[test]
fn body_forces_the_chain_cannot_rest_on_are_refused() {
    for (g, wall_right) in [(1e-4, false), (-1e-4, true), (f64::NAN, true), (0.0, true)] {
        let mut spec = column(1e-4, 0.0);
        spec.body_force = Some(hertzchain_core::BodyForce {
            acceleration_mm_per_us2: g,
        });
        if !wall_right {
            spec.right = hertzchain_core::End::Free;
            spec.left = hertzchain_core::End::sic_wall();
        }
        let e = spec.build().map(|_| ()).expect_err(&format!("g = {g} accepted"));
        assert!(e.to_string().contains("body_force"), "{e}");
    }
}

#[test]
fn a_vanishing_impulse_on_a_loaded_chain_gives_no_infinite_ratio() {
    // Found by `cargo xtask fuzz` (seed 3, case 57489): 1e-23 mm/µs on a
    // chain under 0.01 kN; F(δ0 + y) − F0 rounded to 0 at the struck
    // contact and F_N came out as inf. The dynamic force now follows its
    // Taylor series where y ≪ δ0, and a ratio over a zero peak is none.
    let mut spec = ChainSpec::doney_sen_tapered(10, 0.05, 0.0);
    spec.load = Some(Load::Force { force_kn: 0.01 });
    for v0 in [1e-23, 1e-12, 1e-8] {
        spec.initial = Initial::Struck { velocity_mm_per_us: v0 };
        let o = run(
            &spec,
            &RunConfig {
                max_steps: Some(400),
                ..RunConfig::default()
            },
        )
        .unwrap();
        for x in [o.f_n.value, o.f_n_compression, o.f_in_kn, o.f_out_kn]
            .into_iter()
            .flatten()
        {
            assert!(x.is_finite(), "v0 = {v0}: {o:?}");
        }
        if let Some(f_in) = o.f_in_kn {
            assert!(f_in > 0.0, "v0 = {v0}: dynamic F_in {f_in}");
        }
    }
}

/// Records the force of two contacts at every state (dense output
/// included) and finds each one's largest value and its time, refined by
/// a parabola through the three samples around it.
struct TwoContacts {
    c: [usize; 2],
    samples: [Vec<(f64, f64)>; 2],
}

impl Observer for TwoContacts {
    fn observe(&mut self, s: &StepView<'_>) -> Flow {
        for k in 0..2 {
            let last = self.samples[k].last().map_or(f64::NEG_INFINITY, |p| p.0);
            if s.t_us > last {
                self.samples[k].push((s.t_us, s.contact_force_kn(self.c[k])));
            }
        }
        Flow::Continue
    }
}

fn peak(samples: &[(f64, f64)]) -> (f64, f64) {
    let i = (1..samples.len() - 1)
        .max_by(|&a, &b| samples[a].1.total_cmp(&samples[b].1))
        .unwrap();
    let [(t0, f0), (t1, f1), (t2, f2)] = [samples[i - 1], samples[i], samples[i + 1]];
    // The vertex of the parabola f = f1 + b (t − t1) + c (t − t1)² through
    // the three samples.
    let (h0, h2) = (t0 - t1, t2 - t1);
    let c = ((f2 - f1) / h2 - (f0 - f1) / h0) / (h2 - h0);
    let b = (f2 - f1) / h2 - c * h2;
    if c < 0.0 {
        let dt = (-b / (2.0 * c)).clamp(h0, h2);
        (t1 + dt, f1 + b * dt + c * dt * dt)
    } else {
        (t1, f1)
    }
}

#[test]
fn a_strong_pulse_on_a_precompressed_chain_travels_at_nesterenkos_speed() {
    // Nesterenko's long-wave solitary wave of a precompressed Hertz chain
    // (Dynamics of Heterogeneous Materials, 2001; Daraio et al., PRE 73,
    // 026610 (2006), Eq. 1): with f_r = F_m / F0 (the largest contact force
    // in the wave over the static one),
    // V_s = c0 (f_r^{2/3} − 1)^{−1} [(4/15)(3 + 2 f_r^{5/3} − 5 f_r^{2/3})]^{1/2},
    // c0 = a √(K2/m), K2 = (3/2) k δ0^{1/2}. The discrete chain's wave is
    // close to the continuum's (0.78 % slower at the same velocity
    // amplitude in the sonic vacuum, Chatterjee 1999; English & Pego 2005;
    // at the same force amplitude the relation shifts too): the measured
    // speed must lie within 2 % of the formula, for a moderately (f_r ≈ 7)
    // and a strongly (f_r ≈ 115) nonlinear wave. (Measured here: +0.3 % and
    // +0.9 %.)
    let (f0, r) = (0.05, 5.0);
    for v0 in [0.002, 0.02] {
        let mut spec = ChainSpec::doney_sen_monodisperse(80, 0.0);
        spec.load = Some(Load::Force { force_kn: f0 });
        spec.initial = Initial::Struck { velocity_mm_per_us: v0 };
        let model = Model::new(spec.build().unwrap()).unwrap();
        let (k, d0) = (model.table().k()[1], model.static_overlap_mm()[1]);
        let m = model.chain().mass_mg()[0];
        let c0 = 2.0 * r * (1.5 * k * d0.sqrt() / m).sqrt();
        let mut obs = TwoContacts {
            c: [40, 60],
            samples: [Vec::new(), Vec::new()],
        };
        run_method(&model, Method::Rk45(Rk45Settings::with_rtol(1e-10)), 400.0, &mut obs).unwrap();
        let (ta, fa) = peak(&obs.samples[0]);
        let (tb, fb) = peak(&obs.samples[1]);
        // A stationary wave by then: the same peak force at both contacts.
        assert!(rel(fa, fb) < 0.02, "v0 = {v0}: peak forces {fa} and {fb} kN");
        let fr = 0.5 * (fa + fb) / f0;
        let x = fr.powf(2.0 / 3.0);
        let v_theory = c0 / (x - 1.0) * (4.0 / 15.0 * (3.0 + 2.0 * fr.powf(5.0 / 3.0) - 5.0 * x)).sqrt();
        let v = 20.0 * 2.0 * r / (tb - ta);
        let ratio = v / v_theory;
        assert!(
            (0.98..=1.02).contains(&ratio),
            "v0 = {v0}: f_r = {fr:.3}, V = {v:.5} mm/µs, Nesterenko {v_theory:.5} (ratio {ratio:.5}), c0 = {c0:.5}"
        );
        assert!(v > c0, "a solitary wave is supersonic");
    }
}

#[test]
fn first_peaks_of_a_precompressed_lossy_chain_are_flagged_ill_posed() {
    // docs called them ill-posed, but nothing said so in a result: Verlet's
    // default step picks another first peak at F0 = 0.01 kN, ω = 0.05.
    let base = "[chain]\nkind = \"tapered\"\ngrains = 10\ntaper = 0.05\n[load]\nforce_kn = 0.01\n\
                [impulse]\nvelocity_mm_per_us = 0.01\n";
    let flags = |text: &str| {
        let s = hertzchain_study::scene::Scene::parse(text).unwrap();
        let o = hertzchain_study::run(&s.chain, &s.run.to_config(None, false).unwrap()).unwrap();
        (o.t_n.flag, o.f_n.flag)
    };
    use hertzchain_study::PeakFlag::IllPosed;
    assert_eq!(
        flags(&format!("omega = 0.05\n{base}")),
        (Some(IllPosed), Some(IllPosed))
    );
    // Elastic, or lossy without a load: well posed.
    assert_eq!(flags(base), (None, None));
    let struck = "omega = 0.05\n[chain]\nkind = \"tapered\"\ngrains = 10\ntaper = 0.05\n";
    assert_eq!(flags(struck), (None, None));
}
