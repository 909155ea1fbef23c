//! `hertzchain run`: one chain (flags or a scene file), its table or JSON, series, ensembles.

use super::*;

#[derive(Clone, Copy, Debug, ValueEnum)]
pub(crate) enum UntilArg {
    /// First peaks if only ratios are asked for, t-end with --series.
    Auto,
    /// Stop as soon as T_out, F_in and F_out are known.
    FirstPeaks,
    /// Run to --t-end.
    TEnd,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub(crate) enum EndArg {
    Wall,
    Free,
}

#[derive(clap::Args, Debug)]
#[command(group(ArgGroup::new("chain_flags").multiple(true)
    .args(["grains", "taper", "omega", "inverse", "radius", "density", "d_coef",
           "youngs_modulus", "poisson", "velocity", "left", "right", "exponent", "stiffness", "load_kn"])))]
pub(crate) struct RunArgs {
    /// Number of grains N [default: 20].
    #[arg(long, value_name = "N")]
    grains: Option<usize>,
    /// Tapering q: r_{i+1} = (1 − q) r_i (with --inverse, (1 + q) r_i) [default: 0.1].
    #[arg(long, value_name = "Q", allow_hyphen_values = true)]
    taper: Option<f64>,
    /// Restitutive loss ω: unloading force = (1 − ω) × loading force [default: 0.05, the paper chain of these flags; scene files and sweeps default to 0].
    #[arg(long, value_name = "W", allow_hyphen_values = true)]
    omega: Option<f64>,
    /// Inverse chain: the impulse enters the small end, r_{i+1} = (1 + q) r_i.
    #[arg(long)]
    inverse: bool,
    /// Radius of grain 1 (the struck grain), mm [default: 5].
    #[arg(long, value_name = "MM", allow_hyphen_values = true)]
    radius: Option<f64>,
    /// Density, mg/mm³ [default: 3.2, SiC].
    #[arg(long, value_name = "MG_PER_MM3", allow_hyphen_values = true)]
    density: Option<f64>,
    /// Elastic constant D = (3/2)(1 − σ²)/E, mm²/kN [default: 0.003266, SiC].
    #[arg(long, value_name = "MM2_PER_KN", allow_hyphen_values = true, conflicts_with_all = ["youngs_modulus", "poisson"])]
    d_coef: Option<f64>,
    /// Young's modulus E, GPa (with --poisson, instead of --d-coef).
    #[arg(long, value_name = "GPA", requires = "poisson", allow_hyphen_values = true)]
    youngs_modulus: Option<f64>,
    /// Poisson ratio σ, −1 < σ < 0.5 (with --youngs-modulus).
    #[arg(long, value_name = "SIGMA", requires = "youngs_modulus", allow_hyphen_values = true)]
    poisson: Option<f64>,
    /// Velocity of grain 1 into the chain, mm/µs [default: 0.01 = 10 m/s].
    #[arg(long, value_name = "MM_PER_US", allow_hyphen_values = true)]
    velocity: Option<f64>,
    /// Exponent n of the contact law F = k δ^n, 1 ≤ n ≤ 10 [default: 1.5, Hertz].
    #[arg(long, value_name = "N", allow_hyphen_values = true)]
    exponent: Option<f64>,
    /// One prefactor k of F = k δ^n for every contact, kN/mm^n [default: the
    /// Hertz form √R_eff / D per contact].
    #[arg(long, value_name = "KN_PER_MM_N", allow_hyphen_values = true)]
    stiffness: Option<f64>,
    /// Precompression: every contact carries this static force at t = 0,
    /// held by the walls, kN (scene files: `[load] force_kn`) [default: none].
    #[arg(long, value_name = "KN", allow_hyphen_values = true)]
    load_kn: Option<f64>,
    /// What bounds the chain before grain 1 [default: wall].
    #[arg(long, value_enum)]
    left: Option<EndArg>,
    /// What bounds the chain after grain N [default: wall].
    #[arg(long, value_enum)]
    right: Option<EndArg>,
    /// A TOML scene file describing the chain (instead of the chain flags).
    #[arg(long, value_name = "FILE", conflicts_with = "chain_flags")]
    scene: Option<PathBuf>,

