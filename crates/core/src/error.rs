//! The error type of chain specifications: each variant names the value and
//! what is allowed.

/// Why a chain specification was rejected.
///
/// Every variant names the offending value and what is allowed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A number is outside its allowed range.
    #[error("{name} = {value} is not allowed: {allowed}")]
    InvalidValue {
        /// Name of the parameter as the user wrote it.
        name: String,
        /// The rejected value.
        value: f64,
        /// What is allowed, e.g. "0 ≤ q < 1".
        allowed: String,
    },
    /// A chain has too few grains.
    #[error("grains = {grains} is not allowed: a chain needs at least {min} grains")]
    TooFewGrains {
        /// Number of grains given.
        grains: usize,
        /// Smallest allowed number.
        min: usize,
    },
    /// A chain has more grains than memory allows.
    #[error(
        "grains = {grains} is not allowed: at most {max} grains (a run keeps about 30 numbers per grain); \
         split the question, or use a shorter chain"
    )]
    TooManyGrains {
        /// Number of grains given.
        grains: usize,
        /// Largest allowed number.
        max: usize,
    },
    /// A per-grain or per-contact list has the wrong length.
    #[error("{name} has {got} entries, but this chain needs {expected} ({why})")]
    LengthMismatch {
        /// Name of the list.
        name: String,
        /// Entries given.
        got: usize,
        /// Entries needed.
        expected: usize,
        /// Why that many are needed.
        why: String,
    },
    /// Two bodies overlap in the initial configuration.
    #[error(
        "initial overlap of {overlap_mm} mm at contact {contact}: \
         bodies must start touching or apart (gap ≥ 0)"
    )]
    InitialOverlap {
        /// Human-readable contact, e.g. "grain 3 – grain 4".
        contact: String,
        /// Amount of overlap, mm (> 0).
        overlap_mm: f64,
    },
}

impl Error {
    pub(crate) fn invalid(name: impl Into<String>, value: f64, allowed: impl Into<String>) -> Self {
        Error::InvalidValue {
            name: name.into(),
            value,
            allowed: allowed.into(),
        }
    }
}
