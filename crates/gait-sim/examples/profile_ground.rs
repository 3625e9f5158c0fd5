//! Steps 4096 Go2 worlds on one thread for `perf record`: on the plane,
//! with `field` on a flat height field (the ground `gait bench sim`
//! prices), or with `slope` on a 10° slope, or with `stairs` on 8 cm stairs with
//! 1 cm bumps. Prints the
//! time and a checksum of the final states, so that a change to the
//! collision code can be checked to leave the motion bit for bit.
//! `cargo run --release -p gait-sim --example profile_ground -- stairs 100`;
//! a third argument `together` puts every world at the origin (as `gait
//! bench sim` does); `PER_STEP=1` prints each step's time, `MEDIAN=1` times
//! as `gait bench sim` does (the median of 7 two-step samples), `LANES=8`
//! runs packs of 8 worlds instead of the training pack's ([`TrainPack`]).

use gait_sim::collision::Terrain;
use gait_sim::heightfield::HeightField;
use gait_sim::{F32x8, Real, Sim, SimConfig, TrainPack};
use std::sync::Arc;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let ground = args.get(1).map_or("plane", String::as_str);
    let steps: usize = args.get(2).map_or(100, |s| s.parse().expect("steps"));
    // `together` as a third argument: every world at the origin, as `gait bench sim` has them.
    let spread = args.get(3).map(String::as_str) != Some("together");
    let model = gait_model::builtin::go2();
    let mut config = SimConfig {
        armature: Some(0.1),
        ..SimConfig::default()
    };
    match ground {
        "plane" => {}
        "field" => {
            let field =
                HeightField::flat([-10.0, 10.0], [-10.0, 10.0], 0.1, 0.0).expect("a flat field");
            config.terrain = Terrain::HeightField(Arc::new(field));
        }
        "stairs" => {
            // 8 cm steps 0.3 m deep along x, under 1 cm of bumps.
            let n = 41;
            let heights = (0..n * n)
                .map(|k| {
                    let (r, c) = (k / n, k % n);
                    let x = -2.0 + 0.1 * c as f64;
                    let bump = 0.005 * ((7 * r + 3 * c) % 5) as f64 / 4.0;
                    (0.08 * (x / 0.3).floor() + bump) as f32
                })
                .collect();
            let field = HeightField::new(n, n, 0.1, [-2.0, -2.0], heights).expect("stairs");
            config.terrain = Terrain::HeightField(Arc::new(field));
        }
        "slope" => {
            // 10° along x: planar, not level.
            let n = 201;
            let tan = 10f64.to_radians().tan();
            let heights = (0..n * n)
                .map(|k| (tan * (-10.0 + 0.1 * (k % n) as f64)) as f32)
                .collect();
            let field = HeightField::new(n, n, 0.1, [-10.0, -10.0], heights).expect("a slope");
            config.terrain = Terrain::HeightField(Arc::new(field));
        }
        other => panic!("ground: plane, field, slope or stairs, not {other}"),
    }
    if std::env::var("LANES").as_deref() == Ok("8") {
        run::<F32x8>(ground, steps, spread, &model, &config);
    } else {
        run::<TrainPack>(ground, steps, spread, &model, &config);
    }
}

fn run<T: Real<Scalar = f32>>(
    ground: &str,
    steps: usize,
    spread: bool,
    model: &gait_model::Model,
    config: &SimConfig,
) {
    let model = model.clone();
    let worlds = 4096;
    let mut sim = Sim::<T>::new(&model, config.clone(), worlds, 1).expect("sim");
    let stand = gait_model::builtin::go2_default_pose(&model);
    let mut q = vec![0.0, 0.0, 0.42, 0.0, 0.0, 0.0, 1.0];
    q.extend(&stand);
    let mut q: Vec<f32> = q.iter().map(|&x| x as f32).collect();
    let zeros = vec![0.0f32; model.nv()];
    for w in 0..worlds {
        // Spread over 0.6 × 0.6 m: the worlds of a pack on different cells.
        if spread {
            q[0] = 0.01 * (w % 61) as f32 - 0.3;
            q[1] = 0.01 * ((w / 61) % 61) as f32 - 0.3;
        }
        sim.set_state(w, &q, &zeros);
    }
    let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
    let targets: Vec<Vec<f32>> = (0..8)
        .map(|_| {
            (0..worlds * stand.len())
                .map(|k| {
                    seed ^= seed << 13;
                    seed ^= seed >> 7;
                    seed ^= seed << 17;
                    let u = (seed >> 11) as f64 / (1u64 << 53) as f64;
                    (stand[k % stand.len()] + 0.6 * (u - 0.5)) as f32
                })
                .collect()
        })
        .collect();
    if std::env::var("MEDIAN").is_ok() {
        let mut n = 0;
        let mut one = || {
            sim.set_all_targets(&targets[n % targets.len()]);
            sim.step();
            n += 1;
        };
        one();
        let mut samples: Vec<f64> = (0..7)
            .map(|_| {
                let t = std::time::Instant::now();
                one();
                one();
                t.elapsed().as_secs_f64() * 1e6 / (2 * worlds * config.substeps) as f64
            })
            .collect();
        samples.sort_by(f64::total_cmp);
        println!("{ground}: median {:.3} µs ({samples:.3?})", samples[3]);
        return;
    }
    let start = std::time::Instant::now();
    let verbose = std::env::var("PER_STEP").is_ok();
    for n in 0..steps {
        let t = std::time::Instant::now();
        sim.set_all_targets(&targets[n % targets.len()]);
        sim.step();
        if verbose {
            eprint!(
                "{:.2} ",
                t.elapsed().as_secs_f64() * 1e6 / (worlds * config.substeps) as f64
            );
        }
    }
    let us = start.elapsed().as_secs_f64() * 1e6 / (steps * worlds * config.substeps) as f64;
    let mut sum = 0.0f64;
    for w in 0..worlds {
        sum += sim.q(w).iter().map(|&x| x as f64).sum::<f64>();
    }
    println!(
        "{ground} ({} lanes): {us:.3} µs per world-substep, checksum {sum:.9e}",
        T::LANES
    );
}
