//! Robots built into gait, so that it needs no files to run.

use crate::model::Model;
use crate::urdf::{parse_str, LoadOptions};

/// gait's own URDF of the Unitree Go2, written from Unitree's published
/// figures (see the file's header).
pub const GO2_URDF: &str = include_str!("../../../robots/go2/go2.urdf");

/// The Unitree Go2 with a floating base.
pub fn go2() -> Model {
    parse_str(GO2_URDF, None, &LoadOptions::default())
        .expect("the built-in Go2 URDF is valid (tested)")
}

/// The Go2's joints in the order the policy uses for actions and
/// observations (SPEC §2), which differs from the model's joint order.
pub const GO2_POLICY_JOINT_ORDER: [&str; 12] = [
    "FR_hip_joint",
    "FR_thigh_joint",
    "FR_calf_joint",
    "FL_hip_joint",
    "FL_thigh_joint",
    "FL_calf_joint",
    "RR_hip_joint",
    "RR_thigh_joint",
    "RR_calf_joint",
    "RL_hip_joint",
    "RL_thigh_joint",
    "RL_calf_joint",
];

/// Names of the Go2's foot frames (merged into the calves).
pub const GO2_FEET: [&str; 4] = ["FL_foot", "FR_foot", "RL_foot", "RR_foot"];

/// The Go2's standing angle of a joint (SPEC §2): hips 0, thighs 0.8 front
/// and 1.0 rear, calves −1.5; `None` for a joint the Go2 does not have.
pub fn go2_default_angle(joint: &str) -> Option<f64> {
    if !GO2_POLICY_JOINT_ORDER.contains(&joint) {
        return None;
    }
    Some(if joint.contains("hip") {
        0.0
    } else if joint.contains("thigh") {
        if joint.starts_with('F') {
            0.8
        } else {
            1.0
        }
    } else {
        -1.5
    })
}

/// The Go2's standing pose in the model's joint order. For another robot, zeros.
pub fn go2_default_pose(model: &Model) -> Vec<f64> {
    model
        .joints()
        .map(|j| go2_default_angle(&j.name).unwrap_or(0.0))
        .collect()
}
