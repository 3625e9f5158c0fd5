//! `gait env` and `gait bench env` end to end.

mod common;
use common::gait;

#[test]
fn describes_the_task() {
    let out = gait(&["env", "--describe"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    for needle in [
        "36..48",
        "previous action",
        "lin_vel",
        "jump_takeoff",
        "500",
        "vx [-1.0, 2.0]",
        "20 s",
    ] {
        assert!(text.contains(needle), "missing {needle}:\n{text}");
    }
    // Overrides show.
    let out = gait(&["env", "--describe", "--set", "rewards.torque=-0.002"]);
    assert!(String::from_utf8(out.stdout).unwrap().contains("-0.002"));
}

#[test]
fn a_bad_setting_names_itself() {
    let out = gait(&["env", "--describe", "--set", "rewards.lin_vell=2"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("lin_vell"));
    let dir = std::env::temp_dir().join(format!("gait-env-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("task.toml");
    std::fs::write(&file, "[episode]\nlength_s = \"long\"\n").unwrap();
    let out = gait(&["env", "--describe", "--config", file.to_str().unwrap()]);
    std::fs::remove_dir_all(&dir).unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("task.toml") && err.contains("line 2"),
        "{err}"
    );
}

#[test]
fn the_printed_configuration_loads_back() {
    let out = gait(&["env", "--print-config"]);
    let text = String::from_utf8(out.stdout).unwrap();
    let back = gait_env_roundtrip(&text);
    assert_eq!(back, gait_env::EnvConfig::preset("seed").unwrap());
}

fn gait_env_roundtrip(text: &str) -> gait_env::EnvConfig {
    gait_env::EnvConfig::load("seed", Some(("printed", text)), &[]).unwrap()
}

#[test]
fn bench_env_reports_the_overhead() {
    let out = gait(&["bench", "env", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(r["envs"], 4096);
    assert!(r["physics_ms_per_step"].as_f64().unwrap() > 0.0);
    assert!(r["overhead_fraction"].is_number());
}

#[test]
fn bench_train_refuses_zero_threads() {
    let out = gait(&["bench", "train", "--threads", "1,0"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--threads") && err.contains("[1, 0]"), "{err}");
}
