//! The environment against hand-computed values: the 48 observations of a
//! known state, the one-step action delay, episodes and resets, the
//! configuration's presets and errors.

use gait_env::jump::JumpPhase;
use gait_env::{EnvConfig, LocomotionEnv};

/// SPEC's observation length for the Go2's twelve joints.
const OBS_DIM: usize = 48;

/// The default pose in the model's joint order, from the robot file.
fn model_default(cfg: &EnvConfig, model: &gait_model::Model) -> Vec<f32> {
    let robot = cfg.robot.resolve(model).unwrap();
    let mut d = vec![0.0f32; model.joint_count()];
    for (p, &m) in robot.policy_to_model.iter().enumerate() {
        d[m] = robot.default_pose[p] as f32;
    }
    d
}

fn env(n: usize) -> LocomotionEnv {
    let cfg = EnvConfig {
        num_envs: n,
        threads: 1,
        ..EnvConfig::preset("seed").unwrap()
    };
    LocomotionEnv::new(&gait_model::builtin::go2(), cfg).unwrap()
}

#[test]
fn the_48_observations_of_a_known_state() {
    let mut e = env(1);
    let go2 = gait_model::builtin::go2();
    let cfg = EnvConfig::preset("seed").unwrap();
    // Base rolled by 0.3 rad about x, spinning, joints displaced and moving.
    let roll: f32 = 0.3;
    let mut q = vec![
        0.5,
        -0.2,
        0.35,
        (roll / 2.0).sin(),
        0.0,
        0.0,
        (roll / 2.0).cos(),
    ];
    let mut v = vec![0.1, 0.2, 0.3, 0.4, -0.8, 1.2];
    let robot = cfg.robot.resolve(&go2).unwrap();
    let mut model_q = vec![0.0f32; 12];
    let mut model_v = vec![0.0f32; 12];
    for (p, &m) in robot.policy_to_model.iter().enumerate() {
        model_q[m] = robot.default_pose[p] as f32 + 0.01 * (p as f32 + 1.0);
        model_v[m] = -0.5 * p as f32;
    }
    q.extend(&model_q);
    v.extend(&model_v);
    e.set_command(0, [0.7, -0.3, 0.5, 0.28]);
    let action: Vec<f32> = (0..12).map(|p| 0.1 * p as f32 - 0.4).collect();
    e.set_last_action(0, &action);
    e.set_state(0, &q, &v);
    let o = &e.observations()[..OBS_DIM];
    let mut want = [0.0f32; OBS_DIM];
    // Angular velocity (base frame) × 0.25.
    want[0..3].copy_from_slice(&[0.4 * 0.25, -0.8 * 0.25, 1.2 * 0.25]);
    // Gravity in the base frame after a roll r about x: (0, −sin r, −cos r).
    want[3..6].copy_from_slice(&[0.0, -roll.sin(), -roll.cos()]);
    // Commands × (2, 2, 0.25, 1), no jump.
    want[6..12].copy_from_slice(&[1.4, -0.6, 0.125, 0.28, 0.0, 0.0]);
    for p in 0..12 {
        want[12 + p] = 0.01 * (p as f32 + 1.0);
        want[24 + p] = -0.5 * p as f32 * 0.05;
        want[36 + p] = action[p];
    }
    for k in 0..OBS_DIM {
        assert!(
            (o[k] - want[k]).abs() < 1e-5,
            "observation {k}: {} vs {}",
            o[k],
            want[k]
        );
    }
    // A jump shows in the command slots: the apex as height, the flag, the phase.
    e.trigger_jump(0, 0.55);
    e.refresh_observations();
    let o = &e.observations()[..OBS_DIM];
    assert_eq!(&o[9..12], &[0.55, 1.0, 0.0]);
}

#[test]
fn an_action_is_applied_one_step_late_and_zero_after_a_reset() {
    let mut e = env(2);
    let cfg = EnvConfig::preset("seed").unwrap();
    let go2 = gait_model::builtin::go2();
    let default = model_default(&cfg, &go2);
    let a1: Vec<f32> = (0..24)
        .map(|k| if k % 12 == 0 { 1.0 } else { 0.0 })
        .collect();
    let a2: Vec<f32> = vec![0.0; 24];
    e.step(&a1).unwrap();
    // Step 1 holds the default pose (the delayed action after a reset is zero).
    assert_eq!(e.pd_targets(0), &default[..]);
    e.step(&a2).unwrap();
    // Step 2 applies a1: policy joint 0 (FR_hip) moves by 0.25 · 1.
    let fr_hip = go2.joint_index("FR_hip_joint").unwrap();
    let mut want = default.clone();
    want[fr_hip] += 0.25;
    assert_eq!(e.pd_targets(0), &want[..]);
    // The observation's last-action slot holds what the policy just output (a2 = 0).
    assert_eq!(&e.observations()[36..48], &[0.0; 12]);
    // Actions are clipped.
    let huge = vec![1e6f32; 24];
    e.step(&huge).unwrap();
    assert_eq!(e.observations()[36], 100.0);
    assert!(e.step(&[0.0; 5]).is_err());
}

