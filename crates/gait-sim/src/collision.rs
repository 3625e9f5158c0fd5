//! Collision of every primitive with the ground, as MuJoCo's plane
//! collisions do it (`mjc_PlaneSphere`, `…Capsule`, `…Box`, `…Cylinder`).
//!
//! Each geom has a fixed set of contact *slots* (sphere 1, capsule 2, box 4
//! of its 8 corners, cylinder 4 rim points, and the ridge slots below). A slot is active in a world
//! when its point penetrates the ground, so thousands of worlds run the same
//! instructions and differ only in a mask. The ground is a [`Terrain`]: a
//! plane, or a [`HeightField`] that every world shares (each world's robot
//! stands on its own part of it).
//!
//! On a height field, where the ground under a world's robot is level or
//! lies on one plane (a platform, a tread, a ramp), its geoms take the
//! plane's code, packed, at that plane. Elsewhere worlds stand on
//! different cells, so each lane is collided on its own (in `f64`), and
//! every contact carries its normal:
//! - a sphere, and each end of a capsule, touches the surface at the point
//!   nearest its centre (exact on the union of triangles);
//! - a box's corners and a cylinder's rim points are collided with the
//!   surface's tangent plane under each corner (box) or under the centre
//!   (cylinder), as on the plane: exact on a slope, approximate where the
//!   ground bends under the geom;
//! - where it bends up into a geom (a ridge: a stair or obstacle edge, a
//!   bump), a box, capsule or cylinder also meets the ridge's edges that
//!   cut into it ([`RIDGE_SLOTS`] more slots, never active on a plane).

use std::sync::Arc;

use gait_model::{Model, Shape};

use crate::heightfield::HeightField;
use crate::real::{Real, Scalar, MAX_LANES};
use crate::spatial::{Xform, M3, V3};

/// The ground.
#[derive(Clone, Debug, PartialEq)]
pub enum Terrain {
    /// The horizontal plane z = height.
    Plane { height: f64 },
    /// A height field in the world frame.
    HeightField(Arc<HeightField>),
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
    match terrain {
        Terrain::Plane { height } => {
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
        Terrain::HeightField(field) => {
            lanes_near_field(geom, body, field, &RobotBounds::<T>::none(), None).near == 0
        }
    }
}

/// Which lanes of a geom may touch a height field, and where the ground
/// under it is level or planar ([`lanes_near_field`]).
#[derive(Clone, Copy, Debug)]
pub struct FieldLanes {
    /// Bit i: lane i's bounding sphere may reach the ground.
    pub near: u32,
    /// Bit i: the ground under lane i's bounding sphere is level, at
    /// `height[i]`: there the plane's collision is exact.
    pub level: u32,
    /// Per lane, the level ground's height, or elsewhere an upper bound of
    /// the field under the geom (m).
    pub height: [f64; MAX_LANES],
    /// Bit i: the ground under lane i's robot lies on a tilted plane (its
    /// [`RobotBounds`]'s), where the plane's collision is exact too; set
    /// whether or not the lane is near.
    pub planar: u32,
}

impl FieldLanes {
    /// Every lane near, none known level or planar.
    pub fn all() -> Self {
        Self {
            near: u32::MAX,
            level: 0,
            height: [0.0; MAX_LANES],
            planar: 0,
        }
    }
}

/// The lanes where a geom may touch a height field, given the bounds of
/// the field under each lane's whole robot ([`robot_bounds`]): a geom above
/// the robot's top is clear without a look at the field under the geom
/// itself, and where the field under the whole robot is level or planar,
/// so is it under each geom (its samples are among the robot's). With
/// `kept` (the geom's [`GeomTop`]), a lane whose geom is above the bound
/// kept for it is clear without a look at the field either.
#[inline(always)]
pub fn lanes_near_field<T: Real>(
    geom: &Geom,
    body: &Xform<T>,
    field: &HeightField,
    robot: &RobotBounds<T>,
    kept: Option<&mut GeomTop<T>>,
) -> FieldLanes {
    let centre = body.rot.mul_vec(V3::splat_from(geom.pos)) + body.pos;
    // Packed: the lanes where the geom reaches below the robot's top, and
    // on planar ground those where it reaches the plane (its centre no
    // further above it, along its normal, than the geom reaches).
    let bound = T::from_f64(geom.bound);
    let under_top = lane_bits::<T>(centre.0[2] - bound - robot.top_packed);
    let near_plane = if robot.planar & under_top != 0 {
        let above = (centre.0[2] - robot.plane_under(centre)) * robot.normal.0[2];
        lane_bits::<T>(above - bound)
    } else {
        0
    };
    let mut lanes = FieldLanes {
        near: under_top & (robot.level | (robot.planar & near_plane)),
        level: under_top & robot.level,
        height: robot.top,
        planar: under_top & robot.planar,
    };
    // Elsewhere each lane looks at the field under its geom, unless the
    // geom is above the bound it keeps.
    let mut rest = under_top & !robot.level & !robot.planar;
    if let (Some(kept), true) = (kept, rest != 0) {
        let reach = kept.may_reach(geom, centre, field, rest);
        // Clear lanes keep the bound they are above, as their plane (see
        // `FieldLanes::height`).
        for i in (0..T::LANES).filter(|&i| rest & !reach & (1 << i) != 0) {
            lanes.height[i] = kept.top.lane(i).to_f64();
        }
        rest &= reach;
    }
    for i in (0..T::LANES).filter(|&i| rest & (1 << i) != 0) {
        let bottom = centre.0[2].lane(i).to_f64() - geom.bound;
        let (x, y) = (centre.0[0].lane(i).to_f64(), centre.0[1].lane(i).to_f64());
        let (top, low) = field.bounds_near(x, y, geom.bound);
        lanes.height[i] = top;
        if bottom <= top {
            lanes.near |= 1 << i;
        }
        if top == low {
            lanes.level |= 1 << i;
        }
    }
    lanes
}

/// Bit i: lane i of `x` is at most zero.
#[inline(always)]
fn lane_bits<T: Real>(x: T) -> u32 {
    let mut bits = 0;
    for i in 0..T::LANES {
        bits |= u32::from(x.lane(i) <= T::Scalar::ZERO) << i;
    }
    bits
}

/// Per lane, bounds of the field under a disc of `reach` around a robot's
/// root body: under every geom of a robot whose geoms all lie within
/// `reach` of its root ([`reach_from_root`]).
#[derive(Clone, Copy, Debug)]
pub struct RobotBounds<T> {
    /// An upper bound of the field there (m).
    pub top: [f64; MAX_LANES],
    /// The same, packed.
    pub top_packed: T,
    /// Bit i: the field under lane i's robot is level, at `top[i]` (on a
    /// platform, a flat tile, flat ground).
    pub level: u32,
    /// Bit i: the field under lane i's robot, not level, lies on one
    /// plane (a ramp, a slope): the one below.
    pub planar: u32,
    /// Packed, per lane: that plane where planar, else the level one at
    /// `top`; its upward unit normal, its slope, and its point under the
    /// root body (near every geom: `f32` keeps its precision there).
    pub normal: V3<T>,
    pub slope: [T; 2],
    pub anchor: V3<T>,
}

impl<T: Real> RobotBounds<T> {
    /// No bound: every geom is looked at on its own.
    pub fn none() -> Self {
        Self {
            top: [f64::INFINITY; MAX_LANES],
            top_packed: T::from_f64(f64::INFINITY),
            level: 0,
            planar: 0,
            normal: V3::splat_from([0.0, 0.0, 1.0]),
            slope: [T::zero(); 2],
            anchor: V3::zero(),
        }
    }

