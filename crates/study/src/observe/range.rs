//! The contact law's range under a drive: a wall motion or a force on a
//! grain can press two bodies into each other without bound, which no
//! check before the run can rule out (an impact's or a load's overlap is
//! known in advance; a drive's is not). `RangeGuard` watches every
//! contact's overlap at each step's end and halts the run the moment one
//! passes its contact's limit, so the run ends in an error that names the
//! drive rather than in numbers of grains passed through each other.

use hertzchain_core::{Chain, ContactEnds, Drive, Forcing, Motion};
use hertzchain_integrate::{Flow, Halt, Observer, Reads, StepView};

/// The largest overlap the run accepts, as a fraction of the smaller
/// radius of the two bodies in contact (a wall's contact: the grain's):
/// beyond it the grains' centres would pass each other's surfaces, the
/// limit an initial impact is held to.
pub const OVERLAP_LIMIT_OF_RADIUS: f64 = 1.0;

/// Where a run left the contact law's range.
#[derive(Clone, Debug, PartialEq)]
pub struct Breach {
    /// When, µs.
    pub t_us: f64,
    /// The contact (0…N).
    pub contact: usize,
    /// Its overlap, mm.
    pub overlap_mm: f64,
    /// Its limit, mm.
    pub limit_mm: f64,
}

/// Halts a driven run when an overlap leaves the contact law's range.
#[derive(Debug)]
pub struct RangeGuard {
    /// Each contact's limit, mm (∞ where there is no contact).
    limit_mm: Vec<f64>,
    breach: Option<Breach>,
}

impl RangeGuard {
    /// A guard for `chain` (its contacts' limits,
    /// [`OVERLAP_LIMIT_OF_RADIUS`] of their smaller radii).
    pub fn new(chain: &Chain) -> Self {
        let r = chain.radius_mm();
        let limit_mm = (0..=chain.len())
            .map(|c| {
                let smaller = match chain.contact_ends(c) {
                    ContactEnds::Grains(a, b) => r[a].min(r[b]),
                    ContactEnds::LeftWall => r[0],
                    ContactEnds::RightWall => r[chain.len() - 1],
                    ContactEnds::None => f64::INFINITY,
                };
                OVERLAP_LIMIT_OF_RADIUS * smaller
            })
            .collect();
        RangeGuard { limit_mm, breach: None }
    }

    /// Where the run left the range, if it did.
    pub fn breach(&self) -> Option<&Breach> {
        self.breach.as_ref()
    }

    /// The overlap each contact may reach, mm (+∞ where it cannot
    /// press: no contact).
    pub fn limits_mm(&self) -> &[f64] {
        &self.limit_mm
    }

    /// Checks the state at a step's end, time `t`, whose contact `c` has
    /// overlap `overlap(c)`, mm: whether one is out of range (the breach
    /// is then kept).
    pub fn check(&mut self, t: f64, overlap: impl Fn(usize) -> f64) -> bool {
        for (c, &limit_mm) in self.limit_mm.iter().enumerate() {
            let overlap_mm = overlap(c);
            // (A NaN overlap is out of range too.)
            if !(overlap_mm <= limit_mm) {
                self.breach = Some(Breach {
                    t_us: t,
                    contact: c,
                    overlap_mm,
                    limit_mm,
                });
                return true;
            }
        }
        false
    }
}

impl Observer for RangeGuard {
    fn observe(&mut self, s: &StepView<'_>) -> Flow {
        // (States at a step's end are complete; inside a step only what
        // the other observers read is.)
        if s.substep || self.breach.is_some() {
            return Flow::Continue;
        }
        if self.check(s.t_us, |c| s.overlap_mm(c)) {
            Flow::Halt(Halt::OutOfRange)
        } else {
            Flow::Continue
        }
    }
    fn substep_reads(&self) -> Reads {
        Reads::Contacts(Vec::new())
    }
}

/// Where a wall drive is certain to leave the contact law's range.
#[derive(Clone, Debug, PartialEq)]
pub struct CertainBreach {
    /// When the walls are closest, µs.
    pub t_us: f64,
    /// How far they have moved towards each other then, mm.
    pub squeeze_mm: f64,
    /// What the chain can take within the range: the contacts' limits and
    /// gaps together, mm.
    pub capacity_mm: f64,
}

/// Whether the walls' motions before `t_until_us` press a chain held between
/// two walls beyond what it can take within the contact law's range, so
/// that some contact must pass its limit whatever the dynamics. The
/// overlaps sum to the walls' approach less the gaps (δ_c = u_c − u_{c+1} −
/// gap_c telescopes), so an approach beyond Σ limit_c + Σ gap_c leaves at
/// least one contact past its limit. The approach is sampled (the motions'
/// kinks, a sine's extrema, a fine grid and `t_until_us`), never
/// overstated; a precompression, which only adds overlap, is left out of
/// the sum. A free end, or a run that may stop earlier, is never certain.
pub fn certain_breach(chain: &Chain, t_until_us: f64) -> Option<CertainBreach> {
    let drive = chain.drive()?;
    if !(chain.left().is_wall() && chain.right().is_wall()) || (drive.left.is_none() && drive.right.is_none()) {
        return None;
    }
    if !(t_until_us.is_finite() && t_until_us > 0.0) {
        return None;
    }
    let u = |m: &Option<Motion>, t: f64| m.as_ref().map_or(0.0, |m| m.at(t, true).u_mm);
    let approach = |t: f64| u(&drive.left, t) - u(&drive.right, t);
    let mut times: Vec<f64> = (0..=4096).map(|k| t_until_us * k as f64 / 4096.0).collect();
    for m in [&drive.left, &drive.right].into_iter().flatten() {
        times.extend(m.breakpoints());
        if let Some(p) = m.period_us() {
            // (Its crests and troughs, (2k + 1) P/4.)
            let extrema = (2.0 * t_until_us / p).ceil().min(1e5) as usize;
            times.extend((0..extrema).map(|k| (2 * k + 1) as f64 * 0.25 * p));
        }
    }
    let (t_us, squeeze_mm) = times
        .into_iter()
        .filter(|&t| (0.0..=t_until_us).contains(&t))
        .map(|t| (t, approach(t)))
        .fold((0.0, 0.0), |best, x| if x.1 > best.1 { x } else { best });
    let guard = RangeGuard::new(chain);
    let limits: f64 = guard.limit_mm.iter().filter(|l| l.is_finite()).sum();
    let gaps: f64 = chain.gap_mm().iter().sum();
    let capacity_mm = limits + gaps;
    (squeeze_mm > capacity_mm).then_some(CertainBreach {
        t_us,
        squeeze_mm,
        capacity_mm,
    })
}

