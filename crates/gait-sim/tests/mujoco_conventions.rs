//! gait's coordinates converted to MuJoCo's, checked against MuJoCo's own
//! dynamics of the same Go2 (tools/gen_mujoco_conventions.py).

use std::path::Path;

use gait_sim::{conventions, Single, Tree};

fn floats(v: &serde_json::Value) -> Vec<f64> {
    serde_json::from_value(v.clone()).unwrap()
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .fold(0.0_f64, |m, (x, y)| m.max((x - y).abs()))
}

#[test]
fn go2_dynamics_match_mujoco_through_the_conversions() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/mujoco_go2.json");
    let reference: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let go2 = gait_model::builtin::go2();
    let order: Vec<String> = serde_json::from_value(reference["joint_order"].clone()).unwrap();
    assert_eq!(
        order,
        go2.joints().map(|j| j.name.clone()).collect::<Vec<_>>()
    );
    let mut single = Single::new(Tree::new(&go2));
    let states = reference["states"].as_array().unwrap();
    assert_eq!(states.len(), 10);
    for (n, s) in states.iter().enumerate() {
        let qpos = floats(&s["qpos"]);
        let qvel = floats(&s["qvel"]);
        let m_mj: Vec<f64> = serde_json::from_value::<Vec<Vec<f64>>>(s["M"].clone())
            .unwrap()
            .concat();
        // MuJoCo → gait: the quaternion goes x, y, z, w; the base velocity into the base frame.
        let mut q = qpos.clone();
        q[3..7].copy_from_slice(&[qpos[4], qpos[5], qpos[6], qpos[3]]);
        let v = conventions::v_from_mujoco(&q, &qvel);
        assert_eq!(conventions::mujoco_qpos(&q), qpos);
        assert!(max_diff(&conventions::mujoco_qvel(&q, &v), &qvel) < 1e-14);
        // MuJoCo's applied force is dual to its qvel, gait's τ to v: τ = Tᵀ f,
        // the base force turned into the base frame.
        let f = floats(&s["qfrc_applied"]);
        let mut tau = f.clone();
        let r = glam::DMat3::from_quat(glam::DQuat::from_xyzw(q[3], q[4], q[5], q[6]));
        tau[..3].copy_from_slice(&(r.transpose() * glam::DVec3::from_slice(&f[..3])).to_array());

        single.forward_dynamics(&q, &v, &tau);
        let m = conventions::mass_matrix_from_mujoco(&q, &m_mj);
        let nle = conventions::bias_from_mujoco(&q, &v, &m_mj, &floats(&s["qfrc_bias"]));
        let qacc_ref = floats(&s["qacc"]);
        let qacc = conventions::mujoco_qacc(&q, &v, &single.qdd);
        let scale = qacc_ref.iter().fold(1.0_f64, |a, x| a.max(x.abs()));
        let (em, eb, ea) = (
            max_diff(&single.mass, &m),
            max_diff(&single.bias, &nle),
            max_diff(&qacc, &qacc_ref) / scale,
        );
        assert!(
            em < 1e-10 && eb < 1e-9 && ea < 1e-9,
            "state {n}: M {em:e}, nle {eb:e}, qacc (relative) {ea:e}"
        );
    }
}
