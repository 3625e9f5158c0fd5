//! Policies in play: a checkpoint or an ONNX export of the task's shape
//! drives the session (and both give the same actions); a policy of another
//! shape is refused with both shapes named.

use std::collections::BTreeMap;

use gait_learner::{Ppo, PpoConfig};
use gait_viewer::{play_config, Policy, Session};

fn session(policy: Policy) -> Result<Session, gait_viewer::session::SessionError> {
    let cfg = play_config(gait_env::EnvConfig::preset("seed").unwrap(), 2);
    Session::new(gait_model::builtin::go2(), cfg, Some(policy))
}

#[test]
fn checkpoints_and_onnx_exports_drive_the_session_alike() {
    let dir = std::env::temp_dir().join(format!("gait-play-policy-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = PpoConfig {
        actor_hidden: vec![32, 16],
        critic_hidden: vec![8],
        empirical_normalization: true,
        ..PpoConfig::default()
    };
    let ppo = Ppo::new(48, 12, 2, cfg);
    let checkpoint = dir.join("model.safetensors");
    ppo.save_checkpoint(&checkpoint, 0, &BTreeMap::new())
        .unwrap();
    let onnx = dir.join("policy.onnx");
    std::fs::write(&onnx, gait_learner::onnx::export_policy(&ppo.ac, &[])).unwrap();

    let mut a = session(Policy::from_checkpoint(&checkpoint).unwrap()).unwrap();
    let mut b = session(Policy::from_onnx(&onnx).unwrap()).unwrap();
    for _ in 0..25 {
        a.step().unwrap();
        b.step().unwrap();
    }
    let (fa, fb) = (a.frame(), b.frame());
    let za = fa["envs"][0]["bodies"][3][2].as_f64().unwrap();
    let zb = fb["envs"][0]["bodies"][3][2].as_f64().unwrap();
    assert!((za - zb).abs() < 1e-3, "checkpoint {za} vs ONNX {zb}");

    let small = Ppo::new(4, 2, 1, PpoConfig::default());
    let wrong = dir.join("wrong.safetensors");
    small.save_checkpoint(&wrong, 0, &BTreeMap::new()).unwrap();
    let err = session(Policy::from_checkpoint(&wrong).unwrap())
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("4 observations to 2 actions") && err.contains("48"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
