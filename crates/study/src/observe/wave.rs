//! `WaveProbe`: the leading pulse between two grains — its speed from the
//! peak times of their velocities, its largest contact force and its width.

use crate::peak::{FirstMax, Hermite, Sample};
use crate::{Error, Result};
use hertzchain_contact::Model;
use hertzchain_integrate::{Flow, Observer, StepView};
use serde::{Deserialize, Serialize};

/// The leading pulse between grains A and B (`run.wave`), as measured by
/// [`WaveProbe`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Wave {
    /// The distance between the centres of grains A and B at rest (after
    /// any static load) over the time between their velocities' first
    /// peaks, mm/µs.
    pub speed_mm_per_us: f64,
    /// The largest contact force on the contacts between A and B (static
    /// load included) up to B's peak, kN.
    pub peak_force_kn: f64,
    /// The full width at half maximum of grain B's velocity pulse in time,
    /// times the speed, in mean grain spacings between A and B: the
    /// spatial width at half height of a pulse that travels steadily.
    /// Absent when the run ended before B's velocity fell to half its peak.
    pub width_grains: Option<f64>,
    /// Grain B's peak velocity, mm/µs.
    pub peak_velocity_mm_per_us: f64,
    /// Time of grain A's velocity peak, µs.
    pub time_a_us: f64,
    /// Time of grain B's velocity peak, µs.
    pub time_b_us: f64,
}

/// Measures the leading pulse between grains `a` < `b` (numbered from 1):
/// the first maxima of both grains' velocities located on the cubic
/// Hermite interpolant between states ([`FirstMax`], as the ratios'
/// peaks), the largest force on contacts a…b − 1, and the half-maximum
/// crossings of grain B's velocity on the same interpolant. Done once B's
/// velocity has fallen below half its peak.
#[derive(Clone, Debug)]
pub struct WaveProbe {
    a: usize,
    b: usize,
    distance_mm: f64,
    peaks: [FirstMax; 2],
    force_max_kn: f64,
    /// Grain B's samples since its velocity first exceeded the noise floor.
    hist_b: Vec<Sample>,
    floor: f64,
    width_us: Option<f64>,
    passed: bool,
    last_b: Option<Sample>,
}

impl WaveProbe {
    /// A probe of the pulse between grains `a` and `b` (1 ≤ a < b ≤ N) of
    /// `model`, which must start with a moving grain; velocities below
    /// `noise` × its fastest initial speed are not peaks.
    pub fn new(model: &Model, a: usize, b: usize, noise: f64) -> Result<Self> {
        let chain = model.chain();
        let n = chain.len();
        if !(1 <= a && a < b && b <= n) {
            return Err(Error::InvalidSetting {
                name: "wave".into(),
                value: format!("{a},{b}"),
                allowed: format!("two grains A,B with 1 ≤ A < B ≤ {n}, A nearer the impulse"),
            });
        }
        let v0 = chain.velocity0().iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if v0 <= 0.0 {
            return Err(Error::InvalidSetting {
                name: "wave".into(),
                value: format!("{a},{b}"),
                allowed: "a chain struck by an impulse (some grain moving at t = 0): the wave is timed from it".into(),
            });
        }
        let (r, gap) = (chain.radius_mm(), model.table().gap_mm());
        let distance_mm: f64 = (a..b).map(|i| r[i - 1] + r[i] + gap[i]).sum();
        let floor = noise * v0;
        Ok(WaveProbe {
            a: a - 1,
            b: b - 1,
            distance_mm,
            peaks: [FirstMax::new(floor), FirstMax::new(floor)],
            force_max_kn: 0.0,
            hist_b: Vec::new(),
            floor,
            width_us: None,
            passed: false,
            last_b: None,
        })
    }

    /// Whether the pulse has passed grain B (its velocity has fallen below
    /// half its peak).
    pub fn done(&self) -> bool {
        self.passed
    }

    /// The pulse as measured, if both grains' peaks were seen.
    pub fn result(&self) -> Option<Wave> {
        let (pa, pb) = (self.peaks[0].peak()?, self.peaks[1].peak()?);
        let dt = pb.t_us - pa.t_us;
        if !(dt > 0.0) {
            return None;
        }
        let speed = self.distance_mm / dt;
        let spacing = self.distance_mm / (self.b - self.a) as f64;
        Some(Wave {
            speed_mm_per_us: speed,
            peak_force_kn: self.force_max_kn,
            width_grains: self.width_us.map(|w| w * speed / spacing),
            peak_velocity_mm_per_us: pb.value,
            time_a_us: pa.t_us,
            time_b_us: pb.t_us,
        })
    }

    /// The first time in `hist_b` where the velocity crosses `level`
    /// upwards (rising) or downwards (after the peak), on the Hermite
    /// interpolant of the samples around it.
    fn crossing(&self, level: f64, rising: bool, t_peak: f64) -> Option<f64> {
        self.hist_b.windows(2).find_map(|w| {
            let (p, s) = (w[0], w[1]);
            let side = if rising { p.t < t_peak } else { s.t > t_peak };
            let crosses = if rising {
                p.y < level && s.y >= level
            } else {
                p.y > level && s.y <= level
            };
            if !(side && crosses) {
                return None;
            }
            let h = Hermite::new(p, s);
            let (mut lo, mut hi) = (0.0, 1.0);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if (h.value(mid) < level) == rising {
                    lo = mid
                } else {
                    hi = mid
                }
            }
            Some(h.time(0.5 * (lo + hi)))
        })
    }
}

impl Observer for WaveProbe {
    fn observe(&mut self, s: &StepView<'_>) -> Flow {
        if self.done() {
            return Flow::Continue;
        }
        for (k, g) in [self.a, self.b].into_iter().enumerate() {
            self.peaks[k].push(Sample {
                t: s.t_us,
                y: s.velocity_mm_per_us(g),
                dy: s.acceleration(g),
            });
        }
        if self.peaks[1].peak().is_none() {
            for c in self.a + 1..=self.b {
                self.force_max_kn = self.force_max_kn.max(s.contact_force_kn(c));
            }
        }
        let sb = Sample {
            t: s.t_us,
            y: s.velocity_mm_per_us(self.b),
            dy: s.acceleration(self.b),
        };
        if !self.hist_b.is_empty() || sb.y > self.floor {
            if self.hist_b.is_empty()
                && let Some(prev) = self.last_b
            {
                self.hist_b.push(prev);
            }
            self.hist_b.push(sb);
        }
        self.last_b = Some(sb);
        if self.peaks[1].done()
            && let Some(pb) = self.peaks[1].peak()
            && sb.y <= 0.5 * pb.value
        {
            let half = 0.5 * pb.value;
            // (A pulse whose rise was not seen has no width.)
            if let (Some(t0), Some(t1)) = (self.crossing(half, true, pb.t_us), self.crossing(half, false, pb.t_us)) {
                self.width_us = Some(t1 - t0);
            }
            self.passed = true;
            self.hist_b = Vec::new();
        }
        Flow::Continue
    }
}
