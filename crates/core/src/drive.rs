//! Prescribed wall motions and time-dependent forces on grains.
//!
//! Positions, velocities and forces point along the chain axis, positive
//! towards grain N (as displacements do everywhere). A wall's motion u(t)
//! is its displacement from where it starts (its place in the static
//! equilibrium of a loaded chain).

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

use crate::{Error, Result};

/// How a wall moves: u(t), mm, with u(0) = 0.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Motion {
    /// u = A sin(2π f t) for 0 ≤ t ≤ duration (default: the whole run);
    /// after it the wall stays where the sine left it.
    Sine {
        /// A, mm (finite, ≠ 0).
        amplitude_mm: f64,
        /// f, kHz (cycles per ms; finite, > 0).
        frequency_khz: f64,
        /// How long the wall shakes, µs (finite, > 0; default: forever).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        duration_us: Option<f64>,
    },
    /// u = A t / T for t ≤ T, then A: the wall moves at A/T and stops.
    Ramp {
        /// A, mm (finite, ≠ 0).
        amplitude_mm: f64,
        /// T, µs (finite, > 0).
        duration_us: f64,
    },
    /// u = A sin²(π t / T) for t ≤ T, then 0: the wall moves out by A and
    /// back (a smooth displacement pulse).
    Pulse {
        /// A, mm (finite, ≠ 0).
        amplitude_mm: f64,
        /// T, µs (finite, > 0).
        duration_us: f64,
    },
    /// u linear between the points (t_us, u_mm), which start at (0, 0);
    /// after the last point the wall stays there.
    Table {
        /// Times, µs, strictly increasing from 0.
        t_us: Vec<f64>,
        /// Displacements, mm, the first 0.
        u_mm: Vec<f64>,
    },
}

/// A time-dependent external force on one grain, kN.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Forcing {
    /// F = A sin(π (t − t0) / T) for t0 ≤ t ≤ t0 + T, else 0.
    HalfSine {
        /// The grain, counted from 1.
        grain: usize,
        /// A, kN (finite, ≠ 0).
        amplitude_kn: f64,
        /// T, µs (finite, > 0).
        duration_us: f64,
        /// t0, µs (finite, ≥ 0; default 0).
        #[serde(default)]
        start_us: f64,
    },
    /// F = A for t0 ≤ t < t0 + T (T default: forever), else 0.
    Step {
        /// The grain, counted from 1.
        grain: usize,
        /// A, kN (finite, ≠ 0).
        amplitude_kn: f64,
        /// T, µs (finite, > 0; default: forever).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        duration_us: Option<f64>,
        /// t0, µs (finite, ≥ 0; default 0).
        #[serde(default)]
        start_us: f64,
    },
    /// F linear between the points (t_us, f_kn), 0 outside them.
    Table {
        /// The grain, counted from 1.
        grain: usize,
        /// Times, µs, strictly increasing, ≥ 0.
        t_us: Vec<f64>,
        /// Forces, kN.
        f_kn: Vec<f64>,
    },
}

/// Wall motions and forces on grains: what drives a chain from outside.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Drive {
    /// The left wall's motion.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub left: Option<Motion>,
    /// The right wall's motion.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub right: Option<Motion>,
    /// Forces on grains.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub forces: Vec<Forcing>,
}

/// Position, velocity and acceleration of a moving wall.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WallState {
    /// u, mm.
    pub u_mm: f64,
    /// du/dt, mm/µs.
    pub v_mm_per_us: f64,
    /// d²u/dt², mm/µs².
    pub a_mm_per_us2: f64,
}

fn finite_nonzero(name: &str, v: f64, what: &str) -> Result<()> {
    if v.is_finite() && v != 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(name, v, format!("{what} must be finite and ≠ 0")))
    }
}

fn positive(name: &str, v: f64, what: &str) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(name, v, format!("{what} must be finite and > 0")))
    }
}

