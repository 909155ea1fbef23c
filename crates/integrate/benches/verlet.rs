//! Throughput of the integrators' steps: ns per contact update.
use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use hertzchain_contact::Model;
use hertzchain_core::ChainSpec;
use hertzchain_integrate::{Flow, Observer, Reads, Rk45, Rk45Settings, StepView, Verlet};

/// Stops after a fixed number of steps and keeps one value alive.
struct Steps(u64, f64);
impl Observer for Steps {
    fn observe(&mut self, v: &StepView<'_>) -> Flow {
        self.1 += v.velocity_mm_per_us(0);
        if v.step >= self.0 && !v.substep {
            Flow::Stop
        } else {
            Flow::Continue
        }
    }
}

/// [`Steps`] that reads only grain 0 inside RK45's steps (contacts 0 and
/// 1), as a sweep's ratio probe reads only its few contacts.
struct StepsFew(Steps);
impl Observer for StepsFew {
    fn observe(&mut self, v: &StepView<'_>) -> Flow {
        self.0.observe(v)
    }
    fn substep_reads(&self) -> Reads {
        Reads::Contacts(vec![0, 1])
    }
}

/// A tapered chain (q = 0: monodisperse) with every contact already loaded
/// (alternate grains moving towards each other), so the timing covers the
/// full force law, not only open contacts; and its default Verlet step.
fn loaded(n: usize, q: f64, omega: f64) -> (Model, f64) {
    let mut spec = ChainSpec::doney_sen_tapered(n, q, omega);
    spec.initial = hertzchain_core::Initial::Velocities {
        velocities_mm_per_us: (0..n).map(|i| if i % 2 == 0 { 0.01 } else { -0.01 }).collect(),
    };
    let model = Model::new(spec.build().unwrap()).unwrap();
    let dt = hertzchain_integrate::TimeScales::new(&model).unwrap().default_dt_us();
    (model, dt)
}

/// `steps` Verlet steps of `chain` from t = 0.
fn verlet_steps(model: &Model, dt: f64, steps: u64, full_width: bool) -> f64 {
    let mut s = Verlet::new(model, dt).unwrap();
    if full_width {
        s = s.with_full_width();
    }
    let mut obs = Steps(steps, 0.0);
    s.run(1e9, &mut obs).unwrap();
    obs.1
}

fn verlet_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("verlet_step");
    const STEPS: u64 = 2000;
    for &(n, omega) in &[(10usize, 0.0), (20, 0.0), (20, 0.05), (100, 0.0), (1000, 0.0)] {
        let (model, dt) = loaded(n, 0.0, omega);
        g.throughput(Throughput::Elements(STEPS * (n as u64 + 1)));
        g.bench_with_input(BenchmarkId::new(format!("omega{omega}"), n), &n, |b, _| {
            b.iter(|| black_box(verlet_steps(&model, dt, STEPS, false)))
        });
    }
    g.finish();
}

/// RK45 at rtol = 1e-9 on the same loaded chains: per accepted step (six
/// right-hand sides, event search and dense output to the observer).
fn rk45_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("rk45_step");
    const STEPS: u64 = 200;
    for &(n, omega) in &[(10usize, 0.0), (20, 0.0), (20, 0.05), (100, 0.0), (1000, 0.0)] {
        let (model, _) = loaded(n, 0.0, omega);
        g.throughput(Throughput::Elements(STEPS * (n as u64 + 1)));
        g.bench_with_input(BenchmarkId::new(format!("omega{omega}"), n), &n, |b, _| {
            b.iter(|| {
                let mut s = Rk45::new(&model, Rk45Settings::with_rtol(1e-9)).unwrap();
                let mut obs = Steps(STEPS, 0.0);
                s.run(1e9, &mut obs).unwrap();
                black_box(obs.1)
            })
        });
        // The same with an observer that reads two contacts inside a step.
        g.bench_with_input(BenchmarkId::new(format!("few_omega{omega}"), n), &n, |b, _| {
            b.iter(|| {
                let mut s = Rk45::new(&model, Rk45Settings::with_rtol(1e-9)).unwrap();
                let mut obs = StepsFew(Steps(STEPS, 0.0));
                s.run(1e9, &mut obs).unwrap();
                black_box(obs.0.1)
            })
        });
    }
    g.finish();
}

