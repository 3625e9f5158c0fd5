//! The quadruped locomotion task of the seed (SPEC §3–6), batched.
//!
//! [`LocomotionEnv`] runs N environments on one [`gait_sim::Sim`]: it maps
//! policy actions (SPEC §2's joint order) to PD targets one step late,
//! samples commands, computes the 48-number observation, the reward terms
//! ([`rewards`]) with the jump state machine ([`jump`]), terminations and
//! time-outs, resets and domain randomisation. Every number is a field of
//! [`EnvConfig`]; the `seed` preset is SPEC exactly.

pub mod config;
pub mod deploy;
pub mod env;
pub mod jump;
pub mod mirror;
pub mod rewards;
mod rng;
pub mod robot;
pub mod terrain;

pub use config::{ConfigError, EnvConfig};
pub use env::{
    base_obs_len, privileged_layout, privileged_len, EnvError, EpisodeInfo, LocomotionEnv, TERMS,
};
pub use robot::{Robot, RobotConfig, RobotError};
