//! A checkpoint's robot walking up one staircase of the terrain courses:
//! every 0.1 s the base's progress, height over the ground and pitch, each
//! foot's height over the ground, and the bodies touching it (a diagnosis,
//! not a test).
//! `cargo run --release -p gait --example stairs_trace -- CKPT STEP_M [SECONDS]`
use gait_env::config::{EnvConfig, GroundKind};
use gait_env::env::LocomotionEnv;
use gait_env::terrain::{Course, Terrain};
use gait_learner::ppo::ActorCritic;
use gait_model::Pose;
use glam::{DQuat, DVec3};
use std::path::Path;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let ckpt = Path::new(&args[1]);
    let step: f64 = args[2].parse()?;
    let seconds: f64 = args.get(3).map_or(Ok(6.0), |s| s.parse())?;
    let (policy, info) = ActorCritic::load(ckpt)?;
    let mut cfg = EnvConfig::from_recorded(&info.extra["env_config"], "env_config")?
        .nominal()
        .held_commands();
    cfg.ground.kind = GroundKind::Terrain;
    cfg.ground.curriculum = false;
    cfg.ground.spawn_jitter = 0.0;
    cfg.num_envs = 1;
    // The checkpoint's own robot (its URDF checked against the recorded hash).
    let (model, _) = cfg.robot.load_model(&[])?;
    let terrain = Terrain::courses(&[Course::StairsUp(step)], 0.1, 1);
    let mut env = LocomotionEnv::with_terrain(&model, cfg, Some(terrain))?;
    env.set_command_scale(1.0);
    env.reset_all();
    let nominal = env.config().robot.nominal_height;
    env.set_command(0, [0.6, 0.0, 0.0, nominal]);
    let x0 = env.state(0).0[0] as f64;
    let robot = env.robot().clone();
    let nb = env.sim().body_count();
    let mut contacts = vec![false; nb];
    let mut tape = gait_learner::nn::Tape::default();
    let dt = env.config().sim.dt;
    let feet = env.config().robot.feet.join(" ");
    println!("  t    x     h  pitch  feet z over ground ({feet})   touching");
    for k in 0..(seconds / dt).round() as usize {
        let a = policy.act_inference(env.observations(), 1, &mut tape, 1);
        env.step(&a)?;
        if env.terminated()[0] {
            println!("fell at {:.2} s", k as f64 * dt);
            break;
        }
        if k % 5 != 0 {
            continue;
        }
        let q: Vec<f64> = env.state(0).0.iter().map(|&x| x as f64).collect();
        let rot = DQuat::from_xyzw(q[3], q[4], q[5], q[6]);
        let root = Pose::from_translation_quat(DVec3::new(q[0], q[1], q[2]), rot);
        let poses = model.body_poses(&root, &q[7..]);
        let ground = |p: DVec3| env.terrain().unwrap().field.height(p.x, p.y) as f64;
        let feet: Vec<String> = robot
            .foot_frames
            .iter()
            .map(|&f| {
                let p = model.frame_pose(&poses, f).translation;
                format!("{:5.2}@{:4.2}", p.z - ground(p), p.x - x0)
            })
            .collect();
        let (_, pitch, _) = rot.to_euler(glam::EulerRot::ZYX);
        env.sim().export_body_contacts(&mut contacts);
        let touching: Vec<&str> = (0..nb)
            .filter(|&b| contacts[b] && !robot.feet.contains(&b))
            .map(|b| model.bodies[b].name.as_str())
            .collect();
        println!(
            "{:4.1} {:5.2} {:5.2} {:5.1}  {}  {}",
            k as f64 * dt,
            q[0] - x0,
            q[2] - ground(root.translation),
            pitch.to_degrees(),
            feet.join(" "),
            touching.join(",")
        );
    }
    Ok(())
}
