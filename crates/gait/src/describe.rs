//! `gait model`: a robot described for people (text) and tools (JSON).

use std::fmt::Write;

use gait_model::{Model, Pose, RootJoint, Shape, VisualGeometry};
use serde::Serialize;

#[derive(Serialize)]
pub struct ModelReport {
    name: String,
    source: String,
    root_joint: &'static str,
    total_mass_kg: f64,
    /// Degrees of freedom (length of the velocity vector).
    dof: usize,
    nq: usize,
    nv: usize,
    bodies: Vec<BodyReport>,
    joints: Vec<JointReport>,
    frames: Vec<FrameReport>,
    collisions: Vec<CollisionReport>,
    visuals: Vec<VisualReport>,
    skipped_mesh_collisions: usize,
}

#[derive(Serialize)]
struct PoseReport {
    xyz: [f64; 3],
    rpy: [f64; 3],
}

impl From<&Pose> for PoseReport {
    fn from(p: &Pose) -> Self {
        Self {
            xyz: p.translation.to_array(),
            rpy: p.rpy().to_array(),
        }
    }
}

#[derive(Serialize)]
struct BodyReport {
    name: String,
    parent: Option<String>,
    mass_kg: f64,
    com: [f64; 3],
    /// Inertia about the centre of mass, body axes, row by row.
    inertia: [[f64; 3]; 3],
}

#[derive(Serialize)]
struct JointReport {
    name: String,
    #[serde(rename = "type")]
    kind: &'static str,
    parent_body: String,
    child_body: String,
    axis: [f64; 3],
    origin: PoseReport,
    lower: Option<f64>,
    upper: Option<f64>,
    effort: Option<f64>,
    velocity: Option<f64>,
    damping: f64,
    friction: f64,
}

#[derive(Serialize)]
struct FrameReport {
    name: String,
    body: String,
    merged: bool,
    placement: PoseReport,
}

#[derive(Serialize)]
struct CollisionReport {
    body: String,
    link: String,
    shape: &'static str,
    /// box: full side lengths; cylinder, capsule: radius, length; sphere: radius.
    size: Vec<f64>,
    placement: PoseReport,
}

#[derive(Serialize)]
struct VisualReport {
    body: String,
    link: String,
    geometry: String,
    mesh_path: Option<String>,
    rgba: Option<[f64; 4]>,
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

fn shape_size(s: &Shape) -> Vec<f64> {
    match *s {
        Shape::Box { size } => size.to_array().to_vec(),
        Shape::Cylinder { radius, length } | Shape::Capsule { radius, length } => {
            vec![radius, length]
        }
        Shape::Sphere { radius } => vec![radius],
    }
}

impl ModelReport {
    pub fn new(model: &Model) -> Self {
        let body_name = |i: usize| model.bodies[i].name.clone();
        let bodies = model
            .bodies
            .iter()
            .map(|b| {
                let i = b.inertia.inertia_com;
                BodyReport {
                    name: b.name.clone(),
                    parent: b.parent.map(body_name),
                    mass_kg: b.inertia.mass,
                    com: b.inertia.com.to_array(),
                    inertia: i.transpose().to_cols_array_2d(),
                }
            })
            .collect();
        let joints = model
            .bodies
            .iter()
            .filter_map(|b| Some((b, b.joint.as_ref()?)))
            .map(|(b, j)| JointReport {
                name: j.name.clone(),
                kind: j.kind.as_str(),
                parent_body: body_name(b.parent.unwrap_or(0)),
                child_body: b.name.clone(),
                axis: j.axis.to_array(),
                origin: (&j.placement).into(),
                lower: finite(j.limits.lower),
                upper: finite(j.limits.upper),
                effort: finite(j.limits.effort),
                velocity: finite(j.limits.velocity),
                damping: j.dynamics.damping,
                friction: j.dynamics.friction,
            })
            .collect();
        let frames = model
            .frames
            .iter()
            .map(|f| FrameReport {
                name: f.name.clone(),
                body: body_name(f.body),
                merged: f.merged,
                placement: (&f.placement).into(),
            })
            .collect();
        let collisions = model
            .collisions
            .iter()
            .map(|c| CollisionReport {
                body: body_name(c.body),
                link: c.link.clone(),
                shape: c.shape.kind(),
                size: shape_size(&c.shape),
                placement: (&c.placement).into(),
            })
            .collect();
        let visuals = model
            .visuals
            .iter()
            .map(|v| VisualReport {
                body: body_name(v.body),
                link: v.link.clone(),
                geometry: match &v.geometry {
                    VisualGeometry::Shape(s) => s.kind().to_string(),
                    VisualGeometry::Mesh(m) => format!("mesh {}", m.file.uri),
                },
                mesh_path: match &v.geometry {
                    VisualGeometry::Mesh(m) => {
                        m.file.path.as_ref().map(|p| p.display().to_string())
                    }
                    VisualGeometry::Shape(_) => None,
                },
                rgba: v.material.as_ref().and_then(|m| m.rgba),
            })
            .collect();
        Self {
            name: model.name.clone(),
            source: model
                .source
                .as_ref()
                .map_or_else(|| "built-in".to_string(), |p| p.display().to_string()),
            root_joint: match model.root_joint {
                RootJoint::Floating => "floating",
                RootJoint::Fixed => "fixed",
            },
            total_mass_kg: model.total_mass(),
            dof: model.nv(),
            nq: model.nq(),
            nv: model.nv(),
            bodies,
            joints,
            frames,
            collisions,
            visuals,
            skipped_mesh_collisions: model.skipped_mesh_collisions,
        }
    }

