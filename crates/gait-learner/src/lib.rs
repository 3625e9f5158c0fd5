//! PPO in the manner of rsl_rl, for gait. Knows nothing of robots: it sees
//! observations, actions, rewards and episode ends.

pub mod adam;
pub mod gae;
pub mod gaussian;
pub mod nn;
pub mod normalizer;
