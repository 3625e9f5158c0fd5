//! The recursive algorithms for one pack of worlds, along the data flow of a
//! forward-dynamics call:
//!
//! 1. [`joint_transforms`]: every body's pose in its parent from q;
//! 2. [`bias_forces`]: recursive Newton–Euler with zero acceleration gives
//!    `nle = C(q, v) v + g(q)`;
//! 3. [`mass_matrix`]: the composite-rigid-body algorithm, plus armature;
//! 4. [`factor`] and [`solve`]: `M = Lᵀ D L` exploiting the tree's
//!    sparsity (Featherstone's LTDL), then `q̈ = M⁻¹ (τ − nle)`.
//!
//! Everything is in the body frames (Pinocchio's "local" convention), so no
//! world poses are needed here. Nothing allocates: the caller owns the
//! [`Workspace`] and the output slices.

use crate::real::Real;
use crate::spatial::{BodyInertia, Force, Motion, Sym3, Xform, M3, V3};
use crate::tree::{JointMotion, Tree};

/// Per-body scratch for one pack of worlds.
#[derive(Clone, Debug)]
pub struct Workspace<T> {
    pub xform: Vec<Xform<T>>,
    /// World pose of every body (filled by [`world_poses`]).
    pub world: Vec<Xform<T>>,
    pub vel: Vec<Motion<T>>,
    pub acc: Vec<Motion<T>>,
    pub force: Vec<Force<T>>,
    pub composite: Vec<BodyInertia<T>>,
    /// The root body's mass properties, which may differ per world (an added
    /// payload, a shifted centre of mass); set from the tree by `for_tree`.
    pub base_inertia: BodyInertia<T>,
}

impl<T: Real> Workspace<T> {
    pub fn new(bodies: usize) -> Self {
        Self {
            xform: vec![Xform::default(); bodies],
            world: vec![Xform::default(); bodies],
            vel: vec![Motion::default(); bodies],
            acc: vec![Motion::default(); bodies],
            force: vec![Force::default(); bodies],
            composite: vec![BodyInertia::default(); bodies],
            base_inertia: BodyInertia::default(),
        }
    }

    /// A workspace whose root mass properties are the tree's.
    pub fn for_tree(tree: &Tree<T::Scalar>) -> Self {
        let mut ws = Self::new(tree.body_count());
        ws.base_inertia = body_inertia(tree, 0);
        ws
    }
}

#[inline(always)]
pub(crate) fn body_inertia<T: Real>(tree: &Tree<T::Scalar>, i: usize) -> BodyInertia<T> {
    BodyInertia {
        m: T::splat(tree.mass[i]),
        h: V3(tree.first_moment[i].map(T::splat)),
        i: Sym3(tree.inertia_origin[i].map(T::splat)),
    }
}

/// The joint's motion subspace (a unit twist) in the body frame.
#[inline(always)]
fn subspace<T: Real>(tree: &Tree<T::Scalar>, i: usize) -> Motion<T> {
    let axis = V3(tree.axis[i].map(T::splat));
    match tree.motion[i] {
        JointMotion::Prismatic => Motion {
            lin: axis,
            ang: V3::zero(),
        },
        _ => Motion {
            lin: V3::zero(),
            ang: axis,
        },
    }
}

/// `S · f` for body `i`'s joint.
#[inline(always)]
fn project<T: Real>(tree: &Tree<T::Scalar>, i: usize, f: &Force<T>) -> T {
    match tree.motion[i] {
        JointMotion::RevoluteAxis(k) => f.ang.0[k],
        JointMotion::Revolute => V3(tree.axis[i].map(T::splat)).dot(f.ang),
        JointMotion::Prismatic => V3(tree.axis[i].map(T::splat)).dot(f.lin),
    }
}

/// The rotation of a unit quaternion (x, y, z, w).
#[inline(always)]
pub fn quat_to_rot<T: Real>(x: T, y: T, z: T, w: T) -> M3<T> {
    let two = T::from_f64(2.0);
    let one = T::from_f64(1.0);
    let (xx, yy, zz) = (x * x, y * y, z * z);
    let (xy, xz, yz) = (x * y, x * z, y * z);
    let (wx, wy, wz) = (w * x, w * y, w * z);
    M3([
        [one - two * (yy + zz), two * (xy - wz), two * (xz + wy)],
        [two * (xy + wz), one - two * (xx + zz), two * (yz - wx)],
        [two * (xz - wy), two * (yz + wx), one - two * (xx + yy)],
    ])
}