    pub fn to_text(&self) -> String {
        let mut s = String::new();
        let v3 = |v: [f64; 3]| format!("({:.6}, {:.6}, {:.6})", v[0], v[1], v[2]);
        let _ = writeln!(s, "robot {} ({})", self.name, self.source);
        let _ = writeln!(
            s,
            "  root joint {}, {} bodies, {} joints, dof {} (nq {}), total mass {:.6} kg",
            self.root_joint,
            self.bodies.len(),
            self.joints.len(),
            self.dof,
            self.nq,
            self.total_mass_kg
        );
        let _ = writeln!(s, "\nbodies (topological order):");
        for b in &self.bodies {
            let i = b.inertia;
            let _ = writeln!(
                s,
                "  {:<14} parent {:<12} mass {:>9.6} kg  com {}",
                b.name,
                b.parent.as_deref().unwrap_or("-"),
                b.mass_kg,
                v3(b.com)
            );
            let _ = writeln!(
                s,
                "  {:<14} inertia ixx {:.6e} iyy {:.6e} izz {:.6e} ixy {:.3e} ixz {:.3e} iyz {:.3e}",
                "", i[0][0], i[1][1], i[2][2], i[0][1], i[0][2], i[1][2]
            );
        }
        let _ = writeln!(s, "\njoints (model order):");
        for (n, j) in self.joints.iter().enumerate() {
            let range = match (j.lower, j.upper) {
                (Some(lo), Some(hi)) => format!("[{lo:.5}, {hi:.5}]"),
                _ => "unlimited".to_string(),
            };
            let opt = |v: Option<f64>| v.map_or("inf".to_string(), |v| format!("{v}"));
            let _ = writeln!(
                s,
                "  {n:>2} {:<16} {:<10} {} -> {:<10} axis {} range {range} effort {} velocity {}",
                j.name,
                j.kind,
                j.parent_body,
                j.child_body,
                v3(j.axis),
                opt(j.effort),
                opt(j.velocity)
            );
        }
        let _ = writeln!(s, "\nframes:");
        for f in &self.frames {
            let _ = writeln!(
                s,
                "  {:<18} on {:<12} at {}{}",
                f.name,
                f.body,
                v3(f.placement.xyz),
                if f.merged { "  (merged)" } else { "" }
            );
        }
        let _ = writeln!(s, "\ncollision primitives:");
        for c in &self.collisions {
            let size: Vec<String> = c.size.iter().map(|v| format!("{v}")).collect();
            let _ = writeln!(
                s,
                "  {:<9} {:<22} on {:<12} at {} rpy {}",
                c.shape,
                size.join(" "),
                c.body,
                v3(c.placement.xyz),
                v3(c.placement.rpy)
            );
        }
        if self.skipped_mesh_collisions > 0 {
            let _ = writeln!(
                s,
                "  ({} mesh collision elements skipped)",
                self.skipped_mesh_collisions
            );
        }
        let meshes = self
            .visuals
            .iter()
            .filter(|v| v.geometry.starts_with("mesh"))
            .count();
        let _ = writeln!(s, "\nvisuals: {} ({} meshes)", self.visuals.len(), meshes);
        for v in self
            .visuals
            .iter()
            .filter(|v| v.geometry.starts_with("mesh"))
        {
            let _ = writeln!(
                s,
                "  {:<12} {} -> {}",
                v.link,
                v.geometry,
                v.mesh_path.as_deref().unwrap_or("(not found)")
            );
        }
        s
    }
}
