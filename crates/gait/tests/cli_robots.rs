//! `--robot` end to end: `gait robot check`, a training smoke run of every
//! built-in robot, and checkpoints that refuse another robot.
//!
//! Robots other than the Go2 come from PyPI's `example-robot-data`: their
//! runs skip with a message when it is not installed, and fail instead when
//! `GAIT_REQUIRE_ROBOTS` is set.

use std::path::PathBuf;
use std::process::{Command, Output};

mod common;
use common::gait;

fn text(out: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// False (with a message) when `robot`'s URDF is not installed.
fn installed(robot: &str) -> bool {
    let out = gait(&["robot", "check", robot]);
    if out.status.success() {
        return true;
    }
    let why = text(&out);
    assert!(
        std::env::var_os("GAIT_REQUIRE_ROBOTS").is_none(),
        "{robot}: {why}"
    );
    assert!(why.contains("example-robot-data"), "{why}");
    eprintln!("skipped {robot}: {why}");
    false
}

fn temp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("gait-robots-{name}-{}", std::process::id()))
}

#[test]
fn robot_check_reports_what_the_task_uses() {
    let out = gait(&["robot", "check", "go2"]);
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    for needle in [
        "15.02 kg",
        "FR_hip_joint",
        "35.0",
        "FL_foot (on FL_calf)",
        "base, FL_thigh",
        "FR_hip_joint ↔ FL_hip_joint (-1)",
        "4 of 4 feet down",
    ] {
        assert!(t.contains(needle), "missing {needle}:\n{t}");
    }
    // A bad robot file names itself.
    let file = temp("bad.toml");
    std::fs::write(&file, "name = \"x\"\nurdf = \"builtin:go2\"\n").unwrap();
    let out = gait(&["robot", "check", file.to_str().unwrap()]);
    let _ = std::fs::remove_file(&file);
    assert!(!out.status.success());
    assert!(text(&out).contains("bad.toml"), "{}", text(&out));
}

/// Two iterations of the smoke preset on every robot, then `eval` of the
/// checkpoint picks the robot up from it and refuses another.
#[test]
fn every_robot_trains_and_its_checkpoint_knows_its_robot() {
    for robot in ["go2", "a1", "anymal_b", "b1"] {
        if !installed(robot) {
            continue;
        }
        let dir = temp(robot);
        let _ = std::fs::remove_dir_all(&dir);
        let out = gait(&[
            "train",
            "--preset",
            "tiny",
            "--robot",
            robot,
            "--iterations",
            "2",
            "--run-dir",
            dir.to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{robot}: {}", text(&out));
        let config = std::fs::read_to_string(dir.join("config.toml")).unwrap();
        assert!(config.contains(&format!("name = \"{robot}\"")), "{config}");
        assert!(config.contains("urdf_sha256"), "{config}");
        let checkpoint = dir.join("model_2.safetensors");
        let checkpoint = checkpoint.to_str().unwrap();
        let out = gait(&["eval", "--checkpoint", checkpoint, "--envs", "1", "--json"]);
        assert!(out.status.success(), "{robot}: {}", text(&out));
        let other = if robot == "go2" { "a1" } else { "go2" };
        let out = gait(&[
            "eval",
            "--checkpoint",
            checkpoint,
            "--robot",
            other,
            "--envs",
            "1",
        ]);
        let why = text(&out);
        assert!(!out.status.success(), "{robot} evaluated as {other}");
        assert!(
            why.contains(&format!("trained on robot '{robot}'")),
            "{why}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// The Go2's robot file, given as a file, trains exactly as the default
/// does: the committed pretrained run's first metrics rows, number for
/// number (rows that match, column for column, those of the run made
/// before robot files existed).
#[test]
fn the_go2_robot_file_trains_bit_for_bit_as_the_default() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let file = root.join("robots/go2/robot.toml");
    let dir = temp("go2-file");
    let _ = std::fs::remove_dir_all(&dir);
    let out = Command::new(env!("CARGO_BIN_EXE_gait"))
        .env("RAYON_NUM_THREADS", "2")
        .args(["train", "--iterations", "2", "--robot"])
        .arg(&file)
        .arg("--run-dir")
        .arg(&dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    let rows = |t: String| -> Vec<Vec<String>> {
        t.lines()
            .map(|l| l.split(',').map(String::from).collect())
            .collect()
    };
    let fresh = rows(std::fs::read_to_string(dir.join("metrics.csv")).unwrap());
    let committed = rows(std::fs::read_to_string(root.join("policies/go2/metrics.csv")).unwrap());
    let timing = ["elapsed_s", "steps_per_s", "collection_s", "learning_s"];
    for r in 1..=2 {
        for (c, name) in committed[0].iter().enumerate() {
            if !timing.contains(&name.as_str()) {
                assert_eq!(fresh[r][c], committed[r][c], "iteration {r}, {name}");
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
