//! `gait train`: the locomotion task and the PPO learner in one loop, as
//! rsl_rl's `OnPolicyRunner` runs them, with a run folder that holds the
//! resolved config, checkpoints, TensorBoard events and `metrics.csv`.

use std::collections::{BTreeMap, VecDeque};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use gait_env::robot::CommandRanges;
use gait_env::{EnvConfig, LocomotionEnv, RobotConfig, TERMS};
use gait_learner::{CriticInputs, IterationRecord, Ppo, PpoConfig, TrainingLog};
use gait_model::Model;
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};

/// Everything a training run is: the task, the learner, and the loop.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    pub run: RunConfig,
    pub env: EnvConfig,
    pub ppo: PpoConfig,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    /// Learning iterations in all (a resumed run goes on to this number).
    pub iterations: u64,
    /// A checkpoint every this many iterations (and at the end).
    pub save_interval: u64,
    /// The console block every this many iterations (the progress bar always).
    pub print_interval: u64,
    /// Training stages, in order: each changes the task from an iteration on.
    pub stages: Vec<Stage>,
    /// An upper bound on the policy's action noise, `[from, to]`: `from`
    /// until `max_std_start`, falling linearly to `to` at
    /// `max_std_iterations`, then held (absent: none, as in rsl_rl). The
    /// std is one learned vector for every state, and jump rewards pull it
    /// up while walking needs it to fall.
    pub max_std: Option<[f64; 2]>,
    /// Left out of a written config when 0, so that configs from before it
    /// (the committed policies') read and compare the same.
    #[serde(skip_serializing_if = "is_zero")]
    pub max_std_start: u64,
    pub max_std_iterations: u64,
}

/// A training stage: from `from_iteration` on, the settings in `env` (a
/// table laid out as `[env]`) lie over the run's `[env]` and over every
/// earlier stage's. Only the task may change: commands, rewards, jumps,
/// episodes, randomisation (see `LocomotionEnv::set_task`).
///
/// ```toml
/// [[run.stages]]
/// name = "jumps"
/// from_iteration = 600
/// [run.stages.env.commands]
/// jump_rate = 0.25
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stage {
    pub name: String,
    pub from_iteration: u64,
    pub env: toml::Table,
}

impl Stage {
    /// A built-in stage that changes `base` into `to`: the settings of
    /// `[env]` that differ, each alone (so that a preset built on another
    /// can change the same tables' other settings).
    fn from_env(name: &str, from_iteration: u64, to: &EnvConfig, base: &EnvConfig) -> Self {
        fn changed(to: toml::Table, base: &toml::Table) -> toml::Table {
            to.into_iter()
                .filter_map(|(k, v)| match (v, base.get(&k)) {
                    (toml::Value::Table(t), Some(toml::Value::Table(b))) => {
                        let inner = changed(t, b);
                        (!inner.is_empty()).then_some((k, toml::Value::Table(inner)))
                    }
                    (v, b) => (b != Some(&v)).then_some((k, v)),
                })
                .collect()
        }
        let env = changed(
            toml::Table::try_from(to).expect("a config is TOML"),
            &toml::Table::try_from(base).expect("a config is TOML"),
        );
        Self {
            name: name.into(),
            from_iteration,
            env,
        }
    }

    /// A built-in stage that sets the velocity command ranges.
    fn commands(name: &str, from_iteration: u64, ranges: &CommandRanges) -> Self {
        let range = |r: [f64; 2]| toml::Value::Array(r.map(toml::Value::Float).to_vec());
        let mut commands = toml::Table::new();
        commands.insert("vx".into(), range(ranges.vx));
        commands.insert("vy".into(), range(ranges.vy));
        commands.insert("wz".into(), range(ranges.wz));
        let mut env = toml::Table::new();
        env.insert("commands".into(), toml::Value::Table(commands));
        Self {
            name: name.into(),
            from_iteration,
            env,
        }
    }

    /// A built-in stage; `settings` is TOML in `[env]`'s layout (dotted keys).
    fn new(name: &str, from_iteration: u64, settings: &str) -> Self {
        Self {
            name: name.into(),
            from_iteration,
            env: toml::from_str(settings).expect("built-in stage settings are TOML"),
        }
    }
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            iterations: 1500,
            save_interval: 100,
            print_interval: 1,
            stages: Vec::new(),
            max_std: None,
            max_std_start: 0,
            max_std_iterations: 0,
        }
    }
}

pub const PRESETS: [&str; 9] = [
    "cpu", "cpu-walk", "seed", "tiny", "walk", "rough", "a1", "anymal-b", "b1",
];

/// The robot a robot's own preset trains (when no `--robot` is given).
pub fn preset_robot(preset: &str) -> Option<&'static str> {
    match preset {
        "a1" => Some("a1"),
        "anymal-b" => Some("anymal_b"),
        "b1" => Some("b1"),
        _ => None,
    }
}

fn is_zero(x: &u64) -> bool {
    *x == 0
}

impl RunConfig {
    /// The bound on the action noise at `iteration` (0-based), if any.
    pub fn std_cap_at(&self, iteration: u64) -> Option<f64> {
        let [from, to] = self.max_std?;
        let (start, end) = (self.max_std_start, self.max_std_iterations);
        let t = if iteration >= end {
            1.0
        } else if iteration <= start {
            0.0
        } else {
            (iteration - start) as f64 / (end - start) as f64
        };
        Some(from + (to - from) * t)
    }
}

impl TrainConfig {
    /// `seed`: SPEC exactly (4096 environments × 50 steps, 1500 iterations,
    /// 512-256-128, the seed's rewards). `cpu` (the default): walking,
    /// turning and jumping in 30 minutes on a 2-core CPU. `cpu-walk`: what
    /// reaches the walking targets soonest, without jumps. `tiny`: a few
    /// seconds of everything, for smoke tests. On the Go2.
    pub fn preset(name: &str) -> Result<Self> {
        Self::preset_for(name, &RobotConfig::go2())
    }

    /// A preset on a robot (`--robot`): the robot file's gains, action
    /// scale and command ranges, except that `seed` (and `cpu-walk` and
    /// `tiny`, built on it) drive it with SPEC's Kp 20, Kd 0.5 and scale 0.25.
    pub fn preset_for(name: &str, robot: &RobotConfig) -> Result<Self> {
        Ok(match name {
            "seed" => Self::seed_preset(robot)?,
            "cpu" => Self::cpu_preset(robot, Damping::Widened)?,
            "cpu-walk" => Self::cpu_walk_preset(robot)?,
            "tiny" => Self::tiny_preset(robot)?,
            "walk" | "a1" | "b1" => Self::walk_preset(robot, Damping::Widened)?,
            "rough" => Self::rough_preset(robot)?,
            "anymal-b" => {
                // 700 iterations: the ANYmal's many collision shapes make
                // its steps the dearest (2.5 s an iteration by 400 on two
                // cores), and it meets the walking targets by then.
                let mut c = Self::walk_preset(robot, Damping::Widened)?;
                c.run.iterations = 700;
                c
            }
            other => bail!(
                "unknown training preset '{other}' (built in: {})",
                PRESETS.join(", ")
            ),
        })
    }

    /// SPEC exactly.
    fn seed_preset(robot: &RobotConfig) -> Result<Self> {
        let mut env = EnvConfig::preset("seed")?.with_robot(robot.clone());
        gait_env::config::spec_actuation(&mut env.robot);
        Ok(Self {
            run: RunConfig::default(),
            env,
            ppo: PpoConfig::preset("seed").expect("built in"),
        })
    }

