//! `hertzchain fit`: the Weibull law of Eqs. (16)–(17) over a sweep.

use super::*;

#[derive(Clone, Copy, Debug, ValueEnum)]
pub(crate) enum FitForm {
    /// Eq. (17): B and D quartic in q (percent), C = 3/2, E = 1.
    Paper,
    /// Eq. (16) with constant B, D, C = 3/2, E = 1.
    Weibull,
    /// Eq. (16) with C and E fitted too.
    Free,
}

#[derive(clap::Args, Debug)]
pub(crate) struct FitArgs {
    /// A sweep folder.
    #[arg(long, value_name = "DIR")]
    input: PathBuf,
    /// The N to fit.
    #[arg(long, value_name = "N", default_value_t = 20)]
    grains: usize,
    /// The form.
    #[arg(long, value_enum, default_value_t = FitForm::Paper)]
    form: FitForm,
    /// Instead: one law over every N in the sweep (Eq. 16 with ln A, B, D
    /// polynomials in N of this degree), compared with per-N Weibull fits.
    #[arg(long, value_name = "DEGREE")]
    over_n: Option<usize>,
    /// Also draw the simulation, the fit and their difference (Fig. 10).
    #[arg(long, value_name = "FILE.png")]
    plot: Option<PathBuf>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Table)]
    format: Format,
}

pub(crate) fn fit_command(a: &FitArgs) -> Result<()> {
    use hertzchain_fit::{Fit, Form, Point, fit};
    let ckpt = hertzchain_study::sweep::load_results(&a.input)?;
    if let Some(degree) = a.over_n {
        return fit_over_n_command(&ckpt, degree, a.format);
    }
    let mut points = Vec::new();
    let mut failed = 0;
    for r in ckpt.results.iter().flatten() {
        let p = ckpt.config.point(r.index);
        if p.grains != a.grains {
            continue;
        }
        match r.t_n {
            Some(t_n) => points.push(Point {
                taper: p.taper,
                omega: p.omega,
                t_n,
            }),
            None => failed += 1,
        }
    }
    if points.is_empty() {
        bail!(
            "{} holds no points with N = {} (grains in the sweep: {:?})",
            a.input.display(),
            a.grains,
            ckpt.config
                .values_of("grains")
                .iter()
                .map(|&n| n as usize)
                .collect::<Vec<_>>()
        );
    }
    if failed > 0 {
        bail!(
            "{failed} points with N = {} have no T_N (see status in results.csv); the fit needs all",
            a.grains
        );
    }
    let form = match a.form {
        FitForm::Paper => Form::Paper,
        FitForm::Weibull => Form::Weibull,
        FitForm::Free => Form::Free,
    };
    let ours = fit(&points, form)?;
    let mut published = Fit::published_eq17();
    published.score(&points);
    if let Some(png) = &a.plot {
        plot::fit(&points, &ours, a.grains, png)?;
    }
    match a.format {
        Format::Json => {
            let v = serde_json::json!({
                "grains": a.grains,
                "form": ours.form,
                "a": ours.a,
                "b": ours.b,
                "d": ours.d,
                "c_exponent": ours.c_exponent,
                "e_exponent": ours.e_exponent,
                "rank": ours.rank,
                "condition_number": ours.condition,
                "points": ours.points,
                "rms_log_residual": ours.rms_log_residual,
                "max_log_residual": ours.max_log_residual,
                "rms_abs_residual": ours.rms_abs_residual,
                "max_abs_residual": ours.max_abs_residual,
                "published_eq17": {
                    "a": published.a, "b": published.b, "d": published.d,
                    "rms_log_residual": published.rms_log_residual,
                    "max_abs_residual": published.max_abs_residual,
                },
            });
            println!("{}", serde_json::to_string_pretty(&v)?);
        }
        Format::Table => {
            let list = |c: &[f64]| c.iter().map(|x| format!("{x:+.5e}")).collect::<Vec<_>>().join(" ");
            println!(
                "fit            {:?} form, N = {}, {} points, rank {}, condition {:.3e}",
                ours.form, a.grains, ours.points, ours.rank, ours.condition
            );
            println!("A              {:.6}   (Eq. 17: {:.5})", ours.a, published.a);
            println!("B (s^0…)       {}", list(&ours.b));
            println!("  Eq. 17       {}", list(&published.b));
            println!("D (s^0…)       {}", list(&ours.d));
            println!("  Eq. 17       {}", list(&published.d));
            println!(
                "C, E           {:.6}, {:.6}   (s = 100 q, q in percent)",
                ours.c_exponent, ours.e_exponent
            );
            println!(
                "residuals      ours: RMS ln {:.3e}, max |ΔT_N| {:.3e};  Eq. 17 on this data: RMS ln {:.3e}, max |ΔT_N| {:.3e}",
                ours.rms_log_residual, ours.max_abs_residual, published.rms_log_residual, published.max_abs_residual
            );
        }
    }
    Ok(())
}

pub(crate) fn fit_over_n_command(
    ckpt: &hertzchain_study::sweep::Checkpoint,
    degree: usize,
    format: Format,
) -> Result<()> {
    use hertzchain_fit::{Form, Point, PointN, fit, fit_over_n};
    let mut all = Vec::new();
    for r in ckpt.results.iter().flatten() {
        let p = ckpt.config.point(r.index);
        let t_n = r.t_n.with_context(|| {
            format!(
                "N = {}, q = {}, ω = {} has no T_N ({})",
                p.grains, p.taper, p.omega, r.status
            )
        })?;
        all.push(PointN {
            grains: p.grains,
            taper: p.taper,
            omega: p.omega,
            t_n,
        });
    }
    let joint = fit_over_n(&all, degree)?;
    let mut per_n = Vec::new();
    let grains: Vec<usize> = ckpt.config.values_of("grains").iter().map(|&n| n as usize).collect();
    for &n in &grains {
        let pts: Vec<Point> = all
            .iter()
            .filter(|p| p.grains == n)
            .map(|p| Point {
                taper: p.taper,
                omega: p.omega,
                t_n: p.t_n,
            })
            .collect();
        let f = fit(&pts, Form::Weibull)?;
        let joint_rms = (pts
            .iter()
            .map(|p| (p.t_n.ln() - joint.eval(n, p.taper, p.omega).ln()).powi(2))
            .sum::<f64>()
            / pts.len() as f64)
            .sqrt();
        per_n.push((n, f.rms_log_residual, joint_rms));
    }
    match format {
        Format::Json => println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "degree": degree, "ln_a": joint.ln_a, "b": joint.b, "d": joint.d,
                "rank": joint.rank, "condition_number": joint.condition, "points": joint.points,
                "rms_log_residual": joint.rms_log_residual, "max_abs_residual": joint.max_abs_residual,
                "per_n": per_n.iter().map(|(n, own, j)| serde_json::json!({"grains": n, "weibull_rms_log": own, "joint_rms_log": j})).collect::<Vec<_>>(),
            }))?
        ),
        Format::Table => {
            println!(
                "one law over N = {:?} (ln A, B, D of degree {degree} in N/10): {} points, RMS ln {:.3e}, max |ΔT_N| {:.3e}",
                grains, joint.points, joint.rms_log_residual, joint.max_abs_residual
            );
            println!("  N   per-N Weibull RMS ln   joint-law RMS ln");
            for (n, own, j) in &per_n {
                println!("{n:>3}   {own:>20.3e}   {j:>16.3e}");
            }
        }
    }
    Ok(())
}
