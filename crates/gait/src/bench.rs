//! `gait bench …`: measured speed, with a reference timed in the same run.

use std::io::Write;
use std::process::Command;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use gait_model::{Model, RootJoint};
use gait_sim::{Batch, F32x8, F64x4, Real, Scalar, Sim, SimConfig, TrainPack};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use crate::stats::{median, median_by};

const PINOCCHIO_SCRIPT: &str = include_str!("../../../tools/bench_pinocchio.py");
const MUJOCO_SCRIPT: &str = include_str!("../../../tools/bench_mujoco.py");
const MUJOCO_MODEL_SCRIPT: &str = include_str!("../../../tools/mujoco_go2.py");
const TORCH_SCRIPT: &str = include_str!("../../../tools/bench_torch.py");

#[derive(Serialize)]
struct DynamicsRow {
    scalar: &'static str,
    lanes: usize,
    worlds: usize,
    threads: usize,
    /// Wall time of one forward-dynamics call divided by the worlds (median).
    us_per_world: f64,
    /// `us_per_world × threads`: the cost in core time.
    us_per_world_per_core: f64,
}

#[derive(Serialize)]
struct DynamicsReport {
    robot: String,
    nv: usize,
    what: &'static str,
    rows: Vec<DynamicsRow>,
    pinocchio: Option<serde_json::Value>,
    pinocchio_not_measured: Option<String>,
    /// Pinocchio's M + nle + Cholesky per call over gait's f32 time per world
    /// per core at 4096 worlds and 1 thread.
    speedup_per_core_vs_pinocchio: Option<f64>,
}

/// A deterministic spread of states: random orientation, joints inside
/// their limits, moderate velocities and torques.
fn fill_states<T: Real>(model: &Model, batch: &mut Batch<T>) {
    let mut seed = 0x2545_f491_4f6c_dd1d_u64;
    let mut uniform = move |lo: f64, hi: f64| {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        lo + (hi - lo) * ((seed >> 11) as f64 / (1u64 << 53) as f64)
    };
    let of = <T::Scalar as Scalar>::of;
    for w in 0..batch.worlds() {
        let mut q = Vec::with_capacity(model.nq());
        if model.root_joint == RootJoint::Floating {
            let quat: [f64; 4] = std::array::from_fn(|_| uniform(-1.0, 1.0));
            let norm = quat.iter().map(|x| x * x).sum::<f64>().sqrt();
            q.extend([uniform(-1.0, 1.0), uniform(-1.0, 1.0), uniform(0.2, 0.5)]);
            q.extend(quat.iter().map(|x| x / norm));
        }
        for j in model.joints() {
            q.push(uniform(j.limits.lower.max(-3.0), j.limits.upper.min(3.0)));
        }
        let v: Vec<_> = (0..model.nv()).map(|_| of(uniform(-1.0, 1.0))).collect();
        let tau: Vec<_> = (0..model.nv()).map(|_| of(uniform(-5.0, 5.0))).collect();
        batch.set_q(w, &q.into_iter().map(of).collect::<Vec<_>>());
        batch.set_v(w, &v);
        batch.set_tau(w, &tau);
    }
}

/// Median over samples of the time per call; each sample runs long enough
/// (≥ 20 ms) to swamp the timer.
fn median_call_time(mut call: impl FnMut()) -> Duration {
    call();
    let mut calls = 1u32;
    loop {
        let start = Instant::now();
        for _ in 0..calls {
            call();
        }
        if start.elapsed() >= Duration::from_millis(20) {
            break;
        }
        calls *= 2;
    }
    let samples: Vec<Duration> = (0..7)
        .map(|_| {
            let start = Instant::now();
            for _ in 0..calls {
                call();
            }
            start.elapsed() / calls
        })
        .collect();
    median_by(&samples, Duration::as_secs_f64).expect("seven samples")
}

fn bench_dynamics_one<T: Real>(
    model: &Model,
    worlds: usize,
    threads: usize,
) -> Result<DynamicsRow> {
    let mut batch = Batch::<T>::new(model, worlds, threads)?;
    fill_states(model, &mut batch);
    let per_call = median_call_time(|| batch.forward_dynamics());
    let us_per_world = per_call.as_secs_f64() * 1e6 / worlds as f64;
    Ok(DynamicsRow {
        scalar: <T::Scalar as Scalar>::name(),
        lanes: T::LANES,
        worlds,
        threads,
        us_per_world,
        us_per_world_per_core: us_per_world * threads as f64,
    })
}