    /// The default: `cpu-walk` with a smaller network, an asymmetric critic,
    /// a history frame, jumps and training for transfer (meeting the joint
    /// damping as `damping` says).
    fn cpu_preset(robot: &RobotConfig, damping: Damping) -> Result<Self> {
        let mut c = Self::cpu_walk_preset(robot)?;
        // Half the network width: 128-64-32 for the actor and the
        // critic. Learning is three quarters of an iteration on two
        // cores, and this halves it (1.0 s instead of 2.0 s for
        // 49,152 samples), so that the ~950 iterations that walking
        // and jumping together need fit in 30 minutes. Walking,
        // turning and jumping all fit in it (see the README's run).
        c.ppo.actor_hidden = vec![128, 64, 32];
        c.ppo.critic_hidden = vec![128, 64, 32];
        // An asymmetric critic: the value function also reads the
        // privileged observation (true base velocity and height,
        // contacts, and the episode's randomised physics), which the
        // policy must act without.
        c.env.observation.privileged = true;
        // One history frame: the policy sees how its joints answered
        // the target it last applied, so it can tell a damped
        // actuator from a free one instead of learning one
        // compromise for damping 0–2.5 (t5 overshot gait's undamped
        // joints by half and undershot Menagerie's damping of 2).
        c.env.observation.history_steps = 1;
        c.learn_jumps();
        // The seed's narrower tracking kernel exp(−e²/σ²) from
        // iteration 500, once every gait is found: with Genesis' wide
        // one to the end, a run overshot 1.0 and 1.5 m/s forward
        // commands (1.34 and 1.75 m/s at iteration 950: the wide
        // kernel still paid 63 % for 0.34 m/s off, the seed's 16 %).
        c.run.stages.push(Stage::new(
            "seed kernel",
            500,
            "rewards.kernel = \"sigma_squared\"",
        ));
        c.train_for_transfer(robot, damping);
        // 950 iterations: 1,567 s (26 min) for the README's run, 1,836 s
        // for one before it; this machine's speed drifts by a third
        // from hour to hour (1.4–2.2 s an iteration).
        c.run.iterations = 950;
        Ok(c)
    }

    /// Jumps from iteration 100, with reworked jump rewards and a falling
    /// bound on the action noise.
    fn learn_jumps(&mut self) {
        let c = self;
        // Jumps from iteration 100, while the policy still explores
        // widely (std 0.72 there in the README's run): a hop needs joint targets about 1 rad
        // from the pose (Kp 20), eight standard deviations of a
        // trained walking policy's noise, and stages that added jumps
        // to a walking policy (from iteration 450 or 760, for 100–350
        // iterations) never got past 0.06 m. Jumps from iteration 0
        // cost the forward gait: a run so (otherwise the same) walked
        // backward, sideways and turned, but reached 0.18 m/s for a
        // 1.0 m/s forward command after 1000 iterations; the first
        // 100 iterations without jumps find a forward gait first.
        // The seed's per-second height kernel is off: it paid standing
        // tall through the take-off, which those stages learned
        // instead of hopping. What pays instead:
        // - the upward velocity, only below the commanded apex (its
        //   integral is the rise to the apex);
        // - a bonus once per jump for the highest point reached;
        // - a bonus once per jump for the push: the fastest upward
        //   speed over the speed a ballistic rise to the apex needs
        //   (weight 8; the README's t13). It grows smoothly from a
        //   stretch of the legs to a jump, which the apex bonus alone
        //   did not reward enough: without it the robot rose 6 cm (t7),
        //   with weight 20 it rose 10 cm and stopped walking (t12);
        // - one jump every 10 s, so walking keeps most of the time;
        // - 40° of tilt while jumping and for 1 s after.
        // The weights are small on purpose: at 60/15/3 (velocity,
        // apex, landing) the robot jumped 0.63 m and stopped walking
        // (lin error 0.72 m/s at iteration 250).
        c.run
            .stages
            .insert(0, Stage::new("jumps", 100, "commands.jump_rate = 0.1"));
        c.env.jump.height_weight = 0.0;
        c.env.jump.velocity_weight = 10.0;
        c.env.jump.velocity_to_apex = true;
        c.env.jump.apex_weight = 10.0;
        c.env.jump.apex_sigma = 0.1;
        c.env.jump.takeoff_speed_weight = 8.0;
        c.env.jump.landing_weight = 1.0;
        c.env.episode.jump_max_tilt_deg = 40.0;
        c.env.episode.jump_recovery_s = 1.0;
        // The action noise is one learned vector for every state, and
        // the jump rewards pull it up (a run with jumps went from std
        // 0.88 to 1.45 and forgot how to walk) while walking needs it
        // to fall (1.0 → 0.59 by iteration 400 without jumps): a
        // bound falling over 400 iterations (from 1.0 to 0.5 at Kp 20
        // and scale 0.25; from 0.3 to 0.15 here, see below).
        c.run.max_std = Some([0.3, 0.15]);
        c.run.max_std_iterations = 400;
    }

    /// Training for transfer: stiffer PD, a smaller action noise, and the
    /// randomisation in stages once a gait is found.
    fn train_for_transfer(&mut self, robot: &RobotConfig, damping: Damping) {
        let c = self;
        // Training for transfer: a policy must walk on actuators and
        // ground it never saw exactly. Without this the policy
        // learned gait's undamped joints and stood still on MuJoCo
        // Menagerie's Go2 (damping 2, friction loss 0.2; 0.04 m/s for
        // a 1.0 m/s command). Every range covers Menagerie's value
        // with margin (the README's transfer table).
        // The robot file's gains and action scale, not SPEC's: for the
        // Go2, stiffer joints and a wider action, Kp 35 and scale 0.5
        // (MuJoCo Playground's Go2 joystick), not SPEC's 20 and 0.25.
        // Menagerie's joint damping of 2 N·m·s/rad against Kp 20 lags a
        // leg by (2 + 0.5) / 20 = 0.125 s, half a trot's step, and a
        // swing at 8 rad/s spends 16 of the thigh's 23.7 N·m on it: a
        // run at Kp 20 that met damping up to 2.5 (from iteration
        // 400) stopped walking forward in gait too (0.18 m/s for a
        // 1.0 m/s command at iteration 450) and stood in MuJoCo. At
        // Kp 35 the lag is 0.07 s, and half an action unit moves a
        // target as far as a whole one did. The deploy contract
        // carries the gains and the scale.
        c.env.robot.actuators = robot.actuators.clone();
        c.env.robot.action_scale = robot.action_scale;
        // The same torque noise as at Kp 20 and scale 0.25 (std 1.0
        // there: 5 N·m): std 0.3, its bound falling to 0.15. With
        // std 1.0 here (17.5 N·m of noise) a run learned to walk by
        // shaking: it tracked in training and stood frozen under
        // its mean action (iteration 250: 0.00 m/s for every command).
        c.ppo.init_noise_std = 0.3;
        // A gait first, then the randomisation, in stages: runs with
        // it from the start never walked forward (0.0 m/s for every
        // forward command at iteration 350, backward and turns
        // learned), the same failure as jumps from the start had. The
        // first 200 iterations are the untransferred preset's, which
        // walks forward by iteration 200; then every randomisation
        // but the pushes (and, on free joints, damping's full range);
        // then the pushes.
        damping.set_nominal(&mut c.env);
        c.run.stages.push(Stage::from_env(
            "randomisation",
            200,
            &{
                let mut env = c.env.clone();
                transfer_randomisation(&mut env);
                damping.set_first_ranges(&mut env);
                env.randomization.pushes = false;
                env
            },
            &c.env,
        ));
        c.run.stages.extend(damping.later_stages());
        c.run.stages.sort_by_key(|s| s.from_iteration);
    }

