//! Time stepping of hertzchain.
//!
//! Every integrator steps the same [`hertzchain_core::Chain`] with the same
//! force routine ([`hertzchain_contact::ContactTable::forces`]) and hands
//! each accepted state to an [`Observer`] through a [`StepView`]; observers
//! decide when the run is done. The step loop owns its buffers and
//! allocates nothing per step.
//!
//! Positions are stored as displacements u_i from the initial configuration
//! (absolute coordinates lose digits: ~1e-9 in T_N for 5 mm grains).
//!
//! This crate knows nothing about which observables a study wants.

mod error;
mod scales;
mod verlet;
mod view;

pub use error::Error;
pub use scales::TimeScales;
pub use verlet::{Verlet, VerletSettings};
pub use view::{Flow, Observer, StepView};

/// Result type of this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Why a run stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum StopReason {
    /// The observer said it had what it needed.
    ObserverDone,
    /// The end time was reached.
    TimeReached,
}

/// What a finished run reports about its stepping.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunStats {
    /// Steps taken.
    pub steps: u64,
    /// Time of the last state, µs.
    pub stopped_at_us: f64,
    /// Step size, µs.
    pub dt_us: f64,
    /// Why the run stopped.
    pub reason: StopReason,
}
