//! `tools/sim2sim_mujoco.py` on an exported policy, in real MuJoCo (PyPI's
//! `mujoco` and `onnxruntime`; CI installs them and sets
//! `GAIT_REQUIRE_PYTHON_READERS`, which makes these run instead of skip):
//! bad input is refused with the file and the missing joint named, and a
//! policy that only holds the default pose stands in MuJoCo as it stands in
//! gait.

use std::ffi::OsStr;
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
/// pose. Its task (the seed's) has one history frame and reads the base
/// velocity, so the contract's `steps_ago` blocks and its `base_lin_vel`
/// block go through the tool too.
fn standing_policy(dir: &Path) -> PathBuf {
    let checkpoint = dir.join("model_1.safetensors");
    let cfg = PpoConfig {
        actor_hidden: vec![8],
        critic_hidden: vec![8],
        ..PpoConfig::default()
    };
    let mut task = gait_env::EnvConfig::preset("seed").unwrap();
    task.observation.history_steps = 1;
    task.observation.base_lin_vel = true;
    let mut ppo = Ppo::new(48 + 42 + 3, 12, 1, cfg);
    ppo.ac.params.iter_mut().for_each(|p| *p = 0.0);
    let extra = [("env_config".to_string(), task.to_toml())].into();
    ppo.save_checkpoint(&checkpoint, 1, &extra).unwrap();
    let onnx = dir.join("stand.onnx");
    gait([
        "export".as_ref(),
        "--checkpoint".as_ref(),
        checkpoint.as_os_str(),
        "--onnx".as_ref(),
        onnx.as_os_str(),
    ]);
    onnx
}

/// `gait ARGS`, which must succeed; its standard output.
fn gait<'a>(args: impl IntoIterator<Item = &'a OsStr>) -> Vec<u8> {
    let args: Vec<&OsStr> = args.into_iter().collect();
    let out = Command::new(env!("CARGO_BIN_EXE_gait"))
        .args(&args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "gait {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out.stdout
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
    let checkpoint = dir.join("model_1.safetensors");
    let eval = gait(
        ["eval", "--envs", "1", "--json", "--checkpoint"]
            .map(OsStr::new)
            .into_iter()
            .chain([checkpoint.as_os_str(), "--out".as_ref(), dir.as_os_str()]),
    );
    let gait: serde_json::Value = serde_json::from_slice(&eval).unwrap();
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

/// The heights `gait export --terrain` wrote, as gait's height field.
fn exported_field(dir: &Path) -> gait_sim::heightfield::HeightField {
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("terrain.json")).unwrap()).unwrap();
    let bin = std::fs::read(dir.join("terrain.bin")).unwrap();
    let heights: Vec<f32> = bin[8..]
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    let n = |k: &str| meta[k].as_u64().unwrap() as usize;
    let origin = [
        meta["origin"][0].as_f64().unwrap(),
        meta["origin"][1].as_f64().unwrap(),
    ];
    gait_sim::heightfield::HeightField::new(
        n("rows"),
        n("cols"),
        meta["spacing"].as_f64().unwrap(),
        origin,
        heights,
    )
    .unwrap()
}

