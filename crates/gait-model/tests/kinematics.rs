//! Forward kinematics against Pinocchio.

mod common;

use common::*;
use gait_model::{builtin, Pose};
use glam::{DQuat, DVec3};

/// The Go2's feet at the 20 states of the shared Pinocchio reference.
#[test]
fn go2_feet_match_the_shared_pinocchio_reference() {
    let Some(shared) = shared_dir() else { return };
    let reference = json(shared.join("reference/go2_pinocchio_dynamics.json"));
    let go2 = builtin::go2();
    let order: Vec<String> = serde_json::from_value(reference["joint_order"].clone()).unwrap();
    let model_order: Vec<&str> = go2.joints().map(|j| j.name.as_str()).collect();
    assert_eq!(order, model_order, "joint order is Pinocchio's");
    let states = reference["states"].as_array().unwrap();
    assert_eq!(states.len(), 20);
    for (n, s) in states.iter().enumerate() {
        let q = floats(&s["q"]);
        // q = [x y z | qx qy qz qw | 12 joints]
        let base = Pose::from_translation_quat(
            DVec3::new(q[0], q[1], q[2]),
            DQuat::from_xyzw(q[3], q[4], q[5], q[6]),
        );
        let bodies = go2.body_poses(&base, &q[7..]);
        for leg in ["FL", "FR", "RL", "RR"] {
            let frame = go2.frame_index(&format!("{leg}_foot")).unwrap();
            let got = go2.frame_pose(&bodies, frame).translation;
            let want = vec3(&s["foot_frame_pos_world"][leg]);
            assert_vec_close(&format!("state {n} {leg} foot"), got, want, 1e-9);
        }
    }
}

/// Every link frame of gait's own test robots (the Go2 and a fixed-base crane
/// with prismatic and continuous joints) against Pinocchio, and the merged
/// mass properties of every body.
#[test]
fn all_frames_and_body_inertias_match_pinocchio() {
    let reference = json(data_dir().join("pinocchio_fk.json"));
    for robot in reference["robots"].as_array().unwrap() {
        let urdf = robot["urdf"].as_str().unwrap();
        let model = load(repo_root().join(urdf));
        let order: Vec<String> = serde_json::from_value(robot["joint_order"].clone()).unwrap();
        let ours: Vec<&str> = model.joints().map(|j| j.name.as_str()).collect();
        assert_eq!(order, ours, "{urdf}: joint order");

        let bodies = robot["bodies"].as_array().unwrap();
        assert_eq!(bodies.len(), model.bodies.len(), "{urdf}: body count");
        for (b, want) in model.bodies.iter().zip(bodies) {
            let what = format!("{urdf} body {}", b.name);
            assert_close(&what, b.inertia.mass, want["mass"].as_f64().unwrap(), 1e-12);
            assert_vec_close(&what, b.inertia.com, vec3(&want["com"]), 1e-12);
            let d = max_abs_mat(&b.inertia.inertia_com, &mat3(&want["inertia_com"]));
            assert!(d < 1e-12, "{what}: inertia differs by {d:e}");
        }

        for (n, s) in robot["states"].as_array().unwrap().iter().enumerate() {
            let base = if s["base_pos"].is_null() {
                Pose::IDENTITY
            } else {
                let p = floats(&s["base_pos"]);
                let r = floats(&s["base_quat_xyzw"]);
                Pose::from_translation_quat(
                    DVec3::new(p[0], p[1], p[2]),
                    DQuat::from_xyzw(r[0], r[1], r[2], r[3]),
                )
            };
            let q = floats(&s["joint_positions"]);
            let poses = model.body_poses(&base, &q);
            let frames = s["frames"].as_object().unwrap();
            for (name, want) in frames {
                if name == "universe" {
                    continue;
                }
                let f = model
                    .frame_index(name)
                    .unwrap_or_else(|| panic!("{urdf}: no frame {name}"));
                let got = model.frame_pose(&poses, f);
                let want = Pose::new(mat3(&want["rot"]), vec3(&want["pos"]));
                assert_pose_close(&format!("{urdf} state {n} frame {name}"), &got, &want, 1e-9);
            }
        }
    }
}

#[test]
fn massless_subtrees_are_found() {
    // The built-in Go2 has none; the arm below has a massless wrist with a massless tool.
    assert!(builtin::go2().massless_subtrees().is_empty());
    let urdf = r#"<robot name="arm">
      <link name="world"/>
      <link name="l1"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
      <link name="wrist"/> <link name="tool"/> <link name="loaded"/>
      <link name="weight"><inertial><mass value="0.2"/></inertial></link>
      <joint name="j1" type="revolute"><parent link="world"/><child link="l1"/><limit effort="1" velocity="1"/></joint>
      <joint name="j2" type="revolute"><parent link="l1"/><child link="wrist"/><limit effort="1" velocity="1"/></joint>
      <joint name="j3" type="prismatic"><parent link="wrist"/><child link="tool"/><limit effort="1" velocity="1"/></joint>
      <joint name="j4" type="continuous"><parent link="l1"/><child link="loaded"/></joint>
      <joint name="j5" type="fixed"><parent link="loaded"/><child link="weight"/></joint>
    </robot>"#;
    let model = gait_model::parse_str(urdf, None, &Default::default()).unwrap();
    assert_eq!(model.massless_subtrees(), vec!["j2", "j3"]);
}

/// A hand-derived case: a planar two-link arm.
#[test]
fn planar_arm_matches_hand_derived_positions() {
    let urdf = r#"<robot name="arm">
      <link name="world"/>
      <link name="l1"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
      <link name="l2"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
      <link name="tip"/>
      <joint name="j1" type="revolute"><parent link="world"/><child link="l1"/><axis xyz="0 0 1"/>
        <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
      <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.5 0 0"/><axis xyz="0 0 1"/>
        <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
      <joint name="tip_fixed" type="fixed"><parent link="l2"/><child link="tip"/><origin xyz="0.3 0 0"/></joint>
    </robot>"#;
    let model = gait_model::parse_str(urdf, None, &Default::default()).unwrap();
    assert_eq!(model.root_joint, gait_model::RootJoint::Fixed);
    let (a, b) = (0.4_f64, -1.1_f64);
    let poses = model.body_poses(&Pose::IDENTITY, &[a, b]);
    let tip = model
        .frame_pose(&poses, model.frame_index("tip").unwrap())
        .translation;
    let want = DVec3::new(
        0.5 * a.cos() + 0.3 * (a + b).cos(),
        0.5 * a.sin() + 0.3 * (a + b).sin(),
        0.0,
    );
    assert_vec_close("tip", tip, want, 1e-15);
}
