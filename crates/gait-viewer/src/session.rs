//! One live simulation: the locomotion task for a few robots, driven by a
//! policy (or standing under PD in the default pose without one), commanded
//! from the page, described as JSON for it.

use std::path::Path;

use gait_env::terrain::Terrain;
use gait_env::{EnvConfig, LocomotionEnv};
use gait_learner::nn::Tape;
use gait_learner::onnx::OnnxPolicy;
use gait_learner::ActorCritic;
use gait_model::{Model, Pose, Shape, VisualGeometry};
use glam::{DQuat, DVec3};
use serde_json::{json, Value};

use crate::protocol::ClientMessage;

#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    #[error(transparent)]
    Env(#[from] gait_env::EnvError),
    #[error(transparent)]
    Checkpoint(#[from] gait_learner::CheckpointError),
    #[error("{path}: {message}")]
    Onnx { path: String, message: String },
    #[error("{what} maps {got} observations to {actions} actions; the task has {want_obs} and {want_actions}")]
    PolicyShape {
        what: String,
        got: usize,
        actions: usize,
        want_obs: usize,
        want_actions: usize,
    },
}

/// A trained policy, from a checkpoint or an ONNX file.
pub enum Policy {
    Checkpoint(Box<ActorCritic>, Tape),
    Onnx(OnnxPolicy),
}

impl Policy {
    pub fn from_checkpoint(path: &Path) -> Result<Self, SessionError> {
        let (ac, _) = ActorCritic::load(path)?;
        Ok(Policy::Checkpoint(Box::new(ac), Tape::default()))
    }

    pub fn from_onnx(path: &Path) -> Result<Self, SessionError> {
        let err = |message: String| SessionError::Onnx {
            path: path.display().to_string(),
            message,
        };
        let bytes = std::fs::read(path).map_err(|e| err(e.to_string()))?;
        Ok(Policy::Onnx(
            OnnxPolicy::from_bytes(&bytes).map_err(|e| err(e.to_string()))?,
        ))
    }

    fn shape(&self) -> (usize, usize) {
        match self {
            Policy::Checkpoint(ac, _) => (ac.num_obs(), ac.num_actions()),
            Policy::Onnx(p) => (p.num_obs, p.num_actions),
        }
    }

    fn act(&mut self, obs: &[f32], batch: usize) -> Vec<f32> {
        match self {
            Policy::Checkpoint(ac, tape) => ac.act_inference(obs, batch, tape, 1),
            Policy::Onnx(p) => p.act(obs, batch),
        }
    }
}

/// The task settings play needs over a training preset: the task driven
/// from the keys (`EnvConfig::held_commands`), on one thread.
pub fn play_config(cfg: EnvConfig, envs: usize) -> EnvConfig {
    EnvConfig {
        num_envs: envs,
        threads: 1,
        ..cfg.held_commands()
    }
}

#[derive(Clone, Copy, Debug)]
struct Drag {
    body: usize,
    point: DVec3,
    target: DVec3,
}

/// Spring constant and damping of the mouse spring, per kg of robot.
const DRAG_STIFFNESS: f64 = 60.0;
const DRAG_DAMPING: f64 = 4.0;

pub struct Session {
    env: LocomotionEnv,
    model: Model,
    policy: Option<Policy>,
    paused: bool,
    drags: Vec<Option<Drag>>,
    time: f64,
    falls: Vec<u64>,
    push_rng: u64,
    mass: f64,
    actions: Vec<f32>,
    poses: Vec<Pose>,
}

impl Session {
    /// The task on its own ground (`ground`: the plane, or its terrain grid).
    pub fn new(model: Model, cfg: EnvConfig, policy: Option<Policy>) -> Result<Self, SessionError> {
        let env = LocomotionEnv::new(&model, cfg)?;
        Self::start(env, model, policy)
    }

    /// The task on a terrain of one's own (`gait play --terrain`), or on
    /// the plane with `None`.
    pub fn with_terrain(
        model: Model,
        cfg: EnvConfig,
        policy: Option<Policy>,
        terrain: Option<Terrain>,
    ) -> Result<Self, SessionError> {
        let env = LocomotionEnv::with_terrain(&model, cfg, terrain)?;
        Self::start(env, model, policy)
    }

    fn start(
        mut env: LocomotionEnv,
        model: Model,
        policy: Option<Policy>,
    ) -> Result<Self, SessionError> {
        if let Some(p) = &policy {
            let (obs, actions) = p.shape();
            if (obs, actions) != (env.obs_dim(), env.num_actions()) {
                return Err(SessionError::PolicyShape {
                    what: "the policy".into(),
                    got: obs,
                    actions,
                    want_obs: env.obs_dim(),
                    want_actions: env.num_actions(),
                });
            }
        }
        // Every robot starts standing still at the nominal height; with
        // held commands the reset keeps that.
        env.reset_all();
        let n = env.num_envs();
        let mass = model.bodies.iter().map(|b| b.inertia.mass).sum();
        let actions = vec![0.0; n * env.num_actions()];
        let poses = vec![Pose::IDENTITY; model.bodies.len()];
        Ok(Self {
            env,
            policy,
            paused: false,
            drags: vec![None; n],
            time: 0.0,
            falls: vec![0; n],
            push_rng: 0x9e37_79b9_7f4a_7c15,
            mass,
            actions,
            poses,
            model,
        })
    }

    /// Puts each robot on a terrain tile, `tiles[env]` = (level, column),
    /// and starts them there.
    pub fn place_on_tiles(&mut self, tiles: &[(usize, usize)]) {
        for (e, &(level, column)) in tiles.iter().enumerate().take(self.envs()) {
            self.env.set_tile(e, level, column);
        }
        self.apply(ClientMessage::Reset);
    }

    pub fn envs(&self) -> usize {
        self.env.num_envs()
    }
    pub fn bodies(&self) -> usize {
        self.model.bodies.len()
    }
    pub fn dt(&self) -> f64 {
        self.env.config().sim.dt
    }
    pub fn paused(&self) -> bool {
        self.paused
    }
    pub fn time(&self) -> f64 {
        self.time
    }

    fn clamp_command(
        &self,
        vx: f64,
        vy: f64,
        wz: f64,
        height: Option<f64>,
        env: usize,
    ) -> [f64; 4] {
        let c = &self.env.config().commands;
        let clamp = |x: f64, r: [f64; 2]| x.clamp(r[0], r[1]);
        [
            clamp(vx, c.vx),
            clamp(vy, c.vy),
            clamp(wz, c.wz),
            height.map_or(self.env.command(env)[3], |h| {
                clamp(h, self.env.config().robot.height_range)
            }),
        ]
    }

    fn unit(&mut self) -> f64 {
        self.push_rng ^= self.push_rng << 13;
        self.push_rng ^= self.push_rng >> 7;
        self.push_rng ^= self.push_rng << 17;
        (self.push_rng >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Applies one checked message from a page.
    pub fn apply(&mut self, msg: ClientMessage) {
        match msg {
            ClientMessage::Command {
                env,
                vx,
                vy,
                wz,
                height,
            } => {
                let c = self.clamp_command(vx, vy, wz, height, env);
                self.env.set_command(env, c);
            }
            ClientMessage::Jump { env } => {
                let apex = self.env.config().commands.jump_apex;
                self.env.trigger_jump(env, 0.5 * (apex[0] + apex[1]));
            }
            ClientMessage::Pause { paused } => self.paused = paused,
            ClientMessage::Reset => {
                let commands: Vec<[f64; 4]> =
                    (0..self.envs()).map(|e| self.env.command(e)).collect();
                self.env.reset_all();
                for (e, c) in commands.into_iter().enumerate() {
                    self.env.set_command(e, c);
                }
                self.drags.iter_mut().for_each(|d| *d = None);
            }
            ClientMessage::Push { env, dv } => {
                let dv = dv.unwrap_or_else(|| {
                    // Sideways in the robot's heading frame, 1 m/s, either side.
                    let (q, _) = self.env.state(env);
                    let yaw = gait_env::env::base_yaw(q);
                    let side = if self.unit() < 0.5 { -1.0 } else { 1.0 };
                    [-yaw.sin() * side, yaw.cos() * side]
                });
                self.env.push(env, [dv[0], dv[1], 0.0]);
            }
            ClientMessage::Drag {
                env,
                body,
                point,
                target,
            } => {
                self.drags[env] = Some(Drag {
                    body,
                    point: DVec3::from(point),
                    target: DVec3::from(target),
                })
            }
            ClientMessage::Release { env } => self.drags[env] = None,
        }
    }

    /// One policy step (nothing while paused).
    pub fn step(&mut self) -> Result<(), SessionError> {
        if self.paused {
            return Ok(());
        }
        let n = self.envs();
        match &mut self.policy {
            Some(p) => self.actions = p.act(self.env.observations(), n),
            None => self.actions.iter_mut().for_each(|a| *a = 0.0),
        }
        self.apply_drags();
        self.env.step(&self.actions)?;
        for e in 0..n {
            if self.env.terminated()[e] {
                self.falls[e] += 1;
            }
        }
        self.time += self.dt();
        Ok(())
    }

    fn body_poses(&mut self, env: usize) {
        let (q, _) = self.env.state(env);
        let root = Pose {
            rotation: glam::DMat3::from_quat(DQuat::from_xyzw(
                q[3] as f64,
                q[4] as f64,
                q[5] as f64,
                q[6] as f64,
            )),
            translation: DVec3::new(q[0] as f64, q[1] as f64, q[2] as f64),
        };
        let joints: Vec<f64> = q[7..].iter().map(|&x| x as f64).collect();
        self.model.body_poses_into(&root, &joints, &mut self.poses);
    }

    /// The mouse springs, as forces at each dragged body's centre of mass
    /// with the matching torque.
    fn apply_drags(&mut self) {
        self.env.sim_mut().clear_external();
        for e in 0..self.envs() {
            let Some(d) = self.drags[e] else { continue };
            self.body_poses(e);
            let pose = self.poses[d.body];
            let at = pose.translation + pose.rotation * d.point;
            let com = pose.translation + pose.rotation * self.model.bodies[d.body].inertia.com;
            let (_, v) = self.env.state(e);
            // Base velocity (base frame) into the world, for damping.
            let base = self.poses[0].rotation * DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64);
            let force = self.mass * (DRAG_STIFFNESS * (d.target - at) - DRAG_DAMPING * base);
            let torque = (at - com).cross(force);
            self.env
                .sim_mut()
                .set_external_wrench(e, d.body, force.to_array(), torque.to_array());
        }
    }

    /// What the page needs to draw the robots: bodies with their collision
    /// primitives and visuals (mesh files by index, served at `/mesh/{i}`),
    /// and the command ranges.
    pub fn model_message(&self, meshes: &[std::path::PathBuf]) -> Value {
        let pose = |p: &Pose| {
            let q = DQuat::from_mat3(&p.rotation);
            json!([
                p.translation.x,
                p.translation.y,
                p.translation.z,
                q.x,
                q.y,
                q.z,
                q.w
            ])
        };
        let shape = |s: &Shape| match s {
            Shape::Box { size } => json!({"kind": "box", "size": [size.x, size.y, size.z]}),
            Shape::Sphere { radius } => json!({"kind": "sphere", "radius": radius}),
            Shape::Cylinder { radius, length } => {
                json!({"kind": "cylinder", "radius": radius, "length": length})
            }
            Shape::Capsule { radius, length } => {
                json!({"kind": "capsule", "radius": radius, "length": length})
            }
        };
        let bodies: Vec<Value> = self
            .model
            .bodies
            .iter()
            .enumerate()
            .map(|(i, b)| {
                let collisions: Vec<Value> = self
                    .model
                    .collisions
                    .iter()
                    .filter(|c| c.body == i)
                    .map(|c| json!({"origin": pose(&c.placement), "shape": shape(&c.shape)}))
                    .collect();
                let visuals: Vec<Value> = self
                    .model
                    .visuals
                    .iter()
                    .filter(|v| v.body == i)
                    .filter_map(|v| {
                        let rgba = v.material.as_ref().and_then(|m| m.rgba);
                        let geometry = match &v.geometry {
                            VisualGeometry::Shape(s) => json!({"shape": shape(s)}),
                            VisualGeometry::Mesh(m) => {
                                let path = m.file.path.as_ref()?;
                                let index = meshes.iter().position(|p| p == path)?;
                                let ext = path.extension()?.to_string_lossy().to_lowercase();
                                json!({"mesh": format!("/mesh/{index}.{ext}"), "scale": [m.scale.x, m.scale.y, m.scale.z]})
                            }
                        };
                        Some(json!({"origin": pose(&v.placement), "geometry": geometry, "rgba": rgba}))
                    })
                    .collect();
                json!({"name": b.name, "collisions": collisions, "visuals": visuals})
            })
            .collect();
        let c = &self.env.config().commands;
        let robot = &self.env.config().robot;
        let obs = &self.env.config().observation;
        let terrain = self.env.terrain().map(|t| {
            let f = &t.field;
            let bytes: Vec<u8> = f.heights().iter().flat_map(|h| h.to_le_bytes()).collect();
            json!({
                "rows": f.rows(),
                "cols": f.cols(),
                "spacing": f.spacing(),
                "origin": f.origin(),
                // Row-major (rows along y), little-endian f32, in base64:
                // a training grid's 1.69 M heights in 9 MB, not 20 of JSON.
                "heights_f32_base64": data_encoding::BASE64.encode(&bytes),
                "scan": {
                    "points": obs.scan.points,
                    "size": obs.scan.size,
                    "actor": obs.height_scan.actor(),
                    "critic": obs.height_scan.critic(),
                },
            })
        });
        json!({
            "type": "model",
            "name": self.model.name,
            "envs": self.envs(),
            "dt": self.dt(),
            "bodies": bodies,
            "policy": self.policy.is_some(),
            "ranges": {"vx": c.vx, "vy": c.vy, "wz": c.wz, "height": robot.height_range},
            "nominal_height": robot.nominal_height,
            "feet": self.env.robot().foot_names,
            "terrain": terrain,
        })
    }

    /// The state of every robot now, for the page.
    pub fn frame(&mut self) -> Value {
        let round = |x: f64| (x * 1e4).round() / 1e4;
        let mut envs = Vec::with_capacity(self.envs());
        for e in 0..self.envs() {
            self.body_poses(e);
            let bodies: Vec<Value> = self
                .poses
                .iter()
                .map(|p| {
                    let q = DQuat::from_mat3(&p.rotation);
                    let t = p.translation;
                    json!([t.x, t.y, t.z, q.x, q.y, q.z, q.w].map(round))
                })
                .collect();
            let (q, v) = self.env.state(e);
            // The height above the ground under the base (on terrain too).
            let height = q[2] as f64 - self.env.ground_height(e);
            let actual = [v[0] as f64, v[1] as f64, v[5] as f64, height].map(round);
            let command = self.env.command(e).map(round);
            let jump = format!("{:?}", self.env.jump_state(e).phase).to_lowercase();
            let scan = self.scan_points(e);
            envs.push(json!({
                "bodies": bodies,
                "scan": scan,
                "command": command,
                "actual": actual,
                "jump": jump,
                "contacts": self.env.foot_contacts(e).collect::<Vec<_>>(),
                "falls": self.falls[e],
                "dragged": self.drags[e].is_some(),
            }));
        }
        json!({"type": "frame", "t": round(self.time), "paused": self.paused, "envs": envs})
    }

    /// On terrain: the height scan's points under robot `env`, in the world
    /// (x, y, ground height; flat, to the millimetre), where the task's scan
    /// reads the ground, whether or not its policy reads the scan.
    fn scan_points(&self, env: usize) -> Option<Vec<f64>> {
        let field = &self.env.terrain()?.field;
        let scan = &self.env.config().observation.scan;
        let (q, _) = self.env.state(env);
        let (s, c) = gait_env::env::base_yaw(q).sin_cos();
        let mm = |x: f64| (x * 1e3).round() / 1e3;
        let mut points = Vec::with_capacity(3 * scan.len());
        for k in 0..scan.len() {
            let [px, py] = scan.point(k);
            let x = q[0] as f64 + c * px - s * py;
            let y = q[1] as f64 + s * px + c * py;
            points.extend([mm(x), mm(y), mm(field.height(x, y))]);
        }
        Some(points)
    }

    /// Every mesh file the visuals name, in order (served by index).
    pub fn mesh_files(&self) -> Vec<std::path::PathBuf> {
        let mut files: Vec<std::path::PathBuf> = Vec::new();
        for v in &self.model.visuals {
            if let VisualGeometry::Mesh(m) = &v.geometry {
                if let Some(p) = &m.file.path {
                    if !files.contains(p) {
                        files.push(p.clone());
                    }
                }
            }
        }
        files
    }
}
