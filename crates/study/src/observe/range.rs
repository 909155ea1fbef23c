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
}

impl Observer for RangeGuard {
    fn observe(&mut self, s: &StepView<'_>) -> Flow {
        // (States at a step's end are complete; inside a step only what
        // the other observers read is.)
        if s.substep || self.breach.is_some() {
            return Flow::Continue;
        }
        for (c, &limit_mm) in self.limit_mm.iter().enumerate() {
            let overlap_mm = s.overlap_mm(c);
            // (A NaN overlap is out of range too.)
            if !(overlap_mm <= limit_mm) {
                self.breach = Some(Breach {
                    t_us: s.t_us,
                    contact: c,
                    overlap_mm,
                    limit_mm,
                });
                return Flow::Halt(Halt::OutOfRange);
            }
        }
        Flow::Continue
    }
    fn substep_reads(&self) -> Reads {
        Reads::Contacts(Vec::new())
    }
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
