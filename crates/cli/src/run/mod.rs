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
    /// fixed-step velocity Verlet [default: rk45; verlet with --series or --dt;
    /// an elastic chain's ensemble between walls: Richardson-extrapolated
    /// Verlet, docs/integrators.md].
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
    /// [default: on for an RK45 run that is not announced as long]
    #[arg(long, conflicts_with = "no_estimate_error")]
    estimate_error: bool,
    /// Do not estimate the error of an RK45 run (one run instead of two;
    /// the ratios then carry no `t_n_err`, `f_n_err` and no `unconverged`
    /// check).
    #[arg(long)]
    no_estimate_error: bool,
    /// Also report total energy and the energy dissipated.
    #[arg(long)]
    energy: bool,
    /// Also report the largest forces on contacts 1, N − 1 and N and the
    /// largest kinetic energy of grain N over the whole run (f_n_max,
    /// t_n_max, the far wall's force: what `optimize` minimises with those
    /// objectives; add --until t-end to cover the whole event).
    #[arg(long)]
    maxima: bool,
    /// Also measure the leading pulse between grains A and B (A < B): its
    /// speed from the peak times of their velocities over the distance of
    /// their centres at rest, its largest contact force and its width
    /// (JSON key `wave`); the run goes on until the pulse has passed B.
    #[arg(long, value_name = "A,B")]
    wave: Option<String>,
    /// Also measure the coefficient of restitution of a two-body scene
    /// (two grains with free ends) once they separate (JSON key
    /// `restitution`).
    #[arg(long)]
    restitution: bool,
    /// Write a time series CSV of the --grains-out grains.
    #[arg(long, value_name = "FILE.csv")]
    series: Option<PathBuf>,
    /// Write every K-th step to the series.
    #[arg(long, value_name = "K", default_value_t = 100, requires = "series")]
    every: u64,
    /// Grains in the series, numbered from 1; `N` means the last grain,
    /// `all` every grain.
    #[arg(long, value_name = "LIST", default_value = "1,N", requires = "series")]
    grains_out: String,
    /// Contacts in the series (overlap, rate, applied force, mode): 0 is the
    /// left end, j joins grains j and j + 1, `N` the right end, `all` every
    /// contact.
    #[arg(long, value_name = "LIST", requires = "series")]
    contacts_out: Option<String>,
    /// Sensor grains in the series (the syntax of --grains-out): columns
    /// `sensor_kn_gI`, the mean of grain I's two contact forces, as a gauge
    /// inside a bead reads them.
    #[arg(long, value_name = "LIST", requires = "series")]
    sensors: Option<String>,
    /// With --integrator rk45: write the series from the dense output every
    /// this many µs (RK45 steps are not uniform) [default: --every × the
    /// default Verlet step].
    #[arg(long, value_name = "US", requires = "series", allow_hyphen_values = true)]
    sample_us: Option<f64>,
    /// Stop cleanly after K steps (stop reason `max-steps`), reporting what
    /// was measured.
    #[arg(long, value_name = "K")]
    max_steps: Option<u64>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Table)]
    format: Format,
    /// Verlet ensembles (and extrapolated ones): step 8 realisations at once
    /// in SIMD lanes on this kernel [default: auto, the widest this CPU
    /// runs], or one at a time (scalar). Results are bit-identical on all
    /// but avx512-fast.
    #[arg(long, value_enum, value_name = "KERNEL")]
    kernel: Option<crate::sweep::KernelArg>,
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
            sensors: match &a.sensors {
                Some(list) => parse_numbers_out("sensors", "grain", list, 1, n)?,
                None => Vec::new(),
            },
            sample_us: a.sample_us,
            times: Vec::new(),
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
    let chosen = file_run.overlay(&flags).chooses_integrator();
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
    cfg.wave = match &a.wave {
        Some(w) => Some(parse_wave(w, n)?),
        None => None,
    };
    cfg.restitution = a.restitution;
    if let (hertzchain_integrate::Method::Rk45(_), Some(series)) = (cfg.method, &mut cfg.series)
        && series.sample_us.is_none()
    {
        // (Said, and fixed here so that the series and the note agree.)
        let dt = hertzchain_study::default_sample_us(&spec, series.every)?;
        series.sample_us = Some(dt);
        eprintln!(
            "note: the RK45 series samples the dense output every {dt:.4e} µs (--every {} × the default Verlet \
             step); --sample-us sets the interval",
            series.every
        );
    }
    if let Some(m) = ensemble {
        if cfg.series.is_some() || a.estimate_error {
            bail!("an ensemble ([disorder] ensemble = M) reports ratios: drop --series and --estimate-error");
        }
        let lanes = a.kernel.unwrap_or(crate::sweep::KernelArg::Auto).lanes()?;
        let e = match chosen {
            true => hertzchain_study::ensemble::run_ensemble_on(&spec, &cfg, m, lanes)?,
            false => hertzchain_study::ensemble::run_ensemble_default(&spec, &cfg, m, lanes)?,
        };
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
                // (Every realisation at rest, as a loaded chain without an
                // impulse starts: no ratio to look for.)
                let at_rest = !e.realisations.is_empty()
                    && e.realisations
                        .iter()
                        .all(|r| r.outcome.as_ref().is_some_and(|o| o.t_in_j == 0.0));
                if at_rest {
                    println!("T_N, F_N       none: nothing was struck (T_in = 0: every realisation starts at rest)");
                    return Ok(());
                }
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
                if e.integration == hertzchain_study::ensemble::Integration::Extrapolated {
                    let fell_back = e.realisations.iter().filter(|r| r.fallback.is_some()).count();
                    println!(
                        "integrator     Richardson-extrapolated Verlet ({} and {} × the default step; --integrator rk45 \
                         for the reference){}",
                        hertzchain_study::ensemble::FINE_STEP,
                        2.0 * hertzchain_study::ensemble::FINE_STEP,
                        match fell_back {
                            0 => String::new(),
                            k => format!(", RK45 for {k} whose two runs disagreed"),
                        }
                    );
                }
                use hertzchain_study::batch::ChainPath;
                let count = |p: ChainPath| e.realisations.iter().filter(|r| r.path == p).count();
                let (in_lanes, rerun) = (count(ChainPath::Lanes), count(ChainPath::Rerun));
                if in_lanes + rerun > 0 {
                    let rerun = if rerun > 0 {
                        format!(" ({rerun} of them rerun after a lane met a contact that may slide)")
                    } else {
                        String::new()
                    };
                    println!(
                        "paths          {in_lanes} in SIMD lanes ({}), {} on their own{rerun}",
                        lanes.map_or("scalar", |k| k.name()),
                        e.realisations.len() - in_lanes
                    );
                }
            }
        }
        return Ok(());
    }
    if a.kernel.is_some() {
        bail!(
            "--kernel chooses how an ensemble's realisations are stepped ([disorder] ensemble = M in the scene): \
             this run is one chain"
        );
    }
    // A long run says so before it starts and shows its progress.
    let long = match hertzchain_study::estimate_cost(&spec, &cfg) {
        Ok(e) if e.seconds > watch::LONG_RUN_S => {
            let early = hertzchain_study::stops_at_first_peaks(&spec, &cfg).unwrap_or(false);
            eprintln!("{}", watch::announce(&e, cfg.method.name(), early));
            true
        }
        _ => false,
    };
    // An RK45 run checks itself unless told not to: a rerun 100× tighter
    // is its error estimate, and where that exceeds what the tolerance
    // promises the ratios come from the tighter run or are flagged
    // unconverged (a plain number is never handed back unchecked). A run
    // announced as long is not doubled unasked.
    let rk45 = matches!(cfg.method, hertzchain_integrate::Method::Rk45(_));
    let auto = rk45 && !a.estimate_error && !a.no_estimate_error && !long;
    if rk45 && long && !a.estimate_error && !a.no_estimate_error {
        eprintln!(
            "note: the error of a run this long is not estimated (it would take a second run at a 100× \
             tighter tolerance): add --estimate-error for it"
        );
    }
    let mut w = watch::RunWatch::new(cfg.t_end_us, long);
    let out = if a.estimate_error {
        hertzchain_study::run_with_error_estimate_observed(&spec, &cfg, &mut w)
    } else if auto {
        hertzchain_study::run_checked_observed(&spec, &cfg, &mut w).map(|(out, warning)| {
            if let Some(warning) = warning {
                eprintln!("warning: {warning}");
            }
            out
        })
    } else {
        hertzchain_study::run_observed(&spec, &cfg, &mut w)
    };
    w.finish();
    let out = out?;
    if let (Some(r), hertzchain_integrate::Method::Rk45(s)) = (out.rtol_used, cfg.method) {
        eprintln!(
            "note: the error estimate at rtol {:e} exceeded what it promises ({:.0e} relative); the ratios \
             come from a rerun at rtol {r:e} (rtol_used)",
            s.rtol,
            hertzchain_study::rk45_promise(s.rtol)
        );
    }
    for (which, r) in [("T_N", &out.t_n), ("F_N", &out.f_n)] {
        if r.flag == Some(hertzchain_study::PeakFlag::Unconverged) {
            eprintln!(
                "warning: {which} is not converged: its error estimate stays above the promise down to rtol 1e-14 \
                 (a first peak decided by a grazing event moves with the resolution); do not quote it as a number"
            );
        }
    }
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
    let ratios_only = cfg.series.is_none() && cfg.until != Until::TEnd && out.t_in_j > 0.0 && !cfg.restitution;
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
    if let (Some((ga, gb)), None) = (cfg.wave, &out.wave) {
        bail!(
            "the pulse was not seen at both grains {ga} and {gb} (no velocity peak above the noise floor) before \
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

/// `--wave A,B`: two grains numbered from 1 (`N` the last), A < B.
fn parse_wave(text: &str, n: usize) -> Result<(usize, usize)> {
    let g = parse_numbers_out("wave", "grain", text, 1, n)?;
    match g[..] {
        [a, b] if 1 <= a && a < b && b <= n => Ok((a, b)),
        _ => bail!(
            "--wave {text}: give two grains A,B with 1 ≤ A < B ≤ {n} (this chain's grains), A the nearer to the impulse"
        ),
    }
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

mod print;

pub(crate) use print::{describe, print_table, sig9};
