//! Loading robots from URDF.
//!
//! Two stages along the data flow: [`elements`] reads the XML into plain
//! link and joint records, checking every number; [`tree`] checks that they
//! form one tree, numbers the joints and merges fixed links.
//!
//! Supported: revolute, continuous, prismatic and fixed joints, a floating or
//! fixed root, `<inertial>`, `<collision>` and `<visual>` with box, cylinder,
//! sphere, capsule and mesh geometry, materials (inline or named at the top
//! level), `<limit>` and `<dynamics>`. Mesh collision geometry is skipped
//! (gait collides primitives) with one warning per robot.

mod elements;
mod paths;
mod tree;

use std::path::{Path, PathBuf};

pub use tree::RootChoice;

use crate::error::{UrdfError, UrdfErrorKind};
use crate::model::Model;

/// How to load a URDF.
#[derive(Clone, Debug, Default)]
pub struct LoadOptions {
    /// Folders in which `package://NAME/...` file names are looked up.
    pub package_paths: Vec<PathBuf>,
    pub root: RootChoice,
}

/// Finds a `package://NAME/REST` file in `package_paths` (a folder `NAME`
/// in one of them, or one of them called `NAME`), as URDF file names are.
pub fn resolve_package(uri: &str, package_paths: &[PathBuf]) -> Option<PathBuf> {
    paths::Resolver::new(None, package_paths).resolve(uri).path
}

/// Reads a URDF file. File names inside it resolve relative to its folder.
pub fn load_file(path: impl AsRef<Path>, options: &LoadOptions) -> Result<Model, UrdfError> {
    let path = path.as_ref();
    let located = |e: UrdfError| e.in_file(Some(path.to_path_buf()));
    let text = std::fs::read_to_string(path)
        .map_err(|e| located(UrdfError::new(UrdfErrorKind::Io(e), None)))?;
    let mut model =
        parse(&text, path.parent(), options, &path.display().to_string()).map_err(located)?;
    model.source = Some(path.to_path_buf());
    Ok(model)
}

/// Reads URDF text. `base_dir` is where relative file names resolve (none:
/// they stay relative).
pub fn parse_str(
    text: &str,
    base_dir: Option<&Path>,
    options: &LoadOptions,
) -> Result<Model, UrdfError> {
    parse(text, base_dir, options, "<string>")
}

fn parse(
    text: &str,
    base_dir: Option<&Path>,
    options: &LoadOptions,
    origin: &str,
) -> Result<Model, UrdfError> {
    let doc = roxmltree::Document::parse(text).map_err(|e| {
        let line = e.pos().row;
        UrdfError::new(UrdfErrorKind::Xml(e.to_string()), Some(line))
    })?;
    let resolver = paths::Resolver::new(base_dir, &options.package_paths);
    let raw = elements::Reader::new(&doc, &resolver).robot()?;
    let (model, _root) = tree::build(raw, options.root)?;
    if model.skipped_mesh_collisions > 0 {
        tracing::warn!(
            robot = %model.name,
            source = origin,
            count = model.skipped_mesh_collisions,
            "mesh collision geometry skipped: gait collides primitives only (box, cylinder, sphere, capsule)"
        );
    }
    let unresolved = resolver.unresolved();
    if !unresolved.is_empty() {
        tracing::warn!(
            robot = %model.name,
            source = origin,
            files = ?unresolved,
            "package:// files not found in the package search path"
        );
    }
    Ok(model)
}
