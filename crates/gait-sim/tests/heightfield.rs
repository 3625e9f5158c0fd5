//! Height-field ground against MuJoCo on the same fields and settings
//! (tools/gen_mujoco_hfield_traces.py): a ball dropped onto a slope, a box
//! sliding down one, a ball rolling off a stair edge, a box, a capsule and
//! a cylinder across a ridge, and the Go2 standing across a step.

use std::path::Path;
use std::sync::Arc;

use gait_model::Model;
use gait_sim::collision::Terrain;
use gait_sim::heightfield::HeightField;
use gait_sim::{Sim, SimConfig};

fn reference() -> serde_json::Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/mujoco_hfield_traces.json");
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn floats(v: &serde_json::Value) -> Vec<f64> {
    serde_json::from_value(v.clone()).unwrap()
}

fn terrain(scene: &serde_json::Value) -> Terrain {
    let f = &scene["field"];
    let n = |k: &str| f[k].as_u64().unwrap() as usize;
    let heights: Vec<f32> = floats(&f["heights"]).iter().map(|&h| h as f32).collect();
    let o = floats(&f["origin"]);
    let field = HeightField::new(
        n("rows"),
        n("cols"),
        f["spacing"].as_f64().unwrap(),
        [o[0], o[1]],
        heights,
    )
    .unwrap();
    Terrain::HeightField(Arc::new(field))
}

fn config(r: &serde_json::Value, scene: &serde_json::Value) -> SimConfig {
    SimConfig {
        dt: r["timestep"].as_f64().unwrap() * r["substeps"].as_f64().unwrap(),
        substeps: r["substeps"].as_u64().unwrap() as usize,
        kp: r["kp"].as_f64().unwrap(),
        kd: r["kv"].as_f64().unwrap(),
        armature: Some(r["armature"].as_f64().unwrap()),
        terrain: terrain(scene),
        ..SimConfig::default()
    }
}

fn test_model(name: &str) -> Model {
    gait_model::load_file(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/data")
            .join(name),
        &Default::default(),
    )
    .unwrap()
}

/// gait's q from MuJoCo's qpos (w-first quaternion) and v from qvel.
fn from_mujoco(qpos: &[f64], qvel: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let mut q = qpos.to_vec();
    q[3..7].copy_from_slice(&[qpos[4], qpos[5], qpos[6], qpos[3]]);
    let v = gait_sim::conventions::v_from_mujoco(&q, qvel);
    (q, v)
}

/// Runs a scene and returns the largest distance between gait's base
/// position and MuJoCo's over the trace, and the final distance.
fn follow(
    key: &str,
    model: &Model,
    cfg: SimConfig,
    targets: Option<&[f64]>,
) -> (f64, f64, [f64; 3], [f64; 3]) {
    let r = reference();
    let scene = &r[key];
    let cfg = SimConfig {
        terrain: terrain(scene),
        ..cfg
    };
    let mut sim = Sim::<f64>::new(model, cfg, 1, 1).unwrap();
    let (q, v) = from_mujoco(&floats(&scene["start_qpos"]), &floats(&scene["start_qvel"]));
    sim.set_state(0, &q, &v);
    if let Some(t) = targets {
        sim.set_targets(0, t);
    }
    // Against MuJoCo on the same surface of exact primitives where the
    // scene has it (its height-field collider is the looser check).
    let trace = scene
        .get("exact")
        .unwrap_or(&scene["trace"])
        .as_array()
        .unwrap();
    let field_trace = scene["trace"].as_array().unwrap();
    let mut field_worst = 0.0f64;
    let (mut worst, mut last) = (0.0f64, 0.0);
    let (mut ours, mut theirs) = ([0.0; 3], [0.0; 3]);
    for (k, row) in trace.iter().enumerate() {
        sim.step();
        let p = sim.q(0);
        let want = floats(&row["pos"]);
        let on_field = floats(&field_trace[k]["pos"]);
        field_worst = field_worst.max(
            (0..3)
                .map(|i| (p[i] - on_field[i]).powi(2))
                .sum::<f64>()
                .sqrt(),
        );
        last = (0..3).map(|i| (p[i] - want[i]).powi(2)).sum::<f64>().sqrt();
        worst = worst.max(last);
        ours = [p[0], p[1], p[2]];
        theirs = [want[0], want[1], want[2]];
        if k % 10 == 9 {
            eprintln!(
                "  {key} t {:.2}: gait ({:.4}, {:.4}, {:.4}) MuJoCo ({:.4}, {:.4}, {:.4}), {} contacts there",
                row["t"].as_f64().unwrap(),
                p[0],
                p[1],
                p[2],
                want[0],
                want[1],
                want[2],
                row["ncon"]
            );
        }
    }
    eprintln!("{key}: worst {worst:.4} m, final {last:.4} m; from MuJoCo's height field at most {field_worst:.4} m");
    // MuJoCo's own field: the same scene, with its per-prism artefacts.
    assert!(
        field_worst <= 0.06,
        "{key}: {field_worst} m from MuJoCo's height field"
    );
    (worst, last, ours, theirs)
}