    /// `walk`, for any robot (and the presets named after the robots it
    /// trains: `a1`, `anymal-b`, `b1`): the default's training (the
    /// asymmetric critic, a history frame, the transfer randomisation in
    /// stages, the seed's kernel from iteration 500) on the robot file's
    /// gains, without jumps (their apex range is the Go2's).
    fn walk_preset(robot: &RobotConfig, damping: Damping) -> Result<Self> {
        let mut c = Self::cpu_preset(robot, damping)?;
        c.run.stages.retain(|s| s.name != "jumps");
        c.env.commands.jump_rate = 0.0;
        // legged_gym's torque weight, a tenth of SPEC's: Σ τ² grows with
        // the robot (a B1 holding 40 N·m in each joint: 19,000 N²·m², 1.9
        // a second at SPEC's 1e-4, more than the whole tracking reward).
        c.env.rewards.torque = -1e-5;
        Ok(c)
    }

    /// `walk` on legged_gym's terrain (`ground.terrain`: slopes, rough
    /// slopes, stairs up and down, obstacles; 10 levels) with its
    /// curriculum, and the height scan to the policy and the critic.
    fn rough_preset(robot: &RobotConfig) -> Result<Self> {
        let mut c = Self::walk_preset(robot, Damping::Throughout)?;
        c.env.ground.kind = gait_env::config::GroundKind::Terrain;
        c.env.observation.height_scan = gait_env::config::ScanUse::Both;
        // On a 25° slope the base pitches 25°: a fall is the base or a
        // thigh on the ground (the robot file's), not a tilt past 10°.
        c.env.episode.max_tilt_deg = 60.0;
        // Level ground is not the goal there (legged_gym's rough tasks
        // drop the flat-orientation penalty).
        c.env.rewards.orientation = 0.0;
        // The walk preset's 4 s between commands and no air-time reward.
        // Two runs that changed them stood still by iteration 400 (where
        // this recipe walked at 0.86 m/s by 250): legged_gym's 10 s
        // commands (which walk a robot 10 m, off its tile into harder
        // ones, before it can walk), and with them its air-time reward
        // (1.0 for steps past 0.5 s: this Go2's trot swings faster, so
        // every step cost reward).
        // Randomisation, pushes and the narrow kernel 300 iterations later
        // than on the plane, so that they do not meet a gait still forming:
        // on terrain the deterministic policy stands still in `gait eval`
        // until well after the full commands begin at 150 (one run walked
        // from 200; three others still stood at 300–450).
        for stage in c.run.stages.iter_mut().filter(|s| s.from_iteration >= 200) {
            stage.from_iteration += 300;
        }
        // The command curriculum (ranges from 30 % of their size, widened
        // as the robots track them): the one run with it (rough7) walked
        // by 250 and reached terrain level 3.1 by 460; four without it
        // (rough3–6) stood still in eval at 250–850.
        c.env.commands.curriculum = true;
        // The base's velocity in the policy's observation, as legged_gym's
        // and Isaac Lab's rough policies read it (on the robot it comes
        // from the state estimator). Without it the policy cannot tell the
        // joint damping it meets (0–2.5 in training) and learns one gait
        // for the middle: rough7 overshot 1.8× at the nominal 0 and
        // undershot at 2.5. With it rough8 tracked 0.5 m/s at 0.53 (flat
        // error 0.141 m/s against 0.557) and crossed 10 cm stairs up every
        // time (rough7: 3 %).
        c.env.observation.base_lin_vel = true;
        // The action noise's bound held at 0.3 until 1,200, then falling
        // to 0.15 by the end (the walk preset's falls to 0.15 by 400,
        // before any terrain is learned). Held at 0.3 throughout (rough12)
        // the curriculum reached level 5.1 by 610 and 4.96 at 1,500
        // (rough8, the falling bound: 3.69), but the mean action's
        // courses swung from checkpoint to checkpoint (10 cm stairs up
        // 3–100 %, the 20° slope 0–100 %). Resumed from 1,200 with the
        // bound falling (rough12b), every course but 15 cm stairs up was
        // crossed every time at 1,500.
        c.run.max_std = Some([0.3, 0.15]);
        c.run.max_std_start = 1200;
        // The trot reward (one diagonal pair of feet down, the other in the
        // air). Without it every rough run bounded, front feet together
        // and hind feet together, and its hind pair stalled at the first
        // 15 cm riser (0 % of 15 cm stairs up in every run); rough13, this
        // preset, trotted and climbed them (README). A penalty on the
        // diagonal feet's contacts differing instead stood still (level
        // 0.003 at iteration 250): standing never pays it.
        c.env.rewards.trot = 0.5;
        c.run.max_std_iterations = 1500;
        c.run.iterations = 1500;
        Ok(c)
    }

    /// Walking and turning only, with a bigger network.
    fn cpu_walk_preset(robot: &RobotConfig) -> Result<Self> {
        let mut c = Self::seed_preset(robot)?;
        // Joint armature 0.01 kg·m² (MuJoCo Menagerie's Go2, near the
        // real motors' reflected inertia) instead of Genesis' 0.1: with
        // 0.1 and Kp 20 the legs answer the policy too slowly to find a
        // gait (runs with 0.1 stood still for 100+ iterations; with 0.01
        // the same settings walked at 0.5 m/s within 90).
        c.env.sim.armature = 0.01;
        // Genesis' wider tracking kernel exp(−e²/σ): a gradient toward
        // the command from the first iterations.
        c.env.rewards.kernel = gait_env::rewards::KernelForm::Sigma;
        // Fewer, shorter rollouts and a smaller network: on two cores
        // learning costs more than simulating, so the sample budget goes
        // to more iterations rather than bigger batches. rsl_rl's
        // adaptive learning rate (as Genesis' Go2 example) with 4
        // mini-batches takes bigger steps per sample than one 204,800
        // sample batch at a fixed 3e-4.
        c.env.num_envs = 2048;
        c.ppo.steps_per_env = 24;
        c.ppo.actor_hidden = vec![256, 128, 64];
        c.ppo.critic_hidden = vec![256, 128, 64];
        c.ppo.learning_rate = 1e-3;
        c.ppo.schedule = gait_learner::ppo::Schedule::Adaptive;
        c.ppo.num_mini_batches = 4;
        c.ppo.num_learning_epochs = 5;
        c.ppo.value_loss_coef = 1.0;
        // Half rsl_rl's entropy bonus: with the full 0.01 the action
        // noise grew instead of shrinking in the first runs.
        c.ppo.entropy_coef = 0.005;
        // The mirror loss (rsl_rl's symmetry extension): what the
        // policy learns on one side it learns on the other. Without
        // it, runs turned left at 1.0 rad/s and right at 0.5–0.6. On
        // every fourth mini-batch step: on every step learning took
        // 2.1–2.4 s an iteration instead of 1.4–1.7 s.
        c.ppo.symmetry_coef = 0.5;
        c.ppo.symmetry_share = 0.25;
        // Walking first, in two stages:
        // 1. commands at half range: with the full range from the
        //    start, commands the robot cannot yet reach (1.5 m/s) earn
        //    nothing and teach nothing, and forward walking came last,
        //    after 400+ iterations;
        let full = robot.commands;
        let half = |r: [f64; 2]| r.map(|x| x / 2.0);
        c.env.commands.vx = half(full.vx);
        c.env.commands.vy = half(full.vy);
        c.env.commands.wz = half(full.wz);
        // 2. the robot's full command ranges.
        c.run.stages = vec![Stage::commands("full commands", 150, &full)];
        // No jumps (see `cpu`).
        c.env.commands.jump_rate = 0.0;
        // About 27 minutes on a 2-core machine (~2.1 s an iteration).
        c.run.iterations = 760;
        c.run.save_interval = 50;
        c.run.print_interval = 10;
        Ok(c)
    }