    /// Integrator: the adaptive RK45 reference with event location, or
    /// fixed-step velocity Verlet [default: rk45; verlet with --series or --dt].
    #[arg(long, value_name = "NAME", value_parser = crate::method_parser())]
    integrator: Option<Method>,
    /// RK45 relative tolerance, 1e-14…1e-2 [default: 1e-9].
    #[arg(long, value_name = "R", allow_hyphen_values = true)]
    rtol: Option<f64>,
    /// RK45 absolute tolerance, relative to the scene's displacement and
    /// velocity scales [default: rtol].
    #[arg(long, value_name = "A", allow_hyphen_values = true)]
    atol: Option<f64>,
    /// Verlet time step, µs [default: shortest binary Hertz contact time / 1000].
    #[arg(long, value_name = "US", allow_hyphen_values = true)]
    dt: Option<f64>,
    /// End time, µs [default: 1000].
    #[arg(long, value_name = "US", allow_hyphen_values = true)]
    t_end: Option<f64>,
    /// When to stop [default: auto].
    #[arg(long, value_enum)]
    until: Option<UntilArg>,
    /// Rerun at half the step (Verlet) or a 100× tighter tolerance (RK45) and
    /// report the estimated error of T_N and F_N (`t_n_err`, `f_n_err`).
    #[arg(long)]
    estimate_error: bool,
    /// Also report total energy and the energy dissipated.
    #[arg(long)]
    energy: bool,
    /// Also report the largest forces on contacts 1, N − 1 and N and the
    /// largest kinetic energy of grain N over the whole run (f_n_max,
    /// t_n_max, the far wall's force: what `optimize` minimises with those
    /// objectives; add --until t-end to cover the whole event).
    #[arg(long)]
    maxima: bool,
    /// Write a time series CSV of the --grains-out grains.
    #[arg(long, value_name = "FILE.csv")]
    series: Option<PathBuf>,
    /// Write every K-th step to the series.
    #[arg(long, value_name = "K", default_value_t = 100, requires = "series")]
    every: u64,
    /// Grains in the series, numbered from 1; `N` means the last grain.
    #[arg(long, value_name = "LIST", default_value = "1,N", requires = "series")]
    grains_out: String,
    /// Contacts in the series (overlap, rate, applied force, mode): 0 is the
    /// left end, j joins grains j and j + 1, `N` the right end.
    #[arg(long, value_name = "LIST", requires = "series")]
    contacts_out: Option<String>,
    /// With --integrator rk45: write the series from the dense output every
    /// this many µs (RK45 steps are not uniform).
    #[arg(long, value_name = "US", requires = "series", allow_hyphen_values = true)]
    sample_us: Option<f64>,
    /// Stop cleanly after K steps (stop reason `max-steps`), reporting what
    /// was measured.
    #[arg(long, value_name = "K")]
    max_steps: Option<u64>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Table)]
    format: Format,
}

pub(crate) fn chain_from_flags(a: &RunArgs) -> Result<ChainSpec> {
    let grains = a.grains.unwrap_or(20);
    let taper = a.taper.unwrap_or(0.1);
    let radius_mm = a.radius.unwrap_or(units::PAPER_RADIUS_MM);
    let density = a.density.unwrap_or(units::SIC_DENSITY_MG_PER_MM3);
    let material = match (a.d_coef, a.youngs_modulus, a.poisson) {
        (_, Some(e), Some(s)) => Material::from_moduli(density, e, s)?,
        (d, _, _) => Material::new(density, d.unwrap_or(units::SIC_D_COEF_MM2_PER_KN))?,
    };
    let shape = if a.inverse {
        Shape::Inverse {
            grains,
            taper,
            radius_mm,
        }
    } else {
        Shape::Tapered {
            grains,
            taper,
            radius_mm,
        }
    };
    let end = |e: Option<EndArg>| match e {
        None | Some(EndArg::Wall) => End::Wall { material },
        Some(EndArg::Free) => End::Free,
    };
    Ok(ChainSpec {
        shape,
        material,
        grain_materials: None,
        left: end(a.left),
        right: end(a.right),
        omega: a.omega.unwrap_or(0.05),
        initial: Initial::Struck {
            velocity_mm_per_us: a.velocity.unwrap_or(units::PAPER_VELOCITY_MM_PER_US),
        },
        gaps_mm: None,
        contact: hertzchain_core::ContactSpec {
            exponent: a.exponent.unwrap_or(1.5),
            stiffness_kn_per_mm_n: a.stiffness,
        },
        disorder: None,
        load: a.load_kn.map(|f| hertzchain_core::Load::Force { force_kn: f }),
        body_force: None,
        dissipation: None,
        drive: None,
    })
}

