//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use gait_model::{LoadOptions, Model, Pose};
use glam::{DMat3, DVec3};

/// This crate's test data folder.
pub fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data")
}

pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The project's shared reference folder (`../shared` beside the checkout, or
/// `GAIT_SHARED_DIR`). The reference files there are not copied into the repo.
/// When it is missing the caller skips, unless `GAIT_REQUIRE_SHARED` is set.
pub fn shared_dir() -> Option<PathBuf> {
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

pub fn load(path: impl AsRef<Path>) -> Model {
    let path = path.as_ref();
    gait_model::load_file(path, &LoadOptions::default())
        .unwrap_or_else(|e| panic!("loading {}: {e}", path.display()))
}

pub fn json(path: impl AsRef<Path>) -> serde_json::Value {
    let text = std::fs::read_to_string(path.as_ref()).unwrap();
    serde_json::from_str(&text).unwrap()
}

pub fn vec3(v: &serde_json::Value) -> DVec3 {
    let a: Vec<f64> = serde_json::from_value(v.clone()).unwrap();
    DVec3::new(a[0], a[1], a[2])
}

/// A 3×3 matrix from a JSON list of rows.
pub fn mat3(v: &serde_json::Value) -> DMat3 {
    let rows: Vec<Vec<f64>> = serde_json::from_value(v.clone()).unwrap();
    DMat3::from_cols(
        DVec3::new(rows[0][0], rows[1][0], rows[2][0]),
        DVec3::new(rows[0][1], rows[1][1], rows[2][1]),
        DVec3::new(rows[0][2], rows[1][2], rows[2][2]),
    )
}

pub fn floats(v: &serde_json::Value) -> Vec<f64> {
    serde_json::from_value(v.clone()).unwrap()
}

pub fn max_abs_mat(a: &DMat3, b: &DMat3) -> f64 {
    (*a - *b)
        .to_cols_array()
        .iter()
        .fold(0.0, |m, x| m.max(x.abs()))
}

pub fn assert_close(what: &str, a: f64, b: f64, tol: f64) {
    assert!((a - b).abs() <= tol, "{what}: {a} vs {b} (tolerance {tol})");
}

pub fn assert_vec_close(what: &str, a: DVec3, b: DVec3, tol: f64) {
    let d = (a - b).abs().max_element();
    assert!(
        d <= tol,
        "{what}: {a} vs {b}, differ by {d:e} (tolerance {tol})"
    );
}

pub fn assert_pose_close(what: &str, a: &Pose, b: &Pose, tol: f64) {
    assert_vec_close(
        &format!("{what} translation"),
        a.translation,
        b.translation,
        tol,
    );
    let d = max_abs_mat(&a.rotation, &b.rotation);
    assert!(
        d <= tol,
        "{what} rotation differs by {d:e} (tolerance {tol})"
    );
}