    /// A smoke test.
    fn tiny_preset(robot: &RobotConfig) -> Result<Self> {
        let mut c = Self::seed_preset(robot)?;
        c.env.num_envs = 16;
        c.ppo.steps_per_env = 8;
        c.ppo.actor_hidden = vec![32, 32];
        c.ppo.critic_hidden = vec![32, 32];
        c.ppo.num_mini_batches = 2;
        c.ppo.num_learning_epochs = 2;
        c.run.iterations = 4;
        c.run.save_interval = 2;
        c.run.print_interval = 1;
        Ok(c)
    }

    /// The configuration of the run in `run_dir` (its `config.toml`, which
    /// `--resume` follows), with its end moved to `iterations` when given.
    pub fn of_run(run_dir: &Path, iterations: Option<u64>) -> Result<Self> {
        let path = run_dir.join("config.toml");
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        let mut cfg: TrainConfig = toml::from_str(&text)
            .with_context(|| format!("{} is not a training config", path.display()))?;
        cfg.check_stages()
            .with_context(|| format!("in {}", path.display()))?;
        if let Some(k) = iterations {
            cfg.run.iterations = k;
        }
        Ok(cfg)
    }

    /// The preset, a TOML file over it (sections `[run]`, `[env]`, `[ppo]`),
    /// then `key.path=value` overrides.
    pub fn load(
        preset: &str,
        robot: &RobotConfig,
        file: Option<&Path>,
        overrides: &[String],
    ) -> Result<Self> {
        let base = Self::preset_for(preset, robot)?;
        let text = match file {
            Some(path) => Some(
                std::fs::read_to_string(path)
                    .with_context(|| format!("cannot read {}", path.display()))?,
            ),
            None => None,
        };
        let origin = file.map(|p| p.display().to_string()).unwrap_or_default();
        let cfg: Self = gait_env::config::layered(
            &base,
            text.as_deref().map(|t| (origin.as_str(), t)),
            overrides,
        )?;
        cfg.check_stages()?;
        Ok(cfg)
    }

    /// Every stage in iteration order, and each one's settings valid over
    /// the ones before it.
    fn check_stages(&self) -> Result<()> {
        for pair in self.run.stages.windows(2) {
            if pair[1].from_iteration < pair[0].from_iteration {
                bail!(
                    "run.stages: '{}' (from iteration {}) comes after '{}' (from iteration {}); \
                     list the stages in iteration order",
                    pair[1].name,
                    pair[1].from_iteration,
                    pair[0].name,
                    pair[0].from_iteration
                );
            }
        }
        for (k, stage) in self.run.stages.iter().enumerate() {
            let task = self.env_at(stage.from_iteration)?;
            if let Some(name) = self.env.fixed_difference(&task) {
                bail!(
                    "run.stages[{k}] ('{}') changes `{name}`, which is fixed when the \
                     environments are built; a stage may change only the task \
                     (commands, rewards, jump, episode, randomization, observation noise)",
                    stage.name
                );
            }
        }
        Ok(())
    }

    /// The task's settings for iteration `iteration` (0-based): `[env]` with
    /// every stage begun by then laid over it.
    pub fn env_at(&self, iteration: u64) -> Result<EnvConfig> {
        let mut env = self.env.clone();
        for (k, stage) in self.run.stages.iter().enumerate() {
            if stage.from_iteration > iteration {
                break;
            }
            let origin = format!("run.stages[{k}] ('{}')", stage.name);
            let text = toml::to_string(&stage.env)
                .with_context(|| format!("{origin}: cannot read its env table"))?;
            env = gait_env::config::layered(&env, Some((origin.as_str(), text.as_str())), &[])?;
        }
        Ok(env)
    }

    /// The stage running at iteration `iteration`, if any.
    pub fn stage_at(&self, iteration: u64) -> Option<&Stage> {
        self.run
            .stages
            .iter()
            .rev()
            .find(|s| s.from_iteration <= iteration)
    }

    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("configs serialise")
    }
}

/// Means over the last 100 finished episodes, as rsl_rl reports them.
struct EpisodeWindow {
    returns: VecDeque<f64>,
    lengths: VecDeque<f64>,
    terms: VecDeque<[f64; TERMS.len()]>,
}

impl EpisodeWindow {
    fn new() -> Self {
        Self {
            returns: VecDeque::new(),
            lengths: VecDeque::new(),
            terms: VecDeque::new(),
        }
    }
    fn push(&mut self, ret: f64, len: f64, terms: [f64; TERMS.len()]) {
        if self.returns.len() == 100 {
            self.returns.pop_front();
            self.lengths.pop_front();
            self.terms.pop_front();
        }
        self.returns.push_back(ret);
        self.lengths.push_back(len);
        self.terms.push_back(terms);
    }
    fn mean(x: &VecDeque<f64>) -> Option<f64> {
        (!x.is_empty()).then(|| x.iter().sum::<f64>() / x.len() as f64)
    }
}

/// A training run in progress.
pub struct Trainer {
    pub cfg: TrainConfig,
    pub env: LocomotionEnv,
    pub ppo: Ppo,
    pub run_dir: PathBuf,
    log: TrainingLog,
    /// Iterations completed.
    pub iteration: u64,
    total_steps: u64,
    episodes: EpisodeWindow,
    started: Instant,
    elapsed_before: f64,
    nonfinite_reported: usize,
    /// Which of `TERMS` get a `metrics.csv` column: those `[env]` or some
    /// stage weights (the same columns in every row of a run).
    logged_terms: Vec<usize>,
}

/// What a new learner's critic reads of the task: with
/// `observation.privileged`, the observation up to what the privileged
/// observation holds a clean copy of, then that; else the observation.
fn task_critic(env: &LocomotionEnv) -> CriticInputs {
    if env.config().observation.privileged {
        CriticInputs {
            obs: env.critic_obs_dim(),
            extra: env.privileged_dim(),
        }
    } else {
        CriticInputs::whole(env.obs_dim(), 0)
    }
}

/// The privileged numbers the learner's critic reads (none when it reads
/// the observation alone).
fn critic_inputs(env: &LocomotionEnv, asymmetric: bool) -> &[f32] {
    if asymmetric {
        env.privileged()
    } else {
        &[]
    }
}

