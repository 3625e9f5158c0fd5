//! Batched rigid-body dynamics of floating-base trees.
//!
//! # Coordinates (Pinocchio's conventions)
//!
//! - `q = [p, quat, θ]`: base position in the world (m); the base
//!   orientation as a unit quaternion **(x, y, z, w)**, mapping base-frame
//!   vectors to the world; then one position per joint in the model's joint
//!   order (Pinocchio's depth-first numbering). A fixed-base robot has only
//!   the joint positions. A continuous joint is one angle here (Pinocchio
//!   stores cos, sin: see [`conventions`]).
//! - `v = [v_b, ω_b, θ̇]`: the linear velocity of the base origin and the
//!   angular velocity, **both in the base frame**, then the joint rates.
//! - Generalised forces `τ` and `nle` are dual to `v`: a force and torque on
//!   the base in the base frame about its origin, then joint torques.
//! - `q̈` is `dv/dt`: for the base, the time derivative of the base-frame
//!   velocities (not the classical acceleration of the origin).
//!
//! [`conventions`] converts to and from MuJoCo's (world-frame linear
//! velocity, w-first quaternion).
//!
//! # Batching
//!
//! [`Batch`] holds N worlds in structure-of-arrays buffers, grouped in packs
//! of `LANES` worlds that one SIMD instruction advances together
//! ([`F32x8`] for training, [`F64x4`] for validation); packs are spread over
//! a thread pool. The algorithms in [`dynamics`] are written once, generic
//! over the number type, and serve one `f64` world as well as a pack.

// Numeric kernels walk several arrays with one index; iterator chains would
// hide the algebra.
#![allow(clippy::needless_range_loop)]

pub mod batch;
pub mod collision;
pub mod constraint;
pub mod conventions;
pub mod dynamics;
pub mod heightfield;
pub mod real;
pub mod sim;
pub mod soa;
pub mod spatial;
pub mod tree;

pub use batch::{Batch, BatchError, Single};
pub use real::{F32x16, F32x8, F64x4, Real, Scalar};

/// The pack training runs on: sixteen `f32` worlds where the build targets
/// AVX-512 (one 512-bit instruction per operation), else eight.
#[cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]
pub type TrainPack = F32x16;
#[cfg(not(all(target_arch = "x86_64", target_feature = "avx512f")))]
pub type TrainPack = F32x8;
pub use sim::{Sim, SimConfig, SimError, STAGES};
pub use tree::Tree;
