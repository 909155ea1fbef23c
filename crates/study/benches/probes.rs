//! The first-peak probe's cost per sample: the states of recorded Verlet
//! runs (the last grain's speed and acceleration, contacts 1 and N − 1 at
//! every step) replayed into a fresh `RatioProbe`, as the SIMD lanes' driver
//! and the scalar runs feed it. ns per sample (one step of one chain).
use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use hertzchain_contact::Model;
use hertzchain_core::ChainSpec;
use hertzchain_integrate::{Flow, Observer, StepView, Verlet};
use hertzchain_study::{ContactSample, RatioProbe};

/// One step's state as `RatioProbe::push` reads it.
type State = (f64, f64, f64, ContactSample, ContactSample);

/// Records the probe's inputs at every step until the probe's peaks are
/// known (the run a sweep makes).
struct Record {
    probe: RatioProbe,
    states: Vec<State>,
}

impl Observer for Record {
    fn observe(&mut self, s: &StepView<'_>) -> Flow {
        let contact = |c: usize| ContactSample::of(s, c);
        let (c_in, c_out) = self.probe.contacts();
        let last = self.probe.last_grain();
        let state = (
            s.t_us,
            s.velocity_mm_per_us(last),
            s.acceleration(last),
            contact(c_in),
            contact(c_out),
        );
        self.states.push(state);
        let (t, v, a, i, o) = state;
        if self.probe.push(t, v, a, i, o) {
            Flow::Stop
        } else {
            Flow::Continue
        }
    }
}

fn recorded(n: usize, q: f64, omega: f64) -> (Model, Vec<State>) {
    let model = Model::new(ChainSpec::doney_sen_tapered(n, q, omega).build().unwrap()).unwrap();
    let mut rec = Record {
        probe: RatioProbe::new(&model).unwrap(),
        states: Vec::new(),
    };
    let dt = hertzchain_integrate::TimeScales::new(&model).unwrap().default_dt_us();
    Verlet::new(&model, dt).unwrap().run(1000.0, &mut rec).unwrap();
    assert!(rec.probe.done(), "the run found its peaks");
    (model, rec.states)
}

fn probes(c: &mut Criterion) {
    let mut g = c.benchmark_group("ratio_probe");
    for (n, q, omega) in [(12usize, 0.05, 0.0), (12, 0.05, 0.05), (20, 0.0, 0.0)] {
        let (model, states) = recorded(n, q, omega);
        g.throughput(Throughput::Elements(states.len() as u64));
        g.bench_with_input(
            BenchmarkId::new("push", format!("N{n}_q{q}_w{omega}")),
            &states,
            |b, states| {
                b.iter(|| {
                    let mut p = RatioProbe::new(&model).unwrap();
                    for &(t, v, a, i, o) in states {
                        if p.push(t, v, a, i, o) {
                            break;
                        }
                    }
                    black_box(p.t_n())
                })
            },
        );
    }
    g.finish();
}

criterion_group!(benches, probes);
criterion_main!(benches);
