//! The table a run prints: the chain described in a line, the ratios with
//! their peaks, the error estimate, the integrator's counts and flags.

use super::*;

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

/// A time in µs to 0.1 ns, or with four significant digits below 1 ns.
fn time_us(t: f64) -> String {
    if t == 0.0 || t.abs() >= 1e-3 {
        format!("{t:.4}")
    } else {
        format!("{t:.3e}")
    }
}

pub(crate) fn print_table(spec: &ChainSpec, o: &RunOutcome) {
    // (A value not seen: by t_end, or before the run was cut short.)
    let missing = match o.stop_reason {
        hertzchain_study::Stop::MaxSteps => "not reached within --max-steps",
        hertzchain_study::Stop::Interrupted => "not reached before the interrupt",
        _ => "not reached by t_end",
    };
    let f = |x: Option<f64>| x.map_or(missing.to_string(), sig9);
    let t = |x: Option<f64>| x.map_or("—".to_string(), |x| format!("{x:.4}"));
    let flag = |x: Option<hertzchain_study::PeakFlag>| x.map_or(String::new(), |f| format!("   [{f}]"));
    println!("chain          {}", describe(spec));
    if let Some(e) = o.restitution {
        println!(
            "restitution    e = {}   (the pair separated by {} µs)",
            sig9(e),
            time_us(o.stopped_at_us)
        );
        return print_rest(o);
    }
    if o.t_in_j == 0.0 {
        // A loaded or driven chain started at rest: no input to compare with.
        println!("T_N, F_N       none: nothing was struck (T_in = 0: the chain starts at rest)");
        return print_rest(o);
    }
    println!(
        "T_N            {}   (T_out = {} J at {} µs; T_in = {} J){}",
        f(o.t_n.value),
        f(o.t_out_j),
        t(o.t_n.time_us),
        sig9(o.t_in_j),
        flag(o.t_n.flag)
    );
    println!(
        "F_N            {}   (F_out = {} kN at {} µs; F_in = {} kN at {} µs){}",
        f(o.f_n.value),
        f(o.f_out_kn),
        t(o.f_n.time_us),
        f(o.f_in_kn),
        t(o.f_in_time_us),
        flag(o.f_n.flag)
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
    for (which, fl) in [("T_N", o.t_n.flag), ("F_N", o.f_n.flag)] {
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
            Some(hertzchain_study::PeakFlag::IllPosed) => {
                "is ill-posed on a precompressed lossy chain (the loss law drops a loaded contact's force by ω F0 \
                 at every reversal, so which maximum comes first depends on the resolution): use --maxima \
                 (--until t-end), or a dashpot ([dissipation]) for the loss"
            }
            Some(hertzchain_study::PeakFlag::Unconverged) => {
                "is not converged: its error estimate stays above what the tolerance promises down to rtol 1e-14"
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
    if let (Some(te), Some(fe)) = (o.t_n.err, o.f_n.err) {
        let how = match o.error_basis {
            Some(hertzchain_study::ErrorBasis::LooserBound) => {
                "an upper bound from a 100× looser rerun: rtol is at its floor"
            }
            _ => "from a refined rerun",
        };
        println!("error est.     T_N ± {te:.2e}, F_N ± {fe:.2e} ({how})");
        if let Some(r) = o.rtol_used {
            println!(
                "tightened      the ratios come from rtol {r:e}: the estimate at the run's rtol exceeded its promise"
            );
        }
    }
    println!(
        "integrator     {}, dt = {:.6e} µs, {} steps, stopped at {} µs ({})",
        o.integrator,
        o.dt_us,
        o.steps,
        time_us(o.stopped_at_us),
        o.stop_reason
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
    if let Some(w) = &o.wave {
        println!(
            "wave           speed {} mm/µs, peak force {} kN, width {} grains (FWHM); peak velocity {} mm/µs; \
             peaks at {} and {} µs",
            sig9(w.speed_mm_per_us),
            sig9(w.peak_force_kn),
            w.width_grains.map_or("not seen".to_string(), sig9),
            sig9(w.peak_velocity_mm_per_us),
            time_us(w.time_a_us),
            time_us(w.time_b_us)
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