/// The drive's parts by their scene keys, e.g. `left.motion (ramp),
/// [[force]] no. 1 (step on grain 3)`.
pub fn describe_drive(drive: &Drive) -> String {
    let motion = |m: &Motion| match m {
        Motion::Sine { .. } => "sine",
        Motion::Ramp { .. } => "ramp",
        Motion::Pulse { .. } => "pulse",
        Motion::Table { .. } => "table",
    };
    let mut parts = Vec::new();
    if let Some(m) = &drive.left {
        parts.push(format!("left.motion ({})", motion(m)));
    }
    if let Some(m) = &drive.right {
        parts.push(format!("right.motion ({})", motion(m)));
    }
    for (i, f) in drive.forces.iter().enumerate() {
        let kind = match f {
            Forcing::HalfSine { .. } => "half-sine",
            Forcing::Step { .. } => "step",
            Forcing::Table { .. } => "table",
        };
        parts.push(format!(
            "[[force]] no. {} ({kind} on grain {})",
            i + 1,
            f.grain_index() + 1
        ));
    }
    parts.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use hertzchain_core::ChainSpec;

    #[test]
    fn limits_are_the_smaller_radius_of_each_contact() {
        let chain = ChainSpec::doney_sen_tapered(3, 0.1, 0.0).build().unwrap();
        let g = RangeGuard::new(&chain);
        let r = chain.radius_mm();
        assert_eq!(g.limit_mm.len(), 4);
        assert_eq!(g.limit_mm[0], r[0]);
        assert_eq!(g.limit_mm[1], r[1]);
        assert_eq!(g.limit_mm[2], r[2]);
        assert_eq!(g.limit_mm[3], r[2]);
    }

    fn walled(motion: Motion, right: Option<Motion>, free_right: bool) -> hertzchain_core::Chain {
        let mut spec = ChainSpec::doney_sen_tapered(5, 0.0, 0.0);
        spec.drive = Some(Drive {
            left: Some(motion),
            right,
            forces: Vec::new(),
        });
        if free_right {
            spec.right = hertzchain_core::End::Free;
        }
        spec.build().unwrap()
    }

    #[test]
    fn a_wall_approach_beyond_the_chains_range_is_certain_and_one_within_it_is_not() {
        // Five 5 mm grains between walls: six contacts of limit 5 mm, 30 mm
        // in all.
        let ramp = |a: f64| Motion::Ramp {
            amplitude_mm: a,
            duration_us: 50.0,
        };
        let b = certain_breach(&walled(ramp(60.0), None, false), 100.0).unwrap();
        assert_eq!((b.t_us, b.squeeze_mm, b.capacity_mm), (50.0, 60.0, 30.0));
        // Reached only after the run's end: not certain.
        assert!(certain_breach(&walled(ramp(60.0), None, false), 20.0).is_none());
        // Within the range, or with a free end the chain can leave by.
        assert!(certain_breach(&walled(ramp(29.0), None, false), 100.0).is_none());
        assert!(certain_breach(&walled(ramp(60.0), None, true), 100.0).is_none());
        // Outward motion never presses; both walls together do.
        assert!(certain_breach(&walled(ramp(-60.0), None, false), 100.0).is_none());
        let both = certain_breach(&walled(ramp(20.0), Some(ramp(-20.0)), false), 100.0).unwrap();
        assert_eq!(both.squeeze_mm, 40.0);
        // A sine's first crest (a quarter period, 12.5 µs at 20 kHz) counts.
        let sine = Motion::Sine {
            amplitude_mm: 31.0,
            frequency_khz: 20.0,
            duration_us: None,
        };
        let b = certain_breach(&walled(sine.clone(), None, false), 13.0).unwrap();
        assert_eq!(b.t_us, 12.5);
        assert!((b.squeeze_mm - 31.0).abs() < 1e-12);
        assert!(certain_breach(&walled(sine, None, false), 5.0).is_none());
    }

    #[test]
    fn drives_are_named_by_their_keys() {
        let drive = Drive {
            left: Some(Motion::Ramp {
                amplitude_mm: 1.0,
                duration_us: 2.0,
            }),
            right: None,
            forces: vec![Forcing::Step {
                grain: 3,
                amplitude_kn: 1.0,
                duration_us: None,
                start_us: 0.0,
            }],
        };
        assert_eq!(
            describe_drive(&drive),
            "left.motion (ramp), [[force]] no. 1 (step on grain 3)"
        );
    }
}
