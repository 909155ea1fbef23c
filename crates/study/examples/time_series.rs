//! A time series in code: an observer that records the last grain's
//! kinetic energy and the force on its contacts at every Verlet step, no
//! files involved.
//!
//! `cargo run --release -p hertzchain-study --example time_series`

use hertzchain_contact::Model;
use hertzchain_core::ChainSpec;
use hertzchain_integrate::{ContactMode, Flow, Method, Observer, StepView, run_method};

/// Keeps (t, kinetic energy of the last grain, force and mode of its left contact).
struct LastGrain {
    mass_mg: f64,
    rows: Vec<(f64, f64, f64, ContactMode)>,
}

impl Observer for LastGrain {
    fn observe(&mut self, s: &StepView<'_>) -> Flow {
        let n = s.grains();
        let v = s.velocity_mm_per_us(n - 1);
        if !s.substep && s.step.is_multiple_of(50) {
            self.rows.push((
                s.t_us,
                0.5 * self.mass_mg * v * v,
                s.contact_force_kn(n - 1),
                s.contact_mode(n - 1),
            ));
        }
        // A recorder never stops the run: it goes to t_end.
        Flow::Continue
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let chain = ChainSpec::doney_sen_tapered(15, 0.1, 0.05).build()?;
    let model = Model::new(chain.clone()).unwrap();
    let mut rec = LastGrain {
        mass_mg: chain.mass_mg()[chain.len() - 1],
        rows: Vec::new(),
    };
    let stats = run_method(&model, Method::Verlet { dt_us: None }, 60.0, &mut rec)?;
    let (t, ke, _, _) =
        rec.rows.iter().copied().fold(
            (0.0, 0.0, 0.0, ContactMode::Open),
            |best, r| {
                if r.1 > best.1 { r } else { best }
            },
        );
    println!(
        "{} rows over {} steps; the last grain's kinetic energy peaks near {t:.2} µs at {ke:.4e} J",
        rec.rows.len(),
        stats.run.steps
    );
    let unloading = rec.rows.iter().filter(|r| r.3 == ContactMode::Unloading).count();
    println!("its left contact was unloading in {unloading} of the rows");
    Ok(())
}
