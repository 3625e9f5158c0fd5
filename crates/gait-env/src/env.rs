//! N locomotion environments batched on one simulator.
//!
//! One [`LocomotionEnv::step`], along the data flow:
//! 1. actions: clipped; the PD target of step t is `q_default + 0.25 a_{t−1}`
//!    (one step of delay, zero after a reset), mapped from the policy's joint
//!    order to the model's in one place ([`LocomotionEnv::policy_to_model`]);
//! 2. physics: pushes, one policy step of the simulator;
//! 3. task: rewards (every term, logged per episode), the jump state
//!    machine, terminations (tilt, ground contact of the robot file's
//!    `terminate_contacts` bodies, non-finite state)
//!    and time-outs (reported apart), command resampling and jump triggers;
//! 4. resets of the environments that ended, with randomisation (and, on
//!    terrain, the curriculum's next tile);
//! 5. observations (and the height scan).
//!
//! On terrain (`ground.kind = "terrain"`) every world stands on its own
//! tile of one shared height field; heights in the task (the height
//! reward, jumps, the privileged base height) are above the ground under
//! the base, which on a plane is z itself.

use std::sync::Arc;

use gait_model::{Model, Pose};
use gait_sim::collision::Terrain as SimTerrain;
use gait_sim::constraint::Cone;
use gait_sim::heightfield::HeightField;
use gait_sim::sim::WorldParams;
use gait_sim::{Sim, SimConfig, SimError, TrainPack};
use rayon::prelude::*;

use crate::config::{EnvConfig, GroundKind, TrotGate};
use crate::jump::{self, JumpInputs, JumpPhase, JumpState};
use crate::rewards;
use crate::rng::Rng;
use crate::robot::{Robot, RobotError};
use crate::terrain::{self, LevelMove, Terrain};

/// Observation length (SPEC §4's layout) of a robot with `joints` joints,
/// before any history frames (`observation.history_steps`;
/// [`LocomotionEnv::obs_dim`] counts them): angular velocity, gravity and
/// six commands, then joint angles, velocities and last actions. 48 for
/// twelve joints.
pub const fn base_obs_len(joints: usize) -> usize {
    12 + 3 * joints
}

/// The most joints a robot may have (per-world scratch arrays are this long).
pub const MAX_JOINTS: usize = 32;

/// Numbers in one history frame: angular velocity, gravity, and the joint
/// angles, velocities and last action of `joints` joints.
pub const fn history_frame_len(joints: usize) -> usize {
    6 + 3 * joints
}
/// The privileged observation: what the simulator knows and the robot's
/// sensors do not, for an asymmetric critic (`observation.privileged`).
/// Each number is scaled to order one by a fixed rule, given here (the
/// learner does not normalise it). Randomised quantities are the episode's
/// draw; a nominal value when their randomisation is off. One contact
/// number per foot, in the robot file's order.
pub fn privileged_layout(foot_names: &[String]) -> Vec<(String, &'static str)> {
    let mut layout: Vec<(String, &'static str)> = [
        ("base_lin_vel_x", "m/s in the base frame, × 2"),
        ("base_lin_vel_y", "m/s in the base frame, × 2"),
        ("base_lin_vel_z", "m/s in the base frame, × 2"),
        ("base_height", "(z − robot.nominal_height) m × 4"),
    ]
    .map(|(n, d)| (n.to_string(), d))
    .to_vec();
    for foot in foot_names {
        let side = foot.split('_').next().unwrap_or(foot);
        layout.push((
            format!("contact_{side}"),
            "1 when the foot touches the ground",
        ));
    }
    layout.extend(PRIVILEGED_PHYSICS.map(|(n, d)| (n.to_string(), d)));
    layout
}

/// The physics part of the privileged observation, after the contacts.
const PRIVILEGED_PHYSICS: [(&str, &str); 12] = [
    ("friction", "(μ − 0.8) / 0.4"),
    ("kp_scale", "(s − 1) / 0.2"),
    ("kd_scale", "(s − 1) / 0.2"),
    ("motor_strength", "(s − 1) / 0.2"),
    ("added_base_mass", "kg / 2"),
    ("base_com_offset_x", "m / 0.05"),
    ("base_com_offset_y", "m / 0.05"),
    ("base_com_offset_z", "m / 0.05"),
    ("damping", "N·m·s/rad / 1.5"),
    ("frictionloss", "N·m / 0.3"),
    ("armature", "(kg·m² − 0.01) / 0.01"),
    ("latency", "policy steps − 1"),
];

/// Privileged observation length of a robot with `feet` feet (20 for four).
pub const fn privileged_len(feet: usize) -> usize {
    4 + feet + PRIVILEGED_PHYSICS.len()
}
/// The reward terms, in the order of [`EpisodeInfo::terms`].
pub const TERMS: [&str; 17] = [
    "lin_vel",
    "yaw_rate",
    "height",
    "action_rate",
    "pose",
    "vertical_velocity",
    "torque",
    "orientation",
    "jump_takeoff",
    "jump_landing",
    "feet_air_time",
    "foot_slip",
    "penalised_contact",
    "joint_limit",
    "joint_acceleration",
    "foot_clearance",
    "trot",
];
const N_TERMS: usize = TERMS.len();
/// Where `jump_takeoff` sits in `TERMS` (the apex bonus adds to it).
const TAKEOFF_TERM: usize = 8;
const _: () = assert!(same_name(TERMS[TAKEOFF_TERM], "jump_takeoff"));

const fn same_name(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        if a[i] != b[i] {
            return false;
        }
        i += 1;
    }
    true
}

/// What an episode summed up to, reported when it ends.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpisodeInfo {
    pub env: usize,
    pub episode_return: f64,
    pub length: usize,
    /// The episode's sum of each reward term (see [`TERMS`]).
    pub terms: [f64; N_TERMS],
    /// Ended by a termination (not a time-out).
    pub terminated: bool,
    /// Ended because the state stopped being finite.
    pub nonfinite: bool,
}

#[derive(Clone, Debug)]
struct EnvState {
    rng: Rng,
    /// vx, vy, ωz, height.
    command: [f64; 4],
    jump: JumpState,
    /// Time since the last jump ended (s; large when none has).
    since_jump: f64,
    command_timer: f64,
    push_timer: f64,
    steps: usize,
    episode_return: f64,
    terms: [f64; N_TERMS],
    /// a_t, the policy's latest output (policy order), a_{t−1}, applied now
    /// (SPEC's one-step delay), and a_{t−2}, for latencies over one step.
    action: Vec<f32>,
    previous_action: Vec<f32>,
    older_action: Vec<f32>,
    /// This episode's latency from observation to PD target (policy steps).
    latency: f64,
    /// This episode's physics, as drawn (`None`: the configured value).
    params: WorldParams,
    /// Per foot: time since it left the ground (s), whether it touched in
    /// the last step, and its world position then (for the slip).
    air_time: Vec<f64>,
    last_contact: Vec<bool>,
    foot_pos: Vec<[f64; 3]>,
    /// Joint velocities of the last step (policy order), for the acceleration.
    last_dof_vel: Vec<f64>,
    /// Scratch for the body poses (forward kinematics of the feet).
    poses: Vec<Pose>,
    /// The history frames must start afresh from the next observation
    /// (after a reset or a teleport: a robot with no past).
    history_fresh: bool,
    done: bool,
    terminated: bool,
    nonfinite: bool,
    /// On terrain: the tile (curriculum level, type column), the spawn
    /// point's centre, and the distance commanded this episode (m).
    level: usize,
    column: usize,
    origin: [f64; 3],
    /// Where the commands would have taken the robot from `origin` had it
    /// tracked them: the commanded velocity, turned to the base's heading,
    /// integrated (m). Its length, not the commanded path's: a robot that
    /// tracks commands which change direction ends nearer its start than
    /// the path is long, and the curriculum must not demote it for that.
    commanded_displacement: [f64; 2],
    /// The curriculum's move at the last reset (none before the first).
    last_move: Option<LevelMove>,
    /// Scratch for the height scan (m).
    scan: Vec<f64>,
}