fn passive(r: &serde_json::Value, scene: &str) -> SimConfig {
    SimConfig {
        kp: 0.0,
        kd: 0.0,
        ..config(r, &r[scene])
    }
}

#[test]
fn a_ball_dropped_on_a_slope_rolls_down_it_as_in_mujoco() {
    let r = reference();
    let (worst, _, ours, _) = follow(
        "ball_on_slope",
        &test_model("ball.urdf"),
        passive(&r, "ball_on_slope"),
        None,
    );
    // It rolled down the slope (−x) by a good distance.
    assert!(ours[0] < 0.0, "{ours:?}");
    assert!(worst <= 0.002, "worst {worst}");
}

#[test]
fn a_box_slides_down_a_slope_as_in_mujoco() {
    let r = reference();
    let cfg = SimConfig {
        friction: 0.3,
        solver_sweeps: 100,
        ..passive(&r, "box_down_slope")
    };
    let (worst, _, ours, theirs) = follow("box_down_slope", &test_model("box.urdf"), cfg, None);
    // Converged (MuJoCo's Newton is): at the default 10 sweeps the PGS
    // leaves the four corners' friction short and the box 1 cm further.
    // a = g (sin 25° − 0.3 cos 25°) along the slope from rest, for 0.6 s.
    let deg = 25f64.to_radians();
    let a = 9.81 * (deg.sin() - 0.3 * deg.cos());
    let start = floats(&r["box_down_slope"]["start_qpos"]);
    let along = (ours[0] - start[0]) / deg.cos();
    let exact = -0.5 * a * 0.6f64.powi(2);
    eprintln!(
        "box: {along:.4} m along the slope, μ-Coulomb {exact:.4}, MuJoCo {:.4}",
        (theirs[0] - start[0]) / deg.cos()
    );
    assert!((along - exact).abs() <= 0.02 * exact.abs());
    assert!(worst <= 0.002, "worst {worst}");
}

#[test]
fn a_ball_rolls_off_a_stair_edge_as_in_mujoco() {
    let r = reference();
    let (worst, _, ours, _) = follow(
        "ball_off_step",
        &test_model("ball.urdf"),
        passive(&r, "ball_off_step"),
        None,
    );
    // Down on the lower floor, past the edge.
    assert!(ours[0] > 0.2 && (ours[2] - 0.05).abs() < 0.005, "{ours:?}");
    assert!(worst <= 0.005, "worst {worst}");
}

/// A bar, a rod and a can dropped across a ridge that only their middles
/// can meet: they rest on its edges, 10 cm up, as in MuJoCo (on exact
/// primitives), where their own corners, ends or rims would have let them
/// through to the floor.
#[test]
fn a_box_a_capsule_and_a_cylinder_rest_across_a_ridge_as_in_mujoco() {
    let r = reference();
    for (key, urdf, half_height) in [
        ("bar_across_ridge", "bar.urdf", 0.02),
        ("rod_across_ridge", "rod.urdf", 0.02),
        ("can_across_ridge", "can.urdf", 0.025),
    ] {
        let (worst, last, ours, _) = follow(key, &test_model(urdf), passive(&r, key), None);
        // On the ridge's top, 0.1 m up (less the contact's millimetre).
        assert!(
            (ours[2] - (0.1 + half_height)).abs() < 0.002,
            "{key}: at {ours:?}"
        );
        assert!(
            worst <= 0.003 && last <= 0.002,
            "{key}: worst {worst}, final {last}"
        );
    }
}

#[test]
fn the_go2_standing_across_a_step_matches_mujoco() {
    let r = reference();
    let go2 = gait_model::builtin::go2();
    let pose = gait_model::builtin::go2_default_pose(&go2);
    let (worst, last, _, _) = follow(
        "go2_across_step",
        &go2,
        config(&r, &r["go2_across_step"]),
        Some(&pose),
    );
    assert!(worst <= 0.005, "worst {worst}");
    assert!(last <= 0.003, "final {last}");
}

