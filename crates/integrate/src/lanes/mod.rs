//! Velocity Verlet on several independent chains at once, one chain per SIMD
//! lane: the state is stored grain-major with the chains side by side
//! (`u[grain][lane]`), so every arithmetic line of the step runs on all lanes
//! in one vector instruction.
//!
//! Each lane performs exactly the floating-point operations of
//! [`Verlet`](crate::Verlet) (blended loss switch, same order), so a lane's
//! trajectory is bit-identical to the scalar run of the same chain and step;
//! the tests check that. Chains of different N share a batch: a chain
//! shorter than the batch continues into ghost grains of zero inverse mass,
//! the first of which stands in for its right wall. A lane whose chain is
//! done is refilled with the next chain by the driver (`hertzchain-study`),
//! or left idle (dt = 0, nothing moves).
//!
//! The portable kernel is plain Rust over flat arrays, compiled for the
//! baseline target and, on x86-64, again with AVX2 enabled (the compiler
//! vectorises it; Rust never contracts `a * b + c` into a fused
//! multiply–add). The AVX-512 kernel is written with intrinsics as one
//! fused pass over the rows (each row loaded and stored once), with exact
//! `sqrt` and `div` and no fused multiply–add, so it too gives the scalar
//! integrator's bits. [`LaneKernel::detect`] picks the widest kernel the CPU
//! supports at run time. The opt-in [`LaneKernel::Avx512Fast`] trades
//! bit-identity for approximate square roots and reciprocals refined by
//! Newton steps.

mod batch;
mod dashpot;
mod drive;
mod fused2;
mod guard;
mod kernels;
mod law;
mod mix;
mod select;
mod sliding;
mod split;

/// Chains per batch: 8 × f64 fills one AVX-512 register, two AVX2 ones.
pub const LANES: usize = 8;

pub(super) type Lane = [f64; LANES];

pub use batch::VerletLanes;
pub(crate) use dashpot::DashpotStart;
pub use select::LaneKernel;
pub(crate) use sliding::may_hold;
