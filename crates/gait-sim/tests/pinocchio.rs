//! Mass matrix, bias forces and forward dynamics against Pinocchio.

use std::path::{Path, PathBuf};

use gait_model::{LoadOptions, Model};
use gait_sim::{conventions, Batch, F32x8, F64x4, Real, Single, Tree};

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn shared_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("GAIT_SHARED_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_root().join("../shared"));
    if dir.join("SPEC.md").exists() {
        Some(dir)
    } else if std::env::var_os("GAIT_REQUIRE_SHARED").is_some() {
        panic!(
            "GAIT_REQUIRE_SHARED is set but {} has no SPEC.md",
            dir.display()
        );
    } else {
        eprintln!(
            "SKIPPED: shared reference folder {} not found",
            dir.display()
        );
        None
    }
}

fn floats(v: &serde_json::Value) -> Vec<f64> {
    serde_json::from_value(v.clone()).unwrap()
}

fn matrix(v: &serde_json::Value) -> Vec<f64> {
    let rows: Vec<Vec<f64>> = serde_json::from_value(v.clone()).unwrap();
    rows.concat()
}

/// max |a − b| / max |b|
fn relative_error(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let scale = b.iter().fold(0.0_f64, |m, x| m.max(x.abs())).max(1e-300);
    a.iter()
        .zip(b)
        .fold(0.0_f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

struct Case {
    q: Vec<f64>,
    v: Vec<f64>,
    tau: Vec<f64>,
    m: Vec<f64>,
    nle: Vec<f64>,
    ddq: Vec<f64>,
}

fn cases(model: &Model, states: &[serde_json::Value]) -> Vec<Case> {
    states
        .iter()
        .map(|s| Case {
            q: conventions::q_from_pinocchio(model, &floats(&s["q"])).unwrap(),
            v: floats(&s["v"]),
            tau: floats(&s["tau"]),
            m: matrix(&s["M"]),
            nle: floats(&s["nle"]),
            ddq: floats(&s["ddq_aba"]),
        })
        .collect()
}

fn tree<S: gait_sim::Scalar>(model: &Model, armature: f64) -> Tree<S> {
    let mut tree = Tree::new(model);
    tree.set_armature(armature);
    tree
}

fn check_f64(name: &str, model: &Model, armature: f64, cases: &[Case]) {
    let mut single = Single::new(tree(model, armature));
    let mut worst = 0.0_f64;
    for (n, c) in cases.iter().enumerate() {
        single.forward_dynamics(&c.q, &c.v, &c.tau);
        let (em, eb, ea) = (
            relative_error(&single.mass, &c.m),
            relative_error(&single.bias, &c.nle),
            relative_error(&single.qdd, &c.ddq),
        );
        assert!(
            em <= 1e-9 && eb <= 1e-9 && ea <= 1e-9,
            "{name} state {n}: f64 relative errors M {em:e}, nle {eb:e}, ddq {ea:e}"
        );
        worst = worst.max(em).max(eb).max(ea);
    }
    eprintln!(
        "{name}: f64 worst relative error {worst:e} over {} states",
        cases.len()
    );
}

/// All cases at once in a batch of lane packs (several packs, a padded last one).
fn check_batch<T: Real>(name: &str, model: &Model, armature: f64, cases: &[Case], tol: f64)
where
    T::Scalar: gait_sim::Scalar,
{
    use gait_sim::Scalar;
    let worlds = cases.len() * 3 + 1;
    let mut batch = Batch::<T>::from_tree(tree(model, armature), worlds, 2).unwrap();
    let to = |x: &[f64]| x.iter().map(|&v| T::Scalar::of(v)).collect::<Vec<_>>();
    for w in 0..worlds {
        let c = &cases[w % cases.len()];
        batch.set_q(w, &to(&c.q));
        batch.set_v(w, &to(&c.v));
        batch.set_tau(w, &to(&c.tau));
    }
    batch.forward_dynamics();
    let back = |x: Vec<T::Scalar>| x.into_iter().map(|v| v.to_f64()).collect::<Vec<_>>();
    let mut worst = 0.0_f64;
    for w in 0..worlds {
        let c = &cases[w % cases.len()];
        let (em, eb, ea) = (
            relative_error(&back(batch.mass_matrix(w)), &c.m),
            relative_error(&back(batch.bias(w)), &c.nle),
            relative_error(&back(batch.qdd(w)), &c.ddq),
        );
        assert!(
            em <= tol && eb <= tol && ea <= tol,
            "{name} world {w} ({}): relative errors M {em:e}, nle {eb:e}, ddq {ea:e}",
            T::Scalar::name()
        );
        worst = worst.max(em).max(eb).max(ea);
    }
    eprintln!(
        "{name}: batched {} worst relative error {worst:e} over {worlds} worlds",
        T::Scalar::name()
    );
}

fn check_all(name: &str, model: &Model, armature: f64, cases: &[Case]) {
    check_f64(name, model, armature, cases);
    check_batch::<F64x4>(name, model, armature, cases, 1e-9);
    check_batch::<F32x8>(name, model, armature, cases, 1e-4);
}

#[test]
fn go2_equals_the_shared_pinocchio_reference() {
    let Some(shared) = shared_dir() else { return };
    let text =
        std::fs::read_to_string(shared.join("reference/go2_pinocchio_dynamics.json")).unwrap();
    let reference: serde_json::Value = serde_json::from_str(&text).unwrap();
    let go2 = gait_model::builtin::go2();
    let cases = cases(&go2, reference["states"].as_array().unwrap());
    assert_eq!(cases.len(), 20);
    check_all("go2 (shared)", &go2, 0.0, &cases);
}

/// gait's own reference data (tools/gen_pinocchio_dynamics.py): the Go2 and
/// trees unlike it.
#[test]
fn robots_equal_committed_pinocchio_references() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/pinocchio_dynamics.json");
    let reference: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let robots = reference["robots"].as_array().unwrap();
    assert!(robots.len() >= 4);
    for robot in robots {
        let urdf = repo_root().join(robot["urdf"].as_str().unwrap());
        let model = gait_model::load_file(&urdf, &LoadOptions::default()).unwrap();
        let order: Vec<String> = serde_json::from_value(robot["joint_order"].clone()).unwrap();
        assert_eq!(
            order,
            model.joints().map(|j| j.name.clone()).collect::<Vec<_>>()
        );
        let cases = cases(&model, robot["states"].as_array().unwrap());
        assert!(cases.len() >= 10);
        let armature = robot["armature"].as_f64().unwrap();
        let name = format!("{} (armature {armature})", robot["urdf"].as_str().unwrap());
        assert_eq!(
            model.nv(),
            robot["nv"].as_u64().unwrap() as usize,
            "{name}: nv"
        );
        check_all(&name, &model, armature, &cases);
    }
}
