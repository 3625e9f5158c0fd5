//! `gait eval`: a fixed, seeded test of a policy on flat ground that no
//! training run sees as such. Every scenario runs one 20 s episode on each of
//! its environments, all scenarios side by side in one batch. With
//! `--terrain`: straight courses over stairs, a slope, rough ground and
//! obstacles.

use std::path::Path;

use anyhow::{Context, Result};
use gait_env::config::CommandConfig;
use gait_env::env::base_yaw;
use gait_env::terrain::{self, Course, Terrain};
use gait_env::{EnvConfig, LocomotionEnv};
use gait_learner::ActorCritic;
use serde::Serialize;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    /// Hold the command; score tracking.
    Track,
    /// Hold the command, pushed with 1 m/s every 4 s.
    Push,
    /// Stand, jump every 4 s.
    Jump,
}

#[derive(Clone, Copy, Debug)]
struct Scenario {
    name: &'static str,
    /// vx, vy, ωz; the height is the task's nominal unless set.
    command: [f64; 3],
    height: Option<f64>,
    kind: Kind,
}

const fn track(name: &'static str, vx: f64, vy: f64, wz: f64) -> Scenario {
    Scenario {
        name,
        command: [vx, vy, wz],
        height: None,
        kind: Kind::Track,
    }
}

/// The test. Heights are the ends of the task's range.
fn scenarios(height_range: [f64; 2]) -> Vec<Scenario> {
    vec![
        track("forward 0.5", 0.5, 0.0, 0.0),
        track("forward 1.0", 1.0, 0.0, 0.0),
        track("forward 1.5", 1.5, 0.0, 0.0),
        track("forward 2.0", 2.0, 0.0, 0.0),
        track("backward 0.5", -0.5, 0.0, 0.0),
        track("strafe left 0.5", 0.0, 0.5, 0.0),
        track("strafe right 0.5", 0.0, -0.5, 0.0),
        track("turn left 1.0", 0.0, 0.0, 1.0),
        track("turn right 1.0", 0.0, 0.0, -1.0),
        Scenario {
            height: Some(height_range[0]),
            ..track("low", 0.0, 0.0, 0.0)
        },
        Scenario {
            height: Some(height_range[1]),
            ..track("high", 0.0, 0.0, 0.0)
        },
        track("stand", 0.0, 0.0, 0.0),
        Scenario {
            kind: Kind::Push,
            ..track("pushed at 0.5", 0.5, 0.0, 0.0)
        },
        Scenario {
            kind: Kind::Jump,
            ..track("jump", 0.0, 0.0, 0.0)
        },
    ]
}

/// The scenarios a policy was trained for, and the names of those left
/// out: a velocity command outside the trained ranges (a robot trained up to
/// 1.5 m/s is not asked for 2.0; every scenario lies inside the Go2's).
fn trained_scenarios(height_range: [f64; 2], c: &CommandConfig) -> (Vec<Scenario>, Vec<String>) {
    let inside = |x: f64, r: [f64; 2]| r[0] - 1e-9 <= x && x <= r[1] + 1e-9;
    let (kept, left): (Vec<_>, Vec<_>) = scenarios(height_range).into_iter().partition(|s| {
        let [vx, vy, wz] = s.command;
        inside(vx, c.vx) && inside(vy, c.vy) && inside(wz, c.wz)
    });
    (kept, left.into_iter().map(|s| s.name.to_string()).collect())
}

const EPISODE_S: f64 = 20.0;
/// Tracking is scored after this settling time (and after a reset).
const SETTLE_S: f64 = 2.0;
const EVENT_EVERY_S: f64 = 4.0;

