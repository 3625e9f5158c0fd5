//! `gait model` end to end, as a user runs it.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn gait(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_gait"))
        .args(args)
        .env_remove("ROS_PACKAGE_PATH")
        .output()
        .expect("gait runs")
}

fn model_data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../gait-model/tests/data")
}

fn json_of(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "gait failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("valid JSON")
}

#[test]
fn describes_the_builtin_go2() {
    let report = json_of(&gait(&["model", "--json"]));
    assert!((report["total_mass_kg"].as_f64().unwrap() - 15.019).abs() < 1e-12);
    assert_eq!(report["dof"], 18);
    assert_eq!(report["nq"], 19);
    assert_eq!(report["root_joint"], "floating");
    assert_eq!(report["joints"].as_array().unwrap().len(), 12);
    assert_eq!(report["joints"][0]["name"], "FL_hip_joint");
    assert_eq!(report["joints"][2]["lower"], -2.7227);
    assert_eq!(
        report["collisions"].as_array().unwrap().len(),
        1 + 2 + 4 * 6
    );
    let frames = report["frames"].as_array().unwrap();
    let foot = frames.iter().find(|f| f["name"] == "RR_foot").unwrap();
    assert_eq!(foot["body"], "RR_calf");
    assert_eq!(foot["merged"], true);

    let text = gait(&["model"]);
    assert!(text.status.success());
    let text = String::from_utf8(text.stdout).unwrap();
    assert!(text.contains("total mass 15.019000 kg"), "{text}");
    assert!(text.contains("RL_calf_joint"), "{text}");
}

#[test]
fn describes_a_urdf_with_prismatic_joints_and_meshes() {
    let urdf = model_data().join("crane.urdf");
    let pkg = model_data().join("pkg");
    let out = gait(&[
        "model",
        "--json",
        "--urdf",
        urdf.to_str().unwrap(),
        "--package-path",
        pkg.to_str().unwrap(),
    ]);
    let report = json_of(&out);
    assert_eq!(report["root_joint"], "fixed");
    assert_eq!(report["dof"], 5);
    let kinds: Vec<&str> = report["joints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| j["type"].as_str().unwrap())
        .collect();
    assert_eq!(
        kinds,
        [
            "prismatic",
            "continuous",
            "prismatic",
            "revolute",
            "revolute"
        ]
    );
    // The prismatic axis "2 0 0" is normalised.
    assert_eq!(
        report["joints"][0]["axis"],
        serde_json::json!([1.0, 0.0, 0.0])
    );
    assert!((report["total_mass_kg"].as_f64().unwrap() - 37.5).abs() < 1e-12);
    assert_eq!(report["skipped_mesh_collisions"], 1);
    let mesh = report["visuals"]
        .as_array()
        .unwrap()
        .iter()
        .find(|v| v["link"] == "carriage")
        .unwrap();
    let path = mesh["mesh_path"]
        .as_str()
        .expect("package:// mesh resolved");
    assert!(Path::new(path).exists(), "{path}");
    // One warning for the skipped mesh collision.
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        stderr.matches("mesh collision geometry skipped").count(),
        1,
        "{stderr}"
    );

    // Without the package path the mesh is reported as not found, not an error.
    let report = json_of(&gait(&[
        "model",
        "--json",
        "--urdf",
        urdf.to_str().unwrap(),
    ]));
    let mesh = report["visuals"]
        .as_array()
        .unwrap()
        .iter()
        .find(|v| v["link"] == "carriage")
        .unwrap();
    assert!(mesh["mesh_path"].is_null());
}

#[test]
fn a_bad_urdf_fails_with_the_file_and_line() {
    let dir = std::env::temp_dir().join(format!("gait-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.urdf");
    std::fs::write(&bad, "<robot name=\"x\">\n<link name=\"a\"/>\n<joint name=\"j\" type=\"fixed\"><parent link=\"a\"/><child link=\"b\"/></joint>\n</robot>").unwrap();
    let out = gait(&["model", "--urdf", bad.to_str().unwrap()]);
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains(&format!(
            "{}:3: joint 'j': its child link 'b' is not defined",
            bad.display()
        )),
        "{stderr}"
    );
}