/// How training for transfer meets the joint damping and friction loss of
/// MuJoCo Menagerie's Go2 (2 N·m·s/rad and 0.2 N·m).
#[derive(Clone, Copy, Debug)]
enum Damping {
    /// The model's free joints as the nominal physics, the damping's range
    /// widened from 0 in stages (to 0.5, 1.5, 2.5): the presets on the plane.
    Widened,
    /// The robot's own damping and friction loss (the robot file's; for the
    /// Go2 Menagerie's 2 and 0.2) as the nominal physics from the first
    /// iteration (so `gait eval` runs there too), and the randomisation's
    /// drawn around them (±25 % and ±50 %: 1.5–2.5 and 0.1–0.3 on the Go2):
    /// `rough`. A robot file that gives none gets the Go2's.
    ///
    /// A climb is a fast swing, and the same action swings a damped leg
    /// about a third as far in the first 50 ms (`examples/leg_swing`).
    /// Policies that learned the terrain on free legs and met the damping
    /// later (every run before rough22: the stages to 2.5, or fine-tunes at
    /// 1.5–2.5) lost their stairs behind it, in gait at Menagerie's damping
    /// and in MuJoCo alike. rough22, this recipe, crossed MuJoCo's courses
    /// as it crossed gait's: at 1,500, 10 cm stairs up 100 % there (the
    /// best before: 19 %), both stairs down, the slope and rough ground
    /// 100 %, 10 cm obstacles 75 %; 15 cm stairs up 0 %, as in gait. On
    /// the same actuator without the rest of the randomisation (rough23)
    /// a policy climbed 15 cm stairs at 1,150 (gait 78 %, MuJoCo 94 %):
    /// the damping slows the curriculum's start but does not stop a climb.
    Throughout,
}

impl Damping {
    /// The nominal joint damping and friction loss.
    fn set_nominal(self, env: &mut EnvConfig) {
        if let Damping::Throughout = self {
            [env.sim.damping, env.sim.frictionloss] = Self::robots(&env.robot);
        }
    }

    /// The robot file's highest joint damping and friction loss, or where
    /// it gives none, Menagerie's Go2's (2 N·m·s/rad, 0.2 N·m).
    fn robots(robot: &RobotConfig) -> [f64; 2] {
        let [damping, frictionloss] = robot.passive_levels();
        if damping.is_none() || frictionloss.is_none() {
            tracing::warn!(
                "robot '{}' gives no joint damping or friction loss (`damping`, \
                 `frictionloss` under [actuators]): training on the Go2's, 2.0 and 0.2",
                robot.name
            );
        }
        [damping.unwrap_or(2.0), frictionloss.unwrap_or(0.2)]
    }

    /// The damping and friction-loss ranges of the first randomisation
    /// stage (over `transfer_randomisation`'s).
    fn set_first_ranges(self, env: &mut EnvConfig) {
        let r = &mut env.randomization;
        match self {
            Damping::Widened => r.damping.range = [0.0, 0.5],
            Damping::Throughout => {
                // Around the nominal values `set_nominal` gave `env`, to
                // nine decimals: 1.5 × 0.2 is 0.30000000000000004 in binary,
                // and the configs print (and the Go2 draws from) 0.3.
                let (d, f) = (env.sim.damping, env.sim.frictionloss);
                let tidy = |x: f64| (x * 1e9).round() / 1e9;
                r.damping.range = [tidy(0.75 * d), tidy(1.25 * d)];
                r.frictionloss.range = [tidy(0.5 * f), tidy(1.5 * f)];
            }
        }
    }

    /// The stages after the first randomisation: the pushes, and on free
    /// joints the damping's range widened to Menagerie's and past it.
    fn later_stages(self) -> Vec<Stage> {
        match self {
            // Menagerie's damping slows a leg Kp 20 drives (its time
            // constant (2 + 0.5) / 20 = 0.125 s, against a 0.25 s trot
            // half-period), so its range widens in two steps.
            Damping::Widened => vec![
                Stage::new(
                    "damping to 1.5, pushes",
                    300,
                    "randomization.damping.range = [0.0, 1.5]\n\
                     randomization.pushes = true",
                ),
                Stage::new(
                    "damping to 2.5",
                    400,
                    "randomization.damping.range = [0.0, 2.5]",
                ),
            ],
            Damping::Throughout => vec![Stage::new("pushes", 300, "randomization.pushes = true")],
        }
    }
}

/// What differs between simulators, and between a simulator and the robot,
/// drawn per episode and per world (the `cpu` preset's; `seed` keeps SPEC's
/// exact physics).
pub fn transfer_randomisation(env: &mut EnvConfig) {
    use gait_env::config::Randomized;
    let on = |lo: f64, hi: f64| Randomized {
        enabled: true,
        range: [lo, hi],
    };
    let r = &mut env.randomization;
    // Menagerie's Go2: damping 2, friction loss 0.2, armature 0.01.
    r.damping = on(0.0, 2.5);
    r.frictionloss = on(0.0, 0.3);
    r.armature = on(0.005, 0.025);
    r.kp_scale = on(0.85, 1.15);
    r.kd_scale = on(0.8, 1.25);
    r.motor_strength = on(0.9, 1.1);
    // Menagerie: 0.6 on the body, 0.8 on the feet.
    r.friction = on(0.4, 1.25);
    r.added_base_mass = on(-1.0, 3.0);
    r.base_com_offset = on(-0.03, 0.03);
    // SPEC's one-step delay, ± half a step, with sub-step jitter.
    r.latency_steps = on(0.5, 1.5);
    r.pushes = true;
    r.push_interval_s = 8.0;
    r.push_velocity = 0.5;
    env.observation.noise = true;
}

pub fn checkpoint_path(run_dir: &Path, it: u64) -> PathBuf {
    run_dir.join(format!("model_{it}.safetensors"))
}

/// The newest checkpoint of a run folder (highest iteration).
pub fn latest_checkpoint(run_dir: &Path) -> Result<PathBuf> {
    let entries = std::fs::read_dir(run_dir)
        .with_context(|| format!("cannot read the run folder {}", run_dir.display()))?;
    entries
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let it: u64 = name
                .strip_prefix("model_")?
                .strip_suffix(".safetensors")?
                .parse()
                .ok()?;
            Some((it, e.path()))
        })
        .max_by_key(|(it, _)| *it)
        .map(|(_, p)| p)
        .with_context(|| format!("{} holds no model_*.safetensors", run_dir.display()))
}

impl Trainer {
    /// A fresh run in `run_dir` (created; it must not hold a run already).
    pub fn new(model: &Model, cfg: TrainConfig, run_dir: PathBuf) -> Result<Self> {
        if run_dir.join("config.toml").exists() {
            bail!(
                "{} already holds a run: --resume it, or choose another --run-dir",
                run_dir.display()
            );
        }
        std::fs::create_dir_all(&run_dir)
            .with_context(|| format!("cannot create {}", run_dir.display()))?;
        gait_learner::checkpoint::write_atomic(
            &run_dir.join("config.toml"),
            cfg.to_toml().as_bytes(),
        )
        .with_context(|| format!("cannot write {}/config.toml", run_dir.display()))?;
        let env = LocomotionEnv::new(model, cfg.env.clone())?;
        // `observation.privileged`: an asymmetric critic that also reads the
        // episode's physics, which the policy has to infer from what it sees.
        let ppo = Ppo::with_critic(
            env.obs_dim(),
            task_critic(&env),
            env.num_actions(),
            env.num_envs(),
            cfg.ppo.clone(),
        );
        Self::assemble(cfg, env, ppo, run_dir, 0, 0, 0.0)
    }

