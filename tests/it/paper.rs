//! Doney & Sen (2005)'s stated numbers, at the paper's stated precision.

use hertzchain_contact::Model;
use hertzchain_core::ChainSpec;
use hertzchain_integrate::{Flow, Observer, StepView, TimeScales, Verlet};
use hertzchain_study::peak::{FirstMax, Sample};
use hertzchain_study::{RunConfig, run};

fn ratios(n: usize, q: f64, omega: f64) -> hertzchain_study::RunOutcome {
    run(&ChainSpec::doney_sen_tapered(n, q, omega), &RunConfig::default()).unwrap()
}

#[test]
fn monodisperse_t_n_is_eq17_a() {
    // Eq. (17): A = 0.35544 = T_N(N = 20, q = ω = 0); Sec. II.B: "≈ 0.35".
    let t = ratios(20, 0.0, 0.0).t_n.value.unwrap();
    assert!((t - 0.35544).abs() < 5e-4, "T_N = {t}");
}

#[test]
fn eighty_percent_of_the_force_absorbed() {
    // Sec. II.B: "~80% of the input force can be absorbed by a TC with
    // N = 20, q = 0.10 and ω = 0.04".
    let f = ratios(20, 0.1, 0.04).f_n.value.unwrap();
    assert!((f - 0.2).abs() < 0.02, "F_N = {f}");
}

#[test]
fn first_arrival_at_35_us() {
    // Appendix: for N = 20, q = 0.1 (Fig. 3, ω = 0.05) the initial arrival
    // at the last grain is at about 35 µs.
    let t = ratios(20, 0.1, 0.05).t_n.time_us.unwrap();
    assert!((t - 35.0).abs() < 1.0, "first arrival at {t} µs");
}

/// First kinetic-energy peak of one grain and the largest total stored
/// energy inside a time window.
struct GrainWatch {
    grain: usize,
    mass: f64,
    ke: FirstMax,
    window_us: (f64, f64),
    pe_max: (f64, f64),
}

impl Observer for GrainWatch {
    fn observe(&mut self, s: &StepView<'_>) -> Flow {
        let v = s.velocity_mm_per_us(self.grain);
        let a = s.acceleration(self.grain);
        self.ke.push(Sample {
            t: s.t_us,
            y: v.abs(),
            dy: if v < 0.0 { -a } else { a },
        });
        if s.t_us >= self.window_us.0 && s.t_us <= self.window_us.1 {
            // The step (~0.009 µs) resolves the maximum's time far below 1 µs.
            let pe = s.potential_energy_j();
            if pe > self.pe_max.1 {
                self.pe_max = (s.t_us, pe);
            }
        }
        if self.ke.done() && s.t_us > self.window_us.1 {
            Flow::Stop
        } else {
            Flow::Continue
        }
    }
}

#[test]
fn monodisperse_wave_timing_fig4() {
    // Sec. II.A, Fig. 4(a)–(c): N = 15, q = 0, ω = 0.05; grain 13's kinetic
    // energy peaks at 62.5 µs, and at ≈ 77 µs nearly all the energy is
    // briefly stored as elastic potential energy.
    let chain = ChainSpec::doney_sen_tapered(15, 0.0, 0.05).build().unwrap();
    let model = Model::new(chain.clone()).unwrap();
    let dt = TimeScales::new(&model).unwrap().default_dt_us();
    let t_in = chain.initial_kinetic_energy_j();
    let mut w = GrainWatch {
        grain: 12,
        mass: chain.mass_mg()[12],
        ke: FirstMax::new((2e-9 * t_in / chain.mass_mg()[12]).sqrt()),
        window_us: (40.0, 120.0),
        pe_max: (0.0, 0.0),
    };
    Verlet::new(&model, dt).unwrap().run(200.0, &mut w).unwrap();
    let ke = w.ke.peak().unwrap();
    assert!((ke.t_us - 62.5).abs() < 1.0, "grain 13 peaks at {} µs", ke.t_us);
    assert!(0.5 * w.mass * ke.value * ke.value > 0.3 * t_in);
    let (t_pe, pe) = w.pe_max;
    assert!((t_pe - 77.0).abs() < 2.0, "stored energy peaks at {t_pe} µs");
    // "Nearly all the energy": with ω = 0.05 some has been lost on the way.
    assert!(pe > 0.5 * t_in, "stored energy at its peak: {pe} of {t_in} J");
}

