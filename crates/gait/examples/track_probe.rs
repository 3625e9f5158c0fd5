//! Commanded against achieved forward speed of a checkpoint's deterministic
//! policy in its own training task (a diagnosis, not a test).
//! `cargo run --release -p gait --example track_probe -- CKPT [nominal|trained] [terrain|plane] [held]`
use gait_env::config::{EnvConfig, GroundKind};
use gait_env::env::LocomotionEnv;
use gait_learner::ppo::ActorCritic;
use std::path::Path;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let ckpt = Path::new(&args[1]);
    let (policy, info) = ActorCritic::load(ckpt)?;
    let mut cfg = EnvConfig::from_recorded(&info.extra["env_config"], "env_config")?;
    if args.get(2).map(String::as_str) != Some("trained") {
        cfg = cfg.nominal();
    }
    if args.get(3).map(String::as_str) == Some("plane") {
        cfg.ground.kind = GroundKind::Plane;
    }
    cfg.num_envs = 512;
    cfg.seed = 3;
    // The checkpoint's own robot (its URDF checked against the recorded hash).
    let (model, _) = cfg.robot.load_model(&[])?;
    let mut env = LocomotionEnv::new(&model, cfg)?;
    env.set_command_scale(1.0);
    env.reset_all();
    let mut tape = gait_learner::nn::Tape::default();
    // bins of commanded vx: [-1, 1.2) by 0.2; sums of (cmd, actual, count)
    let mut bins = vec![[0.0f64; 3]; 12];
    let mut by_level = vec![[0.0f64; 3]; 10];
    for step in 0..1500 {
        let a = policy.act_inference(env.observations(), env.num_envs(), &mut tape, 2);
        env.step(&a)?;
        if step < 100 {
            continue;
        }
        for e in 0..env.num_envs() {
            let c = env.command(e);
            let (_, v) = env.state(e);
            let vx = v[0] as f64;
            if c[1].abs() > 0.15 || c[2].abs() > 0.3 {
                continue;
            }
            let b = (((c[0] + 1.0) / 0.2).floor() as isize).clamp(0, 11) as usize;
            bins[b][0] += c[0];
            bins[b][1] += vx;
            bins[b][2] += 1.0;
            if c[0] > 0.3 && env.terrain().is_some() {
                let (l, _) = env.tile_of(e);
                by_level[l.min(9)][0] += c[0];
                by_level[l.min(9)][1] += vx;
                by_level[l.min(9)][2] += 1.0;
            }
        }
    }
    println!("cmd_vx  actual_vx  samples");
    for b in &bins {
        if b[2] > 0.0 {
            println!("{:6.2} {:9.2} {:8}", b[0] / b[2], b[1] / b[2], b[2]);
        }
    }
    println!("level cmd actual (cmd > 0.3)");
    for (l, b) in by_level.iter().enumerate() {
        if b[2] > 0.0 {
            println!("{l:5} {:6.2} {:6.2} {:8}", b[0] / b[2], b[1] / b[2], b[2]);
        }
    }
    Ok(())
}
