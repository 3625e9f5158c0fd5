//! `gait env --describe` and `gait bench env`.

use std::fmt::Write;
use std::time::Instant;

use anyhow::{Context, Result};
use gait_env::{base_obs_len, EnvConfig, LocomotionEnv};
use serde::Serialize;

use crate::stats::median;

/// What `gait env --describe` prints: the observation, the rewards, the
/// jump machine, commands, episode and randomisation of a task.
pub fn describe(cfg: &EnvConfig) -> String {
    let mut s = String::new();
    describe_observation(&mut s, cfg);
    describe_rewards(&mut s, cfg);
    describe_task(&mut s, cfg);
    describe_randomisation(&mut s, cfg);
    s
}

fn describe_observation(s: &mut String, cfg: &EnvConfig) {
    let o = &cfg.observation;
    let robot = &cfg.robot;
    // Without the model, the joints are the robot file's order (empty: the
    // URDF's, which `gait robot check` lists).
    let nj = robot.joint_order.len().max(1);
    let frame = gait_env::env::history_frame_len(nj);
    let base = base_obs_len(nj);
    let _ = writeln!(
        s,
        "robot '{}' ({}): action scale {}, feet {}",
        robot.name,
        robot.urdf,
        robot.action_scale,
        robot.feet.join(", ")
    );
    let scan = o.scan.len();
    let actor_scan = if o.height_scan.actor() { scan } else { 0 };
    let _ = writeln!(
        s,
        "observation ({} numbers, joints in policy order):",
        o.actor_len(nj)
    );
    let joints = if robot.joint_order.is_empty() {
        "the URDF's order".to_string()
    } else {
        robot.joint_order.join(", ")
    };
    let span = |a: usize, b: usize| format!("{a}..{b}");
    let rows = [
        (
            "0..3",
            "base angular velocity (base frame)".to_string(),
            format!("{}", o.ang_vel_scale),
        ),
        (
            "3..6",
            "projected gravity (base frame)".to_string(),
            format!("{}", o.gravity_scale),
        ),
        (
            "6..12",
            "commands: vx, vy, ωz, height, jump active, jump phase".to_string(),
            format!("{:?}", o.command_scales),
        ),
        (
            &*span(12, 12 + nj),
            "joint positions − default pose".to_string(),
            format!("{}", o.dof_pos_scale),
        ),
        (
            &*span(12 + nj, 12 + 2 * nj),
            "joint velocities".to_string(),
            format!("{}", o.dof_vel_scale),
        ),
        (
            &*span(12 + 2 * nj, base),
            "previous action".to_string(),
            format!("{}", o.action_scale),
        ),
    ];
    for (slice, what, scale) in rows {
        let _ = writeln!(s, "  {slice:<7} {what:<52} × {scale}");
    }
    for k in 1..=o.history_steps {
        let start = base + (k - 1) * frame;
        let _ = writeln!(
            s,
            "  {:<7} {:<52} × the same",
            format!("{start}..{}", start + frame),
            format!("{k} step(s) before: ang. velocity, gravity, joints, action")
        );
    }
    let scan_rows = format!(
        "height scan: {} × {} points over {} × {} m, yaw-aligned, x inner; base z − ground z − {}, clipped ±{}",
        o.scan.points[0], o.scan.points[1], o.scan.size[0], o.scan.size[1], o.scan.offset, o.scan.clip
    );
    if o.base_lin_vel {
        let start = o.lin_vel_start(nj);
        let _ = writeln!(
            s,
            "  {:<7} {:<52} × {}",
            format!("{start}..{}", start + 3),
            "base linear velocity (base frame; a state estimate)",
            o.lin_vel_scale
        );
    }
    if actor_scan > 0 {
        let start = o.scan_start(nj);
        let _ = writeln!(
            s,
            "  {:<7} {:<52} × {}",
            format!("{start}..{}", start + scan),
            "height scan (below)",
            o.height_scan_scale
        );
    }
    let _ = writeln!(s, "  joints: {joints}");
    if o.height_scan != gait_env::config::ScanUse::Off {
        let _ = writeln!(s, "  {scan_rows}; to the {:?}", o.height_scan);
    }
    let g = &cfg.ground;
    match g.kind {
        gait_env::config::GroundKind::Plane => {
            let _ = writeln!(s, "  ground: the plane z = 0");
        }
        gait_env::config::GroundKind::Terrain => {
            let t = &g.terrain;
            let _ = writeln!(
                s,
                "  ground: terrain, {} levels × {} columns of {} m tiles at {} m / {} m; curriculum {}",
                t.levels, t.columns, t.tile_m, t.horizontal_scale, t.vertical_scale, g.curriculum
            );
        }
    }
    let _ = writeln!(s, "  noise: {}", o.noise);
    if o.privileged {
        let critic_scan = if o.height_scan.critic() { scan } else { 0 };
        // With the scan in both, the critic's copy of the policy's
        // observation stops before the scan (`LocomotionEnv::critic_obs_dim`).
        let after = if o.height_scan.actor() && critic_scan > 0 {
            "after the policy's without its scan"
        } else {
            "after the policy's"
        };
        let _ = writeln!(
            s,
            "privileged observation (the critic's, {after}; {} numbers):",
            gait_env::privileged_len(robot.feet.len()) + critic_scan
        );
        for (name, unit) in gait_env::privileged_layout(&robot.feet) {
            let _ = writeln!(s, "  {name:<18} {unit}");
        }
        if critic_scan > 0 {
            let _ = writeln!(
                s,
                "  {:<18} {critic_scan} numbers × {}",
                "height_scan", o.height_scan_scale
            );
        }
    } else {
        let _ = writeln!(
            s,
            "  the critic reads the policy's observation (no privileged one)"
        );
    }
}

