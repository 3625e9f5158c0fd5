//! The committed policies of the other quadrupeds (`policies/a1`,
//! `policies/anymal_b`, `policies/b1`, each its robot's preset run): `gait
//! eval` finds them meeting the walking targets, and in `gait play`'s
//! session a forward command walks each robot forward without a fall.
//!
//! Their URDFs come from PyPI's `example-robot-data`: the tests skip with a
//! message when it is not installed, and fail instead when
//! `GAIT_REQUIRE_ROBOTS` is set.

use std::path::{Path, PathBuf};
use std::process::Command;

use gait_env::EnvConfig;
use gait_viewer::protocol::ClientMessage;
use gait_viewer::{play_config, Policy, Session};

const ROBOTS: [&str; 3] = ["a1", "anymal_b", "b1"];

fn policy(robot: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../policies")
        .join(robot)
        .join("model.safetensors")
}

/// The checkpoint's task and its robot's model, or `None` with a message
/// when the robot's URDF is not installed.
fn trained(robot: &str) -> Option<(EnvConfig, gait_model::Model)> {
    let (_, info) = gait_learner::ActorCritic::load(&policy(robot)).unwrap();
    let task = EnvConfig::from_recorded(&info.extra["env_config"], robot).unwrap();
    assert_eq!(task.robot.name, robot);
    match task.robot.load_model(&[]) {
        Ok((model, _)) => Some((task, model)),
        Err(e) if std::env::var_os("GAIT_REQUIRE_ROBOTS").is_none() => {
            eprintln!("skipped {robot}: {e}");
            None
        }
        Err(e) => panic!("{robot}: {e}"),
    }
}

#[test]
fn each_robots_policy_meets_the_walking_targets_in_eval() {
    for robot in ROBOTS {
        if trained(robot).is_none() {
            continue;
        }
        let out = Command::new(env!("CARGO_BIN_EXE_gait"))
            .args(["eval", "--envs", "8", "--json", "--checkpoint"])
            .arg(policy(robot))
            .arg("--out")
            .arg(std::env::temp_dir().join(format!("gait-robot-eval-{}", std::process::id())))
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{robot}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let number = |k: &str| r[k].as_f64().unwrap_or_else(|| panic!("{robot}: no {k}"));
        let (lin, yaw, falls) = (
            number("lin_vel_error"),
            number("yaw_rate_error"),
            number("fall_rate"),
        );
        assert!(
            lin <= 0.2 && yaw <= 0.3 && falls <= 0.01,
            "{robot}: lin {lin}, yaw {yaw}, falls {falls}"
        );
    }
}

#[test]
fn each_robot_walks_forward_in_play() {
    for robot in ROBOTS {
        let Some((task, model)) = trained(robot) else {
            continue;
        };
        let cfg = play_config(task.nominal(), 1);
        let nominal = cfg.robot.nominal_height;
        let policy = Policy::from_checkpoint(&policy(robot)).unwrap();
        let mut s = Session::new(model, cfg, Some(policy)).unwrap();
        s.apply(ClientMessage::Command {
            env: 0,
            vx: 0.6,
            vy: 0.0,
            wz: 0.0,
            height: Some(nominal),
        });
        let x = |s: &mut Session| s.frame()["envs"][0]["bodies"][0][0].as_f64().unwrap();
        // Two seconds to get going, then five timed.
        for _ in 0..100 {
            s.step().unwrap();
        }
        let start = x(&mut s);
        for _ in 0..250 {
            s.step().unwrap();
        }
        let frame = s.frame();
        let walked = x(&mut s) - start;
        assert_eq!(frame["envs"][0]["falls"], 0, "{robot} fell in play");
        // 0.6 m/s for 5 s is 3 m; at least two thirds of it, forward.
        assert!(walked > 2.0, "{robot} walked {walked} m in 5 s at 0.6 m/s");
    }
}
