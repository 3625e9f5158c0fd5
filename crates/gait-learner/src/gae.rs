//! Generalised advantage estimation as rsl_rl computes it.
//!
//! A time-out is not a failure: rsl_rl adds `γ V(s_T)` to the reward of a
//! step that ended by time-out (bootstrapping), while a termination cuts the
//! return (`not_done = 0`).

/// Fills `advantages` and `returns` (`steps × envs`, step-major) from
/// rewards, values, episode ends (`dones`: terminated or timed out),
/// time-outs, and the values after the last step.
#[allow(clippy::too_many_arguments)]
pub fn compute(
    steps: usize,
    envs: usize,
    rewards: &[f32],
    values: &[f32],
    dones: &[bool],
    timeouts: &[bool],
    last_values: &[f32],
    gamma: f64,
    lambda: f64,
    advantages: &mut [f32],
    returns: &mut [f32],
) {
    for e in 0..envs {
        let mut advantage = 0.0f64;
        for t in (0..steps).rev() {
            let i = t * envs + e;
            let next_value = if t + 1 == steps {
                last_values[e]
            } else {
                values[i + envs]
            } as f64;
            // rsl_rl: rewards += γ · V(s) · time_out (the value of the state that timed out).
            let reward = rewards[i] as f64
                + if timeouts[i] {
                    gamma * values[i] as f64
                } else {
                    0.0
                };
            let not_done = if dones[i] { 0.0 } else { 1.0 };
            let delta = reward + not_done * gamma * next_value - values[i] as f64;
            advantage = delta + not_done * gamma * lambda * advantage;
            advantages[i] = advantage as f32;
            returns[i] = (advantage + values[i] as f64) as f32;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three steps of one environment: a termination after step 0, a
    /// time-out after step 2; worked out by hand.
    #[test]
    fn gae_with_a_termination_and_a_time_out() {
        let (g, l) = (0.9, 0.5);
        let rewards = [1.0, 2.0, 3.0];
        let values = [0.5, 1.0, 2.0];
        let dones = [true, false, true];
        let timeouts = [false, false, true];
        let last = [10.0];
        let (mut adv, mut ret) = ([0.0f32; 3], [0.0f32; 3]);
        compute(
            3, 1, &rewards, &values, &dones, &timeouts, &last, g, l, &mut adv, &mut ret,
        );
        // Step 2 timed out: reward 3 + 0.9·2 = 4.8, no bootstrap through done: δ₂ = 4.8 − 2 = 2.8.
        let a2 = 4.8 - 2.0;
        // Step 1: δ₁ = 2 + 0.9·2 − 1 = 2.8; A₁ = δ₁ + 0.45·A₂.
        let a1 = 2.8 + 0.45 * a2;
        // Step 0 terminated: δ₀ = 1 − 0.5 = 0.5; nothing flows back.
        let a0 = 0.5;
        for (got, want) in adv.iter().zip([a0, a1, a2]) {
            assert!((*got as f64 - want).abs() < 1e-6, "{adv:?}");
        }
        assert!((ret[1] as f64 - (a1 + 1.0)).abs() < 1e-6);
    }
}