fn describe_rewards(s: &mut String, cfg: &EnvConfig) {
    let r = &cfg.rewards;
    let _ = writeln!(
        s,
        "\nreward terms (weight per second, × dt = {} per step; kernel {:?}):",
        cfg.sim.dt, r.kernel
    );
    let terms = [
        (
            "lin_vel",
            r.lin_vel,
            format!("exp(−‖v_cmd,xy − v_xy‖²/σ²), σ {}", r.lin_vel_sigma),
        ),
        (
            "yaw_rate",
            r.yaw_rate,
            format!("exp(−(ω_cmd − ω_z)²/σ²), σ {}", r.yaw_rate_sigma),
        ),
        (
            "height",
            r.height,
            format!("exp(−(h_cmd − h)²/σ²), σ {}", r.height_sigma),
        ),
        ("action_rate", r.action_rate, "‖a_t − a_t−1‖²".into()),
        ("pose", r.pose, "Σ (q − q_default)²".into()),
        (
            "vertical_velocity",
            r.vertical_velocity,
            "v_z² (not while jumping)".into(),
        ),
        ("torque", r.torque, "Σ τ²".into()),
        ("orientation", r.orientation, "roll² + pitch²".into()),
        (
            "feet_air_time",
            r.feet_air_time,
            format!(
                "Σ (air time − {} s) over feet landing, while moving",
                r.air_time_target
            ),
        ),
        (
            "foot_slip",
            r.foot_slip,
            "Σ ‖v_foot,xy‖² over feet on the ground".into(),
        ),
        (
            "penalised_contact",
            r.penalised_contact,
            format!(
                "robot.penalise_contacts bodies on the ground ({:?})",
                cfg.robot.penalise_contacts
            ),
        ),
        (
            "joint_limit",
            r.joint_limit,
            format!(
                "Σ rad past the middle {} of each range",
                r.soft_limit_fraction
            ),
        ),
        ("joint_acceleration", r.joint_acceleration, "Σ q̈²".into()),
    ];
    for (name, w, what) in terms {
        let _ = writeln!(s, "  {name:<18} {w:>9} {what}");
    }
}

/// The jump machine, the commands and the episode.
fn describe_task(s: &mut String, cfg: &EnvConfig) {
    let j = &cfg.jump;
    let _ = writeln!(
        s,
        "  jump_takeoff       {:>9} exp(−(h_jump − h)²/σ²), σ {}, + {} · 1[v_z > 0] v_z",
        j.height_weight, j.height_sigma, j.velocity_weight
    );
    if j.apex_weight != 0.0 {
        let _ = writeln!(
            s,
            "  + apex bonus       {:>9} exp(−(h_jump − h_peak)²/σ²), σ {}, once per jump{}",
            j.apex_weight,
            j.apex_sigma,
            if j.apex_needs_flight {
                ", only after every foot left the ground"
            } else {
                ""
            }
        );
    }
    if j.takeoff_speed_weight != 0.0 {
        let _ = writeln!(
            s,
            "  + take-off speed   {:>9} min(v_peak / √(2 g (h_jump − h_start)), 1), once per jump",
            j.takeoff_speed_weight
        );
    }
    let _ = writeln!(
        s,
        "  jump_landing       {:>9} exp(−‖v‖²/σ²), σ {}",
        j.landing_weight, j.landing_sigma
    );
    let _ = writeln!(
        s,
        "  jump states: prepare {} s (pose, orientation × {}), take-off ≤ {} s, landing ≤ {} s (orientation × {}); tracking × {} while jumping",
        j.prepare_s,
        j.prepare_penalty_scale,
        j.takeoff_s,
        j.landing_s,
        j.landing_orientation_scale,
        j.tracking_scale
    );
    let c = &cfg.commands;
    let _ = writeln!(
        s,
        "\ncommands (resampled every {} s and at reset):",
        c.resample_s
    );
    let _ = writeln!(
        s,
        "  vx {:?} m/s, vy {:?} m/s, ωz {:?} rad/s, height {:?} m (standing {} m)",
        c.vx, c.vy, c.wz, cfg.robot.height_range, cfg.robot.nominal_height
    );
    let _ = writeln!(
        s,
        "  standing still: {} of resamples; jumps: {} per second, apex {:?} m",
        c.standing_share, c.jump_rate, c.jump_apex
    );
    let e = &cfg.episode;
    let _ = writeln!(
        s,
        "\nepisodes: {} s; terminate beyond {}° roll or pitch, on ground contact of {:?}, or a non-finite state",
        e.length_s, e.max_tilt_deg, cfg.robot.terminate_contacts
    );
}

