//! Throughput of the integrators' steps: ns per contact update.
use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use hertzchain_contact::ContactTable;
use hertzchain_core::ChainSpec;
use hertzchain_integrate::{Flow, Observer, Rk45, Rk45Settings, StepView, Verlet};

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

fn verlet_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("verlet_step");
    const STEPS: u64 = 2000;
    for &(n, omega) in &[(10usize, 0.0), (20, 0.0), (20, 0.05), (100, 0.0), (1000, 0.0)] {
        // A monodisperse chain with every contact already loaded, so the
        // timing covers the full force law, not only open contacts.
        let mut spec = ChainSpec::doney_sen_monodisperse(n, omega);
        spec.initial = hertzchain_core::Initial::Velocities {
            velocities_mm_per_us: (0..n).map(|i| if i % 2 == 0 { 0.01 } else { -0.01 }).collect(),
        };
        let chain = spec.build().unwrap();
        let table = ContactTable::new(&chain);
        let dt = hertzchain_integrate::TimeScales::new(&chain, &table)
            .unwrap()
            .default_dt_us();
        g.throughput(Throughput::Elements(STEPS * (n as u64 + 1)));
        g.bench_with_input(BenchmarkId::new(format!("omega{omega}"), n), &n, |b, _| {
            b.iter(|| {
                let mut s = Verlet::new(&chain, &table, dt).unwrap();
                let mut obs = Steps(STEPS, 0.0);
                s.run(1e9, &mut obs).unwrap();
                black_box(obs.1)
            })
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
        let mut spec = ChainSpec::doney_sen_monodisperse(n, omega);
        spec.initial = hertzchain_core::Initial::Velocities {
            velocities_mm_per_us: (0..n).map(|i| if i % 2 == 0 { 0.01 } else { -0.01 }).collect(),
        };
        let chain = spec.build().unwrap();
        let table = ContactTable::new(&chain);
        g.throughput(Throughput::Elements(STEPS * (n as u64 + 1)));
        g.bench_with_input(BenchmarkId::new(format!("omega{omega}"), n), &n, |b, _| {
            b.iter(|| {
                let mut s = Rk45::new(&chain, &table, Rk45Settings::with_rtol(1e-9)).unwrap();
                let mut obs = Steps(STEPS, 0.0);
                s.run(1e9, &mut obs).unwrap();
                black_box(obs.1)
            })
        });
    }
    g.finish();
}

/// The active window on a long chain struck at one end: the first 20 000
/// steps (≈ 60 µs, the pulse crosses about a dozen of the 1000 grains),
/// stepping only the grains the pulse has reached against every grain.
fn active_window(c: &mut Criterion) {
    let mut g = c.benchmark_group("active_window");
    const STEPS: u64 = 20_000;
    let chain = ChainSpec::doney_sen_monodisperse(1000, 0.05).build().unwrap();
    let table = ContactTable::new(&chain);
    let dt = hertzchain_integrate::TimeScales::new(&chain, &table)
        .unwrap()
        .default_dt_us();
    g.throughput(Throughput::Elements(STEPS));
    for full in [false, true] {
        g.bench_function(if full { "full_width" } else { "window" }, |b| {
            b.iter(|| {
                let mut s = Verlet::new(&chain, &table, dt).unwrap();
                if full {
                    s = s.with_full_width();
                }
                let mut obs = Steps(STEPS, 0.0);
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
            .map(|j| {
                let q = if n <= 20 { 0.01 } else { 0.001 } * j as f64;
                let mut spec = ChainSpec::doney_sen_tapered(n, q, omega);
                spec.initial = hertzchain_core::Initial::Velocities {
                    velocities_mm_per_us: (0..n).map(|i| if i % 2 == 0 { 0.01 } else { -0.01 }).collect(),
                };
                let chain = spec.build().unwrap();
                let table = ContactTable::new(&chain);
                let dt = hertzchain_integrate::TimeScales::new(&chain, &table)
                    .unwrap()
                    .default_dt_us();
                (chain, table, dt)
            })
            .collect();
        g.throughput(Throughput::Elements(STEPS * LANES as u64 * (n as u64 + 1)));
        g.bench_function(BenchmarkId::new(format!("scalar_omega{omega}"), n), |b| {
            b.iter(|| {
                let mut acc = 0.0;
                for (chain, table, dt) in &chains {
                    let mut s = Verlet::new(chain, table, *dt).unwrap();
                    let mut obs = Steps(STEPS, 0.0);
                    s.run(1e9, &mut obs).unwrap();
                    acc += obs.1;
                }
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
                    for (j, (chain, table, dt)) in chains.iter().enumerate() {
                        l.load(j, chain, table, *dt).unwrap();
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

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(2));
    targets = verlet_step, rk45_step, active_window, lanes
}
criterion_main!(benches);
