//! 4096 Go2s × 10,000 policy steps of random PD targets: nothing becomes
//! non-finite and nothing gains unbounded energy.
//!
//! Minutes long: `cargo test --release -p gait-sim --test robustness -- --ignored`
//! (CI runs it).

use gait_sim::{F32x8, Sim, SimConfig};

#[test]
#[ignore = "minutes long; run with --ignored (CI does)"]
fn random_targets_for_10000_steps_stay_finite_and_bounded() {
    let go2 = gait_model::builtin::go2();
    let (worlds, steps) = (4096, 10_000);
    let cfg = SimConfig {
        armature: Some(0.1),
        ..SimConfig::default()
    };
    let mut sim = Sim::<F32x8>::new(&go2, cfg, worlds, 0).unwrap();
    let stand = gait_model::builtin::go2_default_pose(&go2);
    let mut q: Vec<f32> = vec![0.0, 0.0, 0.42, 0.0, 0.0, 0.0, 1.0];
    q.extend(stand.iter().map(|&x| x as f32));
    for w in 0..worlds {
        sim.set_state(w, &q, &[0.0; 18]);
    }
    let limits: Vec<(f32, f32)> = go2
        .joints()
        .map(|j| (j.limits.lower as f32, j.limits.upper as f32))
        .collect();
    let nj = limits.len();
    let mut seed = 0x2545_f491_4f6c_dd1d_u64;
    let mut uniform = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 40) as f32 / (1u64 << 24) as f32
    };
    let mut targets = vec![0.0f32; worlds * nj];
    let (mut fastest, mut highest) = (0.0f32, 0.0f32);
    for step in 0..steps {
        // Anywhere in the joint ranges: half the worlds get new targets every
        // step (chatter), half every 25 steps (big swings).
        for w in 0..worlds {
            if w % 2 == 0 || step % 25 == 0 {
                for (k, &(lo, hi)) in limits.iter().enumerate() {
                    targets[w * nj + k] = lo + (hi - lo) * uniform();
                }
            }
        }
        sim.set_all_targets(&targets);
        sim.step();
        if step % 100 == 99 {
            for w in 0..worlds {
                let (q, v) = (sim.q(w), sim.v(w));
                highest = highest.max(q[2]);
                fastest = fastest.max(v.iter().fold(0.0f32, |m, x| m.max(x.abs())));
            }
            assert!(
                sim.nonfinite_worlds().is_empty(),
                "step {step}: non-finite worlds {:?}",
                sim.nonfinite_worlds()
            );
        }
    }
    eprintln!("{worlds} worlds × {steps} steps: highest base {highest:.3} m, fastest coordinate rate {fastest:.1}");
    // Bounded: no world flies off or spins up (the PD torque limits cap the energy input).
    assert!(highest < 2.0, "a base reached {highest} m");
    assert!(fastest < 200.0, "a velocity reached {fastest}");
}
