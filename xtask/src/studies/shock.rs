//! Dissipative shocks: the left wall moves into a chain of 5 mm SiC grains
//! at a constant velocity V_p (a ramp far longer than the run), the
//! contacts damped by a dashpot γ dδ/dt. The predictions, derived here:
//!
//! - the jump conditions of a steady front (mass: D δ_s = V_p a; momentum:
//!   k δ_s^{3/2} = m V_p D/a), so δ_s = (m V_p²/k)^{2/5} and D = V_p a/δ_s
//!   whatever γ;
//! - the energy: per grain swept the piston does m V_p², the grain keeps
//!   ½ m V_p² and its contact m V_p²/(n + 1), so the front dissipates
//!   (n − 1)/(2(n + 1)) = 1/10 of the work for Hertz, whatever γ;
//! - the critical viscosity: behind the front the chain relaxes to δ_s
//!   through the modes e^{σ (t − i a/D)} of the linearized chain, which solve
//!   m σ² = (K + γ σ) 4 sinh²(σ a/(2D)) with K = (3/2) k δ_s^{1/2}; the
//!   profile is oscillatory while the complex pair (from the phonon whose
//!   phase speed is D) decays more slowly than the real mode, monotonic
//!   beyond the γ_c where the two decay rates cross (Herbold & Nesterenko
//!   find the transition numerically for the discrete chain and from the
//!   long-wave approximation).

use std::fmt::Write as _;
use std::ops::{Add, Mul, Sub};

use anyhow::{Context, Result};

use super::{Ctx, Outcome, Series, list, num, range};

const RHO: f64 = 3.2;
const D: f64 = 0.003266;
const R: f64 = 5.0;
/// Grains: the front is measured between grains 50 and 100 and reaches
/// about grain 150 by the end of the run.
const GRAINS: usize = 200;

fn mass() -> f64 {
    RHO * 4.0 / 3.0 * std::f64::consts::PI * R.powi(3)
}

fn k() -> f64 {
    (R / 2.0).sqrt() / D
}

/// The jump conditions: (δ_s, D, F_s) for piston velocity `vp`.
fn jump(vp: f64) -> (f64, f64, f64) {
    let ds = (mass() * vp * vp / k()).powf(0.4);
    (ds, vp * 2.0 * R / ds, k() * ds.powf(1.5))
}

#[derive(Clone, Copy, Debug)]
struct C(f64, f64);

impl Add for C {
    type Output = C;
    fn add(self, o: C) -> C {
        C(self.0 + o.0, self.1 + o.1)
    }
}
impl Sub for C {
    type Output = C;
    fn sub(self, o: C) -> C {
        C(self.0 - o.0, self.1 - o.1)
    }
}
impl Mul for C {
    type Output = C;
    fn mul(self, o: C) -> C {
        C(self.0 * o.0 - self.1 * o.1, self.0 * o.1 + self.1 * o.0)
    }
}
impl C {
    fn scale(self, s: f64) -> C {
        C(self.0 * s, self.1 * s)
    }
    fn div(self, o: C) -> C {
        let d = o.0 * o.0 + o.1 * o.1;
        C((self.0 * o.0 + self.1 * o.1) / d, (self.1 * o.0 - self.0 * o.1) / d)
    }
    fn sinh(self) -> C {
        C(self.0.sinh() * self.1.cos(), self.0.cosh() * self.1.sin())
    }
    fn cosh(self) -> C {
        C(self.0.cosh() * self.1.cos(), self.0.sinh() * self.1.sin())
    }
}

/// The linearized tail behind the front of piston velocity `vp`.
struct Tail {
    m: f64,
    stiffness: f64,
    tau: f64,
}

impl Tail {
    fn new(vp: f64) -> Tail {
        let (ds, d, _) = jump(vp);
        Tail {
            m: mass(),
            stiffness: 1.5 * k() * ds.sqrt(),
            tau: 2.0 * R / d,
        }
    }