#[test]
fn standing_still_scores_and_a_fallen_robot_terminates() {
    let mut e = env(1);
    e.set_command(0, [0.0, 0.0, 0.0, 0.3]);
    let zeros = vec![0.0f32; 12];
    let mut total = 0.0;
    for _ in 0..50 {
        e.step(&zeros).unwrap();
        total += e.rewards()[0] as f64;
        assert!(!e.terminated()[0]);
    }
    assert!(total > 0.0, "standing earns tracking reward: {total}");
    // Upside down: the tilt terminates the episode, which is reported and reset.
    let go2 = gait_model::builtin::go2();
    let mut q = vec![0.0, 0.0, 0.3, 1.0, 0.0, 0.0, 0.0];
    q.extend(
        gait_model::builtin::go2_default_pose(&go2)
            .iter()
            .map(|&x| x as f32),
    );
    e.set_state(0, &q, &[0.0; 18]);
    e.step(&zeros).unwrap();
    assert!(e.terminated()[0] && !e.truncated()[0]);
    let info = e.episode_infos()[0];
    assert!(info.terminated && info.length == 51);
    assert!((info.terms.iter().sum::<f64>() - info.episode_return).abs() < 1e-9);
    // After the reset the robot is back at the start.
    assert!((e.observations()[5] + 1.0).abs() < 1e-4, "level again");
}

#[test]
fn episodes_time_out_apart_from_terminations() {
    let cfg = EnvConfig {
        num_envs: 1,
        threads: 1,
        episode: gait_env::config::EpisodeConfig {
            length_s: 0.2,
            ..Default::default()
        },
        ..EnvConfig::preset("seed").unwrap()
    };
    let mut e = LocomotionEnv::new(&gait_model::builtin::go2(), cfg).unwrap();
    for step in 1..=10 {
        e.step(&[0.0; 12]).unwrap();
        assert_eq!(e.truncated()[0], step == 10, "step {step}");
        assert!(!e.terminated()[0]);
    }
    assert_eq!(e.episode_infos()[0].length, 10);
}

#[test]
fn a_jump_command_runs_the_state_machine() {
    let mut e = env(1);
    e.step(&[0.0; 12]).unwrap();
    e.trigger_jump(0, 0.5);
    assert_eq!(e.jump_state(0).phase, JumpPhase::Prepare);
    let mut seen = vec![];
    for _ in 0..100 {
        e.step(&[0.0; 12]).unwrap();
        let phase = e.jump_state(0).phase;
        if seen.last() != Some(&phase) {
            seen.push(phase);
        }
    }
    // Without a trained policy the robot does not leave the ground: the
    // take-off times out into landing, which settles back to idle.
    assert_eq!(
        &seen[..3],
        &[JumpPhase::Prepare, JumpPhase::TakeOff, JumpPhase::Landing]
    );
    assert!(seen.contains(&JumpPhase::Idle));
}

#[test]
fn the_seed_preset_is_the_spec() {
    let c = EnvConfig::preset("seed").unwrap();
    let go2 = gait_model::builtin::go2();
    let robot = c.robot.resolve(&go2).unwrap();
    assert_eq!((c.num_envs, c.sim.dt), (4096, 0.02));
    assert!(robot.gains.iter().all(|&g| g == [20.0, 0.5]));
    assert_eq!(
        (c.robot.action_scale, c.control.clip_actions),
        (0.25, 100.0)
    );
    // The seed's URDF's torque limits: 23.7 N·m, 35.55 at the calves.
    for (j, joint) in go2.joints().enumerate() {
        let want = if joint.name.contains("calf") {
            35.55
        } else {
            23.7
        };
        assert_eq!(robot.effort[j], want, "{}", joint.name);
    }
    assert_eq!(
        c.observation.command_scales,
        [2.0, 2.0, 0.25, 1.0, 1.0, 1.0]
    );
    assert_eq!(
        (c.observation.ang_vel_scale, c.observation.dof_vel_scale),
        (0.25, 0.05)
    );
    let r = &c.rewards;
    assert_eq!((r.lin_vel, r.yaw_rate, r.height), (1.0, 0.5, 0.3));
    assert_eq!(
        (
            r.action_rate,
            r.pose,
            r.vertical_velocity,
            r.torque,
            r.orientation
        ),
        (-0.01, -0.1, -0.5, -1e-4, -0.2)
    );
    assert_eq!(
        (r.lin_vel_sigma, r.yaw_rate_sigma, r.height_sigma),
        (0.25, 0.25, 0.1)
    );
    assert_eq!(
        (
            c.jump.height_weight,
            c.jump.velocity_weight,
            c.jump.landing_weight,
            c.jump.landing_sigma
        ),
        (500.0, 100.0, 10.0, 0.5)
    );
    assert_eq!((c.episode.length_s, c.commands.resample_s), (20.0, 4.0));
    let angle =
        |name: &str| robot.default_pose[robot.joint_names.iter().position(|n| n == name).unwrap()];
    assert_eq!(angle("RL_thigh_joint"), 1.0);
    assert_eq!(angle("FL_thigh_joint"), 0.8);
    assert_eq!(angle("FR_calf_joint"), -1.5);
    assert_eq!(angle("RR_hip_joint"), 0.0);
    assert_eq!(
        robot.joint_names[..3],
        ["FR_hip_joint", "FR_thigh_joint", "FR_calf_joint"]
    );
}

#[test]
fn configuration_files_and_overrides() {
    let text = "num_envs = 64\n[rewards]\nlin_vel = 2.0\n";
    let c = EnvConfig::load(
        "seed",
        Some(("my.toml", text)),
        &["commands.vx=[-0.5, 1.5]".into(), "seed=7".into()],
    )
    .unwrap();
    assert_eq!(
        (c.num_envs, c.rewards.lin_vel, c.commands.vx, c.seed),
        (64, 2.0, [-0.5, 1.5], 7)
    );
    // An unknown key names the file, the key and the line.
    let err = EnvConfig::load(
        "seed",
        Some(("my.toml", "[rewards]\nlin_vell = 2.0\n")),
        &[],
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("my.toml") && err.contains("lin_vell") && err.contains("line 2"),
        "{err}"
    );
    let err = EnvConfig::load("seed", None, &["rewards.nope=1".into()])
        .unwrap_err()
        .to_string();
    assert!(err.contains("nope"), "{err}");
    assert!(EnvConfig::preset("fast").is_err());
    // A preset survives a round trip through TOML.
    let seed = EnvConfig::preset("seed").unwrap();
    assert_eq!(
        EnvConfig::load("seed", Some(("round.toml", &seed.to_toml())), &[]).unwrap(),
        seed
    );
}

