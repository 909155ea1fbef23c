//! The active window: grains 0..live (0-based) may move in the step being
//! taken; every grain past it is at rest at +0 with +0 slopes in every
//! buffer, and every contact from `live` on carries no force. Ahead of a
//! pulse the state is exactly zero, so the step's loops run over the window
//! alone and give bit for bit what the whole chain's would (their skipped
//! terms are exact zeros). The window grows when its edge contact (`live`)
//! takes a force ([`super::Rk45`]'s force evaluation) and never shrinks;
//! it is the whole chain with a drive, gravity, a drag, dashpots or the
//! smooth loss switch.

/// The active window of a chain of `n` grains.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Window {
    /// Grains in the window (from grain 1); `n` when it is the whole chain.
    pub(super) live: usize,
    /// Grains in the chain.
    pub(super) n: usize,
}

impl Window {
    /// The whole chain of `n` grains.
    pub(super) fn whole(n: usize) -> Self {
        Window { live: n, n }
    }
}

/// Runs `body` over the active window's ranges `lo..hi` of the state
/// vector: once over the whole of it when the window is the chain, else over
/// its displacements and its velocities. (A macro, not a closure, so that
/// each range's body is compiled for it: the whole-chain case keeps the
/// constant bounds of a loop over the full state.)
macro_rules! over_window {
    ($rk:expr, |$lo:ident, $hi:ident| $body:expr) => {{
        let (n, w) = ($rk.window.n, $rk.window.live);
        if w == n {
            let ($lo, $hi) = (0, 2 * n);
            $body;
        } else {
            let ($lo, $hi) = (0, w);
            $body;
            let ($lo, $hi) = (n, n + w);
            $body;
        }
    }};
}
