//! The task's left–right mirror: reflecting the world in the robot's
//! sagittal (x–z) plane, `S = diag(1, −1, 1)`, maps one valid situation of
//! the task to another. The maps here say how the reflection moves and
//! flips each observation and action, for the learner's mirror loss
//! (`gait_learner::symmetry`).
//!
//! - vectors (gravity, commanded velocity) go to `S v`: y flips;
//! - pseudovectors (angular velocity, yaw-rate command) go to `−S ω`: x and z flip;
//! - each joint swaps with its mirror (`FL_` ↔ `FR_`, `RL_` ↔ `RR_`), and
//!   its angle flips when the reflection turns its rotation around: a
//!   rotation about axis `a` by θ becomes one about `S a` by −θ, so the sign
//!   is `−(a′ · S a)` for the mirror joint's axis `a′` (both in the base
//!   frame at the zero pose): −1 for the Go2's hips (x axes), +1 for thighs
//!   and calves (y axes).

use gait_model::Model;
use glam::DVec3;

/// Signed permutations `y[i] = sign[i] · x[index[i]]` of one observation
/// row and one action row.
#[derive(Clone, Debug, PartialEq)]
pub struct Mirror {
    pub observation_index: Vec<usize>,
    pub observation_sign: Vec<f32>,
    pub action_index: Vec<usize>,
    pub action_sign: Vec<f32>,
}

/// Why a robot has no mirror.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum MirrorError {
    #[error("joint '{0}' has no left/right mirror joint (names like FL_… / FR_…)")]
    NoPartner(String),
    #[error("joints '{0}' and '{1}' do not turn about mirrored axes")]
    Axes(String, String),
    #[error("the default pose is not mirror-symmetric at '{0}' and '{1}'")]
    DefaultPose(String, String),
    #[error("the robot file turns the mirror off (mirror = false)")]
    Off,
}

/// The name of the joint on the other side, from the naming conventions
/// of legged robots: a leg's side letter after its front/rear letter
/// (`FL_hip_joint` ↔ `FR_hip_joint`, Unitree's), before its fore/hind letter
/// (`LF_HAA` ↔ `RF_HAA`, `LH_KFE` ↔ `RH_KFE`, ANYbotics'; `lf_haa_joint`,
/// HyQ's), or a whole word
/// (`left_knee` ↔ `right_knee`, `L_hip` ↔ `R_hip`, `hip_l` ↔ `hip_r`).
/// `None`: the name has no side (a joint on the robot's midline).
pub fn partner_name(name: &str) -> Option<String> {
    let chars: Vec<char> = name.chars().collect();
    let swap = |c: char| match c {
        'L' => Some('R'),
        'R' => Some('L'),
        'l' => Some('r'),
        'r' => Some('l'),
        _ => None,
    };
    let token_end = chars
        .iter()
        .position(|c| !c.is_ascii_alphabetic())
        .unwrap_or(chars.len());
    // A two-letter leg token at the start: FL_, RR_, HL_ (side second), or
    // LF_, RH_ (side first).
    if token_end == 2 && chars.len() > 2 {
        let (a, b) = (chars[0], chars[1]);
        let mut out = chars.clone();
        if matches!(a, 'F' | 'R' | 'H' | 'M' | 'f' | 'r' | 'h' | 'm')
            && matches!(b, 'L' | 'R' | 'l' | 'r')
        {
            out[1] = swap(b)?;
            return Some(out.into_iter().collect());
        }
        if matches!(a, 'L' | 'R' | 'l' | 'r') && matches!(b, 'F' | 'H' | 'M' | 'f' | 'h' | 'm') {
            out[0] = swap(a)?;
            return Some(out.into_iter().collect());
        }
    }
    // A side word anywhere, between separators.
    let words: Vec<&str> = name.split(['_', '-', '.']).collect();
    for (i, w) in words.iter().enumerate() {
        let other = match *w {
            "left" => "right",
            "right" => "left",
            "Left" => "Right",
            "Right" => "Left",
            "L" => "R",
            "R" => "L",
            "l" => "r",
            "r" => "l",
            _ => continue,
        };
        let mut out = String::new();
        let mut rest = name;
        for (k, word) in words.iter().enumerate() {
            let (piece, tail) = rest.split_at(word.len());
            out.push_str(if k == i { other } else { piece });
            let mut it = tail.chars();
            if let Some(sep) = it.next() {
                out.push(sep);
            }
            rest = it.as_str();
        }
        return Some(out);
    }
    // `left_`/`right_` or `l_`/`r_` glued to a word: leftHip, lHip.
    for (a, b) in [
        ("left", "right"),
        ("right", "left"),
        ("Left", "Right"),
        ("Right", "Left"),
    ] {
        if let Some(rest) = name.strip_prefix(a) {
            return Some(format!("{b}{rest}"));
        }
    }
    None
}

/// Each joint's axis in the base frame at the zero pose, by joint name.
fn base_frame_axes(model: &Model) -> Vec<(String, DVec3)> {
    let mut rotation = vec![glam::DMat3::IDENTITY; model.bodies.len()];
    let mut axes = Vec::new();
    for (b, body) in model.bodies.iter().enumerate() {
        if let (Some(parent), Some(joint)) = (body.parent, &body.joint) {
            rotation[b] = rotation[parent] * joint.placement.rotation;
            axes.push((joint.name.clone(), rotation[b] * joint.axis));
        }
    }
    axes
}

