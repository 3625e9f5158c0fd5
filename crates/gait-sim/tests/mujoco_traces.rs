//! The simulator against MuJoCo on the same robot and settings
//! (tools/gen_mujoco_traces.py): drop, passive collapse, a sideways push,
//! open-loop trotting, and a sliding box.

use std::path::Path;

use gait_model::Model;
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
    model
        .joints()
        .map(|j| match () {
            _ if j.name.contains("hip") => 0.0,
            _ if j.name.contains("thigh") => {
                if j.name.starts_with('F') {
                    0.8
                } else {
                    1.0
                }
            }
            _ => -1.5,
        })
        .collect()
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
    let r = reference();
    let go2 = gait_model::builtin::go2();
    let pose = stand(&go2);
    let mut sim = Sim::<f64>::new(&go2, config(&r), 1, 1).unwrap();
    let mut q = vec![0.0, 0.0, 0.42, 0.0, 0.0, 0.0, 1.0];
    q.extend(&pose);
    sim.set_state(0, &q, &[0.0; 18]);
    sim.set_targets(0, &pose);
    let want: Vec<f64> = r["drop"]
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
        "drop: RMS {e:.5} m, final {:.5} vs MuJoCo {:.5}",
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
