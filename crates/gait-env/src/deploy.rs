//! The deploy contract: everything a program that runs an exported policy
//! on another simulator or on the robot needs, and nothing it must guess.
//! `gait export` writes it beside the ONNX (`*.deploy.json`) and into the
//! ONNX's `metadata_props` (key [`METADATA_KEY`]); `tools/sim2sim_mujoco.py`
//! runs a policy from it alone.
//!
//! The loop it describes, every `control.dt` seconds:
//! 1. observe (the `observation` blocks, in order, each `(x − offset) · scale`;
//!    a block with `steps_ago` k > 0 holds that quantity as observed k policy
//!    steps before, and right after a reset the present value);
//! 2. `actions = policy(obs)`, clipped to `±control.clip_actions`;
//! 3. the PD target of joint i is `default_angle_i + action_scale · action_i`,
//!    taking effect `control.action_delay_steps` policy steps after the
//!    observation (1: the action computed now is applied from the next step);
//! 4. at every physics step, `τ_i = clamp(kp_i (q*_i − q_i) − kd_i q̇_i, ±effort_limit_i)`.

use std::collections::BTreeMap;

use gait_model::Model;
use serde::{Deserialize, Serialize};

use crate::config::{EnvConfig, RandomizationConfig};
use crate::env::base_obs_len;
use crate::jump::JumpConfig;
use crate::robot::RobotError;