/// The active window on a long chain struck at one end: Verlet's first
/// 20 000 steps (≈ 60 µs, the pulse crosses about a dozen of the 1000
/// grains), stepping only the grains the pulse has reached against every
/// grain; then RK45's.
fn active_window(c: &mut Criterion) {
    let mut g = c.benchmark_group("active_window");
    const STEPS: u64 = 20_000;
    let model = Model::new(ChainSpec::doney_sen_monodisperse(1000, 0.05).build().unwrap()).unwrap();
    let dt = hertzchain_integrate::TimeScales::new(&model).unwrap().default_dt_us();
    g.throughput(Throughput::Elements(STEPS));
    for full in [false, true] {
        g.bench_function(if full { "full_width" } else { "window" }, |b| {
            b.iter(|| black_box(verlet_steps(&model, dt, STEPS, full)))
        });
    }
    // RK45 (rtol 1e-9, an observer reading every substep) on the same
    // chain: its first 1000 steps (≈ 80 µs, the pulse crosses about 16
    // grains).
    const RK45_STEPS: u64 = 1000;
    g.throughput(Throughput::Elements(RK45_STEPS));
    for full in [false, true] {
        g.bench_function(if full { "rk45_full_width" } else { "rk45_window" }, |b| {
            b.iter(|| {
                let s = Rk45::new(&model, Rk45Settings::with_rtol(1e-9)).unwrap();
                let mut s = if full { s.full_width() } else { s };
                let mut obs = Steps(RK45_STEPS, 0.0);
                s.run(1e9, &mut obs).unwrap();
                black_box(obs.1)
            })
        });
    }
    g.finish();
}

/// Eight loaded chains: one at a time with the scalar Verlet, against one
/// lane-batched step per kernel. Throughput: contact updates of all chains.
fn lanes(c: &mut Criterion) {
    use hertzchain_integrate::{LANES, LaneKernel, VerletLanes};
    let mut g = c.benchmark_group("lanes");
    const STEPS: u64 = 2000;
    for &(n, omega) in &[(20usize, 0.0), (20, 0.05), (100, 0.05)] {
        let chains: Vec<_> = (0..LANES)
            .map(|j| loaded(n, if n <= 20 { 0.01 } else { 0.001 } * j as f64, omega))
            .collect();
        g.throughput(Throughput::Elements(STEPS * LANES as u64 * (n as u64 + 1)));
        g.bench_function(BenchmarkId::new(format!("scalar_omega{omega}"), n), |b| {
            b.iter(|| {
                let acc: f64 = chains.iter().map(|(m, dt)| verlet_steps(m, *dt, STEPS, false)).sum();
                black_box(acc)
            })
        });
        for kernel in [
            LaneKernel::Portable,
            LaneKernel::Avx2,
            LaneKernel::Avx512,
            LaneKernel::Avx512Fast,
        ] {
            if !kernel.available() {
                continue;
            }
            g.bench_function(BenchmarkId::new(format!("{}_omega{omega}", kernel.name()), n), |b| {
                b.iter(|| {
                    let mut l = VerletLanes::new(n, kernel);
                    for (j, (model, dt)) in chains.iter().enumerate() {
                        l.load(j, model, *dt).unwrap();
                    }
                    let mut acc = 0.0;
                    for _ in 0..STEPS {
                        l.step();
                        acc += l.velocity(0, 0);
                    }
                    black_box(acc)
                })
            });
        }
    }
    g.finish();
}