/// Step 1: the pose of every body in its parent (`xform[0]`: the base in
/// the world).
pub fn joint_transforms<T: Real>(tree: &Tree<T::Scalar>, q: &[T], ws: &mut Workspace<T>) {
    ws.xform[0] = if tree.floating {
        Xform {
            rot: quat_to_rot(q[3], q[4], q[5], q[6]),
            pos: V3([q[0], q[1], q[2]]),
        }
    } else {
        Xform {
            rot: M3::identity(),
            pos: V3::zero(),
        }
    };
    for i in 1..tree.body_count() {
        let angle = q[tree.q_index[i]];
        let pr = M3(tree.placement_rot[i].map(|r| r.map(T::splat)));
        let pp = V3(tree.placement_pos[i].map(T::splat));
        let x = match tree.motion[i] {
            JointMotion::Prismatic => {
                let axis = V3(tree.axis[i].map(T::splat));
                let along = axis.scale(angle);
                let shift = if tree.placement_rot_is_identity[i] {
                    along
                } else {
                    pr.mul_vec(along)
                };
                Xform {
                    rot: pr,
                    pos: pp + shift,
                }
            }
            motion => {
                let (s, c) = angle.sin_cos();
                let (o, z) = (T::from_f64(1.0), T::zero());
                let joint = match motion {
                    JointMotion::RevoluteAxis(0) => M3([[o, z, z], [z, c, -s], [z, s, c]]),
                    JointMotion::RevoluteAxis(1) => M3([[c, z, s], [z, o, z], [-s, z, c]]),
                    JointMotion::RevoluteAxis(_) => M3([[c, -s, z], [s, c, z], [z, z, o]]),
                    _ => {
                        // Rodrigues: c 1 + s [a]× + (1 − c) a aᵀ
                        let [ax, ay, az] = tree.axis[i].map(T::splat);
                        let t = o - c;
                        M3([
                            [c + t * ax * ax, t * ax * ay - s * az, t * ax * az + s * ay],
                            [t * ax * ay + s * az, c + t * ay * ay, t * ay * az - s * ax],
                            [t * ax * az - s * ay, t * ay * az + s * ax, c + t * az * az],
                        ])
                    }
                };
                let rot = if tree.placement_rot_is_identity[i] {
                    joint
                } else {
                    pr * joint
                };
                Xform { rot, pos: pp }
            }
        };
        ws.xform[i] = x;
    }
}

/// World pose of every body, from the parent transforms of step 1.
pub fn world_poses<T: Real>(tree: &Tree<T::Scalar>, ws: &mut Workspace<T>) {
    ws.world[0] = ws.xform[0];
    for i in 1..tree.body_count() {
        let parent = ws.world[tree.parent[i]];
        let x = ws.xform[i];
        ws.world[i] = Xform {
            rot: parent.rot * x.rot,
            pos: parent.rot.mul_vec(x.pos) + parent.pos,
        };
    }
}

/// Step 2: `nle = C(q, v) v + g(q)` by recursive Newton–Euler (needs step 1).
/// Gravity enters as an upward acceleration of the root.
pub fn bias_forces<T: Real>(tree: &Tree<T::Scalar>, v: &[T], ws: &mut Workspace<T>, nle: &mut [T]) {
    let g = V3(tree.gravity.map(T::splat));
    let root = &ws.xform[0];
    if tree.floating {
        ws.vel[0] = Motion {
            lin: V3([v[0], v[1], v[2]]),
            ang: V3([v[3], v[4], v[5]]),
        };
        ws.acc[0] = Motion {
            lin: root.rot.tmul_vec(-g),
            ang: V3::zero(),
        };
        let inertia = ws.base_inertia;
        let momentum = inertia.apply(&ws.vel[0]);
        ws.force[0] = inertia.apply(&ws.acc[0]) + ws.vel[0].cross_force(&momentum);
    } else {
        ws.vel[0] = Motion::zero();
        ws.acc[0] = Motion {
            lin: -g,
            ang: V3::zero(),
        };
        ws.force[0] = Force::zero();
    }
    for i in 1..tree.body_count() {
        let p = tree.parent[i];
        let x = ws.xform[i];
        let vj = {
            let s = subspace::<T>(tree, i);
            let qd = v[tree.dof[i]];
            Motion {
                lin: s.lin.scale(qd),
                ang: s.ang.scale(qd),
            }
        };
        let vel = x.motion_to_child(&ws.vel[p]) + vj;
        let acc = x.motion_to_child(&ws.acc[p]) + vel.cross_motion(&vj);
        let inertia = body_inertia::<T>(tree, i);
        let momentum = inertia.apply(&vel);
        ws.force[i] = inertia.apply(&acc) + vel.cross_force(&momentum);
        ws.vel[i] = vel;
        ws.acc[i] = acc;
    }
    for i in (1..tree.body_count()).rev() {
        let p = tree.parent[i];
        nle[tree.dof[i]] = project(tree, i, &ws.force[i]);
        let up = ws.xform[i].force_to_parent(&ws.force[i]);
        ws.force[p] += up;
    }
    if tree.floating {
        let f = ws.force[0];
        nle[..3].copy_from_slice(&f.lin.0);
        nle[3..6].copy_from_slice(&f.ang.0);
    }
}

