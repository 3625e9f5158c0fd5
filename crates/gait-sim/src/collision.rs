//! Collision of every primitive with the ground, as MuJoCo's plane
//! collisions do it (`mjc_PlaneSphere`, `…Capsule`, `…Box`, `…Cylinder`).
//!
//! Each geom has a fixed set of contact *slots* (sphere 1, capsule 2, box 4
//! of its 8 corners, cylinder 4 rim points). A slot is active in a world
//! when its point penetrates the ground, so thousands of worlds run the same
//! instructions and differ only in a mask. The ground is a [`Terrain`]: a
//! plane today; a height field needs only `height` and `normal`.

use gait_model::{Model, Shape};

use crate::real::Real;
use crate::spatial::{Xform, M3, V3};

/// The ground.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Terrain {
    /// The horizontal plane z = height.
    Plane { height: f64 },
}

impl Default for Terrain {
    fn default() -> Self {
        Terrain::Plane { height: 0.0 }
    }
}

/// A collision primitive compiled for the simulator.
#[derive(Clone, Debug)]
pub struct Geom {
    pub body: usize,
    /// Pose of the geom in its body frame.
    pub rot: [[f64; 3]; 3],
    pub pos: [f64; 3],
    pub shape: Shape,
    /// Index of its first slot.
    pub first_slot: usize,
    /// Radius of the smallest sphere about its origin that holds it (m).
    pub bound: f64,
}

/// The radius of the sphere about a shape's origin that holds it.
pub fn bounding_radius(shape: &Shape) -> f64 {
    match *shape {
        Shape::Sphere { radius } => radius,
        Shape::Capsule { radius, length } => radius + 0.5 * length,
        Shape::Box { size } => 0.5 * (size.x * size.x + size.y * size.y + size.z * size.z).sqrt(),
        Shape::Cylinder { radius, length } => (radius * radius + 0.25 * length * length).sqrt(),
    }
}

/// Whether a geom on a body at `body` (world) is clear of the ground in
/// every lane: its bounding sphere above the plane. Then none of its slots
/// can be active and the narrow phase is skipped (a broad phase: most of
/// a standing robot is well above the ground).
#[inline(always)]
pub fn clear_of_ground<T: Real>(geom: &Geom, body: &Xform<T>, terrain: &Terrain) -> bool {
    let Terrain::Plane { height } = *terrain;
    let r = &body.rot.0[2];
    let p = geom.pos;
    let z = r[0] * T::from_f64(p[0])
        + r[1] * T::from_f64(p[1])
        + r[2] * T::from_f64(p[2])
        + body.pos.0[2];
    !(z - T::from_f64(height + geom.bound))
        .negative_mask()
        .any_positive()
}

/// The number of contact slots a shape has.
pub fn slots_of(shape: &Shape) -> usize {
    match shape {
        Shape::Sphere { .. } => 1,
        Shape::Capsule { .. } => 2,
        Shape::Box { .. } | Shape::Cylinder { .. } => 4,
    }
}

/// The collision geoms of a model, with their slots numbered.
pub fn compile_geoms(model: &Model) -> (Vec<Geom>, usize) {
    let mut slots = 0;
    let geoms = model
        .collisions
        .iter()
        .map(|c| {
            let r = c.placement.rotation;
            let g = Geom {
                body: c.body,
                rot: [
                    [r.x_axis.x, r.y_axis.x, r.z_axis.x],
                    [r.x_axis.y, r.y_axis.y, r.z_axis.y],
                    [r.x_axis.z, r.y_axis.z, r.z_axis.z],
                ],
                pos: c.placement.translation.to_array(),
                shape: c.shape,
                first_slot: slots,
                bound: bounding_radius(&c.shape),
            };
            slots += slots_of(&c.shape);
            g
        })
        .collect();
    (geoms, slots)
}

/// One contact candidate in every lane: the contact point (halfway between
/// the surfaces, as MuJoCo places it), the signed distance (negative:
/// penetrating) and whether the slot is active (1) or not (0).
#[derive(Clone, Copy, Debug, Default)]
pub struct Candidate<T> {
    pub pos: V3<T>,
    pub dist: T,
    pub active: T,
}