    /// Goes on with the run in `run_dir` from its newest checkpoint (the
    /// environments start afresh, as rsl_rl's do, but on terrain each robot
    /// on the curriculum level it had reached). `iterations`, when given,
    /// moves the end.
    /// `package_paths`: where the robot's `package://` names are looked up.
    pub fn resume(
        package_paths: &[PathBuf],
        run_dir: PathBuf,
        iterations: Option<u64>,
    ) -> Result<Self> {
        let config_path = run_dir.join("config.toml");
        let cfg = TrainConfig::of_run(&run_dir, iterations)?;
        let checkpoint = latest_checkpoint(&run_dir)?;
        let (ppo, info) = Ppo::load_checkpoint(&checkpoint, cfg.env.num_envs)?;
        let number = |key: &str| {
            info.extra
                .get(key)
                .and_then(|v| v.parse::<f64>().ok())
                .unwrap_or(0.0)
        };
        // The run's robot, its URDF checked against the recorded hash.
        let (model, _) = cfg
            .env
            .robot
            .load_model(package_paths)
            .with_context(|| format!("the robot of {}", config_path.display()))?;
        let env = LocomotionEnv::new(&model, cfg.env.clone())?;
        // A checkpoint keeps the critic it was made with (one from before
        // the critic dropped its noisy copy of the scan reads the whole
        // observation); its sizes must still be the task's.
        let (critic, privileged) = (ppo.ac.critic_inputs(), task_critic(&env).extra);
        if ppo.ac.num_obs() != env.obs_dim() || critic.extra != privileged {
            bail!(
                "{} has a policy on {} observation numbers and a critic on {} privileged ones; \
                 {} describes {} and {}",
                checkpoint.display(),
                ppo.ac.num_obs(),
                critic.extra,
                config_path.display(),
                env.obs_dim(),
                privileged
            );
        }
        tracing::info!(
            "resuming {} from {} (iteration {})",
            run_dir.display(),
            checkpoint.display(),
            info.iteration
        );
        let mut t = Self::assemble(
            cfg,
            env,
            ppo,
            run_dir,
            info.iteration,
            number("total_steps") as u64,
            number("elapsed_s"),
        )?;
        if let Some(scale) = info.extra.get("command_scale").and_then(|v| v.parse().ok()) {
            t.env.set_command_scale(scale);
        }
        if let Some(text) = info.extra.get("terrain_levels") {
            t.restore_levels(text)
                .with_context(|| format!("{}: terrain_levels", checkpoint.display()))?;
        }
        Ok(t)
    }

    /// Puts each robot back on the curriculum level a checkpoint recorded
    /// (`terrain_levels`: one level per environment, comma-separated), in
    /// its own column, and starts the episodes there.
    fn restore_levels(&mut self, text: &str) -> Result<()> {
        let Some(top) = self.env.terrain().map(|t| t.config.levels) else {
            return Ok(());
        };
        let levels = text
            .split(',')
            .map(|x| x.trim().parse::<usize>())
            .collect::<Result<Vec<_>, _>>()
            .context("expected comma-separated levels")?;
        let n = self.env.num_envs();
        if levels.len() != n {
            anyhow::bail!("{} levels for {n} environments", levels.len());
        }
        for (e, &level) in levels.iter().enumerate() {
            if level >= top {
                anyhow::bail!("level {level} of environment {e}: the grid has {top}");
            }
            let column = self.env.tile_of(e).1;
            self.env.set_tile(e, level, column);
        }
        // No episode has run yet, so the reset moves nobody's level.
        self.env.reset_all();
        Ok(())
    }

    fn assemble(
        cfg: TrainConfig,
        mut env: LocomotionEnv,
        ppo: Ppo,
        run_dir: PathBuf,
        iteration: u64,
        total_steps: u64,
        elapsed_before: f64,
    ) -> Result<Self> {
        let mut ppo = ppo;
        if cfg.ppo.symmetry_coef > 0.0 {
            let m = env
                .mirror()
                .context("ppo.symmetry_coef asks for a mirror loss, but the robot has no mirror")?;
            ppo.set_symmetry(gait_learner::Symmetry {
                observation: gait_learner::SignedPermutation {
                    index: m.observation_index.clone(),
                    sign: m.observation_sign.clone(),
                },
                action: gait_learner::SignedPermutation {
                    index: m.action_index.clone(),
                    sign: m.action_sign.clone(),
                },
            })?;
        }
        if ppo.precision() != cfg.ppo.precision {
            tracing::warn!(
                "ppo.precision = {:?}, but this CPU has neither AMX-BF16 nor AVX512-BF16: the learner runs {:?}",
                cfg.ppo.precision,
                ppo.precision()
            );
        }
        // A term is logged if `[env]` or any stage weights it.
        let tasks: Vec<EnvConfig> = std::iter::once(0)
            .chain(cfg.run.stages.iter().map(|s| s.from_iteration))
            .map(|i| cfg.env_at(i))
            .collect::<Result<_>>()?;
        let logged_terms = (0..TERMS.len())
            .filter(|&k| tasks.iter().any(|t| t.rewards.logs_term(TERMS[k])))
            .collect();
        env.reset_all();
        let log = TrainingLog::open(&run_dir)?;
        Ok(Self {
            cfg,
            env,
            ppo,
            run_dir,
            log,
            iteration,
            total_steps,
            episodes: EpisodeWindow::new(),
            started: Instant::now(),
            elapsed_before,
            nonfinite_reported: 0,
            logged_terms,
        })
    }