/// Writes the robot's URDF and the given scripts to a temporary folder and
/// runs the first script with Python; returns its last line as JSON.
fn run_python(
    model: &Model,
    scripts: &[(&str, &str)],
    args: &[String],
) -> std::result::Result<serde_json::Value, String> {
    let dir = std::env::temp_dir().join(format!("gait-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
    let urdf = match &model.source {
        Some(path) => path.clone(),
        None => {
            let path = dir.join("go2.urdf");
            std::fs::write(&path, gait_model::builtin::GO2_URDF).map_err(|e| e.to_string())?;
            path
        }
    };
    for (name, text) in scripts {
        std::fs::write(dir.join(name), text).map_err(|e| e.to_string())?;
    }
    let out = Command::new("python3")
        .arg(dir.join(scripts[0].0))
        .arg(&urdf)
        .args(args)
        .output();
    let _ = std::fs::remove_dir_all(&dir);
    let out = out.map_err(|e| format!("python3 did not run: {e}"))?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        let last = err.lines().last().unwrap_or("").to_string();
        return Err(format!("the Python reference failed ({last})"));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().last().unwrap_or("");
    serde_json::from_str(line)
        .map_err(|e| format!("unexpected output from the reference script: {e}"))
}

fn pinocchio(model: &Model) -> std::result::Result<serde_json::Value, String> {
    let root = match model.root_joint {
        RootJoint::Floating => "floating",
        RootJoint::Fixed => "fixed",
    };
    run_python(
        model,
        &[("bench_pinocchio.py", PINOCCHIO_SCRIPT)],
        &[root.to_string()],
    )
    .map_err(|e| format!("{e}; pip install pin"))
}

pub fn dynamics(model: &Model, json: bool) -> Result<String> {
    // (scalar, lanes): f32 in the training pack and in packs of 8, f64 in 4.
    let mut packs = vec![("f32", TrainPack::LANES)];
    if TrainPack::LANES != 8 {
        packs.push(("f32", 8));
    }
    packs.push(("f64", 4));
    let configs: Vec<((&str, usize), usize, usize)> = packs
        .into_iter()
        .flat_map(|pack| {
            [1, 64, 4096]
                .into_iter()
                .flat_map(move |w| [1, 2].map(|t| (pack, w, t)))
        })
        .collect();
    let progress = progress_bar(configs.len() as u64 + 1, "bench dynamics", "");
    let mut rows = Vec::new();
    for ((scalar, lanes), worlds, threads) in configs {
        progress.set_message(format!(
            "{scalar}×{lanes} {worlds} worlds {threads} threads"
        ));
        rows.push(match (scalar, lanes) {
            ("f64", _) => bench_dynamics_one::<F64x4>(model, worlds, threads)?,
            (_, 8) => bench_dynamics_one::<F32x8>(model, worlds, threads)?,
            _ => bench_dynamics_one::<TrainPack>(model, worlds, threads)?,
        });
        progress.inc(1);
    }
    progress.set_message("Pinocchio");
    let pin = pinocchio(model);
    progress.finish_and_clear();

    let reference = rows.iter().find(|r| {
        r.scalar == "f32" && r.lanes == TrainPack::LANES && r.worlds == 4096 && r.threads == 1
    });
    let pin_us = pin
        .as_ref()
        .ok()
        .and_then(|p| p["us_per_call_m_nle_cholesky"].as_f64());
    let report = DynamicsReport {
        robot: model.name.clone(),
        nv: model.nv(),
        what: "mass matrix (CRBA) + bias forces (RNEA) + sparse LTDL factor and solve, per world",
        speedup_per_core_vs_pinocchio: pin_us
            .zip(reference)
            .map(|(p, r)| p / r.us_per_world_per_core),
        pinocchio: pin.as_ref().ok().cloned(),
        pinocchio_not_measured: pin.err(),
        rows,
    };
    if json {
        return Ok(serde_json::to_string_pretty(&report)?);
    }
    let mut s = Vec::new();
    writeln!(
        s,
        "forward dynamics of {} (nv {}): {}",
        report.robot, report.nv, report.what
    )?;
    writeln!(
        s,
        "{:>6} {:>5} {:>7} {:>7} {:>12} {:>16}",
        "scalar", "lanes", "worlds", "threads", "µs/world", "µs/world/core"
    )?;
    for r in &report.rows {
        writeln!(
            s,
            "{:>6} {:>5} {:>7} {:>7} {:>12.3} {:>16.3}",
            r.scalar, r.lanes, r.worlds, r.threads, r.us_per_world, r.us_per_world_per_core
        )?;
    }
    match (&report.pinocchio, &report.pinocchio_not_measured) {
        (Some(p), _) => {
            writeln!(
                s,
                "Pinocchio {} (Python, same run): M + nle + Cholesky {:.3} µs/call, aba {:.3} µs/call (Python overhead {:.3} µs per call included)",
                p["pinocchio_version"].as_str().unwrap_or("?"),
                p["us_per_call_m_nle_cholesky"].as_f64().unwrap_or(f64::NAN),
                p["us_per_call_aba"].as_f64().unwrap_or(f64::NAN),
                p["us_python_overhead_per_call"].as_f64().unwrap_or(f64::NAN),
            )?;
            if let Some(x) = report.speedup_per_core_vs_pinocchio {
                writeln!(
                    s,
                    "speedup per core vs Pinocchio (f32 in packs of {}, 4096 worlds, 1 thread): {x:.2}×",
                    TrainPack::LANES
                )?;
            }
        }
        (None, Some(why)) => writeln!(s, "Pinocchio: not measured: {why}")?,
        (None, None) => {}
    }
    Ok(String::from_utf8(s)?)
}

#[derive(Serialize)]
struct SimRow {
    worlds: usize,
    threads: usize,
    /// Environment (policy) steps per second, all worlds together (median).
    env_steps_per_s: f64,
    /// Core time per world and substep.
    us_per_world_substep_per_core: f64,
    mean_contacts: f64,
}

/// Rounds of gait (4096 worlds, 1 thread) and MuJoCo timed one after the other.
const MUJOCO_ROUNDS: usize = 5;

/// Rounds of the plane and the height fields timed one after the other
/// (a third of a second each: more of them than of MuJoCo's).
const FIELD_ROUNDS: usize = 15;

#[derive(Serialize)]
struct HeightFieldCost {
    /// The rounds' medians of each ground alone.
    plane_us: f64,
    field_us: f64,
    slope_us: f64,
    /// The medians of the rounds' ratios (flat field, and 10° slope, over plane).
    ratio: f64,
    slope_ratio: f64,
    /// The training grid's round medians and ratio over the plane.
    grid_us: f64,
    grid_ratio: f64,
    rounds: Vec<FieldRound>,
    /// Collision's share of the substep on the field.
    collision_share: f64,
    /// Where the time goes on each ground (one timed run each).
    plane: GroundStages,
    field: GroundStages,
    slope: GroundStages,
    grid: GroundStages,
}

/// What a ground costs in the collision, and beyond it: the contacts to
/// solve (a robot on a slope might have more than on the plane).
#[derive(Serialize)]
struct GroundStages {
    collision_us: f64,
    /// The constraint rows and their solve.
    constraint_us: f64,
    /// The mean number of contacts a world has.
    contacts: f64,
}

fn ground_stages(model: &Model, config: &SimConfig, bases: &[[f64; 3]]) -> Result<GroundStages> {
    let (rows, contacts) = stage_times_and_contacts(model, config, 4096, bases)?;
    let us = |stages: &[&str]| -> f64 {
        rows.iter()
            .filter(|r| stages.contains(&r.stage))
            .map(|r| r.us_per_world_substep)
            .sum()
    };
    Ok(GroundStages {
        collision_us: us(&["collision"]),
        constraint_us: us(&["constraint rows", "constraint solve"]),
        contacts,
    })
}

#[derive(Serialize)]
struct FieldRound {
    plane_us: f64,
    field_us: f64,
    slope_us: f64,
    grid_us: f64,
    ratio: f64,
    slope_ratio: f64,
    grid_ratio: f64,
}

#[derive(Serialize)]
struct MujocoRound {
    gait_us: f64,
    /// The same worlds in packs of 8 (256-bit vectors), for comparison.
    gait_8_lanes_us: f64,
    mujoco_us: f64,
    ratio: f64,
}

#[derive(Serialize)]
struct SimReport {
    robot: String,
    dt: f64,
    substeps: usize,
    scalar: &'static str,
    /// Worlds per pack (one SIMD lane each).
    lanes: usize,
    what: &'static str,
    memory_bytes_per_world: usize,
    rows: Vec<SimRow>,
    mujoco: Option<serde_json::Value>,
    mujoco_not_measured: Option<String>,
    /// MuJoCo's time per substep over gait's core time per world-substep
    /// (f32, 4096 worlds, 1 thread): the median over alternating rounds.
    ratio_per_core_vs_mujoco: Option<f64>,
    /// The rounds' medians of each side alone.
    mujoco_us_per_substep: Option<f64>,
    gait_us_per_world_substep: Option<f64>,
    mujoco_rounds: Vec<MujocoRound>,
    /// The 4096-world, 1-thread substep on a flat height field against the plane.
    height_field: HeightFieldCost,
    /// Where the time goes (4096 worlds, 1 thread, timed stage by stage).
    stages: Vec<StageRow>,
}

/// `worlds` standing Go2s and eight sets of random PD targets around the
/// standing pose, one per policy step (drawn beforehand, so that the timing
/// is the simulator's).
fn bench_worlds<T: Real<Scalar = f32>>(
    model: &Model,
    config: &SimConfig,
    worlds: usize,
    threads: usize,
    bases: &[[f64; 3]],
) -> Result<(Sim<T>, Vec<Vec<f32>>)> {
    let mut sim = Sim::<T>::new(model, config.clone(), worlds, threads)?;
    let stand: Vec<f64> = gait_model::builtin::go2_default_pose(model);
    let mut q = vec![0.0, 0.0, 0.42, 0.0, 0.0, 0.0, 1.0];
    q.extend(&stand);
    let mut q: Vec<f32> = q.iter().map(|&x| x as f32).collect();
    let zeros = vec![0.0f32; model.nv()];
    for w in 0..worlds {
        // 0.42 m over the ground under each base, where `bases` has one.
        if let Some(b) = bases.get(w) {
            q[..3].copy_from_slice(&[b[0] as f32, b[1] as f32, (b[2] + 0.42) as f32]);
        }
        sim.set_state(w, &q, &zeros);
    }
    let mut uniform = xorshift_uniform(0x9e37_79b9_7f4a_7c15);
    let target_sets: Vec<Vec<f32>> = (0..8)
        .map(|_| {
            (0..worlds * stand.len())
                .map(|k| (stand[k % stand.len()] + 0.6 * (uniform() - 0.5)) as f32)
                .collect()
        })
        .collect();
    Ok((sim, target_sets))
}

fn bench_sim_one<T: Real<Scalar = f32>>(
    model: &Model,
    config: &SimConfig,
    worlds: usize,
    threads: usize,
    bases: &[[f64; 3]],
) -> Result<(SimRow, usize)> {
    let (mut sim, target_sets) = bench_worlds::<T>(model, config, worlds, threads, bases)?;
    let mut n = 0usize;
    let per_step = median_call_time(|| {
        sim.set_all_targets(&target_sets[n % target_sets.len()]);
        sim.step();
        n += 1;
    });
    let contacts = (0..worlds).map(|w| sim.contact_count(w)).sum::<usize>() as f64 / worlds as f64;
    let secs = per_step.as_secs_f64();
    Ok((
        SimRow {
            worlds,
            threads,
            env_steps_per_s: worlds as f64 / secs,
            us_per_world_substep_per_core: secs * 1e6 * threads as f64
                / (worlds * config.substeps) as f64,
            mean_contacts: contacts,
        },
        sim.memory_per_world(),
    ))
}

/// Where a substep's time goes: each stage's core time per world-substep
/// (µs; medians over 15 timed steps on one thread, after 5 untimed).
fn stage_times(model: &Model, config: &SimConfig, worlds: usize) -> Result<Vec<StageRow>> {
    Ok(stage_times_and_contacts(model, config, worlds, &[])?.0)
}

/// [`stage_times`], and the mean number of contacts a world has after
/// each timed step.
fn stage_times_and_contacts(
    model: &Model,
    config: &SimConfig,
    worlds: usize,
    bases: &[[f64; 3]],
) -> Result<(Vec<StageRow>, f64)> {
    let (mut sim, target_sets) = bench_worlds::<TrainPack>(model, config, worlds, 1, bases)?;
    let mut samples: Vec<[f64; gait_sim::STAGES.len()]> = Vec::new();
    let mut contacts = 0usize;
    for n in 0..20 {
        sim.set_all_targets(&target_sets[n % target_sets.len()]);
        let t = sim.step_timed();
        if n >= 5 {
            samples.push(t);
            contacts += (0..worlds).map(|w| sim.contact_count(w)).sum::<usize>();
        }
    }
    let per = 1e6 / (worlds * config.substeps) as f64;
    let medians: Vec<f64> = (0..gait_sim::STAGES.len())
        .map(|k| {
            let v: Vec<f64> = samples.iter().map(|t| t[k]).collect();
            median(&v).expect("15 timed steps") * per
        })
        .collect();
    let total: f64 = medians.iter().sum();
    let rows = gait_sim::STAGES
        .iter()
        .zip(medians)
        .map(|(name, us)| StageRow {
            stage: name,
            us_per_world_substep: us,
            share: us / total,
        })
        .collect();
    Ok((rows, contacts as f64 / (samples.len() * worlds) as f64))
}

#[derive(Serialize)]
struct StageRow {
    stage: &'static str,
    us_per_world_substep: f64,
    share: f64,
}

/// The same 4096 worlds on height fields against the plane: what the
/// field's collision costs. On a flat field (the contacts the plane's, and
/// its level ground taking the plane's code), and on a 10° slope (planar,
/// not level: the plane's code with the slope's normal), and on the
/// `rough` preset's training grid, the robots spread over its tiles (what
/// a rough run's simulator pays). In alternating rounds, as against
/// MuJoCo: the machine's speed drifts. Then each ground's collision and
/// constraint stages and its contacts.
fn height_field_cost(model: &Model, config: &SimConfig) -> Result<HeightFieldCost> {
    use gait_sim::collision::Terrain;
    use gait_sim::heightfield::HeightField;
    let flat = HeightField::flat([-10.0, 10.0], [-10.0, 10.0], 0.1, 0.0).expect("a flat field");
    let n = 201;
    let tan = 10f64.to_radians().tan();
    let slope: Vec<f32> = (0..n * n)
        .map(|k| (tan * (-10.0 + 0.1 * (k % n) as f64)) as f32)
        .collect();
    let slope = HeightField::new(n, n, 0.1, [-10.0, -10.0], slope).expect("a slope");
    let on = |field: HeightField| SimConfig {
        terrain: Terrain::HeightField(std::sync::Arc::new(field)),
        ..config.clone()
    };
    let (on_flat, on_slope) = (on(flat), on(slope));
    let (grid, bases) = training_grid(4096);
    let on_grid = on(grid);
    let time = |c: &SimConfig, bases: &[[f64; 3]]| -> Result<f64> {
        Ok(bench_sim_one::<TrainPack>(model, c, 4096, 1, bases)?
            .0
            .us_per_world_substep_per_core)
    };
    let mut rounds = Vec::new();
    for _ in 0..FIELD_ROUNDS {
        let (plane_us, field_us, slope_us, grid_us) = (
            time(config, &[])?,
            time(&on_flat, &[])?,
            time(&on_slope, &[])?,
            time(&on_grid, &bases)?,
        );
        rounds.push(FieldRound {
            plane_us,
            field_us,
            slope_us,
            grid_us,
            ratio: field_us / plane_us,
            slope_ratio: slope_us / plane_us,
            grid_ratio: grid_us / plane_us,
        });
    }
    let median_of = |f: fn(&FieldRound) -> f64| {
        let v: Vec<f64> = rounds.iter().map(f).collect();
        median(&v).expect("FIELD_ROUNDS > 0")
    };
    Ok(HeightFieldCost {
        plane_us: median_of(|r| r.plane_us),
        field_us: median_of(|r| r.field_us),
        slope_us: median_of(|r| r.slope_us),
        ratio: median_of(|r| r.ratio),
        slope_ratio: median_of(|r| r.slope_ratio),
        grid_us: median_of(|r| r.grid_us),
        grid_ratio: median_of(|r| r.grid_ratio),
        collision_share: stage_times(model, &on_flat, 4096)?
            .iter()
            .find(|r| r.stage == "collision")
            .map(|r| r.share)
            .unwrap_or(f64::NAN),
        plane: ground_stages(model, config, &[])?,
        field: ground_stages(model, &on_flat, &[])?,
        slope: ground_stages(model, &on_slope, &[])?,
        grid: ground_stages(model, &on_grid, &bases)?,
        rounds,
    })
}

/// Uniform draws in [0, 1) from a xorshift64 stream: the bench's fixed
/// targets and scatter, the same on every run.
fn xorshift_uniform(mut seed: u64) -> impl FnMut() -> f64 {
    move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The `rough` preset's terrain grid (legged_gym's mix: slopes, rough
/// slopes, stairs up and down, obstacles; 10 levels × 20 columns of 8 m
/// tiles), and `worlds` places on it: world w on tile w mod 200, up to 3 m
/// from its platform's centre (a fixed scatter), on the ground there.
fn training_grid(worlds: usize) -> (gait_sim::heightfield::HeightField, Vec<[f64; 3]>) {
    let terrain = gait_env::terrain::Terrain::generate(&Default::default());
    let mut uniform = xorshift_uniform(0x2545_f491_4f6c_dd1d);
    let bases = (0..worlds)
        .map(|w| {
            let o = terrain.tiles[w % terrain.tiles.len()].origin;
            let (x, y) = (
                o[0] + 6.0 * (uniform() - 0.5),
                o[1] + 6.0 * (uniform() - 0.5),
            );
            [x, y, terrain.field.height(x, y)]
        })
        .collect();
    (terrain.field, bases)
}

/// gait (4096 worlds, 1 thread) and MuJoCo timed in alternation: the
/// machine's speed drifts (a shared VM), so the ratio is the median of the
/// rounds'. Returns the rounds and MuJoCo's last report (or why none).
fn mujoco_rounds(
    model: &Model,
    config: &SimConfig,
    progress: &ProgressBar,
) -> Result<(
    Vec<MujocoRound>,
    std::result::Result<serde_json::Value, String>,
)> {
    let mut rounds = Vec::new();
    let mut mujoco = Err(String::new());
    for round in 0..MUJOCO_ROUNDS {
        progress.set_message(format!("MuJoCo, round {} of {MUJOCO_ROUNDS}", round + 1));
        let (gait, _) = bench_sim_one::<TrainPack>(model, config, 4096, 1, &[])?;
        let (gait_8, _) = bench_sim_one::<F32x8>(model, config, 4096, 1, &[])?;
        mujoco = run_python(
            model,
            &[
                ("bench_mujoco.py", MUJOCO_SCRIPT),
                ("mujoco_go2.py", MUJOCO_MODEL_SCRIPT),
            ],
            &[config.timestep().to_string(), config.substeps.to_string()],
        )
        .map_err(|e| format!("{e}; pip install mujoco"));
        match mujoco
            .as_ref()
            .ok()
            .and_then(|m| m["us_per_substep"].as_f64())
        {
            Some(mj) => rounds.push(MujocoRound {
                gait_us: gait.us_per_world_substep_per_core,
                gait_8_lanes_us: gait_8.us_per_world_substep_per_core,
                mujoco_us: mj,
                ratio: mj / gait.us_per_world_substep_per_core,
            }),
            None => break,
        }
    }
    Ok((rounds, mujoco))
}

/// `gait bench sim`'s text: the table, the stages, the field, MuJoCo.
fn sim_table(report: &SimReport) -> Result<String> {
    let mut s = Vec::new();
    writeln!(
        s,
        "simulation of {} at dt {} s, {} substeps ({} in packs of {}): {}",
        report.robot, report.dt, report.substeps, report.scalar, report.lanes, report.what
    )?;
    writeln!(
        s,
        "{:>7} {:>7} {:>14} {:>22} {:>9}",
        "worlds", "threads", "env steps/s", "µs/world-substep/core", "contacts"
    )?;
    for r in &report.rows {
        writeln!(
            s,
            "{:>7} {:>7} {:>14.0} {:>22.3} {:>9.2}",
            r.worlds,
            r.threads,
            r.env_steps_per_s,
            r.us_per_world_substep_per_core,
            r.mean_contacts
        )?;
    }
    writeln!(
        s,
        "memory per world (4096 worlds): {} bytes",
        report.memory_bytes_per_world
    )?;
    writeln!(
        s,
        "where a substep's time goes (4096 worlds, 1 thread, each stage timed):"
    )?;
    for r in &report.stages {
        writeln!(
            s,
            "  {:<30} {:>7.3} µs/world-substep {:>5.1} %",
            r.stage,
            r.us_per_world_substep,
            100.0 * r.share
        )?;
    }
    let h = &report.height_field;
    let per_round = |f: fn(&FieldRound) -> f64, digits: usize| {
        h.rounds
            .iter()
            .map(|r| format!("{:.digits$}", f(r)))
            .collect::<Vec<_>>()
            .join(", ")
    };
    writeln!(
        s,
        "on height fields (4096 worlds, 1 thread, {} rounds alternating with the plane):",
        h.rounds.len()
    )?;
    writeln!(
        s,
        "  plane µs per world-substep:  {}",
        per_round(|r| r.plane_us, 3)
    )?;
    writeln!(
        s,
        "  flat field µs:               {}",
        per_round(|r| r.field_us, 3)
    )?;
    writeln!(
        s,
        "  10° slope µs:                {}",
        per_round(|r| r.slope_us, 3)
    )?;
    writeln!(
        s,
        "  training grid µs:            {}",
        per_round(|r| r.grid_us, 3)
    )?;
    writeln!(
        s,
        "  over the plane (medians of the rounds): flat field {:+.0} % (collision {:.0} % of its substep), 10° slope {:+.0} %, training grid {:+.0} %",
        100.0 * (h.ratio - 1.0),
        100.0 * h.collision_share,
        100.0 * (h.slope_ratio - 1.0),
        100.0 * (h.grid_ratio - 1.0)
    )?;
    for (name, g) in [
        ("plane", &h.plane),
        ("flat field", &h.field),
        ("10° slope", &h.slope),
        ("training grid", &h.grid),
    ] {
        writeln!(
            s,
            "  {name:<13} collision {:.3} µs, constraint rows and solve {:.3} µs, {:.1} contacts a world",
            g.collision_us, g.constraint_us, g.contacts
        )?;
    }
    match (&report.mujoco, &report.mujoco_not_measured) {
        (Some(m), _) => {
            writeln!(
                s,
                "MuJoCo {} (same model and substep, 1 thread, {} rounds alternating with gait at 4096 worlds, 1 thread):",
                m["mujoco_version"].as_str().unwrap_or("?"),
                report.mujoco_rounds.len()
            )?;
            let list = |f: fn(&MujocoRound) -> f64, digits: usize| {
                let v: Vec<String> = report
                    .mujoco_rounds
                    .iter()
                    .map(|r| format!("{:.digits$}", f(r)))
                    .collect();
                v.join(", ")
            };
            writeln!(
                s,
                "  MuJoCo µs per substep:      {}",
                list(|r| r.mujoco_us, 2)
            )?;
            writeln!(
                s,
                "  gait µs per world-substep:  {}",
                list(|r| r.gait_us, 3)
            )?;
            writeln!(s, "  ratio:                      {}", list(|r| r.ratio, 2))?;
            writeln!(
                s,
                "  gait in packs of 8 µs:      {}",
                list(|r| r.gait_8_lanes_us, 3)
            )?;
            if let Some(x) = report.ratio_per_core_vs_mujoco {
                writeln!(
                    s,
                    "ratio per core vs MuJoCo (4096 worlds, 1 thread, median of the rounds): {x:.2}×"
                )?;
            }
        }
        (None, Some(why)) => writeln!(s, "MuJoCo: not measured: {why}")?,
        (None, None) => {}
    }
    Ok(String::from_utf8(s)?)
}

pub fn sim(model: &Model, json: bool) -> Result<String> {
    let config = SimConfig {
        armature: Some(0.1),
        ..SimConfig::default()
    };
    let configs: Vec<(usize, usize)> = [1, 64, 1024, 4096]
        .into_iter()
        .flat_map(|w| [1, 2].map(|t| (w, t)))
        .collect();
    let progress = progress_bar(configs.len() as u64 + 1, "bench sim", "");
    let mut rows = Vec::new();
    let mut memory = 0;
    for (worlds, threads) in configs {
        progress.set_message(format!("{worlds} worlds {threads} threads"));
        let (row, mem) = bench_sim_one::<TrainPack>(model, &config, worlds, threads, &[])?;
        if worlds == 4096 {
            memory = mem;
        }
        rows.push(row);
        progress.inc(1);
    }
    progress.set_message("stages");
    let stages = stage_times(model, &config, 4096)?;
    progress.set_message("height field");
    let height_field = height_field_cost(model, &config)?;
    let (rounds, mujoco) = mujoco_rounds(model, &config, &progress)?;
    progress.finish_and_clear();
    let median_of = |f: fn(&MujocoRound) -> f64| median(&rounds.iter().map(f).collect::<Vec<_>>());
    let report = SimReport {
        robot: model.name.clone(),
        dt: config.dt,
        substeps: config.substeps,
        scalar: "f32",
        lanes: TrainPack::LANES,
        what: "policy steps of PD control, contacts (pyramidal cone, PGS) and implicit-damping Euler, random PD targets",
        memory_bytes_per_world: memory,
        ratio_per_core_vs_mujoco: median_of(|r| r.ratio),
        mujoco_us_per_substep: median_of(|r| r.mujoco_us),
        gait_us_per_world_substep: median_of(|r| r.gait_us),
        mujoco_rounds: rounds,
        height_field,
        mujoco: mujoco.as_ref().ok().cloned(),
        mujoco_not_measured: mujoco.err(),
        rows,
        stages,
    };
    if json {
        return Ok(serde_json::to_string_pretty(&report)?);
    }
    sim_table(&report)
}

#[derive(Serialize)]
struct LearnRow {
    network: String,
    threads: usize,
    /// gait's matrix products: `f32` or `bf16` (AMX or AVX512-BF16, f32 accumulation).
    precision: &'static str,
    samples: usize,
    epochs: usize,
    mini_batches: usize,
    learn_iteration_s: f64,
    inference_4096_ms: f64,
    /// PyTorch in f32, and under bf16 autocast, on the same work.
    torch_learn_iteration_s: Option<f64>,
    torch_bf16_learn_iteration_s: Option<f64>,
    torch_inference_4096_ms: Option<f64>,
    /// PyTorch f32's time over gait's for the learning iteration (> 1: gait is faster).
    ratio_vs_pytorch: Option<f64>,
    /// PyTorch bf16 autocast's time over gait's.
    ratio_vs_pytorch_bf16: Option<f64>,
    /// The matrix products' flops (6 per weight per sample per epoch:
    /// forward, and the input and weight gradients) over the time.
    gflop_per_s: f64,
    torch_gflop_per_s: Option<f64>,
    /// `gflop_per_s` over the peak of `threads` cores in this row's
    /// precision (f32 FMA units; for bf16 the unit it runs on).
    peak_fraction: Option<f64>,
}

#[derive(Serialize)]
struct LearnReport {
    what: String,
    cpu: CpuPeak,
    rows: Vec<LearnRow>,
    torch_not_measured: Option<String>,
    /// Why PyTorch's bf16 autocast was not timed, when it was not.
    torch_bf16_not_measured: Option<String>,
}

/// This CPU's arithmetic peak per core, from its clock and vector units.
#[derive(Serialize, Clone)]
pub struct CpuPeak {
    pub ghz: Option<f64>,
    /// f32 flops per cycle: 2 FMA ports × lanes × 2 (AVX-512: 64; AVX2: 32).
    pub f32_flop_per_cycle: f64,
    /// bf16 flops per cycle of the unit gait's bf16 products run on
    /// (`gait_learner::bf16::unit`): AMX tiles (1024), else AVX512-BF16
    /// (2 ports × 16 lanes × 2 products × 2: 128), when present.
    pub bf16_flop_per_cycle: Option<f64>,
    /// That unit's name.
    pub bf16_unit: Option<&'static str>,
    /// Whether the CPU multiplies bf16 itself (AVX512-BF16 or AMX-BF16);
    /// elsewhere libraries emulate it, far slower than f32.
    pub native_bf16: bool,
}

impl CpuPeak {
    /// Read from /proc/cpuinfo (Linux); the clock is unknown elsewhere.
    pub fn detect() -> Self {
        let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
        let field = |name: &str| {
            info.lines()
                .find(|l| l.starts_with(name))
                .and_then(|l| l.split(':').nth(1))
                .map(|v| v.trim().to_string())
        };
        let ghz = field("cpu MHz")
            .and_then(|v| v.parse::<f64>().ok())
            .map(|mhz| mhz / 1e3);
        let flags = field("flags").unwrap_or_default();
        let has = |f: &str| flags.split_whitespace().any(|x| x == f);
        let f32_flop_per_cycle = if has("avx512f") {
            64.0
        } else if has("fma") {
            32.0
        } else {
            8.0
        };
        // The unit gait's bf16 products run on (AMX needs the OS's tile
        // permission too, which the flags do not show).
        use gait_learner::bf16::Unit;
        let (bf16_flop_per_cycle, bf16_unit) = match gait_learner::bf16::unit() {
            Some(Unit::Amx) => (Some(1024.0), Some("AMX-BF16")),
            Some(Unit::Avx512Bf16) => (Some(128.0), Some("AVX512-BF16")),
            None => (None, None),
        };
        Self {
            ghz,
            f32_flop_per_cycle,
            bf16_flop_per_cycle,
            bf16_unit,
            native_bf16: has("amx_bf16") || has("avx512_bf16"),
        }
    }
    /// f32 GFLOP/s of one core.
    pub fn f32_gflops(&self) -> Option<f64> {
        self.ghz.map(|g| g * self.f32_flop_per_cycle)
    }
    /// bf16 GFLOP/s of one core's bf16 unit.
    pub fn bf16_gflops(&self) -> Option<f64> {
        Some(self.ghz? * self.bf16_flop_per_cycle?)
    }
    pub fn describe(&self) -> String {
        match self.ghz {
            None => "CPU clock unknown: no peak".into(),
            Some(g) => {
                let mut s = format!(
                    "CPU at {g:.2} GHz: f32 peak {:.0} GFLOP/s per core ({} flop/cycle",
                    g * self.f32_flop_per_cycle,
                    self.f32_flop_per_cycle
                );
                if self.f32_flop_per_cycle == 64.0 {
                    s.push_str(": AVX-512, 2 FMA ports");
                }
                s.push(')');
                if let (Some(b), Some(unit)) = (self.bf16_flop_per_cycle, self.bf16_unit) {
                    s.push_str(&format!("; {unit} peak {:.0} GFLOP/s per core", g * b));
                }
                s
            }
        }
    }
}

/// Weights of an MLP's matrices (biases aside).
fn mlp_weights(input: usize, hidden: &[usize], output: usize) -> usize {
    let mut dims = vec![input];
    dims.extend(hidden);
    dims.push(output);
    dims.windows(2).map(|w| w[0] * w[1]).sum()
}

fn run_torch(args: &[String]) -> std::result::Result<serde_json::Value, String> {
    let dir = std::env::temp_dir().join(format!("gait-bench-torch-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
    let script = dir.join("bench_torch.py");
    std::fs::write(&script, TORCH_SCRIPT).map_err(|e| e.to_string())?;
    let out = Command::new("python3").arg(&script).args(args).output();
    let _ = std::fs::remove_dir_all(&dir);
    let out = out.map_err(|e| format!("python3 did not run: {e}"))?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        return Err(format!(
            "PyTorch is not usable ({}); pip install torch",
            err.lines().last().unwrap_or("")
        ));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(text.lines().last().unwrap_or("")).map_err(|e| e.to_string())
}

/// The learner's PPO iteration and rollout inference against PyTorch's
/// (f32, and bf16 autocast), for two networks at 1 and 2 threads, in f32
/// and, where the CPU has AMX or AVX512-BF16, in bf16: one learning iteration of the seed's
/// PPO settings (or, with `quick`, one 51,200-sample mini-batch step) on
/// synthetic rollouts of 48 observations and 12 actions.
pub fn learn(quick: bool, json: bool) -> Result<String> {
    use gait_learner::nn::Precision;
    use gait_learner::PpoConfig;
    let (obs, actions, envs) = (48, 12, 4096);
    let networks: [(&str, Vec<usize>); 2] = [
        ("512-256-128 (seed)", vec![512, 256, 128]),
        ("256-128-64", vec![256, 128, 64]),
    ];
    let (steps, epochs, minibatches) = if quick { (50, 1, 4) } else { (50, 5, 1) };
    let samples = envs * steps;
    // With `quick` one epoch of 4 mini-batches is timed and a single
    // mini-batch's share reported.
    let per = if quick { minibatches as f64 } else { 1.0 };
    let precisions: Vec<Precision> = if gait_learner::bf16::available() {
        vec![Precision::F32, Precision::Bf16]
    } else {
        vec![Precision::F32]
    };
    let progress = progress_bar(4 * precisions.len() as u64, "bench learn", "");
    let cpu = CpuPeak::detect();
    let mut rows = Vec::new();
    let mut torch_error = None;
    for (name, hidden) in &networks {
        for threads in [1, 2] {
            progress.set_message(format!("{name}, {threads} threads, PyTorch"));
            let torch = run_torch(&[
                LEARN_REPEATS.to_string(),
                obs.to_string(),
                actions.to_string(),
                hidden
                    .iter()
                    .map(|h| h.to_string())
                    .collect::<Vec<_>>()
                    .join(","),
                samples.to_string(),
                epochs.to_string(),
                minibatches.to_string(),
                envs.to_string(),
                threads.to_string(),
                if cpu.native_bf16 { "1" } else { "0" }.to_string(),
            ]);
            let field = |key: &str| torch.as_ref().ok().and_then(|t| t[key].as_f64());
            let (torch_learn, torch_bf16, torch_infer) = (
                field("learn_iteration_s").map(|x| x / per),
                field("learn_iteration_bf16_s").map(|x| x / per),
                field("inference_s"),
            );
            if let Err(e) = &torch {
                torch_error = Some(e.clone());
            }
            for &precision in &precisions {
                progress.set_message(format!("{name}, {threads} threads, {precision:?}"));
                let cfg = PpoConfig {
                    actor_hidden: hidden.clone(),
                    critic_hidden: hidden.clone(),
                    num_learning_epochs: epochs,
                    num_mini_batches: minibatches,
                    steps_per_env: steps,
                    threads,
                    precision,
                    ..PpoConfig::preset("seed").expect("seed preset")
                };
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()?;
                let (learn, infer_s) = pool.install(|| time_learner(cfg, obs, actions, envs));
                let learn_s = learn / per;
                let row_samples = if quick {
                    samples / minibatches
                } else {
                    samples
                };
                // Actor and critic (the critic here sees the same observations).
                let weights = mlp_weights(obs, hidden, actions) + mlp_weights(obs, hidden, 1);
                let gflop = 6.0 * (weights * row_samples * epochs) as f64 / 1e9;
                let peak = match precision {
                    Precision::F32 => cpu.f32_gflops(),
                    Precision::Bf16 => cpu.bf16_gflops(),
                };
                rows.push(LearnRow {
                    network: name.to_string(),
                    threads,
                    precision: match precision {
                        Precision::F32 => "f32",
                        Precision::Bf16 => "bf16",
                    },
                    samples: row_samples,
                    epochs,
                    mini_batches: if quick { 1 } else { minibatches },
                    learn_iteration_s: learn_s,
                    inference_4096_ms: infer_s * 1e3,
                    torch_learn_iteration_s: torch_learn,
                    torch_bf16_learn_iteration_s: torch_bf16,
                    torch_inference_4096_ms: torch_infer.map(|x| x * 1e3),
                    ratio_vs_pytorch: torch_learn.map(|t| t / learn_s),
                    ratio_vs_pytorch_bf16: torch_bf16.map(|t| t / learn_s),
                    gflop_per_s: gflop / learn_s,
                    torch_gflop_per_s: torch_learn.map(|t| gflop / t),
                    peak_fraction: peak.map(|p| gflop / learn_s / (p * threads as f64)),
                });
                progress.inc(1);
            }
        }
    }
    progress.finish_and_clear();
    let report = LearnReport {
        what: format!(
            "{}, median of {LEARN_REPEATS} after a warm-up",
            if quick {
                "one 51,200-sample mini-batch step (actor + critic forward, backward, Adam)"
            } else {
                "one learning iteration: 5 epochs × 1 mini-batch of 204,800 samples"
            }
        ),
        torch_bf16_not_measured: (!cpu.native_bf16).then(|| {
            "this CPU has neither AVX512-BF16 nor AMX-BF16, so PyTorch would emulate bf16 \
             products (oneDNN: 1.4 GFLOP/s where f32 ran at 58 on an AMD EPYC Zen 2)"
                .to_string()
        }),
        cpu,
        rows,
        torch_not_measured: torch_error,
    };
    if json {
        return Ok(serde_json::to_string_pretty(&report)?);
    }
    learn_table(&report)
}

/// Timed updates per row, after one that warms up, in gait and in the
/// PyTorch script: their median is reported (single updates here moved by
/// up to 25 % from run to run).
const LEARN_REPEATS: usize = 3;

/// The median time of a PPO update of a rollout of noise ([`LEARN_REPEATS`]
/// of them after one that touches every buffer, as the PyTorch script
/// warms up), and the median time of one rollout step's inference (s).
fn time_learner(
    cfg: gait_learner::PpoConfig,
    obs: usize,
    actions: usize,
    envs: usize,
) -> (f64, f64) {
    let steps = cfg.steps_per_env;
    let mut ppo = gait_learner::Ppo::new(obs, actions, envs, cfg);
    let mut seed = 0x2545_f491_4f6c_dd1d_u64;
    let mut noise = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 40) as f32 / (1u64 << 24) as f32 - 0.5
    };
    let observations: Vec<f32> = (0..envs * obs).map(|_| noise()).collect();
    let rewards: Vec<f32> = (0..envs).map(|_| noise()).collect();
    let (dones, timeouts) = (vec![false; envs], vec![false; envs]);
    let (mut infer, mut learn) = (Vec::new(), Vec::new());
    for rep in 0..=LEARN_REPEATS {
        for _ in 0..steps {
            let t = Instant::now();
            ppo.act(&observations);
            if rep > 0 {
                infer.push(t.elapsed().as_secs_f64());
            }
            ppo.process_step(&rewards, &dones, &timeouts);
        }
        let t = Instant::now();
        ppo.update(&observations);
        if rep > 0 {
            learn.push(t.elapsed().as_secs_f64());
        }
    }
    (
        median(&learn).expect("LEARN_REPEATS > 1"),
        median(&infer).expect("a rollout of steps"),
    )
}

/// The report as a table.
fn learn_table(report: &LearnReport) -> Result<String> {
    let mut s = Vec::new();
    writeln!(
        s,
        "PPO learning ({}); rollout inference over 4096 observations",
        report.what
    )?;
    writeln!(s, "{}", report.cpu.describe())?;
    writeln!(
        s,
        "{:<20} {:>7} {:>5} {:>8} {:>8} {:>7} {:>9} {:>9} {:>10} {:>9} {:>9}",
        "network",
        "threads",
        "prec",
        "learn s",
        "GFLOP/s",
        "% peak",
        "infer ms",
        "torch s",
        "torch bf16",
        "× torch",
        "× bf16"
    )?;
    for r in &report.rows {
        let opt = |v: Option<f64>, p: usize| v.map_or("-".to_string(), |x| format!("{x:.p$}"));
        writeln!(
            s,
            "{:<20} {:>7} {:>5} {:>8.3} {:>8.1} {:>7} {:>9.2} {:>9} {:>10} {:>9} {:>9}",
            r.network,
            r.threads,
            r.precision,
            r.learn_iteration_s,
            r.gflop_per_s,
            opt(r.peak_fraction.map(|f| 100.0 * f), 1),
            r.inference_4096_ms,
            opt(r.torch_learn_iteration_s, 3),
            opt(r.torch_bf16_learn_iteration_s, 3),
            opt(r.ratio_vs_pytorch, 2),
            opt(r.ratio_vs_pytorch_bf16, 2)
        )?;
    }
    writeln!(
        s,
        "GFLOP/s: the matrix products' flops (6 per weight per sample per epoch) over the time; \
         % peak: of the threads' cores in the row's precision (f32: FMA units; bf16: its unit, AMX or AVX512-BF16); \
         × torch, × bf16: PyTorch's time in f32 and under bf16 autocast over gait's"
    )?;
    if let Some(why) = &report.torch_not_measured {
        writeln!(s, "PyTorch: not measured: {why}")?;
    }
    if let Some(why) = &report.torch_bf16_not_measured {
        writeln!(s, "PyTorch bf16 autocast: not timed: {why}")?;
    }
    Ok(String::from_utf8(s)?)
}

#[derive(Serialize)]
struct TrainRow {
    preset: String,
    /// Threads of the rollout and of the learner.
    threads: usize,
    /// The learner's matrix products (`ppo.precision`).
    precision: &'static str,
    envs: usize,
    steps_per_env: usize,
    network: String,
    iterations_timed: usize,
    /// Median over the timed iterations.
    steps_per_s: f64,
    collection_s: f64,
    learning_s: f64,
    /// Against Genesis' CPU backend with rsl_rl on its Go2 example (4096
    /// environments × 24 steps, 512-256-128), 1,170 steps/s: a figure
    /// measured on this machine and quoted by the issue, not re-measured here
    /// (Genesis is not installed by gait's tools).
    ratio_vs_genesis_quoted: f64,
    /// Steps per second over this preset's at the first thread count.
    scaling: f64,
}

#[derive(Serialize)]
struct TrainReport {
    what: String,
    genesis_quoted_steps_per_s: f64,
    rows: Vec<TrainRow>,
}

/// End-to-end training throughput (collection and learning) of the `seed`
/// and `cpu` presets: one warm-up iteration, then `iterations` timed.
pub fn train(
    iterations: usize,
    threads: &[usize],
    presets: &[String],
    json: bool,
) -> Result<String> {
    const GENESIS: f64 = 1170.0;
    let model = gait_model::builtin::go2();
    let mut rows: Vec<TrainRow> = Vec::new();
    use gait_learner::nn::Precision;
    // Each preset as it is (f32), and with bf16 products where AMX or AVX512-BF16 is.
    let mut precisions = vec![Precision::F32];
    if gait_learner::bf16::available() {
        precisions.push(Precision::Bf16);
    }
    // Every name checked before any is timed.
    for p in presets {
        crate::train::TrainConfig::preset(p)?;
    }
    let runs = presets.len() * threads.len() * precisions.len();
    let progress = progress_bar(
        (runs * (iterations + 1)) as u64,
        "bench train",
        "iterations ",
    );
    let cases = presets.iter().map(String::as_str).flat_map(|p| {
        let precisions = &precisions;
        threads
            .iter()
            .flat_map(move |&t| precisions.iter().map(move |&q| (p, t, q)))
    });
    for (preset, t, precision) in cases {
        let precision_name = match precision {
            Precision::F32 => "f32",
            Precision::Bf16 => "bf16",
        };
        progress.set_message(format!("{preset}, {t} thread(s), {precision_name}"));
        let mut cfg = crate::train::TrainConfig::preset(preset)?;
        cfg.env.threads = t;
        cfg.ppo.threads = t;
        cfg.ppo.precision = precision;
        let network = cfg
            .ppo
            .actor_hidden
            .iter()
            .map(|h| h.to_string())
            .collect::<Vec<_>>()
            .join("-");
        let dir =
            std::env::temp_dir().join(format!("gait-bench-train-{}-{preset}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut trainer = crate::train::Trainer::new(&model, cfg.clone(), dir.clone())?;
        let mut samples = Vec::new();
        for k in 0..=iterations {
            let r = trainer.iterate()?;
            progress.inc(1);
            if k > 0 {
                samples.push((r.steps_per_second(), r.collection_s, r.learning_s));
            }
        }
        drop(trainer);
        let _ = std::fs::remove_dir_all(&dir);
        let (fps, c, l) =
            median_by(&samples, |s| s.0).context("bench train: no timed iteration")?;
        let first = rows
            .iter()
            .find(|r| r.preset == preset && r.precision == precision_name)
            .map_or(fps, |r| r.steps_per_s);
        rows.push(TrainRow {
            preset: preset.into(),
            threads: t,
            precision: precision_name,
            scaling: fps / first,
            envs: cfg.env.num_envs,
            steps_per_env: cfg.ppo.steps_per_env,
            network,
            iterations_timed: iterations,
            steps_per_s: fps,
            collection_s: c,
            learning_s: l,
            ratio_vs_genesis_quoted: fps / GENESIS,
        });
    }
    progress.finish_and_clear();
    let report = TrainReport {
        what: format!(
            "training iterations end to end (rollout + PPO update), median of {iterations} after a warm-up"
        ),
        genesis_quoted_steps_per_s: GENESIS,
        rows,
    };
    if json {
        return Ok(serde_json::to_string_pretty(&report)?);
    }
    let mut s = Vec::new();
    writeln!(s, "gait train throughput ({})", report.what)?;
    writeln!(
        s,
        "{:<6} {:>7} {:>5} {:>6} {:>6} {:>12} {:>12} {:>10} {:>10} {:>8} {:>14}",
        "preset",
        "threads",
        "prec",
        "envs",
        "steps",
        "network",
        "steps/s",
        "collect s",
        "learn s",
        "scaling",
        "× Genesis*"
    )?;
    for r in &report.rows {
        writeln!(
            s,
            "{:<6} {:>7} {:>5} {:>6} {:>6} {:>12} {:>12.0} {:>10.3} {:>10.3} {:>7.2}× {:>14.1}",
            r.preset,
            r.threads,
            r.precision,
            r.envs,
            r.steps_per_env,
            r.network,
            r.steps_per_s,
            r.collection_s,
            r.learning_s,
            r.scaling,
            r.ratio_vs_genesis_quoted
        )?;
    }
    writeln!(
        s,
        "scaling: steps/s over the preset's (in the same precision) at {} thread(s), the rollout and the learner \
         both on the threads given; prec: the learner's matrix products (bf16: on AMX or AVX512-BF16, f32 accumulation).",
        threads.first().copied().unwrap_or(1)
    )?;
    writeln!(
        s,
        "* Genesis (CPU backend) + rsl_rl, Go2 example, 4096 × 24 steps: {GENESIS} steps/s, measured on this machine \
         earlier and quoted, not re-measured in this run."
    )?;
    Ok(String::from_utf8(s)?)
}

/// The benchmarks' progress bar: `prefix [====>   ] pos/len {unit}message`.
fn progress_bar(len: u64, prefix: &'static str, unit: &str) -> ProgressBar {
    let bar = ProgressBar::new(len).with_style(
        ProgressStyle::with_template(&format!(
            "{{prefix}} [{{bar:30}}] {{pos}}/{{len}} {unit}{{msg}}"
        ))
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar.set_prefix(prefix);
    bar
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_mlp_counts_its_weight_matrices() {
        // 48·512 + 512·256 + 256·128 + 128·12, by hand.
        assert_eq!(mlp_weights(48, &[512, 256, 128], 12), 189_952);
        assert_eq!(mlp_weights(3, &[], 2), 6);
    }

    #[test]
    fn the_peak_is_clock_times_flops_per_cycle() {
        let cpu = CpuPeak {
            ghz: Some(2.6),
            f32_flop_per_cycle: 64.0,
            bf16_flop_per_cycle: Some(1024.0),
            bf16_unit: Some("AMX-BF16"),
            native_bf16: true,
        };
        assert!((cpu.f32_gflops().unwrap() - 166.4).abs() < 1e-9);
        let text = cpu.describe();
        assert!(
            text.contains("166 GFLOP/s") && text.contains("AMX-BF16 peak 2662"),
            "{text}"
        );
        let unknown = CpuPeak { ghz: None, ..cpu };
        assert!(unknown.f32_gflops().is_none());
    }
}
