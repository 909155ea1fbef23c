//! Cross-crate checks of hertzchain: exact oracles, the paper's numbers,
//! scale invariance and the integrator's order. One test binary.

mod calibrate;
mod damping;
mod drive;
mod laws;
mod load;
mod observables;
mod offpath;
mod oracles;
mod paper;
mod reference;
mod scenes;
mod stress;
mod tidy;