    /// One iteration: a rollout of `steps_per_env` steps, then a PPO update.
    pub fn iterate(&mut self) -> Result<IterationRecord> {
        self.enter_stage()?;
        if let Some(cap) = self.cfg.run.std_cap_at(self.iteration) {
            self.ppo.set_max_std(cap);
        }
        let steps = self.cfg.ppo.steps_per_env;
        let n = self.env.num_envs();
        let asymmetric = self.ppo.ac.critic_extra() > 0;
        let collect = Instant::now();
        let mut dones = vec![false; n];
        let mut timeouts = vec![false; n];
        for _ in 0..steps {
            // The learner's action buffer, borrowed straight into the env (no copy).
            let actions = self.ppo.act_asymmetric(
                self.env.observations(),
                critic_inputs(&self.env, asymmetric),
            );
            self.env.step(actions)?;
            for e in 0..n {
                let (term, trunc) = (self.env.terminated()[e], self.env.truncated()[e]);
                dones[e] = term || trunc;
                timeouts[e] = trunc && !term;
            }
            self.ppo.process_step(self.env.rewards(), &dones, &timeouts);
            for info in self.env.episode_infos() {
                self.episodes
                    .push(info.episode_return, info.length as f64, info.terms);
            }
        }
        let collection_s = collect.elapsed().as_secs_f64();
        let learn = Instant::now();
        let update = self.ppo.update_asymmetric(
            self.env.observations(),
            critic_inputs(&self.env, asymmetric),
        );
        let learning_s = learn.elapsed().as_secs_f64();
        if !(update.value_loss.is_finite() && update.surrogate_loss.is_finite()) {
            bail!(
                "the PPO losses are not finite at iteration {}",
                self.iteration + 1
            );
        }
        self.iteration += 1;
        let batch = (steps * n) as u64;
        self.total_steps += batch;
        let nonfinite = self.env.nonfinite_resets();
        if nonfinite > self.nonfinite_reported {
            tracing::warn!(
                "{} environments reset after a non-finite state (in all: {nonfinite})",
                nonfinite - self.nonfinite_reported
            );
            self.nonfinite_reported = nonfinite;
        }
        // Per-episode sums of each reward term, averaged over the same window
        // as the reward (so every row has every column; empty before the
        // first episode ends).
        let window = &self.episodes.terms;
        let mut episode_terms: Vec<(String, Option<f64>)> = self
            .logged_terms
            .iter()
            .map(|&k| {
                let mean = (!window.is_empty())
                    .then(|| window.iter().map(|t| t[k]).sum::<f64>() / window.len() as f64);
                (TERMS[k].to_string(), mean)
            })
            .collect();
        episode_terms.push(("command_scale".into(), Some(self.env.command_scale())));
        episode_terms.push(("nonfinite_resets".into(), Some(nonfinite as f64)));
        if let Some(level) = self.env.mean_terrain_level() {
            // On terrain only (flat runs keep their columns).
            episode_terms.push(("terrain_level".into(), Some(level)));
            for (kind, level) in self.env.mean_terrain_level_by_kind() {
                episode_terms.push((format!("terrain_level_{}", kind.name()), Some(level)));
            }
        }
        let record = IterationRecord {
            iteration: self.iteration,
            last_iteration: self.cfg.run.iterations,
            steps: batch,
            total_steps: self.total_steps,
            collection_s,
            learning_s,
            elapsed_s: self.elapsed_before + self.started.elapsed().as_secs_f64(),
            update,
            mean_reward: EpisodeWindow::mean(&self.episodes.returns),
            mean_episode_length: EpisodeWindow::mean(&self.episodes.lengths),
            episode_terms,
        };
        self.log.record(&record)?;
        Ok(record)
    }

    /// Sets the task of the stage this iteration belongs to, when it is not
    /// the one the environments run already.
    fn enter_stage(&mut self) -> Result<()> {
        let task = self.cfg.env_at(self.iteration)?;
        if &task != self.env.config() {
            if let Some(stage) = self.cfg.stage_at(self.iteration) {
                tracing::info!(
                    "iteration {}: stage '{}' begins",
                    self.iteration + 1,
                    stage.name
                );
            }
            self.env
                .set_task(task)
                .context("a training stage changes a setting it may not")?;
        }
        Ok(())
    }

    /// Writes `model_{iteration}.safetensors` (and `learning_curve.png`
    /// from `metrics.csv`); returns the checkpoint's path.
    pub fn save(&self) -> Result<PathBuf> {
        let csv = std::fs::read_to_string(self.log.csv_file()).unwrap_or_default();
        let run = self
            .run_dir
            .file_name()
            .unwrap_or_default()
            .to_string_lossy();
        // The plot is a convenience: a failure to draw it must not cost the checkpoint.
        match crate::plot::learning_curve(&csv, &run) {
            Ok(Some(png)) => {
                let path = self.run_dir.join("learning_curve.png");
                gait_learner::checkpoint::write_atomic(&path, &png)
                    .with_context(|| format!("cannot write {}", path.display()))?;
            }
            Ok(None) => {}
            Err(e) => tracing::warn!("learning_curve.png not drawn: {e:#}"),
        }
        let path = checkpoint_path(&self.run_dir, self.iteration);
        let mut extra = BTreeMap::from([
            // The task as it runs now (the current stage's).
            ("env_config".to_string(), self.env.config().to_toml()),
            ("total_steps".to_string(), self.total_steps.to_string()),
            (
                "elapsed_s".to_string(),
                format!(
                    "{:.3}",
                    self.elapsed_before + self.started.elapsed().as_secs_f64()
                ),
            ),
            (
                "command_scale".to_string(),
                format!("{:?}", self.env.command_scale()),
            ),
            ("robot".to_string(), self.cfg.env.robot.name.clone()),
        ]);
        if self.env.terrain().is_some() {
            // Each robot's curriculum level, so that a resumed run goes on
            // from where its robots stood rather than the initial levels.
            let levels: Vec<String> = (0..self.env.num_envs())
                .map(|e| self.env.tile_of(e).0.to_string())
                .collect();
            extra.insert("terrain_levels".to_string(), levels.join(","));
        }
        self.ppo.save_checkpoint(&path, self.iteration, &extra)?;
        Ok(path)
    }
}

/// Runs a trainer to its last iteration, or until `stop` (Ctrl-C): either
/// way the last state is saved.
pub fn run(trainer: &mut Trainer, stop: &AtomicBool) -> Result<PathBuf> {
    let total = trainer.cfg.run.iterations;
    let progress = ProgressBar::new(total).with_style(
        ProgressStyle::with_template(
            "{prefix} [{bar:30}] {pos}/{len} it · {msg} · {elapsed_precise} elapsed, ETA {eta_precise}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    progress.set_prefix("train");
    progress.set_position(trainer.iteration);
    progress.reset_eta();
    let mut last_saved = None;
    while trainer.iteration < total {
        let record = trainer.iterate()?;
        progress.set_position(trainer.iteration);
        progress.set_message(format!(
            "{:.0} steps/s · reward {} · episode {}",
            record.steps_per_second(),
            record.mean_reward.map_or("–".into(), |r| format!("{r:.2}")),
            record
                .mean_episode_length
                .map_or("–".into(), |l| format!("{l:.0}")),
        ));
        let print = trainer.cfg.run.print_interval.max(1);
        if trainer.iteration.is_multiple_of(print) || trainer.iteration == total {
            progress.suspend(|| println!("{}", record.console_block()));
        }
        let interrupted = stop.load(Ordering::Relaxed);
        let save_interval = trainer.cfg.run.save_interval.max(1);
        if trainer.iteration.is_multiple_of(save_interval)
            || trainer.iteration == total
            || interrupted
        {
            let path = trainer.save()?;
            last_saved = Some(path.clone());
            if interrupted {
                progress.abandon_with_message("interrupted");
                println!(
                    "interrupted: saved {} (iteration {}); `gait train --resume {}` goes on",
                    path.display(),
                    trainer.iteration,
                    trainer.run_dir.display()
                );
                return Ok(path);
            }
        }
    }
    progress.finish();
    match last_saved {
        Some(p) => Ok(p),
        None => trainer.save(),
    }
}

/// A run folder name: `runs/{preset}-{UTC date and time}`.
pub fn default_run_dir(preset: &str) -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs()) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    PathBuf::from("runs").join(format!(
        "{preset}-{year:04}{month:02}{day:02}-{:02}{:02}{:02}",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    ))
}

