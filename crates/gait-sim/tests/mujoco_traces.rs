//! The simulator against MuJoCo on the same robot and settings
//! (tools/gen_mujoco_traces.py): drop, passive collapse, a sideways push,
//! open-loop trotting, a sliding box, friction loss, and a welded leg swinging
//! with and without joint damping (tools/gen_mujoco_leg_traces.py).

use std::path::Path;

use gait_model::Model;
use gait_sim::constraint::Cone;
use gait_sim::{Sim, SimConfig};

fn reference() -> serde_json::Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/mujoco_traces.json");
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn floats(v: &serde_json::Value) -> Vec<f64> {
    serde_json::from_value(v.clone()).unwrap()
}

fn config(r: &serde_json::Value) -> SimConfig {
    SimConfig {
        dt: r["timestep"].as_f64().unwrap() * r["substeps"].as_f64().unwrap(),
        substeps: r["substeps"].as_u64().unwrap() as usize,
        kp: r["kp"].as_f64().unwrap(),
        kd: r["kv"].as_f64().unwrap(),
        armature: Some(r["armature"].as_f64().unwrap()),
        ..SimConfig::default()
    }
}

fn stand(model: &Model) -> Vec<f64> {
    gait_model::builtin::go2_default_pose(model)
}

/// gait's q from MuJoCo's qpos (w-first quaternion) and v from qvel.
fn from_mujoco(qpos: &[f64], qvel: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let mut q = qpos.to_vec();
    q[3..7].copy_from_slice(&[qpos[4], qpos[5], qpos[6], qpos[3]]);
    let v = gait_sim::conventions::v_from_mujoco(&q, qvel);
    (q, v)
}

fn rms(a: &[f64], b: &[f64]) -> f64 {
    (a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / a.len() as f64).sqrt()
}

#[test]
fn drop_in_the_default_pose_matches_mujoco() {
    drop_matches(&reference(), "drop", Cone::Pyramidal);
}

#[test]
fn drop_with_the_elliptic_cone_matches_mujoco() {
    drop_matches(&reference(), "drop_elliptic", Cone::Elliptic);
}

fn drop_matches(r: &serde_json::Value, key: &str, cone: Cone) {
    let go2 = gait_model::builtin::go2();
    let pose = stand(&go2);
    let mut sim = Sim::<f64>::new(&go2, SimConfig { cone, ..config(r) }, 1, 1).unwrap();
    let mut q = vec![0.0, 0.0, 0.42, 0.0, 0.0, 0.0, 1.0];
    q.extend(&pose);
    sim.set_state(0, &q, &[0.0; 18]);
    sim.set_targets(0, &pose);
    let want: Vec<f64> = r[key]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["pos"][2].as_f64().unwrap())
        .collect();
    let mut got = Vec::new();
    for _ in 0..want.len() {
        sim.step();
        got.push(sim.q(0)[2]);
    }
    let e = rms(&got, &want);
    let last = (got.last().unwrap() - want.last().unwrap()).abs();
    eprintln!(
        "{key}: RMS {e:.5} m, final {:.5} vs MuJoCo {:.5}",
        got.last().unwrap(),
        want.last().unwrap()
    );
    for k in (0..want.len()).step_by(10) {
        eprintln!(
            "  t {:.2}: gait {:.4} MuJoCo {:.4}",
            (k + 1) as f64 * 0.02,
            got[k],
            want[k]
        );
    }
    assert!(e <= 0.005, "RMS {e}");
    assert!(last <= 0.003, "final height differs by {last}");
}

fn positions(trace: &serde_json::Value) -> Vec<[f64; 3]> {
    trace
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            let p = floats(&s["pos"]);
            [p[0], p[1], p[2]]
        })
        .collect()
}

/// Angle between two orientations given as gait (x, y, z, w) and MuJoCo (w, x, y, z) quaternions.
fn angle_between(q_xyzw: &[f64], mj_wxyz: &[f64]) -> f64 {
    let dot = q_xyzw[0] * mj_wxyz[1]
        + q_xyzw[1] * mj_wxyz[2]
        + q_xyzw[2] * mj_wxyz[3]
        + q_xyzw[3] * mj_wxyz[0];
    2.0 * dot.abs().min(1.0).acos()
}

