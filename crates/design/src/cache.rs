//! The evaluations a search has made, as a cache and the checkpoint format
//! that makes a killed search resume to the same result.

use crate::config::Evaluation;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::time::Instant;

/// The file of a search's evaluations.
pub const CHECKPOINT: &str = "evaluations.bin";
pub(super) const CHECKPOINT_VERSION: u32 = 1;

#[derive(Serialize, Deserialize)]
pub(super) struct Checkpoint {
    pub(crate) version: u32,
    /// The search's settings, as JSON-like text: a checkpoint of another
    /// search is refused.
    pub(crate) config: String,
    pub(crate) history: Vec<Evaluation>,
}

/// The evaluations so far, keyed by the bits of their parameters.
pub(super) struct Cache {
    pub(super) index: HashMap<Vec<u64>, usize>,
    pub(super) history: Vec<Evaluation>,
    pub(super) reused: usize,
    /// The paths this run's chains took (none for reused evaluations).
    pub(super) paths: hertzchain_study::batch::PathCounts,
    pub(super) dirty: bool,
    pub(super) last_save: Instant,
}

pub(super) fn key(x: &[f64]) -> Vec<u64> {
    x.iter().map(|v| v.to_bits()).collect()
}