pub(crate) fn run_command(a: &RunArgs) -> Result<()> {
    let (spec, file_run, ensemble) = match &a.scene {
        Some(path) => {
            let s = Scene::load(path)?;
            (s.chain, s.run, s.ensemble)
        }
        None => (chain_from_flags(a)?, Default::default(), None),
    };
    let n = spec.grains();
    let series = match &a.series {
        Some(path) => Some(SeriesSpec {
            path: Some(path.clone()),
            every: a.every,
            grains: parse_numbers_out("grains-out", "grain", &a.grains_out, 1, n)?,
            contacts: match &a.contacts_out {
                Some(list) => parse_numbers_out("contacts-out", "contact", list, 0, n)?,
                None => Vec::new(),
            },
            sample_us: a.sample_us,
        }),
        None => None,
    };
    // The flags over the scene file's [run]; study turns the result into
    // a typed run (and holds the defaults).
    let flags = hertzchain_study::scene::RunDef {
        integrator: a.integrator,
        dt_us: a.dt,
        rtol: a.rtol,
        atol: a.atol,
        t_end_us: a.t_end,
        until: a.until.map(|u| match u {
            UntilArg::Auto => Until::Auto,
            UntilArg::FirstPeaks => Until::FirstPeaks,
            UntilArg::TEnd => Until::TEnd,
        }),
        max_steps: a.max_steps,
    };
    let mut cfg = file_run
        .overlay(&flags)
        .to_config(series, a.energy)
        .map_err(|e| match e {
            // The message names the setting and what to do (main turns
            // the settings into their flags).
            hertzchain_study::Error::InvalidSetting { allowed, .. } => anyhow::anyhow!(allowed),
            e => e.into(),
        })?;
    cfg.maxima = a.maxima;
    if let Some(m) = ensemble {
        if cfg.series.is_some() || a.estimate_error {
            bail!("an ensemble ([disorder] ensemble = M) reports ratios: drop --series and --estimate-error");
        }
        let e = hertzchain_study::ensemble::run_ensemble(&spec, &cfg, m)?;
        match a.format {
            Format::Json => println!("{}", serde_json::to_string_pretty(&e)?),
            Format::Table => {
                println!("chain          {}", describe(&spec));
                println!(
                    "ensemble       {m} realisations (seeds {}…{}), {} failed",
                    e.realisations.first().map_or(0, |r| r.seed),
                    e.realisations.last().map_or(0, |r| r.seed),
                    e.failed
                );
                println!("               mean          sd            se            5 %           50 %          95 %");
                for (name, st) in [("T_N", e.t_n), ("F_N", e.f_n)] {
                    match st {
                        Some(s) => println!(
                            "{name:<14} {:<13} {:<13} {:<13} {:<13} {:<13} {:<13}",
                            sig9(s.mean),
                            sig9(s.sd),
                            sig9(s.se),
                            sig9(s.q05),
                            sig9(s.q50),
                            sig9(s.q95)
                        ),
                        None => println!("{name:<14} not found in any realisation"),
                    }
                }
            }
        }
        return Ok(());
    }
    // A long run says so before it starts and shows its progress.
    let long = match hertzchain_study::estimate_cost(&spec, &cfg) {
        Ok(e) if e.seconds > watch::LONG_RUN_S => {
            let early = cfg.series.is_none() && cfg.until != Until::TEnd;
            eprintln!("{}", watch::announce(&e, cfg.method.name(), early));
            true
        }
        _ => false,
    };
    let mut w = watch::RunWatch::new(cfg.t_end_us, long);
    let out = if a.estimate_error {
        hertzchain_study::run_with_error_estimate_observed(&spec, &cfg, &mut w)
    } else {
        hertzchain_study::run_observed(&spec, &cfg, &mut w)
    };
    w.finish();
    let out = out?;
    if out.stop_reason.halted() {
        match a.format {
            Format::Json => println!("{}", serde_json::to_string_pretty(&out)?),
            Format::Table => print_table(&spec, &out),
        }
        if out.stop_reason == hertzchain_study::Stop::Interrupted {
            return Err(Interrupted {
                t_us: out.stopped_at_us,
            }
            .into());
        }
        return Ok(());
    }
    // A run that only measures ratios must find them; one that writes a
    // series or runs to t_end, or a loaded chain left at rest (T_in = 0:
    // no ratios), reports what it found.
    let ratios_only = cfg.series.is_none() && cfg.until != Until::TEnd && out.t_in_j > 0.0;
    let missing = [
        (out.t_out_j.is_none(), "the last grain's kinetic energy"),
        (out.f_in_kn.is_none(), "the contact force between grains 1 and 2"),
        (out.f_out_kn.is_none(), "the contact force between grains N−1 and N"),
    ];
    if ratios_only && let Some((_, what)) = missing.iter().find(|(m, _)| *m) {
        bail!(
            "{what} had no first peak (above the noise floor, 1e-6 of the input amplitude) before \
             t_end = {} µs; raise --t-end",
            cfg.t_end_us
        );
    }
    match a.format {
        Format::Json => println!("{}", serde_json::to_string_pretty(&out)?),
        Format::Table => print_table(&spec, &out),
    }
    Ok(())
}

