//! `gait export`: a checkpoint in, an ONNX file out that holds the
//! checkpoint's policy; bad input named in the error.

use std::collections::BTreeMap;
use std::process::Command;

use gait_learner::{Ppo, PpoConfig};

fn gait() -> Command {
    Command::new(env!("CARGO_BIN_EXE_gait"))
}

#[test]
fn export_writes_the_checkpoints_policy_as_onnx() {
    let dir = std::env::temp_dir().join(format!("gait-cli-export-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let checkpoint = dir.join("model_7.safetensors");
    let cfg = PpoConfig {
        actor_hidden: vec![32, 16],
        critic_hidden: vec![8],
        empirical_normalization: true,
        ..PpoConfig::default()
    };
    let ppo = Ppo::new(48, 12, 4, cfg);
    let extra = BTreeMap::from([("task".to_string(), "go2 flat".to_string())]);
    ppo.save_checkpoint(&checkpoint, 7, &extra).unwrap();

    let onnx = dir.join("policy.onnx");
    let out = gait()
        .args(["export", "--checkpoint"])
        .arg(&checkpoint)
        .arg("--onnx")
        .arg(&onnx)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("obs [batch, 48] -> actions [batch, 12], iteration 7"),
        "{stdout}"
    );
    let bytes = std::fs::read(&onnx).unwrap();
    let expected = gait_learner::onnx::export_policy(
        &ppo.ac,
        &[
            ("checkpoint", checkpoint.display().to_string()),
            ("iteration", "7".into()),
            ("task", "go2 flat".into()),
        ],
    );
    assert_eq!(bytes, expected, "the file holds the checkpoint's policy");

    let missing = dir.join("missing.safetensors");
    let out = gait()
        .args(["export", "--checkpoint"])
        .arg(&missing)
        .arg("--onnx")
        .arg(dir.join("x.onnx"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("missing.safetensors"), "{stderr}");
    assert!(!dir.join("x.onnx").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}
