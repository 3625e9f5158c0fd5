//! Steps 4096 Go2s spread over the `rough` preset's training grid on one
//! thread (as `gait bench sim`'s training-grid rounds place them), for
//! `perf record`: `cargo run --release -p gait --example profile_grid -- 40`;
//! `-- 40 stairs_up` puts them on that kind's tiles only (every level).
//! Prints the time per world-substep and a checksum of the final states.
use gait_sim::collision::Terrain;
use gait_sim::{Sim, SimConfig, TrainPack};
use std::sync::Arc;

fn main() {
    let steps: usize = std::env::args()
        .nth(1)
        .map_or(40, |s| s.parse().expect("steps"));
    let kind = std::env::args().nth(2).map(|name| {
        gait_env::terrain::TileKind::from_name(&name)
            .unwrap_or_else(|| panic!("no tile kind '{name}'"))
    });
    let terrain = gait_env::terrain::Terrain::generate(&Default::default());
    let tiles: Vec<_> = terrain
        .tiles
        .iter()
        .filter(|t| kind.is_none_or(|k| t.kind == k))
        .collect();
    assert!(!tiles.is_empty(), "the grid has no tile of that kind");
    let model = gait_model::builtin::go2();
    let config = SimConfig {
        armature: Some(0.1),
        terrain: Terrain::HeightField(Arc::new(terrain.field.clone())),
        ..SimConfig::default()
    };
    let worlds = 4096;
    let mut sim = Sim::<TrainPack>::new(&model, config.clone(), worlds, 1).expect("sim");
    let stand = gait_model::builtin::go2_default_pose(&model);
    let mut q: Vec<f32> = [0.0, 0.0, 0.42, 0.0, 0.0, 0.0, 1.0]
        .iter()
        .chain(&stand)
        .map(|&x| x as f32)
        .collect();
    let zeros = vec![0.0f32; model.nv()];
    let mut seed = 0x2545_f491_4f6c_dd1d_u64;
    let mut uniform = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    for w in 0..worlds {
        let o = tiles[w % tiles.len()].origin;
        let (x, y) = (
            o[0] + 6.0 * (uniform() - 0.5),
            o[1] + 6.0 * (uniform() - 0.5),
        );
        let z = terrain.field.height(x, y) + 0.42;
        q[..3].copy_from_slice(&[x as f32, y as f32, z as f32]);
        sim.set_state(w, &q, &zeros);
    }
    let targets: Vec<f32> = (0..worlds * stand.len())
        .map(|k| (stand[k % stand.len()] + 0.6 * (uniform() - 0.5)) as f32)
        .collect();
    let start = std::time::Instant::now();
    for _ in 0..steps {
        sim.set_all_targets(&targets);
        sim.step();
    }
    let us = start.elapsed().as_secs_f64() * 1e6 / (steps * worlds * config.substeps) as f64;
    let sum: f64 = (0..worlds)
        .map(|w| sim.q(w).iter().map(|&x| x as f64).sum::<f64>())
        .sum();
    println!(
        "training grid ({}): {us:.3} µs per world-substep, checksum {sum:.9e}",
        kind.map_or("every tile", |k| k.name())
    );
}
