//! `gait robot check FILE`: what the task will use of a robot file.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result};
use gait_env::{LocomotionEnv, RobotConfig};

/// Seconds the robot stands under PD before its height is read.
const SETTLE_S: f64 = 3.0;

/// The report of `gait robot check`: loads the robot file and its URDF,
/// resolves every pattern, and lets the robot stand under PD (the default
/// preset's physics) to see the height it settles to.
pub fn check(mut robot: RobotConfig, package_paths: &[PathBuf]) -> Result<String> {
    let (model, hash) = robot.load_model(package_paths)?;
    robot.urdf_sha256 = hash.clone();
    let resolved = robot.resolve(&model)?;
    let mut out = String::new();
    let mass: f64 = model.bodies.iter().map(|b| b.inertia.mass).sum();
    writeln!(
        out,
        "robot '{}': {} ({} bodies, {} joints, {:.2} kg; URDF SHA-256 {})",
        robot.name,
        robot.urdf,
        model.bodies.len(),
        model.joint_count(),
        mass,
        &hash[..12]
    )?;
    write_joints(&mut out, &robot, &resolved, &model)?;
    write_passive(&mut out, &robot, &resolved)?;
    let body = |b: usize| model.bodies[b].name.clone();
    let feet: Vec<String> = resolved
        .foot_names
        .iter()
        .zip(&resolved.feet)
        .map(|(f, &b)| {
            if *f == body(b) {
                f.clone()
            } else {
                format!("{f} (on {})", body(b))
            }
        })
        .collect();
    writeln!(out, "\nfeet: {}", feet.join(", "))?;
    let list = |bodies: &[usize]| {
        if bodies.is_empty() {
            "none".to_string()
        } else {
            bodies
                .iter()
                .map(|&b| body(b))
                .collect::<Vec<_>>()
                .join(", ")
        }
    };
    writeln!(
        out,
        "episode ends on ground contact of: {}",
        list(&resolved.terminate)
    )?;
    writeln!(out, "contact penalised on: {}", list(&resolved.penalise))?;

    // The default training preset on this robot, one environment standing.
    let mut cfg = crate::train::TrainConfig::preset_for("cpu", &robot)?
        .env
        .nominal()
        .held_commands();
    cfg.num_envs = 1;
    cfg.threads = 1;
    cfg.observation.history_steps = 0;
    let mut env = LocomotionEnv::new(&model, cfg).context("cannot build the task")?;
    match env.mirror() {
        Ok(m) => {
            writeln!(out, "mirror pairs (sign: the angle flips when −1):")?;
            for (p, (&q, &sign)) in m.action_index.iter().zip(&m.action_sign).enumerate() {
                if p <= q {
                    writeln!(
                        out,
                        "  {} ↔ {} ({:+})",
                        resolved.joint_names[p], resolved.joint_names[q], sign
                    )?;
                }
            }
        }
        Err(e) => writeln!(out, "mirror: none ({e})")?,
    }
    env.set_command(0, [0.0, 0.0, 0.0, robot.nominal_height]);
    let actions = vec![0.0f32; env.num_actions()];
    let steps = (SETTLE_S / env.config().sim.dt).round() as usize;
    let mut fell = false;
    for _ in 0..steps {
        env.step(&actions)?;
        fell |= env.terminated()[0];
    }
    let (q, _) = env.state(0);
    let down = env.foot_contacts(0).filter(|&c| c).count();
    writeln!(
        out,
        "\nstanding under PD at the default angles for {SETTLE_S} s (from {:.3} m): \
         base at {:.3} m (nominal_height {:.3}), {down} of {} feet down{}",
        robot.init_height,
        q[2],
        robot.nominal_height,
        resolved.feet.len(),
        if fell {
            "; IT FELL (a termination body touched or it tipped over)"
        } else {
            ""
        }
    )?;
    Ok(out)
}

/// The joints in policy order: default angle, gains, limits and range.
fn write_joints(
    out: &mut String,
    robot: &RobotConfig,
    resolved: &gait_env::robot::Robot,
    model: &gait_model::Model,
) -> Result<()> {
    writeln!(
        out,
        "\njoints in policy order (action scale {}):",
        robot.action_scale
    )?;
    writeln!(
        out,
        "  {:<3} {:<24} {:>8} {:>7} {:>6} {:>10} {:>10} {:>16}",
        "#", "joint", "default", "Kp", "Kd", "effort", "velocity", "range (rad)"
    )?;
    let joints: Vec<_> = model.joints().collect();
    for (p, (name, &m)) in resolved
        .joint_names
        .iter()
        .zip(&resolved.policy_to_model)
        .enumerate()
    {
        let l = &joints[m].limits;
        writeln!(
            out,
            "  {:<3} {:<24} {:>8.3} {:>7.1} {:>6.2} {:>8.1} Nm {:>6.1} r/s  [{:.2}, {:.2}]",
            p,
            name,
            resolved.default_pose[p],
            resolved.gains[m][0],
            resolved.gains[m][1],
            resolved.effort[m],
            resolved.velocity[m],
            l.lower,
            l.upper
        )?;
    }
    Ok(())
}

/// The file's joint damping and friction loss, and each joint's share.
fn write_passive(
    out: &mut String,
    robot: &RobotConfig,
    resolved: &gait_env::robot::Robot,
) -> Result<()> {
    match robot.passive_levels() {
        [None, None] => writeln!(
            out,
            "joint damping and friction loss: none given (every joint takes sim.damping's)"
        )?,
        [d, f] => {
            let show = |x: Option<f64>| x.map_or("none".to_string(), |x| format!("{x}"));
            let shares: Vec<String> = resolved
                .policy_to_model
                .iter()
                .map(|&m| {
                    let [ds, fs] = resolved.passive_shares[m];
                    format!("{ds:.2}/{fs:.2}")
                })
                .collect();
            writeln!(
                out,
                "joint damping {} N·m·s/rad and friction loss {} N·m at the most; \
                 each joint's share, in policy order: {}",
                show(d),
                show(f),
                shares.join(" ")
            )?
        }
    }
    Ok(())
}