fn check_table(name: &str, t: &[f64], y: &[f64], y_name: &str) -> Result<()> {
    if t.len() != y.len() || t.len() < 2 {
        return Err(Error::LengthMismatch {
            name: format!("{name} {y_name}"),
            got: y.len(),
            expected: t.len(),
            why: "a table has at least two points, one value per time t_us".into(),
        });
    }
    for (i, (&ti, &yi)) in t.iter().zip(y).enumerate() {
        if !(ti.is_finite() && ti >= 0.0) {
            return Err(Error::invalid(
                format!("{name} t_us[{i}]"),
                ti,
                "times must be finite and ≥ 0 (µs)",
            ));
        }
        if i > 0 && !(ti > t[i - 1]) {
            return Err(Error::invalid(
                format!("{name} t_us[{i}]"),
                ti,
                "times must increase strictly",
            ));
        }
        if !yi.is_finite() {
            return Err(Error::invalid(
                format!("{name} {y_name}[{i}]"),
                yi,
                "values must be finite",
            ));
        }
    }
    Ok(())
}

/// Linear interpolation in a validated table: (value, slope) at t; `left`
/// takes the slope of the segment ending at t when t is a knot.
fn interp(t: &[f64], y: &[f64], x: f64, left: bool) -> Option<(f64, f64)> {
    let last = t.len() - 1;
    if x < t[0] || x > t[last] || (left && x == t[0]) || (!left && x == t[last]) {
        return None;
    }
    // The segment [t_j, t_{j+1}] holding x (the one ending at x when `left`).
    let j = match t.binary_search_by(|p| p.total_cmp(&x)) {
        Ok(j) if left => j - 1,
        Ok(j) => j,
        Err(j) => j - 1,
    };
    let slope = (y[j + 1] - y[j]) / (t[j + 1] - t[j]);
    Some((y[j] + slope * (x - t[j]), slope))
}

impl Motion {
    fn validate(&self, name: &str) -> Result<()> {
        match self {
            Motion::Sine {
                amplitude_mm,
                frequency_khz,
                duration_us,
            } => {
                finite_nonzero(&format!("{name} amplitude_mm"), *amplitude_mm, "an amplitude")?;
                positive(&format!("{name} frequency_khz"), *frequency_khz, "a frequency")?;
                if let Some(d) = duration_us {
                    positive(&format!("{name} duration_us"), *d, "a duration")?;
                }
            }
            Motion::Ramp {
                amplitude_mm,
                duration_us,
            }
            | Motion::Pulse {
                amplitude_mm,
                duration_us,
            } => {
                finite_nonzero(&format!("{name} amplitude_mm"), *amplitude_mm, "an amplitude")?;
                positive(&format!("{name} duration_us"), *duration_us, "a duration")?;
            }
            Motion::Table { t_us, u_mm } => {
                check_table(name, t_us, u_mm, "u_mm")?;
                if t_us[0] != 0.0 {
                    return Err(Error::invalid(
                        format!("{name} t_us[0]"),
                        t_us[0],
                        "a wall's table starts at t = 0 (where the wall is at rest, u = 0)",
                    ));
                }
                if u_mm[0] != 0.0 {
                    return Err(Error::invalid(
                        format!("{name} u_mm[0]"),
                        u_mm[0],
                        "a wall's table starts at u = 0 (its place at t = 0)",
                    ));
                }
            }
        }
        Ok(())
    }

    /// The wall at time t ≥ 0; `left` takes the left limit at a kink.
    pub fn at(&self, t: f64, left: bool) -> WallState {
        match *self {
            Motion::Sine {
                amplitude_mm: a,
                frequency_khz: f,
                duration_us,
            } => {
                let w = 2.0 * PI * f * 1e-3;
                let end = duration_us.unwrap_or(f64::INFINITY);
                let moving = t < end || (left && t == end);
                let s = t.min(end);
                WallState {
                    u_mm: a * (w * s).sin(),
                    v_mm_per_us: if moving { a * w * (w * s).cos() } else { 0.0 },
                    a_mm_per_us2: if moving { -a * w * w * (w * s).sin() } else { 0.0 },
                }
            }
            Motion::Ramp {
                amplitude_mm: a,
                duration_us: d,
            } => {
                let moving = t < d || (left && t == d);
                WallState {
                    u_mm: a * (t / d).min(1.0),
                    v_mm_per_us: if moving { a / d } else { 0.0 },
                    a_mm_per_us2: 0.0,
                }
            }
            Motion::Pulse {
                amplitude_mm: a,
                duration_us: d,
            } => {
                if t > d || (!left && t == d) {
                    return WallState::default();
                }
                let k = PI / d;
                let x = k * t;
                WallState {
                    u_mm: a * x.sin() * x.sin(),
                    v_mm_per_us: a * k * (2.0 * x).sin(),
                    a_mm_per_us2: 2.0 * a * k * k * (2.0 * x).cos(),
                }
            }
            Motion::Table { ref t_us, ref u_mm } => match interp(t_us, u_mm, t, left) {
                Some((u, v)) => WallState {
                    u_mm: u,
                    v_mm_per_us: v,
                    a_mm_per_us2: 0.0,
                },
                None => WallState {
                    u_mm: *u_mm.last().expect("validated: ≥ 2 points"),
                    ..WallState::default()
                },
            },
        }
    }