/// A run stopped by Ctrl-C (exit status 130, after its partial results).
#[derive(Debug)]
pub(crate) struct Interrupted {
    t_us: f64,
}

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "interrupted at t = {:.4} µs: the results above are what was measured so far (a series is \
             complete to its last row)",
            self.t_us
        )
    }
}

impl std::error::Error for Interrupted {}

pub(crate) fn describe(spec: &ChainSpec) -> String {
    let shape = match &spec.shape {
        Shape::Tapered {
            grains,
            taper,
            radius_mm,
        } => format!("tapered, N = {grains}, q = {taper}, R1 = {radius_mm} mm"),
        Shape::Inverse {
            grains,
            taper,
            radius_mm,
        } => format!("inverse, N = {grains}, q = {taper}, R1 = {radius_mm} mm"),
        Shape::Monodisperse { grains, radius_mm } => {
            format!("monodisperse, N = {grains}, R = {radius_mm} mm")
        }
        Shape::Explicit { radii_mm } => format!("explicit, N = {}", radii_mm.len()),
        Shape::Pattern {
            unit_mm, repeat, taper, ..
        } => format!(
            "pattern, N = {}: {repeat} × a unit of {} (taper {taper} per unit)",
            spec.grains(),
            unit_mm.len()
        ),
    };
    let shape = match &spec.disorder {
        Some(d) => format!(
            "{shape}, disorder {:?} {} {} (seed {})",
            d.distribution,
            d.relative,
            if d.on_mass { "of the masses" } else { "of the radii" },
            d.seed
        ),
        None => shape,
    };
    let shape = match spec.load {
        Some(hertzchain_core::Load::Force { force_kn }) => format!("{shape}, precompressed by {force_kn} kN"),
        Some(hertzchain_core::Load::RightWallDisplacement { displacement_mm }) => {
            format!("{shape}, right wall pushed in by {displacement_mm} mm")
        }
        None => shape,
    };
    let shape = match spec.body_force {
        Some(b) => format!("{shape}, body force {} mm/µs²", b.acceleration_mm_per_us2),
        None => shape,
    };
    let law = &spec.contact;
    if law.is_hertz() {
        format!("{shape}, ω = {}", spec.omega)
    } else {
        let k = law
            .stiffness_kn_per_mm_n
            .map_or("√R_eff / D".to_string(), |k| format!("{k} kN/mm^{}", law.exponent));
        format!("{shape}, ω = {}, F = k δ^{} (k = {k})", spec.omega, law.exponent)
    }
}

/// `x` with 9 significant digits: fixed point from 1e-3 to 1e7, else
/// scientific.
pub(crate) fn sig9(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || !x.is_finite() {
        format!("{x}")
    } else if (1e-3..1e7).contains(&a) {
        let decimals = (8 - a.log10().floor() as i32).max(0) as usize;
        format!("{x:.decimals$}")
    } else {
        format!("{x:.8e}")
    }
}