/// The courses in MuJoCo (`--terrain DIR`, the field `gait export
/// --terrain DIR --courses` wrote): the height scan the tool computes from
/// MuJoCo's ground (rays onto the height field) is gait's at poses over
/// stairs, a slope, rough ground and obstacles, turned every way; a policy
/// that reads the scan runs through the tool; and the pretrained Go2
/// crosses the flat course in MuJoCo as in gait.
#[test]
fn sim2sim_runs_the_courses_and_scans_the_ground_as_gait_does() {
    if !mujoco_available() {
        return;
    }
    let Some(scene) = menagerie() else {
        eprintln!("skipped: no shared Menagerie Go2");
        return;
    };
    let dir = std::env::temp_dir().join(format!("gait-sim2sim-courses-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let gait = |args: &[&str]| gait(args.iter().map(OsStr::new));
    let courses = dir.join("courses");
    gait(&[
        "export",
        "--terrain",
        courses.to_str().unwrap(),
        "--courses",
    ]);

    // A policy that reads the scan (zero weights: it stands).
    let mut task = gait_env::EnvConfig::preset("seed").unwrap();
    task.ground.kind = gait_env::config::GroundKind::Terrain;
    task.observation.height_scan = gait_env::config::ScanUse::Actor;
    let cfg = PpoConfig {
        actor_hidden: vec![8],
        critic_hidden: vec![8],
        ..PpoConfig::default()
    };
    let mut ppo = Ppo::new(48 + 187, 12, 1, cfg);
    ppo.ac.params.iter_mut().for_each(|p| *p = 0.0);
    let checkpoint = dir.join("model_1.safetensors");
    let extra = [("env_config".to_string(), task.to_toml())].into();
    ppo.save_checkpoint(&checkpoint, 1, &extra).unwrap();
    let onnx = dir.join("scan.onnx");
    gait(&[
        "export",
        "--checkpoint",
        checkpoint.to_str().unwrap(),
        "--onnx",
        onnx.to_str().unwrap(),
    ]);

    // The scan at poses (course, x, yaw): MuJoCo's against gait's.
    let script = r#"
import json, math, sys
import mujoco
sys.path.insert(0, sys.argv[1])
import sim2sim_mujoco as s2s, sim2sim_terrain as st
onnx, mjcf, directory = sys.argv[2:5]
session, contract = s2s.load_contract(onnx)
t = st.load_terrain(directory)
robot = s2s.Robot(mjcf, contract, s2s.changes_namespace({}), model=st.model_on_terrain(mjcf, t))
ground = st.Ground(robot.m, t["range"][1] + 1.0)
e = st.CourseEnv(robot, contract, 0, 7, [0, 0, 0, 0.3], ground, t["starts"][0])
out = []
for course, x, yaw in [(2, 2.55, 0.3), (4, 2.2, 0.0), (5, 3.0, -0.5), (6, 4.0, 1.2), (7, 5.0, 2.5), (1, 3.1, -2.9)]:
    y = (course + 0.5) * 6.0
    z = ground.height(e.d, x, y) + 0.32
    b = robot.base_qadr
    e.d.qpos[b : b + 7] = [x, y, z, math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)]
    mujoco.mj_forward(robot.m, e.d)
    out.append({"base": [x, y, z], "yaw": yaw, "scan": list(e.height_scan(e.state()[0]))})
# A robot started 0.75 m to the side of the flat course's centre line.
side = st.CourseEnv(robot, contract, 1, 7, [0, 0, 0, 0.3], ground, t["starts"][0], st.lateral_offset(3, 4, 1.0))
print(json.dumps({"poses": out, "side_y": float(side.d.qpos[robot.base_qadr + 1]), "centre_y": t["starts"][0][1]}))
"#;
    let tools = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tools");
    let out = Command::new("python3")
        .arg("-c")
        .arg(script)
        .arg(&tools)
        .arg(&onnx)
        .arg(&scene)
        .arg(&courses)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let poses = &report["poses"];
    // Robot 3 of 4 over ±1 m starts 0.75 m to the left, as in gait eval.
    let side = report["side_y"].as_f64().unwrap() - report["centre_y"].as_f64().unwrap();
    assert!(
        (side - 0.75).abs() < 1e-9,
        "MuJoCo's robot 3 of 4 starts {side} m aside"
    );
    let field = exported_field(&courses);
    let scan = gait_env::terrain::ScanConfig::default();
    let mut varied = 0.0f64;
    for pose in poses.as_array().unwrap() {
        let f = |v: &serde_json::Value| v.as_f64().unwrap();
        let base = [
            f(&pose["base"][0]),
            f(&pose["base"][1]),
            f(&pose["base"][2]),
        ];
        let mut want = vec![0.0; scan.len()];
        scan.scan(Some(&field), base, f(&pose["yaw"]), &mut want);
        let got: Vec<f64> = pose["scan"].as_array().unwrap().iter().map(f).collect();
        let worst = got
            .iter()
            .zip(&want)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(
            worst < 1e-4,
            "at {base:?}: MuJoCo's scan differs by {worst} m"
        );
        let (lo, hi) = want
            .iter()
            .fold((f64::MAX, f64::MIN), |(l, h), &x| (l.min(x), h.max(x)));
        varied = varied.max(hi - lo);
    }
    assert!(varied > 0.1, "the poses see uneven ground ({varied} m)");

    // The scan policy through the tool, one robot a course: it stands.
    let run = |policy: &Path, eval: Option<&Path>| {
        let mut cmd = Command::new("python3");
        cmd.arg(tool())
            .arg(policy)
            .arg("--mjcf")
            .arg(&scene)
            .arg("--terrain")
            .arg(&courses)
            .args(["--envs", "2", "--json"]);
        if let Some(e) = eval {
            cmd.arg("--gait-eval-terrain").arg(e);
        }
        let out = cmd.output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        report
    };
    let course = |r: &serde_json::Value, name: &str, key: &str| {
        r["courses"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["name"] == name)
            .unwrap()[key]
            .as_f64()
            .unwrap()
    };
    let standing = run(&onnx, None);
    assert_eq!(standing["courses"].as_array().unwrap().len(), 8);
    assert!(course(&standing, "flat", "mean_progress_m").abs() < 0.5);
    assert_eq!(course(&standing, "flat", "fall_rate"), 0.0);

    // The pretrained Go2 (flat) walks the flat course in both simulators.
    let pretrained = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../policies/go2");
    let eval_json = dir.join("eval_terrain.json");
    std::fs::write(
        &eval_json,
        gait(&[
            "eval",
            "--terrain",
            "--envs",
            "2",
            "--json",
            "--out",
            dir.to_str().unwrap(),
        ]),
    )
    .unwrap();
    let walking = run(&pretrained.join("policy.onnx"), Some(&eval_json));
    assert_eq!(walking["gait"].as_array().unwrap().len(), 8);
    assert_eq!(walking["spread_m"], 1.0);
    // gait's report and MuJoCo's must be of the same protocol.
    let out = Command::new("python3")
        .arg(tool())
        .arg(pretrained.join("policy.onnx"))
        .arg("--mjcf")
        .arg(&scene)
        .arg("--terrain")
        .arg(&courses)
        .args(["--envs", "1", "--spread", "0", "--gait-eval-terrain"])
        .arg(&eval_json)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--spread"), "{err}");
    assert_eq!(course(&walking, "flat", "success_rate"), 1.0);
    assert!(course(&walking, "flat", "lin_vel_error") < 0.2);
    let _ = std::fs::remove_dir_all(&dir);
}