#[test]
fn the_curriculum_shrinks_and_widens_the_command_ranges() {
    let mut cfg = EnvConfig {
        num_envs: 256,
        threads: 1,
        ..EnvConfig::preset("seed").unwrap()
    };
    cfg.commands.curriculum = true;
    cfg.commands.curriculum_start = 0.3;
    cfg.commands.standing_share = 0.0;
    let e = LocomotionEnv::new(&gait_model::builtin::go2(), cfg.clone()).unwrap();
    assert_eq!(e.command_scale(), 0.3);
    let widest = (0..256)
        .map(|w| e.command(w)[0])
        .fold(0.0f64, |m, x| m.max(x));
    assert!(
        widest <= 0.3 * cfg.commands.vx[1] + 1e-12 && widest > 0.2 * cfg.commands.vx[1],
        "{widest}"
    );
    // The hook: full ranges for the next resets.
    let mut e = e;
    e.set_command_scale(1.0);
    e.reset_all();
    let widest = (0..256)
        .map(|w| e.command(w)[0])
        .fold(0.0f64, |m, x| m.max(x));
    assert!(widest > 0.3 * cfg.commands.vx[1], "{widest}");
}

fn random_rollout(threads: usize, steps: usize) -> (Vec<f32>, Vec<f32>) {
    let mut cfg = EnvConfig {
        num_envs: 40,
        threads,
        ..EnvConfig::preset("seed").unwrap()
    };
    cfg.randomization.pushes = true;
    cfg.randomization.push_interval_s = 0.1;
    cfg.observation.noise = true;
    let mut e = LocomotionEnv::new(&gait_model::builtin::go2(), cfg).unwrap();
    let mut seed = 99u64;
    let mut rewards = Vec::new();
    for _ in 0..steps {
        let actions: Vec<f32> = (0..40 * 12)
            .map(|_| {
                seed ^= seed << 13;
                seed ^= seed >> 7;
                seed ^= seed << 17;
                (seed >> 40) as f32 / (1u64 << 24) as f32 - 0.5
            })
            .collect();
        e.step(&actions).unwrap();
        rewards.extend_from_slice(e.rewards());
    }
    (e.observations().to_vec(), rewards)
}

#[test]
fn the_same_seed_gives_the_same_numbers_for_any_thread_count() {
    let a = random_rollout(1, 60);
    let b = random_rollout(2, 60);
    let c = random_rollout(1, 60);
    assert_eq!(a, c, "same seed, same threads");
    assert_eq!(a, b, "1 and 2 threads");
}

/// Latency L policy steps: the action answering an observation takes
/// effect L steps later. 1 is SPEC's delay; 0 applies it at once; 2 holds
/// the one before. Every step of a rollout agrees with that by hand.
#[test]
fn action_latency_picks_the_action_of_its_step() {
    let go2 = gait_model::builtin::go2();
    let seed = EnvConfig::preset("seed").unwrap();
    let default = model_default(&seed, &go2);
    let fr_hip = go2.joint_index("FR_hip_joint").unwrap();
    let action = |k: usize| -> Vec<f32> {
        let mut a = vec![0.0; 12];
        a[0] = 0.1 * (k + 1) as f32;
        a
    };
    for (latency, delay) in [
        (None, 1usize),
        (Some(1.0), 1),
        (Some(0.0), 0),
        (Some(2.0), 2),
    ] {
        let mut cfg = EnvConfig {
            num_envs: 1,
            threads: 1,
            ..seed.clone()
        };
        if let Some(l) = latency {
            cfg.randomization.latency_steps.enabled = true;
            cfg.randomization.latency_steps.range = [l, l];
        }
        let mut e = LocomotionEnv::new(&go2, cfg).unwrap();
        for k in 0..5 {
            e.step(&action(k)).unwrap();
            let mut want = default.clone();
            if k >= delay {
                want[fr_hip] += 0.25 * action(k - delay)[0];
            }
            assert_eq!(e.pd_targets(0), &want[..], "latency {latency:?}, step {k}");
        }
    }
    // Half a step: the target switches at the middle substep, so after the
    // step the new action's target holds.
    let mut cfg = EnvConfig {
        num_envs: 1,
        threads: 1,
        ..seed.clone()
    };
    cfg.randomization.latency_steps.enabled = true;
    cfg.randomization.latency_steps.range = [0.5, 0.5];
    let mut e = LocomotionEnv::new(&go2, cfg).unwrap();
    e.step(&action(0)).unwrap();
    assert!((e.pd_targets(0)[fr_hip] - (default[fr_hip] + 0.025)).abs() < 1e-7);
}

/// Actuator randomisation draws per environment within its range, and the
/// eval task (`nominal`) switches every randomisation off.
#[test]
fn actuator_randomisation_and_the_nominal_task() {
    let mut cfg = EnvConfig {
        num_envs: 16,
        threads: 1,
        ..EnvConfig::preset("seed").unwrap()
    };
    cfg.randomization.damping.enabled = true;
    cfg.randomization.frictionloss.enabled = true;
    cfg.randomization.armature.enabled = true;
    cfg.randomization.latency_steps.enabled = true;
    cfg.observation.noise = true;
    cfg.randomization.pushes = true;
    let go2 = gait_model::builtin::go2();
    let mut e = LocomotionEnv::new(&go2, cfg.clone()).unwrap();
    let stand = vec![0.0f32; 16 * 12];
    for _ in 0..50 {
        e.step(&stand).unwrap();
    }
    // Damped worlds (up to 3 N·m·s/rad) settle differently from each other.
    let z: Vec<f32> = (0..16).map(|w| e.state(w).0[2]).collect();
    assert!(z.iter().any(|&a| z.iter().any(|&b| (a - b).abs() > 1e-4)));
    let nominal = cfg.nominal();
    let r = &nominal.randomization;
    assert!(!r.damping.enabled && !r.frictionloss.enabled && !r.armature.enabled);
    assert!(!r.latency_steps.enabled && !r.friction.enabled && !r.pushes);
    assert!(!nominal.observation.noise);
}