/// Writes the candidates of `geom` (world pose `g`) into `out[..slots_of]`.
/// Contacts need `dist < 0` (MuJoCo with zero margin and gap).
pub fn candidates<T: Real>(geom: &Geom, g: &Xform<T>, terrain: &Terrain, out: &mut [Candidate<T>]) {
    let Terrain::Plane { height } = *terrain;
    let h = T::from_f64(height);
    let half = T::from_f64(0.5);
    let z = |p: V3<T>| p.0[2] - h;
    // The plane's normal is +z: a point's distance is its height, and the
    // contact point sits dist/2 below the geom's deepest point.
    let at = |deepest: V3<T>, dist: T| -> Candidate<T> {
        let mut pos = deepest;
        pos.0[2] -= dist * half;
        Candidate {
            pos,
            dist,
            active: dist.negative_mask(),
        }
    };
    let axis = |k: usize| V3([g.rot.0[0][k], g.rot.0[1][k], g.rot.0[2][k]]);
    match geom.shape {
        Shape::Sphere { radius } => {
            let r = T::from_f64(radius);
            let c = g.pos;
            let dist = z(c) - r;
            out[0] = at(V3([c.0[0], c.0[1], c.0[2] - r]), dist);
        }
        Shape::Capsule { radius, length } => {
            let r = T::from_f64(radius);
            let a = axis(2).scale(T::from_f64(length * 0.5));
            for (k, end) in [g.pos + a, g.pos - a].into_iter().enumerate() {
                let dist = z(end) - r;
                out[k] = at(V3([end.0[0], end.0[1], end.0[2] - r]), dist);
            }
        }
        Shape::Box { size } => {
            // Corners in MuJoCo's order (bit 0: x, bit 1: y, bit 2: z); the
            // first four below the centre and penetrating are kept.
            let half_size = [size.x * 0.5, size.y * 0.5, size.z * 0.5];
            let mut count = T::zero();
            for slot in out.iter_mut().take(4) {
                *slot = Candidate {
                    pos: V3::zero(),
                    dist: T::zero(),
                    active: T::zero(),
                };
            }
            let four = T::from_f64(4.0);
            let one = T::from_f64(1.0);
            for corner in 0..8 {
                let s = |bit: usize, k: usize| {
                    if corner & bit != 0 {
                        half_size[k]
                    } else {
                        -half_size[k]
                    }
                };
                let local = V3::splat_from([s(1, 0), s(2, 1), s(4, 2)]);
                let c = g.rot.mul_vec(local);
                let dist = z(g.pos) + c.0[2];
                // Skip the upper half (ldist > 0) and non-penetrating corners.
                let take = dist.negative_mask()
                    * c.0[2].negative_mask()
                    * (count - four + half).negative_mask();
                let cand = at(g.pos + c, dist);
                // Write into the slot `count` (only lanes that take the corner).
                for k in 0..4 {
                    let here = take * eq_mask(count, k as f64);
                    let slot = &mut out[k];
                    slot.pos = V3([
                        T::select(here, cand.pos.0[0], slot.pos.0[0]),
                        T::select(here, cand.pos.0[1], slot.pos.0[1]),
                        T::select(here, cand.pos.0[2], slot.pos.0[2]),
                    ]);
                    slot.dist = T::select(here, cand.dist, slot.dist);
                    slot.active = T::select(here, one, slot.active);
                }
                count += take;
            }
        }
        Shape::Cylinder { radius, length } => {
            let r = T::from_f64(radius);
            let hl = T::from_f64(length * 0.5);
            let one = T::from_f64(1.0);
            // Axis pointing towards the plane.
            let mut a = axis(2);
            // flip = −1 where a·n > 0.
            let flip = one - T::from_f64(2.0) * (-a.0[2]).negative_mask();
            a = a.scale(flip);
            let pa = a.0[2];
            let dist0 = z(g.pos);
            // vec = pa·a − n, orthogonal to a, scaled to r (fallback: geom x).
            let mut vec = a.scale(pa);
            vec.0[2] -= one;
            let len = vec.dot(vec).sqrt();
            let tiny = (len - T::from_f64(1e-15)).negative_mask();
            let safe = len + tiny; // avoid 0/0; replaced below where tiny
            let scaled = vec.scale(r / safe);
            let fallback = axis(0).scale(r);
            let vec = V3([
                T::select(tiny, fallback.0[0], scaled.0[0]),
                T::select(tiny, fallback.0[1], scaled.0[1]),
                T::select(tiny, fallback.0[2], scaled.0[2]),
            ]);
            let pv = vec.0[2];
            let big_a = a.scale(hl);
            let pa = pa * hl;
            let d1 = dist0 + pa + pv;
            let any = d1.negative_mask();
            out[0] = at(g.pos + vec + big_a, d1);
            let d2 = dist0 - pa + pv;
            let mut c2 = at(g.pos + vec - big_a, d2);
            c2.active *= any;
            out[1] = c2;
            let d3 = dist0 + pa - pv * half;
            let w = vec.cross(big_a);
            let wl = w.dot(w).sqrt();
            let w = w.scale(
                r * T::from_f64(3.0_f64.sqrt() * 0.5)
                    / (wl + (wl - T::from_f64(1e-15)).negative_mask()),
            );
            let base = g.pos + big_a - vec.scale(half);
            let mut c3 = at(base + w, d3);
            let mut c4 = at(base - w, d3);
            c3.active *= any;
            c4.active *= any;
            out[2] = c3;
            out[3] = c4;
        }
    }
}

/// 1 where `x` equals the small integer `k` (x holds integers), else 0.
#[inline(always)]
fn eq_mask<T: Real>(x: T, k: f64) -> T {
    let d = (x - T::from_f64(k)).abs() - T::from_f64(0.5);
    d.negative_mask()
}

/// The world pose of a geom on a body at `body` (world).
#[inline(always)]
pub fn geom_pose<T: Real>(geom: &Geom, body: &Xform<T>) -> Xform<T> {
    let rot = M3::<T>::splat_from(geom.rot);
    let pos = V3::<T>::splat_from(geom.pos);
    Xform {
        rot: body.rot * rot,
        pos: body.rot.mul_vec(pos) + body.pos,
    }
}