    /// h(σ) = m σ² − (K + γσ) 4 sinh²(στ/2) and its derivative.
    fn h(&self, s: C, g: f64) -> (C, C) {
        let (sh, ch) = ((s.scale(self.tau / 2.0)).sinh(), (s.scale(self.tau / 2.0)).cosh());
        let kk = C(self.stiffness, 0.0) + s.scale(g);
        let value = (s * s).scale(self.m) - (kk * sh * sh).scale(4.0);
        let slope = s.scale(2.0 * self.m) - (sh * sh).scale(4.0 * g) - (kk * sh * ch).scale(4.0 * self.tau);
        (value, slope)
    }

    /// The decay rate of the real mode: the root p of
    /// (K − γp) 4 sinh²(pτ/2) = m p² in (0, K/γ).
    fn real_rate(&self, g: f64) -> f64 {
        let f = |p: f64| (self.stiffness - g * p) * 4.0 * (p * self.tau / 2.0).sinh().powi(2) - self.m * p * p;
        let (mut lo, mut hi) = (1e-12, (self.stiffness / g).min(100.0 / self.tau));
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if f(mid) > 0.0 { lo = mid } else { hi = mid }
        }
        lo
    }

    /// The critical viscosity: the complex pair followed by Newton's method
    /// from the undamped phonon (sin x = r x, r = √(m/(K τ²)) < 1 behind a
    /// shock, σ = 2ix/τ) up in γ, until its decay rate reaches the real
    /// mode's; then bisection on γ.
    fn critical(&self) -> Result<f64> {
        let r = (self.m / (self.stiffness * self.tau * self.tau)).sqrt();
        let (mut lo, mut hi) = (1e-9, std::f64::consts::PI);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if mid.sin() - r * mid > 0.0 { lo = mid } else { hi = mid }
        }
        let newton = |mut s: C, g: f64| {
            for _ in 0..60 {
                let (v, d) = self.h(s, g);
                s = s - v.div(d);
            }
            s
        };
        let mut s = C(0.0, 2.0 * lo / self.tau);
        let scale = (self.m * self.stiffness).sqrt();
        let step = scale / 2000.0;
        let mut g = 0.0;
        let gap = |s: C, g: f64| -s.0 - self.real_rate(g);
        loop {
            let next = newton(s, g + step);
            if gap(next, g + step) >= 0.0 {
                // Bisect on γ in [g, g + step], continuing from s.
                let (mut a, mut b) = (g.max(1e-9), g + step);
                for _ in 0..50 {
                    let mid = 0.5 * (a + b);
                    if gap(newton(s, mid), mid) >= 0.0 {
                        b = mid
                    } else {
                        a = mid
                    }
                }
                return Ok(0.5 * (a + b));
            }
            (s, g) = (next, g + step);
            if g > 20.0 * scale {
                return None.context("no critical viscosity found below 20 √(m K)");
            }
        }
    }
}

fn scene(vp: f64, gamma: f64, t_end: f64, grains: usize) -> String {
    // A ramp of 2 mm over 2 mm / V_p: constant velocity for the whole run.
    format!(
        "# A piston (the left wall at constant velocity) into a viscously damped chain.\n\
         [chain]\nkind = \"monodisperse\"\ngrains = {grains}\nradius_mm = {R}\n\n\
         [right]\nkind = \"free\"\n\n\
         [dissipation]\nmodel = \"viscous\"\ngamma = {gamma}\n\n\
         [left.motion]\nkind = \"ramp\"\namplitude_mm = 2.0\nduration_us = {}\n\n\
         [run]\nt_end_us = {t_end}\nuntil = \"t-end\"\n",
        2.0 / vp
    )
}

/// The run's end: the front at about grain 150.
fn t_end(vp: f64) -> f64 {
    150.0 * 2.0 * R / jump(vp).1
}

