//! Conversions between gait's coordinates and Pinocchio's and MuJoCo's.
//!
//! gait uses Pinocchio's layout (see the crate docs), except that a
//! continuous joint is one angle where Pinocchio stores (cos θ, sin θ).
//!
//! MuJoCo's free joint differs in two ways: `qpos` holds the quaternion
//! w-first, and `qvel[0..3]` is the base velocity in the **world** frame
//! (`qvel[3..6]` is the angular velocity in the base frame, as in gait).
//! With `R` the base rotation and `T = blockdiag(R, 1₃, 1)`:
//!
//! - `qvel = T v`;
//! - `qacc = T q̈ + [R (ω × v_b); 0; 0]` (gait's q̈ is d/dt of base-frame
//!   velocities, MuJoCo's the classical acceleration of the origin);
//! - `M = Tᵀ M_mj T` and `nle = Tᵀ (M_mj [R (ω × v_b); 0; 0] + qfrc_bias)`.
//!
//! Joint orders can differ between a MuJoCo model and gait's; these
//! functions assume the same joint order.

use gait_model::{JointKind, Model, RootJoint};
use glam::{DMat3, DQuat, DVec3};

/// Errors from converting coordinates.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ConventionError {
    #[error("q has {got} values, the robot's Pinocchio configuration has {expected}")]
    QLength { got: usize, expected: usize },
}

/// Length of Pinocchio's configuration vector for this model.
pub fn pinocchio_nq(model: &Model) -> usize {
    let base = if model.root_joint == RootJoint::Floating {
        7
    } else {
        0
    };
    base + model
        .joints()
        .map(|j| {
            if j.kind == JointKind::Continuous {
                2
            } else {
                1
            }
        })
        .sum::<usize>()
}

/// gait's q from Pinocchio's (continuous joints: angle = atan2(sin, cos)).
pub fn q_from_pinocchio(model: &Model, q_pin: &[f64]) -> Result<Vec<f64>, ConventionError> {
    let expected = pinocchio_nq(model);
    if q_pin.len() != expected {
        return Err(ConventionError::QLength {
            got: q_pin.len(),
            expected,
        });
    }
    let base = if model.root_joint == RootJoint::Floating {
        7
    } else {
        0
    };
    let mut q = q_pin[..base].to_vec();
    let mut k = base;
    for joint in model.joints() {
        if joint.kind == JointKind::Continuous {
            q.push(q_pin[k + 1].atan2(q_pin[k]));
            k += 2;
        } else {
            q.push(q_pin[k]);
            k += 1;
        }
    }
    Ok(q)
}

/// Pinocchio's q from gait's.
pub fn q_to_pinocchio(model: &Model, q: &[f64]) -> Vec<f64> {
    let base = if model.root_joint == RootJoint::Floating {
        7
    } else {
        0
    };
    let mut out = q[..base].to_vec();
    for (joint, &angle) in model.joints().zip(&q[base..]) {
        if joint.kind == JointKind::Continuous {
            out.extend([angle.cos(), angle.sin()]);
        } else {
            out.push(angle);
        }
    }
    out
}

fn base_rotation(q: &[f64]) -> DMat3 {
    DMat3::from_quat(DQuat::from_xyzw(q[3], q[4], q[5], q[6]).normalize())
}

/// MuJoCo's `qpos` of a floating-base robot: the quaternion goes w-first.
pub fn mujoco_qpos(q: &[f64]) -> Vec<f64> {
    let mut out = q.to_vec();
    out[3..7].copy_from_slice(&[q[6], q[3], q[4], q[5]]);
    out
}

/// MuJoCo's `qvel`: the base's linear velocity turned into the world frame.
pub fn mujoco_qvel(q: &[f64], v: &[f64]) -> Vec<f64> {
    let mut out = v.to_vec();
    let world = base_rotation(q) * DVec3::from_slice(&v[..3]);
    out[..3].copy_from_slice(&world.to_array());
    out
}

/// gait's `v` from MuJoCo's `qvel` at configuration `q` (gait's layout).
pub fn v_from_mujoco(q: &[f64], qvel: &[f64]) -> Vec<f64> {
    let mut out = qvel.to_vec();
    let local = base_rotation(q).transpose() * DVec3::from_slice(&qvel[..3]);
    out[..3].copy_from_slice(&local.to_array());
    out
}

/// MuJoCo's `qacc` from gait's q̈.
pub fn mujoco_qacc(q: &[f64], v: &[f64], qdd: &[f64]) -> Vec<f64> {
    let r = base_rotation(q);
    let (vb, w) = (DVec3::from_slice(&v[..3]), DVec3::from_slice(&v[3..6]));
    let mut out = qdd.to_vec();
    let lin = r * (DVec3::from_slice(&qdd[..3]) + w.cross(vb));
    out[..3].copy_from_slice(&lin.to_array());
    out
}

/// gait's mass matrix from MuJoCo's (row-major `nv × nv`): `Tᵀ M_mj T`.
pub fn mass_matrix_from_mujoco(q: &[f64], m_mj: &[f64]) -> Vec<f64> {
    let nv = (m_mj.len() as f64).sqrt() as usize;
    let t = transform(q, nv);
    let mut tmp = vec![0.0; nv * nv];
    let mut out = vec![0.0; nv * nv];
    // tmp = M_mj T, out = Tᵀ tmp
    for i in 0..nv {
        for j in 0..nv {
            tmp[i * nv + j] = (0..nv).map(|k| m_mj[i * nv + k] * t[k * nv + j]).sum();
        }
    }
    for i in 0..nv {
        for j in 0..nv {
            out[i * nv + j] = (0..nv).map(|k| t[k * nv + i] * tmp[k * nv + j]).sum();
        }
    }
    out
}

/// gait's bias forces from MuJoCo's `qfrc_bias` and mass matrix.
pub fn bias_from_mujoco(q: &[f64], v: &[f64], m_mj: &[f64], qfrc_bias: &[f64]) -> Vec<f64> {
    let nv = v.len();
    let r = base_rotation(q);
    let (vb, w) = (DVec3::from_slice(&v[..3]), DVec3::from_slice(&v[3..6]));
    let shift = r * w.cross(vb);
    let mut inner: Vec<f64> = qfrc_bias.to_vec();
    for (i, value) in inner.iter_mut().enumerate() {
        *value += (0..3).map(|k| m_mj[i * nv + k] * shift[k]).sum::<f64>();
    }
    let t = transform(q, nv);
    (0..nv)
        .map(|i| (0..nv).map(|k| t[k * nv + i] * inner[k]).sum())
        .collect()
}

fn transform(q: &[f64], nv: usize) -> Vec<f64> {
    let r = base_rotation(q);
    let mut t = vec![0.0; nv * nv];
    for i in 0..nv {
        t[i * nv + i] = 1.0;
    }
    for i in 0..3 {
        for j in 0..3 {
            t[i * nv + j] = r.col(j)[i];
        }
    }
    t
}