/// The baseline: velocity Verlet as it is often written for this model —
/// absolute positions, pair stiffness and δ^{3/2} by `powf` recomputed every
/// step, the wall contacts as special cases, a force vector allocated per
/// step, and the loss branch chosen from the current relative velocity.
mod naive {
    pub struct Chain {
        pub x: Vec<f64>,
        pub v: Vec<f64>,
        pub a: Vec<f64>,
        pub r: Vec<f64>,
        pub m: Vec<f64>,
        pub d_coef: f64,
        pub omega: f64,
        pub left: f64,
        pub right: f64,
    }

    impl Chain {
        pub fn new(r: &[f64], m: &[f64], v: &[f64], d_coef: f64, omega: f64) -> Self {
            let mut x = Vec::new();
            let mut pos = 0.0;
            for ri in r {
                x.push(pos + ri);
                pos += 2.0 * ri;
            }
            let n = r.len();
            let mut c = Chain {
                x,
                v: v.to_vec(),
                a: vec![0.0; n],
                r: r.to_vec(),
                m: m.to_vec(),
                d_coef,
                omega,
                left: 0.0,
                right: pos,
            };
            c.a = c.accelerations();
            c
        }

        fn force(&self, delta: f64, r_eff: f64, v_rel: f64) -> f64 {
            if delta <= 0.0 {
                return 0.0;
            }
            let f = r_eff.sqrt() / self.d_coef * delta.powf(1.5);
            if v_rel < 0.0 { (1.0 - self.omega) * f } else { f }
        }

        fn accelerations(&self) -> Vec<f64> {
            let n = self.x.len();
            let mut f = vec![0.0; n];
            // Left wall.
            let d = self.r[0] - (self.x[0] - self.left);
            let fw = self.force(d, self.r[0], -self.v[0]);
            f[0] += fw;
            for i in 0..n - 1 {
                let d = self.r[i] + self.r[i + 1] - (self.x[i + 1] - self.x[i]);
                let r_eff = self.r[i] * self.r[i + 1] / (self.r[i] + self.r[i + 1]);
                let fc = self.force(d, r_eff, self.v[i] - self.v[i + 1]);
                f[i] -= fc;
                f[i + 1] += fc;
            }
            // Right wall.
            let d = self.r[n - 1] - (self.right - self.x[n - 1]);
            let fw = self.force(d, self.r[n - 1], self.v[n - 1]);
            f[n - 1] -= fw;
            f.iter().zip(&self.m).map(|(f, m)| f / m).collect()
        }

        pub fn step(&mut self, dt: f64) {
            let n = self.x.len();
            for i in 0..n {
                self.v[i] += 0.5 * dt * self.a[i];
                self.x[i] += dt * self.v[i];
            }
            self.a = self.accelerations();
            for i in 0..n {
                self.v[i] += 0.5 * dt * self.a[i];
            }
        }
    }
}

/// The baseline against hertzchain's scalar Verlet on the same loaded N = 20
/// chain, ω = 0.05, at the same step.
fn naive_baseline(c: &mut Criterion) {
    let mut g = c.benchmark_group("naive_baseline");
    const STEPS: u64 = 2000;
    let n = 20;
    let (model, dt) = loaded(n, 0.05, 0.05);
    let chain = model.chain();
    let d_coef = hertzchain_core::Material::silicon_carbide().d_coef_mm2_per_kn;
    g.throughput(Throughput::Elements(STEPS * (n as u64 + 1)));
    g.bench_function("naive", |b| {
        b.iter(|| {
            let mut s = naive::Chain::new(chain.radius_mm(), chain.mass_mg(), chain.velocity0(), d_coef, 0.05);
            for _ in 0..STEPS {
                s.step(dt);
            }
            black_box(s.v[0])
        })
    });
    g.bench_function("hertzchain", |b| {
        b.iter(|| black_box(verlet_steps(&model, dt, STEPS, false)))
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(2));
    targets = verlet_step, rk45_step, active_window, lanes, naive_baseline
}
criterion_main!(benches);