/// A Verlet series of every grain and contact: the front's speed (the
/// times grains 50 and 100 first reach V_p/2), the largest contact force on
/// contacts 50–100 over F_s, and the mean overlap of contacts 20–80 at the
/// end over δ_s.
fn front(ctx: &Ctx, name: &str, vp: f64, gamma: f64) -> Result<(f64, f64, f64, String)> {
    let path = ctx.scene(name, &scene(vp, gamma, t_end(vp), GRAINS))?;
    let csv = ctx.p(&format!("{name}.csv"));
    ctx.series_all(&path, &csv, &["--contacts-out", "all", "--every", "20"])?;
    let s = Series::read(&csv)?;
    let t = s.col("t_us")?;
    let crossing = |g: usize| -> Result<f64> {
        let v = s.col(&format!("v_mm_per_us_g{g}"))?;
        let i = s
            .rows
            .iter()
            .position(|r| r[v] >= 0.5 * vp)
            .with_context(|| format!("grain {g} never reached V_p/2"))?;
        let (a, b) = (&s.rows[i - 1], &s.rows[i]);
        Ok(a[t] + (0.5 * vp - a[v]) / (b[v] - a[v]) * (b[t] - a[t]))
    };
    let speed = 50.0 * 2.0 * R / (crossing(100)? - crossing(50)?);
    let (ds, _, fs) = jump(vp);
    let forces: Vec<usize> = (50..=100)
        .map(|j| s.col(&format!("force_kn_c{j}")))
        .collect::<Result<_>>()?;
    let fmax = s
        .rows
        .iter()
        .flat_map(|r| forces.iter().map(move |&c| r[c]))
        .fold(f64::NEG_INFINITY, f64::max);
    let last = s.rows.last().context("empty series")?;
    let overlaps: Vec<usize> = (20..=80)
        .map(|j| s.col(&format!("delta_mm_c{j}")))
        .collect::<Result<_>>()?;
    let mean = overlaps.iter().map(|&c| last[c]).sum::<f64>() / overlaps.len() as f64;
    Ok((speed, fmax / fs - 1.0, mean / ds, csv))
}

/// The dissipated share of the piston's work by RK45 at `t` (µs).
fn dissipated_share(ctx: &Ctx, name: &str, vp: f64, gamma: f64, t: f64, grains: usize) -> Result<f64> {
    let path = ctx.scene(name, &scene(vp, gamma, t, grains))?;
    let r = ctx.run(&path, &["--energy", "--integrator", "rk45"])?;
    Ok(num(&r, &["dissipated_j"])? / num(&r, &["work_in_j"])?)
}