/// Step 3: the joint-space mass matrix, row-major `nv × nv`, by the
/// composite-rigid-body algorithm (needs step 1). Both triangles are written;
/// entries off the tree's sparsity pattern are left as they were (zero).
pub fn mass_matrix<T: Real>(tree: &Tree<T::Scalar>, ws: &mut Workspace<T>, m: &mut [T]) {
    let nv = tree.nv;
    let nb = tree.body_count();
    ws.composite[0] = ws.base_inertia;
    for i in 1..nb {
        ws.composite[i] = body_inertia(tree, i);
    }
    for i in (1..nb).rev() {
        let up = ws.composite[i].to_parent(&ws.xform[i]);
        ws.composite[tree.parent[i]] += up;
    }
    for i in 1..nb {
        let di = tree.dof[i];
        let mut f = ws.composite[i].apply(&subspace(tree, i));
        m[di * nv + di] = project(tree, i, &f) + T::splat(tree.armature[di]);
        let mut j = i;
        while tree.parent[j] != 0 {
            f = ws.xform[j].force_to_parent(&f);
            j = tree.parent[j];
            let dj = tree.dof[j];
            let mij = project(tree, j, &f);
            m[di * nv + dj] = mij;
            m[dj * nv + di] = mij;
        }
        if tree.floating {
            f = ws.xform[j].force_to_parent(&f);
            for (k, value) in f.lin.0.into_iter().chain(f.ang.0).enumerate() {
                m[di * nv + k] = value;
                m[k * nv + di] = value;
            }
        }
    }
    if tree.floating {
        // The root's composite inertia as a 6×6 block: [[m 1, −[h]×], [[h]×, I]].
        let c = ws.composite[0];
        let z = T::zero();
        let [hx, hy, hz] = c.h.0;
        let [xx, yy, zz, xy, xz, yz] = c.i.0;
        let block = [
            [c.m, z, z, z, hz, -hy],
            [z, c.m, z, -hz, z, hx],
            [z, z, c.m, hy, -hx, z],
            [z, -hz, hy, xx, xy, xz],
            [hz, z, -hx, xy, yy, yz],
            [-hy, hx, z, xz, yz, zz],
        ];
        for (r, row) in block.iter().enumerate() {
            m[r * nv..r * nv + 6].copy_from_slice(row);
        }
    }
}

/// Step 4a: factor `M = Lᵀ D L` in place (only the sparsity pattern is read
/// and written): `D` on the diagonal, the unit-lower `L` below it. `inv_d`
/// receives `1/D`.
pub fn factor<T: Real>(tree: &Tree<T::Scalar>, m: &mut [T], inv_d: &mut [T]) {
    let nv = tree.nv;
    for k in (0..nv).rev() {
        let inv = T::from_f64(1.0) / m[k * nv + k];
        inv_d[k] = inv;
        let anc = &tree.ancestors[k];
        for (n, &i) in anc.iter().enumerate() {
            let a = m[k * nv + i] * inv;
            for &j in &anc[n..] {
                let mkj = m[k * nv + j];
                m[i * nv + j] = (-a).mul_add(mkj, m[i * nv + j]);
            }
            m[k * nv + i] = a;
        }
    }
}

/// Step 4b: solve `M x = b` in place with the factor from [`factor`].
pub fn solve<T: Real>(tree: &Tree<T::Scalar>, l: &[T], inv_d: &[T], b: &mut [T]) {
    let nv = tree.nv;
    for k in (0..nv).rev() {
        let bk = b[k];
        for &i in &tree.ancestors[k] {
            b[i] = (-l[k * nv + i]).mul_add(bk, b[i]);
        }
    }
    for k in 0..nv {
        b[k] *= inv_d[k];
    }
    for k in 0..nv {
        let mut acc = b[k];
        for &i in &tree.ancestors[k] {
            acc = (-l[k * nv + i]).mul_add(b[i], acc);
        }
        b[k] = acc;
    }
}

/// Copies the sparsity pattern (lower triangle and diagonal) of `m` into `l`.
pub fn copy_pattern<T: Real>(tree: &Tree<T::Scalar>, m: &[T], l: &mut [T]) {
    let nv = tree.nv;
    for k in 0..nv {
        l[k * nv + k] = m[k * nv + k];
        for &i in &tree.ancestors[k] {
            l[k * nv + i] = m[k * nv + i];
        }
    }
}

/// All four steps for one pack of worlds: `M`, `nle` and
/// `q̈ = M⁻¹ (τ − nle)`; `factor_out` keeps the factor for later solves.
#[allow(clippy::too_many_arguments)]
pub fn forward_dynamics<T: Real>(
    tree: &Tree<T::Scalar>,
    ws: &mut Workspace<T>,
    q: &[T],
    v: &[T],
    tau: &[T],
    m: &mut [T],
    nle: &mut [T],
    factor_out: &mut [T],
    inv_d: &mut [T],
    qdd: &mut [T],
) {
    joint_transforms(tree, q, ws);
    bias_forces(tree, v, ws, nle);
    mass_matrix(tree, ws, m);
    copy_pattern(tree, m, factor_out);
    factor(tree, factor_out, inv_d);
    for k in 0..tree.nv {
        qdd[k] = tau[k] - nle[k];
    }
    solve(tree, factor_out, inv_d, qdd);
}
