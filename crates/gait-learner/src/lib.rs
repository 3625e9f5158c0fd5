//! PPO in the manner of rsl_rl, for gait. Knows nothing of robots: it sees
//! observations, actions, rewards and episode ends.

// Numeric kernels index several arrays with one index.
#![allow(clippy::needless_range_loop)]

pub mod adam;
pub mod bf16;
pub mod checkpoint;
pub mod gae;
pub mod gaussian;
pub mod logging;
pub mod matmul;
pub mod nn;
pub mod normalizer;
pub mod onnx;
pub mod ppo;
pub mod symmetry;
pub mod tensorboard;

pub use checkpoint::{CheckpointError, CheckpointInfo};
pub use logging::{IterationRecord, TrainingLog};
pub use ppo::{ActorCritic, CriticInputs, Ppo, PpoConfig, UpdateStats};
pub use symmetry::{SignedPermutation, Symmetry, SymmetryError};
