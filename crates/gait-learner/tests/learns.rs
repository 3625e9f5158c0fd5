//! PPO learns: 1024 point masses pushed towards the origin.
//!
//! State (x, y, vx, vy), action a force in [−1, 1]² (m = 1), dt 0.05 s,
//! reward −(x² + y²) − 0.01 ‖a‖² per step, episodes of 40 steps from a
//! random start in [−1, 1]² at rest (time-outs, bootstrapped). A random
//! policy scores about −27 per episode; driving to the origin and holding
//! there scores about −7.

use gait_learner::{Ppo, PpoConfig};

struct PointMasses {
    state: Vec<f32>,
    steps: Vec<usize>,
    returns: Vec<f64>,
    seed: u64,
}

impl PointMasses {
    fn new(n: usize) -> Self {
        let mut p = Self {
            state: vec![0.0; n * 4],
            steps: vec![0; n],
            returns: vec![0.0; n],
            seed: 42,
        };
        for e in 0..n {
            p.reset(e);
        }
        p
    }
    fn unit(&mut self) -> f32 {
        self.seed ^= self.seed << 13;
        self.seed ^= self.seed >> 7;
        self.seed ^= self.seed << 17;
        (self.seed >> 40) as f32 / (1u64 << 24) as f32
    }
    fn reset(&mut self, e: usize) {
        let (x, y) = (2.0 * self.unit() - 1.0, 2.0 * self.unit() - 1.0);
        self.state[e * 4..e * 4 + 4].copy_from_slice(&[x, y, 0.0, 0.0]);
        self.steps[e] = 0;
        self.returns[e] = 0.0;
    }
    /// Steps every mass; returns the finished episodes' returns.
    fn step(
        &mut self,
        actions: &[f32],
        rewards: &mut [f32],
        dones: &mut [bool],
        finished: &mut Vec<f64>,
    ) {
        let dt = 0.05;
        for e in 0..self.steps.len() {
            let a = [
                actions[e * 2].clamp(-1.0, 1.0),
                actions[e * 2 + 1].clamp(-1.0, 1.0),
            ];
            let s = &mut self.state[e * 4..e * 4 + 4];
            s[2] += a[0] * dt;
            s[3] += a[1] * dt;
            s[0] += s[2] * dt;
            s[1] += s[3] * dt;
            let r = -(s[0] * s[0] + s[1] * s[1]) - 0.01 * (a[0] * a[0] + a[1] * a[1]);
            rewards[e] = r;
            self.returns[e] += r as f64;
            self.steps[e] += 1;
            dones[e] = self.steps[e] >= 40;
            if dones[e] {
                finished.push(self.returns[e]);
                self.reset(e);
            }
        }
    }
}

#[test]
fn ppo_drives_point_masses_to_the_goal() {
    let n = 1024;
    let cfg = PpoConfig {
        actor_hidden: vec![64, 64],
        critic_hidden: vec![64, 64],
        steps_per_env: 40,
        num_mini_batches: 4,
        ..PpoConfig::preset("rsl").unwrap()
    };
    let mut ppo = Ppo::new(4, 2, n, cfg);
    let mut env = PointMasses::new(n);
    let (mut rewards, mut dones) = (vec![0.0f32; n], vec![false; n]);
    let mut first = None;
    let mut last = f64::NEG_INFINITY;
    for iteration in 0..60 {
        let mut finished = Vec::new();
        for _ in 0..40 {
            let obs = env.state.clone();
            let actions = ppo.act(&obs).to_vec();
            env.step(&actions, &mut rewards, &mut dones, &mut finished);
            // Every episode end here is a time-out.
            ppo.process_step(&rewards, &dones, &dones);
        }
        let stats = ppo.update(&env.state.clone());
        let mean = finished.iter().sum::<f64>() / finished.len().max(1) as f64;
        first.get_or_insert(mean);
        last = mean;
        if iteration % 10 == 0 {
            eprintln!("iteration {iteration}: mean return {mean:.2}, value loss {:.3}, std {:.3}, lr {:.1e}", stats.value_loss, stats.mean_std, stats.learning_rate);
        }
        if mean > -10.0 {
            eprintln!("reached {mean:.2} at iteration {iteration}");
            break;
        }
    }
    let first = first.unwrap();
    eprintln!("mean episode return: first iteration {first:.2}, last {last:.2}");
    assert!(first < -15.0, "the task starts hard: {first}");
    assert!(
        last > -10.0,
        "PPO should reach −10 within 60 iterations, got {last}"
    );
}
