//! The kinematic tree of a robot, as the simulator reads it.
//!
//! Bodies are stored in one flat array in topological order (a parent always
//! comes before its children), each with the index of its parent, the way
//! Featherstone's algorithms and MuJoCo store trees. Body 0 is the root. Every
//! other body `i` is attached to its parent by exactly one moving joint, and
//! that joint is joint `i - 1`: the joint order is the body order.

use std::path::PathBuf;

use glam::DVec3;

use crate::spatial::{Inertia, Pose};

/// How the root body is attached to the world.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RootJoint {
    /// Six degrees of freedom: a legged robot's base.
    Floating,
    /// Welded to the world: an arm on a table.
    Fixed,
}

/// The kind of a moving joint. Fixed joints do not survive loading: their
/// child links are merged into the parent body.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis, with position limits.
    Revolute,
    /// Rotation about the axis without position limits.
    Continuous,
    /// Translation along the axis.
    Prismatic,
}

impl JointKind {
    pub fn as_str(self) -> &'static str {
        match self {
            JointKind::Revolute => "revolute",
            JointKind::Continuous => "continuous",
            JointKind::Prismatic => "prismatic",
        }
    }
}

/// Limits of a joint. Absent limits are infinite.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimits {
    /// Lower position limit (rad or m); `-inf` when unlimited.
    pub lower: f64,
    /// Upper position limit (rad or m); `+inf` when unlimited.
    pub upper: f64,
    /// Largest force or torque the actuator can apply (N or N·m).
    pub effort: f64,
    /// Largest speed (rad/s or m/s).
    pub velocity: f64,
}

impl JointLimits {
    pub const UNLIMITED: JointLimits = JointLimits {
        lower: f64::NEG_INFINITY,
        upper: f64::INFINITY,
        effort: f64::INFINITY,
        velocity: f64::INFINITY,
    };
}

/// Passive joint properties. URDF gives damping and friction; armature (the
/// reflected rotor inertia added to the mass matrix diagonal) is not part of
/// URDF and is a model setting, zero unless set.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct JointDynamics {
    /// Viscous damping (N·m·s/rad or N·s/m).
    pub damping: f64,
    /// Dry friction, or friction loss (N·m or N).
    pub friction: f64,
    /// Armature (kg·m² or kg).
    pub armature: f64,
}

/// The moving joint that attaches a body to its parent.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    pub name: String,
    pub kind: JointKind,
    /// Unit axis, in the joint frame (which is also the child body's frame).
    pub axis: DVec3,
    /// Pose of the joint frame in the parent body's frame at zero joint
    /// position; includes any fixed joints merged on the way.
    pub placement: Pose,
    pub limits: JointLimits,
    pub dynamics: JointDynamics,
}

impl Joint {
    /// The motion of the joint at position `q`: the child frame relative to
    /// the joint frame.
    pub fn motion(&self, q: f64) -> Pose {
        match self.kind {
            JointKind::Revolute | JointKind::Continuous => {
                Pose::new(crate::spatial::axis_angle(self.axis, q), DVec3::ZERO)
            }
            JointKind::Prismatic => Pose::new(glam::DMat3::IDENTITY, self.axis * q),
        }
    }
}

/// A rigid body of the tree: one URDF link plus every link merged into it
/// through fixed joints.
#[derive(Clone, Debug, PartialEq)]
pub struct Body {
    /// The name of the URDF link that owns the body frame.
    pub name: String,
    /// Index of the parent body; `None` for the root.
    pub parent: Option<usize>,
    /// The joint to the parent; `None` for the root.
    pub joint: Option<Joint>,
    /// Mass properties of all merged links, in the body frame.
    pub inertia: Inertia,
}

/// A named frame rigidly attached to a body: every URDF link is one, so the
/// links merged away (the Go2's feet, its IMU) can still be located.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    pub name: String,
    pub body: usize,
    /// Pose of the frame in the body's frame.
    pub placement: Pose,
    /// True when the link was merged into `body` through fixed joints.
    pub merged: bool,
}

/// A primitive shape in its own frame. Cylinders and capsules lie along the
/// local z axis, as in URDF.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// A box with the given full side lengths.
    Box {
        size: DVec3,
    },
    Cylinder {
        radius: f64,
        length: f64,
    },
    Sphere {
        radius: f64,
    },
    /// A cylinder of `length` with hemispherical caps of `radius` on each end.
    Capsule {
        radius: f64,
        length: f64,
    },
}

impl Shape {
    pub fn kind(&self) -> &'static str {
        match self {
            Shape::Box { .. } => "box",
            Shape::Cylinder { .. } => "cylinder",
            Shape::Sphere { .. } => "sphere",
            Shape::Capsule { .. } => "capsule",
        }
    }
}

