//! Every number of the task, as TOML with built-in presets. `seed` is SPEC
//! §3–7 exactly; any field can be overridden from a file or `key=value`.

use serde::{Deserialize, Serialize};

use crate::jump::JumpConfig;
use crate::rewards::KernelForm;
use crate::robot::RobotConfig;
use crate::terrain::{ScanConfig, TerrainConfig};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvConfig {
    /// Parallel environments.
    pub num_envs: usize,
    /// Seed of every random stream (commands, resets, randomisation, noise).
    pub seed: u64,
    /// Worker threads (0: every core).
    pub threads: usize,
    /// The robot: its URDF, joints, gains, feet and contact bodies (a robot
    /// file, `--robot FILE|NAME`; the Go2 by default).
    pub robot: RobotConfig,
    pub sim: SimSettings,
    pub control: ControlConfig,
    pub observation: ObservationConfig,
    pub commands: CommandConfig,
    pub rewards: RewardConfig,
    pub jump: JumpConfig,
    pub episode: EpisodeConfig,
    pub randomization: RandomizationConfig,
    pub ground: GroundConfig,
}

/// The ground the robots walk on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GroundConfig {
    /// `plane` (flat, z = 0) or `terrain` (legged_gym's grid of tiles:
    /// `terrain`'s levels of difficulty by types of ground).
    pub kind: GroundKind,
    pub terrain: TerrainConfig,
    /// At each reset a robot moves a level up after walking past half a
    /// tile, and down after covering less than half its commanded
    /// distance (legged_gym's and Isaac Lab's rule).
    pub curriculum: bool,
    /// A reset places the robot up to this far (m, in x and in y) from
    /// its tile's centre.
    pub spawn_jitter: f64,
}

impl Default for GroundConfig {
    fn default() -> Self {
        Self {
            kind: GroundKind::Plane,
            terrain: TerrainConfig::default(),
            curriculum: true,
            spawn_jitter: 1.0,
        }
    }
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GroundKind {
    #[default]
    Plane,
    Terrain,
}

/// Who sees the height scan.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ScanUse {
    #[default]
    Off,
    /// After the policy's observation (and its history).
    Actor,
    /// After the privileged observation (needs `observation.privileged`).
    Critic,
    Both,
}

impl ScanUse {
    pub fn actor(self) -> bool {
        matches!(self, ScanUse::Actor | ScanUse::Both)
    }
    pub fn critic(self) -> bool {
        matches!(self, ScanUse::Critic | ScanUse::Both)
    }
}

