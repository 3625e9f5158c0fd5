//! A rollout and one PPO update (1 epoch, 4 mini-batches, 1 thread) of noise
//! at the seed's shape, timed, for profiling the learner in f32 or bf16.
//! `cargo run --release -p gait-learner --example profile_update -- f32|bf16 [hidden,...]
//! [OBS CRITIC_EXTRA ENVS THREADS]` (the rough preset's shape: `128,64,32 283 20 2048 2`).
use gait_learner::nn::Precision;
use gait_learner::{Ppo, PpoConfig};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let precision = if args.get(1).map(String::as_str) == Some("bf16") {
        Precision::Bf16
    } else {
        Precision::F32
    };
    let hidden: Vec<usize> = args.get(2).map_or(vec![512, 256, 128], |h| {
        h.split(',').map(|x| x.parse().unwrap()).collect()
    });
    let arg = |k: usize, default: usize| args.get(k).map_or(default, |a| a.parse().unwrap());
    let (obs, extra, actions, envs, threads) = (arg(3, 48), arg(4, 0), 12, arg(5, 4096), arg(6, 1));
    let cfg = PpoConfig {
        actor_hidden: hidden.clone(),
        critic_hidden: hidden,
        num_learning_epochs: 1,
        num_mini_batches: 4,
        threads,
        precision,
        ..PpoConfig::preset("seed").unwrap()
    };
    let steps = cfg.steps_per_env;
    let mut ppo = Ppo::asymmetric(obs, extra, actions, envs, cfg);
    let mut seed = 0x2545_f491_4f6c_dd1d_u64;
    let mut noise = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 40) as f32 / (1u64 << 24) as f32 - 0.5
    };
    let observations: Vec<f32> = (0..envs * obs).map(|_| noise()).collect();
    let privileged: Vec<f32> = (0..envs * extra).map(|_| noise()).collect();
    let rewards: Vec<f32> = (0..envs).map(|_| noise()).collect();
    let (dones, timeouts) = (vec![false; envs], vec![false; envs]);
    for round in 0..3 {
        let t = std::time::Instant::now();
        for _ in 0..steps {
            ppo.act_asymmetric(&observations, &privileged);
            ppo.process_step(&rewards, &dones, &timeouts);
        }
        let roll = t.elapsed().as_secs_f64();
        let t = std::time::Instant::now();
        ppo.update_asymmetric(&observations, &privileged);
        println!(
            "round {round}: rollout {roll:.3} s, update {:.3} s",
            t.elapsed().as_secs_f64()
        );
    }
}