fn describe_randomisation(s: &mut String, cfg: &EnvConfig) {
    let r = &cfg.randomization;
    let _ = writeln!(s, "\nrandomisation (per episode and world; off: nominal):");
    for (name, x, unit) in [
        ("joint damping", r.damping, "N·m·s/rad"),
        ("joint friction loss", r.frictionloss, "N·m"),
        ("joint armature", r.armature, "kg·m²"),
        ("latency", r.latency_steps, "policy steps"),
        ("Kp scale", r.kp_scale, ""),
        ("Kd scale", r.kd_scale, ""),
        ("motor strength", r.motor_strength, ""),
        ("ground friction", r.friction, ""),
        ("added base mass", r.added_base_mass, "kg"),
        ("base centre of mass", r.base_com_offset, "m per axis"),
    ] {
        let range = if x.enabled {
            format!("{:?} {unit}", x.range)
        } else {
            "off".into()
        };
        let _ = writeln!(s, "  {name:<20} {range}");
    }
    let _ = writeln!(
        s,
        "  pushes               {}",
        if r.pushes {
            format!(
                "up to {} m/s every {} s",
                r.push_velocity, r.push_interval_s
            )
        } else {
            "off".into()
        }
    );
}

#[derive(Serialize)]
struct EnvBench {
    envs: usize,
    threads: usize,
    physics_ms_per_step: f64,
    env_ms_per_step: f64,
    /// The environment's own work over the physics time.
    overhead_fraction: f64,
    env_steps_per_s: f64,
}

/// Times env.step (physics and task) against the physics alone, on the same
/// environments, interleaved so that both see the same machine.
pub fn bench(mut cfg: EnvConfig, json: bool) -> Result<String> {
    cfg.num_envs = 4096;
    let go2 = gait_model::builtin::go2();
    let mut env = LocomotionEnv::new(&go2, cfg.clone())?;
    let (n, na) = (env.num_envs(), env.num_actions());
    let actions = vec![0.0f32; n * na];
    // A bare simulator with the same settings: the physics reference.
    let mut sim = gait_sim::Sim::<gait_sim::TrainPack>::new(
        &go2,
        env.sim().config().clone(),
        n,
        cfg.threads,
    )?;
    let stand = gait_model::builtin::go2_default_pose(&go2);
    let mut q: Vec<f32> = vec![0.0, 0.0, 0.42, 0.0, 0.0, 0.0, 1.0];
    q.extend(stand.iter().map(|&x| x as f32));
    let targets: Vec<f32> = (0..n)
        .flat_map(|_| stand.iter().map(|&x| x as f32))
        .collect();
    for w in 0..n {
        sim.set_state(w, &q, &[0.0; 18]);
    }
    let (mut physics, mut whole) = (Vec::new(), Vec::new());
    for round in 0..40 {
        let t = Instant::now();
        sim.set_all_targets(&targets);
        sim.step();
        let p = t.elapsed().as_secs_f64();
        let t = Instant::now();
        env.step(&actions)?;
        let e = t.elapsed().as_secs_f64();
        if round >= 5 {
            physics.push(p);
            whole.push(e);
        }
    }
    let (p, e) = (
        median(&physics).context("bench env: no timed round")?,
        median(&whole).context("bench env: no timed round")?,
    );
    let report = EnvBench {
        envs: n,
        threads: if cfg.threads == 0 {
            rayon::current_num_threads()
        } else {
            cfg.threads
        },
        physics_ms_per_step: p * 1e3,
        env_ms_per_step: e * 1e3,
        overhead_fraction: (e - p) / p,
        env_steps_per_s: n as f64 / e,
    };
    if json {
        return Ok(serde_json::to_string_pretty(&report)?);
    }
    Ok(format!(
        "{} environments, {} threads: physics {:.2} ms per step, environment step {:.2} ms ({:+.1} % for observations, rewards and resets), {:.0} env steps/s\n",
        report.envs,
        report.threads,
        report.physics_ms_per_step,
        report.env_ms_per_step,
        report.overhead_fraction * 100.0,
        report.env_steps_per_s
    ))
}
