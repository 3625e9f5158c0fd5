//! 4096 environments × 1000 steps of random actions: no NaN, every reward
//! term logged. Long: `cargo test --release -p gait-env --test rollout -- --ignored` (CI runs it).

use gait_env::{EnvConfig, LocomotionEnv, TERMS};

#[test]
#[ignore = "about a minute; run with --ignored (CI does)"]
fn random_actions_for_1000_steps() {
    let cfg = EnvConfig::preset("seed").unwrap();
    let mut env = LocomotionEnv::new(&gait_model::builtin::go2(), cfg).unwrap();
    let (n, na) = (env.num_envs(), env.num_actions());
    let mut seed = 0x2545_f491_4f6c_dd1d_u64;
    let mut actions = vec![0.0f32; n * na];
    let mut sums = [0.0f64; TERMS.len()];
    let mut episodes = 0usize;
    for _ in 0..1000 {
        for a in actions.iter_mut() {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            *a = ((seed >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 2.0;
        }
        env.step(&actions).unwrap();
        assert!(
            env.observations().iter().all(|x| x.is_finite()),
            "non-finite observation"
        );
        assert!(
            env.rewards().iter().all(|x| x.is_finite()),
            "non-finite reward"
        );
        for info in env.episode_infos() {
            episodes += 1;
            for (s, t) in sums.iter_mut().zip(info.terms) {
                *s += t;
            }
        }
    }
    eprintln!(
        "{episodes} episodes ended; non-finite resets {}",
        env.nonfinite_resets()
    );
    for (name, s) in TERMS.iter().zip(sums) {
        eprintln!(
            "  {name:<18} {:>12.4} per episode",
            s / episodes.max(1) as f64
        );
    }
    assert!(episodes > 0);
    assert_eq!(env.nonfinite_resets(), 0);
    // Every always-on term was logged as non-zero.
    for (name, s) in TERMS.iter().zip(sums).take(8) {
        assert!(s != 0.0, "{name} never contributed");
    }
}
