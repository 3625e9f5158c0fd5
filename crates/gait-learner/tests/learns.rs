//! PPO learns: 1024 point masses pushed towards the origin.
//!
//! State (x, y, vx, vy), action a force in [−1, 1]² (m = 1), dt 0.05 s,
//! reward −(x² + y²) − 0.01 ‖a‖² per step, episodes of 40 steps from a
//! random start in [−1, 1]² at rest (time-outs, bootstrapped). A random
//! policy scores about −27 per episode; driving to the origin and holding
//! there scores about −7.

mod common;

use common::{iterate, PointMasses};
use gait_learner::{Ppo, PpoConfig};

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
    let mut first = None;
    let mut last = f64::NEG_INFINITY;
    for iteration in 0..60 {
        let (mean, stats) = iterate(&mut ppo, &mut env);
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

/// Mixed precision (bf16 products on AMX or AVX512-BF16) learns the task
/// as well as f32: the same 40 iterations from the same seed end within 1.0
/// of each other's mean return, and both below −10 (the f32 run's figure, a
/// tolerance of about 15 % of the 20 they gain).
#[test]
fn bf16_learns_the_point_masses_as_well_as_f32() {
    if !gait_learner::bf16::available() {
        eprintln!("neither AMX-BF16 nor AVX512-BF16 here: skipped");
        return;
    }
    let n = 1024;
    let run = |precision| {
        let cfg = PpoConfig {
            actor_hidden: vec![64, 64],
            critic_hidden: vec![64, 64],
            steps_per_env: 40,
            num_mini_batches: 4,
            precision,
            ..PpoConfig::preset("rsl").unwrap()
        };
        let mut ppo = Ppo::new(4, 2, n, cfg);
        assert_eq!(ppo.precision(), precision);
        let mut env = PointMasses::new(n);
        let mut returns = Vec::new();
        for _ in 0..40 {
            returns.push(iterate(&mut ppo, &mut env).0);
        }
        // The last five iterations' mean.
        returns[35..].iter().sum::<f64>() / 5.0
    };
    use gait_learner::nn::Precision;
    let (f32_return, bf16_return) = (run(Precision::F32), run(Precision::Bf16));
    eprintln!("final mean return: f32 {f32_return:.2}, bf16 {bf16_return:.2}");
    assert!(f32_return > -10.0 && bf16_return > -10.0);
    assert!(
        (f32_return - bf16_return).abs() < 1.0,
        "f32 {f32_return:.2} against bf16 {bf16_return:.2}"
    );
}

/// A strong entropy bonus pushes the action std up; `set_max_std` holds it
/// at the bound through every update (and the same run without the bound
/// shows the push is real).
#[test]
fn the_std_bound_holds_against_an_entropy_push() {
    for std_type in [
        gait_learner::ppo::StdType::Scalar,
        gait_learner::ppo::StdType::Log,
    ] {
        let run = |bound: Option<f64>| {
            let n = 256;
            let cfg = PpoConfig {
                actor_hidden: vec![16],
                critic_hidden: vec![16],
                steps_per_env: 40,
                entropy_coef: 1.0,
                std_type,
                threads: 1,
                ..PpoConfig::preset("rsl").unwrap()
            };
            let mut ppo = Ppo::new(4, 2, n, cfg);
            if let Some(b) = bound {
                ppo.set_max_std(b);
            }
            let mut env = PointMasses::new(n);
            let mut highest = 0.0f32;
            for _ in 0..5 {
                iterate(&mut ppo, &mut env);
                highest = ppo.ac.sigma().into_iter().fold(highest, f32::max);
            }
            highest
        };
        let free = run(None);
        assert!(
            free > 1.05,
            "{std_type:?}: entropy alone took the std to {free}"
        );
        let bounded = run(Some(0.8));
        assert!(
            bounded <= 0.8 + 1e-6,
            "{std_type:?}: bounded std reached {bounded}"
        );
    }
}

/// The sharded mini-batch step (threads > 1: each thread runs both networks
/// on its rows, the gradients summed after) computes the same update as the
/// serial one, up to the order of summation: one update of a 5120-sample
/// rollout (two mini-batches), with the mirror loss and the observation
/// normaliser on, at 1 and 2 threads.
#[test]
fn the_sharded_update_equals_the_serial_one_up_to_rounding() {
    use gait_learner::{SignedPermutation, Symmetry};
    let run = |threads: usize| {
        let n = 128;
        let cfg = PpoConfig {
            actor_hidden: vec![32, 16],
            critic_hidden: vec![32, 16],
            steps_per_env: 40,
            num_mini_batches: 2,
            num_learning_epochs: 2,
            empirical_normalization: true,
            symmetry_coef: 0.5,
            symmetry_share: 1.0,
            threads,
            ..PpoConfig::preset("rsl").unwrap()
        };
        let mut ppo = Ppo::new(4, 2, n, cfg);
        // Mirror y: (x, y, vx, vy) → (x, −y, vx, −vy), (ax, ay) → (ax, −ay).
        let flip = |sign: Vec<f32>| SignedPermutation {
            index: (0..sign.len()).collect(),
            sign,
        };
        ppo.set_symmetry(Symmetry {
            observation: flip(vec![1.0, -1.0, 1.0, -1.0]),
            action: flip(vec![1.0, -1.0]),
        })
        .unwrap();
        let mut env = PointMasses::new(n);
        let (_, stats) = iterate(&mut ppo, &mut env);
        (ppo.ac.params.clone(), stats)
    };
    let (serial, s1) = run(1);
    let (sharded, s2) = run(2);
    let worst = serial
        .iter()
        .zip(&sharded)
        .map(|(a, b)| (a - b).abs() / (1e-3 + a.abs()))
        .fold(0.0f32, f32::max);
    assert!(worst < 1e-4, "parameters differ by {worst:e} (relative)");
    assert_ne!(
        serial, sharded,
        "the two paths did run (different rounding)"
    );
    for (a, b, what) in [
        (s1.value_loss, s2.value_loss, "value loss"),
        (s1.surrogate_loss, s2.surrogate_loss, "surrogate"),
        (s1.kl, s2.kl, "kl"),
        (
            s1.symmetry_loss.unwrap(),
            s2.symmetry_loss.unwrap(),
            "symmetry loss",
        ),
    ] {
        assert!(
            (a - b).abs() <= 1e-5 * (1e-3 + a.abs()),
            "{what}: {a} vs {b}"
        );
    }
}