/// The mirror of the 48-number observation (SPEC §4), its `history` frames
/// (each mirrored as the blocks it copies), and the action, for joints in
/// `order` (the policy's) with `default_pose` in that order.
/// `lin_vel`: the base's velocity follows the history (x, −y, z).
/// `scan`: the height scan's grid (`[nx, ny]`, x the inner index,
/// symmetric about the base's x axis) when it follows the history: point
/// (ix, iy) swaps with (ix, ny − 1 − iy), a height unchanged.
pub fn mirror(
    model: &Model,
    order: &[String],
    default_pose: &[f64],
    history: usize,
    lin_vel: bool,
    scan: Option<[usize; 2]>,
) -> Result<Mirror, MirrorError> {
    let axes = base_frame_axes(model);
    let axis_of = |name: &str| axes.iter().find(|(n, _)| n == name).map(|(_, a)| *a);
    let reflect = |v: DVec3| DVec3::new(v.x, -v.y, v.z);
    let nj = order.len();
    let mut joint_index = vec![0; nj];
    let mut joint_sign = vec![0.0f32; nj];
    for (p, name) in order.iter().enumerate() {
        // A joint without a side lies on the midline: its own mirror.
        let other = partner_name(name).unwrap_or_else(|| name.clone());
        let q = order
            .iter()
            .position(|n| *n == other)
            .ok_or_else(|| MirrorError::NoPartner(name.clone()))?;
        let (a, b) = (
            axis_of(name).ok_or_else(|| MirrorError::NoPartner(name.clone()))?,
            axis_of(&other).ok_or_else(|| MirrorError::NoPartner(other.clone()))?,
        );
        let dot = b.dot(reflect(a));
        if (dot.abs() - 1.0).abs() > 1e-6 {
            return Err(MirrorError::Axes(name.clone(), other));
        }
        let sign = -dot.signum();
        if (default_pose[q] - sign * default_pose[p]).abs() > 1e-9 {
            return Err(MirrorError::DefaultPose(name.clone(), other));
        }
        joint_index[p] = q;
        joint_sign[p] = sign as f32;
    }
    // Angular velocity, gravity, commands (vx, vy, ωz, h, jump flag, phase).
    let mut observation_index: Vec<usize> = (0..12).collect();
    let mut observation_sign = vec![
        -1.0, 1.0, -1.0, // ω: a pseudovector
        1.0, -1.0, 1.0, // gravity: a vector
        1.0, -1.0, -1.0, 1.0, 1.0, 1.0, // commands
    ];
    // Joint positions, joint velocities, previous actions.
    for block in [12, 12 + nj, 12 + 2 * nj] {
        for p in 0..nj {
            observation_index.push(block + joint_index[p]);
            observation_sign.push(joint_sign[p]);
        }
    }
    // History frames: angular velocity and gravity as above, then the three
    // joint blocks.
    let base = observation_index.len();
    let frame = crate::env::history_frame_len(nj);
    for k in 0..history {
        let start = base + k * frame;
        for i in 0..6 {
            observation_index.push(start + i);
            observation_sign.push(observation_sign[i]);
        }
        for block in 0..3 {
            for p in 0..nj {
                observation_index.push(start + 6 + block * nj + joint_index[p]);
                observation_sign.push(joint_sign[p]);
            }
        }
    }
    if lin_vel {
        let start = observation_index.len();
        for (i, sign) in [1.0, -1.0, 1.0].into_iter().enumerate() {
            observation_index.push(start + i);
            observation_sign.push(sign);
        }
    }
    if let Some([nx, ny]) = scan {
        let start = observation_index.len();
        for iy in 0..ny {
            for ix in 0..nx {
                observation_index.push(start + (ny - 1 - iy) * nx + ix);
                observation_sign.push(1.0);
            }
        }
    }
    Ok(Mirror {
        observation_index,
        observation_sign,
        action_index: joint_index,
        action_sign: joint_sign,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn partners_swap_the_side_letter_only() {
        assert_eq!(
            partner_name("FL_hip_joint").as_deref(),
            Some("FR_hip_joint")
        );
        assert_eq!(
            partner_name("RR_calf_joint").as_deref(),
            Some("RL_calf_joint")
        );
        assert_eq!(partner_name("FX_hip_joint"), None);
        assert_eq!(partner_name("neck"), None);
        // ANYbotics' legs, sides as words, HyQ's hind legs.
        assert_eq!(partner_name("LF_HAA").as_deref(), Some("RF_HAA"));
        assert_eq!(partner_name("RH_KFE").as_deref(), Some("LH_KFE"));
        assert_eq!(
            partner_name("lf_haa_joint").as_deref(),
            Some("rf_haa_joint")
        );
        assert_eq!(
            partner_name("left_knee_joint").as_deref(),
            Some("right_knee_joint")
        );
        assert_eq!(partner_name("hip_r").as_deref(), Some("hip_l"));
        assert_eq!(partner_name("L_hip_pitch").as_deref(), Some("R_hip_pitch"));
        assert_eq!(partner_name("waist_yaw_joint"), None);
    }
}