#[test]
fn randomisation_and_privileged_observations() {
    let mut cfg = EnvConfig {
        num_envs: 64,
        threads: 1,
        ..EnvConfig::preset("seed").unwrap()
    };
    cfg.observation.privileged = true;
    cfg.randomization.friction.enabled = true;
    cfg.randomization.friction.range = [0.4, 1.2];
    cfg.randomization.damping.enabled = true;
    cfg.randomization.damping.range = [0.5, 2.5];
    cfg.randomization.latency_steps.enabled = true;
    cfg.randomization.latency_steps.range = [0.5, 1.5];
    let (init, nominal) = (cfg.robot.init_height, cfg.robot.nominal_height);
    let layout = gait_env::privileged_layout(&cfg.robot.feet);
    let dim = gait_env::privileged_len(cfg.robot.feet.len());
    assert_eq!((layout.len(), dim), (20, 20));
    let e = LocomotionEnv::new(&gait_model::builtin::go2(), cfg).unwrap();
    let column = |k: usize| -> Vec<f32> { e.privileged().chunks(dim).map(|p| p[k]).collect() };
    let name = |k: usize| layout[k].0.as_str();
    assert_eq!(name(4), "contact_FL");
    assert_eq!(name(7), "contact_RR");
    let spread = |x: &[f32]| {
        x.iter().fold(f32::MIN, |m, &f| m.max(f)) - x.iter().fold(f32::MAX, |m, &f| m.min(f))
    };
    // Friction (μ − 0.8) / 0.4, damping d / 1.5, latency L − 1: each the
    // episode's own draw, inside the configured range.
    // Column k unscaled (`offset + scale · x`) lies in `range` and differs
    // between environments by more than `min_spread`.
    let drawn = |k: usize, label: &str, offset: f32, scale: f32, range: [f32; 2], min_spread| {
        assert_eq!(name(k), label);
        let x: Vec<f32> = column(k).iter().map(|x| offset + scale * x).collect();
        assert!(
            x.iter()
                .all(|&v| (range[0] - 1e-6..=range[1] + 1e-6).contains(&v)),
            "{label}: {x:?}"
        );
        assert!(spread(&x) > min_spread, "{label} per environment: {x:?}");
    };
    drawn(8, "friction", 0.8, 0.4, [0.4, 1.2], 0.5);
    drawn(16, "damping", 0.0, 1.5, [0.5, 2.5], 1.2);
    assert_eq!(name(19), "latency");
    assert!(column(19).iter().all(|&l| (-0.5..=0.5).contains(&l)));
    // Unrandomised: nominal gains, no added mass, SPEC's armature 0.1 kg·m².
    assert!(column(9).iter().chain(&column(12)).all(|&x| x.abs() < 1e-6));
    assert!(column(18).iter().all(|&a| (a - 9.0).abs() < 1e-5));
    // The robot starts in the air at rest: no foot contacts, zero base
    // velocity, the base (init − nominal) × 4 above the nominal height.
    for p in e.privileged().chunks(dim) {
        assert!(p[..3].iter().chain(&p[4..8]).all(|&x| x == 0.0), "{p:?}");
        assert!((p[3] as f64 - 4.0 * (init - nominal)).abs() < 1e-5, "{p:?}");
    }
}

/// Each environment's action moves that environment's robot and no other,
/// and its observations see it: the index the learner uses is the world's.
#[test]
fn each_environment_observes_and_actuates_its_own_robot() {
    let n = 20;
    let mut e = env(n);
    e.reset_all();
    let nj = e.num_actions();
    let zero = vec![0.0f32; n * nj];
    for _ in 0..30 {
        e.step(&zero).unwrap();
    }
    let mut actions = zero.clone();
    // Environment 13: the first policy joint (FR hip) pushed out by 0.25 rad.
    actions[13 * nj] = 1.0;
    for _ in 0..30 {
        e.step(&actions).unwrap();
    }
    let obs = e.observations();
    for w in 0..n {
        let hip = obs[w * OBS_DIM + 12];
        if w == 13 {
            assert!(
                (hip - 0.25).abs() < 0.08,
                "env 13 observes its hip at {hip}"
            );
        } else {
            assert!(hip.abs() < 0.05, "env {w} observes its hip at {hip}");
        }
    }
}

/// Held commands (`EnvConfig::held_commands`) stay as set: past the
/// resampling time and over a reset after a fall.
#[test]
fn held_commands_survive_resampling_and_resets() {
    let mut cfg = EnvConfig {
        num_envs: 2,
        threads: 1,
        ..EnvConfig::preset("seed").unwrap().held_commands()
    };
    // Resets often: any 2° tilt ends the episode.
    cfg.episode.max_tilt_deg = 2.0;
    let mut e = LocomotionEnv::new(&gait_model::builtin::go2(), cfg).unwrap();
    e.reset_all();
    let nominal = e.config().robot.nominal_height;
    assert_eq!(e.command(0), [0.0, 0.0, 0.0, nominal], "starts standing");
    let command = [0.7, -0.2, 0.4, 0.32];
    e.set_command(1, command);
    let nj = e.num_actions();
    // Past the 4 s resampling time, with wild actions that make robots fall.
    let mut resets = 0;
    for k in 0..300 {
        let a: Vec<f32> = (0..2 * nj)
            .map(|i| if (i + k) % 2 == 0 { 4.0 } else { -4.0 })
            .collect();
        e.step(&a).unwrap();
        resets += usize::from(e.terminated()[1]);
        assert_eq!(e.command(1), command, "step {k}");
    }
    assert!(resets > 0, "the test needs a reset to happen");
    e.reset_all();
    assert_eq!(e.command(1), command);
}

