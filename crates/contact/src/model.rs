use hertzchain_core::{Chain, ContactEnds};

use crate::ContactTable;

/// Why a chain's contacts cannot be simulated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A contact's stiffness or reduced mass overflows or underflows.
    #[error(
        "contact {contact}: {what} = {value:e} is not allowed: it must be finite and > 0, and here it \
         overflows or underflows (the elastic constant D or the masses span too many orders of magnitude \
         for double precision)"
    )]
    DegenerateContact {
        /// Human-readable contact, e.g. "grain 3 – grain 4".
        contact: String,
        /// Which constant.
        what: &'static str,
        /// Its value.
        value: f64,
    },
    /// An initial impact would press two bodies into each other by more
    /// than their radii: the contact law has left its range.
    #[error(
        "contact {contact}: the initial approach at {speed_mm_per_us} mm/µs would overlap the bodies by \
         {delta_mm:.3e} mm at the peak of the collision, more than the smaller radius ({radius_mm} mm): the \
         impact is too fast for an elastic contact law; lower the velocity (or use larger grains)"
    )]
    OverlapBeyondRadius {
        /// Human-readable contact.
        contact: String,
        /// The relative approach speed, mm/µs.
        speed_mm_per_us: f64,
        /// The binary collision's largest overlap, mm.
        delta_mm: f64,
        /// The smaller radius of the two bodies, mm.
        radius_mm: f64,
    },
}

/// A chain with its contact table: the one value every integrator steps.
///
/// Built only by [`Model::new`], which computes the contact constants from
/// the chain and checks them, so the two always belong together (a table
/// of another chain, or constants edited after the fact, cannot reach an
/// integrator).
///
/// ```
/// use hertzchain_contact::Model;
/// use hertzchain_core::ChainSpec;
///
/// let model = Model::new(ChainSpec::doney_sen_tapered(20, 0.1, 0.05).build()?)?;
/// assert_eq!(model.table().len(), model.chain().len() + 1);
/// assert!(model.table().lossy());
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    chain: Chain,
    table: ContactTable,
}

impl Model {
    /// The contact constants of `chain`, checked: every contact that exists
    /// has a finite, positive stiffness and reduced mass.
    pub fn new(chain: Chain) -> Result<Model, Error> {
        let table = ContactTable::new(&chain);
        for c in 0..table.len() {
            if chain.contact_ends(c) == ContactEnds::None {
                continue;
            }
            for (what, value) in [
                ("stiffness k (kN/mm^1.5)", table.k()[c]),
                ("reduced mass (mg)", table.mu_mg()[c]),
            ] {
                if !(value.is_finite() && value > 0.0) {
                    return Err(Error::DegenerateContact {
                        contact: chain.describe_contact(c),
                        what,
                        value,
                    });
                }
            }
        }
        // Contacts that start touching and approach: their first collision
        // must stay within the grains (δ_max below the smaller radius).
        let (r, v) = (chain.radius_mm(), chain.velocity0());
        for c in 0..table.len() {
            let (speed, radius) = match chain.contact_ends(c) {
                ContactEnds::Grains(i, j) => (v[i] - v[j], r[i].min(r[j])),
                ContactEnds::LeftWall => (-v[0], r[0]),
                ContactEnds::RightWall => (v[chain.len() - 1], r[chain.len() - 1]),
                ContactEnds::None => continue,
            };
            if speed > 0.0
                && table.gap_mm()[c] == 0.0
                && let Some(b) = table.binary(c, speed)
            {
                let delta = b.delta_max_mm();
                if !(delta < radius) {
                    return Err(Error::OverlapBeyondRadius {
                        contact: chain.describe_contact(c),
                        speed_mm_per_us: speed,
                        delta_mm: delta,
                        radius_mm: radius,
                    });
                }
            }
        }
        Ok(Model { chain, table })
    }
    /// The chain.
    #[inline]
    pub fn chain(&self) -> &Chain {
        &self.chain
    }
    /// Its contact constants.
    #[inline]
    pub fn table(&self) -> &ContactTable {
        &self.table
    }
    /// Number of grains N.
    #[inline]
    pub fn len(&self) -> usize {
        self.chain.len()
    }
    /// Always false: a chain has at least one grain.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.chain.is_empty()
    }
}
