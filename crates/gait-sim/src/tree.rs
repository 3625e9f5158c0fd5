//! The model compiled for the recursive algorithms: flat per-body and
//! per-degree-of-freedom arrays, in the simulator's scalar type.

use gait_model::{JointKind, Model, RootJoint};

use crate::real::Scalar;

/// Marks "no parent".
pub const NONE: usize = usize::MAX;

/// How a joint moves its child frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointMotion {
    /// Rotation about the joint frame's x, y or z axis (index 0, 1, 2):
    /// the common case, with a cheaper transform.
    RevoluteAxis(usize),
    /// Rotation about an arbitrary unit axis.
    Revolute,
    /// Translation along the unit axis.
    Prismatic,
}

/// A [`Model`] compiled for the dynamics: body `i > 0` has one degree of
/// freedom `dof[i]`; a floating root has the six first ones.
#[derive(Clone, Debug)]
pub struct Tree<S> {
    pub floating: bool,
    pub nq: usize,
    pub nv: usize,
    pub parent: Vec<usize>,
    pub motion: Vec<JointMotion>,
    pub axis: Vec<[S; 3]>,
    /// Rotation of the joint frame in the parent body frame (row-major).
    pub placement_rot: Vec<[[S; 3]; 3]>,
    /// True where that rotation is the identity, so it can be skipped.
    pub placement_rot_is_identity: Vec<bool>,
    pub placement_pos: Vec<[S; 3]>,
    /// Mass, first moment `m c` and inertia about the body origin
    /// (xx, yy, zz, xy, xz, yz).
    pub mass: Vec<S>,
    pub first_moment: Vec<[S; 3]>,
    pub inertia_origin: Vec<[S; 6]>,
    /// The degree of freedom of body `i`'s joint (unused for the root).
    pub dof: Vec<usize>,
    /// Index in q of body `i`'s joint position.
    pub q_index: Vec<usize>,
    /// For each degree of freedom, its ancestors in the dof tree, nearest
    /// first (the floating base's six dofs form a chain): the sparsity
    /// pattern of the mass matrix and its factor.
    pub ancestors: Vec<Vec<usize>>,
    /// For each dof, the path from the root down to it: its ancestors,
    /// farthest first, then itself. Dofs are numbered parents first, so the
    /// path is increasing and two dofs' paths share a prefix.
    pub root_path: Vec<Vec<usize>>,
    /// `shared_path[a * nv + b]`: the length of the prefix that the root
    /// paths of `a` and `b` share (the dofs that move both).
    pub shared_path: Vec<usize>,
    /// Added to the mass matrix diagonal, per dof (zero on the base).
    pub armature: Vec<S>,
    /// Gravity in the world frame.
    pub gravity: [S; 3],
}

