//! The study layer's error type (scenes, runs, sweeps, files).

use std::path::PathBuf;

/// Why a study could not be run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The chain is invalid.
    #[error(transparent)]
    Chain(#[from] hertzchain_core::Error),
    /// The chain's contacts are degenerate.
    #[error(transparent)]
    Contact(#[from] hertzchain_contact::Error),
    /// The integrator refused or stopped.
    #[error(transparent)]
    Integrate(#[from] hertzchain_integrate::Error),
    /// A scene file could not be read or understood.
    #[error("scene {path}: {message}")]
    Scene {
        /// The file.
        path: PathBuf,
        /// What is wrong, with line and column where known.
        message: String,
    },
    /// Scene text could not be understood.
    #[error("scene: {message}")]
    InvalidScene {
        /// What is wrong, with line and column where known.
        message: String,
    },
    /// An input file (not a scene) could not be read or understood.
    #[error("{path}: {message}")]
    Input {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// An output file could not be written.
    #[error("cannot write {path}: {message}")]
    Output {
        /// The file.
        path: PathBuf,
        /// The system's reason.
        message: String,
    },
    /// A drive pressed a contact beyond the contact law's range during a
    /// run ([`crate::observe::RangeGuard`]).
    #[error(
        "the drive {drive} pressed contact {contact} to an overlap of {overlap_mm:.3e} mm at t = {t_us:.6} µs, \
         beyond its limit of {limit_mm} mm (the smaller radius): the contact law has left its range and the grains \
         would pass through each other; give the drive a smaller amplitude or spread it over a longer time"
    )]
    DriveOutOfRange {
        /// The drive's parts by their scene keys.
        drive: String,
        /// Human-readable contact.
        contact: String,
        /// When, µs.
        t_us: f64,
        /// The overlap, mm.
        overlap_mm: f64,
        /// The limit, mm.
        limit_mm: f64,
    },
    /// A wall drive certain, before the run, to press the chain beyond the
    /// contact law's range ([`crate::observe::certain_breach`]).
    #[error(
        "the drive {drive} moves the walls {squeeze_mm} mm towards each other by t = {t_us} µs, more than the chain \
         between them can take within the contact law's range ({capacity_mm} mm: each contact's limit, its smaller \
         radius, and the gaps): some contact would pass its limit and the grains through each other; give the \
         drive a smaller amplitude, or lower the run's end"
    )]
    DriveCertainlyOutOfRange {
        /// The drive's parts by their scene keys.
        drive: String,
        /// When the walls are closest, µs.
        t_us: f64,
        /// Their approach then, mm.
        squeeze_mm: f64,
        /// What the chain can take, mm.
        capacity_mm: f64,
    },
    /// A ratio was requested but nothing carries energy into the chain.
    #[error(
        "T_N and F_N are ratios to the input, but grain 1 is at rest (v0 = 0): \
         give it a non-zero velocity"
    )]
    NoImpulse,
    /// A ratio needs at least two grains.
    #[error("T_N and F_N need at least 2 grains; this chain has {grains}")]
    TooFewForRatios {
        /// Grains in the chain.
        grains: usize,
    },
    /// A setting is outside its allowed range.
    #[error("{name} = {value} is not allowed: {allowed}")]
    InvalidSetting {
        /// Setting.
        name: String,
        /// Rejected value.
        value: String,
        /// What is allowed.
        allowed: String,
    },
    /// Work stopped on request (an interrupt flag); what was finished is
    /// kept (a sweep's checkpoint holds every completed point).
    #[error("interrupted: {done} of {total} points done and saved; resume to compute the rest")]
    Interrupted {
        /// Points done.
        done: usize,
        /// Points of the sweep (or shard).
        total: usize,
    },
}
