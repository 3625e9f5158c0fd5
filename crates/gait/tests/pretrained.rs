//! The pretrained Go2 in `policies/go2/` is what the README's main command
//! (`gait train`, the default preset) produces: the same seed, config and
//! thread count reproduce its run's first metrics rows, number for number.
//! And `gait eval`, `gait export` and `gait play` pick it up by default.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The run that made the committed policy used this many threads (this
/// project's 2-core machine; the thread count is part of the result).
const THREADS: &str = "2";
/// Rows compared (iterations 1..=ROWS).
const ROWS: usize = 3;
/// Wall-clock columns, which differ from run to run.
const TIMING: [&str; 4] = ["elapsed_s", "steps_per_s", "collection_s", "learning_s"];

fn policies() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../policies/go2")
}

fn rows(text: &str) -> Vec<Vec<String>> {
    text.lines()
        .map(|l| l.split(',').map(String::from).collect())
        .collect()
}

/// `gait eval` of the pretrained policy, one environment per scenario, JSON
/// on stdout, with task changes.
fn eval(out: &Path, sets: &[&str]) -> std::process::Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_gait"));
    cmd.args(["eval", "--envs", "1", "--json", "--out"])
        .arg(out);
    for s in sets {
        cmd.args(["--set", s]);
    }
    cmd.output().unwrap()
}

#[test]
fn the_default_preset_reproduces_the_pretrained_runs_first_iterations() {
    let committed = std::fs::read_to_string(policies().join("metrics.csv")).unwrap();
    let committed = rows(&committed);
    let dir = std::env::temp_dir().join(format!("gait-pretrained-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = Command::new(env!("CARGO_BIN_EXE_gait"))
        .env("RAYON_NUM_THREADS", THREADS)
        .args(["train", "--iterations", &ROWS.to_string(), "--run-dir"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The default preset is the committed run's configuration, setting for
    // setting.
    let config = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    let committed_config = std::fs::read_to_string(policies().join("config.toml")).unwrap();
    let mut fresh: toml::Table = toml::from_str(&config).unwrap();
    let mut recorded: toml::Table = toml::from_str(&committed_config).unwrap();
    for t in [&mut fresh, &mut recorded] {
        t["run"].as_table_mut().unwrap().remove("iterations");
    }
    // The robot file's own joint damping and friction loss came after the
    // run: the plane presets train on free joints (`sim.damping` 0, which
    // every Go2 joint takes whole), so they change no number (the rows
    // below).
    let actuators = fresh["env"]["robot"]["actuators"].as_table_mut().unwrap();
    for (_, group) in actuators.iter_mut() {
        let group = group.as_table_mut().unwrap();
        assert_eq!(
            group.remove("damping").and_then(|v| v.as_float()),
            Some(2.0)
        );
        assert_eq!(
            group.remove("frictionloss").and_then(|v| v.as_float()),
            Some(0.2)
        );
    }
    assert_eq!(fresh, recorded);
    let fresh = rows(&std::fs::read_to_string(dir.join("metrics.csv")).unwrap());
    let header = &committed[0];
    assert_eq!(&fresh[0], header);
    for r in 1..=ROWS {
        for (c, name) in header.iter().enumerate() {
            if TIMING.contains(&name.as_str()) {
                continue;
            }
            assert_eq!(fresh[r][c], committed[r][c], "iteration {r}, column {name}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn eval_and_export_take_the_pretrained_policy_by_default() {
    let dir = std::env::temp_dir().join(format!("gait-pretrained-export-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let onnx = dir.join("policy.onnx");
    let out = Command::new(env!("CARGO_BIN_EXE_gait"))
        .args(["export", "--onnx"])
        .arg(&onnx)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The committed ONNX and contract are this export of the committed checkpoint
    // (but for the checkpoint's path, which the metadata records).
    let contract = std::fs::read_to_string(dir.join("policy.deploy.json")).unwrap();
    let committed = std::fs::read_to_string(policies().join("policy.deploy.json")).unwrap();
    assert_eq!(contract, committed);
    let out = eval(&dir, &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(report["checkpoint"]
        .as_str()
        .unwrap()
        .ends_with("policies/go2/model.safetensors"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `gait eval --set` changes the checkpoint's task: without PD stiffness the
/// robot cannot stand; an unknown key is named.
#[test]
fn eval_changes_apply_over_the_checkpoints_task() {
    let dir = std::env::temp_dir().join(format!("gait-pretrained-set-{}", std::process::id()));
    let out = eval(
        &dir,
        &[
            "robot.actuators.\".*\".kp=0.0",
            "robot.actuators.\".*\".kd=0.0",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let limp: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let stand = limp["scenarios"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["name"] == "stand")
        .unwrap();
    assert_eq!(stand["fall_rate"], 1.0, "no PD, no standing: {stand}");
    let out = eval(&dir, &["sim.dampng=1.0"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("sim.dampng") && err.contains("dampng"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