/// A base pitched `deg` degrees, 0.45 m up, legs in the default pose
/// (the quaternion is stored x, y, z, w).
fn pitched(deg: f64) -> Vec<f32> {
    let half = (deg / 2.0).to_radians();
    let mut q = vec![
        0.0,
        0.0,
        0.45,
        0.0,
        half.sin() as f32,
        0.0,
        half.cos() as f32,
    ];
    let go2 = gait_model::builtin::go2();
    q.extend(
        gait_model::builtin::go2_default_pose(&go2)
            .iter()
            .map(|&x| x as f32),
    );
    q
}

#[test]
fn a_jump_has_its_own_tilt_limit_and_the_task_can_change_between_steps() {
    let mut e = env(2);
    // The seed's limits: 10° walking or jumping.
    assert_eq!(e.config().episode.jump_max_tilt_deg, 10.0);
    let mut task = e.config().clone();
    task.episode.jump_max_tilt_deg = 25.0;
    e.set_task(task.clone()).unwrap();
    assert_eq!(e.config().episode.jump_max_tilt_deg, 25.0);
    // 20°: past walking's limit, inside the jump's.
    for env in 0..2 {
        e.set_state(env, &pitched(20.0), &[0.0; 18]);
    }
    e.trigger_jump(0, 0.5);
    e.step(&[0.0; 24]).unwrap();
    assert!(!e.terminated()[0], "jumping at 20° goes on");
    assert!(e.terminated()[1], "walking at 20° ends");
    // 30°: past the jump's limit too.
    e.set_state(0, &pitched(30.0), &[0.0; 18]);
    e.step(&[0.0; 24]).unwrap();
    assert!(e.terminated()[0]);

    // A shorter episode takes effect at once; the robot may not change.
    task.episode.length_s = 0.1;
    e.set_task(task.clone()).unwrap();
    let mut truncated_at = None;
    for step in 1..=10 {
        e.step(&[0.0; 24]).unwrap();
        if e.truncated()[1] && truncated_at.is_none() {
            truncated_at = Some(step);
        }
    }
    assert!(truncated_at.is_some_and(|s| s <= 5), "{truncated_at:?}");
    let mut rebuilt = task.clone();
    rebuilt.sim.substeps = 8;
    let err = e.set_task(rebuilt).unwrap_err().to_string();
    assert!(err.contains("`sim`"), "{err}");
    let mut other_robot = task.clone();
    other_robot.robot.set_uniform_gains(40.0, 0.5);
    let err = e.set_task(other_robot).unwrap_err().to_string();
    assert!(err.contains("`robot`"), "{err}");
    let mut more = task;
    more.num_envs = 3;
    assert!(e
        .set_task(more)
        .unwrap_err()
        .to_string()
        .contains("num_envs"));
}

/// A ballistic hop, scripted: once the take-off begins the base is thrown
/// up at 1 m/s from 0.5 m, so its peak is 0.5 + 1²/(2g) = 0.551 m. The
/// apex bonus is paid once, on the touchdown step, for that peak: the
/// per-step rewards of a run with the bonus and one without differ there
/// and nowhere else.
#[test]
fn the_apex_bonus_is_paid_once_at_touchdown_for_the_peak() {
    let with_bonus = |weight: f64| {
        let mut cfg = EnvConfig {
            num_envs: 1,
            threads: 1,
            ..EnvConfig::preset("seed").unwrap()
        };
        cfg.commands.jump_rate = 0.0;
        cfg.episode.jump_max_tilt_deg = 45.0;
        cfg.jump.apex_weight = weight;
        cfg.jump.apex_sigma = 0.1;
        LocomotionEnv::new(&gait_model::builtin::go2(), cfg).unwrap()
    };
    let run = |e: &mut LocomotionEnv| {
        e.reset_all();
        e.set_state(0, &pitched(0.0), &[0.0; 18]);
        e.trigger_jump(0, 0.6);
        let mut rewards = Vec::new();
        let mut thrown = false;
        let mut landed_at = None;
        for step in 0..60 {
            if !thrown && e.jump_state(0).phase == JumpPhase::TakeOff {
                let mut q = pitched(0.0);
                q[2] = 0.5;
                let mut v = [0.0f32; 18];
                v[2] = 1.0;
                e.set_state(0, &q, &v);
                thrown = true;
            }
            e.step(&[0.0; 12]).unwrap();
            assert!(!e.terminated()[0]);
            rewards.push(e.rewards()[0]);
            if landed_at.is_none() && thrown && e.jump_state(0).phase == JumpPhase::Landing {
                landed_at = Some(step);
            }
        }
        (rewards, landed_at.expect("the hop lands"), e.jump_state(0))
    };
    let (plain, landed, _) = run(&mut with_bonus(0.0));
    let (paid, landed_too, state) = run(&mut with_bonus(50.0));
    assert_eq!(landed, landed_too);
    let peak = 0.5 + 1.0 / (2.0 * 9.81);
    assert!((state.peak - peak).abs() < 0.005, "peak {}", state.peak);
    let bonus = 50.0 * (-(0.6 - state.peak).powi(2) / 0.01).exp();
    for (step, (a, b)) in paid.iter().zip(&plain).enumerate() {
        let want = if step == landed { bonus } else { 0.0 };
        assert!(
            ((a - b) as f64 - want).abs() < 1e-3,
            "step {step}: {a} − {b}, want {want}"
        );
    }
}

