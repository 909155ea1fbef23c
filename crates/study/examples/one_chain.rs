//! One chain: the paper's N = 20, q = 0.1, ω = 0.05 SiC chain, T_N and F_N
//! with an error estimate.
//!
//! `cargo run --release -p hertzchain-study --example one_chain`

use hertzchain_core::ChainSpec;
use hertzchain_integrate::{Method, Rk45Settings};
use hertzchain_study::{RunConfig, run_with_error_estimate};

fn main() -> Result<(), hertzchain_study::Error> {
    let spec = ChainSpec::doney_sen_tapered(20, 0.1, 0.05);
    let cfg = RunConfig {
        method: Method::Rk45(Rk45Settings::default()),
        ..RunConfig::default()
    };
    let out = run_with_error_estimate(&spec, &cfg)?;
    println!(
        "T_N = {:.9} ± {:.1e} (first peak at {:.3} µs)",
        out.t_n.value.unwrap_or(f64::NAN),
        out.t_n.err.unwrap_or(f64::NAN),
        out.t_n.time_us.unwrap_or(f64::NAN)
    );
    println!(
        "F_N = {:.9} ± {:.1e} ({} steps of {}, stopped: {})",
        out.f_n.value.unwrap_or(f64::NAN),
        out.f_n.err.unwrap_or(f64::NAN),
        out.steps,
        out.integrator,
        out.stop_reason
    );
    Ok(())
}