#[test]
fn passive_collapse_matches_mujoco() {
    let r = reference();
    let go2 = gait_model::builtin::go2();
    let pose = stand(&go2);
    let cfg = SimConfig {
        kp: 0.0,
        kd: 0.0,
        ..config(&r)
    };
    let mut sim = Sim::<f64>::new(&go2, cfg, 1, 1).unwrap();
    let mut q = vec![0.0, 0.0, 0.42, 0.0, 0.0, 0.0, 1.0];
    q.extend(&pose);
    sim.set_state(0, &q, &[0.0; 18]);
    let trace = r["passive"].as_array().unwrap();
    for _ in 0..trace.len() {
        sim.step();
    }
    let end = trace.last().unwrap();
    let (q, want_z) = (sim.q(0), end["pos"][2].as_f64().unwrap());
    let angle = angle_between(&q[3..7], &floats(&end["quat_wxyz"]));
    eprintln!(
        "passive: final height {:.4} vs MuJoCo {want_z:.4}; orientation differs by {:.2}°",
        q[2],
        angle.to_degrees()
    );
    assert!((q[2] - want_z).abs() <= 0.01);
    assert!(angle.to_degrees() <= 5.0);
}

#[test]
fn sideways_push_of_the_standing_robot_matches_mujoco() {
    let r = reference();
    let go2 = gait_model::builtin::go2();
    let pose = stand(&go2);
    let mut sim = Sim::<f64>::new(&go2, config(&r), 1, 1).unwrap();
    let push = &r["side_push"];
    let (q, v) = from_mujoco(&floats(&push["start_qpos"]), &floats(&push["start_qvel"]));
    sim.set_state(0, &q, &v);
    sim.set_targets(0, &pose);
    let want = positions(&push["trace"]);
    let mut worst: f64 = 0.0;
    for w in &want {
        sim.step();
        let p = sim.q(0);
        worst = worst.max(((p[0] - w[0]).powi(2) + (p[1] - w[1]).powi(2)).sqrt());
    }
    let p = sim.q(0);
    eprintln!("side push: base path within {worst:.4} m of MuJoCo's; end ({:.3}, {:.3}) vs ({:.3}, {:.3})", p[0], p[1], want[want.len() - 1][0], want[want.len() - 1][1]);
    assert!(worst <= 0.03);
}

#[test]
fn open_loop_trot_speed_matches_mujoco() {
    let r = reference();
    let go2 = gait_model::builtin::go2();
    let pose = stand(&go2);
    let mut sim = Sim::<f64>::new(&go2, config(&r), 1, 1).unwrap();
    let trot = &r["trot"];
    let (q, v) = from_mujoco(&floats(&trot["start_qpos"]), &floats(&trot["start_qvel"]));
    sim.set_state(0, &q, &v);
    let (freq, amp_thigh, amp_calf) = (
        trot["freq"].as_f64().unwrap(),
        trot["amp_thigh"].as_f64().unwrap(),
        trot["amp_calf"].as_f64().unwrap(),
    );
    let want = positions(&trot["trace"]);
    let names: Vec<String> = go2.joints().map(|j| j.name.clone()).collect();
    for step in 0..want.len() {
        let t = step as f64 * 0.02;
        let targets: Vec<f64> = names
            .iter()
            .zip(&pose)
            .map(|(name, &p)| {
                let w = 2.0 * std::f64::consts::PI * freq * t
                    + trot["phase"][&name[..2]].as_f64().unwrap();
                if name.contains("thigh") {
                    p + amp_thigh * w.sin()
                } else if name.contains("calf") {
                    p - amp_calf * w.sin().max(0.0)
                } else {
                    p
                }
            })
            .collect();
        sim.set_targets(0, &targets);
        sim.step();
    }
    let duration = want.len() as f64 * 0.02;
    let ours = (sim.q(0)[0] - q[0]) / duration;
    let theirs = (want[want.len() - 1][0] - q[0]) / duration;
    eprintln!("trot: mean forward speed {ours:.4} m/s vs MuJoCo {theirs:.4} m/s");
    assert!(theirs.abs() > 0.2, "the reference pattern must move");
    assert!((ours - theirs).abs() <= 0.15 * theirs.abs());
}

