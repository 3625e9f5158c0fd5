//! `tools/sim2sim_mujoco.py` on an exported policy, in real MuJoCo (PyPI's
//! `mujoco` and `onnxruntime`; CI installs them and sets
//! `GAIT_REQUIRE_PYTHON_READERS`, which makes these run instead of skip):
//! bad input is refused with the file and the missing joint named, and a
//! policy that only holds the default pose stands in MuJoCo as it stands in
//! gait.

use std::path::{Path, PathBuf};
use std::process::Command;

use gait_learner::{Ppo, PpoConfig};

fn tool() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tools/sim2sim_mujoco.py")
}

fn menagerie() -> Option<PathBuf> {
    let shared = std::env::var_os("GAIT_SHARED_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared"));
    let scene = shared.join("robots/go2/mjcf-menagerie/scene_primitives.xml");
    scene.is_file().then_some(scene)
}

/// Whether Python has mujoco and onnxruntime; a failure when CI requires them.
fn mujoco_available() -> bool {
    let ok = Command::new("python3")
        .args(["-c", "import mujoco, onnxruntime"])
        .status()
        .is_ok_and(|s| s.success());
    if !ok && std::env::var_os("GAIT_REQUIRE_PYTHON_READERS").is_some() {
        panic!("GAIT_REQUIRE_PYTHON_READERS is set but python3 lacks mujoco or onnxruntime");
    }
    if !ok {
        eprintln!("skipped: python3 lacks mujoco or onnxruntime");
    }
    ok
}

/// A policy whose actions are all zero (zero weights): PD holds the default
/// pose. Its task (the seed's) has one history frame, so the contract's
/// `steps_ago` blocks go through the tool too.
fn standing_policy(dir: &Path) -> PathBuf {
    let checkpoint = dir.join("model_1.safetensors");
    let cfg = PpoConfig {
        actor_hidden: vec![8],
        critic_hidden: vec![8],
        ..PpoConfig::default()
    };
    let mut task = gait_env::EnvConfig::preset("seed").unwrap();
    task.observation.history_steps = 1;
    let mut ppo = Ppo::new(48 + 42, 12, 1, cfg);
    ppo.ac.params.iter_mut().for_each(|p| *p = 0.0);
    let extra = [("env_config".to_string(), task.to_toml())].into();
    ppo.save_checkpoint(&checkpoint, 1, &extra).unwrap();
    let onnx = dir.join("stand.onnx");
    let out = Command::new(env!("CARGO_BIN_EXE_gait"))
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
    onnx
}

#[test]
fn sim2sim_refuses_bad_input_and_stands_like_gait() {
    if !mujoco_available() {
        return;
    }
    let dir = std::env::temp_dir().join(format!("gait-sim2sim-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let onnx = standing_policy(&dir);

    // An ONNX without a contract (the learner's exporter, no metadata) and
    // no `.deploy.json` beside it.
    let (ac, _) = gait_learner::ActorCritic::load(&dir.join("model_1.safetensors")).unwrap();
    let bare = dir.join("bare.onnx");
    std::fs::write(&bare, gait_learner::onnx::export_policy(&ac, &[])).unwrap();
    let out = Command::new("python3")
        .arg(tool())
        .arg(&bare)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bare.onnx") && err.contains("no deploy contract"),
        "{err}"
    );

    // An MJCF that lacks the contract's first joint: named.
    let mjcf = dir.join("one_leg.xml");
    std::fs::write(
        &mjcf,
        r#"<mujoco><worldbody><geom type="plane" size="1 1 0.1"/>
        <body name="base" pos="0 0 0.4"><freejoint/><geom type="box" size="0.1 0.1 0.1"/>
        <body name="FL_hip"><joint name="FL_hip_joint" axis="1 0 0"/><geom type="sphere" size="0.02"/></body>
        </body></worldbody><actuator><motor joint="FL_hip_joint"/></actuator></mujoco>"#,
    )
    .unwrap();
    let out = Command::new("python3")
        .arg(tool())
        .arg(&onnx)
        .arg("--mjcf")
        .arg(&mjcf)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("one_leg.xml") && err.contains("no joint 'FR_hip_joint'"),
        "{err}"
    );

    // Standing: held at the default pose, the Go2 stands in MuJoCo at the
    // height it stands at in gait (the two models' masses and legs agree),
    // and neither falls standing still.
    let Some(scene) = menagerie() else {
        eprintln!("skipped the standing comparison: no shared Menagerie Go2");
        return;
    };
    let eval = Command::new(env!("CARGO_BIN_EXE_gait"))
        .args(["eval", "--envs", "1", "--json", "--checkpoint"])
        .arg(dir.join("model_1.safetensors"))
        .arg("--out")
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        eval.status.success(),
        "{}",
        String::from_utf8_lossy(&eval.stderr)
    );
    let gait: serde_json::Value = serde_json::from_slice(&eval.stdout).unwrap();
    let out = Command::new("python3")
        .arg(tool())
        .arg(&onnx)
        .arg("--mjcf")
        .arg(&scene)
        .args(["--envs", "1", "--json", "--gait"])
        .arg(env!("CARGO_BIN_EXE_gait"))
        .arg("--gait-eval")
        .arg(dir.join("eval_model_1.json"))
        .output()
        .unwrap();
    // Standing still misses the tracking targets: exit 1, with a report.
    assert_eq!(
        out.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mj: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let (hg, hm) = (
        gait["standing_height_m"].as_f64().unwrap(),
        mj["standing_height_m"].as_f64().unwrap(),
    );
    assert!(
        (hg - hm).abs() < 0.02,
        "standing height: gait {hg}, MuJoCo {hm}"
    );
    let stand = |r: &serde_json::Value| {
        r["scenarios"]
            .as_array()
            .unwrap()
            .iter()
            .find(|s| s["name"] == "stand")
            .unwrap()["fall_rate"]
            .as_f64()
            .unwrap()
    };
    assert_eq!((stand(&gait), stand(&mj)), (0.0, 0.0));
    // The plot: `gait plot sim2sim` drew both simulators' traces, a panel
    // per velocity scenario, from the report's 0.2 s traces.
    let traces = mj["velocity_traces"].as_array().unwrap();
    assert_eq!(traces.len(), mj["scenarios"].as_array().unwrap().len());
    assert_eq!(
        traces[0].as_array().unwrap().len(),
        100,
        "20 s in 0.2 s means"
    );
    let plot = mj["plot"].as_str().expect("a plot in the report");
    let png = std::fs::read(plot).unwrap();
    let decoder = png::Decoder::new(std::io::Cursor::new(&png));
    let info = decoder.read_info().unwrap().info().clone();
    assert_eq!(info.width, 3 * 400, "three columns of panels");
    let _ = std::fs::remove_dir_all(&dir);
}