/// `jump_recovery_s` keeps the jump's tilt limit for a while after the
/// jump ends; without it walking's limit applies at once.
#[test]
fn the_jump_tilt_limit_holds_through_the_recovery_time() {
    let survives = |recovery_s: f64| {
        let mut e = env(1);
        let mut task = e.config().clone();
        task.episode.jump_max_tilt_deg = 30.0;
        task.episode.jump_recovery_s = recovery_s;
        task.jump.landing_s = 0.1;
        e.set_task(task).unwrap();
        e.set_state(0, &pitched(0.0), &[0.0; 18]);
        e.trigger_jump(0, 0.5);
        // Prepare 0.3 s, take-off 0.3 s without rising, landing 0.1 s.
        for _ in 0..40 {
            e.step(&[0.0; 12]).unwrap();
            if !e.jump_state(0).active() {
                break;
            }
        }
        assert!(!e.jump_state(0).active());
        e.set_state(0, &pitched(20.0), &[0.0; 18]);
        e.step(&[0.0; 12]).unwrap();
        !e.terminated()[0]
    };
    assert!(survives(1.0), "20° just after a jump, 1 s of recovery");
    assert!(!survives(0.0), "20° just after a jump, no recovery");
}

/// The Go2 reflected in its x–z plane, by hand: y, the quaternion's x and
/// z, the base's lateral velocity and its roll and yaw rates flip; each
/// joint takes its mirror joint's value, negated for the hips (x axes).
fn mirrored_state(go2: &gait_model::Model, q: &[f32], v: &[f32]) -> (Vec<f32>, Vec<f32>) {
    let names: Vec<String> = go2.joints().map(|j| j.name.clone()).collect();
    let mut mq = q.to_vec();
    let mut mv = v.to_vec();
    mq[1] = -q[1];
    mq[3] = -q[3];
    mq[5] = -q[5];
    mv[1] = -v[1];
    mv[3] = -v[3];
    mv[5] = -v[5];
    for (m, name) in names.iter().enumerate() {
        let other = name
            .replace("FL_", "fr_")
            .replace("FR_", "FL_")
            .replace("fr_", "FR_");
        let other = other
            .replace("RL_", "rr_")
            .replace("RR_", "RL_")
            .replace("rr_", "RR_");
        let o = names.iter().position(|n| *n == other).unwrap();
        let sign = if name.contains("hip") { -1.0 } else { 1.0 };
        mq[7 + m] = sign * q[7 + o];
        mv[6 + m] = sign * v[6 + o];
    }
    (mq, mv)
}

fn apply(index: &[usize], sign: &[f32], x: &[f32]) -> Vec<f32> {
    index.iter().zip(sign).map(|(&i, &s)| s * x[i]).collect()
}

#[test]
fn the_mirror_of_an_observation_is_the_observation_of_the_mirrored_robot() {
    for (history, lin_vel) in [(0, false), (2, false), (1, true)] {
        mirror_check(history, lin_vel);
    }
}

/// With `history` frames: the mirror map of the whole observation, history
/// frames included (and the base velocity with `lin_vel`), against the
/// observation of a mirrored robot.
fn mirror_check(history: usize, lin_vel: bool) {
    let go2 = gait_model::builtin::go2();
    let mut cfg = EnvConfig {
        num_envs: 2,
        threads: 1,
        ..EnvConfig::preset("seed").unwrap()
    };
    cfg.observation.history_steps = history;
    cfg.observation.base_lin_vel = lin_vel;
    let mut e = LocomotionEnv::new(&go2, cfg).unwrap();
    let d = e.obs_dim();
    assert_eq!(d, 48 + history * 42 + if lin_vel { 3 } else { 0 });
    let mirror = e.mirror().unwrap().clone();
    // A tilted, turning, moving robot with bent legs, in the air.
    let default = gait_model::builtin::go2_default_pose(&go2);
    let mut q = vec![0.3, 0.2, 0.5];
    let quat = glam::DQuat::from_euler(glam::EulerRot::ZYX, 0.4, 0.15, -0.2);
    q.extend([quat.x, quat.y, quat.z, quat.w].map(|x| x as f32));
    q.extend(
        default
            .iter()
            .enumerate()
            .map(|(k, &x)| (x + 0.05 * (k as f64 - 5.0)) as f32),
    );
    let v: Vec<f32> = (0..18).map(|k| 0.1 * ((k * 7 % 11) as f32 - 5.0)).collect();
    let (mq, mv) = mirrored_state(&go2, &q, &v);
    e.set_state(0, &q, &v);
    e.set_state(1, &mq, &mv);
    e.set_command(0, [0.8, 0.3, -0.6, 0.28]);
    e.set_command(1, [0.8, -0.3, 0.6, 0.28]);
    let action: Vec<f32> = (0..12).map(|k| 0.1 * k as f32 - 0.5).collect();
    e.set_last_action(0, &action);
    e.set_last_action(
        1,
        &apply(&mirror.action_index, &mirror.action_sign, &action),
    );
    e.refresh_observations();
    let obs = e.observations();
    let expected = apply(
        &mirror.observation_index,
        &mirror.observation_sign,
        &obs[..d],
    );
    for k in 0..d {
        assert!(
            (obs[d + k] - expected[k]).abs() < 1e-5,
            "observation {k}: {} against the mirror's {}",
            obs[d + k],
            expected[k]
        );
    }

    // The physics agrees: mirrored actions keep the two robots mirrored
    // through a second of standing, stepping and touching the ground.
    let (mut q0, v0) = (q.clone(), vec![0.0f32; 18]);
    q0[..7].copy_from_slice(&[0.0, 0.0, 0.35, 0.0, 0.0, 0.0, 1.0]);
    let (mq0, mv0) = mirrored_state(&go2, &q0, &v0);
    e.set_state(0, &q0, &v0);
    e.set_state(1, &mq0, &mv0);
    let mut worst: f32 = 0.0;
    for step in 0..50 {
        let a: Vec<f32> = (0..12)
            .map(|k| 0.6 * ((0.3 * step as f32 + k as f32).sin()))
            .collect();
        let mut both = a.clone();
        both.extend(apply(&mirror.action_index, &mirror.action_sign, &a));
        e.step(&both).unwrap();
        assert!(!e.terminated()[0] && !e.terminated()[1], "step {step}");
        let obs = e.observations();
        let expected = apply(
            &mirror.observation_index,
            &mirror.observation_sign,
            &obs[..d],
        );
        for k in 0..d {
            worst = worst.max((obs[d + k] - expected[k]).abs());
        }
    }
    assert!(
        worst < 1e-2,
        "history {history}: the mirrored robot drifted apart by {worst}"
    );
}