fn slide_box(substeps: usize, start_q: &[f64], start_v: &[f64], steps: usize, cone: Cone) -> f64 {
    let model = gait_model::load_file(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/box.urdf"),
        &Default::default(),
    )
    .unwrap();
    let cfg = SimConfig {
        substeps,
        kp: 0.0,
        kd: 0.0,
        cone,
        ..SimConfig::default()
    };
    let mut sim = Sim::<f64>::new(&model, cfg, 1, 1).unwrap();
    sim.set_state(0, start_q, start_v);
    for _ in 0..steps {
        sim.step();
    }
    sim.q(0)[0] - start_q[0]
}

#[test]
fn a_sliding_box_stops_where_coulomb_friction_says() {
    let r = reference();
    let slide = &r["box_slide"];
    let (q, v) = from_mujoco(&floats(&slide["start_qpos"]), &floats(&slide["start_qvel"]));
    let trace = positions(&slide["trace"]);
    let mujoco = trace[trace.len() - 1][0] - q[0];
    let (mu, g, v0): (f64, f64, f64) = (1.0, 9.81, 1.0);
    // At the default substep (5 ms), against MuJoCo and against the exact
    // solution of semi-implicit Euler with deceleration μg:
    // v ← max(0, v − μ g h), x ← x + h v.
    let ours = slide_box(4, &q, &v, trace.len(), Cone::Pyramidal);
    let h: f64 = 0.005;
    let (mut speed, mut discrete) = (v0, 0.0);
    while speed > 0.0 {
        speed = (speed - mu * g * h).max(0.0);
        discrete += h * speed;
    }
    eprintln!("box: gait {ours:.5} m, MuJoCo {mujoco:.5} m, semi-implicit Euler {discrete:.5} m, v²/(2μg) {:.5} m", v0 * v0 / (2.0 * mu * g));
    assert!((ours - mujoco).abs() <= 0.02 * mujoco);
    assert!((ours - discrete).abs() <= 0.02 * discrete);
    // With a fine substep (0.5 ms) the continuous answer v²/(2μg) holds to 2 %.
    let fine = slide_box(40, &q, &v, trace.len(), Cone::Pyramidal);
    let exact = v0 * v0 / (2.0 * mu * g);
    eprintln!("box at 0.5 ms: {fine:.5} m vs v²/(2μg) {exact:.5} m");
    assert!((fine - exact).abs() <= 0.02 * exact);
}

#[test]
fn a_sliding_box_with_the_elliptic_cone_matches_mujoco() {
    let r = reference();
    let slide = &r["box_slide_elliptic"];
    let (q, v) = from_mujoco(&floats(&slide["start_qpos"]), &floats(&slide["start_qvel"]));
    let trace = positions(&slide["trace"]);
    let mujoco = trace[trace.len() - 1][0] - q[0];
    let ours = slide_box(4, &q, &v, trace.len(), Cone::Elliptic);
    let fine = slide_box(40, &q, &v, trace.len(), Cone::Elliptic);
    let exact = 1.0 / (2.0 * 9.81);
    eprintln!("elliptic box: gait {ours:.5} m, MuJoCo {mujoco:.5} m; at 0.5 ms {fine:.5} m vs v²/(2μg) {exact:.5} m");
    assert!((ours - mujoco).abs() <= 0.02 * mujoco);
    assert!((fine - exact).abs() <= 0.02 * exact);
}