    /// The height of each lane's plane under `p` (m).
    #[inline(always)]
    fn plane_under(&self, p: V3<T>) -> T {
        let a = &self.anchor.0;
        self.slope[1].mul_add(p.0[1] - a[1], self.slope[0].mul_add(p.0[0] - a[0], a[2]))
    }
}

/// [`RobotBounds`] of each lane's robot, its root body at `root`.
pub fn robot_bounds<T: Real>(field: &HeightField, root: &Xform<T>, reach: f64) -> RobotBounds<T> {
    let mut bounds = RobotBounds::none();
    for i in 0..T::LANES {
        let at = [0, 1].map(|k| root.pos.0[k].lane(i).to_f64());
        set_robot_bounds(&mut bounds, i, field, at, reach);
    }
    bounds
}

/// Lane i of [`RobotBounds`], its root at (x, y) = `at`.
fn set_robot_bounds<T: Real>(
    bounds: &mut RobotBounds<T>,
    i: usize,
    field: &HeightField,
    at: [f64; 2],
    reach: f64,
) {
    let [x, y] = at;
    let (top, low, plane) = if reach > field.spacing() {
        field.bounds_and_plane_near(x, y, reach)
    } else {
        let (top, low) = field.bounds_near(x, y, reach);
        (top, low, field.planar_near(x, y, reach))
    };
    let bit = 1 << i;
    bounds.top[i] = top;
    bounds.top_packed.set_lane(i, T::Scalar::of(top));
    bounds.level &= !bit;
    bounds.planar &= !bit;
    let (mut normal, mut slope, mut z) = ([0.0, 0.0, 1.0], [0.0; 2], top);
    if top == low {
        bounds.level |= bit;
    } else if let Some(plane) = plane {
        bounds.planar |= bit;
        (normal, slope, z) = (plane.normal, plane.slope, plane.at(x, y));
    }
    for k in 0..3 {
        bounds.normal.0[k].set_lane(i, T::Scalar::of(normal[k]));
    }
    for k in 0..2 {
        bounds.slope[k].set_lane(i, T::Scalar::of(slope[k]));
        bounds.anchor.0[k].set_lane(i, T::Scalar::of(at[k]));
    }
    bounds.anchor.0[2].set_lane(i, T::Scalar::of(z));
}

/// How far (m) a robot's root may move before its [`GroundCache`] looks
/// at the field again.
pub const GROUND_SLACK: f64 = 0.1;

/// [`RobotBounds`] kept from substep to substep. Found over a disc
/// [`GROUND_SLACK`] wider than the robot's reach, each lane's bounds hold
/// (an upper bound, and level or planar ground, over a disc that holds
/// the robot's) until its root moves that far from where they were found:
/// a robot walking at 1 m/s looks at the field every fifth policy step,
/// not every substep.
#[derive(Clone, Debug)]
pub struct GroundCache<T> {
    bounds: RobotBounds<T>,
    /// Each lane's root (x, y) where its bounds were found (NaN: nowhere yet).
    at: [T; 2],
    /// Lanes looked at so far.
    lookups: usize,
}

impl<T: Real> Default for GroundCache<T> {
    fn default() -> Self {
        Self {
            bounds: RobotBounds::none(),
            at: [T::from_f64(f64::NAN); 2],
            lookups: 0,
        }
    }
}

impl<T: Real> GroundCache<T> {
    /// The bounds of each lane's robot, its root body at `root`: found
    /// again in the lanes whose root has moved [`GROUND_SLACK`] or more.
    pub fn bounds(&mut self, field: &HeightField, root: &Xform<T>, reach: f64) -> &RobotBounds<T> {
        let (dx, dy) = (root.pos.0[0] - self.at[0], root.pos.0[1] - self.at[1]);
        let slack = T::from_f64(GROUND_SLACK * GROUND_SLACK);
        // NaN (no bounds yet) counts as moved.
        let stale = !lane_bits::<T>(dx.mul_add(dx, dy * dy) - slack) & lanes_mask::<T>();
        for i in (0..T::LANES).filter(|&i| stale & (1 << i) != 0) {
            let at = [0, 1].map(|k| root.pos.0[k].lane(i).to_f64());
            set_robot_bounds(&mut self.bounds, i, field, at, reach + GROUND_SLACK);
            self.lookups += 1;
            for (k, &a) in at.iter().enumerate() {
                self.at[k].set_lane(i, T::Scalar::of(a));
            }
        }
        &self.bounds
    }

