//! `gait dynamics` end to end: Pinocchio-layout states in, Pinocchio's
//! numbers out.

use std::path::{Path, PathBuf};

mod common;
use common::gait;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn temp_file(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("gait-cli-dyn-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

fn rel_err(a: &serde_json::Value, b: &serde_json::Value) -> f64 {
    let flat = |v: &serde_json::Value| -> Vec<f64> {
        match v {
            serde_json::Value::Array(items) if items.first().is_some_and(|x| x.is_array()) => items
                .iter()
                .flat_map(|r| r.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()))
                .collect(),
            serde_json::Value::Array(items) => items.iter().map(|x| x.as_f64().unwrap()).collect(),
            _ => panic!("not an array"),
        }
    };
    let (a, b) = (flat(a), flat(b));
    assert_eq!(a.len(), b.len());
    let scale = b.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    a.iter()
        .zip(&b)
        .fold(0.0_f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

/// The eel (floating base, continuous and prismatic joints) from the
/// committed Pinocchio reference, through the command line.
#[test]
fn agrees_with_pinocchio_on_a_robot_with_continuous_and_prismatic_joints() {
    let data = repo().join("crates/gait-sim/tests/data/pinocchio_dynamics.json");
    let reference: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(data).unwrap()).unwrap();
    let robot = reference["robots"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["urdf"].as_str().unwrap().ends_with("eel.urdf"))
        .unwrap();
    let states = temp_file(
        "eel_states.json",
        &serde_json::json!({ "states": robot["states"] }).to_string(),
    );
    let urdf = repo().join(robot["urdf"].as_str().unwrap());
    let out = gait(&[
        "dynamics",
        "--urdf",
        urdf.to_str().unwrap(),
        "--states",
        states.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let result: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(result["nq"], 20);
    let got = result["states"].as_array().unwrap();
    let want = robot["states"].as_array().unwrap();
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(want) {
        for key in ["M", "nle", "ddq_aba"] {
            let e = rel_err(&g[key], &w[key]);
            assert!(e < 1e-9, "{key}: relative error {e:e}");
        }
    }
}

/// The shared Go2 reference file is itself a valid states file.
#[test]
fn reads_the_shared_reference_file_as_it_is() {
    let shared = std::env::var_os("GAIT_SHARED_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo().join("../shared"));
    let file = shared.join("reference/go2_pinocchio_dynamics.json");
    if !file.exists() {
        assert!(
            std::env::var_os("GAIT_REQUIRE_SHARED").is_none(),
            "missing {}",
            file.display()
        );
        eprintln!("SKIPPED: {} not found", file.display());
        return;
    }
    let out = gait(&["dynamics", "--states", file.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let result: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let reference: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
    for (g, w) in result["states"]
        .as_array()
        .unwrap()
        .iter()
        .zip(reference["states"].as_array().unwrap())
    {
        for key in ["M", "nle", "ddq_aba"] {
            assert!(rel_err(&g[key], &w[key]) < 1e-9, "{key}");
        }
    }
}

#[test]
fn bad_states_name_the_state_and_field() {
    let file = temp_file(
        "bad.json",
        r#"{"states": [{"q": [0,0,0.4,0,0,0,1, 0,0.8,-1.5, 0,0.8,-1.5, 0,1,-1.5, 0,1,-1.5], "v": [0], "tau": []}]}"#,
    );
    let out = gait(&["dynamics", "--states", file.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("states[0].v: has 1 values, the robot needs 18"),
        "{err}"
    );
    let file = temp_file("notjson.json", "{\"states\": 3}");
    let out = gait(&["dynamics", "--states", file.to_str().unwrap()]);
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("notjson.json: expected"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The benchmark runs and reports every configuration (its numbers are
/// measurements, not checked here).
#[test]
fn bench_dynamics_reports_every_configuration() {
    let out = gait(&["bench", "dynamics", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rows = report["rows"].as_array().unwrap();
    // f32 in the training pack (16 lanes with AVX-512) and in packs of 8, f64 in 4.
    let train_lanes = <gait_sim::TrainPack as gait_sim::Real>::LANES;
    let mut packs = vec![("f32", train_lanes), ("f64", 4)];
    if train_lanes != 8 {
        packs.push(("f32", 8));
    }
    assert_eq!(rows.len(), 6 * packs.len());
    for (scalar, lanes) in packs {
        for worlds in [1, 64, 4096] {
            for threads in [1, 2] {
                let row = rows
                    .iter()
                    .find(|r| {
                        r["scalar"] == scalar
                            && r["lanes"] == lanes
                            && r["worlds"] == worlds
                            && r["threads"] == threads
                    })
                    .unwrap_or_else(|| panic!("{scalar}×{lanes} {worlds} {threads}"));
                assert!(row["us_per_world"].as_f64().unwrap() > 0.0);
            }
        }
    }
    // Either Pinocchio was timed, or the report says why not.
    assert!(report["pinocchio"].is_object() != report["pinocchio_not_measured"].is_string());
}