#[test]
fn friction_loss_matches_mujoco() {
    // A turntable with 0.5 N·m of friction loss driven by PD (Kd 0) towards
    // 0.01 rad (0.2 N·m: held, but for the soft constraint's creep) and
    // 0.5 rad (10 N·m: it turns).
    let r = reference();
    let model = gait_model::load_file(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/turntable.urdf"),
        &Default::default(),
    )
    .unwrap();
    let mut finals = Vec::new();
    for case in r["friction_loss"].as_array().unwrap() {
        let target = case["target"].as_f64().unwrap();
        let mut sim = Sim::<f64>::new(
            &model,
            SimConfig {
                kd: 0.0,
                ..SimConfig::default()
            },
            1,
            1,
        )
        .unwrap();
        sim.set_state(0, &[0.0], &[0.0]);
        sim.set_targets(0, &[target]);
        for _ in 0..50 {
            sim.step();
        }
        let (ours, theirs) = (sim.q(0)[0], case["final_q"].as_f64().unwrap());
        eprintln!("friction loss, target {target}: gait {ours:.9} MuJoCo {theirs:.9}");
        assert!((ours - theirs).abs() < 1e-6);
        finals.push(ours / target);
    }
    // Held: it covers a fraction of the way that turning does not.
    assert!(finals[0] < 0.7 && finals[1] > 0.95, "{finals:?}");
}

/// The Go2's base welded in the air and its front-left leg's PD targets
/// stepped (tools/gen_mujoco_leg_traces.py): joint damping and friction loss
/// (Menagerie's 2 N·m·s/rad and 0.2 N·m) on a leg that swings, rings when
/// undamped, saturates its torque and reaches the calf's limit.
#[test]
fn a_welded_legs_swing_matches_mujoco_with_and_without_menageries_damping() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/mujoco_leg_traces.json");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let mut model = gait_model::builtin::go2();
    model.root_joint = gait_model::RootJoint::Fixed;
    // MuJoCo's joints by name, in gait's model order.
    let names: Vec<String> = serde_json::from_value(r["joint_order"].clone()).unwrap();
    let order: Vec<usize> = model
        .joints()
        .map(|j| names.iter().position(|n| *n == j.name).unwrap())
        .collect();
    let to_gait = |mj: Vec<f64>| order.iter().map(|&i| mj[i]).collect::<Vec<f64>>();
    let thigh = model.joint_index("FL_thigh_joint").unwrap();
    for case in r["cases"].as_array().unwrap() {
        let config = SimConfig {
            dt: r["timestep"].as_f64().unwrap(),
            substeps: 1,
            kp: r["kp"].as_f64().unwrap(),
            kd: r["kv"].as_f64().unwrap(),
            armature: Some(r["armature"].as_f64().unwrap()),
            damping: Some(case["damping"].as_f64().unwrap()),
            frictionloss: Some(case["frictionloss"].as_f64().unwrap()),
            // Nothing to touch.
            terrain: gait_sim::collision::Terrain::Plane { height: -10.0 },
            ..SimConfig::default()
        };
        let mut sim = Sim::<f64>::new(&model, config, 1, 1).unwrap();
        let start = to_gait(floats(&case["start"]));
        sim.set_state(0, &start, &vec![0.0; start.len()]);
        sim.set_targets(0, &to_gait(floats(&case["target"])));
        let mut worst = 0.0f64;
        let mut swing = 0.0f64;
        for mj in case["qpos"].as_array().unwrap() {
            sim.step();
            let (ours, theirs) = (sim.q(0), to_gait(floats(mj)));
            for (a, b) in ours.iter().zip(&theirs) {
                worst = worst.max((a - b).abs());
            }
            swing = swing.max((theirs[thigh] - start[thigh]).abs());
        }
        eprintln!(
            "damping {} friction loss {} step {:?}: worst joint error {worst:.2e} rad \
             (MuJoCo's thigh swings up to {swing:.3} rad)",
            case["damping"],
            case["frictionloss"],
            floats(&case["step"])
        );
        // The swing is real (the test would pass a leg that does not move).
        assert!(swing > 0.4, "thigh swing {swing}");
        // One solver step for step, as MuJoCo's (seen: 3e-15 rad; 1 % more
        // damping gives 2e-3).
        assert!(worst < 1e-6, "worst joint error {worst} rad");
    }
}