/// The base-velocity block is the base's velocity in its own frame, × 2:
/// checked against the world-frame displacement of a robot in free flight
/// over one step (no rotation, no joint motion, so its horizontal velocity
/// is constant), turned into the base frame by hand.
#[test]
fn the_base_velocity_block_is_the_velocity_in_the_base_frame() {
    let go2 = gait_model::builtin::go2();
    let mut cfg = EnvConfig {
        num_envs: 1,
        threads: 1,
        ..EnvConfig::preset("seed").unwrap()
    };
    cfg.observation.history_steps = 1;
    cfg.observation.base_lin_vel = true;
    cfg.robot.height_range = [0.1, 5.0];
    cfg.episode.max_tilt_deg = 90.0;
    let mut e = LocomotionEnv::new(&go2, cfg.clone()).unwrap();
    assert_eq!(e.obs_dim(), 48 + 42 + 3);
    let yaw: f64 = 0.7;
    let default = gait_model::builtin::go2_default_pose(&go2);
    let mut q = vec![1.0, 2.0, 3.0];
    let quat = glam::DQuat::from_rotation_z(yaw);
    q.extend([quat.x, quat.y, quat.z, quat.w].map(|x| x as f32));
    q.extend(default.iter().map(|&x| x as f32));
    let mut v = vec![0.0f32; 18];
    (v[0], v[1], v[2]) = (0.4, -0.3, 0.2);
    e.set_state(0, &q, &v);
    e.set_last_action(0, &[0.0; 12]);
    e.refresh_observations();
    let seen: Vec<f64> = e.observations()[90..93]
        .iter()
        .map(|&x| x as f64 / 2.0)
        .collect();
    e.step(&[0.0; 12]).unwrap();
    let (q1, _) = e.state(0);
    let dt = cfg.sim.dt;
    let (dx, dy) = ((q1[0] as f64 - 1.0) / dt, (q1[1] as f64 - 2.0) / dt);
    // The world displacement turned back by the yaw: the base frame's.
    let (s, c) = yaw.sin_cos();
    let (bx, by) = (c * dx + s * dy, -s * dx + c * dy);
    assert!(
        (seen[0] - bx).abs() < 2e-3 && (seen[1] - by).abs() < 2e-3,
        "observed ({}, {}), flew ({bx}, {by}) m/s",
        seen[0],
        seen[1]
    );
    assert!((seen[2] - 0.2).abs() < 1e-6, "vz {}", seen[2]);
    let c = gait_env::deploy::contract(&go2, &cfg).unwrap();
    let b = c
        .observation
        .iter()
        .find(|b| b.name == "base_lin_vel")
        .expect("the contract names the block");
    assert_eq!((b.start, b.size, b.scale.clone()), (90, 3, vec![2.0; 3]));
    assert_eq!(c.policy.obs_dim, 93);
}

/// History frames: after a reset every frame is the present one; after a
/// step the newest frame is the last observation's, and the older ones move
/// back one place. A refresh without a step leaves them where they are.
#[test]
fn history_frames_hold_the_observations_of_past_steps() {
    let mut cfg = EnvConfig {
        num_envs: 2,
        threads: 1,
        ..EnvConfig::preset("seed").unwrap()
    };
    cfg.observation.history_steps = 3;
    let mut e = LocomotionEnv::new(&gait_model::builtin::go2(), cfg).unwrap();
    let (d, f) = (e.obs_dim(), 42);
    assert_eq!(d, 48 + 3 * f);
    // A frame: angular velocity, gravity, joint angles, velocities, action.
    let frame = |o: &[f32]| -> Vec<f32> { o[..6].iter().chain(&o[12..48]).copied().collect() };
    let first = e.observations()[..d].to_vec();
    for k in 0..3 {
        assert_eq!(
            first[48 + k * f..48 + (k + 1) * f],
            frame(&first)[..],
            "frame {k} after reset"
        );
    }
    let mut seen = vec![first];
    for step in 0..4 {
        let a: Vec<f32> = (0..24).map(|k| 0.3 * ((step + k) as f32).sin()).collect();
        e.step(&a).unwrap();
        let o = e.observations()[..d].to_vec();
        assert_ne!(o[..48], seen[seen.len() - 1][..48], "the robot moved");
        for k in 0..3 {
            // Frame k is the observation k + 1 steps back (the first one
            // repeated before there were that many).
            let back = &seen[seen.len().saturating_sub(k + 1)];
            assert_eq!(
                o[48 + k * f..48 + (k + 1) * f],
                frame(back)[..],
                "step {step}, frame {k}"
            );
        }
        seen.push(o);
    }
    e.refresh_observations();
    assert_eq!(e.observations()[48..d], seen[seen.len() - 1][48..]);
}

