//! What the CLI tests share: running the `gait` binary this build made.

use std::process::{Command, Output};

/// `gait ARGS…`, run to its end.
pub fn gait(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_gait"))
        .args(args)
        .output()
        .expect("gait runs")
}