pub(crate) fn run(ctx: &Ctx) -> Result<Outcome> {
    let mut out = Outcome::default();
    let vp = 0.001;
    let gc = Tail::new(vp).critical()?;
    let (ds, d, fs) = jump(vp);
    let mut evidence = format!(
        "V_p = {vp} mm/µs: δ_s = {ds:.6e} mm, D = {d:.5} mm/µs, F_s = {fs:.5} kN; the linearized tail's \
         critical viscosity γ_c = {gc:.3} kN·µs/mm (√(m K) = {:.2}).\n\n\
         | V_p, mm/µs | γ, kN·µs/mm | γ/γ_c | D (measured), mm/µs | D (jump conditions) | largest force / F_s − 1 | mean δ behind / δ_s |\n\
         |---|---|---|---|---|---|---|\n",
        (mass() * Tail::new(vp).stiffness).sqrt()
    );
    let factors: &[f64] = if ctx.quick {
        &[0.25, 2.0]
    } else {
        &[0.25, 0.5, 2.0, 4.0]
    };
    let (mut below, mut above, mut compression) = (Vec::new(), Vec::new(), Vec::new());
    let mut spacetime = None;
    for &f in factors {
        let name = format!("vp{vp}_gamma{f}gc");
        let (speed, over, comp, csv) = front(ctx, &name, vp, f * gc)?;
        writeln!(
            evidence,
            "| {vp} | {:.2} | {f} | {speed:.5} | {d:.5} | {over:.2e} | {comp:.6} |",
            f * gc
        )?;
        if f < 1.0 {
            below.push(over)
        } else {
            above.push(over)
        }
        compression.push(comp);
        if f == 0.25 {
            spacetime = Some(csv);
        }
    }
    out.claim(
        "critical-viscosity",
        format!(
            "γ_c = {gc:.2} kN·µs/mm; force overshoot {} below it, {} above",
            list(&below, 3, false),
            list(&above, 1, true)
        ),
        &[("oscillatory_below", &below), ("monotonic_above", &above)],
    );
    // The front's speed against the piston's (monotonic fronts, 2 γ_c).
    let vps: &[f64] = if ctx.quick { &[0.001] } else { &[0.0005, 0.001, 0.002] };
    let mut speed_ratios = Vec::new();
    for &v in vps {
        let g = 2.0 * Tail::new(v).critical()?;
        let (speed, over, comp, _) = front(ctx, &format!("vp{v}_speed"), v, g)?;
        let dj = jump(v).1;
        writeln!(
            evidence,
            "| {v} | {g:.2} | 2 | {speed:.5} | {dj:.5} | {over:.2e} | {comp:.6} |"
        )?;
        speed_ratios.push(speed / dj);
        compression.push(comp);
    }
    out.claim(
        "front-speed",
        format!(
            "D / (V_p a/δ_s) = {} at V_p = {vps:?} mm/µs",
            list(&speed_ratios, 5, false)
        ),
        &[("value", &speed_ratios)],
    );
    let (lo, hi) = range(&compression);
    out.claim(
        "compression",
        format!("mean overlap behind the front / δ_s from {lo:.6} to {hi:.6} over every run"),
        &[("value", &compression)],
    );
    // The dissipated share: RK45 at two end times, extrapolated in 1/t
    // (the piston's start costs a fixed amount).
    let mut shares = Vec::new();
    for f in [2.0, 8.0] {
        let t1 = t_end(vp);
        let s1 = dissipated_share(ctx, &format!("energy_gamma{f}gc_t1"), vp, f * gc, t1, GRAINS)?;
        let s2 = dissipated_share(ctx, &format!("energy_gamma{f}gc_t2"), vp, f * gc, t1 / 2.0, GRAINS)?;
        // s(t) = s∞ + c/t: s∞ = 2 s(t1) − s(t1/2).
        let share = 2.0 * s1 - s2;
        writeln!(
            evidence,
            "\nDissipated share of the work at γ = {f} γ_c: {s2:.5} at {:.0} µs, {s1:.5} at {t1:.0} µs, {share:.5} extrapolated.",
            t1 / 2.0
        )?;
        shares.push(share);
    }
    // The same at 8 γ_c over twice the distance (N = 400, the front at
    // grains 150 and 300): the wide front of strong damping, steady later.
    {
        let t1 = 2.0 * t_end(vp);
        let s1 = dissipated_share(ctx, "energy_gamma8gc_long_t1", vp, 8.0 * gc, t1, 2 * GRAINS)?;
        let s2 = dissipated_share(ctx, "energy_gamma8gc_long_t2", vp, 8.0 * gc, t1 / 2.0, 2 * GRAINS)?;
        writeln!(
            evidence,
            "\nAt γ = 8 γ_c over twice the distance (N = {}): {s2:.5} at {:.0} µs, {s1:.5} at {t1:.0} µs, {:.5} extrapolated.",
            2 * GRAINS,
            t1 / 2.0,
            2.0 * s1 - s2
        )?;
    }
    out.claim(
        "dissipated-tenth",
        format!(
            "{} of the piston's work (γ = 2 and 8 γ_c, extrapolated in 1/t)",
            list(&shares, 5, false)
        ),
        &[("value", &shares)],
    );
    if let Some(csv) = spacetime {
        ctx.spacetime(
            &mut out,
            &csv,
            "spacetime_oscillatory.png",
            "v",
            "Grain velocity against grain and time at γ = γ_c/4: the front and the oscillations it leaves behind",
        )?;
    }
    out.evidence = evidence;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_jump_conditions_balance_mass_and_momentum() {
        let (ds, d, fs) = jump(0.001);
        assert!((d * ds - 0.001 * 2.0 * R).abs() < 1e-15);
        assert!((fs - mass() * 0.001 * d / (2.0 * R)).abs() < 1e-12 * fs);
    }

    #[test]
    fn the_tail_is_subsonic_and_the_critical_viscosity_a_crossing_of_decay_rates() {
        let tail = Tail::new(0.001);
        // Behind a Hertz shock D/c = √(2/3) exactly: r² = m/(K τ²) = 2/3.
        assert!((tail.m / (tail.stiffness * tail.tau * tail.tau) - 2.0 / 3.0).abs() < 1e-12);
        let gc = tail.critical().unwrap();
        assert!(gc > 0.0 && gc < 20.0 * (tail.m * tail.stiffness).sqrt());
    }
}
