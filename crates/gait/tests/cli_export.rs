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
    let contract_text = std::fs::read_to_string(dir.join("policy.deploy.json")).unwrap();
    let expected = gait_learner::onnx::export_policy(
        &ppo.ac,
        &[
            ("checkpoint", checkpoint.display().to_string()),
            ("iteration", "7".into()),
            ("gait_deploy", contract_text.clone()),
            ("task", "go2 flat".into()),
        ],
    );
    assert_eq!(
        bytes, expected,
        "the file holds the checkpoint's policy and the contract"
    );
    check_contract(&serde_json::from_str(&contract_text).unwrap());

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

/// The deploy contract of a checkpoint without a recorded task (SPEC's
/// task), against SPEC's numbers and an independent hash of the URDF.
fn check_contract(c: &serde_json::Value) {
    assert_eq!(c["format"], "gait-deploy/1");
    assert_eq!(c["robot"]["name"], "go2");
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../robots/go2/go2.urdf");
    let sum = Command::new("sha256sum").arg(urdf).output().unwrap();
    let sum = String::from_utf8_lossy(&sum.stdout);
    assert_eq!(
        c["robot"]["urdf_sha256"],
        sum.split_whitespace().next().unwrap()
    );
    // SPEC §2: the policy's joint order and default pose; §3: PD 20 / 0.5,
    // the URDF's efforts with calves at 35.55.
    let joints = c["joints"].as_array().unwrap();
    let names: Vec<&str> = joints.iter().map(|j| j["name"].as_str().unwrap()).collect();
    let legs = ["FR", "FL", "RR", "RL"];
    let want: Vec<String> = legs
        .iter()
        .flat_map(|l| ["hip", "thigh", "calf"].map(|p| format!("{l}_{p}_joint")))
        .collect();
    assert_eq!(names, want);
    for (i, j) in joints.iter().enumerate() {
        let rear = i >= 6;
        let (angle, effort) = match i % 3 {
            0 => (0.0, 23.7),
            1 => (if rear { 1.0 } else { 0.8 }, 23.7),
            _ => (-1.5, 35.55),
        };
        assert_eq!(j["default_angle"], angle, "{}", names[i]);
        assert_eq!(j["effort_limit"], effort, "{}", names[i]);
        assert_eq!(j["kp"], 20.0);
        assert_eq!(j["kd"], 0.5);
    }
    let ctl = &c["control"];
    assert_eq!(ctl["dt"], 0.02);
    assert_eq!(ctl["action_scale"], 0.25);
    assert_eq!(ctl["action_delay_steps"], 1.0);
    // SPEC §4: the 48 observations and their scales, block by block.
    let blocks: Vec<(String, u64, u64, f64)> = c["observation"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| {
            (
                b["name"].as_str().unwrap().to_string(),
                b["start"].as_u64().unwrap(),
                b["size"].as_u64().unwrap(),
                b["scale"][0].as_f64().unwrap(),
            )
        })
        .collect();
    let want = [
        ("base_ang_vel", 0, 3, 0.25),
        ("projected_gravity", 3, 3, 1.0),
        ("commands", 6, 6, 2.0),
        ("dof_pos", 12, 12, 1.0),
        ("dof_vel", 24, 12, 0.05),
        ("last_action", 36, 12, 1.0),
    ];
    for (got, want) in blocks.iter().zip(want) {
        assert_eq!((got.0.as_str(), got.1, got.2, got.3), want);
    }
    assert_eq!(
        c["commands"]["scales"],
        serde_json::json!([2.0, 2.0, 0.25, 1.0, 1.0, 1.0])
    );
    assert_eq!(
        c["commands"]["ranges"]["vx"],
        serde_json::json!([-1.0, 2.0])
    );
    assert_eq!(c["bodies"]["feet"][0], "FL_calf");
    assert_eq!(c["bodies"]["termination_contact"][0], "base");
}