    /// Times where u(t) is not smooth (a velocity or acceleration jump), µs.
    pub fn breakpoints(&self) -> Vec<f64> {
        match self {
            Motion::Sine { duration_us, .. } => duration_us.iter().copied().collect(),
            Motion::Ramp { duration_us, .. } | Motion::Pulse { duration_us, .. } => vec![*duration_us],
            Motion::Table { t_us, .. } => t_us[1..].to_vec(),
        }
    }

    /// The fastest the wall moves, mm/µs.
    pub fn max_speed_mm_per_us(&self) -> f64 {
        match self {
            Motion::Sine {
                amplitude_mm,
                frequency_khz,
                ..
            } => (amplitude_mm * 2.0 * PI * frequency_khz * 1e-3).abs(),
            Motion::Ramp {
                amplitude_mm,
                duration_us,
            } => (amplitude_mm / duration_us).abs(),
            Motion::Pulse {
                amplitude_mm,
                duration_us,
            } => (amplitude_mm * PI / duration_us).abs(),
            Motion::Table { t_us, u_mm } => t_us
                .windows(2)
                .zip(u_mm.windows(2))
                .map(|(t, u)| ((u[1] - u[0]) / (t[1] - t[0])).abs())
                .fold(0.0, f64::max),
        }
    }

    /// The farthest the wall moves from its start, mm.
    pub fn max_displacement_mm(&self) -> f64 {
        match self {
            Motion::Sine { amplitude_mm, .. }
            | Motion::Ramp { amplitude_mm, .. }
            | Motion::Pulse { amplitude_mm, .. } => amplitude_mm.abs(),
            Motion::Table { u_mm, .. } => u_mm.iter().fold(0.0, |m, u| m.max(u.abs())),
        }
    }

    /// The period of a sine, µs.
    pub fn period_us(&self) -> Option<f64> {
        match self {
            Motion::Sine { frequency_khz, .. } => Some(1e3 / frequency_khz),
            _ => None,
        }
    }
}

impl Forcing {
    /// The grain pushed, 0-based.
    pub fn grain_index(&self) -> usize {
        match self {
            Forcing::HalfSine { grain, .. } | Forcing::Step { grain, .. } | Forcing::Table { grain, .. } => {
                grain.saturating_sub(1)
            }
        }
    }

    fn validate(&self, name: &str, grains: usize) -> Result<()> {
        let g = match self {
            Forcing::HalfSine { grain, .. } | Forcing::Step { grain, .. } | Forcing::Table { grain, .. } => *grain,
        };
        if !(1..=grains).contains(&g) {
            return Err(Error::invalid(
                format!("{name} grain"),
                g as f64,
                format!("the grain is counted from 1 and the chain has {grains}"),
            ));
        }
        match self {
            Forcing::HalfSine {
                amplitude_kn,
                duration_us,
                start_us,
                ..
            } => {
                finite_nonzero(&format!("{name} amplitude_kn"), *amplitude_kn, "an amplitude")?;
                positive(&format!("{name} duration_us"), *duration_us, "a duration")?;
                start(name, *start_us)?;
            }
            Forcing::Step {
                amplitude_kn,
                duration_us,
                start_us,
                ..
            } => {
                finite_nonzero(&format!("{name} amplitude_kn"), *amplitude_kn, "an amplitude")?;
                if let Some(d) = duration_us {
                    positive(&format!("{name} duration_us"), *d, "a duration")?;
                }
                start(name, *start_us)?;
            }
            Forcing::Table { t_us, f_kn, .. } => check_table(name, t_us, f_kn, "f_kn")?,
        }
        Ok(())
    }