#[derive(Clone, Debug, Default, Serialize)]
pub struct ScenarioResult {
    pub name: String,
    pub command: [f64; 4],
    pub envs: usize,
    /// Mean ‖v_xy − command_xy‖ (m/s), base frame.
    pub lin_vel_error: f64,
    /// Mean |ωz − command| (rad/s).
    pub yaw_rate_error: f64,
    /// Mean |base height − command| (m).
    pub height_error: f64,
    pub mean_vx: f64,
    pub mean_vy: f64,
    pub mean_wz: f64,
    /// Share of episodes with a fall.
    pub fall_rate: f64,
    /// Mean Σ|τ q̇| (W).
    pub mechanical_power_w: f64,
    /// P / (m g v), forward scenarios.
    pub cost_of_transport: Option<f64>,
    pub push_survival: Option<f64>,
    pub jump_apex_m: Option<f64>,
    pub upright_landings: Option<f64>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Targets {
    pub lin_vel_error_max: f64,
    pub yaw_rate_error_max: f64,
    pub fall_rate_max: f64,
    pub push_survival_min: f64,
    pub jump_apex_min_m: f64,
    pub upright_landings_min: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct EvalReport {
    pub checkpoint: String,
    pub iteration: u64,
    pub envs_per_scenario: usize,
    pub episode_s: f64,
    pub seed: u64,
    pub standing_height_m: f64,
    /// Over the tracking scenarios (forward, backward, strafe, turn).
    pub lin_vel_error: f64,
    pub yaw_rate_error: f64,
    /// Over the two height scenarios.
    pub height_error: f64,
    pub fall_rate: f64,
    pub push_survival: f64,
    pub jump_apex_m: f64,
    pub upright_landings: f64,
    pub mechanical_power_w: f64,
    pub cost_of_transport: f64,
    pub targets: Targets,
    pub meets_targets: bool,
    pub scenarios: Vec<ScenarioResult>,
    /// Scenarios left out: their command lies outside the trained ranges.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub skipped_scenarios: Vec<String>,
    /// Mean commanded and actual (vx, vy, ωz) over time, per scenario (for the plots).
    #[serde(skip)]
    pub traces: Vec<Vec<[f64; 6]>>,
    /// The same every `trace_interval_s` (means over each interval), for
    /// plots made elsewhere (the sim-to-sim tool draws gait's beside MuJoCo's).
    pub trace_interval_s: f64,
    pub velocity_traces: Vec<Vec<[f64; 6]>>,
}

/// The traces' resolution in the JSON report (s).
const TRACE_INTERVAL_S: f64 = 0.2;

/// Means over each `every` steps of a trace, to 4 decimals.
fn coarse(trace: &[[f64; 6]], every: usize) -> Vec<[f64; 6]> {
    trace
        .chunks(every.max(1))
        .map(|c| {
            let mut m = [0.0; 6];
            for row in c {
                for (a, x) in m.iter_mut().zip(row) {
                    *a += x / c.len() as f64;
                }
            }
            m.map(|x| (x * 1e4).round() / 1e4)
        })
        .collect()
}

/// The evaluation configuration: the checkpoint's task driven from outside
/// (`EnvConfig::held_commands`), seeded; we stop at 20 s.
fn eval_config(cfg: EnvConfig, envs: usize, seed: u64) -> EnvConfig {
    let mut cfg = EnvConfig {
        num_envs: envs,
        seed,
        ..cfg.held_commands()
    };
    // Each environment starts a little differently (the seeded noise of
    // every reset), or a deterministic policy would run the same episode
    // in all of a scenario's environments.
    cfg.episode.init_joint_noise = cfg.episode.init_joint_noise.max(0.1);
    cfg.episode.init_velocity_noise = cfg.episode.init_velocity_noise.max(0.2);
    cfg
}

/// The task the flat scenarios run: on the plane, for a policy trained on
/// terrain too. The plane reads none of the ground's other settings, so
/// they stay the trained `task`'s, and a change to one is refused as
/// dropped.
fn flat_config(task: &EnvConfig, changed: EnvConfig, envs: usize, seed: u64) -> EnvConfig {
    let mut cfg = eval_config(changed, envs, seed);
    cfg.ground = gait_env::config::GroundConfig {
        kind: gait_env::config::GroundKind::Plane,
        ..task.ground.clone()
    };
    cfg
}

/// The task the courses run, and their ground: `COURSES` side by side, each
/// robot on its course's start, no curriculum. The courses are their own
/// ground, so the generator's settings are the courses' and not the task's.
fn course_config(changed: EnvConfig, envs: usize, seed: u64) -> (EnvConfig, Terrain) {
    let mut cfg = eval_config(changed, envs, seed);
    cfg.ground.kind = gait_env::config::GroundKind::Terrain;
    cfg.ground.curriculum = false;
    cfg.ground.spawn_jitter = 0.0;
    let courses: Vec<Course> = COURSES.iter().map(|(_, c)| *c).collect();
    let terrain = Terrain::courses(&courses, 0.1, seed);
    cfg.ground.terrain = terrain.config.clone();
    (cfg, terrain)
}

fn tilt_deg(q: &[f32]) -> f64 {
    // The angle between the base's z axis and the world's: cos = R_zz.
    let (x, y) = (q[3] as f64, q[4] as f64);
    (1.0 - 2.0 * (x * x + y * y))
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees()
}

/// Changes to the task an evaluation runs (a robustness sweep: damping,
/// friction, mass, latency, gains): a TOML file, then `key=value`
/// overrides, over the checkpoint's task at its nominal physics.
#[derive(Clone, Debug, Default)]
pub struct TaskChanges {
    /// (origin for errors, TOML text).
    pub file: Option<(String, String)>,
    pub overrides: Vec<String>,
}

impl TaskChanges {
    pub fn apply(&self, task: EnvConfig) -> Result<EnvConfig> {
        let file = self.file.as_ref().map(|(o, t)| (o.as_str(), t.as_str()));
        Ok(gait_env::config::layered(&task, file, &self.overrides)?)
    }
}

/// Refuses a change that the evaluation would drop: a setting that
/// `changed` sets (its value differs from `task`'s) and that `run`, the
/// task the evaluation runs, holds at another value (the evaluation holds
/// the commands, turns random jumps, pushes, curricula and time-outs off,
/// keeps a little start noise and a tilt limit of at least 45°, and runs
/// its own courses). The error names the setting and both values.
pub fn refuse_dropped_changes(
    task: &EnvConfig,
    changed: &EnvConfig,
    run: &EnvConfig,
) -> Result<()> {
    let value = |c: &EnvConfig| toml::Value::try_from(c).expect("task configs serialise");
    let (task, changed, run) = (value(task), value(changed), value(run));
    let (mut set, mut replaced) = (Vec::new(), Vec::new());
    differing_keys(&task, &changed, "", &mut set);
    differing_keys(&changed, &run, "", &mut replaced);
    if let Some(key) = set.iter().find(|k| replaced.contains(k)) {
        let at = |v: &toml::Value| {
            key.split('.')
                .try_fold(v, |v, k| v.get(k))
                .map_or("nothing".to_string(), |v| v.to_string())
        };
        anyhow::bail!(
            "{key}: the evaluation runs it at {}, not at the {} set, so the change would be \
             dropped (an evaluation sets its commands, random jumps, pushes, curricula, episode \
             length, start noise, tilt limit and environment count itself; the flat scenarios \
             run on the plane, which reads no terrain settings, and push and jump as timed \
             events; the courses are their own terrain); `gait eval \
             --levels` runs the curriculum, with the training's pushes under `--as-trained`",
            at(&run),
            at(&changed)
        );
    }
    Ok(())
}

/// The dotted keys under `path` whose values differ between `a` and `b`:
/// tables walked key by key, anything else compared whole.
fn differing_keys(a: &toml::Value, b: &toml::Value, path: &str, out: &mut Vec<String>) {
    let join = |k: &str| match path {
        "" => k.to_string(),
        _ => format!("{path}.{k}"),
    };
    match (a, b) {
        (toml::Value::Table(x), toml::Value::Table(y)) => {
            for (k, v) in x {
                match y.get(k) {
                    Some(w) => differing_keys(v, w, &join(k), out),
                    None => out.push(join(k)),
                }
            }
            out.extend(y.keys().filter(|k| !x.contains_key(*k)).map(|k| join(k)));
        }
        _ if a != b => out.push(path.to_string()),
        _ => {}
    }
}

/// The task a checkpoint was trained on, as `gait train` records it
/// (`None` for a checkpoint without one).
pub fn trained_task(checkpoint: &Path) -> Result<Option<EnvConfig>> {
    let (_, info) = ActorCritic::load(checkpoint)?;
    recorded_task(info.extra.get("env_config"), checkpoint)
}

fn recorded_task(text: Option<&String>, checkpoint: &Path) -> Result<Option<EnvConfig>> {
    text.map(|text| {
        EnvConfig::from_recorded(text, "env_config").with_context(|| {
            format!(
                "{}: its env_config is not a task config",
                checkpoint.display()
            )
        })
    })
    .transpose()
}

/// The policy's mean actions for every environment's observation.
fn act(policy: &ActorCritic, env: &LocomotionEnv, tape: &mut gait_learner::nn::Tape) -> Vec<f32> {
    policy.act_inference(
        env.observations(),
        env.num_envs(),
        tape,
        rayon::current_num_threads(),
    )
}

/// The courses of `gait eval --terrain`: straight ahead over each at
/// [`COURSE_SPEED`] for [`COURSE_S`].
pub const COURSES: [(&str, Course); 8] = [
    // The control: what the policy does on this field with nothing on it.
    ("flat", Course::Flat),
    ("stairs up 10 cm", Course::StairsUp(0.10)),
    ("stairs up 15 cm", Course::StairsUp(0.15)),
    ("stairs down 10 cm", Course::StairsDown(0.10)),
    ("stairs down 15 cm", Course::StairsDown(0.15)),
    ("slope 20°", Course::Slope(20.0)),
    ("rough 5 cm", Course::Rough(0.05)),
    ("obstacles 10 cm", Course::Obstacles(0.10)),
];
/// The forward command on the courses (m/s) and the time given (s).
pub const COURSE_SPEED: f64 = 0.6;
pub const COURSE_S: f64 = 15.0;
/// How far to either side of a course's centre line its robots start, by
/// default (m): spread evenly over the width ([`lateral_offset`]), they
/// walk different paths through the obstacles and the rough ground, so a
/// success rate is over paths rather than one path's luck (32 robots on
/// the centre line meet the same block edge). The courses are
/// `terrain::COURSE_WIDTH` wide: this leaves 2 m to the next course.
pub const COURSE_SPREAD_M: f64 = 1.0;

/// Robot `i` of a course's `k`: its start's sideways offset from the
/// centre line, the middles of `k` equal parts of [−spread, +spread]
/// (tools/sim2sim_terrain.py places MuJoCo's robots the same way).
pub fn lateral_offset(i: usize, k: usize, spread_m: f64) -> f64 {
    spread_m * (2.0 * (i as f64 + 0.5) / k.max(1) as f64 - 1.0)
}

/// A course is crossed when the base gets this far ahead of its start
/// without a fall: past every feature (stairs and the slope end 4 m in).
pub const CROSSED_M: f64 = 6.0;

#[derive(Clone, Debug, Serialize)]
pub struct CourseResult {
    pub name: String,
    pub envs: usize,
    /// Share of robots that crossed without a fall.
    pub success_rate: f64,
    /// Share that fell (the episode's first fall ends its attempt).
    pub fall_rate: f64,
    /// Mean ‖v_xy − command‖ (m/s, base frame) while under way.
    pub lin_vel_error: f64,
    /// Mean of the farthest each got ahead of its start (m).
    pub mean_progress_m: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct TerrainReport {
    pub checkpoint: String,
    pub seed: u64,
    /// The command's speed along the course (m/s): the base's forward
    /// speed when it faces the course.
    pub command_vx: f64,
    /// How far left of the course the robots face (degrees; 180:
    /// backwards).
    pub heading_deg: f64,
    /// How far along the course the robots started (m).
    pub start_m: f64,
    pub episode_s: f64,
    pub crossed_m: f64,
    /// The robots started spread over ± this much of the centre line (m).
    pub spread_m: f64,
    pub courses: Vec<CourseResult>,
}

impl TerrainReport {
    pub fn table(&self) -> String {
        let facing = if self.heading_deg == 0.0 {
            "ahead".to_string()
        } else {
            format!("along, facing {}° left of it,", self.heading_deg)
        };
        let along = if self.start_m == 0.0 {
            String::new()
        } else {
            format!(" {} m along,", self.start_m)
        };
        let mut s = format!(
            "terrain courses ({} m/s {facing} for {} s, starts{along} spread ±{} m across; crossed: {} m without a fall)\n{:<20} {:>5} {:>8} {:>7} {:>9} {:>10}\n",
            self.command_vx, self.episode_s, self.spread_m, self.crossed_m, "course", "envs", "success", "falls", "lin err", "progress"
        );
        for c in &self.courses {
            s.push_str(&format!(
                "{:<20} {:>5} {:>7.0}% {:>6.0}% {:>9.3} {:>9.2}m\n",
                c.name,
                c.envs,
                100.0 * c.success_rate,
                100.0 * c.fall_rate,
                c.lin_vel_error,
                c.mean_progress_m
            ));
        }
        s
    }
}

/// Moves each course's `k` robots sideways from the tile's centre, to
/// their [`lateral_offset`]s, and turns them `heading` (rad) to the left.
/// The start area (the course's first metre) is level across the course,
/// so the height stays.
fn spread_across_courses(env: &mut LocomotionEnv, k: usize, spread_m: f64, heading: f64) {
    for e in 0..env.num_envs() {
        let (q, v) = env.state(e);
        let (mut q, v) = (q.to_vec(), v.to_vec());
        q[1] += lateral_offset(e % k, k, spread_m) as f32;
        let turned = turned_about_z(&q[3..7], heading);
        q[3..7].copy_from_slice(&turned);
        env.set_state(e, &q, &v);
    }
}

/// Moves every robot `d` m along its course (+x), its base kept as high
/// over the ground under it (`LocomotionEnv::ground_height`) as before.
fn move_along_courses(env: &mut LocomotionEnv, d: f64) {
    for e in 0..env.num_envs() {
        let before = env.ground_height(e);
        let (q, v) = env.state(e);
        let (mut q, v) = (q.to_vec(), v.to_vec());
        q[0] += d as f32;
        env.set_state(e, &q, &v);
        let after = env.ground_height(e);
        q[2] += (after - before) as f32;
        env.set_state(e, &q, &v);
    }
}

/// The quaternion (x, y, z, w) `q` turned `heading` (rad) about the
/// world's z: (0, 0, sin h/2, cos h/2) · q.
fn turned_about_z(q: &[f32], heading: f64) -> [f32; 4] {
    let (s, c) = (0.5 * heading).sin_cos();
    let [x, y, z, w] = [0, 1, 2, 3].map(|i| q[i] as f64);
    [c * x - s * y, c * y + s * x, c * z + s * w, c * w - s * z].map(|x| x as f32)
}

/// The course command for a base facing `heading` (rad) left of the
/// course: `speed` along the course (+x) in the base's frame, no turn,
/// the base height `height`.
fn course_command(speed: f64, heading: f64, height: f64) -> [f64; 4] {
    [speed * heading.cos(), -speed * heading.sin(), 0.0, height]
}

/// The yaw rate that holds a base at `heading` (legged_gym's heading
/// command): the shorter way round, clipped to ±1 rad/s.
fn heading_hold(heading: f64, yaw: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    ((heading - yaw + PI).rem_euclid(TAU) - PI).clamp(-1.0, 1.0)
}

/// Each course's figures from its `k` robots' outcomes (robot `e` is on
/// course `e / k`): fell, farthest progress (m), and the summed
/// linear-velocity error with its count of scored steps.
fn course_results(
    k: usize,
    fell: &[bool],
    best: &[f64],
    err: &[(f64, usize)],
) -> Vec<CourseResult> {
    COURSES
        .iter()
        .enumerate()
        .map(|(c, (name, _))| {
            let envs = c * k..(c + 1) * k;
            let share = |f: &dyn Fn(usize) -> bool| {
                envs.clone().filter(|&e| f(e)).count() as f64 / k as f64
            };
            let (sum, count) = envs
                .clone()
                .fold((0.0, 0), |(s, m), e| (s + err[e].0, m + err[e].1));
            CourseResult {
                name: name.to_string(),
                envs: k,
                success_rate: share(&|e| !fell[e] && best[e] >= CROSSED_M),
                fall_rate: share(&|e| fell[e]),
                lin_vel_error: if count > 0 {
                    sum / count as f64
                } else {
                    f64::NAN
                },
                mean_progress_m: envs.clone().map(|e| best[e]).sum::<f64>() / k as f64,
            }
        })
        .collect()
}

/// How the robots take the courses: `gait eval --terrain`'s `--spread`,
/// `--speed`, `--heading` and `--start`.
#[derive(Clone, Copy, Debug)]
pub struct CourseWalk {
    /// The robots start spread evenly over ± this much of the centre line (m).
    pub spread_m: f64,
    /// The command's speed along the course (m/s).
    pub speed: f64,
    /// How far left of the course the robots face (degrees).
    pub heading_deg: f64,
    /// How far along the course the robots start (m): 0 is 1 m before
    /// its feature; 1.45 puts the base over a staircase's second tread.
    pub start_m: f64,
}

/// Every course, `envs_per_course` robots each, from a standing start at
/// the course's start, spread across it and facing it (or turned) as
/// `walk` says, for flat and terrain policies alike (a policy with a
/// height scan reads it here).
pub fn evaluate_terrain(
    model: &gait_model::Model,
    checkpoint: &Path,
    envs_per_course: usize,
    seed: u64,
    walk: CourseWalk,
    changes: &TaskChanges,
) -> Result<TerrainReport> {
    let CourseWalk {
        spread_m,
        speed,
        heading_deg,
        start_m,
    } = walk;
    if !(0.0..=terrain::COURSE_LENGTH - 2.0 - CROSSED_M).contains(&start_m) {
        anyhow::bail!(
            "--start {start_m}: robots start up to {} m along the course (it is {} m long, and a crossing is {} m)",
            terrain::COURSE_LENGTH - 2.0 - CROSSED_M,
            terrain::COURSE_LENGTH,
            CROSSED_M
        );
    }
    if !(speed > 0.0 && speed <= 3.0) {
        anyhow::bail!("--speed {speed}: the courses' forward command is in (0, 3] m/s");
    }
    // The distance the command covers stays the default's.
    let course_s = COURSE_S * (COURSE_SPEED / speed).max(1.0);
    if !(0.0..=terrain::COURSE_WIDTH / 2.0 - 1.0).contains(&spread_m) {
        anyhow::bail!(
            "--spread {spread_m}: robots start within ±{} m of a course's centre line (the courses are {} m wide)",
            terrain::COURSE_WIDTH / 2.0 - 1.0,
            terrain::COURSE_WIDTH
        );
    }
    let (policy, info) = ActorCritic::load(checkpoint)?;
    let task = match recorded_task(info.extra.get("env_config"), checkpoint)? {
        Some(task) => task,
        None => EnvConfig::preset("seed")?,
    };
    let k = envs_per_course.max(1);
    let n = COURSES.len() * k;
    let task = task.nominal();
    let changed = changes.apply(task.clone())?;
    let (cfg, terrain) = course_config(changed.clone(), n, seed);
    refuse_dropped_changes(&task, &changed, &cfg)?;
    let nominal = cfg.robot.nominal_height;
    let dt = cfg.sim.dt;
    let mut env = LocomotionEnv::with_terrain(model, cfg, Some(terrain))?;
    if policy.num_obs() != env.obs_dim() {
        anyhow::bail!(
            "{}: the policy reads {} observations, its task gives {}",
            checkpoint.display(),
            policy.num_obs(),
            env.obs_dim()
        );
    }
    env.set_command_scale(1.0);
    for e in 0..n {
        env.set_tile(e, 0, e / k);
    }
    env.reset_all();
    let heading = heading_deg.to_radians();
    spread_across_courses(&mut env, k, spread_m, heading);
    if start_m > 0.0 {
        move_along_courses(&mut env, start_m);
    }
    let start: Vec<f64> = (0..n).map(|e| env.state(e).0[0] as f64).collect();
    let command = course_command(speed, heading, nominal);
    for e in 0..n {
        env.set_command(e, command);
    }
    let (mut fell, mut best) = (vec![false; n], vec![0.0f64; n]);
    let mut err = vec![(0.0f64, 0usize); n];
    let settle = (SETTLE_S / dt).round() as usize;
    let mut tape = Default::default();
    let debug = std::env::var_os("GAIT_EVAL_DEBUG").is_some();
    let mut last = vec![[0.0f32; 4]; n];
    for step in 0..(course_s / dt).round() as usize {
        let actions = act(&policy, &env, &mut tape);
        env.step(&actions)?;
        // Heading held along the course (legged_gym's heading command):
        // ωz = clip(heading − yaw, ±1) rad/s, so that a policy's slow turn
        // does not walk it off its course into the next.
        for e in 0..n {
            let wz = heading_hold(heading, base_yaw(env.state(e).0));
            env.set_command(e, [command[0], command[1], wz, command[3]]);
        }
        env.refresh_observations();
        for e in 0..n {
            if fell[e] {
                continue;
            }
            if env.terminated()[e] {
                fell[e] = true;
                if debug {
                    eprintln!(
                        "fall: course {} env {e} step {step}, last at {:?}",
                        e / k,
                        last[e]
                    );
                }
                continue;
            }
            let (q, v) = env.state(e);
            if debug {
                last[e] = [q[0], q[1], q[2], env.ground_height(e) as f32];
                // Each course's first robot, twice a second: its path, to
                // set beside tools/sim2sim_mujoco.py's in MuJoCo.
                if e % k == 0 && step % (0.5 / dt).round() as usize == 0 {
                    eprintln!(
                        "path: course {} t {:.1} s, x {:.3} y {:.3} z {:.3} ground {:.3}",
                        e / k,
                        step as f64 * dt,
                        q[0] as f64 - start[e],
                        q[1],
                        q[2],
                        env.ground_height(e)
                    );
                }
            }
            best[e] = best[e].max(q[0] as f64 - start[e]);
            if step >= settle && best[e] < CROSSED_M {
                let (ex, ey) = (v[0] as f64 - command[0], v[1] as f64 - command[1]);
                err[e].0 += ex.hypot(ey);
                err[e].1 += 1;
            }
        }
    }
    let courses = course_results(k, &fell, &best, &err);
    Ok(TerrainReport {
        checkpoint: checkpoint.display().to_string(),
        seed,
        command_vx: speed,
        heading_deg,
        start_m,
        episode_s: course_s,
        crossed_m: CROSSED_M,
        spread_m,
        courses,
    })
}

/// The policy's observation of every scenario's robots for `EPISODE_S`,
/// with the events (pushes, jump triggers) every `EVENT_EVERY_S`, and the
/// report of what they did.
pub fn evaluate(
    model: &gait_model::Model,
    checkpoint: &Path,
    envs_per_scenario: usize,
    seed: u64,
    changes: &TaskChanges,
) -> Result<EvalReport> {
    let (policy, info) = ActorCritic::load(checkpoint)?;
    let env_cfg = match recorded_task(info.extra.get("env_config"), checkpoint)? {
        Some(task) => task,
        None => EnvConfig::preset("seed")?,
    };
    let task = env_cfg.nominal();
    let env_cfg = changes.apply(task.clone())?;
    let nominal = env_cfg.robot.nominal_height;
    let (listed, skipped) = trained_scenarios(env_cfg.robot.height_range, &env_cfg.commands);
    let dt = env_cfg.sim.dt;
    let run = Run {
        list: listed,
        k: envs_per_scenario.max(1),
        nominal,
        dt,
        apex_command: 0.5 * (env_cfg.commands.jump_apex[0] + env_cfg.commands.jump_apex[1]),
        event_steps: (EVENT_EVERY_S / dt).round() as usize,
        settle_steps: (SETTLE_S / dt).round() as usize,
    };
    let n = run.list.len() * run.k;
    let flat = flat_config(&task, env_cfg.clone(), n, seed);
    refuse_dropped_changes(&task, &env_cfg, &flat)?;
    let mut env = LocomotionEnv::new(model, flat)?;
    if policy.num_obs() != env.obs_dim() {
        anyhow::bail!(
            "{}: the policy reads {} observations, its task gives {} (observation.history_steps?)",
            checkpoint.display(),
            policy.num_obs(),
            env.obs_dim()
        );
    }
    env.set_command_scale(1.0);
    env.reset_all();
    for e in 0..n {
        env.set_command(e, run.command_of(run.scenario(e)));
    }
    let tally = run_episodes(&run, &policy, &mut env, seed)?;
    let mass: f64 = model.bodies.iter().map(|b| b.inertia.mass).sum();
    let results = scenario_results(&run, &tally, mass);
    let mut report = summarise(&run, tally, results);
    report.checkpoint = checkpoint.display().to_string();
    report.skipped_scenarios = skipped;
    report.iteration = info.iteration;
    report.seed = seed;
    report.meets_targets = report.checks().iter().all(Check::holds);
    Ok(report)
}

/// The scenarios of an evaluation, `k` environments each (scenario s has
/// environments s·k … s·k + k − 1).
struct Run {
    list: Vec<Scenario>,
    k: usize,
    nominal: f64,
    dt: f64,
    apex_command: f64,
    /// Policy steps between events, and before the errors count.
    event_steps: usize,
    settle_steps: usize,
}

impl Run {
    fn scenario(&self, env: usize) -> &Scenario {
        &self.list[env / self.k]
    }
    fn command_of(&self, s: &Scenario) -> [f64; 4] {
        [
            s.command[0],
            s.command[1],
            s.command[2],
            s.height.unwrap_or(self.nominal),
        ]
    }
    fn steps(&self, seconds: f64) -> usize {
        (seconds / self.dt).round() as usize
    }
}

/// What the episodes gave, per environment and per scenario.
struct Tally {
    since_reset: Vec<usize>,
    fell: Vec<bool>,
    /// vel err, yaw err, height err, power, vx, vy, wz, samples.
    sums: Vec<[f64; 8]>,
    /// (survived, given).
    pushes: Vec<(u32, u32)>,
    pending_push: Vec<Option<usize>>,
    /// Jumps under way: (trigger step, base height at trigger, apex so far).
    jump_window: Vec<Option<(usize, f64, f64)>>,
    /// Finished jumps: (apex above the take-off height, landed upright).
    jumps: Vec<(f64, bool)>,
    /// Per scenario, per step: mean commanded and actual vx, vy, ωz.
    traces: Vec<Vec<[f64; 6]>>,
    stand_heights: Vec<f64>,
}

impl Tally {
    fn new(run: &Run, steps: usize) -> Self {
        let n = run.list.len() * run.k;
        Self {
            since_reset: vec![0; n],
            fell: vec![false; n],
            sums: vec![[0.0; 8]; n],
            pushes: vec![(0, 0); n],
            pending_push: vec![None; n],
            jump_window: vec![None; n],
            jumps: Vec::new(),
            traces: vec![vec![[0.0; 6]; steps]; run.list.len()],
            stand_heights: Vec::new(),
        }
    }
}

/// Every scenario's robots under the policy for the whole episode.
fn run_episodes(
    run: &Run,
    policy: &ActorCritic,
    env: &mut LocomotionEnv,
    seed: u64,
) -> Result<Tally> {
    let n = run.list.len() * run.k;
    let steps = run.steps(EPISODE_S);
    let event_steps = run.event_steps;
    let mut tally = Tally::new(run, steps);
    let mut rng = seed ^ 0x5851_f42d_4c95_7f2d;
    let mut unit = move || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        (rng >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut tape = Default::default();
    let progress = indicatif::ProgressBar::new(steps as u64).with_style(
        indicatif::ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} steps")
            .expect("valid template")
            .progress_chars("=> "),
    );
    progress.set_prefix("eval");
    let debug = std::env::var_os("GAIT_EVAL_DEBUG").is_some();
    for step in 0..steps {
        // Events at 4, 8, 12, 16 s.
        if step > 0 && step % event_steps == 0 {
            for e in 0..n {
                fire_event(run, env, &mut tally, e, step, &mut unit);
            }
        }
        let actions = act(policy, env, &mut tape);
        env.step(&actions)?;
        for e in 0..n {
            record_step(run, env, &mut tally, e, step, debug);
        }
        progress.inc(1);
    }
    progress.finish_and_clear();
    Ok(tally)
}

/// A scenario's event for environment `e`: a push in a random direction, or
/// a jump trigger; nothing while tracking.
fn fire_event(
    run: &Run,
    env: &mut LocomotionEnv,
    t: &mut Tally,
    e: usize,
    step: usize,
    unit: &mut impl FnMut() -> f64,
) {
    match run.scenario(e).kind {
        Kind::Push => {
            let angle = 2.0 * std::f64::consts::PI * unit();
            env.push(e, [angle.cos(), angle.sin(), 0.0]);
            t.pending_push[e] = Some(step);
            t.pushes[e].1 += 1;
        }
        Kind::Jump => {
            let z = env.state(e).0[2] as f64;
            env.trigger_jump(e, run.apex_command);
            t.jump_window[e] = Some((step, z, z));
        }
        Kind::Track => {}
    }
}

/// Environment `e` after a step: a fall, a push survived, a jump's apex and
/// landing, the velocity trace, and (after the settling time) the errors.
fn record_step(run: &Run, env: &LocomotionEnv, t: &mut Tally, e: usize, step: usize, debug: bool) {
    let (k, dt) = (run.k, run.dt);
    let s = e / k;
    let sc = run.scenario(e);
    let c = env.command(e);
    let (q, v) = env.state(e);
    if env.terminated()[e] {
        if debug && !t.fell[e] {
            eprintln!(
                "fall: {} env {e} step {step} z {:.3} tilt {:.1}",
                sc.name,
                q[2],
                tilt_deg(q)
            );
        }
        t.fell[e] = true;
        t.since_reset[e] = 0;
        // A push followed by a fall is not survived; a jump that ends in a fall
        // is not an upright landing.
        t.pending_push[e] = None;
        if t.jump_window[e].take().is_some() {
            t.jumps.push((0.0, false));
        }
        return;
    }
    t.since_reset[e] += 1;
    if let Some(at) = t.pending_push[e] {
        if step - at >= run.event_steps - 1 {
            t.pushes[e].0 += 1;
            t.pending_push[e] = None;
        }
    }
    let z = q[2] as f64;
    if debug && sc.kind == Kind::Jump && e.is_multiple_of(k) && t.jump_window[e].is_some() {
        eprintln!(
            "jump env {e} step {step} z {z:.3} vz {:.2} tilt {:.1} {:?}",
            v[2],
            tilt_deg(q),
            env.jump_state(e).phase
        );
    }
    if let Some((at, z0, apex)) = &mut t.jump_window[e] {
        *apex = apex.max(z);
        if step - *at >= (2.0 / dt) as usize {
            let upright = tilt_deg(q) < 30.0;
            t.jumps.push((*apex - *z0, upright));
            t.jump_window[e] = None;
        }
    }
    let trace = &mut t.traces[s][step];
    let inv = 1.0 / k as f64;
    trace[0] += c[0] * inv;
    trace[1] += c[1] * inv;
    trace[2] += c[2] * inv;
    trace[3] += v[0] as f64 * inv;
    trace[4] += v[1] as f64 * inv;
    trace[5] += v[5] as f64 * inv;
    if t.since_reset[e] < run.settle_steps {
        return;
    }
    let nj = env.num_actions();
    let power: f64 = env
        .torques(e)
        .iter()
        .zip(&v[6..6 + nj])
        .map(|(t, w)| (*t as f64 * *w as f64).abs())
        .sum();
    let (vx, vy, wz) = (v[0] as f64, v[1] as f64, v[5] as f64);
    let acc = &mut t.sums[e];
    acc[0] += ((vx - c[0]).powi(2) + (vy - c[1]).powi(2)).sqrt();
    acc[1] += (wz - c[2]).abs();
    acc[2] += (z - c[3]).abs();
    acc[3] += power;
    acc[4] += vx;
    acc[5] += vy;
    acc[6] += wz;
    acc[7] += 1.0;
    if sc.name == "stand" {
        t.stand_heights.push(z);
    }
}

/// Each scenario's means over its environments.
fn scenario_results(run: &Run, t: &Tally, mass: f64) -> Vec<ScenarioResult> {
    let k = run.k;
    let mut results = Vec::new();
    for (s, sc) in run.list.iter().enumerate() {
        let range = s * k..(s + 1) * k;
        let total: [f64; 8] = range.clone().fold([0.0; 8], |mut a, e| {
            for (x, y) in a.iter_mut().zip(t.sums[e]) {
                *x += y;
            }
            a
        });
        let samples = total[7].max(1.0);
        let mean = |i: usize| total[i] / samples;
        let falls = range.clone().filter(|&e| t.fell[e]).count();
        let (survived, given) = range
            .clone()
            .fold((0, 0), |a, e| (a.0 + t.pushes[e].0, a.1 + t.pushes[e].1));
        let power = mean(3);
        let speed = (mean(4).powi(2) + mean(5).powi(2)).sqrt();
        results.push(ScenarioResult {
            name: sc.name.into(),
            command: run.command_of(sc),
            envs: k,
            lin_vel_error: mean(0),
            yaw_rate_error: mean(1),
            height_error: mean(2),
            mean_vx: mean(4),
            mean_vy: mean(5),
            mean_wz: mean(6),
            fall_rate: falls as f64 / k as f64,
            mechanical_power_w: power,
            cost_of_transport: (sc.kind == Kind::Track && sc.command[0] > 0.0 && speed > 0.05)
                .then(|| power / (mass * 9.81 * speed)),
            push_survival: (sc.kind == Kind::Push).then(|| survived as f64 / given.max(1) as f64),
            jump_apex_m: None,
            upright_landings: None,
        });
    }
    results
}

/// The report's means over scenarios (tracking errors over the walking and
/// turning ones), the jumps' apex and landings, and the traces.
fn summarise(run: &Run, t: Tally, mut results: Vec<ScenarioResult>) -> EvalReport {
    let mean_of = |x: &[f64], empty: f64| {
        if x.is_empty() {
            empty
        } else {
            x.iter().sum::<f64>() / x.len() as f64
        }
    };
    let standing = mean_of(&t.stand_heights, run.nominal);
    let apexes: Vec<f64> = t.jumps.iter().map(|j| j.0).collect();
    let jump_apex = mean_of(&apexes, 0.0);
    let upright = if t.jumps.is_empty() {
        0.0
    } else {
        t.jumps.iter().filter(|j| j.1).count() as f64 / t.jumps.len() as f64
    };
    if let Some(r) = results.iter_mut().find(|r| r.name == "jump") {
        r.jump_apex_m = Some(jump_apex);
        r.upright_landings = Some(upright);
    }
    let tracking: Vec<&ScenarioResult> = results
        .iter()
        .filter(|r| {
            ["forward", "backward", "strafe", "turn"]
                .iter()
                .any(|p| r.name.starts_with(p))
        })
        .collect();
    let avg = |f: &dyn Fn(&ScenarioResult) -> f64, rs: &[&ScenarioResult]| {
        rs.iter().map(|r| f(r)).sum::<f64>() / rs.len().max(1) as f64
    };
    let lin = avg(&|r| r.lin_vel_error, &tracking);
    let yaw = avg(&|r| r.yaw_rate_error, &tracking);
    let heights: Vec<&ScenarioResult> = results
        .iter()
        .filter(|r| r.name == "low" || r.name == "high")
        .collect();
    let height_error = avg(&|r| r.height_error, &heights);
    let all: Vec<&ScenarioResult> = results.iter().collect();
    let fall_rate = avg(&|r| r.fall_rate, &all);
    let push_survival = results.iter().find_map(|r| r.push_survival).unwrap_or(0.0);
    let power = avg(&|r| r.mechanical_power_w, &tracking);
    let cots: Vec<f64> = results.iter().filter_map(|r| r.cost_of_transport).collect();
    let cot = cots.iter().sum::<f64>() / cots.len().max(1) as f64;
    let targets = Targets {
        lin_vel_error_max: 0.15,
        yaw_rate_error_max: 0.2,
        fall_rate_max: 0.01,
        push_survival_min: 0.95,
        jump_apex_min_m: 0.15,
        upright_landings_min: 0.9,
    };
    EvalReport {
        checkpoint: String::new(),
        iteration: 0,
        envs_per_scenario: run.k,
        episode_s: EPISODE_S,
        seed: 0,
        standing_height_m: standing,
        lin_vel_error: lin,
        yaw_rate_error: yaw,
        height_error,
        fall_rate,
        push_survival,
        jump_apex_m: jump_apex,
        upright_landings: upright,
        mechanical_power_w: power,
        cost_of_transport: cot,
        targets,
        meets_targets: false,
        scenarios: results,
        skipped_scenarios: Vec::new(),
        trace_interval_s: TRACE_INTERVAL_S,
        velocity_traces: t
            .traces
            .iter()
            .map(|tr| coarse(tr, run.steps(TRACE_INTERVAL_S)))
            .collect(),
        traces: t.traces,
    }
}

/// One target of the issue: the measured value against its bound.
struct Check {
    label: &'static str,
    value: f64,
    bound: f64,
    /// The value must be at most the bound (else at least).
    at_most: bool,
    /// Shown as a percentage.
    percent: bool,
    unit: &'static str,
}

impl Check {
    fn holds(&self) -> bool {
        if self.at_most {
            self.value <= self.bound
        } else {
            self.value >= self.bound
        }
    }
}

impl EvalReport {
    /// The targets, each against what was measured.
    fn checks(&self) -> [Check; 6] {
        let t = &self.targets;
        let check = |label, value, bound, at_most, percent, unit| Check {
            label,
            value,
            bound,
            at_most,
            percent,
            unit,
        };
        [
            check(
                "linear-velocity error",
                self.lin_vel_error,
                t.lin_vel_error_max,
                true,
                false,
                "m/s",
            ),
            check(
                "yaw-rate error",
                self.yaw_rate_error,
                t.yaw_rate_error_max,
                true,
                false,
                "rad/s",
            ),
            check("falls", self.fall_rate, t.fall_rate_max, true, true, ""),
            check(
                "push survival",
                self.push_survival,
                t.push_survival_min,
                false,
                true,
                "",
            ),
            check(
                "jump apex",
                self.jump_apex_m,
                t.jump_apex_min_m,
                false,
                false,
                "m",
            ),
            check(
                "upright landings",
                self.upright_landings,
                t.upright_landings_min,
                false,
                true,
                "",
            ),
        ]
    }

    pub fn table(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "gait eval: {} (iteration {}), {} environments per scenario, {} s episodes, seed {}",
            self.checkpoint, self.iteration, self.envs_per_scenario, self.episode_s, self.seed
        );
        let _ = writeln!(
            s,
            "{:<18} {:>6} {:>6} {:>6} {:>6} {:>8} {:>8} {:>8} {:>7} {:>7} {:>6}",
            "scenario", "vx", "vy", "wz", "h", "v err", "wz err", "h err", "falls", "power", "CoT"
        );
        for r in &self.scenarios {
            let _ = writeln!(
                s,
                "{:<18} {:>6.2} {:>6.2} {:>6.2} {:>6.2} {:>8.3} {:>8.3} {:>8.3} {:>6.1}% {:>6.0}W {:>6}",
                r.name,
                r.mean_vx,
                r.mean_vy,
                r.mean_wz,
                r.command[3],
                r.lin_vel_error,
                r.yaw_rate_error,
                r.height_error,
                r.fall_rate * 100.0,
                r.mechanical_power_w,
                r.cost_of_transport.map_or("–".into(), |c| format!("{c:.2}"))
            );
        }
        if !self.skipped_scenarios.is_empty() {
            let _ = writeln!(
                s,
                "left out (commands outside the trained ranges): {}",
                self.skipped_scenarios.join(", ")
            );
        }
        let _ = writeln!(s);
        for c in self.checks() {
            let (value, bound) = if c.percent {
                (
                    format!("{:.1} %", c.value * 100.0),
                    format!("{} %", c.bound * 100.0),
                )
            } else {
                (
                    format!("{:.3} {}", c.value, c.unit),
                    format!("{} {}", c.bound, c.unit),
                )
            };
            let op = if c.at_most { "≤" } else { "≥" };
            let mark = if c.holds() { "ok" } else { "MISSED" };
            let _ = writeln!(s, "{:<21} {value} (target {op} {bound}) {mark}", c.label);
        }
        let _ = writeln!(s, "height error          {:.3} m", self.height_error);
        let _ = writeln!(
            s,
            "mechanical power      {:.0} W, cost of transport {:.2}",
            self.mechanical_power_w, self.cost_of_transport
        );
        let _ = writeln!(s, "standing height       {:.3} m", self.standing_height_m);
        s
    }
}

/// A PNG of commanded against actual velocity over the episode, one panel
/// per scenario that commands a velocity, the commanded component of each
/// (vx, vy or ωz); means over the scenario's environments.
pub fn velocity_plot(report: &EvalReport) -> anyhow::Result<Vec<u8>> {
    let dt = |n: usize| report.episode_s / n.max(1) as f64;
    let scenarios: Vec<_> = report
        .scenarios
        .iter()
        .zip(&report.traces)
        .map(|(r, trace)| crate::plot::ScenarioTraces {
            name: r.name.clone(),
            command: [r.command[0], r.command[1], r.command[2]],
            dt: dt(trace.len()),
            commanded: trace.clone(),
            actual: vec![("gait".into(), crate::plot::GAIT, trace.clone())],
        })
        .collect();
    crate::plot::velocity_figure(
        &format!(
            "gait eval: commanded and actual velocity, mean of {} environments ({})",
            report.envs_per_scenario, report.checkpoint
        ),
        &scenarios,
    )
}

/// How a policy fares under the training curriculum at one (kind, level).
#[derive(Clone, Debug, Default, Serialize)]
pub struct LevelStats {
    pub episodes: usize,
    pub up: usize,
    pub down: usize,
    /// Episodes that ended in a fall (any move).
    pub falls: usize,
}

#[derive(Clone, Debug, Serialize)]
pub struct KindLevels {
    pub kind: String,
    pub envs: usize,
    /// The mean level of this kind's robots after the last episode.
    pub final_mean_level: f64,
    /// The mean level of the curriculum's stationary distribution under
    /// the measured moves: where this policy's robots would settle.
    pub stationary_mean_level: f64,
    /// Per level, easiest first.
    pub levels: Vec<LevelStats>,
}

#[derive(Clone, Debug, Serialize)]
pub struct LevelsReport {
    pub checkpoint: String,
    pub seed: u64,
    pub envs: usize,
    pub episodes: usize,
    /// The physics, noise and pushes of training, not the nominal task's.
    pub as_trained: bool,
    pub final_mean_level: f64,
    pub stationary_mean_level: f64,
    /// A policy promoted from every episode on every tile: the most the
    /// rule lets any policy hold (6 of 10 levels; see `next_level`).
    pub perfect_mean_level: f64,
    pub kinds: Vec<KindLevels>,
}

impl LevelsReport {
    pub fn table(&self) -> String {
        let mut s = format!(
            "curriculum levels ({} envs, {} episodes each, {}, from levels spread evenly; a perfect policy holds {:.2})\n\
             mean level after the last episode {:.2}, stationary {:.2}\n\
             {:<16} {:>5} {:>6} {:>6}   moves per level, up/down % (falls %)\n",
            self.envs,
            self.episodes,
            if self.as_trained {
                "as trained"
            } else {
                "nominal physics"
            },
            self.perfect_mean_level,
            self.final_mean_level,
            self.stationary_mean_level,
            "kind",
            "envs",
            "final",
            "stat."
        );
        for k in &self.kinds {
            s.push_str(&format!(
                "{:<16} {:>5} {:>6.2} {:>6.2}  ",
                k.kind, k.envs, k.final_mean_level, k.stationary_mean_level
            ));
            for l in &k.levels {
                if l.episodes == 0 {
                    s.push_str("        -     ");
                } else {
                    let pct = |x: usize| 100.0 * x as f64 / l.episodes as f64;
                    s.push_str(&format!(
                        " {:>3.0}/{:<3.0}({:>3.0})",
                        pct(l.up),
                        pct(l.down),
                        pct(l.falls)
                    ));
                }
            }
            s.push('\n');
        }
        s
    }
}

/// The mean of the curriculum's stationary distribution over `levels`
/// levels, where a robot at level l moves up with probability `up[l]` and
/// down with `down[l]`, and one moved up from the top goes to a level drawn
/// uniformly (as `next_level`).
pub fn stationary_mean_level(up: &[f64], down: &[f64]) -> f64 {
    let n = up.len();
    if n == 0 {
        return 0.0;
    }
    let mut p = vec![1.0 / n as f64; n];
    let mut next = vec![0.0; n];
    // Power iteration: the chain is small and mixes in well under this.
    for _ in 0..20_000 {
        next.iter_mut().for_each(|x| *x = 0.0);
        for l in 0..n {
            let (u, d) = (up[l], down[l]);
            let stay = 1.0 - u - d;
            next[l] += p[l] * stay;
            next[l.saturating_sub(1)] += p[l] * d;
            if l + 1 < n {
                next[l + 1] += p[l] * u;
            } else {
                for x in next.iter_mut() {
                    *x += p[l] * u / n as f64;
                }
            }
        }
        std::mem::swap(&mut p, &mut next);
    }
    p.iter().enumerate().map(|(l, x)| l as f64 * x).sum()
}

/// The policy on its training grid under the training curriculum, at the
/// task's nominal physics (or, `as_trained`, with the randomisation, pushes
/// and noise it was trained with) and its random commands, for `episodes`
/// episode lengths: robots start spread evenly over the levels of their
/// column, and every move the curriculum makes is counted per terrain kind
/// and level. It tells which tiles hold a policy back.
pub fn evaluate_levels(
    model: &gait_model::Model,
    checkpoint: &Path,
    envs: usize,
    episodes: usize,
    seed: u64,
    as_trained: bool,
    changes: &TaskChanges,
) -> Result<LevelsReport> {
    let (policy, info) = ActorCritic::load(checkpoint)?;
    let task = recorded_task(info.extra.get("env_config"), checkpoint)?
        .with_context(|| format!("{}: no task recorded", checkpoint.display()))?;
    let mut cfg = changes.apply(if as_trained { task } else { task.nominal() })?;
    if cfg.ground.kind != gait_env::config::GroundKind::Terrain {
        anyhow::bail!(
            "{}: trained on a plane; --levels needs a terrain task (ground.kind = \"terrain\")",
            checkpoint.display()
        );
    }
    cfg.num_envs = envs.max(1);
    cfg.seed = seed;
    cfg.ground.curriculum = true;
    cfg.commands.curriculum = false;
    let n = cfg.num_envs;
    let mut env = LocomotionEnv::new(model, cfg)?;
    if policy.num_obs() != env.obs_dim() {
        anyhow::bail!(
            "{}: the policy reads {} observations, its task gives {}",
            checkpoint.display(),
            policy.num_obs(),
            env.obs_dim()
        );
    }
    env.set_command_scale(1.0);
    let tcfg = env
        .terrain()
        .map(|t| t.config.clone())
        .context("the task has no terrain")?;
    let (levels, columns) = (tcfg.levels, tcfg.columns);
    let mut in_column = vec![0usize; columns];
    for e in 0..n {
        let column = env.tile_of(e).1;
        env.set_tile(e, in_column[column] % levels, column);
        in_column[column] += 1;
    }
    env.reset_all();
    let kinds: Vec<gait_env::terrain::TileKind> = gait_env::terrain::TileKind::ALL
        .into_iter()
        .filter(|k| (0..columns).any(|c| tcfg.kind_of_column(c) == *k))
        .collect();
    let kind_index = |column: usize| {
        kinds
            .iter()
            .position(|k| *k == tcfg.kind_of_column(column))
            .expect("every column's kind is listed")
    };
    let mut stats = vec![vec![LevelStats::default(); levels]; kinds.len()];
    let steps = (episodes as f64 * env.config().episode.length_s / env.config().sim.dt).round();
    let mut tape = Default::default();
    let mut before: Vec<(usize, usize)> = (0..n).map(|e| env.tile_of(e)).collect();
    for _ in 0..steps as usize {
        let actions = act(&policy, &env, &mut tape);
        env.step(&actions)?;
        for (e, was) in before.iter_mut().enumerate() {
            let (term, trunc) = (env.terminated()[e], env.truncated()[e]);
            if term || trunc {
                let s = &mut stats[kind_index(was.1)][was.0];
                s.episodes += 1;
                s.falls += term as usize;
                match env.last_level_move(e) {
                    Some(gait_env::terrain::LevelMove::Up) => s.up += 1,
                    Some(gait_env::terrain::LevelMove::Down) => s.down += 1,
                    _ => {}
                }
            }
            *was = env.tile_of(e);
        }
    }
    let rates = |s: &[LevelStats]| {
        let r = |f: &dyn Fn(&LevelStats) -> usize| -> Vec<f64> {
            s.iter()
                .map(|l| {
                    if l.episodes == 0 {
                        0.0
                    } else {
                        f(l) as f64 / l.episodes as f64
                    }
                })
                .collect()
        };
        (r(&|l| l.up), r(&|l| l.down))
    };
    let mean_of = |es: &mut dyn Iterator<Item = usize>| {
        let (sum, count) = es.fold((0usize, 0usize), |(s, c), l| (s + l, c + 1));
        sum as f64 / count.max(1) as f64
    };
    let kinds_out: Vec<KindLevels> = kinds
        .iter()
        .enumerate()
        .map(|(k, kind)| {
            let (up, down) = rates(&stats[k]);
            let members: Vec<usize> = (0..n)
                .filter(|&e| kind_index(env.tile_of(e).1) == k)
                .collect();
            KindLevels {
                kind: kind.name().to_string(),
                envs: members.len(),
                final_mean_level: mean_of(&mut members.iter().map(|&e| env.tile_of(e).0)),
                stationary_mean_level: stationary_mean_level(&up, &down),
                levels: stats[k].clone(),
            }
        })
        .collect();
    // The whole grid's stationary level: each kind's, weighted by its robots.
    let stationary = kinds_out
        .iter()
        .map(|k| k.stationary_mean_level * k.envs as f64)
        .sum::<f64>()
        / n as f64;
    Ok(LevelsReport {
        checkpoint: checkpoint.display().to_string(),
        seed,
        envs: n,
        episodes,
        as_trained,
        final_mean_level: mean_of(&mut (0..n).map(|e| env.tile_of(e).0)),
        stationary_mean_level: stationary,
        perfect_mean_level: stationary_mean_level(&vec![1.0; levels], &vec![0.0; levels]),
        kinds: kinds_out,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use gait_learner::{Ppo, PpoConfig};
    use std::collections::BTreeMap;

    /// A `--set` that the evaluation would overwrite (pushes, random jumps,
    /// a start noise or tilt limit below its own, the environment count)
    /// is an error naming the key and both values; a randomisation it
    /// keeps, a value above its floor or a no-op is not.
    #[test]
    fn an_eval_refuses_a_change_it_would_drop() {
        let task = EnvConfig::preset("seed").unwrap().nominal();
        assert!(!task.randomization.pushes && task.episode.init_joint_noise < 0.1);
        let check = |o: &str| {
            let changes = TaskChanges {
                file: None,
                overrides: vec![o.to_string()],
            };
            let changed = changes.apply(task.clone()).unwrap();
            let run = eval_config(changed.clone(), 8, 1);
            refuse_dropped_changes(&task, &changed, &run).map(|()| changed)
        };
        for (set, values) in [
            ("randomization.pushes=true", "at false, not at the true set"),
            ("commands.jump_rate=0.37", "at 0.0, not at the 0.37 set"),
            (
                "episode.init_joint_noise=0.05",
                "at 0.1, not at the 0.05 set",
            ),
            ("episode.max_tilt_deg=30", "at 45.0, not at the 30.0 set"),
            ("num_envs=3", "at 8, not at the 3 set"),
        ] {
            let err = check(set).unwrap_err().to_string();
            let key = set.split('=').next().unwrap();
            assert!(
                err.starts_with(&format!("{key}: the evaluation runs it {values}")),
                "{err}"
            );
        }
        let kept = check("randomization.friction.enabled=true").unwrap();
        assert!(kept.randomization.friction.enabled);
        assert!(check("episode.init_joint_noise=0.3").is_ok());
        assert!(check("randomization.pushes=false").is_ok());
    }

    /// On the plane and on the courses, a change to the ground the
    /// evaluation does not read is refused (the plane reads no terrain
    /// settings; the courses are their own terrain, without the curriculum
    /// or the spawn jitter), and a randomisation both keep is run.
    #[test]
    fn an_eval_refuses_a_ground_setting_it_does_not_read() {
        let task = crate::train::TrainConfig::preset("rough")
            .unwrap()
            .env
            .nominal();
        assert_eq!(task.ground.kind, gait_env::config::GroundKind::Terrain);
        assert!(task.ground.spawn_jitter > 0.0);
        let changed = |o: &str| {
            let changes = TaskChanges {
                file: None,
                overrides: vec![o.to_string()],
            };
            changes.apply(task.clone()).unwrap()
        };
        let on_plane = |o: &str| {
            let changed = changed(o);
            let run = flat_config(&task, changed.clone(), 8, 1);
            refuse_dropped_changes(&task, &changed, &run)
        };
        let on_courses = |o: &str| {
            let changed = changed(o);
            let (run, _) = course_config(changed.clone(), 8, 1);
            refuse_dropped_changes(&task, &changed, &run)
        };
        let step_width = task.ground.terrain.step_width;
        let set = format!("ground.terrain.step_width={}", step_width + 0.1);
        for (path, err) in [("plane", on_plane(&set)), ("courses", on_courses(&set))] {
            let err = err.expect_err(path).to_string();
            assert!(
                err.starts_with("ground.terrain.step_width: the evaluation runs it at"),
                "{path}: {err}"
            );
        }
        let err = on_courses("ground.spawn_jitter=0.5")
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with(
                "ground.spawn_jitter: the evaluation runs it at 0.0, not at the 0.5 set"
            ),
            "{err}"
        );
        // The flat scenarios run on the plane anyway; the courses never do.
        assert!(on_plane("ground.kind=\"plane\"").is_ok());
        let err = on_courses("ground.kind=\"plane\"").unwrap_err().to_string();
        assert!(err.contains("ground.kind"), "{err}");
        // Unchanged ground: nothing to refuse on either.
        assert!(on_plane("randomization.friction.enabled=true").is_ok());
        assert!(on_courses("randomization.friction.enabled=true").is_ok());
        // The plane keeps the trained terrain settings; the courses their own.
        let (courses, terrain) = course_config(task.clone(), 8, 1);
        assert_eq!(courses.ground.terrain, terrain.config);
        assert!(!courses.ground.curriculum && courses.ground.spawn_jitter == 0.0);
        assert_eq!(
            flat_config(&task, task.clone(), 8, 1).ground.terrain,
            task.ground.terrain
        );
    }

    /// `gait play --checkpoint` runs the task the checkpoint records (the
    /// `cpu` preset's armature 0.01, not the seed's 0.1).
    #[test]
    fn a_checkpoint_gives_back_the_task_it_was_trained_on() {
        let dir = std::env::temp_dir().join(format!("gait-trained-task-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let ppo = Ppo::new(48, 12, 4, PpoConfig::preset("seed").unwrap());
        let mut task = EnvConfig::preset("seed").unwrap();
        task.sim.armature = 0.01;
        let with = dir.join("with.safetensors");
        let extra = BTreeMap::from([("env_config".to_string(), task.to_toml())]);
        ppo.save_checkpoint(&with, 3, &extra).unwrap();
        let read = trained_task(&with).unwrap().expect("a recorded task");
        assert_eq!(read.sim.armature, 0.01);
        assert_eq!(read, task);
        let without = dir.join("without.safetensors");
        ppo.save_checkpoint(&without, 3, &BTreeMap::new()).unwrap();
        assert!(trained_task(&without).unwrap().is_none());
        let bad = dir.join("bad.safetensors");
        let extra = BTreeMap::from([("env_config".to_string(), "sim = 3".to_string())]);
        ppo.save_checkpoint(&bad, 3, &extra).unwrap();
        let err = format!("{:#}", trained_task(&bad).unwrap_err());
        assert!(
            err.contains("bad.safetensors") && err.contains("env_config"),
            "{err}"
        );
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_turned_start_walks_along_the_course_and_holds_its_heading() {
        use std::f64::consts::PI;
        for deg in [0.0f64, 37.0, 90.0, -90.0, 180.0] {
            let h = deg.to_radians();
            let q = turned_about_z(&[0.0, 0.0, 0.0, 1.0], h);
            let yaw = base_yaw(&[[0.0; 3].as_slice(), &q].concat());
            let wrapped = (yaw - h + PI).rem_euclid(2.0 * PI) - PI;
            assert!(wrapped.abs() < 1e-6, "{deg}°: yaw {}°", yaw.to_degrees());
            // The base-frame command, turned into the world by the yaw:
            // 0.6 m/s along +x, nothing across.
            let c = course_command(0.6, h, 0.3);
            let (s, co) = yaw.sin_cos();
            let world = [co * c[0] - s * c[1], s * c[0] + co * c[1]];
            assert!(
                (world[0] - 0.6).abs() < 1e-6 && world[1].abs() < 1e-6,
                "{deg}°: {world:?}"
            );
            assert_eq!((c[2], c[3]), (0.0, 0.3));
            assert!(heading_hold(h, yaw).abs() < 1e-6);
        }
        // A turn already under way: a base tilted 10° about x and then
        // turned 90° still faces 90°.
        let (s, c) = (5.0f64.to_radians().sin(), 5.0f64.to_radians().cos());
        let tilted = turned_about_z(&[s as f32, 0.0, 0.0, c as f32], PI / 2.0);
        assert!((base_yaw(&[[0.0; 3].as_slice(), &tilted].concat()) - PI / 2.0).abs() < 1e-6);
        // The shorter way round, clipped: from −179° to 179° is 2° clockwise.
        let w = heading_hold(179f64.to_radians(), -179f64.to_radians());
        assert!((w + 2f64.to_radians()).abs() < 1e-9, "{w}");
        assert_eq!(heading_hold(PI / 2.0, -PI / 4.0), 1.0);
        assert_eq!(heading_hold(-PI / 2.0, PI / 4.0), -1.0);
    }

    #[test]
    fn a_start_along_the_course_keeps_the_base_over_the_ground() {
        // One robot on each course, moved 1.45 m along: on 15 cm stairs
        // down (course 4) its base is then 0.45 m past the first edge.
        // The ground under the base (the mean of the heights at it and
        // 0.15 m to either side and ahead and behind) was the landing's
        // 1.5 m, and is now (4 × 1.2 + 1.05) / 5 = 1.17 m: the second
        // tread, 2 × 0.15 below the landing, and 0.6 m in the third.
        let n = COURSES.len();
        let (cfg, terrain) = course_config(EnvConfig::preset("seed").unwrap(), n, 1);
        let go2 = gait_model::builtin::go2();
        let mut env = LocomotionEnv::with_terrain(&go2, cfg, Some(terrain)).unwrap();
        for e in 0..n {
            env.set_tile(e, 0, e);
        }
        env.reset_all();
        let before: Vec<[f32; 3]> = (0..n)
            .map(|e| env.state(e).0[..3].try_into().unwrap())
            .collect();
        let over: Vec<f64> = (0..n)
            .map(|e| before[e][2] as f64 - env.ground_height(e))
            .collect();
        move_along_courses(&mut env, 1.45);
        for e in 0..n {
            let q = env.state(e).0;
            assert!((q[0] - before[e][0] - 1.45).abs() < 1e-5 && q[1] == before[e][1]);
            let kept = q[2] as f64 - env.ground_height(e);
            assert!(
                (kept - over[e]).abs() < 1e-5,
                "{}: {kept} m over the ground, was {}",
                COURSES[e].0,
                over[e]
            );
        }
        assert_eq!(COURSES[4].1, Course::StairsDown(0.15));
        let drop = before[4][2] - env.state(4).0[2];
        assert!(
            (drop as f64 - (1.5 - 1.17)).abs() < 1e-4,
            "dropped {drop} m"
        );
        // The flat course's base stays where it was.
        assert!((env.state(0).0[2] - before[0][2]).abs() < 1e-6);
    }

    #[test]
    fn course_starts_spread_evenly_across_the_centre_line() {
        // Four robots over ±1 m: the middles of four 0.5 m parts.
        let four: Vec<f64> = (0..4).map(|i| lateral_offset(i, 4, 1.0)).collect();
        assert_eq!(four, [-0.75, -0.25, 0.25, 0.75]);
        assert_eq!(lateral_offset(0, 1, 1.0), 0.0);
        assert_eq!(lateral_offset(3, 8, 0.0), 0.0);
    }

    #[test]
    fn the_stationary_level_of_the_curriculum_matches_hand_derived_chains() {
        // Promoted from every episode: from a uniform draw r a robot climbs
        // r..=9, so level l is visited with weight l + 1:
        // Σ l(l + 1) / Σ (l + 1) = 330 / 55 = 6.
        let perfect = stationary_mean_level(&[1.0; 10], &[0.0; 10]);
        assert!((perfect - 6.0).abs() < 1e-9, "{perfect}");
        // Staying some episodes stretches every level's time alike.
        let slow = stationary_mean_level(&[0.3; 10], &[0.0; 10]);
        assert!((slow - 6.0).abs() < 1e-6, "{slow}");
        // Two levels, up from 0 at 1/2, down from 1 at 1/4 (and never up
        // past the top): π0 / 2 = π1 / 4, so π1 = 2/3.
        let two = stationary_mean_level(&[0.5, 0.0], &[0.0, 0.25]);
        assert!((two - 2.0 / 3.0).abs() < 1e-9, "{two}");
        // Never promoted past level 2 of 10 but never demoted: stuck at 2.
        let mut up = [1.0; 10];
        up[2] = 0.0;
        let stuck = stationary_mean_level(&up, &[0.0; 10]);
        assert!((stuck - 2.0).abs() < 1e-9, "{stuck}");
    }

    /// The counts agree with where the robots end up: a policy that has
    /// learned nothing walks nowhere, so it is never promoted, and every
    /// demotion above level 0 lowers a level by one.
    #[test]
    fn the_curriculum_report_adds_up_to_the_levels_the_robots_end_on() {
        let dir = std::env::temp_dir().join(format!("gait-levels-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut task = EnvConfig::preset("seed").unwrap();
        task.ground.kind = gait_env::config::GroundKind::Terrain;
        task.ground.terrain.columns = 2;
        task.ground.terrain.levels = 5;
        task.episode.length_s = 1.0;
        // Commanded at least 1 m/s ahead: 1 m in an episode, so a robot
        // that covers less than half of it is demoted.
        task.commands.vx = [1.0, 2.0];
        let model = gait_model::builtin::go2();
        let envs = 20;
        let obs = LocomotionEnv::new(
            &model,
            EnvConfig {
                num_envs: 2,
                ..task.clone()
            },
        )
        .unwrap()
        .obs_dim();
        let ppo = Ppo::new(obs, 12, 4, PpoConfig::preset("seed").unwrap());
        let path = dir.join("levels.safetensors");
        let extra = BTreeMap::from([("env_config".to_string(), task.to_toml())]);
        ppo.save_checkpoint(&path, 0, &extra).unwrap();
        let r = evaluate_levels(&model, &path, envs, 3, 5, false, &TaskChanges::default()).unwrap();
        // Spread evenly: each column's ten robots on levels 0..4 twice.
        let start_mean = 2.0;
        let (mut episodes, mut up, mut lowered) = (0, 0, 0);
        for k in &r.kinds {
            for (l, s) in k.levels.iter().enumerate() {
                episodes += s.episodes;
                up += s.up;
                if l > 0 {
                    lowered += s.down;
                }
            }
        }
        assert!(episodes >= 2 * envs, "{episodes} episodes");
        assert_eq!(up, 0, "an untrained policy was promoted");
        assert!(lowered > 0, "nothing was demoted");
        let want = start_mean - lowered as f64 / envs as f64;
        assert!(
            (r.final_mean_level - want).abs() < 1e-12,
            "{} against {want}",
            r.final_mean_level
        );
        assert!(r.stationary_mean_level < 0.5, "{}", r.stationary_mean_level);
        assert!((r.perfect_mean_level - 40.0 / 15.0).abs() < 1e-9);
        std::fs::remove_dir_all(&dir).ok();
    }
}
