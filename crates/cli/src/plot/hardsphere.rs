//! The hard-sphere approximation against the Hertz chain (Fig. 8).

use super::{phase::heatmap, phase::spacing, register_fonts};
use anyhow::{Context, Result, anyhow};
use plotters::prelude::*;
use std::path::Path;

/// Hard-sphere T_N(N, q) heatmaps, one panel per loss E_L (Figs. 8–9).
pub fn hardsphere(rows: &[(usize, f64, f64, f64)], inverse: bool, out: &Path) -> Result<()> {
    register_fonts();
    let mut losses: Vec<f64> = rows.iter().map(|r| r.2).collect();
    losses.sort_by(f64::total_cmp);
    losses.dedup();
    let n = losses.len();
    on_canvas!(out, (700 * n.min(3) as u32, 60 + 450 * n.div_ceil(3) as u32), |root| {
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let kind = if inverse {
            "inverse chain, impulse at the small end"
        } else {
            "tapered chain"
        };
        let root = root
            .titled(&format!("Hard-sphere T_N(N, q), {kind}"), ("sans-serif", 26))
            .map_err(|e| anyhow!("{e}"))?;
        let panels = root.split_evenly((n.div_ceil(3), n.min(3)));
        let qs: Vec<f64> = rows.iter().map(|r| r.1).collect();
        let dq = spacing(&qs);
        for (panel, &e_l) in panels.iter().zip(&losses) {
            let cells: Vec<(f64, f64, Option<f64>)> = rows
                .iter()
                .filter(|r| r.2 == e_l)
                .map(|r| (r.1, r.0 as f64, Some(r.3)))
                .collect();
            heatmap(
                panel,
                &format!("E_L = {e_l}"),
                "T_N",
                "taper q",
                "grains N",
                &cells,
                dq,
                1.0,
                true,
            )?;
        }
        root.present().with_context(|| format!("write {}", out.display()))?;
        Ok(())
    })
}