/// Hertz T_N (ω = 0) over a grid, beside Eq. (12).
fn hertz_and_hard_sphere(ns: &[usize], qs: &[f64]) -> Vec<(usize, f64, f64, f64)> {
    let mut rows = Vec::new();
    for &n in ns {
        for &q in qs {
            let hertz = ratios(n, q, 0.0).t_n.value.unwrap();
            let hard = hertzchain_hardsphere::eq12(n, q).unwrap();
            rows.push((n, q, hertz, hard));
        }
    }
    rows
}

#[test]
fn hard_sphere_estimate_against_hertz_dynamics() {
    // Sec. III and V: the hard-sphere estimate describes the Hertz T_N "apart
    // from a normalization constant", and the differences grow with q and N.
    let (ns, qs) = ([5, 10, 15, 20], [0.0, 0.02, 0.04, 0.06, 0.08, 0.1]);
    let rows = hertz_and_hard_sphere(&ns, &qs);
    let ratio = |n: usize, q: f64| {
        let r = rows.iter().find(|r| r.0 == n && r.1 == q).unwrap();
        r.2 / r.3
    };
    // The constant at q = 0 is the monodisperse Hertz T_N, ≈ 0.355 for N ≥ 10.
    for n in [10, 15, 20] {
        assert!((ratio(n, 0.0) - 0.3555).abs() < 0.002, "N = {n}: {}", ratio(n, 0.0));
    }
    // It is not one constant: the ratio falls with q at every N, and with N
    // at every q ≥ 0.04 (compressive effects the hard spheres leave out).
    for n in ns {
        for w in qs.windows(2) {
            assert!(ratio(n, w[1]) < ratio(n, w[0]), "N = {n}, q = {} → {}", w[0], w[1]);
        }
    }
    for q in [0.04, 0.06, 0.08, 0.1] {
        for w in ns.windows(2) {
            assert!(ratio(w[1], q) < ratio(w[0], q), "q = {q}, N = {} → {}", w[0], w[1]);
        }
    }
    // At N = 20, q = 0.1 the Hertz chain passes on 3.5× less than the scaled
    // hard-sphere estimate (measured 0.103 vs 0.355).
    assert!(ratio(20, 0.1) < 0.5 * ratio(20, 0.0));

    // Both share the paper's qualitative laws. Gaussian in q: at N = 20,
    // ln(T_N(q)/T_N(0)) / q² is constant to ±15 % over 0.04 ≤ q ≤ 0.1.
    let t = |n: usize, q: f64| rows.iter().find(|r| r.0 == n && r.1 == q).unwrap().2;
    let curv: Vec<f64> = [0.04, 0.06, 0.08, 0.1]
        .iter()
        .map(|&q| (t(20, q) / t(20, 0.0)).ln() / (q * q))
        .collect();
    let mean = curv.iter().sum::<f64>() / curv.len() as f64;
    assert!(mean < 0.0);
    for c in &curv {
        assert!((c / mean - 1.0).abs() < 0.15, "ln T_N / q² = {curv:?}");
    }
    // Exponential in N: at q = 0.1, ln T_N falls by similar steps per 5 grains.
    let steps: Vec<f64> = ns.windows(2).map(|w| (t(w[1], 0.1) / t(w[0], 0.1)).ln()).collect();
    for s in &steps {
        assert!(*s < 0.0);
    }
    let (lo, hi) = steps
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &s| (a.min(-s), b.max(-s)));
    assert!(hi / lo < 1.5, "log-decrements per 5 grains: {steps:?}");
}
