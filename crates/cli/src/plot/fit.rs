//! The fitted Weibull law of Eqs. (16)–(17) over the sweep points it was
//! fitted to (Fig. 10).

use super::{phase::heatmap, phase::spacing, register_fonts};
use anyhow::{Context, Result, anyhow};
use plotters::prelude::*;
use std::path::Path;

/// The analogue of Fig. 10: simulated T_N(q, ω), the fit, and their
/// difference at one N.
pub fn fit(points: &[hertzchain_fit::Point], law: &hertzchain_fit::Fit, grains: usize, out: &Path) -> Result<()> {
    register_fonts();
    on_canvas!(out, (1500, 480), |root| {
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let root = root
            .titled(
                &format!(
                    "T_N at N = {grains}: simulation, the {} fit and their difference",
                    match law.form {
                        hertzchain_fit::Form::Paper => "Eq. (17)-form",
                        hertzchain_fit::Form::Weibull => "Weibull (Eq. 16)",
                        hertzchain_fit::Form::Free => "free-exponent Eq. (16)",
                    }
                ),
                ("sans-serif", 26),
            )
            .map_err(|e| anyhow!("{e}"))?;
        let panels = root.split_evenly((1, 3));
        let qs: Vec<f64> = points.iter().map(|p| p.taper).collect();
        let ws: Vec<f64> = points.iter().map(|p| p.omega).collect();
        let (dq, dw) = (spacing(&qs), spacing(&ws));
        let sim: Vec<_> = points.iter().map(|p| (p.taper, p.omega, Some(p.t_n))).collect();
        let fitted: Vec<_> = points
            .iter()
            .map(|p| (p.taper, p.omega, Some(law.eval(p.taper, p.omega))))
            .collect();
        let diff: Vec<_> = points
            .iter()
            .map(|p| (p.taper, p.omega, Some(p.t_n - law.eval(p.taper, p.omega))))
            .collect();
        heatmap(
            &panels[0],
            "simulation",
            "T_N",
            "taper q",
            "loss ω",
            &sim,
            dq,
            dw,
            false,
        )?;
        heatmap(
            &panels[1],
            "fit",
            "T_N of the fit",
            "taper q",
            "loss ω",
            &fitted,
            dq,
            dw,
            false,
        )?;
        heatmap(
            &panels[2],
            "simulation − fit",
            "ΔT_N",
            "taper q",
            "loss ω",
            &diff,
            dq,
            dw,
            false,
        )?;
        root.present().with_context(|| format!("write {}", out.display()))?;
        Ok(())
    })
}