pub(crate) fn print_table(spec: &ChainSpec, o: &RunOutcome) {
    let f = |x: Option<f64>| x.map_or("not reached by t_end".to_string(), sig9);
    let t = |x: Option<f64>| x.map_or("—".to_string(), |x| format!("{x:.4}"));
    let flag = |x: Option<hertzchain_study::PeakFlag>| x.map_or(String::new(), |f| format!("   [{f}]"));
    println!("chain          {}", describe(spec));
    if o.t_in_j == 0.0 {
        // A loaded or driven chain started at rest: no input to compare with.
        println!("T_N, F_N       none: nothing was struck (T_in = 0: the chain starts at rest)");
        return print_rest(o);
    }
    println!(
        "T_N            {}   (T_out = {} J at {} µs; T_in = {} J){}",
        f(o.t_n),
        f(o.t_out_j),
        t(o.t_out_time_us),
        sig9(o.t_in_j),
        flag(o.t_n_flag)
    );
    println!(
        "F_N            {}   (F_out = {} kN at {} µs; F_in = {} kN at {} µs){}",
        f(o.f_n),
        f(o.f_out_kn),
        t(o.f_out_time_us),
        f(o.f_in_kn),
        t(o.f_in_time_us),
        flag(o.f_n_flag)
    );
    if let (Some(fc), Some(fnc)) = (o.f_out_compression_kn, o.f_n_compression)
        && o.f_out_kn.is_some_and(|f| (f - fc).abs() > 1e-9 * fc)
    {
        println!(
            "F_N (δ max)    {}   (the contact's first compression maximum: {} kN at {} µs)",
            sig9(fnc),
            sig9(fc),
            t(o.f_out_compression_time_us)
        );
    }
    for (which, fl) in [("T_N", o.t_n_flag), ("F_N", o.f_n_flag)] {
        let note = match fl {
            Some(hertzchain_study::PeakFlag::NearNoise) => {
                "lies within 10× of the noise floor: a rattle of a tiny grain, sensitive to any change of the scene"
            }
            Some(hertzchain_study::PeakFlag::Unconfirmed) => {
                "is the largest value before t_end, not a confirmed peak (the signal had not fallen from it)"
            }
            Some(hertzchain_study::PeakFlag::SameContact) => {
                "is 1 by construction: with N = 2, grains 1–2 are both the struck and the last contact"
            }
            _ => continue,
        };
        println!("note           {which} {note}");
    }
    print_rest(o);
}

/// The table's lines after the ratios: error estimate, integrator, events,
/// energy.
fn print_rest(o: &RunOutcome) {
    if let (Some(te), Some(fe)) = (o.t_n_err, o.f_n_err) {
        let how = match o.error_basis {
            Some(hertzchain_study::ErrorBasis::LooserBound) => {
                "an upper bound from a 100× looser rerun: rtol is at its floor"
            }
            _ => "from a refined rerun",
        };
        println!("error est.     T_N ± {te:.2e}, F_N ± {fe:.2e} ({how})");
    }
    println!(
        "integrator     {}, dt = {:.6e} µs, {} steps, stopped at {:.4} µs ({})",
        o.integrator, o.dt_us, o.steps, o.stopped_at_us, o.stop_reason
    );
    if let (Some(ev), Some(rej)) = (o.events, o.rejected_steps) {
        println!(
            "events         {ev} located ({} sliding-mode entries), {rej} rejected steps",
            o.slide_events.unwrap_or(0)
        );
    }
    if o.events.is_none()
        && let Some(held) = o.slide_events
        && held > 0
    {
        println!(
            "sliding        {held} held-contact entries (Verlet converges about first order in this mode; rk45 is the reference)"
        );
    }
    if let Some(e) = &o.energy {
        println!(
            "energy         E0 = {:.9} J, E_final = {:.9} J, dissipated = {:.9} J, max |E − E0| = {:.3e} J",
            e.energy_initial_j, e.energy_final_j, e.dissipated_j, e.energy_max_deviation_j
        );
        let l = &e.ledger;
        println!(
            "ledger         work in = {:.9} J; lost to ω = {:.9} J, dashpots = {:.9} J, drag = {:.9} J; \
             residual = {:.3e} J",
            l.work_in_j, l.dissipated_omega_j, l.dissipated_dashpot_j, l.dissipated_drag_j, l.balance_residual_j
        );
    }
    if let Some(m) = &o.maxima {
        let r = |x: Option<f64>| x.map_or("none".to_string(), sig9);
        println!(
            "maxima         F_N max = {}, T_N max = {}; forces F_in {} kN, F_out {} kN, far wall {} kN at {:.4} µs \
             (the largest over the run, to {:.4} µs)",
            r(m.f_n_max),
            r(m.t_n_max),
            sig9(m.f_in_max_kn),
            sig9(m.f_out_max_kn),
            sig9(m.f_wall_max_kn),
            m.f_wall_max_time_us,
            o.stopped_at_us
        );
    }
    if let Some(t) = &o.transmission {
        println!(
            "transmission   {} (RMS dynamic force: far end {} kN, driven wall {} kN, over the last {:.4} µs)",
            t.ratio.map_or("none".to_string(), sig9),
            sig9(t.far_rms_kn),
            sig9(t.drive_rms_kn),
            t.window_us
        );
    }
}