/// The deploy contract of a task with history frames: every number of the
/// observation belongs to exactly one block, the present blocks come first
/// (SPEC's 48), and each history frame repeats them, but the commands, at
/// 48 + 42 (k − 1) with `steps_ago` k.
#[test]
fn the_deploy_contract_lays_out_history_frames() {
    let mut cfg = EnvConfig::preset("seed").unwrap();
    cfg.observation.history_steps = 2;
    let go2 = gait_model::builtin::go2();
    let c = gait_env::deploy::contract(&go2, &cfg).unwrap();
    assert_eq!(c.policy.obs_dim, 48 + 2 * 42);
    let mut owner = vec![None; c.policy.obs_dim];
    for (b, block) in c.observation.iter().enumerate() {
        assert_eq!(block.scale.len(), block.size, "{}", block.name);
        for slot in &mut owner[block.start..block.start + block.size] {
            assert!(slot.replace(b).is_none(), "{} overlaps", block.name);
        }
    }
    assert!(
        owner.iter().all(Option::is_some),
        "every number has a block"
    );
    let names = |k: usize| -> Vec<(&str, usize)> {
        c.observation
            .iter()
            .filter(|b| b.steps_ago == k)
            .map(|b| (b.name.as_str(), b.start))
            .collect()
    };
    assert_eq!(
        names(0),
        [
            ("base_ang_vel", 0),
            ("projected_gravity", 3),
            ("commands", 6),
            ("dof_pos", 12),
            ("dof_vel", 24),
            ("last_action", 36)
        ]
    );
    for k in 1..=2 {
        let at = 48 + 42 * (k - 1);
        assert_eq!(
            names(k),
            [
                ("base_ang_vel", at),
                ("projected_gravity", at + 3),
                ("dof_pos", at + 6),
                ("dof_vel", at + 18),
                ("last_action", at + 30)
            ]
        );
    }
}

/// The trot term under `trot_gate = "tracking"`: in lockstep with a world
/// gated on the command only (the same seed and actions: rewards do not
/// move the robot), every step pays the command-gated trot × the
/// linear-velocity kernel exp(−|c − v_b|²/σ²), worked out here from the
/// base's velocity in its own frame after the step.
#[test]
fn the_tracking_gate_pays_the_trot_by_the_velocity_kernel() {
    use gait_env::config::TrotGate;
    let go2 = gait_model::builtin::go2();
    let mut cfg = EnvConfig {
        num_envs: 1,
        threads: 1,
        ..EnvConfig::preset("seed").unwrap()
    };
    // The trot term alone.
    let r = &mut cfg.rewards;
    (r.lin_vel, r.yaw_rate, r.height, r.action_rate) = (0.0, 0.0, 0.0, 0.0);
    (r.pose, r.vertical_velocity, r.torque, r.orientation) = (0.0, 0.0, 0.0, 0.0);
    r.trot = 0.5;
    r.kernel = gait_env::rewards::KernelForm::SigmaSquared;
    cfg.commands.jump_rate = 0.0;
    cfg.commands.resample_s = 1e6;
    let mut tracking = cfg.clone();
    tracking.rewards.trot_gate = TrotGate::Tracking;
    let (sigma, dt) = (cfg.rewards.lin_vel_sigma, cfg.sim.dt);
    let mut by_command = LocomotionEnv::new(&go2, cfg).unwrap();
    let mut by_tracking = LocomotionEnv::new(&go2, tracking).unwrap();
    let command = [0.3, 0.1, 0.0, 0.3];
    let mut state = 99u64;
    let mut actions = [0.0f32; 12];
    let (mut trotted, mut partial) = (0, 0);
    for step in 0..600 {
        // A trot by hand: the diagonal pairs (FR with RL, FL with RR, in
        // the policy's order FR FL RR RL) lift in turns, thigh forward and
        // calf folded, every 0.2 s, with noise for varied speeds.
        let lifted = (step / 10) % 2;
        for (k, a) in actions.iter_mut().enumerate() {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let noise = ((state >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 0.5;
            let (leg, joint) = (k / 3, k % 3);
            let pair = usize::from(leg == 1 || leg == 2);
            let swing = [0.0, 1.0, -2.0][joint] * f32::from(u8::from(pair == lifted));
            *a = swing + noise;
        }
        by_command.set_command(0, command);
        by_tracking.set_command(0, command);
        by_command.step(&actions).unwrap();
        by_tracking.step(&actions).unwrap();
        let (rc, rt) = (
            by_command.rewards()[0] as f64,
            by_tracking.rewards()[0] as f64,
        );
        assert!(rc == 0.0 || (rc - 0.5 * dt).abs() < 1e-7, "trot term {rc}");
        if by_command.terminated()[0] || by_command.truncated()[0] {
            continue;
        }
        let (_, v) = by_tracking.state(0);
        let e2 = (command[0] - v[0] as f64).powi(2) + (command[1] - v[1] as f64).powi(2);
        let kernel = (-e2 / (sigma * sigma)).exp();
        assert!(
            (rt - rc * kernel).abs() <= 1e-5 * rc * kernel + 1e-12,
            "paid {rt}, expected {rc} × {kernel}"
        );
        if rc > 0.0 {
            trotted += 1;
            partial += (0.05..0.95).contains(&kernel) as usize;
        }
    }
    // Enough trotting steps, and kernels away from 0 and 1, to tell a gate
    // from none.
    assert!(
        trotted >= 10 && partial >= 5,
        "{trotted} trot steps, {partial} partial"
    );
}