impl Default for EnvConfig {
    fn default() -> Self {
        Self {
            num_envs: 4096,
            seed: 1,
            threads: 0,
            robot: spec_go2(),
            sim: SimSettings::default(),
            control: ControlConfig::default(),
            observation: ObservationConfig::default(),
            commands: CommandConfig::default(),
            rewards: RewardConfig::default(),
            jump: JumpConfig::default(),
            episode: EpisodeConfig::default(),
            randomization: RandomizationConfig::default(),
            ground: GroundConfig::default(),
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimSettings {
    /// Policy step (s) and physics substeps in it.
    pub dt: f64,
    pub substeps: usize,
    pub friction: f64,
    /// Joint armature (Genesis adds 0.1), damping and friction loss: of
    /// every joint, or where the robot file gives the joints' own damping
    /// and friction loss, of its most damped ones, each joint taking its
    /// share (`robot::Actuator::damping`).
    pub armature: f64,
    pub damping: f64,
    pub frictionloss: f64,
    /// `pyramidal` or `elliptic`.
    pub cone: String,
    pub solver_sweeps: usize,
}

impl Default for SimSettings {
    fn default() -> Self {
        Self {
            dt: 0.02,
            substeps: 4,
            friction: 1.0,
            armature: 0.1,
            damping: 0.0,
            frictionloss: 0.0,
            cone: "pyramidal".into(),
            solver_sweeps: 10,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControlConfig {
    /// Actions are clipped to ±clip_actions (the PD target is
    /// `q_default + robot.action_scale · a`).
    pub clip_actions: f64,
}

impl Default for ControlConfig {
    fn default() -> Self {
        Self {
            clip_actions: 100.0,
        }
    }
}

/// The Go2 as SPEC §3 drives it: Kp 20, Kd 0.5, action scale 0.25 (the
/// robot file's own are gait's default Kp 35 and scale 0.5).
pub fn spec_go2() -> RobotConfig {
    let mut robot = RobotConfig::go2();
    spec_actuation(&mut robot);
    robot
}

/// SPEC §3's PD gains and action scale on any robot.
pub fn spec_actuation(robot: &mut RobotConfig) {
    robot.set_uniform_gains(20.0, 0.5);
    robot.action_scale = 0.25;
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObservationConfig {
    pub ang_vel_scale: f64,
    pub gravity_scale: f64,
    /// vx, vy, ωz, height, jump active, jump phase.
    pub command_scales: [f64; 6],
    pub dof_pos_scale: f64,
    pub dof_vel_scale: f64,
    pub action_scale: f64,
    /// Uniform noise added to the observation (before scaling), when enabled.
    pub noise: bool,
    pub noise_ang_vel: f64,
    pub noise_gravity: f64,
    pub noise_dof_pos: f64,
    pub noise_dof_vel: f64,
    /// Privileged observations for an asymmetric critic
    /// (`gait_env::PRIVILEGED_LAYOUT`): the true base velocity and height,
    /// foot contacts, and the episode's randomised physics.
    pub privileged: bool,
    /// Past frames the policy sees after SPEC's 48 numbers: for each of the
    /// last `history_steps` steps, newest first, the angular velocity,
    /// gravity, joint angles, joint velocities and last action as they were
    /// observed then (6 + 3 · joints numbers each). With one, the policy
    /// sees how its joints answered the target it last applied, which is
    /// how it can tell a damped actuator from a free one. 0: SPEC.
    pub history_steps: usize,
    /// The base's linear velocity in the base frame (m/s, × `lin_vel_scale`)
    /// after the history frames, as legged_gym's and Isaac Lab's rough-terrain
    /// policies read it. Off in SPEC: the robot has no sensor for it, so a
    /// policy that reads it needs the robot's state estimator (the deploy
    /// contract's `base_lin_vel` block says so).
    pub base_lin_vel: bool,
    pub lin_vel_scale: f64,
    /// Uniform noise on each velocity component (m/s), when `noise` is on.
    pub noise_lin_vel: f64,
    /// The height scan (`scan`'s grid of base height − ground height −
    /// offset, clipped): to the actor, the critic, both, or off.
    pub height_scan: ScanUse,
    pub scan: ScanConfig,
    /// Scales the scan's metres (legged_gym's 5).
    pub height_scan_scale: f64,
    /// Uniform noise on each scan point (m), when `noise` is on.
    pub noise_height_scan: f64,
}

impl ObservationConfig {
    /// Numbers of the actor's base-velocity block (0 or 3).
    pub fn lin_vel_len(&self) -> usize {
        if self.base_lin_vel {
            3
        } else {
            0
        }
    }

    /// Height-scan points in the actor's observation.
    pub fn actor_scan_len(&self) -> usize {
        if self.height_scan.actor() {
            self.scan.len()
        } else {
            0
        }
    }

    /// Where the actor's blocks after SPEC's layout begin, for a robot of
    /// `joints` joints: the history frames, then the base velocity, then the scan.
    pub fn lin_vel_start(&self, joints: usize) -> usize {
        crate::env::base_obs_len(joints)
            + self.history_steps * crate::env::history_frame_len(joints)
    }

    pub fn scan_start(&self, joints: usize) -> usize {
        self.lin_vel_start(joints) + self.lin_vel_len()
    }

    /// The actor's observation length.
    pub fn actor_len(&self, joints: usize) -> usize {
        self.scan_start(joints) + self.actor_scan_len()
    }
}

impl Default for ObservationConfig {
    fn default() -> Self {
        Self {
            ang_vel_scale: 0.25,
            gravity_scale: 1.0,
            command_scales: [2.0, 2.0, 0.25, 1.0, 1.0, 1.0],
            dof_pos_scale: 1.0,
            dof_vel_scale: 0.05,
            action_scale: 1.0,
            noise: false,
            noise_ang_vel: 0.2,
            noise_gravity: 0.05,
            noise_dof_pos: 0.01,
            noise_dof_vel: 1.5,
            privileged: false,
            history_steps: 0,
            base_lin_vel: false,
            lin_vel_scale: 2.0,
            noise_lin_vel: 0.1,
            height_scan: ScanUse::Off,
            scan: ScanConfig::default(),
            height_scan_scale: 5.0,
            noise_height_scan: 0.1,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CommandConfig {
    /// Commands are resampled every this many seconds and at reset.
    pub resample_s: f64,
    /// Commands are set from outside (`LocomotionEnv::set_command`) and kept
    /// over resets: never resampled.
    pub held: bool,
    /// Ranges (min, max) in use: forward and back, strafing, turning (the
    /// robot's full ones are `robot.commands`; the base height's range is
    /// `robot.height_range`).
    pub vx: [f64; 2],
    pub vy: [f64; 2],
    pub wz: [f64; 2],
    /// Share of resampled commands that stand still (zero velocity,
    /// `robot.nominal_height`).
    pub standing_share: f64,
    /// Jump triggers per second (Poisson) while no jump runs, and the apex range (m).
    pub jump_rate: f64,
    pub jump_apex: [f64; 2],
    /// Curriculum: start the velocity ranges at `curriculum_start` of their
    /// size and widen them by `curriculum_step` whenever the episodes' mean
    /// linear-velocity tracking (the kernel's mean, 0..1) exceeds
    /// `curriculum_threshold`.
    pub curriculum: bool,
    pub curriculum_start: f64,
    pub curriculum_step: f64,
    pub curriculum_threshold: f64,
}

impl Default for CommandConfig {
    fn default() -> Self {
        Self {
            resample_s: 4.0,
            held: false,
            vx: [-1.0, 2.0],
            vy: [-0.8, 0.8],
            wz: [-1.5, 1.5],
            standing_share: 0.1,
            jump_rate: 0.05,
            jump_apex: [0.45, 0.6],
            curriculum: false,
            curriculum_start: 0.3,
            curriculum_step: 0.1,
            curriculum_threshold: 0.7,
        }
    }
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

/// The foot clearance's default target (m): the foot's centre 10 cm over
/// the ground, as mjlab's velocity task and Isaac Lab's Spot ask of a swing.
const DEFAULT_CLEARANCE_HEIGHT: f64 = 0.1;

fn is_default_clearance(x: &f64) -> bool {
    *x == DEFAULT_CLEARANCE_HEIGHT
}

/// What earns the trot reward (`RewardConfig::trot_gate`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum TrotGate {
    /// A trot while the command asks for motion (over 0.1 m/s).
    #[default]
    Command,
    /// A trot while the command asks for motion, × the linear-velocity
    /// tracking kernel (`lin_vel_sigma`, `kernel`): a trot that goes where
    /// it is told.
    Tracking,
}

impl TrotGate {
    fn is_command(&self) -> bool {
        *self == TrotGate::Command
    }
}

/// Per-second weights (multiplied by dt) and kernel widths of SPEC §5.
/// Penalty weights are negative.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardConfig {
    pub lin_vel: f64,
    pub yaw_rate: f64,
    pub height: f64,
    pub action_rate: f64,
    pub pose: f64,
    pub vertical_velocity: f64,
    pub torque: f64,
    pub orientation: f64,
    /// The terms other robots need (legged_gym, Isaac Lab); 0 in SPEC:
    /// - Σ over feet landing of (air time − `air_time_target`), while a
    ///   velocity is commanded (a reward: positive);
    pub feet_air_time: f64,
    pub air_time_target: f64,
    /// - Σ over feet on the ground of their horizontal speed² (m²/s²);
    pub foot_slip: f64,
    /// - the robot file's `penalise_contacts` bodies on the ground;
    pub penalised_contact: f64,
    /// - how far joints go past the middle `soft_limit_fraction` of their
    ///   range (rad);
    pub joint_limit: f64,
    pub soft_limit_fraction: f64,
    /// - Σ joint acceleration² ((rad/s²)²);
    pub joint_acceleration: f64,
    /// - Σ over feet of (`clearance_height` − the foot's height over the
    ///   highest ground at it and 5 and 10 cm ahead of it)², where positive,
    ///   × its horizontal speed (m²·m/s): a foot moving low, or low towards
    ///   a step's riser, pays; a foot standing still does not. Both are
    ///   left out of a written config while the weight is 0, so that
    ///   configs from before them (the committed policies') read and
    ///   compare the same.
    #[serde(skip_serializing_if = "is_zero")]
    pub foot_clearance: f64,
    #[serde(skip_serializing_if = "is_default_clearance")]
    pub clearance_height: f64,
    /// - 1 while one diagonal pair of feet (front left and rear right, or
    ///   front right and rear left) is on the ground and the other in the
    ///   air, while a velocity is commanded (four-footed robots only; a
    ///   reward: positive). A trot earns it through its swings; standing,
    ///   a bound, a pace or a pronk never do, so unlike a penalty on the
    ///   diagonal feet's contacts differing it does not make standing
    ///   still pay. As Isaac Lab's Spot gait reward, simpler. Left out of
    ///   a written config when 0.
    #[serde(skip_serializing_if = "is_zero")]
    pub trot: f64,
    /// What the trot term is paid for: `command` (a trot while a velocity
    /// is commanded) or `tracking` (the same, × the linear-velocity
    /// tracking kernel, so a trot in place while 0.6 m/s is commanded earns
    /// almost nothing: one rough run learned exactly that and never walked).
    /// Left out of a written config while `command`.
    #[serde(skip_serializing_if = "TrotGate::is_command")]
    pub trot_gate: TrotGate,
    pub lin_vel_sigma: f64,
    pub yaw_rate_sigma: f64,
    pub height_sigma: f64,
    /// `sigma_squared` (the seed's exp(−e²/σ²)) or `sigma` (Genesis' exp(−e²/σ)).
    pub kernel: KernelForm,
}

impl RewardConfig {
    /// Whether a run with these rewards logs term `name`: every term but
    /// the ones added after the committed runs (`foot_clearance`, `trot`),
    /// which are logged only when weighted, so that other runs' metrics
    /// keep the committed runs' columns.
    pub fn logs_term(&self, name: &str) -> bool {
        match name {
            "foot_clearance" => self.foot_clearance != 0.0,
            "trot" => self.trot != 0.0,
            _ => true,
        }
    }
}

impl Default for RewardConfig {
    fn default() -> Self {
        Self {
            lin_vel: 1.0,
            yaw_rate: 0.5,
            height: 0.3,
            action_rate: -0.01,
            pose: -0.1,
            vertical_velocity: -0.5,
            torque: -1e-4,
            orientation: -0.2,
            feet_air_time: 0.0,
            air_time_target: 0.5,
            foot_slip: 0.0,
            penalised_contact: 0.0,
            joint_limit: 0.0,
            soft_limit_fraction: 0.9,
            joint_acceleration: 0.0,
            foot_clearance: 0.0,
            clearance_height: DEFAULT_CLEARANCE_HEIGHT,
            trot: 0.0,
            trot_gate: TrotGate::Command,
            lin_vel_sigma: 0.25,
            yaw_rate_sigma: 0.25,
            height_sigma: 0.1,
            kernel: KernelForm::SigmaSquared,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EpisodeConfig {
    pub length_s: f64,
    /// Roll or pitch beyond this ends the episode (degrees).
    pub max_tilt_deg: f64,
    /// The same limit while a jump is active (SPEC §6: jumps may need
    /// more than walking's 10°: a landing pitches the base).
    pub jump_max_tilt_deg: f64,
    /// How long after a jump ends its tilt limit still holds (s): the robot
    /// may still be rocking when the landing counts as settled. Not in the
    /// seed (0).
    pub jump_recovery_s: f64,
    /// Joint-angle noise (rad) and base-velocity noise (m/s, rad/s) at a
    /// reset (the base starts at `robot.init_height`).
    pub init_joint_noise: f64,
    pub init_velocity_noise: f64,
}

impl Default for EpisodeConfig {
    fn default() -> Self {
        Self {
            length_s: 20.0,
            max_tilt_deg: 10.0,
            jump_max_tilt_deg: 10.0,
            jump_recovery_s: 0.0,
            init_joint_noise: 0.0,
            init_velocity_noise: 0.0,
        }
    }
}

/// A range sampled uniformly when `enabled`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Randomized {
    pub enabled: bool,
    pub range: [f64; 2],
}

impl Randomized {
    pub fn off(nominal: f64) -> Self {
        Self {
            enabled: false,
            range: [nominal, nominal],
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RandomizationConfig {
    pub friction: Randomized,
    /// Mass added to the base (kg).
    pub added_base_mass: Randomized,
    /// Centre-of-mass offset of the base along each axis (m).
    pub base_com_offset: Randomized,
    /// Scale of motor torque.
    pub motor_strength: Randomized,
    /// Scales of Kp and Kd.
    pub kp_scale: Randomized,
    pub kd_scale: Randomized,
    /// Joint damping (N·m·s/rad), friction loss (N·m) and armature
    /// (kg·m²), one value for every joint of a world, drawn per episode:
    /// the actuator is what differs most between simulators and robots.
    pub damping: Randomized,
    pub frictionloss: Randomized,
    pub armature: Randomized,
    /// Time from an observation to its action's PD target taking effect, in
    /// policy steps (1: SPEC's one-step delay), drawn per episode. Each step
    /// the switch falls on one of the two nearest substeps at random
    /// (stochastic rounding): sub-step jitter around the episode's latency.
    pub latency_steps: Randomized,
    /// Random base velocity impulses every `push_interval_s`, up to `push_velocity` (m/s) in xy.
    pub pushes: bool,
    pub push_interval_s: f64,
    pub push_velocity: f64,
}

impl Default for RandomizationConfig {
    fn default() -> Self {
        Self {
            friction: Randomized {
                enabled: false,
                range: [0.5, 1.25],
            },
            added_base_mass: Randomized {
                enabled: false,
                range: [-1.0, 3.0],
            },
            base_com_offset: Randomized {
                enabled: false,
                range: [-0.02, 0.02],
            },
            motor_strength: Randomized {
                enabled: false,
                range: [0.9, 1.1],
            },
            kp_scale: Randomized {
                enabled: false,
                range: [0.9, 1.1],
            },
            kd_scale: Randomized {
                enabled: false,
                range: [0.9, 1.1],
            },
            damping: Randomized {
                enabled: false,
                range: [0.0, 3.0],
            },
            frictionloss: Randomized {
                enabled: false,
                range: [0.0, 0.3],
            },
            armature: Randomized {
                enabled: false,
                range: [0.005, 0.025],
            },
            latency_steps: Randomized {
                enabled: false,
                range: [0.5, 1.5],
            },
            pushes: false,
            push_interval_s: 5.0,
            push_velocity: 1.0,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("unknown preset '{0}' (built in: seed, genesis)")]
    UnknownPreset(String),
    #[error("{origin}: {message}")]
    Toml { origin: String, message: String },
    #[error("override '{0}': expected key.path=value")]
    BadOverride(String),
}

/// The built-in presets.
pub const PRESETS: [&str; 2] = ["seed", "genesis"];

impl EnvConfig {
    /// A built-in preset: `seed` (SPEC exactly) or `genesis` (Genesis' kernel form).
    pub fn preset(name: &str) -> Result<Self, ConfigError> {
        match name {
            "seed" => Ok(Self::default()),
            "genesis" => {
                let mut c = Self::default();
                c.rewards.kernel = KernelForm::Sigma;
                Ok(c)
            }
            other => Err(ConfigError::UnknownPreset(other.to_string())),
        }
    }

    /// The preset, then a TOML document over it, then `key.path=value`
    /// overrides (each value in TOML syntax). Unknown keys are errors that
    /// name the key and the line.
    pub fn load(
        preset: &str,
        toml_text: Option<(&str, &str)>,
        overrides: &[String],
    ) -> Result<Self, ConfigError> {
        layered(&Self::preset(preset)?, toml_text, overrides)
    }

    /// The task driven from outside (teleoperation, evaluation): commands
    /// held as set, no random jumps or pushes, no time-outs, and a reset only
    /// on a real fall (base or thigh down, tipped past 45°), not at the 10°
    /// tilt where training cuts episodes short.
    pub fn held_commands(mut self) -> Self {
        self.commands.held = true;
        self.commands.jump_rate = 0.0;
        self.commands.curriculum = false;
        self.ground.curriculum = false;
        self.randomization.pushes = false;
        self.episode.length_s = 1e7;
        self.episode.max_tilt_deg = self.episode.max_tilt_deg.max(45.0);
        self.episode.jump_max_tilt_deg = self.episode.jump_max_tilt_deg.max(45.0);
        self
    }

    /// The task at its nominal physics: every randomisation, push and
    /// observation noise off (gait's own evaluation; `--set` puts back any).
    pub fn nominal(mut self) -> Self {
        let r = &mut self.randomization;
        for x in [
            &mut r.friction,
            &mut r.added_base_mass,
            &mut r.base_com_offset,
            &mut r.motor_strength,
            &mut r.kp_scale,
            &mut r.kd_scale,
            &mut r.damping,
            &mut r.frictionloss,
            &mut r.armature,
            &mut r.latency_steps,
        ] {
            x.enabled = false;
        }
        r.pushes = false;
        self.observation.noise = false;
        self
    }

    /// The first setting in which `other` differs from this config that is
    /// fixed once the environments are built (their count, seed, threads,
    /// simulation, control and observation layout); `None` when only the
    /// task differs, so `LocomotionEnv::set_task` can take it.
    pub fn fixed_difference(&self, other: &EnvConfig) -> Option<&'static str> {
        [
            ("num_envs", self.num_envs == other.num_envs),
            ("seed", self.seed == other.seed),
            ("threads", self.threads == other.threads),
            ("sim", self.sim == other.sim),
            ("robot", self.robot == other.robot),
            ("control", self.control == other.control),
            (
                "observation.privileged",
                self.observation.privileged == other.observation.privileged,
            ),
            (
                "observation.history_steps",
                self.observation.history_steps == other.observation.history_steps,
            ),
            (
                "observation.base_lin_vel",
                self.observation.base_lin_vel == other.observation.base_lin_vel,
            ),
            (
                "observation.height_scan",
                self.observation.height_scan == other.observation.height_scan
                    && self.observation.scan == other.observation.scan,
            ),
            (
                "ground",
                self.ground.kind == other.ground.kind
                    && self.ground.terrain == other.ground.terrain,
            ),
        ]
        .into_iter()
        .find(|(_, same)| !same)
        .map(|(name, _)| name)
    }

    /// A task recorded by a run or a checkpoint. Records from before robot
    /// files (gait 0.1: the Go2's gains in `sim`, its joints in `control`,
    /// its heights in `episode` and `commands`) are read as the built-in
    /// Go2 with those numbers, so old checkpoints still load.
    pub fn from_recorded(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let error = |e: &dyn std::fmt::Display| ConfigError::Toml {
            origin: origin.into(),
            message: e.to_string(),
        };
        let mut table: toml::Table = toml::from_str(text).map_err(|e| error(&e))?;
        if !table.contains_key("robot") {
            let robot = migrate_go2_record(&mut table);
            table.insert(
                "robot".into(),
                toml::Value::try_from(robot).map_err(|e| error(&e))?,
            );
        }
        toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| error(&e))
    }

    /// The task on another robot: its file whole, and its full command ranges.
    pub fn with_robot(mut self, robot: RobotConfig) -> Self {
        self.commands.vx = robot.commands.vx;
        self.commands.vy = robot.commands.vy;
        self.commands.wz = robot.commands.wz;
        self.robot = robot;
        self
    }

    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_default()
    }
}

/// Takes the Go2's numbers out of a record from before robot files and
/// returns the robot they describe.
fn migrate_go2_record(table: &mut toml::Table) -> RobotConfig {
    let mut robot = spec_go2();
    let mut take = |section: &str, key: &str| -> Option<toml::Value> {
        table.get_mut(section)?.as_table_mut()?.remove(key)
    };
    let float =
        |v: Option<toml::Value>| v.and_then(|v| v.as_float().or(v.as_integer().map(|i| i as f64)));
    let (kp, kd) = (float(take("sim", "kp")), float(take("sim", "kd")));
    robot.set_uniform_gains(kp.unwrap_or(20.0), kd.unwrap_or(0.5));
    if let Some(effort) = float(take("sim", "calf_effort")) {
        if effort != 35.55 {
            robot.actuators.insert(
                ".._calf_joint".into(),
                crate::robot::Actuator {
                    kp: kp.unwrap_or(20.0),
                    kd: kd.unwrap_or(0.5),
                    effort: Some(effort),
                    velocity: None,
                    ..robot.actuators[".*"]
                },
            );
            robot
                .actuators
                .insert(".*_(hip|thigh)_joint".into(), robot.actuators[".*"]);
            robot.actuators.remove(".*");
        }
    }
    if let Some(x) = float(take("control", "action_scale")) {
        robot.action_scale = x;
    }
    take("control", "policy_joint_order");
    take("control", "default_joint_angles");
    if let Some(x) = float(take("episode", "init_height")) {
        robot.init_height = x;
    }
    take("episode", "terminate_on_base_contact");
    take("episode", "terminate_on_thigh_contact");
    if let Some(x) = float(take("commands", "nominal_height")) {
        robot.nominal_height = x;
    }
    if let Some(v) = take("commands", "height") {
        if let Ok(r) = v.try_into::<[f64; 2]>() {
            robot.height_range = r;
        }
    }
    robot
}

/// Any serde configuration built in layers: `base`, then a TOML document
/// (`(origin, text)`: origin names the file in errors) over it, then
/// `key.path=value` overrides, each value in TOML syntax (a bare word is a
/// string). Every layer is checked as it is applied, so an error names the
/// layer (file and line, or the override) that caused it.
pub fn layered<T: Serialize + serde::de::DeserializeOwned>(
    base: &T,
    toml_text: Option<(&str, &str)>,
    overrides: &[String],
) -> Result<T, ConfigError> {
    let toml_error = |origin: &str, e: &dyn std::fmt::Display| ConfigError::Toml {
        origin: origin.into(),
        message: e.to_string(),
    };
    let mut value = toml::Value::try_from(base).map_err(|e| toml_error("preset", &e))?;
    if let Some((origin, text)) = toml_text {
        let doc: toml::Value = toml::from_str(text).map_err(|e| toml_error(origin, &e))?;
        merge(&mut value, doc);
        // Checked once merged, then on its own when that fails, so that errors
        // name the file's own lines where it can.
        if let Err(e) = check::<T>(&value, origin) {
            toml::from_str::<T>(text).map_err(|e| toml_error(origin, &e))?;
            return Err(e);
        }
    }
    for o in overrides {
        let (key, raw) = o
            .split_once('=')
            .ok_or_else(|| ConfigError::BadOverride(o.clone()))?;
        // The key is a TOML dotted key, so a quoted part may hold dots
        // (`robot.actuators.".*".kp=30`); a value that is not TOML is a string.
        let key = key.trim();
        let bare = toml::Value::String(raw.to_string());
        let patch = toml::from_str::<toml::Table>(&format!("{key} = {raw}"))
            .or_else(|_| toml::from_str::<toml::Table>(&format!("{key} = {bare}")))
            .map_err(|_| ConfigError::BadOverride(o.clone()))?;
        merge(&mut value, toml::Value::Table(patch));
        check::<T>(&value, o)?;
    }
    value
        .try_into()
        .map_err(|e: toml::de::Error| toml_error("configuration", &e))
}

fn check<T: serde::de::DeserializeOwned>(
    value: &toml::Value,
    origin: &str,
) -> Result<(), ConfigError> {
    value
        .clone()
        .try_into::<T>()
        .map(|_| ())
        .map_err(|e| ConfigError::Toml {
            origin: origin.to_string(),
            message: e.to_string(),
        })
}

fn merge(base: &mut toml::Value, patch: toml::Value) {
    match (base, patch) {
        (toml::Value::Table(b), toml::Value::Table(p)) => {
            for (k, v) in p {
                match b.get_mut(&k) {
                    Some(existing) => merge(existing, v),
                    None => {
                        b.insert(k, v);
                    }
                }
            }
        }
        (b, p) => *b = p,
    }
}
