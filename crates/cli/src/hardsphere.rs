//! `hertzchain hardsphere`: the closed forms of Eqs. (12), (15) and the inverse chain.

use super::*;

#[derive(clap::Args, Debug)]
pub(crate) struct HardsphereArgs {
    /// Grains: `N`, `A..=B` or a list `3,5,10`.
    #[arg(long, value_name = "N|A..=B|LIST", default_value = "20")]
    grains: String,
    /// Tapering q: `Q`, `START:STOP:STEP` (inclusive) or a list.
    #[arg(
        long,
        value_name = "Q|START:STOP:STEP|LIST",
        default_value = "0.1",
        allow_hyphen_values = true
    )]
    taper: String,
    /// Loss E_L of Eq. (15) (E_L = (1 ∓ q)³ (1 − e)): `E`, `START:STOP:STEP` or a list.
    #[arg(
        long,
        value_name = "E_L|START:STOP:STEP|LIST",
        default_value = "0",
        allow_hyphen_values = true
    )]
    loss: String,
    /// Inverse chain: the impulse enters the small end, r_{i+1} = (1 + q) r_i.
    #[arg(long)]
    inverse: bool,
    /// Output format (one point: a JSON object; a grid: a JSON array).
    #[arg(long, value_enum, default_value_t = GridFormat::Json)]
    format: GridFormat,
    /// Also draw T_N(N, q) heatmaps, one per E_L (Figs. 8–9).
    #[arg(long, value_name = "FILE.png")]
    plot: Option<PathBuf>,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub(crate) enum GridFormat {
    Json,
    Csv,
}

pub(crate) fn hardsphere_command(a: &HardsphereArgs) -> Result<()> {
    let grains = parse_grains(&a.grains)?;
    let tapers = parse_axis("taper", &a.taper)?;
    let losses = parse_axis("loss", &a.loss)?;
    let mut rows = Vec::new();
    let mut plain = Vec::new();
    for &n in &grains {
        for &q in &tapers {
            for &e_l in &losses {
                let t_n = if a.inverse {
                    hertzchain_hardsphere::inverse(n, q, e_l)?
                } else {
                    hertzchain_hardsphere::eq15(n, q, e_l)?
                };
                plain.push((n, q, e_l, t_n));
                rows.push(serde_json::json!({
                    "grains": n, "taper": q, "loss": e_l, "inverse": a.inverse, "t_n": t_n,
                    "model": if e_l == 0.0 { "eq12" } else { "eq15" },
                }));
            }
        }
    }
    if let Some(png) = &a.plot {
        plot::hardsphere(&plain, a.inverse, png)?;
    }
    match a.format {
        GridFormat::Json if rows.len() == 1 => println!("{}", serde_json::to_string_pretty(&rows[0])?),
        GridFormat::Json => println!("{}", serde_json::to_string_pretty(&rows)?),
        GridFormat::Csv => {
            println!("grains,taper,loss,inverse,t_n");
            for r in &rows {
                println!(
                    "{},{},{},{},{}",
                    r["grains"], r["taper"], r["loss"], r["inverse"], r["t_n"]
                );
            }
        }
    }
    Ok(())
}