/// A collision primitive attached to a body.
#[derive(Clone, Debug, PartialEq)]
pub struct Collision {
    pub body: usize,
    /// The URDF link it was declared in (may have been merged into `body`).
    pub link: String,
    /// Pose of the shape in the body's frame.
    pub placement: Pose,
    pub shape: Shape,
}

/// A file named in the URDF (a mesh, a texture) and where it resolves to.
#[derive(Clone, Debug, PartialEq)]
pub struct FileRef {
    /// The file name as written in the URDF.
    pub uri: String,
    /// The file it resolves to: relative names against the URDF's folder,
    /// `package://` names through the package search path. `None` when a
    /// `package://` name was not found.
    pub path: Option<PathBuf>,
}

/// A mesh file referenced by a visual.
#[derive(Clone, Debug, PartialEq)]
pub struct MeshRef {
    pub file: FileRef,
    pub scale: DVec3,
}

#[derive(Clone, Debug, PartialEq)]
pub enum VisualGeometry {
    Shape(Shape),
    Mesh(MeshRef),
}

/// A visual material: a colour and/or a texture.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Material {
    pub name: Option<String>,
    pub rgba: Option<[f64; 4]>,
    pub texture: Option<FileRef>,
}

/// Something to draw, attached to a body.
#[derive(Clone, Debug, PartialEq)]
pub struct Visual {
    pub body: usize,
    pub link: String,
    pub placement: Pose,
    pub geometry: VisualGeometry,
    pub material: Option<Material>,
}

/// A robot: its kinematic tree, mass properties and geometry.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    pub name: String,
    pub root_joint: RootJoint,
    /// Bodies in topological order; body 0 is the root.
    pub bodies: Vec<Body>,
    /// One frame per URDF link.
    pub frames: Vec<Frame>,
    pub collisions: Vec<Collision>,
    pub visuals: Vec<Visual>,
    /// Mesh collision elements that were skipped (gait collides primitives only).
    pub skipped_mesh_collisions: usize,
    /// The file the model was read from, if any.
    pub source: Option<PathBuf>,
}

impl Model {
    /// Number of moving joints (one per body but the root).
    pub fn joint_count(&self) -> usize {
        self.bodies.len() - 1
    }

    /// The moving joints in order.
    pub fn joints(&self) -> impl Iterator<Item = &Joint> {
        self.bodies.iter().filter_map(|b| b.joint.as_ref())
    }

    /// Index of the joint with this name, in joint order.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints().position(|j| j.name == name)
    }

    pub fn body_index(&self, name: &str) -> Option<usize> {
        self.bodies.iter().position(|b| b.name == name)
    }

    pub fn frame_index(&self, name: &str) -> Option<usize> {
        self.frames.iter().position(|f| f.name == name)
    }

    /// Degrees of freedom of the root joint: 6 floating, 0 fixed.
    pub fn root_dof(&self) -> usize {
        match self.root_joint {
            RootJoint::Floating => 6,
            RootJoint::Fixed => 0,
        }
    }

    /// Degrees of freedom (the length of the velocity vector).
    pub fn nv(&self) -> usize {
        self.root_dof() + self.joint_count()
    }

    /// Length of gait's configuration vector: base position and unit
    /// quaternion for a floating base, then one number per joint.
    pub fn nq(&self) -> usize {
        let base = match self.root_joint {
            RootJoint::Floating => 7,
            RootJoint::Fixed => 0,
        };
        base + self.joint_count()
    }

    pub fn total_mass(&self) -> f64 {
        self.bodies.iter().map(|b| b.inertia.mass).sum()
    }

    /// Joints whose whole subtree has neither mass nor inertia (massless
    /// fingers, sensor joints): each makes the mass matrix singular unless
    /// the joint is given armature.
    pub fn massless_subtrees(&self) -> Vec<&str> {
        let mut carried = vec![false; self.bodies.len()];
        for (i, b) in self.bodies.iter().enumerate().rev() {
            let i_com = b.inertia.inertia_com;
            let trace = i_com.x_axis.x + i_com.y_axis.y + i_com.z_axis.z;
            carried[i] |= b.inertia.mass > 0.0 || trace > 0.0;
            if let Some(p) = b.parent {
                carried[p] |= carried[i];
            }
        }
        self.bodies
            .iter()
            .zip(&carried)
            .filter(|(b, &c)| !c && b.joint.is_some())
            .filter_map(|(b, _)| b.joint.as_ref().map(|j| j.name.as_str()))
            .collect()
    }

    /// Parent index of every body (`usize::MAX` for the root), for the
    /// recursive algorithms.
    pub fn parent_indices(&self) -> Vec<usize> {
        self.bodies
            .iter()
            .map(|b| b.parent.unwrap_or(usize::MAX))
            .collect()
    }
}