    /// The force at t, kN; `left` takes the left limit at a jump.
    pub fn at(&self, t: f64, left: bool) -> f64 {
        match *self {
            Forcing::HalfSine {
                amplitude_kn: a,
                duration_us: d,
                start_us: t0,
                ..
            } => {
                if t < t0 || t > t0 + d {
                    0.0
                } else {
                    a * (PI * (t - t0) / d).sin()
                }
            }
            Forcing::Step {
                amplitude_kn: a,
                duration_us,
                start_us: t0,
                ..
            } => {
                let end = t0 + duration_us.unwrap_or(f64::INFINITY);
                let on = if left { t > t0 && t <= end } else { t >= t0 && t < end };
                if on { a } else { 0.0 }
            }
            Forcing::Table { ref t_us, ref f_kn, .. } => interp(t_us, f_kn, t, left).map_or(0.0, |(f, _)| f),
        }
    }

    /// ∫ F dt from 0 to t, kN·µs (the impulse given so far).
    pub fn impulse_to(&self, t: f64) -> f64 {
        match *self {
            Forcing::HalfSine {
                amplitude_kn: a,
                duration_us: d,
                start_us: t0,
                ..
            } => {
                let s = (t - t0).clamp(0.0, d);
                a * d / PI * (1.0 - (PI * s / d).cos())
            }
            Forcing::Step {
                amplitude_kn: a,
                duration_us,
                start_us: t0,
                ..
            } => a * (t - t0).clamp(0.0, duration_us.unwrap_or(f64::INFINITY)),
            Forcing::Table { ref t_us, ref f_kn, .. } => {
                let mut sum = 0.0;
                for j in 0..t_us.len() - 1 {
                    let (ta, tb) = (t_us[j], t_us[j + 1]);
                    if t <= ta {
                        break;
                    }
                    let e = t.min(tb);
                    let slope = (f_kn[j + 1] - f_kn[j]) / (tb - ta);
                    let fe = f_kn[j] + slope * (e - ta);
                    sum += 0.5 * (f_kn[j] + fe) * (e - ta);
                }
                sum
            }
        }
    }

    /// The mean force over [t0, t1] (t1 > t0), kN: exact for every kind.
    pub fn mean(&self, t0: f64, t1: f64) -> f64 {
        (self.impulse_to(t1) - self.impulse_to(t0)) / (t1 - t0)
    }

    /// Times where F(t) is not smooth, µs.
    pub fn breakpoints(&self) -> Vec<f64> {
        match self {
            Forcing::HalfSine {
                duration_us, start_us, ..
            } => vec![*start_us, start_us + duration_us],
            Forcing::Step {
                duration_us, start_us, ..
            } => std::iter::once(*start_us)
                .chain(duration_us.map(|d| start_us + d))
                .collect(),
            Forcing::Table { t_us, .. } => t_us.clone(),
        }
    }

    /// The largest |F|, kN.
    pub fn max_abs_kn(&self) -> f64 {
        match self {
            Forcing::HalfSine { amplitude_kn, .. } | Forcing::Step { amplitude_kn, .. } => amplitude_kn.abs(),
            Forcing::Table { f_kn, .. } => f_kn.iter().fold(0.0, |m, f| m.max(f.abs())),
        }
    }

    /// The impulse |∫F dt| over the whole force, kN·µs, if it ends.
    pub fn total_impulse(&self) -> Option<f64> {
        match self {
            Forcing::Step { duration_us: None, .. } => None,
            f => {
                let end = f.breakpoints().last().copied().unwrap_or(0.0);
                Some(f.impulse_to(end).abs())
            }
        }
    }
}

fn start(name: &str, t0: f64) -> Result<()> {
    if t0.is_finite() && t0 >= 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(
            format!("{name} start_us"),
            t0,
            "a start time must be finite and ≥ 0 (µs)",
        ))
    }
}

impl Drive {
    /// Whether anything drives the chain.
    pub fn is_empty(&self) -> bool {
        self.left.is_none() && self.right.is_none() && self.forces.is_empty()
    }

    pub(crate) fn validate(&self, grains: usize) -> Result<()> {
        if let Some(m) = &self.left {
            m.validate("left.motion")?;
        }
        if let Some(m) = &self.right {
            m.validate("right.motion")?;
        }
        for (i, f) in self.forces.iter().enumerate() {
            f.validate(&format!("force[{}]", i + 1), grains)?;
        }
        Ok(())
    }

    /// Every time where the drive is not smooth, sorted, µs.
    pub fn breakpoints(&self) -> Vec<f64> {
        let mut b: Vec<f64> = self
            .left
            .iter()
            .chain(&self.right)
            .flat_map(Motion::breakpoints)
            .chain(self.forces.iter().flat_map(Forcing::breakpoints))
            .filter(|t| *t > 0.0)
            .collect();
        b.sort_by(f64::total_cmp);
        b.dedup();
        b
    }