/// The ONNX metadata key that holds the contract's JSON.
pub const METADATA_KEY: &str = "gait_deploy";
/// This layout's name and version.
pub const FORMAT: &str = "gait-deploy/1";

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DeployContract {
    pub format: String,
    pub robot: RobotInfo,
    pub policy: PolicyIo,
    /// In the policy's order (actions and the per-joint observation blocks).
    pub joints: Vec<JointSpec>,
    pub control: Control,
    pub observation: Vec<ObservationBlock>,
    /// The `height_scan` block's grid, for a policy that reads one: its
    /// points, their extent, the offset subtracted and the clip (the
    /// block's description says the same in words).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub height_scan: Option<crate::terrain::ScanConfig>,
    pub commands: Commands,
    pub bodies: Bodies,
    /// What the policy was trained on (for sim-to-sim set-ups and sweeps):
    /// the nominal physics and the randomisation ranges around it.
    pub training: Training,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobotInfo {
    pub name: String,
    /// SHA-256 of the URDF text the policy was trained on.
    pub urdf_sha256: String,
    pub mass_kg: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PolicyIo {
    pub input: String,
    pub output: String,
    pub obs_dim: usize,
    pub action_dim: usize,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointSpec {
    pub name: String,
    pub default_angle: f64,
    pub kp: f64,
    pub kd: f64,
    pub effort_limit: f64,
    /// The joint's damping (N·m·s/rad) and friction loss (N·m) in the
    /// nominal physics it trained on (`training`'s in its share: the robot
    /// file's per joint).
    #[serde(default)]
    pub damping: f64,
    #[serde(default)]
    pub frictionloss: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Control {
    /// Policy period (s) and the physics steps in it during training.
    pub dt: f64,
    pub substeps: usize,
    pub action_scale: f64,
    pub clip_actions: f64,
    /// Policy steps from an observation to its action's target taking effect.
    pub action_delay_steps: f64,
    /// Where PD runs: at every physics step, from the latest target.
    pub pd: String,
}

/// `size` numbers from `start`: `(x − offset) · scale`, per element.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObservationBlock {
    pub name: String,
    pub start: usize,
    pub size: usize,
    pub scale: Vec<f64>,
    pub description: String,
    /// Half-width of the uniform noise training added (before scaling); 0: none.
    pub training_noise: f64,
    /// 0: the present value; k: the value observed k policy steps before
    /// (the history frames, `observation.history_steps`).
    #[serde(default)]
    pub steps_ago: usize,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Commands {
    /// The `commands` observation block, element by element.
    pub layout: Vec<String>,
    pub scales: Vec<f64>,
    /// Trained ranges (min, max) of vx, vy (m/s), wz (rad/s), height (m).
    pub ranges: BTreeMap<String, [f64; 2]>,
    /// The height command while standing or walking (m).
    pub nominal_height: f64,
    /// The jump command's apex range (m) and the state machine that turns a
    /// trigger into the jump_active / jump_phase inputs.
    pub jump_apex: [f64; 2],
    pub jump: JumpConfig,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Bodies {
    /// The base (free-floating root) body.
    pub base: String,
    /// Bodies that carry the feet (FL, FR, RL, RR) and the foot frames.
    pub feet: Vec<String>,
    pub foot_frames: Vec<String>,
    /// Bodies whose contact with the ground is a fall.
    pub termination_contact: Vec<String>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Training {
    /// Episodes start with the base this high (m), at the default angles.
    pub init_height: f64,
    pub friction: f64,
    pub cone: String,
    pub armature: f64,
    pub damping: f64,
    pub frictionloss: f64,
    pub randomization: RandomizationConfig,
}

/// The observation blocks: SPEC's six, then each history frame's (all but
/// the commands), with `steps_ago`, then the base velocity and the height
/// scan when the policy reads them.
fn observation_blocks(cfg: &EnvConfig, nj: usize) -> Vec<ObservationBlock> {
    let o = &cfg.observation;
    let noise = |x: f64| if o.noise { x } else { 0.0 };
    let block =
        |name: &str, start: usize, size: usize, scale: Vec<f64>, description: &str, n: f64| {
            ObservationBlock {
                name: name.into(),
                start,
                size,
                scale,
                description: description.into(),
                training_noise: n,
                steps_ago: 0,
            }
        };
    let mut observation = vec![
        block(
            "base_ang_vel",
            0,
            3,
            vec![o.ang_vel_scale; 3],
            "base angular velocity, base frame (rad/s)",
            noise(o.noise_ang_vel),
        ),
        block(
            "projected_gravity",
            3,
            3,
            vec![o.gravity_scale; 3],
            "the unit gravity direction (0, 0, −1) in the base frame",
            noise(o.noise_gravity),
        ),
        block(
            "commands",
            6,
            6,
            o.command_scales.to_vec(),
            "the commands, in `commands.layout` order",
            0.0,
        ),
        block(
            "dof_pos",
            12,
            nj,
            vec![o.dof_pos_scale; nj],
            "joint angles minus default_angle, policy order (rad)",
            noise(o.noise_dof_pos),
        ),
        block(
            "dof_vel",
            12 + nj,
            nj,
            vec![o.dof_vel_scale; nj],
            "joint velocities, policy order (rad/s)",
            noise(o.noise_dof_vel),
        ),
        block(
            "last_action",
            12 + 2 * nj,
            nj,
            vec![o.action_scale; nj],
            "the policy's last output after clipping, policy order",
            0.0,
        ),
    ];
    // History frames: the same blocks but the commands, k steps back.
    let (frame, present) = (crate::env::history_frame_len(nj), observation.len());
    for k in 1..=o.history_steps {
        let mut start = base_obs_len(nj) + (k - 1) * frame;
        for b in 0..present {
            if observation[b].name == "commands" {
                continue;
            }
            let mut past = observation[b].clone();
            past.start = start;
            past.steps_ago = k;
            past.description = format!("{}, {k} policy step(s) before", past.description);
            start += past.size;
            observation.push(past);
        }
    }
    if o.base_lin_vel {
        observation.push(block(
            "base_lin_vel",
            o.lin_vel_start(nj),
            3,
            vec![o.lin_vel_scale; 3],
            "the base's linear velocity in the base frame (m/s): not sensed, so on the \
             robot it comes from a state estimator",
            noise(o.noise_lin_vel),
        ));
    }
    if o.height_scan.actor() {
        let sc = &o.scan;
        let [nx, ny] = sc.points;
        observation.push(block(
            "height_scan",
            o.scan_start(nj),
            sc.len(),
            vec![o.height_scan_scale; sc.len()],
            &format!(
                "the ground under a {nx} × {ny} grid over {} × {} m centred on the base, \
                 turned with its yaw, x the inner index: base z − ground z − {}, clipped \
                 to ±{} (m)",
                sc.size[0], sc.size[1], sc.offset, sc.clip
            ),
            noise(o.noise_height_scan),
        ));
    }
    observation
}

/// The contract of a policy trained on `cfg` with `model` (`cfg.robot`
/// names the robot and the hash of its URDF).
pub fn contract(model: &Model, cfg: &EnvConfig) -> Result<DeployContract, RobotError> {
    let robot = cfg.robot.resolve(model)?;
    let joints = robot
        .joint_names
        .iter()
        .zip(&robot.policy_to_model)
        .zip(&robot.default_pose)
        .map(|((name, &m), &default_angle)| JointSpec {
            name: name.clone(),
            default_angle,
            kp: robot.gains[m][0],
            kd: robot.gains[m][1],
            effort_limit: robot.effort[m],
            damping: cfg.sim.damping * robot.passive_shares[m][0],
            frictionloss: cfg.sim.frictionloss * robot.passive_shares[m][1],
        })
        .collect::<Vec<_>>();
    let nj = joints.len();
    let o = &cfg.observation;
    let observation = observation_blocks(cfg, nj);
    let c = &cfg.commands;
    let ranges = [
        ("vx", c.vx),
        ("vy", c.vy),
        ("wz", c.wz),
        ("height", cfg.robot.height_range),
    ]
    .into_iter()
    .map(|(k, r)| (k.to_string(), r))
    .collect();
    let body_name = |b: usize| model.bodies[b].name.clone();
    let termination = robot.terminate.iter().map(|&b| body_name(b)).collect();
    Ok(DeployContract {
        format: FORMAT.into(),
        robot: RobotInfo {
            name: cfg.robot.name.clone(),
            urdf_sha256: cfg.robot.urdf_sha256.clone(),
            mass_kg: model.bodies.iter().map(|b| b.inertia.mass).sum(),
        },
        policy: PolicyIo {
            input: "obs".into(),
            output: "actions".into(),
            obs_dim: o.actor_len(nj),
            action_dim: nj,
        },
        joints,
        control: Control {
            dt: cfg.sim.dt,
            substeps: cfg.sim.substeps,
            action_scale: cfg.robot.action_scale,
            clip_actions: cfg.control.clip_actions,
            action_delay_steps: 1.0,
            pd: "every physics step, from the latest target".into(),
        },
        observation,
        height_scan: o.height_scan.actor().then(|| o.scan.clone()),
        commands: Commands {
            layout: ["vx", "vy", "wz", "height", "jump_active", "jump_phase"]
                .map(String::from)
                .to_vec(),
            scales: o.command_scales.to_vec(),
            ranges,
            nominal_height: cfg.robot.nominal_height,
            jump_apex: c.jump_apex,
            jump: cfg.jump.clone(),
        },
        bodies: Bodies {
            base: body_name(0),
            feet: robot.feet.iter().map(|&b| body_name(b)).collect(),
            foot_frames: robot.foot_names.clone(),
            termination_contact: termination,
        },
        training: Training {
            init_height: cfg.robot.init_height,
            friction: cfg.sim.friction,
            cone: cfg.sim.cone.clone(),
            armature: cfg.sim.armature,
            damping: cfg.sim.damping,
            frictionloss: cfg.sim.frictionloss,
            randomization: cfg.randomization.clone(),
        },
    })
}