#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error(transparent)]
    Robot(#[from] RobotError),
    #[error("the robot has {0} joints; gait handles at most {MAX_JOINTS}")]
    TooManyJoints(usize),
    #[error("sim.cone must be 'pyramidal' or 'elliptic', got '{0}'")]
    Cone(String),
    #[error("actions: expected {want} numbers ({envs} environments × {joints} joints), got {got}")]
    ActionLength {
        want: usize,
        envs: usize,
        joints: usize,
        got: usize,
    },
    #[error("cannot start a pool of {0} threads")]
    Pool(usize),
    #[error("a task change cannot change `{0}`: it is fixed when the environments are built")]
    FixedSetting(&'static str),
    #[error("observation.height_scan = \"{0}\" puts the scan in the privileged observation: set observation.privileged = true")]
    ScanNeedsPrivileged(&'static str),
}

/// N environments of the quadruped task.
pub struct LocomotionEnv {
    cfg: EnvConfig,
    sim: Sim<TrainPack>,
    n: usize,
    nq: usize,
    nv: usize,
    nj: usize,
    nb: usize,
    /// Observation length: 12 + 3 · joints, then the history frames.
    obs_dim: usize,
    privileged_dim: usize,
    /// The robot file resolved against the model.
    robot: Robot,
    /// The model, for the feet's forward kinematics.
    model: Model,
    /// Each foot's diagonal partner (indices into the feet), for the
    /// `trot` term; empty unless the robot has four feet.
    diagonal: Vec<usize>,
    /// The two diagonal pairs (foot 0 and its partner first), worked out
    /// once from `diagonal`.
    trot_pairs: Option<[[usize; 2]; 2]>,
    /// Per policy joint: the soft limits of the joint-limit term.
    soft_lower: Vec<f64>,
    soft_upper: Vec<f64>,
    /// Policy joint p is model joint `policy_to_model[p]`.
    policy_to_model: Vec<usize>,
    /// The default pose in policy order.
    default_pose: Vec<f64>,
    /// The left–right mirror of observations and actions, if the robot has one.
    mirror: Result<crate::mirror::Mirror, crate::mirror::MirrorError>,
    /// The initial configuration of a reset (model order).
    init_q: Vec<f32>,
    max_steps: usize,
    q: Vec<f32>,
    v: Vec<f32>,
    tau: Vec<f32>,
    contacts: Vec<bool>,
    /// PD targets (model order) before and after this step's switch substep.
    targets: Vec<f32>,
    targets_after: Vec<f32>,
    switch: Vec<u32>,
    envs: Vec<EnvState>,
    obs: Vec<f32>,
    privileged: Vec<f32>,
    rewards: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    infos: Vec<EpisodeInfo>,
    resets: Vec<usize>,
    reset_q: Vec<f32>,
    reset_v: Vec<f32>,
    nonfinite_resets: usize,
    /// Fraction of the velocity command ranges in use (the curriculum's knob).
    command_scale: f64,
    /// The generated terrain (`ground.kind = "terrain"`), whose field the
    /// simulator shares.
    terrain: Option<Arc<Terrain>>,
    /// Height-scan points in the actor's and the critic's observation (0 or the scan's).
    actor_scan: usize,
    critic_scan: usize,
    /// The scan points' offsets from the base, worked out once.
    scan_offsets: Vec<[f64; 2]>,
    pool: rayon::ThreadPool,
}

/// Roll and pitch of a base rotation (row-major R), as the ZYX Euler angles.
fn roll_pitch(r: &[[f64; 3]; 3]) -> (f64, f64) {
    (r[2][1].atan2(r[2][2]), (-r[2][0]).clamp(-1.0, 1.0).asin())
}

fn rotation(q: &[f32]) -> [[f64; 3]; 3] {
    let (x, y, z, w) = (q[3] as f64, q[4] as f64, q[5] as f64, q[6] as f64);
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

impl LocomotionEnv {
    pub fn new(model: &Model, cfg: EnvConfig) -> Result<Self, EnvError> {
        let terrain = match cfg.ground.kind {
            GroundKind::Plane => None,
            GroundKind::Terrain => Some(Terrain::generate(&cfg.ground.terrain)),
        };
        Self::with_terrain(model, cfg, terrain)
    }

    /// [`LocomotionEnv::new`] on a terrain of one's own (evaluation
    /// courses), or on the plane with `None`; `ground.terrain` is not read.
    pub fn with_terrain(
        model: &Model,
        cfg: EnvConfig,
        terrain: Option<Terrain>,
    ) -> Result<Self, EnvError> {
        let terrain = terrain.map(Arc::new);
        let n = cfg.num_envs;
        let nj = model.joint_count();
        if nj > MAX_JOINTS {
            return Err(EnvError::TooManyJoints(nj));
        }
        let robot = cfg.robot.resolve(model)?;
        let policy_to_model = robot.policy_to_model.clone();
        let default_pose = robot.default_pose.clone();
        let cone = match cfg.sim.cone.as_str() {
            "pyramidal" => Cone::Pyramidal,
            "elliptic" => Cone::Elliptic,
            other => return Err(EnvError::Cone(other.to_string())),
        };
        let (actor_scan, critic_scan) = scan_lengths(&cfg)?;
        let sim_cfg = sim_config(&cfg, &robot, cone, terrain.as_deref());
        let sim = Sim::<TrainPack>::new(model, sim_cfg, n, cfg.threads)?;
        let (nq, nv, nb) = (sim.nq(), sim.nv(), sim.body_count());
        let mut init_q = vec![0.0f32; nq];
        init_q[2] = cfg.robot.init_height as f32;
        init_q[6] = 1.0;
        for (p, &m) in policy_to_model.iter().enumerate() {
            init_q[7 + m] = default_pose[p] as f32;
        }
        let nf = robot.feet.len();
        let (soft_lower, soft_upper) = soft_limits(model, &policy_to_model, &cfg);
        let diagonal = diagonal_feet(model, &robot, &init_q);
        let trot_pairs = diagonal_pairs(&diagonal);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(cfg.threads)
            .build()
            .map_err(|_| EnvError::Pool(cfg.threads))?;
        let columns = terrain.as_ref().map_or(1, |t| t.config.columns.max(1));
        let scan = if actor_scan + critic_scan > 0 {
            cfg.observation.scan.len()
        } else {
            0
        };
        let envs = (0..n)
            // Robots spread evenly over the type columns (legged_gym's).
            .map(|i| EnvState::new(&cfg, i, i * columns / n.max(1), [nj, nf, scan], &sim, model))
            .collect();
        let max_steps = (cfg.episode.length_s / cfg.sim.dt).round() as usize;
        let command_scale = if cfg.commands.curriculum {
            cfg.commands.curriculum_start
        } else {
            1.0
        };
        let obs_dim = cfg.observation.actor_len(nj);
        let privileged_dim = privileged_len(nf) + critic_scan;
        let mirror = if cfg.robot.mirror {
            crate::mirror::mirror(
                model,
                &robot.joint_names,
                &default_pose,
                cfg.observation.history_steps,
                cfg.observation.base_lin_vel,
                (actor_scan > 0).then_some(cfg.observation.scan.points),
            )
        } else {
            Err(crate::mirror::MirrorError::Off)
        };
        let mut env = Self {
            sim,
            obs_dim,
            privileged_dim,
            robot,
            model: model.clone(),
            diagonal,
            trot_pairs,
            soft_lower,
            soft_upper,
            n,
            nq,
            nv,
            nj,
            nb,
            policy_to_model,
            mirror,
            default_pose,
            init_q,
            max_steps,
            q: vec![0.0; n * nq],
            v: vec![0.0; n * nv],
            tau: vec![0.0; n * nj],
            contacts: vec![false; n * nb],
            targets: vec![0.0; n * nj],
            targets_after: vec![0.0; n * nj],
            switch: vec![0; n],
            envs,
            obs: vec![0.0; n * obs_dim],
            privileged: vec![0.0; n * privileged_dim],
            rewards: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            infos: Vec::with_capacity(n),
            resets: Vec::with_capacity(n),
            reset_q: vec![0.0; nq],
            reset_v: vec![0.0; nv],
            nonfinite_resets: 0,
            command_scale,
            terrain,
            actor_scan,
            critic_scan,
            scan_offsets: cfg.observation.scan.offsets(),
            pool,
            cfg,
        };
        if let Some(t) = &env.terrain {
            // Start levels drawn from 0 to `max_init_level` (legged_gym's).
            let t = &t.config;
            let top = t.max_init_level.min(t.levels - 1);
            for e in &mut env.envs {
                e.level = ((e.rng.unit() * (top + 1) as f64) as usize).min(top);
            }
        }
        env.reset_all();
        Ok(env)
    }

    pub fn num_envs(&self) -> usize {
        self.n
    }

    /// The generated terrain, when the ground is one.
    pub fn terrain(&self) -> Option<&Terrain> {
        self.terrain.as_deref()
    }

    /// Each environment's terrain tile: (curriculum level, type column).
    pub fn tile_of(&self, env: usize) -> (usize, usize) {
        (self.envs[env].level, self.envs[env].column)
    }

    /// Puts an environment on a tile (evaluation, teleoperation); it takes
    /// effect at its next reset.
    pub fn set_tile(&mut self, env: usize, level: usize, column: usize) {
        let e = &mut self.envs[env];
        e.level = level;
        e.column = column;
    }

    /// The curriculum's move at an environment's last reset (on terrain,
    /// with the curriculum; none before its first episode ends).
    pub fn last_level_move(&self, env: usize) -> Option<LevelMove> {
        self.envs[env].last_move
    }

    /// The mean curriculum level over the environments (on terrain).
    pub fn mean_terrain_level(&self) -> Option<f64> {
        self.terrain
            .as_ref()
            .map(|_| self.envs.iter().map(|e| e.level as f64).sum::<f64>() / self.n as f64)
    }

    /// The mean curriculum level of each terrain kind's environments (on
    /// terrain), in [`terrain::TileKind::ALL`] order, kinds without robots
    /// left out.
    pub fn mean_terrain_level_by_kind(&self) -> Vec<(terrain::TileKind, f64)> {
        let Some(t) = &self.terrain else {
            return Vec::new();
        };
        terrain::TileKind::ALL
            .into_iter()
            .filter_map(|kind| {
                let (sum, count) = self
                    .envs
                    .iter()
                    .filter(|e| t.config.kind_of_column(e.column) == kind)
                    .fold((0usize, 0usize), |(s, c), e| (s + e.level, c + 1));
                (count > 0).then(|| (kind, sum as f64 / count as f64))
            })
            .collect()
    }

    /// The ground's height under an environment's base (0 on a plane).
    pub fn ground_height(&self, env: usize) -> f64 {
        let q = &self.q[env * self.nq..(env + 1) * self.nq];
        self.terrain
            .as_deref()
            .map_or(0.0, |t| ground_under(&t.field, q))
    }
    /// Observation length: 12 + 3 · joints (SPEC's 48 for twelve), then
    /// `observation.history_steps` frames.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    /// Privileged observation length ([`privileged_layout`]).
    pub fn privileged_dim(&self) -> usize {
        self.privileged_dim
    }
    /// How many of the observation's leading numbers a privileged critic
    /// reads: all but the height scan when the privileged observation
    /// holds the scan too (`height_scan = "both"`). That copy is the ground
    /// as it is, the policy's the sensor's, noise and all; the critic reads
    /// the clean one alone (as Isaac Lab's critic group reads its own
    /// terms), which also spares it 187 inputs.
    pub fn critic_obs_dim(&self) -> usize {
        if self.actor_scan > 0 && self.critic_scan > 0 {
            self.obs_dim - self.actor_scan
        } else {
            self.obs_dim
        }
    }
    /// The robot file resolved against the model: joints, gains, feet and
    /// contact bodies.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }
    /// Each foot's diagonal partner (indices into the robot file's feet)
    /// for the `trot` term; empty unless the robot has four feet.
    pub fn diagonal_feet(&self) -> &[usize] {
        &self.diagonal
    }
    pub fn num_actions(&self) -> usize {
        self.nj
    }
    pub fn config(&self) -> &EnvConfig {
        &self.cfg
    }

    /// Replaces the task between steps (a training stage, say jumps from
    /// iteration N on): commands, rewards, jumps, episodes, randomisation
    /// and observation noise. What the environments were built with — the
    /// count, seed, threads, simulation and control — must stay as it is.
    /// Running episodes go on under the new settings; randomised physics
    /// takes effect at each environment's next reset.
    pub fn set_task(&mut self, cfg: EnvConfig) -> Result<(), EnvError> {
        if let Some(name) = self.cfg.fixed_difference(&cfg) {
            return Err(EnvError::FixedSetting(name));
        }
        self.max_steps = (cfg.episode.length_s / cfg.sim.dt).round() as usize;
        self.cfg = cfg;
        Ok(())
    }

    /// The task's left–right mirror (for a mirror loss), or why the robot
    /// has none.
    pub fn mirror(&self) -> Result<&crate::mirror::Mirror, crate::mirror::MirrorError> {
        self.mirror.as_ref().map_err(Clone::clone)
    }

    /// Adds `dv` (world frame, m/s) to the base velocity of one
    /// environment: a push.
    pub fn push(&mut self, env: usize, dv: [f64; 3]) {
        let r = rotation(&self.q[env * self.nq..]);
        // World frame into the base frame (v is base-frame): Rᵀ dv.
        let local: [f64; 3] =
            std::array::from_fn(|k| r[0][k] * dv[0] + r[1][k] * dv[1] + r[2][k] * dv[2]);
        self.sim
            .add_velocity(env, &[local[0], local[1], local[2], 0.0, 0.0, 0.0]);
    }

    /// The generalised position and velocity of one environment after the
    /// last step (gait's coordinates: base-frame velocity).
    pub fn state(&self, env: usize) -> (&[f32], &[f32]) {
        (
            &self.q[env * self.nq..(env + 1) * self.nq],
            &self.v[env * self.nv..(env + 1) * self.nv],
        )
    }

    /// The joint torques applied in the last step (model joint order).
    pub fn torques(&self, env: usize) -> &[f32] {
        &self.tau[env * self.nj..(env + 1) * self.nj]
    }

    /// Whether each foot (the robot file's order) touched the ground in the
    /// last step.
    pub fn foot_contacts(&self, env: usize) -> impl Iterator<Item = bool> + '_ {
        self.robot
            .feet
            .iter()
            .map(move |&b| self.contacts[env * self.nb + b])
    }

    /// The simulator, for forces the task does not apply itself (a viewer's
    /// mouse spring). Changes here bypass the task's bookkeeping.
    pub fn sim_mut(&mut self) -> &mut Sim<TrainPack> {
        &mut self.sim
    }

    pub fn sim(&self) -> &Sim<TrainPack> {
        &self.sim
    }
    /// Policy joint p is model joint `policy_to_model()[p]`.
    pub fn policy_to_model(&self) -> &[usize] {
        &self.policy_to_model
    }
    /// Observations, `num_envs × obs_dim`.
    pub fn observations(&self) -> &[f32] {
        &self.obs
    }
    /// Privileged observations for the critic, `num_envs × privileged_dim`
    /// (zeros unless enabled).
    pub fn privileged(&self) -> &[f32] {
        &self.privileged
    }
    pub fn rewards(&self) -> &[f32] {
        &self.rewards
    }
    /// Ended by a termination in the last step.
    pub fn terminated(&self) -> &[bool] {
        &self.terminated
    }
    /// Ended by the time limit in the last step (bootstrap these).
    pub fn truncated(&self) -> &[bool] {
        &self.truncated
    }
    /// Episodes that ended in the last step.
    pub fn episode_infos(&self) -> &[EpisodeInfo] {
        &self.infos
    }
    /// Environments reset because their state stopped being finite, in all.
    pub fn nonfinite_resets(&self) -> usize {
        self.nonfinite_resets
    }
    /// The current command of an environment: vx, vy, ωz, height.
    pub fn command(&self, env: usize) -> [f64; 4] {
        self.envs[env].command
    }
    pub fn set_command(&mut self, env: usize, command: [f64; 4]) {
        self.envs[env].command = command;
    }
    pub fn jump_state(&self, env: usize) -> JumpState {
        self.envs[env].jump
    }
    /// Starts a jump to `apex` in an environment (teleoperation's J key).
    pub fn trigger_jump(&mut self, env: usize, apex: f64) {
        self.envs[env].jump.trigger(apex);
    }

    /// Puts an environment's robot in a state (gait's coordinates) and
    /// recomputes the observations: for tests, evaluation and teleoperation.
    pub fn set_state(&mut self, env: usize, q: &[f32], v: &[f32]) {
        self.sim.set_state(env, q, v);
        self.sim
            .export_state(&mut self.q, &mut self.v, &mut self.tau);
        self.envs[env].history_fresh = true;
        self.write_observations(false);
    }

    /// Sets the policy's latest action of an environment (policy order), as
    /// if it had just been output; the observation shows it after the next
    /// [`LocomotionEnv::refresh_observations`].
    pub fn set_last_action(&mut self, env: usize, action: &[f32]) {
        self.envs[env].action.copy_from_slice(action);
    }

    /// Recomputes the observations of the present state (the history frames
    /// stay: no step has passed).
    pub fn refresh_observations(&mut self) {
        self.write_observations(false);
    }

    /// The PD targets in effect at the end of the last step (model order).
    pub fn pd_targets(&self, env: usize) -> &[f32] {
        let held = if (self.switch[env] as usize) < self.cfg.sim.substeps {
            &self.targets_after
        } else {
            &self.targets
        };
        &held[env * self.nj..(env + 1) * self.nj]
    }

    /// The fraction of the velocity command ranges in use (1: all of them).
    pub fn command_scale(&self) -> f64 {
        self.command_scale
    }
    /// The curriculum hook: sets the fraction of the velocity command ranges
    /// sampled from now on.
    pub fn set_command_scale(&mut self, scale: f64) {
        self.command_scale = scale.clamp(0.0, 1.0);
    }

    /// Resets every environment; observations are ready afterwards.
    pub fn reset_all(&mut self) {
        self.resets.clear();
        self.resets.extend(0..self.n);
        self.apply_resets();
        self.sim
            .export_state(&mut self.q, &mut self.v, &mut self.tau);
        self.write_observations(false);
    }

    /// One policy step. `actions`: `num_envs × num_actions`, policy order.
    pub fn step(&mut self, actions: &[f32]) -> Result<(), EnvError> {
        let (n, nj) = (self.n, self.nj);
        if actions.len() != n * nj {
            return Err(EnvError::ActionLength {
                want: n * nj,
                envs: n,
                joints: nj,
                got: actions.len(),
            });
        }
        // 1. Actions: clip, keep a_t; the targets of the latency.
        self.apply_actions(actions);
        // 2. Physics, with pushes.
        let dt = self.cfg.sim.dt;
        if self.cfg.randomization.pushes {
            for w in 0..n {
                let e = &mut self.envs[w];
                e.push_timer += dt;
                if e.push_timer >= self.cfg.randomization.push_interval_s {
                    e.push_timer = 0.0;
                    let pv = self.cfg.randomization.push_velocity;
                    let (dx, dy) = (e.rng.uniform([-pv, pv]), e.rng.uniform([-pv, pv]));
                    self.push(w, [dx, dy, 0.0]);
                }
            }
        }
        self.sim
            .set_all_targets_switching(&self.targets, &self.targets_after, &self.switch);
        self.sim.step();
        self.sim
            .export_state(&mut self.q, &mut self.v, &mut self.tau);
        self.sim.export_body_contacts(&mut self.contacts);
        // 3. Rewards, jumps, terminations, commands.
        self.evaluate();
        // 4. Resets.
        self.infos.clear();
        self.resets.clear();
        for w in 0..n {
            let e = &self.envs[w];
            if e.done {
                self.infos.push(EpisodeInfo {
                    env: w,
                    episode_return: e.episode_return,
                    length: e.steps,
                    terms: e.terms,
                    terminated: e.terminated,
                    nonfinite: e.nonfinite,
                });
                self.nonfinite_resets += usize::from(e.nonfinite);
                self.resets.push(w);
            }
        }
        if self.cfg.commands.curriculum && !self.infos.is_empty() {
            // Mean tracking kernel of the episodes that ended: widen the ranges when good.
            let per_step = self.cfg.rewards.lin_vel * dt;
            let mean: f64 = self
                .infos
                .iter()
                .map(|i| i.terms[0] / (per_step * i.length.max(1) as f64))
                .sum::<f64>()
                / self.infos.len() as f64;
            if mean > self.cfg.commands.curriculum_threshold {
                self.set_command_scale(self.command_scale + self.cfg.commands.curriculum_step);
            }
        }
        if !self.resets.is_empty() {
            self.apply_resets();
            self.sim
                .export_state(&mut self.q, &mut self.v, &mut self.tau);
        }
        // 5. Observations.
        self.write_observations(true);
        Ok(())
    }

    /// Clips the actions and sets this step's PD targets. With latency L
    /// substeps (S a step; SPEC's one-step delay is L = S), a_t takes effect
    /// L substeps after the observation it answers: for L ≤ S this step
    /// holds a_{t−1} and switches to a_t at substep L; for L > S it holds
    /// a_{t−2} and switches to a_{t−1} at substep L − S.
    fn apply_actions(&mut self, actions: &[f32]) {
        let nj = self.nj;
        let clip = self.cfg.control.clip_actions as f32;
        let scale = self.cfg.robot.action_scale;
        let substeps = self.cfg.sim.substeps as u32;
        let jitter = self.cfg.randomization.latency_steps.enabled;
        let (p2m, default) = (&self.policy_to_model, &self.default_pose);
        self.pool.install(|| {
            self.envs
                .par_iter_mut()
                .zip(self.targets.par_chunks_mut(nj))
                .zip(self.targets_after.par_chunks_mut(nj))
                .zip(self.switch.par_iter_mut())
                .zip(actions.par_chunks(nj))
                .with_min_len(64)
                .for_each(|((((e, before), after), switch), a)| {
                    std::mem::swap(&mut e.older_action, &mut e.previous_action);
                    std::mem::swap(&mut e.previous_action, &mut e.action);
                    for (p, &x) in a.iter().enumerate() {
                        e.action[p] = x.clamp(-clip, clip);
                    }
                    let latency = if jitter {
                        let exact = e.latency * substeps as f64;
                        ((exact + e.rng.unit()).floor() as u32).min(2 * substeps)
                    } else {
                        substeps
                    };
                    let (first, then, at) = if latency <= substeps {
                        (&e.previous_action, &e.action, latency)
                    } else {
                        (&e.older_action, &e.previous_action, latency - substeps)
                    };
                    for p in 0..nj {
                        before[p2m[p]] = (default[p] + scale * first[p] as f64) as f32;
                        after[p2m[p]] = (default[p] + scale * then[p] as f64) as f32;
                    }
                    *switch = at;
                });
        });
    }

    /// After the physics: each environment's jump machine, reward terms,
    /// termination and commands.
    fn evaluate(&mut self) {
        let cfg = &self.cfg;
        let (nq, nv, nj, nb) = (self.nq, self.nv, self.nj, self.nb);
        let (q, v, tau, contacts) = (&self.q, &self.v, &self.tau, &self.contacts);
        let robot = RobotParts {
            policy_to_model: &self.policy_to_model,
            default_pose: &self.default_pose,
            robot: &self.robot,
            model: &self.model,
            trot_pairs: self.trot_pairs,
            soft_lower: &self.soft_lower,
            soft_upper: &self.soft_upper,
        };
        let max_steps = self.max_steps;
        let command_scale = self.command_scale;
        let terrain = self.terrain.as_deref();
        let tilt = TiltLimits {
            walking: cfg.episode.max_tilt_deg.to_radians(),
            jumping: cfg.episode.jump_max_tilt_deg.to_radians(),
        };
        self.pool.install(|| {
            self.envs
                .par_iter_mut()
                .zip(self.rewards.par_iter_mut())
                .zip(
                    self.terminated
                        .par_iter_mut()
                        .zip(self.truncated.par_iter_mut()),
                )
                .enumerate()
                .with_min_len(64)
                .for_each(|(w, ((e, reward), (terminated, truncated)))| {
                    let (qw, vw) = (&q[w * nq..(w + 1) * nq], &v[w * nv..(w + 1) * nv]);
                    let touching = |b: usize| contacts[w * nb + b];
                    let ground = terrain.map_or(0.0, |t| ground_under(&t.field, qw));
                    let ws = world_state(
                        qw,
                        vw,
                        &tau[w * nj..(w + 1) * nj],
                        &robot,
                        &touching,
                        ground,
                    );
                    let field = terrain.map(|t| &t.field);
                    let feet = foot_terms(e, qw, &robot, &touching, field, cfg);
                    // The jump machine advances first: its phase decides the terms.
                    let before = e.jump;
                    e.jump = jump::step(
                        e.jump,
                        &JumpInputs {
                            vz: ws.world_v[2],
                            height: ws.height,
                            speed: ws.speed,
                            feet_on_ground: ws.feet_down,
                        },
                        &cfg.jump,
                        cfg.sim.dt,
                    );
                    let terms = reward_terms(e, &ws, &feet, cfg, &robot);
                    let total = add_rewards(e, &terms, &before, cfg);
                    let nonfinite = qw.iter().chain(vw).any(|x| !x.is_finite());
                    check_termination(e, &ws, nonfinite, cfg, tilt, &robot, &touching);
                    *terminated = e.terminated;
                    *truncated = !e.terminated && e.steps >= max_steps;
                    e.done = *terminated || *truncated;
                    *reward = if total.is_finite() { total as f32 } else { 0.0 };
                    if terrain.is_some() {
                        let cmd = [e.command[0], e.command[1]];
                        advance_commanded(&mut e.commanded_displacement, ws.yaw, cmd, cfg.sim.dt);
                    }
                    advance_commands(e, cfg, command_scale);
                });
        });
    }

    fn apply_resets(&mut self) {
        let cfg = &self.cfg;
        let nominal = self.sim.nominal_params();
        let (q0, v0) = (&mut self.reset_q, &mut self.reset_v);
        for &w in &self.resets {
            let e = &mut self.envs[w];
            q0.copy_from_slice(&self.init_q);
            for p in 0..self.nj {
                let m = self.policy_to_model[p];
                q0[7 + m] += (cfg.episode.init_joint_noise * (2.0 * e.rng.unit() - 1.0)) as f32;
            }
            for x in v0.iter_mut().take(6) {
                *x = (cfg.episode.init_velocity_noise * (2.0 * e.rng.unit() - 1.0)) as f32;
            }
            if let Some(t) = &self.terrain {
                let at = &self.q[w * self.nq..w * self.nq + 2];
                place_on_tile(e, t, &cfg.ground, [at[0] as f64, at[1] as f64], q0);
            }
            self.sim.reset(&[w], q0, v0);
            let rz = &cfg.randomization;
            let mut draw = |r: &crate::config::Randomized, nominal: f64| {
                if r.enabled {
                    e.rng.uniform(r.range)
                } else {
                    nominal
                }
            };
            let params = WorldParams {
                friction: draw(&rz.friction, nominal.friction),
                kp_scale: draw(&rz.kp_scale, 1.0),
                kd_scale: draw(&rz.kd_scale, 1.0),
                motor_strength: draw(&rz.motor_strength, 1.0),
                added_base_mass: draw(&rz.added_base_mass, 0.0),
                base_com_offset: [
                    draw(&rz.base_com_offset, 0.0),
                    draw(&rz.base_com_offset, 0.0),
                    draw(&rz.base_com_offset, 0.0),
                ],
                damping: rz.damping.enabled.then(|| draw(&rz.damping, 0.0)),
                frictionloss: rz.frictionloss.enabled.then(|| draw(&rz.frictionloss, 0.0)),
                armature: rz.armature.enabled.then(|| draw(&rz.armature, 0.0)),
            };
            e.latency = draw(&rz.latency_steps, 1.0);
            self.sim.set_world_params(w, &params);
            e.params = params;
            e.jump = JumpState::default();
            e.since_jump = f64::INFINITY;
            e.steps = 0;
            e.episode_return = 0.0;
            e.terms = [0.0; N_TERMS];
            e.action.iter_mut().for_each(|x| *x = 0.0);
            e.previous_action.iter_mut().for_each(|x| *x = 0.0);
            e.older_action.iter_mut().for_each(|x| *x = 0.0);
            e.history_fresh = true;
            e.air_time.iter_mut().for_each(|t| *t = 0.0);
            e.last_contact.iter_mut().for_each(|c| *c = false);
            // The feet's positions are not yet known: no slip in the first step.
            e.foot_pos.iter_mut().for_each(|p| *p = [f64::NAN; 3]);
            for p in 0..self.nj {
                e.last_dof_vel[p] = v0[6 + self.policy_to_model[p]] as f64;
            }
            e.push_timer = 0.0;
            e.done = false;
            if !cfg.commands.held {
                sample_command(e, cfg, self.command_scale);
            }
        }
    }

    /// The observations of the present state. `advance`: a step has passed
    /// since the last ones, so the history moves back one frame first.
    fn write_observations(&mut self, advance: bool) {
        let cfg = &self.cfg.observation;
        let (obs_dim, history) = (self.obs_dim, cfg.history_steps);
        let (nq, nv, nj, nb) = (self.nq, self.nv, self.nj, self.nb);
        let (q, v, contacts) = (&self.q, &self.v, &self.contacts);
        let (p2m, default, feet) = (&self.policy_to_model, &self.default_pose, &self.robot.feet);
        let jc = &self.cfg.jump;
        let privileged = cfg.privileged;
        let (nominal_height, sim) = (self.cfg.robot.nominal_height, &self.cfg.sim);
        let base = base_obs_len(nj);
        let terrain = self.terrain.as_deref();
        let (actor_scan, critic_scan) = (self.actor_scan, self.critic_scan);
        let lin_vel = cfg.lin_vel_len();
        let (scan_cfg, scan_offsets) = (&cfg.scan, &self.scan_offsets[..]);
        self.pool.install(|| {
            self.envs
                .par_iter_mut()
                .zip(self.obs.par_chunks_mut(obs_dim))
                .zip(self.privileged.par_chunks_mut(self.privileged_dim))
                .enumerate()
                .with_min_len(64)
                .for_each(|(w, ((e, o), pr))| {
                    let (o, rest) = o.split_at_mut(base);
                    let (past, rest) = rest.split_at_mut(rest.len() - lin_vel - actor_scan);
                    let (lin_out, actor_out) = rest.split_at_mut(lin_vel);
                    if advance && !e.history_fresh && history > 0 {
                        // The frame observed last becomes one step old.
                        let f = history_frame_len(nj);
                        past.copy_within(..(history - 1) * f, f);
                        write_history_frame(o, nj, &mut past[..f]);
                    }
                    let (qw, vw) = (&q[w * nq..(w + 1) * nq], &v[w * nv..(w + 1) * nv]);
                    let r = rotation(qw);
                    let mut noise = |level: f64| {
                        if cfg.noise {
                            level * (2.0 * e.rng.unit() - 1.0)
                        } else {
                            0.0
                        }
                    };
                    for k in 0..3 {
                        o[k] = ((vw[3 + k] as f64 + noise(cfg.noise_ang_vel)) * cfg.ang_vel_scale)
                            as f32;
                        // Gravity (0, 0, −1) in the base frame: −(third row of R).
                        o[3 + k] =
                            ((-r[2][k] + noise(cfg.noise_gravity)) * cfg.gravity_scale) as f32;
                    }
                    let (active, phase) = (
                        f64::from(u8::from(e.jump.active())),
                        e.jump.phase_fraction(jc),
                    );
                    let h = if e.jump.active() {
                        e.jump.apex
                    } else {
                        e.command[3]
                    };
                    let commands = [e.command[0], e.command[1], e.command[2], h, active, phase];
                    for k in 0..6 {
                        o[6 + k] = (commands[k] * cfg.command_scales[k]) as f32;
                    }
                    for p in 0..nj {
                        let m = p2m[p];
                        o[12 + p] = ((qw[7 + m] as f64 - default[p] + noise(cfg.noise_dof_pos))
                            * cfg.dof_pos_scale) as f32;
                        o[12 + nj + p] = ((vw[6 + m] as f64 + noise(cfg.noise_dof_vel))
                            * cfg.dof_vel_scale) as f32;
                        o[12 + 2 * nj + p] = (e.action[p] as f64 * cfg.action_scale) as f32;
                    }
                    for (k, out) in lin_out.iter_mut().enumerate() {
                        // The free joint's linear velocity is in the base frame.
                        *out =
                            ((vw[k] as f64 + noise(cfg.noise_lin_vel)) * cfg.lin_vel_scale) as f32;
                    }
                    if e.history_fresh {
                        // No past yet: every history frame is the present one.
                        for frame in past.chunks_exact_mut(history_frame_len(nj)) {
                            write_history_frame(o, nj, frame);
                        }
                        e.history_fresh = false;
                    }
                    let ground = terrain.map_or(0.0, |t| ground_under(&t.field, qw));
                    if actor_scan + critic_scan > 0 {
                        let yaw = r[1][0].atan2(r[0][0]);
                        let base_at = [qw[0] as f64, qw[1] as f64, qw[2] as f64];
                        let field = terrain.map(|t| &t.field);
                        scan_cfg.scan_from(scan_offsets, field, base_at, yaw, &mut e.scan);
                        // The policy reads the scan as a sensor gives it,
                        // with noise per point; the privileged critic reads
                        // the ground as it is (below), as it reads the rest
                        // of the state. A draw per point either way, so the
                        // noise stream does not depend on who reads the scan.
                        for (k, v) in e.scan.iter().enumerate() {
                            let sensed = (v + noise(cfg.noise_height_scan)) * cfg.height_scan_scale;
                            if let Some(out) = actor_out.get_mut(k) {
                                *out = sensed as f32;
                            }
                        }
                    }
                    if privileged {
                        let (pr, critic_out) = pr.split_at_mut(pr.len() - critic_scan);
                        let contact = feet.iter().map(|&b| contacts[w * nb + b]);
                        let height = qw[2] as f64 - ground;
                        write_privileged(pr, e, vw, height - nominal_height, sim, contact);
                        for (out, v) in critic_out.iter_mut().zip(&e.scan) {
                            *out = (v * cfg.height_scan_scale) as f32;
                        }
                    }
                });
        });
    }
}

/// Moves a commanded displacement on by `dt` of the base-frame velocity
/// command `cmd` at heading `yaw`.
fn advance_commanded(displacement: &mut [f64; 2], yaw: f64, cmd: [f64; 2], dt: f64) {
    let (s, c) = yaw.sin_cos();
    displacement[0] += (c * cmd[0] - s * cmd[1]) * dt;
    displacement[1] += (s * cmd[0] + c * cmd[1]) * dt;
}

/// A reset on terrain: the curriculum's next level for the episode that
/// ended at `end` (none before the first), then a spawn point on the tile
/// of that level in the robot's column, the robot's start pose `q0` moved
/// there and lifted by the highest ground near it.
fn place_on_tile(
    e: &mut EnvState,
    t: &Terrain,
    g: &crate::config::GroundConfig,
    end: [f64; 2],
    q0: &mut [f32],
) {
    if g.curriculum && e.steps > 0 {
        let walked = (end[0] - e.origin[0]).hypot(end[1] - e.origin[1]);
        let commanded = e.commanded_displacement[0].hypot(e.commanded_displacement[1]);
        e.last_move = Some(terrain::level_move(&t.config, walked, commanded));
        e.level = terrain::next_level(&t.config, e.level, walked, commanded, e.rng.unit());
    }
    let tile = t.tile(e.level, e.column);
    let j = g.spawn_jitter;
    let x = tile.origin[0] + j * (2.0 * e.rng.unit() - 1.0);
    let y = tile.origin[1] + j * (2.0 * e.rng.unit() - 1.0);
    let z = t.field.max_near(x, y, 0.3);
    e.origin = [x, y, z];
    e.commanded_displacement = [0.0; 2];
    q0[0] = x as f32;
    q0[1] = y as f32;
    q0[2] += z as f32;
}

/// Height-scan points in the actor's and the critic's observation; a scan
/// for the critic needs the privileged observation.
fn scan_lengths(cfg: &EnvConfig) -> Result<(usize, usize), EnvError> {
    let scan_use = cfg.observation.height_scan;
    if scan_use.critic() && !cfg.observation.privileged {
        return Err(EnvError::ScanNeedsPrivileged(if scan_use.actor() {
            "both"
        } else {
            "critic"
        }));
    }
    let scan_len = cfg.observation.scan.len();
    Ok((
        if scan_use.actor() { scan_len } else { 0 },
        if scan_use.critic() { scan_len } else { 0 },
    ))
}

/// The simulator's settings for the task: the robot file's gains and
/// efforts, the task's physics, and the ground.
fn sim_config(cfg: &EnvConfig, robot: &Robot, cone: Cone, terrain: Option<&Terrain>) -> SimConfig {
    SimConfig {
        terrain: match terrain {
            None => SimTerrain::Plane { height: 0.0 },
            Some(t) => SimTerrain::HeightField(Arc::new(t.field.clone())),
        },
        dt: cfg.sim.dt,
        substeps: cfg.sim.substeps,
        gains: Some(robot.gains.clone()),
        effort: Some(robot.effort.clone()),
        friction: cfg.sim.friction,
        cone,
        armature: Some(cfg.sim.armature),
        damping: Some(cfg.sim.damping),
        frictionloss: Some(cfg.sim.frictionloss),
        passive_shares: Some(robot.passive_shares.clone()),
        solver_sweeps: cfg.sim.solver_sweeps,
        ..SimConfig::default()
    }
}

impl EnvState {
    /// Environment `i` before its first reset, in terrain column `column`;
    /// `[joints, feet, scan points]` size its buffers.
    fn new(
        cfg: &EnvConfig,
        i: usize,
        column: usize,
        [nj, nf, scan]: [usize; 3],
        sim: &Sim<TrainPack>,
        model: &Model,
    ) -> Self {
        EnvState {
            column,
            level: 0,
            origin: [0.0; 3],
            commanded_displacement: [0.0; 2],
            last_move: None,
            scan: vec![0.0; scan],
            rng: Rng::new(cfg.seed, i as u64),
            command: [0.0, 0.0, 0.0, cfg.robot.nominal_height],
            jump: JumpState::default(),
            since_jump: f64::INFINITY,
            command_timer: 0.0,
            push_timer: 0.0,
            steps: 0,
            episode_return: 0.0,
            terms: [0.0; N_TERMS],
            action: vec![0.0; nj],
            previous_action: vec![0.0; nj],
            older_action: vec![0.0; nj],
            latency: 1.0,
            params: sim.nominal_params(),
            air_time: vec![0.0; nf],
            last_contact: vec![false; nf],
            foot_pos: vec![[0.0; 3]; nf],
            last_dof_vel: vec![0.0; nj],
            poses: vec![Pose::IDENTITY; model.bodies.len()],
            history_fresh: true,
            done: false,
            terminated: false,
            nonfinite: false,
        }
    }
}

/// The robot's named parts, in policy order where it has one.
struct RobotParts<'a> {
    policy_to_model: &'a [usize],
    default_pose: &'a [f64],
    robot: &'a Robot,
    model: &'a Model,
    trot_pairs: Option<[[usize; 2]; 2]>,
    soft_lower: &'a [f64],
    soft_upper: &'a [f64],
}

/// Each foot's diagonal partner for a four-footed robot: the foot nearest
/// its point reflected through the base's origin in the default pose
/// (front left ↔ rear right), if that pairing is mutual; otherwise none,
/// and the `trot` term is 0.
fn diagonal_feet(model: &Model, robot: &Robot, init_q: &[f32]) -> Vec<usize> {
    if robot.foot_frames.len() != 4 {
        return Vec::new();
    }
    let q: Vec<f64> = init_q[7..].iter().map(|&x| x as f64).collect();
    let poses = model.body_poses(&Pose::IDENTITY, &q);
    let at: Vec<[f64; 2]> = robot
        .foot_frames
        .iter()
        .map(|&f| {
            let t = model.frame_pose(&poses, f).translation;
            [t.x, t.y]
        })
        .collect();
    let partner = |i: usize| {
        (0..4)
            .filter(|&j| j != i)
            .min_by(|&a, &b| {
                let d = |j: usize| (at[j][0] + at[i][0]).hypot(at[j][1] + at[i][1]);
                d(a).total_cmp(&d(b))
            })
            .unwrap_or(i)
    };
    let pairs: Vec<usize> = (0..4).map(partner).collect();
    if (0..4).all(|i| pairs[pairs[i]] == i) {
        pairs
    } else {
        Vec::new()
    }
}

/// The two diagonal pairs of feet from each foot's partner: foot 0 with
/// its own, and the other two (none without partners).
fn diagonal_pairs(diagonal: &[usize]) -> Option<[[usize; 2]; 2]> {
    let first = *diagonal.first()?;
    let other = (1..diagonal.len()).find(|&k| k != first)?;
    Some([[0, first], [other, diagonal[other]]])
}

/// The soft joint limits of the joint-limit term (policy order): the
/// middle `rewards.soft_limit_fraction` of each joint's range, as
/// legged_gym's `soft_dof_pos_limit`; ±∞ for a joint without limits.
fn soft_limits(model: &Model, policy_to_model: &[usize], cfg: &EnvConfig) -> (Vec<f64>, Vec<f64>) {
    let joints: Vec<_> = model.joints().collect();
    let k = cfg.rewards.soft_limit_fraction;
    policy_to_model
        .iter()
        .map(|&m| {
            let l = &joints[m].limits;
            if l.lower.is_finite() && l.upper.is_finite() && l.upper > l.lower {
                let (mid, half) = ((l.lower + l.upper) / 2.0, (l.upper - l.lower) / 2.0);
                (mid - k * half, mid + k * half)
            } else {
                (f64::NEG_INFINITY, f64::INFINITY)
            }
        })
        .unzip()
}

/// What the feet did in one step, for the feet's terms (each 0 while its
/// weight is 0, so the Go2's presets compute nothing extra).
#[derive(Clone, Copy, Default)]
struct FootTerms {
    /// Σ over feet landing this step of (air time − target) (legged_gym's
    /// `feet_air_time`), while a velocity is commanded.
    air_time: f64,
    /// Σ over feet on the ground of their horizontal speed squared.
    slip: f64,
    /// Penalised bodies on the ground.
    penalised: f64,
    /// Σ over feet of the clearance deficit² × horizontal speed.
    clearance: f64,
    /// 1 when one diagonal pair of feet is on the ground and the other in
    /// the air, while a velocity is commanded.
    trot: f64,
}

/// Advances each foot's air time and position and returns this step's
/// foot terms.
fn foot_terms(
    e: &mut EnvState,
    qw: &[f32],
    robot: &RobotParts<'_>,
    touching: &impl Fn(usize) -> bool,
    field: Option<&HeightField>,
    cfg: &EnvConfig,
) -> FootTerms {
    let rc = &cfg.rewards;
    let dt = cfg.sim.dt;
    let mut out = FootTerms {
        penalised: robot
            .robot
            .penalise
            .iter()
            .filter(|&&b| touching(b))
            .count() as f64,
        ..FootTerms::default()
    };
    let moving = (e.command[0].powi(2) + e.command[1].powi(2)).sqrt() > 0.1;
    match robot.trot_pairs {
        Some([a, b]) if rc.trot != 0.0 && moving => {
            let down = |k: usize| touching(robot.robot.feet[k]);
            out.trot = rewards::trot([down(a[0]), down(a[1])], [down(b[0]), down(b[1])]);
        }
        _ => {}
    }
    if rc.feet_air_time != 0.0 {
        for (k, &b) in robot.robot.feet.iter().enumerate() {
            let contact = touching(b);
            // A contact in this step or the last (contacts flicker on landing).
            let down = contact || e.last_contact[k];
            e.last_contact[k] = contact;
            let first = e.air_time[k] > 0.0 && down;
            e.air_time[k] += dt;
            if first && moving {
                out.air_time += e.air_time[k] - rc.air_time_target;
            }
            if down {
                e.air_time[k] = 0.0;
            }
        }
    }
    if rc.foot_slip != 0.0 || rc.foot_clearance != 0.0 {
        let m = robot.model;
        let mut q = [0.0f64; MAX_JOINTS];
        for (j, x) in q.iter_mut().take(m.joint_count()).enumerate() {
            *x = qw[7 + j] as f64;
        }
        let root = Pose::from_translation_quat(
            glam::DVec3::new(qw[0] as f64, qw[1] as f64, qw[2] as f64),
            glam::DQuat::from_xyzw(qw[3] as f64, qw[4] as f64, qw[5] as f64, qw[6] as f64),
        );
        m.body_poses_into(&root, &q[..m.joint_count()], &mut e.poses);
        for (k, (&f, &b)) in robot
            .robot
            .foot_frames
            .iter()
            .zip(&robot.robot.feet)
            .enumerate()
        {
            let p = m.frame_pose(&e.poses, f).translation.to_array();
            let last = e.foot_pos[k];
            if last[0].is_finite() {
                let (dx, dy) = ((p[0] - last[0]) / dt, (p[1] - last[1]) / dt);
                if touching(b) {
                    out.slip += dx * dx + dy * dy;
                }
                let ground = |x: f64, y: f64| field.map_or(0.0, |f| f.height(x, y));
                out.clearance += rewards::foot_clearance(p, [dx, dy], rc.clearance_height, ground);
            }
            e.foot_pos[k] = p;
        }
    }
    out
}

/// The heading of a base in a free-joint state `q` (position, then the
/// quaternion x, y, z, w): its x axis's angle in the ground plane (rad).
pub fn base_yaw(q: &[f32]) -> f64 {
    let [x, y, z, w] = [3, 4, 5, 6].map(|i| q[i] as f64);
    (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
}

/// What the rewards and terminations read of one world after a step.
struct WorldState {
    roll: f64,
    pitch: f64,
    /// The base's heading: its x axis's angle in the ground plane.
    yaw: f64,
    /// Base velocity in the base frame, and in the world frame.
    vb: [f64; 3],
    world_v: [f64; 3],
    speed: f64,
    wz: f64,
    height: f64,
    /// Joint angles and torques in policy order (the first `nj`).
    joint_q: [f64; MAX_JOINTS],
    joint_tau: [f64; MAX_JOINTS],
    joint_v: [f64; MAX_JOINTS],
    nj: usize,
    feet_down: usize,
}

/// The ground's height under a base at q (on terrain): the mean of the
/// field at the base and 0.15 m ahead, behind and to each side, so that a
/// stair edge passing under the base moves it by a fifth of a step at a time.
fn ground_under(field: &HeightField, q: &[f32]) -> f64 {
    let (x, y) = (q[0] as f64, q[1] as f64);
    let d = 0.15;
    [(0.0, 0.0), (d, 0.0), (-d, 0.0), (0.0, d), (0.0, -d)]
        .iter()
        .map(|(dx, dy)| field.height(x + dx, y + dy))
        .sum::<f64>()
        / 5.0
}

/// `ground`: the height of the ground under the base (0 on a plane).
fn world_state(
    qw: &[f32],
    vw: &[f32],
    tau: &[f32],
    robot: &RobotParts<'_>,
    touching: &impl Fn(usize) -> bool,
    ground: f64,
) -> WorldState {
    let r = rotation(qw);
    let (roll, pitch) = roll_pitch(&r);
    let vb = [vw[0] as f64, vw[1] as f64, vw[2] as f64];
    let world_v = [0, 1, 2].map(|i| r[i][0] * vb[0] + r[i][1] * vb[1] + r[i][2] * vb[2]);
    let nj = robot.policy_to_model.len();
    let mut joint_q = [0.0f64; MAX_JOINTS];
    let mut joint_tau = [0.0f64; MAX_JOINTS];
    let mut joint_v = [0.0f64; MAX_JOINTS];
    for p in 0..nj {
        joint_q[p] = qw[7 + robot.policy_to_model[p]] as f64;
        joint_tau[p] = tau[robot.policy_to_model[p]] as f64;
        joint_v[p] = vw[6 + robot.policy_to_model[p]] as f64;
    }
    WorldState {
        roll,
        pitch,
        yaw: r[1][0].atan2(r[0][0]),
        vb,
        world_v,
        speed: (world_v[0].powi(2) + world_v[1].powi(2) + world_v[2].powi(2)).sqrt(),
        wz: vw[5] as f64,
        height: qw[2] as f64 - ground,
        joint_q,
        joint_tau,
        joint_v,
        nj,
        feet_down: robot.robot.feet.iter().filter(|&&b| touching(b)).count(),
    }
}

/// Every reward term of this step (per second, weighted), in `TERMS` order.
fn reward_terms(
    e: &mut EnvState,
    ws: &WorldState,
    feet: &FootTerms,
    cfg: &EnvConfig,
    robot: &RobotParts<'_>,
) -> [f64; N_TERMS] {
    let nj = ws.nj;
    let default = robot.default_pose;
    let phase = e.jump.phase;
    let jumping = e.jump.active();
    let h_cmd = if jumping { e.jump.apex } else { e.command[3] };
    let rc = &cfg.rewards;
    let jc = &cfg.jump;
    let form = rc.kernel;
    let mut a_now = [0.0f64; MAX_JOINTS];
    let mut a_prev = [0.0f64; MAX_JOINTS];
    for p in 0..nj {
        a_now[p] = e.action[p] as f64;
        a_prev[p] = e.previous_action[p] as f64;
    }
    let (pose_scale, orient_scale) = match phase {
        JumpPhase::Prepare => (jc.prepare_penalty_scale, jc.prepare_penalty_scale),
        JumpPhase::Landing => (1.0, jc.landing_orientation_scale),
        _ => (1.0, 1.0),
    };
    let tracking_scale = if jumping { jc.tracking_scale } else { 1.0 };
    let (vb, world_v, height) = (ws.vb, ws.world_v, ws.height);
    let joint_acceleration = if rc.joint_acceleration != 0.0 {
        rewards::joint_acceleration(&ws.joint_v[..nj], &e.last_dof_vel, cfg.sim.dt)
    } else {
        0.0
    };
    e.last_dof_vel.copy_from_slice(&ws.joint_v[..nj]);
    let joint_limit = if rc.joint_limit != 0.0 {
        rewards::joint_limit(&ws.joint_q[..nj], robot.soft_lower, robot.soft_upper)
    } else {
        0.0
    };
    let lin_vel_kernel = rewards::lin_vel_tracking(
        [e.command[0], e.command[1]],
        [vb[0], vb[1]],
        rc.lin_vel_sigma,
        form,
    );
    let trot_pay = match rc.trot_gate {
        TrotGate::Command => 1.0,
        TrotGate::Tracking => lin_vel_kernel,
    };
    [
        tracking_scale * rc.lin_vel * lin_vel_kernel,
        tracking_scale
            * rc.yaw_rate
            * rewards::yaw_rate_tracking(e.command[2], ws.wz, rc.yaw_rate_sigma, form),
        rc.height * rewards::height_tracking(h_cmd, height, rc.height_sigma, form),
        rc.action_rate * rewards::action_rate(&a_now[..nj], &a_prev[..nj]),
        pose_scale * rc.pose * rewards::pose_deviation(&ws.joint_q[..nj], default),
        if jumping {
            0.0
        } else {
            rc.vertical_velocity * rewards::vertical_velocity(world_v[2])
        },
        rc.torque * rewards::torque(&ws.joint_tau[..nj]),
        orient_scale * rc.orientation * rewards::orientation(ws.roll, ws.pitch),
        if phase == JumpPhase::TakeOff {
            rewards::takeoff(
                e.jump.apex,
                height,
                world_v[2],
                jc.height_sigma,
                jc.height_weight,
                jc.velocity_weight,
                jc.velocity_to_apex,
            )
        } else {
            0.0
        },
        if phase == JumpPhase::Landing {
            rewards::landing(ws.speed * ws.speed, jc.landing_sigma, jc.landing_weight)
        } else {
            0.0
        },
        rc.feet_air_time * feet.air_time,
        rc.foot_slip * feet.slip,
        rc.penalised_contact * feet.penalised,
        rc.joint_limit * joint_limit,
        rc.joint_acceleration * joint_acceleration,
        rc.foot_clearance * feet.clearance,
        rc.trot * trot_pay * feet.trot,
    ]
}

/// Adds this step's rewards (× dt) to the episode's sums, and the apex
/// bonus when a take-off just ended (`before` is the jump machine before
/// this step). Returns the step's reward.
fn add_rewards(
    e: &mut EnvState,
    terms: &[f64; N_TERMS],
    before: &JumpState,
    cfg: &EnvConfig,
) -> f64 {
    let (dt, jc) = (cfg.sim.dt, &cfg.jump);
    let mut total = 0.0;
    for (k, t) in terms.iter().enumerate() {
        let step_value = t * dt;
        e.terms[k] += step_value;
        total += step_value;
    }
    // The apex bonus is paid once, not per second; it counts as take-off reward.
    if (jc.apex_weight != 0.0 || jc.takeoff_speed_weight != 0.0) && jump::took_off(before, &e.jump)
    {
        let bonus = jump::apex_bonus(&e.jump, jc);
        e.terms[TAKEOFF_TERM] += bonus;
        total += bonus;
    }
    e.episode_return += total;
    e.steps += 1;
    total
}

/// Roll and pitch beyond which an episode ends (rad): walking, and while
/// jumping and recovering.
#[derive(Clone, Copy)]
struct TiltLimits {
    walking: f64,
    jumping: f64,
}

/// Ends the episode on a non-finite state, a tilt past the limit (wider
/// while jumping and recovering) or one of the robot file's
/// `terminate_contacts` bodies on the ground.
fn check_termination(
    e: &mut EnvState,
    ws: &WorldState,
    nonfinite: bool,
    cfg: &EnvConfig,
    tilt: TiltLimits,
    robot: &RobotParts<'_>,
    touching: &impl Fn(usize) -> bool,
) {
    let jumping = e.jump.active();
    e.since_jump = if jumping {
        0.0
    } else {
        e.since_jump + cfg.sim.dt
    };
    let recovering = e.since_jump <= cfg.episode.jump_recovery_s;
    let limit = if jumping || recovering {
        tilt.jumping
    } else {
        tilt.walking
    };
    let tilted = ws.roll.abs() > limit || ws.pitch.abs() > limit;
    let fallen = robot.robot.terminate.iter().any(|&b| touching(b));
    e.nonfinite = nonfinite;
    e.terminated = nonfinite || tilted || fallen;
}

/// Commands: resampled every `resample_s`; jumps triggered at random.
fn advance_commands(e: &mut EnvState, cfg: &EnvConfig, command_scale: f64) {
    let dt = cfg.sim.dt;
    e.command_timer += dt;
    if !cfg.commands.held && e.command_timer >= cfg.commands.resample_s {
        sample_command(e, cfg, command_scale);
    }
    if !e.jump.active() && e.rng.unit() < cfg.commands.jump_rate * dt {
        let apex = e.rng.uniform(cfg.commands.jump_apex);
        e.jump.trigger(apex);
    }
}

/// The history frame of an observation `o` (SPEC's layout): angular
/// velocity, gravity, joint angles, joint velocities, last action.
fn write_history_frame(o: &[f32], nj: usize, frame: &mut [f32]) {
    frame[..6].copy_from_slice(&o[..6]);
    frame[6..].copy_from_slice(&o[12..12 + 3 * nj]);
}

/// One environment's privileged observation ([`privileged_layout`]).
fn write_privileged(
    pr: &mut [f32],
    e: &EnvState,
    v: &[f32],
    height: f64,
    sim: &crate::config::SimSettings,
    contact: impl Iterator<Item = bool>,
) {
    let p = &e.params;
    let base = [
        2.0 * v[0] as f64,
        2.0 * v[1] as f64,
        2.0 * v[2] as f64,
        4.0 * height,
    ];
    let nf = pr.len() - base.len() - PRIVILEGED_PHYSICS.len();
    let (pr_base, rest) = pr.split_at_mut(base.len());
    let (pr_feet, pr_physics) = rest.split_at_mut(nf);
    for (out, x) in pr_base.iter_mut().zip(base) {
        *out = x as f32;
    }
    for (out, c) in pr_feet.iter_mut().zip(contact) {
        *out = f32::from(u8::from(c));
    }
    let values = [
        (p.friction - 0.8) / 0.4,
        (p.kp_scale - 1.0) / 0.2,
        (p.kd_scale - 1.0) / 0.2,
        (p.motor_strength - 1.0) / 0.2,
        p.added_base_mass / 2.0,
        p.base_com_offset[0] / 0.05,
        p.base_com_offset[1] / 0.05,
        p.base_com_offset[2] / 0.05,
        p.damping.unwrap_or(sim.damping) / 1.5,
        p.frictionloss.unwrap_or(sim.frictionloss) / 0.3,
        (p.armature.unwrap_or(sim.armature) - 0.01) / 0.01,
        e.latency - 1.0,
    ];
    for (out, x) in pr_physics.iter_mut().zip(values) {
        *out = x as f32;
    }
}

/// New commands for an environment; the velocity ranges shrunk by `scale` (the curriculum).
fn sample_command(e: &mut EnvState, cfg: &EnvConfig, scale: f64) {
    let c = &cfg.commands;
    let shrink = |r: [f64; 2]| [r[0] * scale, r[1] * scale];
    e.command_timer = 0.0;
    e.command = if e.rng.unit() < c.standing_share {
        [0.0, 0.0, 0.0, cfg.robot.nominal_height]
    } else {
        [
            e.rng.uniform(shrink(c.vx)),
            e.rng.uniform(shrink(c.vy)),
            e.rng.uniform(shrink(c.wz)),
            e.rng.uniform(cfg.robot.height_range),
        ]
    };
}

#[cfg(test)]
mod tests {
    use super::diagonal_pairs;

    #[test]
    fn diagonal_pairs_take_foot_zero_and_its_partner_first() {
        // The Go2's feet FL, FR, RL, RR: FL ↔ RR, FR ↔ RL.
        assert_eq!(diagonal_pairs(&[3, 2, 1, 0]), Some([[0, 3], [1, 2]]));
        // FL, RR, FR, RL: foot 0's partner is foot 1.
        assert_eq!(diagonal_pairs(&[1, 0, 3, 2]), Some([[0, 1], [2, 3]]));
        assert_eq!(diagonal_pairs(&[2, 3, 0, 1]), Some([[0, 2], [1, 3]]));
        // No partners (not four feet, or not mutual).
        assert_eq!(diagonal_pairs(&[]), None);
    }
}