impl<S: Scalar> Tree<S> {
    pub fn new(model: &Model) -> Self {
        let floating = model.root_joint == RootJoint::Floating;
        let nb = model.bodies.len();
        let base_dofs = if floating { 6 } else { 0 };
        let nv = model.nv();
        let mut tree = Tree {
            floating,
            nq: model.nq(),
            nv,
            parent: Vec::with_capacity(nb),
            motion: Vec::with_capacity(nb),
            axis: Vec::with_capacity(nb),
            placement_rot: Vec::with_capacity(nb),
            placement_rot_is_identity: Vec::with_capacity(nb),
            placement_pos: Vec::with_capacity(nb),
            mass: Vec::with_capacity(nb),
            first_moment: Vec::with_capacity(nb),
            inertia_origin: Vec::with_capacity(nb),
            dof: Vec::with_capacity(nb),
            q_index: Vec::with_capacity(nb),
            ancestors: vec![Vec::new(); nv],
            root_path: Vec::with_capacity(nv),
            shared_path: vec![0; nv * nv],
            armature: vec![S::ZERO; nv],
            gravity: [S::ZERO, S::ZERO, S::of(-9.81)],
        };
        let s3 = |v: glam::DVec3| [S::of(v.x), S::of(v.y), S::of(v.z)];
        let q_base = if floating { 7 } else { 0 };
        let mut dof_parent = vec![NONE; nv];
        for (k, parent) in dof_parent.iter_mut().enumerate().take(base_dofs).skip(1) {
            *parent = k - 1;
        }
        for (i, body) in model.bodies.iter().enumerate() {
            let inertia = &body.inertia;
            let io = inertia.inertia_about_origin();
            tree.mass.push(S::of(inertia.mass));
            tree.first_moment.push(s3(inertia.com * inertia.mass));
            tree.inertia_origin.push(
                [
                    io.x_axis.x,
                    io.y_axis.y,
                    io.z_axis.z,
                    io.y_axis.x,
                    io.z_axis.x,
                    io.z_axis.y,
                ]
                .map(S::of),
            );
            tree.parent.push(body.parent.unwrap_or(NONE));
            let dof = if i == 0 { NONE } else { base_dofs + i - 1 };
            tree.dof.push(dof);
            tree.q_index
                .push(if i == 0 { NONE } else { q_base + i - 1 });
            match &body.joint {
                None => {
                    tree.motion.push(JointMotion::Revolute);
                    tree.axis.push([S::ZERO; 3]);
                    tree.placement_rot.push([[S::ZERO; 3]; 3]);
                    tree.placement_rot_is_identity.push(true);
                    tree.placement_pos.push([S::ZERO; 3]);
                }
                Some(joint) => {
                    let a = joint.axis;
                    tree.motion.push(match joint.kind {
                        JointKind::Prismatic => JointMotion::Prismatic,
                        _ if a == glam::DVec3::X => JointMotion::RevoluteAxis(0),
                        _ if a == glam::DVec3::Y => JointMotion::RevoluteAxis(1),
                        _ if a == glam::DVec3::Z => JointMotion::RevoluteAxis(2),
                        _ => JointMotion::Revolute,
                    });
                    tree.axis.push(s3(a));
                    let r = joint.placement.rotation;
                    tree.placement_rot.push(
                        [
                            [r.x_axis.x, r.y_axis.x, r.z_axis.x],
                            [r.x_axis.y, r.y_axis.y, r.z_axis.y],
                            [r.x_axis.z, r.y_axis.z, r.z_axis.z],
                        ]
                        .map(|row| row.map(S::of)),
                    );
                    tree.placement_rot_is_identity
                        .push(r == glam::DMat3::IDENTITY);
                    tree.placement_pos.push(s3(joint.placement.translation));
                    tree.armature[dof] = S::of(joint.dynamics.armature);
                    let p = body.parent.expect("a body with a joint has a parent");
                    dof_parent[dof] = if p == 0 {
                        if floating {
                            5
                        } else {
                            NONE
                        }
                    } else {
                        base_dofs + p - 1
                    };
                }
            }
        }
        for k in 0..nv {
            let mut j = dof_parent[k];
            while j != NONE {
                tree.ancestors[k].push(j);
                j = dof_parent[j];
            }
            let mut path = tree.ancestors[k].clone();
            path.reverse();
            path.push(k);
            tree.root_path.push(path);
        }
        for a in 0..nv {
            for b in 0..nv {
                let (pa, pb) = (&tree.root_path[a], &tree.root_path[b]);
                tree.shared_path[a * nv + b] =
                    pa.iter().zip(pb).take_while(|(x, y)| x == y).count();
            }
        }
        tree
    }

    pub fn body_count(&self) -> usize {
        self.parent.len()
    }

    /// Sets the armature of every joint dof (the base gets none).
    pub fn set_armature(&mut self, armature: f64) {
        let base = if self.floating { 6 } else { 0 };
        for a in &mut self.armature[base..] {
            *a = S::of(armature);
        }
    }
}