    /// The sine period of a wall drive (the left wall's first), µs.
    pub fn period_us(&self) -> Option<f64> {
        self.left.iter().chain(&self.right).find_map(Motion::period_us)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn motions_are_consistent_derivatives() {
        let ms = [
            Motion::Sine {
                amplitude_mm: 1e-3,
                frequency_khz: 50.0,
                duration_us: Some(30.0),
            },
            Motion::Ramp {
                amplitude_mm: -2e-3,
                duration_us: 7.0,
            },
            Motion::Pulse {
                amplitude_mm: 1e-3,
                duration_us: 5.0,
            },
            Motion::Table {
                t_us: vec![0.0, 1.0, 3.0],
                u_mm: vec![0.0, 1e-3, -1e-3],
            },
        ];
        for m in &ms {
            m.validate("m").unwrap();
            assert_eq!(m.at(0.0, false).u_mm, 0.0);
            for t in [0.3, 0.77, 2.2, 4.1, 6.5, 29.0] {
                let h = 1e-6;
                let (a, b) = (m.at(t - h, false), m.at(t + h, false));
                let v = (b.u_mm - a.u_mm) / (2.0 * h);
                let s = m.at(t, false);
                assert!((v - s.v_mm_per_us).abs() < 1e-7 * m.max_speed_mm_per_us(), "{m:?} {t}");
                let acc = (b.v_mm_per_us - a.v_mm_per_us) / (2.0 * h);
                assert!(
                    (acc - s.a_mm_per_us2).abs() < 1e-6 * m.max_speed_mm_per_us(),
                    "{m:?} {t}"
                );
                assert!(s.u_mm.abs() <= m.max_displacement_mm() * (1.0 + 1e-12));
            }
        }
    }

    #[test]
    fn force_impulses_integrate_the_force() {
        let fs = [
            Forcing::HalfSine {
                grain: 1,
                amplitude_kn: 0.3,
                duration_us: 4.0,
                start_us: 1.0,
            },
            Forcing::Step {
                grain: 1,
                amplitude_kn: -0.1,
                duration_us: Some(2.0),
                start_us: 0.5,
            },
            Forcing::Table {
                grain: 1,
                t_us: vec![1.0, 2.0, 4.0],
                f_kn: vec![0.2, 0.5, -0.1],
            },
        ];
        for f in &fs {
            f.validate("f", 3).unwrap();
            // Midpoint rule on a fine grid, against the closed form.
            let n = 200_000;
            let t1 = 6.0;
            let q: f64 = (0..n)
                .map(|i| f.at((i as f64 + 0.5) * t1 / n as f64, false))
                .sum::<f64>()
                * t1
                / n as f64;
            assert!((q - f.impulse_to(t1)).abs() < 1e-5, "{f:?}: {q} {}", f.impulse_to(t1));
            assert!((f.total_impulse().unwrap() - f.impulse_to(t1).abs()).abs() < 1e-14);
        }
        assert_eq!(fs[1].at(0.5, false), -0.1);
        assert_eq!(fs[1].at(0.5, true), 0.0);
        assert_eq!(fs[1].at(2.5, false), 0.0);
        assert_eq!(fs[1].at(2.5, true), -0.1);
    }

    #[test]
    fn bad_drives_are_refused_by_name() {
        let e = Motion::Table {
            t_us: vec![0.0, 1.0, 1.0],
            u_mm: vec![0.0, 1.0, 2.0],
        }
        .validate("left.motion")
        .unwrap_err()
        .to_string();
        assert!(e.contains("t_us[2]") && e.contains("increase"), "{e}");
        let e = Forcing::Step {
            grain: 4,
            amplitude_kn: 1.0,
            duration_us: None,
            start_us: 0.0,
        }
        .validate("force[1]", 3)
        .unwrap_err()
        .to_string();
        assert!(e.contains("force[1] grain") && e.contains("has 3"), "{e}");
        let e = Motion::Sine {
            amplitude_mm: 1.0,
            frequency_khz: 0.0,
            duration_us: None,
        }
        .validate("right.motion")
        .unwrap_err()
        .to_string();
        assert!(e.contains("frequency_khz"), "{e}");
    }
}
