//! `RestitutionProbe`: the coefficient of restitution of two bodies (two
//! grains with free ends) once they separate.

use crate::{Error, Result};
use hertzchain_contact::Model;
use hertzchain_core::ContactEnds;
use hertzchain_integrate::{Flow, Observer, StepView};

/// Measures e = −(dδ/dt after) / (dδ/dt before) on the one contact between
/// two bodies: before is the approach rate at t = 0, after the rate at the
/// first state where the contact, having pushed, carries no force while
/// the bodies move apart (the force is clipped at zero, so under a dashpot
/// they part before δ returns to 0). With no other force on them the rate
/// is constant from then on.
#[derive(Clone, Debug)]
pub struct RestitutionProbe {
    contact: usize,
    approach: Option<f64>,
    pushed: bool,
    e: Option<f64>,
}

impl RestitutionProbe {
    /// A probe for `model`: two grains with free ends (the one contact
    /// between two bodies), approaching each other at t = 0.
    pub fn new(model: &Model) -> Result<Self> {
        let chain = model.chain();
        let n = chain.len();
        let present: Vec<usize> = (0..=n)
            .filter(|&c| chain.contact_ends(c) != ContactEnds::None)
            .collect();
        let bodies = n + usize::from(chain.left().is_wall()) + usize::from(chain.right().is_wall());
        let refuse = |why: String| Error::InvalidSetting {
            name: "restitution".into(),
            value: format!("{bodies} bodies"),
            allowed: why,
        };
        if bodies != 2 || present.len() != 1 {
            return Err(refuse(
                "two bodies: two grains with free ends (`left.kind` and `right.kind` = \"free\")".into(),
            ));
        }
        if chain.drive().is_some() || chain.body_acceleration() != 0.0 || chain.load().is_some() {
            return Err(refuse(
                "a free collision: no drive, body force or load acts on the pair (the rate after separation \
                 would not be constant)"
                    .into(),
            ));
        }
        Ok(RestitutionProbe {
            contact: present[0],
            approach: None,
            pushed: false,
            e: None,
        })
    }

    /// The coefficient of restitution, once the bodies have separated.
    pub fn result(&self) -> Option<f64> {
        self.e
    }

    /// Whether the bodies have separated.
    pub fn done(&self) -> bool {
        self.e.is_some()
    }

    /// The error of a run that ended before the bodies separated.
    pub fn never_separated(t_end_us: f64) -> Error {
        Error::InvalidSetting {
            name: "restitution".into(),
            value: "no separation".into(),
            allowed: format!(
                "the two bodies did not separate before t_end = {t_end_us} µs (they never met, or stay \
                 together): give them an approach speed and enough time"
            ),
        }
    }
}

impl Observer for RestitutionProbe {
    fn observe(&mut self, s: &StepView<'_>) -> Flow {
        if self.e.is_some() {
            return Flow::Continue;
        }
        let rate = s.overlap_rate(self.contact);
        let approach = *self.approach.get_or_insert(rate);
        let f = s.contact_force_kn(self.contact);
        if f > 0.0 {
            self.pushed = true;
        } else if self.pushed && rate < 0.0 && approach > 0.0 {
            self.e = Some(-rate / approach);
        }
        Flow::Continue
    }
}