/// The newest run folder under `runs/`.
pub fn latest_run() -> Result<PathBuf> {
    let entries = std::fs::read_dir("runs").context("no runs/ folder here to resume from")?;
    entries
        .filter_map(|e| e.ok())
        .filter(|e| e.path().join("config.toml").exists())
        .max_by_key(|e| e.metadata().and_then(|m| m.modified()).ok())
        .map(|e| e.path())
        .context("runs/ holds no run to resume")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A resumed terrain run puts every robot back on the level it had
    /// reached; a record that does not fit the run is refused by name.
    #[test]
    fn a_resumed_terrain_run_keeps_its_curriculum_levels() {
        let dir = std::env::temp_dir().join(format!("gait-resume-levels-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut cfg = TrainConfig::preset("tiny").unwrap();
        cfg.env.ground.kind = gait_env::config::GroundKind::Terrain;
        let model = gait_model::builtin::go2();
        let mut t = Trainer::new(&model, cfg, dir.clone()).unwrap();
        let n = t.env.num_envs();
        let want: Vec<usize> = (0..n).map(|e| (3 * e + 1) % 10).collect();
        for (e, &level) in want.iter().enumerate() {
            let column = t.env.tile_of(e).1;
            t.env.set_tile(e, level, column);
        }
        t.save().unwrap();
        let r = Trainer::resume(&[], dir.clone(), None).unwrap();
        let got: Vec<usize> = (0..n).map(|e| r.env.tile_of(e).0).collect();
        assert_eq!(got, want);
        // The robots stand on those tiles now, not only in the record.
        let terrain = r.env.terrain().unwrap();
        for e in 0..n {
            let (level, column) = r.env.tile_of(e);
            let origin = terrain.tile(level, column).origin;
            let q = r.env.state(e).0;
            let d = (q[0] as f64 - origin[0]).hypot(q[1] as f64 - origin[1]);
            assert!(d <= 1.5, "env {e}: {d} m from its tile's centre");
        }
        let mut bad = r;
        let err = format!("{:#}", bad.restore_levels("1,2").unwrap_err());
        assert!(
            err.contains(&format!("2 levels for {n} environments")),
            "{err}"
        );
        let err = format!("{:#}", bad.restore_levels("x").unwrap_err());
        assert!(err.contains("comma-separated"), "{err}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn the_std_bound_falls_linearly_then_holds() {
        let run = RunConfig {
            max_std: Some([1.0, 0.5]),
            max_std_iterations: 400,
            ..RunConfig::default()
        };
        assert_eq!(run.std_cap_at(0), Some(1.0));
        assert_eq!(run.std_cap_at(200), Some(0.75));
        assert_eq!(run.std_cap_at(400), Some(0.5));
        assert_eq!(run.std_cap_at(700), Some(0.5));
        assert_eq!(RunConfig::default().std_cap_at(10), None);
        // Held until a start, then falling: 0.3 to 1,200, 0.15 at 1,500.
        let late = RunConfig {
            max_std: Some([0.3, 0.15]),
            max_std_start: 1200,
            max_std_iterations: 1500,
            ..RunConfig::default()
        };
        assert_eq!(late.std_cap_at(0), Some(0.3));
        assert_eq!(late.std_cap_at(1200), Some(0.3));
        assert!((late.std_cap_at(1350).unwrap() - 0.225).abs() < 1e-12);
        assert_eq!(late.std_cap_at(1500), Some(0.15));
        assert_eq!(late.std_cap_at(2000), Some(0.15));
        // The default preset is the walking preset with a smaller network,
        // jumps from iteration 100 and the bound.
        let cpu = TrainConfig::preset("cpu").unwrap();
        let walk = TrainConfig::preset("cpu-walk").unwrap();
        assert_eq!(cpu.ppo.num_learning_epochs, walk.ppo.num_learning_epochs);
        assert_eq!(cpu.ppo.actor_hidden, [128, 64, 32]);
        assert_eq!(walk.env.commands.jump_rate, 0.0);
        assert_eq!(cpu.env_at(99).unwrap().commands.jump_rate, 0.0);
        assert_eq!(cpu.env_at(100).unwrap().commands.jump_rate, 0.1);
        assert_eq!(cpu.env_at(150).unwrap().commands.vx, [-1.0, 2.0]);
        assert_eq!(cpu.env_at(150).unwrap().commands.jump_rate, 0.1);
        assert_eq!(walk.env_at(1000).unwrap().commands.jump_rate, 0.0);
        assert_eq!(cpu.run.std_cap_at(0), Some(0.3));
        // Training for transfer: none before iteration 200, then every
        // randomisation with damping's range widening to 2.5 by 400; the
        // eval task is the nominal physics.
        let r = |it| cpu.env_at(it).unwrap().randomization;
        assert!(!r(199).damping.enabled && !r(199).latency_steps.enabled);
        assert!(!cpu.env_at(199).unwrap().observation.noise);
        assert!(r(200).damping.enabled && r(200).latency_steps.enabled && r(200).friction.enabled);
        assert!(cpu.env_at(200).unwrap().observation.noise);
        assert_eq!(r(200).damping.range, [0.0, 0.5]);
        assert!(!r(299).pushes && r(300).pushes);
        assert_eq!(r(300).damping.range, [0.0, 1.5]);
        assert_eq!(r(400).damping.range, [0.0, 2.5]);
        assert_eq!(r(950).frictionloss.range, [0.0, 0.3]);
        let nominal = cpu.env_at(950).unwrap().nominal();
        assert!(!nominal.randomization.damping.enabled && !nominal.observation.noise);
        // The seed preset stays SPEC's exact physics.
        let seed = TrainConfig::preset("seed").unwrap();
        assert!(seed.run.stages.is_empty() && !seed.env.randomization.damping.enabled);
        assert_eq!(
            (
                seed.env.robot.actuators[".*"].kp,
                seed.env.robot.action_scale
            ),
            (20.0, 0.25)
        );
        // The default trains the Go2 at its robot file's Kp 35 and scale 0.5.
        assert_eq!(
            (cpu.env.robot.actuators[".*"].kp, cpu.env.robot.action_scale),
            (35.0, 0.5)
        );
    }

    #[test]
    fn the_rough_preset_trains_on_menageries_actuator_from_the_start() {
        let rough = TrainConfig::preset("rough").unwrap();
        let at = |it| rough.env_at(it).unwrap();
        // Menagerie's Go2: damping 2 N·m·s/rad, friction loss 0.2 N·m; the
        // nominal physics `gait eval` runs, before and after the stages.
        for it in [0, 499, 1499] {
            let nominal = at(it).nominal();
            assert_eq!((nominal.sim.damping, nominal.sim.frictionloss), (2.0, 0.2));
        }
        assert!(!at(499).randomization.damping.enabled);
        // Drawn around Menagerie's from the randomisation stage on, never
        // from 0.
        for it in [500, 700, 1499] {
            let r = at(it).randomization;
            assert!(r.damping.enabled && r.frictionloss.enabled);
            assert_eq!(r.damping.range, [1.5, 2.5]);
            assert_eq!(r.frictionloss.range, [0.1, 0.3]);
        }
        // Another robot's own (Menagerie's ANYmal B: damping 1, friction
        // loss 0.1), and the Go2's where its file gives none (the B1's).
        for (name, [d, f]) in [("anymal_b", [1.0, 0.1]), ("b1", [2.0, 0.2])] {
            let robot = RobotConfig::builtin(name).unwrap();
            let rough = TrainConfig::preset_for("rough", &robot).unwrap();
            let nominal = rough.env_at(0).unwrap().nominal();
            assert_eq!(
                (nominal.sim.damping, nominal.sim.frictionloss),
                (d, f),
                "{name}"
            );
            let r = rough.env_at(700).unwrap().randomization;
            assert_eq!(r.damping.range, [0.75 * d, 1.25 * d], "{name}");
        }
        assert!(!at(599).randomization.pushes && at(600).randomization.pushes);
        let names: Vec<&str> = rough.run.stages.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(
            names,
            ["full commands", "randomisation", "pushes", "seed kernel"]
        );
    }
}
