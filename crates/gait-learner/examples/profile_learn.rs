//! A fixed PPO workload for profilers (`perf record`): 4096 environments ×
//! 50 steps of the seed's network, then one update of 1 epoch × 4 mini-batches.
//!
//!     cargo run --release -p gait-learner --example profile_learn -- THREADS
use gait_learner::{Ppo, PpoConfig};

fn main() {
    let threads: usize = std::env::args().nth(1).map_or(1, |t| t.parse().unwrap());
    let (obs, actions, envs, steps) = (48, 12, 4096, 50);
    let cfg = PpoConfig {
        num_learning_epochs: 1,
        num_mini_batches: 4,
        threads,
        ..PpoConfig::preset("seed").unwrap()
    };
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global()
        .unwrap();
    let mut ppo = Ppo::new(obs, actions, envs, cfg);
    let observations: Vec<f32> = (0..envs * obs)
        .map(|i| ((i * 7919) % 1000) as f32 / 1000.0 - 0.5)
        .collect();
    let rewards = vec![0.1f32; envs];
    let no = vec![false; envs];
    for _ in 0..2 {
        for _ in 0..steps {
            ppo.act(&observations);
            ppo.process_step(&rewards, &no, &no);
        }
        let t = std::time::Instant::now();
        ppo.update(&observations);
        eprintln!(
            "update: {:.3} s per mini-batch",
            t.elapsed().as_secs_f64() / 4.0
        );
    }
}