/// A ball rolling at 1 m/s (ω = v / r) on a flat field and on the plane:
/// no force acts along the ground, so it keeps its speed and height (it
/// did not while the base's body-frame velocity was stepped by Euler:
/// (ω h)² / 2 gained a substep and the rows mispredicting the contact's
/// velocity by h ω × v, it sped up and sank 8 mm).
#[test]
fn a_rolling_ball_keeps_its_speed_and_height_on_a_field_as_on_the_plane() {
    let ball = test_model("ball.urdf");
    let flat = HeightField::flat([-3.0, 3.0], [-1.0, 1.0], 0.1, 0.0).unwrap();
    let mut ends = Vec::new();
    for terrain in [
        Terrain::Plane { height: 0.0 },
        Terrain::HeightField(Arc::new(flat)),
    ] {
        let cfg = SimConfig {
            kp: 0.0,
            kd: 0.0,
            terrain,
            ..SimConfig::default()
        };
        let mut sim = Sim::<f64>::new(&ball, cfg, 1, 1).unwrap();
        sim.set_state(
            0,
            &[0.0, 0.03, 0.0497, 0.0, 0.0, 0.0, 1.0],
            &[1.0, 0.0, 0.0, 0.0, 20.0, 0.0],
        );
        for _ in 0..25 {
            sim.step();
        }
        let x0 = sim.q(0)[0];
        for _ in 0..50 {
            sim.step();
        }
        let q = sim.q(0);
        let speed = (q[0] - x0) / 1.0;
        eprintln!(
            "rolling: {speed:.5} m/s over the last second, height {:.5} m, y {:.5}",
            q[2], q[1]
        );
        assert!((speed - 1.0).abs() < 0.003, "speed {speed}");
        assert!((q[2] - 0.0497).abs() < 0.0005, "height {}", q[2]);
        assert!((q[1] - 0.03).abs() < 1e-4, "y {}", q[1]);
        ends.push(q);
    }
    // The flat field is the plane, to rounding.
    for (a, b) in ends[0].iter().zip(&ends[1]) {
        assert!((a - b).abs() < 1e-9, "{:?} vs {:?}", ends[0], ends[1]);
    }
}

/// Level ground is a plane: Go2s kicking at random PD targets on a flat
/// field at 0.25 m move bit for bit as on the plane at 0.25 m (where the
/// ground under a geom is level, the field takes the plane's collision),
/// and on a field with a 5 cm step under half of them they do not.
#[test]
fn on_level_ground_a_field_is_the_plane_bit_for_bit() {
    let model = gait_model::builtin::go2();
    let stand = gait_model::builtin::go2_default_pose(&model);
    let worlds = 16;
    let run = |terrain: Terrain| {
        let config = SimConfig {
            terrain,
            ..SimConfig::default()
        };
        let mut sim = Sim::<gait_sim::F32x8>::new(&model, config, worlds, 1).unwrap();
        let mut q = vec![0.0, 0.0, 0.67, 0.0, 0.0, 0.0, 1.0];
        q.extend(&stand);
        let zeros = vec![0.0f32; model.nv()];
        for w in 0..worlds {
            q[0] = 0.07 * w as f64 - 0.5;
            let q32: Vec<f32> = q.iter().map(|&x| x as f32).collect();
            sim.set_state(w, &q32, &zeros);
        }
        let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
        for _ in 0..100 {
            let targets: Vec<f32> = (0..worlds * stand.len())
                .map(|k| {
                    seed ^= seed << 13;
                    seed ^= seed >> 7;
                    seed ^= seed << 17;
                    let u = (seed >> 11) as f64 / (1u64 << 53) as f64;
                    (stand[k % stand.len()] + 0.8 * (u - 0.5)) as f32
                })
                .collect();
            sim.set_all_targets(&targets);
            sim.step();
        }
        (0..worlds).flat_map(|w| sim.q(w)).collect::<Vec<f32>>()
    };
    let plane = run(Terrain::Plane { height: 0.25 });
    let flat = HeightField::flat([-2.0, 2.0], [-2.0, 2.0], 0.1, 0.25).unwrap();
    assert_eq!(run(Terrain::HeightField(Arc::new(flat))), plane);
    let (rows, cols) = (41, 41);
    let step: Vec<f32> = (0..rows * cols)
        .map(|k| if k % cols > 20 { 0.3 } else { 0.25 })
        .collect();
    let step = HeightField::new(rows, cols, 0.1, [-2.0, -2.0], step).unwrap();
    assert_ne!(run(Terrain::HeightField(Arc::new(step))), plane);
}
