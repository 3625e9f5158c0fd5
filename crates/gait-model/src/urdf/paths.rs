//! Resolving the file names a URDF mentions (meshes, textures).

use std::cell::RefCell;
use std::path::{Path, PathBuf};

use crate::model::FileRef;

/// Resolves file names: relative names against the URDF's folder, `file://`
/// names as paths, and `package://NAME/REST` by looking for a folder `NAME`
/// in each search directory (or a search directory that is itself called
/// `NAME`), then among the URDF folder's ancestors, as ROS tools do.
pub(crate) struct Resolver {
    base_dir: Option<PathBuf>,
    package_paths: Vec<PathBuf>,
    unresolved: RefCell<Vec<String>>,
}

impl Resolver {
    pub fn new(base_dir: Option<&Path>, package_paths: &[PathBuf]) -> Self {
        Self {
            base_dir: base_dir.map(Path::to_path_buf),
            package_paths: package_paths.to_vec(),
            unresolved: RefCell::new(Vec::new()),
        }
    }

    pub fn resolve(&self, uri: &str) -> FileRef {
        let path = if let Some(rest) = uri.strip_prefix("package://") {
            let found = self.find_in_package(rest);
            if found.is_none() {
                self.unresolved.borrow_mut().push(uri.to_string());
            }
            found
        } else if let Some(rest) = uri.strip_prefix("file://") {
            Some(PathBuf::from(rest))
        } else {
            let p = Path::new(uri);
            Some(match &self.base_dir {
                Some(dir) if p.is_relative() => dir.join(p),
                _ => p.to_path_buf(),
            })
        };
        FileRef {
            uri: uri.to_string(),
            path,
        }
    }

    fn find_in_package(&self, rest: &str) -> Option<PathBuf> {
        let (package, inner) = rest.split_once('/').unwrap_or((rest, ""));
        let ancestors = self
            .base_dir
            .iter()
            .flat_map(|d| d.ancestors().map(Path::to_path_buf));
        self.package_paths
            .iter()
            .cloned()
            .chain(ancestors)
            .flat_map(|dir| {
                let itself = (dir.file_name() == Some(package.as_ref())).then(|| dir.join(inner));
                [Some(dir.join(package).join(inner)), itself]
            })
            .flatten()
            .find(|candidate| candidate.exists())
    }

    /// The `package://` names that could not be found.
    pub fn unresolved(&self) -> Vec<String> {
        self.unresolved.take()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_names_resolve_against_the_urdf_folder() {
        let r = Resolver::new(Some(Path::new("/robots/arm/urdf")), &[]);
        let f = r.resolve("../meshes/link.stl");
        assert_eq!(
            f.path.unwrap(),
            Path::new("/robots/arm/urdf/../meshes/link.stl")
        );
        let f = r.resolve("file:///abs/x.dae");
        assert_eq!(f.path.unwrap(), Path::new("/abs/x.dae"));
    }

    #[test]
    fn package_names_resolve_through_the_search_path() {
        let root = std::env::temp_dir().join(format!("gait-pkg-{}", std::process::id()));
        let mesh_dir = root.join("share").join("my_robot").join("meshes");
        std::fs::create_dir_all(&mesh_dir).unwrap();
        std::fs::write(mesh_dir.join("base.stl"), b"solid").unwrap();
        let r = Resolver::new(None, &[root.join("share")]);
        let f = r.resolve("package://my_robot/meshes/base.stl");
        assert_eq!(f.path.unwrap(), mesh_dir.join("base.stl"));
        // The search directory may be the package folder itself.
        let r = Resolver::new(None, &[root.join("share").join("my_robot")]);
        assert_eq!(
            r.resolve("package://my_robot/meshes/base.stl")
                .path
                .unwrap(),
            mesh_dir.join("base.stl")
        );
        // Not found: unresolved, and reported.
        let r = Resolver::new(None, &[]);
        assert!(r.resolve("package://other/x.stl").path.is_none());
        assert_eq!(r.unresolved(), vec!["package://other/x.stl".to_string()]);
        std::fs::remove_dir_all(&root).unwrap();
    }
}
