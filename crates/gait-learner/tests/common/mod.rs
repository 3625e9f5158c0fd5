//! A batched test task: point masses pushed towards the origin.
//!
//! State (x, y, vx, vy), action a force in [−1, 1]² (m = 1), dt 0.05 s,
//! reward −(x² + y²) − 0.01 ‖a‖² per step, episodes of 40 steps from a
//! random start in [−1, 1]² at rest (time-outs, bootstrapped). A random
//! policy scores about −27 per episode; driving to the origin and holding
//! there scores about −7.

#[allow(dead_code)]
pub struct PointMasses {
    pub state: Vec<f32>,
    pub steps: Vec<usize>,
    returns: Vec<f64>,
    pub seed: u64,
}

#[allow(dead_code)]
impl PointMasses {
    pub fn new(n: usize) -> Self {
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
    pub fn reset(&mut self, e: usize) {
        let (x, y) = (2.0 * self.unit() - 1.0, 2.0 * self.unit() - 1.0);
        self.state[e * 4..e * 4 + 4].copy_from_slice(&[x, y, 0.0, 0.0]);
        self.steps[e] = 0;
        self.returns[e] = 0.0;
    }
    /// Steps every mass; returns the finished episodes' returns.
    pub fn step(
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

/// One PPO iteration on the task (40 steps, then an update); returns the
/// mean return of the episodes that ended in it and the update's figures.
#[allow(dead_code)]
pub fn iterate(
    ppo: &mut gait_learner::Ppo,
    env: &mut PointMasses,
) -> (f64, gait_learner::UpdateStats) {
    let n = env.steps.len();
    let (mut rewards, mut dones) = (vec![0.0f32; n], vec![false; n]);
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
    (mean, stats)
}

/// Runs a Python script with one argument and returns its standard output;
/// None (skip) when Python or the script's modules are missing, unless
/// `GAIT_REQUIRE_PYTHON_READERS` is set (CI sets it after installing them).
#[allow(dead_code)]
pub fn python_reader(script: &str, arg: &std::path::Path) -> Option<String> {
    let required = std::env::var_os("GAIT_REQUIRE_PYTHON_READERS").is_some();
    let out = std::process::Command::new("python3")
        .arg("-c")
        .arg(script)
        .arg(arg)
        .output();
    match out {
        Ok(o) if o.status.success() => Some(String::from_utf8(o.stdout).unwrap()),
        Ok(o) => {
            let err = String::from_utf8_lossy(&o.stderr);
            if err.contains("ModuleNotFoundError") && !required {
                eprintln!("skipped: {err}");
                None
            } else {
                panic!("the Python reader failed: {err}")
            }
        }
        Err(e) if !required => {
            eprintln!("skipped: no python3 ({e})");
            None
        }
        Err(e) => panic!("GAIT_REQUIRE_PYTHON_READERS is set but python3 cannot run: {e}"),
    }
}
