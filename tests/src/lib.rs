//! Reference problems shared by hertzchain's cross-crate tests and benches.
//!
//! Each returns the scene and, where one exists, the exact answer.

pub mod closed_form;
pub mod noise;

use hertzchain_contact::{BinaryCollision, Model};
use hertzchain_core::{ChainSpec, End, Initial, Material, Shape};
use hertzchain_integrate::{Flow, Method, Observer, Rk45Counts, StepView, run_method};
use hertzchain_study::peak::{FirstMax, Hermite, Sample};

/// Two SiC grains of radius `r_mm` without walls, grain 1 moving at `v`
/// into grain 2, loss ω.
pub fn binary_pair(r_mm: f64, v: f64, omega: f64) -> ChainSpec {
    ChainSpec {
        shape: Shape::Monodisperse {
            grains: 2,
            radius_mm: r_mm,
        },
        material: Material::silicon_carbide(),
        grain_materials: None,
        left: End::Free,
        right: End::Free,
        omega,
        initial: Initial::Struck { velocity_mm_per_us: v },
        gaps_mm: None,
        contact: hertzchain_core::ContactSpec::HERTZ,
        disorder: None,
        load: None,
        body_force: None,
        dissipation: None,
        drive: None,
    }
}

/// One SiC grain of radius `r_mm` moving at `v` into a SiC wall on its right.
pub fn grain_on_wall(r_mm: f64, v: f64, omega: f64) -> ChainSpec {
    ChainSpec {
        shape: Shape::Explicit { radii_mm: vec![r_mm] },
        material: Material::silicon_carbide(),
        grain_materials: None,
        left: End::Free,
        right: End::sic_wall(),
        omega,
        initial: Initial::Struck { velocity_mm_per_us: v },
        gaps_mm: None,
        contact: hertzchain_core::ContactSpec::HERTZ,
        disorder: None,
        load: None,
        body_force: None,
        dissipation: None,
        drive: None,
    }
}

/// What one isolated collision did, measured from a simulation.
#[derive(Clone, Copy, Debug)]
pub struct MeasuredCollision {
    /// Time the contact opened again, µs (it closes at t = 0).
    pub contact_time_us: f64,
    /// Largest overlap, mm.
    pub delta_max_mm: f64,
    /// Relative separation speed over approach speed.
    pub restitution: f64,
}

struct CollisionWatch {
    contact: usize,
    approach: f64,
    prev: Option<Sample>,
    max: FirstMax,
    opened_at: Option<f64>,
    separation: f64,
}

impl Observer for CollisionWatch {
    fn observe(&mut self, s: &StepView<'_>) -> Flow {
        let cur = Sample {
            t: s.t_us,
            y: s.overlap_mm(self.contact),
            dy: s.overlap_rate(self.contact),
        };
        self.max.push(cur);
        if let Some(p) = self.prev
            && self.opened_at.is_none()
            && p.y > 0.0
            && cur.y <= 0.0
        {
            // Root of the Hermite interpolant of δ by bisection.
            let h = Hermite::new(p, cur);
            let (mut lo, mut hi) = (0.0, 1.0);
            for _ in 0..100 {
                let mid = 0.5 * (lo + hi);
                if h.value(mid) > 0.0 { lo = mid } else { hi = mid }
            }
            self.opened_at = Some(h.time(0.5 * (lo + hi)));
        }
        self.prev = Some(cur);
        if self.opened_at.is_some() && cur.y < 0.0 {
            // Free flight after separation: the rate is constant.
            self.separation = -cur.dy;
            return Flow::Stop;
        }
        Flow::Continue
    }
}

/// Simulates an isolated collision (`binary_pair` or `grain_on_wall`) with
/// velocity Verlet at `steps_per_contact` steps per exact contact time, and
/// returns what it measured beside the exact closed form.
pub fn simulate_collision(spec: &ChainSpec, steps_per_contact: f64) -> (MeasuredCollision, BinaryCollision) {
    let (m, exact, _) = simulate_collision_with(spec, |tc| Method::Verlet {
        dt_us: Some(tc / steps_per_contact),
    });
    (m, exact)
}

/// As [`simulate_collision`] with any method (given the exact contact time,
/// µs); also returns the RK45 counts when that method ran.
pub fn simulate_collision_with(
    spec: &ChainSpec,
    method: impl Fn(f64) -> Method,
) -> (MeasuredCollision, BinaryCollision, Option<Rk45Counts>) {
    let chain = spec.build().expect("valid collision scene");
    let model = Model::new(chain.clone()).unwrap();
    // Grain 1 – grain 2 in a pair; grain 1 – right wall for a single grain.
    let contact = 1;
    let approach = chain.velocity0()[0];
    let exact = model.table().binary(contact, approach).expect("contact exists");
    let tc = exact.contact_time_lossy_us(chain.omega());
    let mut watch = CollisionWatch {
        contact,
        approach,
        prev: None,
        max: FirstMax::new(0.0),
        opened_at: None,
        separation: 0.0,
    };
    let stats = run_method(&model, method(tc), 10.0 * tc, &mut watch).expect("run");
    let m = MeasuredCollision {
        contact_time_us: watch.opened_at.expect("contact opened"),
        delta_max_mm: watch.max.peak().expect("overlap peaked").value,
        restitution: watch.separation / watch.approach,
    };
    (m, exact, stats.rk45)
}

/// Relative difference |a/b − 1|.
pub fn rel(a: f64, b: f64) -> f64 {
    (a / b - 1.0).abs()
}
