//! A sweep from code: T_N over q at N = 20, ω = 0.05, in parallel with
//! rayon, no folder or checkpoint (for those, see `hertzchain_study::sweep`).
//!
//! `cargo run --release -p hertzchain-study --example sweep_in_code`

use hertzchain_core::ChainSpec;
use hertzchain_study::{RunConfig, run};
use rayon::prelude::*;

fn main() {
    let tapers: Vec<f64> = (0..=10).map(|k| k as f64 / 100.0).collect();
    let cfg = RunConfig::default();
    let rows: Vec<(f64, Result<f64, String>)> = tapers
        .par_iter()
        .map(|&q| {
            let out = run(&ChainSpec::doney_sen_tapered(20, q, 0.05), &cfg);
            (
                q,
                out.map_err(|e| e.to_string())
                    .and_then(|o| o.t_n.value.ok_or("no peak".into())),
            )
        })
        .collect();
    println!("   q        T_N");
    for (q, t_n) in rows {
        match t_n {
            Ok(t) => println!("{q:5.2}   {t:.6e}"),
            Err(e) => println!("{q:5.2}   error: {e}"),
        }
    }
}