    /// How many times a lane's bounds were found.
    pub fn lookups(&self) -> usize {
        self.lookups
    }
}

/// How far (m) a geom may move across the ground before its [`GeomTop`]
/// looks at the field again.
pub const GEOM_SLACK: f64 = 0.03;

/// Per lane, an upper bound of the field under a disc [`GEOM_SLACK`] wider
/// than one geom's bounding sphere, kept from substep to substep while the
/// geom stays within (nine tenths of) the slack of where it was found. On
/// uneven ground most geoms are below the robot's top and above their own
/// ground (on the training grid 14 of the 19 a Go2's robot bounds leave
/// per world and substep): this clears them with one packed comparison,
/// where the exact bounds under each looked at its samples.
#[derive(Clone, Debug)]
pub struct GeomTop<T> {
    top: T,
    /// Each lane's geom centre (x, y) where `top` was found (NaN: nowhere yet).
    at: [T; 2],
    /// Lanes looked at so far.
    lookups: usize,
}

impl<T: Real> Default for GeomTop<T> {
    fn default() -> Self {
        Self {
            top: T::from_f64(f64::INFINITY),
            at: [T::from_f64(f64::NAN); 2],
            lookups: 0,
        }
    }
}

impl<T: Real> GeomTop<T> {
    /// Of `lanes`, those where the geom centred at `centre` may reach below
    /// its kept bound, the bound found again where the geom has moved.
    #[inline(always)]
    fn may_reach(&mut self, geom: &Geom, centre: V3<T>, field: &HeightField, lanes: u32) -> u32 {
        let (dx, dy) = (centre.0[0] - self.at[0], centre.0[1] - self.at[1]);
        // The kept disc holds the geom's while it has moved less than the
        // slack; nine tenths of it leaves the scalar's rounding a margin.
        let fresh = T::from_f64((0.9 * GEOM_SLACK) * (0.9 * GEOM_SLACK));
        // NaN (nothing kept yet) counts as moved.
        let stale = !lane_bits::<T>(dx.mul_add(dx, dy * dy) - fresh) & lanes;
        for i in (0..T::LANES).filter(|&i| stale & (1 << i) != 0) {
            let at = [0, 1].map(|k| centre.0[k].lane(i).to_f64());
            let (top, _) = field.bounds_near(at[0], at[1], geom.bound + GEOM_SLACK);
            self.top.set_lane(i, T::Scalar::of(top));
            self.lookups += 1;
            for (k, &a) in at.iter().enumerate() {
                self.at[k].set_lane(i, T::Scalar::of(a));
            }
        }
        // Clear only a millimetre above the bound, past any rounding of the
        // scalar, so that every lane the exact bounds keep is kept.
        let margin = T::from_f64(geom.bound + 1e-3);
        lanes & lane_bits::<T>(centre.0[2] - margin - self.top)
    }

