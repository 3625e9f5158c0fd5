//! `gait play`: the locomotion task run live and served to a browser. The
//! page (three.js, bundled at build time from `web/`) draws the robot from
//! its URDF, sends the keys and mouse as commands, and plots what the robot
//! does.

pub mod protocol;
pub mod record;
pub mod server;
pub mod session;

pub use protocol::ClientMessage;
pub use record::{Recorder, Replay};
pub use server::{Server, Source};
pub use session::{play_config, Policy, Session};