    /// How many times a lane's bound was found.
    pub fn lookups(&self) -> usize {
        self.lookups
    }
}

/// A bit for every lane of `T`.
fn lanes_mask<T: Real>() -> u32 {
    u32::MAX >> (32 - T::LANES)
}

/// How far from the root body's origin any point of any geom can be, in
/// any pose (m): along each chain, the joints' offsets (a revolute joint
/// keeps its child's origin where its placement puts it), a prismatic
/// joint's travel, then the geom's offset and bound. Infinite with a
/// prismatic joint that has no limits.
pub fn reach_from_root(model: &Model, geoms: &[Geom]) -> f64 {
    let mut reach = vec![0.0f64; model.bodies.len()];
    for (b, body) in model.bodies.iter().enumerate() {
        if let (Some(parent), Some(joint)) = (body.parent, &body.joint) {
            let travel = match joint.kind {
                gait_model::JointKind::Prismatic => {
                    let l = &joint.limits;
                    l.lower.abs().max(l.upper.abs())
                }
                _ => 0.0,
            };
            reach[b] = reach[parent] + joint.placement.translation.length() + travel;
        }
    }
    geoms
        .iter()
        .map(|g| reach[g.body] + V3(g.pos).dot(V3(g.pos)).sqrt() + g.bound)
        .fold(0.0, f64::max)
}

/// Slots for a geom's contacts with height-field ridges (after its own):
/// the ends of the two deepest stretches of ridge inside it.
pub const RIDGE_SLOTS: usize = 4;

/// The number of contact slots a shape has: its own (sphere 1, capsule
/// 2, box and cylinder 4), then, but for a sphere, [`RIDGE_SLOTS`]
/// (never active on a plane).
pub fn slots_of(shape: &Shape) -> usize {
    own_slots(shape)
        + match shape {
            Shape::Sphere { .. } => 0,
            _ => RIDGE_SLOTS,
        }
}

fn own_slots(shape: &Shape) -> usize {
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
    /// The ground's normal there (set on a height field; +z on a plane).
    pub normal: V3<T>,
}

/// Writes the candidates of `geom` (world pose `g`) into `out[..slots_of]`.
/// Contacts need `dist < 0` (MuJoCo with zero margin and gap).
pub fn candidates<T: Real>(geom: &Geom, g: &Xform<T>, terrain: &Terrain, out: &mut [Candidate<T>]) {
    match terrain {
        // The ridge slots (after the shape's own) stay as built, inactive:
        // a plane has no ridges.
        Terrain::Plane { height } => plane_candidates(geom, g, &Level(T::from_f64(*height)), out),
        Terrain::HeightField(field) => field_candidates(
            geom,
            g,
            field,
            &FieldLanes::all(),
            &RobotBounds::none(),
            out,
        ),
    }
}

/// The ground's plane under a geom in every lane, for the plane's code
/// ([`plane_candidates`]): level, or tilted (a slope).
trait LanePlane<T: Real> {
    /// A point's signed distance above the plane.
    fn dist(&self, p: V3<T>) -> T;
    /// A vector's component along the plane's upward normal.
    fn along(&self, v: V3<T>) -> T;
    /// `p` moved `t` down the normal.
    fn below(&self, p: V3<T>, t: T) -> V3<T>;
    /// The upward unit normal.
    fn normal(&self) -> V3<T>;
}

/// The plane z = h (per lane): distances are heights.
struct Level<T>(T);

impl<T: Real> LanePlane<T> for Level<T> {
    #[inline(always)]
    fn dist(&self, p: V3<T>) -> T {
        p.0[2] - self.0
    }
    #[inline(always)]
    fn along(&self, v: V3<T>) -> T {
        v.0[2]
    }
    #[inline(always)]
    fn below(&self, mut p: V3<T>, t: T) -> V3<T> {
        p.0[2] -= t;
        p
    }
    #[inline(always)]
    fn normal(&self) -> V3<T> {
        V3::splat_from([0.0, 0.0, 1.0])
    }
}

/// A plane through `anchor` with upward unit `normal` (per lane). The
/// anchor lies near the geom, so that in `f32` a distance is no less
/// precise far from the world's origin than on level ground. Where the
/// normal is +z this gives [`Level`]'s numbers bit for bit.
struct Tilted<T> {
    normal: V3<T>,
    anchor: V3<T>,
}

impl<T: Real> LanePlane<T> for Tilted<T> {
    #[inline(always)]
    fn dist(&self, p: V3<T>) -> T {
        self.normal.dot(p - self.anchor)
    }
    #[inline(always)]
    fn along(&self, v: V3<T>) -> T {
        self.normal.dot(v)
    }
    #[inline(always)]
    fn below(&self, p: V3<T>, t: T) -> V3<T> {
        p - self.normal.scale(t)
    }
    #[inline(always)]
    fn normal(&self) -> V3<T> {
        self.normal
    }
}

/// The candidates of `geom` (world pose `g`) against a plane in each
/// lane, in its own slots: MuJoCo's plane collisions, in the plane's frame.
fn plane_candidates<T: Real>(
    geom: &Geom,
    g: &Xform<T>,
    plane: &impl LanePlane<T>,
    out: &mut [Candidate<T>],
) {
    let half = T::from_f64(0.5);
    let normal = plane.normal();
    // A point's distance is its height over the plane, and the contact
    // point sits dist/2 below the geom's deepest point.
    let at = |deepest: V3<T>, dist: T| -> Candidate<T> {
        Candidate {
            pos: plane.below(deepest, dist * half),
            dist,
            active: dist.negative_mask(),
            normal,
        }
    };
    let axis = |k: usize| V3([g.rot.0[0][k], g.rot.0[1][k], g.rot.0[2][k]]);
    match geom.shape {
        Shape::Sphere { radius } => {
            let r = T::from_f64(radius);
            let c = g.pos;
            let dist = plane.dist(c) - r;
            out[0] = at(plane.below(c, r), dist);
        }
        Shape::Capsule { radius, length } => {
            let r = T::from_f64(radius);
            let a = axis(2).scale(T::from_f64(length * 0.5));
            for (k, end) in [g.pos + a, g.pos - a].into_iter().enumerate() {
                let dist = plane.dist(end) - r;
                out[k] = at(plane.below(end, r), dist);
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
                    normal,
                };
            }
            let four = T::from_f64(4.0);
            let one = T::from_f64(1.0);
            let centre = plane.dist(g.pos);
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
                let ldist = plane.along(c);
                let dist = centre + ldist;
                // Skip the upper half (ldist > 0) and non-penetrating corners.
                let take = dist.negative_mask()
                    * ldist.negative_mask()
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
            let flip = one - T::from_f64(2.0) * (-plane.along(a)).negative_mask();
            a = a.scale(flip);
            let pa = plane.along(a);
            let dist0 = plane.dist(g.pos);
            // vec = pa·a − n, orthogonal to a, scaled to r (fallback: geom x).
            let vec = plane.below(a.scale(pa), one);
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
            let pv = plane.along(vec);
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

/// [`candidates`] on a height field, for the lanes `lanes` finds near:
/// where the ground is level or planar, the plane's code for all of them
/// at once; elsewhere lane by lane, as each world stands on its own cells.
/// Lanes not near get inactive slots unsearched.
pub fn field_candidates<T: Real>(
    geom: &Geom,
    g: &Xform<T>,
    field: &HeightField,
    lanes: &FieldLanes,
    robot: &RobotBounds<T>,
    out: &mut [Candidate<T>],
) {
    let n = slots_of(&geom.shape);
    let own = own_slots(&geom.shape);
    let zero = Candidate {
        pos: V3::zero(),
        dist: T::zero(),
        active: T::zero(),
        normal: V3::zero(),
    };
    // Every lane against a plane: exact where the ground is level or
    // planar, inactive where the geom is clear of the field's bound (a
    // level plane there), and rewritten below in the other lanes.
    if lanes.near & lanes.planar != 0 {
        plane_candidates(geom, g, &tilted_planes(g, lanes, robot), &mut out[..own]);
        out[own..n].fill(zero);
    } else if lanes.near & lanes.level != 0 {
        let mut h = T::zero();
        for (i, &height) in lanes.height.iter().enumerate().take(T::LANES) {
            h.set_lane(i, T::Scalar::of(height));
        }
        plane_candidates(geom, g, &Level(h), &mut out[..own]);
        out[own..n].fill(zero);
    } else {
        out[..n].fill(zero);
    }
    let mut lane_out = [Candidate::<f64>::default(); 4 + RIDGE_SLOTS];
    let scalar = lanes.near & !lanes.level & !lanes.planar;
    for i in (0..T::LANES).filter(|&i| scalar & (1 << i) != 0) {
        let pose = Xform {
            rot: M3(g.rot.0.map(|row| row.map(|x| x.lane(i).to_f64()))),
            pos: V3(g.pos.0.map(|x| x.lane(i).to_f64())),
        };
        lane_candidates(geom, &pose, field, &mut lane_out[..n]);
        for (slot, c) in out.iter_mut().zip(&lane_out[..n]) {
            let set = |x: &mut T, v: f64| x.set_lane(i, T::Scalar::of(v));
            for k in 0..3 {
                set(&mut slot.pos.0[k], c.pos.0[k]);
                set(&mut slot.normal.0[k], c.normal.0[k]);
            }
            set(&mut slot.dist, c.dist);
            set(&mut slot.active, c.active);
        }
    }
}

/// Each lane's plane for a geom at `g`, anchored under the geom's centre:
/// the robot's where its ground is planar; elsewhere level at
/// `lanes.height` (the level ground, or a bound the geom is above where it
/// is not near: no contact there).
fn tilted_planes<T: Real>(g: &Xform<T>, lanes: &FieldLanes, robot: &RobotBounds<T>) -> Tilted<T> {
    let mut planes = Tilted {
        normal: robot.normal,
        anchor: V3([g.pos.0[0], g.pos.0[1], robot.plane_under(g.pos)]),
    };
    let not_planar = !robot.planar & lanes_mask::<T>();
    for i in (0..T::LANES).filter(|&i| not_planar & (1 << i) != 0) {
        planes.anchor.0[2].set_lane(i, T::Scalar::of(lanes.height[i]));
    }
    planes
}

/// One world's candidates on a height field: the shape's own, then its
/// ridge contacts.
fn lane_candidates(geom: &Geom, g: &Xform<f64>, field: &HeightField, out: &mut [Candidate<f64>]) {
    let own = own_slots(&geom.shape);
    own_candidates(geom, g, field, &mut out[..own]);
    if out.len() > own {
        ridge_candidates(geom, g, field, &mut out[own..]);
    }
}

/// The signed distance of a point `q` (in the geom's frame) from the
/// shape's surface (negative inside; exact inside, where it is used) and
/// the outward normal of the nearest surface (geom frame).
fn inside(shape: &Shape, q: [f64; 3]) -> (f64, [f64; 3]) {
    // The distance of `w` from the centre (or the axis), less `radius`,
    // and its direction (`fallback` at the centre).
    let radial = |w: [f64; 3], radius: f64, fallback: [f64; 3]| {
        let l = V3(w).dot(V3(w)).sqrt();
        let n = if l > 1e-12 {
            w.map(|x| x / l)
        } else {
            fallback
        };
        (l - radius, n)
    };
    match *shape {
        Shape::Sphere { radius } => radial(q, radius, [0.0, 0.0, 1.0]),
        Shape::Capsule { radius, length } => {
            let t = q[2].clamp(-0.5 * length, 0.5 * length);
            radial([q[0], q[1], q[2] - t], radius, [1.0, 0.0, 0.0])
        }
        Shape::Box { size } => {
            let e = [0.5 * size.x, 0.5 * size.y, 0.5 * size.z];
            let mut best = (f64::MIN, [0.0; 3]);
            for k in 0..3 {
                let d = q[k].abs() - e[k];
                if d > best.0 {
                    let mut n = [0.0; 3];
                    n[k] = if q[k] < 0.0 { -1.0 } else { 1.0 };
                    best = (d, n);
                }
            }
            best
        }
        Shape::Cylinder { radius, length } => {
            let (dr, n) = radial([q[0], q[1], 0.0], radius, [1.0, 0.0, 0.0]);
            let dz = q[2].abs() - 0.5 * length;
            if dr > dz {
                (dr, n)
            } else {
                (dz, [0.0, 0.0, if q[2] < 0.0 { -1.0 } else { 1.0 }])
            }
        }
    }
}

/// Contacts with the field's ridges (stair and obstacle edges, bumps): a
/// ridge is a straight edge between two triangles that fold down, and
/// where it cuts into a geom (a thigh across a stair edge) none of the
/// geom's own points need be near the ground. Each ridge edge near the
/// geom is searched for its deepest point inside it (the signed distance
/// is convex along a segment: a ternary search), then for the stretch
/// around it within 90 % of that depth, whose two ends are contacts
/// (a ridge under a flat face is a line contact: one point there would
/// let the geom roll about the ridge), normal against the face the
/// deepest point is under. The two deepest stretches are kept. This is
/// the part of MuJoCo's prism collision that points against the ground's
/// plane miss.
fn ridge_candidates(geom: &Geom, g: &Xform<f64>, field: &HeightField, out: &mut [Candidate<f64>]) {
    out.iter_mut().for_each(|c| *c = Candidate::default());
    // A world point in the geom's frame.
    let local = |p: [f64; 3]| g.rot.tmul_vec(V3(p) - g.pos).0;
    // (depth at the deepest point, the stretch's two ends, the face's
    // outward normal in the geom's frame), deepest first.
    type Stretch = (f64, [[f64; 3]; 2], [f64; 3]);
    let mut deepest: [Stretch; RIDGE_SLOTS / 2] = [(0.0, [[0.0; 3]; 2], [0.0; 3]); RIDGE_SLOTS / 2];
    let half = half_extents(&geom.shape);
    let floor = g.pos.0[2] - geom.bound;
    field.ridges_near(g.pos.0[0], g.pos.0[1], geom.bound, |a, b| {
        // An edge below the bounding sphere's lowest point stays out of it
        // (on stairs, the lower steps' edges: one comparison each).
        // (Two comparisons, not `f64::max`: the heights are finite, and
        // its NaN handling was a tenth of `ridges_near`'s time.)
        if a[2] < floor && b[2] < floor {
            return;
        }
        // An edge that stays out of the geom's bounding sphere cannot cut
        // into it (most ridges under a geom: the search below is costly).
        // In the world frame: no rotation for the edges it rules out.
        let (wa, ab) = (V3(a) - g.pos, V3(b) - V3(a));
        let ab2 = ab.dot(ab);
        let s = if ab2 > 0.0 {
            (-wa.dot(ab) / ab2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let near = wa + ab.scale(s);
        if near.dot(near) > geom.bound * geom.bound {
            return;
        }
        let (la, lb) = (local(a), local(b));
        let at = |t: f64| [0, 1, 2].map(|k| la[k] + t * (lb[k] - la[k]));
        let depth = |t: f64| inside(&geom.shape, at(t)).0;
        // Where the depth is level along the edge (a ridge under a flat
        // face), the point nearest the geom's centre: a face's middle, not
        // the rim where a side face ties with it.
        let biased = |t: f64| {
            let q = at(t);
            depth(t) + 1e-4 * (q[0] * q[0] + q[1] * q[1] + q[2] * q[2])
        };
        // The depth is convex along the edge: an edge that misses the
        // shape's box (the shape itself for a box) has no point inside.
        if !segment_meets_box(la, lb, half) {
            return;
        }
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..32 {
            let (m1, m2) = (lo + (hi - lo) / 3.0, hi - (hi - lo) / 3.0);
            if biased(m1) <= biased(m2) {
                hi = m2;
            } else {
                lo = m1;
            }
        }
        let t = 0.5 * (lo + hi);
        let d = depth(t);
        if d >= 0.0 {
            return;
        }
        if let Shape::Capsule { length, .. } = geom.shape {
            // A capsule's end spheres meet the ground exactly already.
            if at(t)[2].abs() >= 0.5 * length {
                return;
            }
        }
        // The stretch's ends: the depth is convex, so it falls towards t
        // on either side; bisect for where it reaches 90 % of d.
        let end = |mut inner: f64, mut outer: f64| {
            if depth(outer) <= 0.9 * d {
                return outer;
            }
            for _ in 0..32 {
                let m = 0.5 * (inner + outer);
                if depth(m) <= 0.9 * d {
                    inner = m;
                } else {
                    outer = m;
                }
            }
            inner
        };
        let ends = [end(t, 0.0), end(t, 1.0)].map(|s| [0, 1, 2].map(|k| a[k] + s * (b[k] - a[k])));
        let n_local = inside(&geom.shape, at(t)).1;
        if let Some(i) = deepest.iter().position(|(dd, _, _)| d < *dd) {
            deepest.copy_within(i..RIDGE_SLOTS / 2 - 1, i + 1);
            deepest[i] = (d, ends, n_local);
        }
    });
    // The geom is pushed away from the ridge: against its face's outward normal.
    for (pair, &(d, ends, n_local)) in out.chunks_mut(2).zip(&deepest) {
        if d >= 0.0 {
            continue;
        }
        let normal = -g.rot.mul_vec(V3(n_local));
        for (slot, p) in pair.iter_mut().zip(ends) {
            let dist = inside(&geom.shape, local(p)).0.min(0.9 * d);
            *slot = Candidate {
                // Halfway between the ridge point and the geom's face.
                pos: V3(p) + normal.scale(0.5 * dist),
                dist,
                active: 1.0,
                normal,
            };
        }
    }
}

/// The half sizes of the box about a shape's origin (its frame) that holds it.
fn half_extents(shape: &Shape) -> [f64; 3] {
    match *shape {
        Shape::Sphere { radius } => [radius; 3],
        Shape::Capsule { radius, length } => [radius, radius, radius + 0.5 * length],
        Shape::Box { size } => [0.5 * size.x, 0.5 * size.y, 0.5 * size.z],
        Shape::Cylinder { radius, length } => [radius, radius, 0.5 * length],
    }
}

/// Whether the segment from `a` to `b` meets the box of half sizes `half`
/// centred at the origin (the slab test).
fn segment_meets_box(a: [f64; 3], b: [f64; 3], half: [f64; 3]) -> bool {
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for k in 0..3 {
        let d = b[k] - a[k];
        if d.abs() < 1e-300 {
            if a[k].abs() > half[k] {
                return false;
            }
            continue;
        }
        let (mut near, mut far) = ((-half[k] - a[k]) / d, (half[k] - a[k]) / d);
        if near > far {
            std::mem::swap(&mut near, &mut far);
        }
        t0 = t0.max(near);
        t1 = t1.min(far);
        if t0 > t1 {
            return false;
        }
    }
    true
}

/// One world's own candidates on a height field.
fn own_candidates(geom: &Geom, g: &Xform<f64>, field: &HeightField, out: &mut [Candidate<f64>]) {
    let sphere = |centre: V3<f64>, radius: f64| {
        let near = field.nearest(centre.0, radius);
        let normal = V3(near.normal);
        let dist = near.distance - radius;
        // Halfway between the surface point and the sphere's deepest point.
        Candidate {
            pos: V3(near.point) + normal.scale(0.5 * dist),
            dist,
            active: if dist < 0.0 { 1.0 } else { 0.0 },
            normal,
        }
    };
    let axis = |k: usize| V3([g.rot.0[0][k], g.rot.0[1][k], g.rot.0[2][k]]);
    match geom.shape {
        Shape::Sphere { radius } => out[0] = sphere(g.pos, radius),
        Shape::Capsule { radius, length } => {
            let a = axis(2).scale(length * 0.5);
            out[0] = sphere(g.pos + a, radius);
            out[1] = sphere(g.pos - a, radius);
        }
        Shape::Box { size } => {
            // As on the plane, the first four corners below the centre (along
            // the local normal) that penetrate, each against the tangent
            // plane under it.
            out.iter_mut().for_each(|c| *c = Candidate::default());
            let half = [size.x * 0.5, size.y * 0.5, size.z * 0.5];
            let mut count = 0;
            for corner in 0..8 {
                let s = |bit: usize, k: usize| if corner & bit != 0 { half[k] } else { -half[k] };
                let c = g.rot.mul_vec(V3([s(1, 0), s(2, 1), s(4, 2)]));
                let p = g.pos + c;
                let (h, n) = field.height_and_normal(p.0[0], p.0[1]);
                let normal = V3(n);
                let dist = (p.0[2] - h) * n[2];
                if dist < 0.0 && c.dot(normal) < 0.0 && count < 4 {
                    out[count] = Candidate {
                        pos: p - normal.scale(0.5 * dist),
                        dist,
                        active: 1.0,
                        normal,
                    };
                    count += 1;
                }
            }
        }
        Shape::Cylinder { radius, length } => {
            // MuJoCo's plane–cylinder points against the tangent plane under the centre.
            let (h, n) = field.height_and_normal(g.pos.0[0], g.pos.0[1]);
            let normal = V3(n);
            let dist0 = (g.pos.0[2] - h) * n[2];
            let mut a = axis(2);
            if a.dot(normal) > 0.0 {
                a = -a;
            }
            let pa = a.dot(normal);
            let mut vec = a.scale(pa) - normal;
            let len = vec.dot(vec).sqrt();
            vec = if len < 1e-15 {
                axis(0).scale(radius)
            } else {
                vec.scale(radius / len)
            };
            let pv = vec.dot(normal);
            let big_a = a.scale(length * 0.5);
            let pa = pa * length * 0.5;
            let at = |p: V3<f64>, dist: f64, on: bool| Candidate {
                pos: p - normal.scale(0.5 * dist),
                dist,
                active: if on && dist < 0.0 { 1.0 } else { 0.0 },
                normal,
            };
            let d1 = dist0 + pa + pv;
            let any = d1 < 0.0;
            out[0] = at(g.pos + vec + big_a, d1, true);
            out[1] = at(g.pos + vec - big_a, dist0 - pa + pv, any);
            let w = vec.cross(big_a);
            let wl = w.dot(w).sqrt();
            let w = if wl < 1e-15 {
                w
            } else {
                w.scale(radius * 3.0_f64.sqrt() * 0.5 / wl)
            };
            let base = g.pos + big_a - vec.scale(0.5);
            let d3 = dist0 + pa - pv * 0.5;
            out[2] = at(base + w, d3, any);
            out[3] = at(base - w, d3, any);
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
