//! Ground contacts of each primitive against hand-derived positions and
//! depths (MuJoCo's conventions: the contact point halfway between the
//! surfaces, at most four points for a box or a cylinder).

use gait_model::{Pose, Shape};
use gait_sim::collision::{
    bounding_radius, candidates, clear_of_ground, geom_pose, slots_of, Candidate, Geom, Terrain,
};
use gait_sim::spatial::{Xform, M3, V3};
use glam::{DMat3, DVec3};

fn geom(shape: Shape) -> Geom {
    Geom {
        body: 0,
        rot: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        pos: [0.0; 3],
        shape,
        first_slot: 0,
        bound: bounding_radius(&shape),
    }
}

/// Lane `i` of a packed body at rotation `rot` and position `p`, both
/// through f32 first, and the same pose in f64: so that the packed and the
/// lane-by-lane paths see the same pose.
fn set_lane_pose(body: &mut Xform<gait_sim::F32x8>, i: usize, rot: DMat3, p: DVec3) -> Xform<f64> {
    use gait_sim::Real;
    let f = |v: f64| v as f32 as f64;
    let rot = DMat3::from_cols_array(&rot.to_cols_array().map(f));
    let p = [f(p.x), f(p.y), f(p.z)];
    for (k, &v) in p.iter().enumerate() {
        body.pos.0[k].set_lane(i, v as f32);
    }
    for r in 0..3 {
        for c in 0..3 {
            body.rot.0[r][c].set_lane(i, rot.col(c)[r] as f32);
        }
    }
    Xform {
        rot: M3([0, 1, 2].map(|r| [0, 1, 2].map(|c| rot.col(c)[r]))),
        pos: V3(p),
    }
}

fn contacts(shape: Shape, pose: Pose) -> Vec<Candidate<f64>> {
    let g = geom(shape);
    let r = pose.rotation;
    let body = Xform {
        rot: M3([
            [r.x_axis.x, r.y_axis.x, r.z_axis.x],
            [r.x_axis.y, r.y_axis.y, r.z_axis.y],
            [r.x_axis.z, r.y_axis.z, r.z_axis.z],
        ]),
        pos: V3(pose.translation.to_array()),
    };
    let world = geom_pose(&g, &body);
    let mut out = vec![Candidate::default(); slots_of(&shape)];
    candidates(&g, &world, &Terrain::Plane { height: 0.0 }, &mut out);
    out.into_iter().filter(|c| c.active == 1.0).collect()
}

fn at(x: f64, y: f64, z: f64) -> Pose {
    Pose::new(DMat3::IDENTITY, DVec3::new(x, y, z))
}

fn close(a: &V3<f64>, b: [f64; 3]) -> bool {
    (0..3).all(|k| (a.0[k] - b[k]).abs() < 1e-12)
}

#[test]
fn a_sphere_touches_at_its_lowest_point() {
    let c = contacts(Shape::Sphere { radius: 0.1 }, at(0.3, -0.2, 0.09));
    assert_eq!(c.len(), 1);
    assert!((c[0].dist + 0.01).abs() < 1e-12);
    // Halfway between the sphere's lowest point (z = −0.01) and the plane.
    assert!(close(&c[0].pos, [0.3, -0.2, -0.005]));
    assert!(contacts(Shape::Sphere { radius: 0.1 }, at(0.0, 0.0, 0.1001)).is_empty());
}

#[test]
fn a_lying_capsule_touches_at_both_ends() {
    // Axis along x after a quarter turn about y; ends at x = ±0.2.
    let pose = Pose::from_xyz_rpy(
        DVec3::new(0.0, 0.0, 0.045),
        DVec3::new(0.0, std::f64::consts::FRAC_PI_2, 0.0),
    );
    let c = contacts(
        Shape::Capsule {
            radius: 0.05,
            length: 0.4,
        },
        pose,
    );
    assert_eq!(c.len(), 2);
    for cand in &c {
        assert!((cand.dist + 0.005).abs() < 1e-12);
        assert!((cand.pos.0[0].abs() - 0.2).abs() < 1e-12);
        assert!((cand.pos.0[2] + 0.0025).abs() < 1e-12);
    }
}

#[test]
fn a_box_resting_flat_touches_at_its_four_bottom_corners() {
    let c = contacts(
        Shape::Box {
            size: DVec3::new(0.4, 0.2, 0.1),
        },
        at(1.0, 0.0, 0.049),
    );
    assert_eq!(c.len(), 4);
    let mut corners: Vec<(f64, f64)> = c.iter().map(|k| (k.pos.0[0], k.pos.0[1])).collect();
    corners.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let want = [(0.8, -0.1), (0.8, 0.1), (1.2, -0.1), (1.2, 0.1)];
    for (g, w) in corners.iter().zip(want) {
        assert!(
            (g.0 - w.0).abs() < 1e-12 && (g.1 - w.1).abs() < 1e-12,
            "{corners:?}"
        );
    }
    assert!(c
        .iter()
        .all(|k| (k.dist + 0.001).abs() < 1e-12 && (k.pos.0[2] + 0.0005).abs() < 1e-12));
    // Tilted about x so that one long edge is lowest: two corners touch.
    let tilted = Pose::from_xyz_rpy(DVec3::new(0.0, 0.0, 0.08), DVec3::new(0.5, 0.0, 0.0));
    let c = contacts(
        Shape::Box {
            size: DVec3::new(0.4, 0.2, 0.1),
        },
        tilted,
    );
    assert_eq!(c.len(), 2);
    let lowest = 0.08 - 0.1 * 0.5_f64.sin() - 0.05 * 0.5_f64.cos();
    assert!(c.iter().all(|k| (k.dist - lowest).abs() < 1e-12));
}

#[test]
fn a_standing_cylinder_touches_at_four_rim_points_and_a_lying_one_along_a_line() {
    // Upright, slightly sunk: MuJoCo's four points: one rim point, the
    // same rim point on the top cap is out of reach, two more at ±120°.
    let c = contacts(
        Shape::Cylinder {
            radius: 0.1,
            length: 0.3,
        },
        at(0.0, 0.0, 0.149),
    );
    assert_eq!(c.len(), 3, "the far-cap point is 0.3 m up");
    for k in &c {
        assert!((k.dist + 0.001).abs() < 1e-12);
        let r = (k.pos.0[0].powi(2) + k.pos.0[1].powi(2)).sqrt();
        assert!((r - 0.1).abs() < 1e-12, "rim point at radius {r}");
    }
    // Lying along x: the lowest generator line, both cap ends touch.
    let lying = Pose::from_xyz_rpy(
        DVec3::new(0.0, 0.0, 0.099),
        DVec3::new(0.0, std::f64::consts::FRAC_PI_2, 0.0),
    );
    let c = contacts(
        Shape::Cylinder {
            radius: 0.1,
            length: 0.3,
        },
        lying,
    );
    assert!(c.len() >= 2);
    let ends: Vec<f64> = c
        .iter()
        .filter(|k| (k.dist + 0.001).abs() < 1e-9)
        .map(|k| k.pos.0[0])
        .collect();
    assert!(
        ends.iter().any(|x| (x - 0.15).abs() < 1e-9)
            && ends.iter().any(|x| (x + 0.15).abs() < 1e-9),
        "{ends:?}"
    );
}

/// The broad phase never skips a geom that touches: over poses swept
/// through the ground, whenever `clear_of_ground` says so the narrow phase
/// finds nothing, and it says so once the bounding sphere is above.
#[test]
fn the_broad_phase_skips_only_geoms_clear_of_the_ground() {
    let shapes = [
        Shape::Sphere { radius: 0.02 },
        Shape::Capsule {
            radius: 0.03,
            length: 0.2,
        },
        Shape::Box {
            size: DVec3::new(0.3, 0.1, 0.05),
        },
        Shape::Cylinder {
            radius: 0.05,
            length: 0.04,
        },
    ];
    // Hand-derived radii: r; r + L/2; half the diagonal; √(r² + (L/2)²).
    let radii = [
        0.02,
        0.13,
        0.5 * (0.09f64 + 0.01 + 0.0025).sqrt(),
        (0.0025f64 + 0.0004).sqrt(),
    ];
    let terrain = Terrain::Plane { height: 0.0 };
    for (shape, r) in shapes.into_iter().zip(radii) {
        assert!((bounding_radius(&shape) - r).abs() < 1e-15);
        let mut skipped = 0;
        for k in 0..400 {
            let (a, b) = (k as f64 * 0.37, k as f64 * 0.61);
            let rot = DMat3::from_euler(glam::EulerRot::XYZ, a, b, 0.5 * a);
            let z = -0.05 + 0.3 * (k as f64 / 400.0);
            let pose = Pose::new(rot, DVec3::new(0.1, -0.2, z));
            let g = geom(shape);
            let body = Xform {
                rot: M3([
                    [rot.x_axis.x, rot.y_axis.x, rot.z_axis.x],
                    [rot.x_axis.y, rot.y_axis.y, rot.z_axis.y],
                    [rot.x_axis.z, rot.y_axis.z, rot.z_axis.z],
                ]),
                pos: V3([0.1, -0.2, z]),
            };
            let clear = clear_of_ground(&g, &body, &terrain);
            if (z - r).abs() > 1e-12 {
                assert_eq!(clear, z > r, "{shape:?} at z {z}");
            }
            if clear {
                skipped += 1;
                assert!(contacts(shape, pose).is_empty(), "{shape:?} at z {z}");
            }
        }
        assert!(skipped > 0 && skipped < 400);
    }
}

/// `reach_from_root` bounds every geom point's distance from the root over
/// the Go2's poses (each geom's far side: centre distance + bound), and is
/// not loose: some pose comes within 15 % of it (the offsets of a leg are
/// not all in line, so no pose reaches the sum).
#[test]
fn every_geom_stays_within_its_reach_from_the_root() {
    let model = gait_model::builtin::go2();
    let (geoms, _) = gait_sim::collision::compile_geoms(&model);
    let reach = gait_sim::collision::reach_from_root(&model, &geoms);
    assert!(reach.is_finite() && reach > 0.3 && reach < 1.0, "{reach}");
    let nj = model.joint_count();
    let mut seed = 0x2545_f491_4f6c_dd1d_u64;
    let mut farthest = 0.0f64;
    for _ in 0..2000 {
        let q: Vec<f64> = (0..nj)
            .map(|_| {
                seed ^= seed << 13;
                seed ^= seed >> 7;
                seed ^= seed << 17;
                std::f64::consts::PI * (2.0 * (seed >> 11) as f64 / (1u64 << 53) as f64 - 1.0)
            })
            .collect();
        let poses = model.body_poses(&Pose::IDENTITY, &q);
        for g in &geoms {
            let centre = poses[g.body].transform_point(DVec3::from_array(g.pos));
            let far = centre.length() + g.bound;
            assert!(far <= reach + 1e-12, "{far} > {reach}");
            farthest = farthest.max(far);
        }
    }
    assert!(farthest > 0.85 * reach, "{farthest} of {reach}");
}

/// On a planar slope every geom takes the plane's packed code, with the
/// slope's normal, in `f32`: it finds the contacts the per-world search
/// finds in `f64` (nearest points for spheres and capsule ends, tangent
/// planes under box corners and cylinder centres), in every shape and in
/// poses from clear to sunk.
#[test]
fn on_a_planar_slope_the_packed_plane_finds_what_the_search_finds() {
    use gait_sim::collision::{field_candidates, lanes_near_field, robot_bounds};
    use gait_sim::heightfield::HeightField;
    use gait_sim::{F32x8, Real};
    use std::sync::Arc;
    // z = 0.3 + tan 15° x − 0.1 y, 6 m square, far from the world's origin.
    let (n, s, o) = (61, 0.1, [40.0, -23.0]);
    let (gx, gy) = (15f64.to_radians().tan(), -0.1);
    let z = |x: f64, y: f64| 0.3 + gx * x + gy * y;
    let heights = (0..n * n)
        .map(|k| z(o[0] + s * (k % n) as f64, o[1] + s * (k / n) as f64) as f32)
        .collect();
    let field = Arc::new(HeightField::new(n, n, s, o, heights).unwrap());
    let terrain = Terrain::HeightField(field.clone());
    let normal = DVec3::new(-gx, -gy, 1.0).normalize();
    let shapes = [
        Shape::Sphere { radius: 0.05 },
        Shape::Capsule {
            radius: 0.03,
            length: 0.2,
        },
        Shape::Box {
            size: DVec3::new(0.3, 0.1, 0.05),
        },
        Shape::Cylinder {
            radius: 0.04,
            length: 0.1,
        },
    ];
    // A small LCG: poses the same on every run.
    let mut state = 12345u64;
    let mut uniform = move |lo: f64, hi: f64| {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        lo + (hi - lo) * ((state >> 11) as f64 / (1u64 << 53) as f64)
    };
    let (mut compared, mut active) = (0, 0);
    for shape in shapes {
        let g = geom(shape);
        for _round in 0..20 {
            let mut body = Xform::<F32x8> {
                rot: M3::splat_from([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
                pos: V3::zero(),
            };
            let mut poses = Vec::new();
            for i in 0..F32x8::LANES {
                let (x, y) = (o[0] + uniform(1.5, 4.5), o[1] + uniform(1.5, 4.5));
                // From clear of the slope to sunk by half the bound, along its normal.
                let height = uniform(-0.5, 1.2) * g.bound;
                let rot = DMat3::from_euler(
                    glam::EulerRot::ZYX,
                    uniform(-3.1, 3.1),
                    uniform(-1.5, 1.5),
                    uniform(-3.1, 3.1),
                );
                let p = DVec3::new(x, y, z(x, y)) + normal * height;
                poses.push(set_lane_pose(&mut body, i, rot, p));
            }
            let robot = robot_bounds(&field, &body, 0.5);
            assert_eq!(robot.planar, 0xff, "the slope is planar under every robot");
            let lanes = lanes_near_field(&g, &body, &field, &robot, None);
            assert_eq!(lanes.planar, 0xff, "every lane is planar");
            let slots = slots_of(&shape);
            let mut packed = vec![Candidate::<F32x8>::default(); slots];
            field_candidates(
                &g,
                &geom_pose(&g, &body),
                &field,
                &lanes,
                &robot,
                &mut packed,
            );
            for (i, pose) in poses.iter().enumerate() {
                let mut exact = vec![Candidate::<f64>::default(); slots];
                candidates(&g, pose, &terrain, &mut exact);
                for (k, (p, e)) in packed.iter().zip(&exact).enumerate() {
                    let dist = f64::from(p.dist.lane(i));
                    compared += 1;
                    // A point within float rounding of the surface may fall either way.
                    if e.dist.abs() < 1e-5 {
                        continue;
                    }
                    let what = format!("{shape:?}, lane {i}, slot {k}: {e:?}, packed {dist}");
                    assert_eq!(f64::from(p.active.lane(i)), e.active, "{what}");
                    if e.active == 0.0 {
                        continue;
                    }
                    active += 1;
                    // The search's normal is a triangle's, whose 0.1 m
                    // sides carry its heights' f32 rounding at 14 m (a
                    // micrometre): slopes off by 1e-5, and the depth of a
                    // box corner 7 cm in by a micrometre or two; the
                    // plane's is fitted over 0.4 m.
                    assert!((dist - e.dist).abs() < 1e-5, "{what}: dist {dist}");
                    for c in 0..3 {
                        let (pos, nor) = (p.pos.0[c].lane(i), p.normal.0[c].lane(i));
                        assert!((f64::from(pos) - e.pos.0[c]).abs() < 2e-5, "{what}: pos");
                        assert!(
                            (f64::from(nor) - e.normal.0[c]).abs() < 5e-5,
                            "{what}: normal"
                        );
                    }
                }
            }
        }
    }
    // Most slots were compared, and a good share of them touch.
    assert!(
        compared > 1000 && active > 200,
        "{compared} compared, {active} active"
    );
}

/// On ground that is planar under some robots of a pack and rough under
/// the others, each lane's candidates are the lane-by-lane search's, as
/// geoms move over it keeping their bounds ([`GeomTop`]): geoms clear of
/// their rough ground but below their robot's top make no contact (they
/// did, at the robot's top, when another lane of the pack was planar),
/// and a geom looks at the field again only after moving its slack.
#[test]
fn on_mixed_ground_geoms_keep_their_bounds_and_find_what_the_search_finds() {
    use gait_sim::collision::{
        candidates, field_candidates, geom_pose, lanes_near_field, robot_bounds, slots_of,
        Candidate, GeomTop, Terrain, GEOM_SLACK,
    };
    use gait_sim::heightfield::HeightField;
    use gait_sim::{F32x8, Real};
    use std::sync::Arc;
    let mut state = 777u64;
    let mut uniform = move |lo: f64, hi: f64| {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        lo + (hi - lo) * ((state >> 11) as f64 / (1u64 << 53) as f64)
    };
    // x < 3: a 10° slope; beyond, ±5 cm of random bumps. 8 × 4 m.
    let (rows, cols, s, o) = (41, 81, 0.1, [0.0, 0.0]);
    let slope = 10f64.to_radians().tan();
    let heights = (0..rows * cols)
        .map(|k| {
            let x = o[0] + s * (k % cols) as f64;
            (if x <= 3.0 {
                slope * x
            } else {
                0.3 + uniform(-0.05, 0.05)
            }) as f32
        })
        .collect();
    let field = Arc::new(HeightField::new(rows, cols, s, o, heights).unwrap());
    let terrain = Terrain::HeightField(field.clone());
    let shapes = [
        Shape::Sphere { radius: 0.03 },
        Shape::Capsule {
            radius: 0.02,
            length: 0.1,
        },
    ];
    let (mut compared, mut active, mut calls) = (0, 0, 0);
    for shape in shapes {
        let g = geom(shape);
        let mut kept = GeomTop::<F32x8>::default();
        // Even lanes on the slope, odd ones on the bumps.
        let mut at: Vec<[f64; 2]> = (0..F32x8::LANES)
            .map(|i| [if i % 2 == 0 { 1.5 } else { 5.5 }, 2.0])
            .collect();
        for _step in 0..40 {
            let mut body = Xform::<F32x8> {
                rot: M3::splat_from([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
                pos: V3::zero(),
            };
            let mut poses = Vec::new();
            for (i, xy) in at.iter_mut().enumerate() {
                // Mostly within the slack, sometimes past it.
                let stride = if uniform(0.0, 1.0) < 0.2 { 0.1 } else { 0.01 };
                for v in xy.iter_mut() {
                    *v += uniform(-stride, stride);
                }
                let ground = field.height(xy[0], xy[1]);
                // From clear of the bumps to sunk by half the bound.
                let z = ground + uniform(-0.5, 2.0) * g.bound;
                let rot = DMat3::from_euler(
                    glam::EulerRot::ZYX,
                    uniform(-3.1, 3.1),
                    uniform(-1.5, 1.5),
                    uniform(-3.1, 3.1),
                );
                let p = DVec3::new(xy[0], xy[1], z);
                poses.push(set_lane_pose(&mut body, i, rot, p));
            }
            let robot = robot_bounds(&field, &body, 0.5);
            let lanes = lanes_near_field(&g, &body, &field, &robot, Some(&mut kept));
            calls += F32x8::LANES;
            let slots = slots_of(&shape);
            let mut packed = vec![Candidate::<F32x8>::default(); slots];
            let pose = geom_pose(&g, &body);
            field_candidates(&g, &pose, &field, &lanes, &robot, &mut packed);
            for (i, pose) in poses.iter().enumerate() {
                let mut exact = vec![Candidate::<f64>::default(); slots];
                candidates(&g, pose, &terrain, &mut exact);
                for (k, (p, e)) in packed.iter().zip(&exact).enumerate() {
                    compared += 1;
                    let dist = f64::from(p.dist.lane(i));
                    if e.dist.abs() < 1e-5 {
                        continue;
                    }
                    let what = format!("{shape:?}, lane {i}, slot {k}: {e:?}, packed {dist}");
                    assert_eq!(f64::from(p.active.lane(i)), e.active, "{what}");
                    if e.active != 0.0 {
                        active += 1;
                        assert!((dist - e.dist).abs() < 1e-5, "{what}");
                    }
                }
            }
        }
        // The odd lanes (on the bumps) look at the field: on the first
        // step, after strides past the slack (a fifth of the steps, 0.1 m
        // each way: GEOM_SLACK is 3 cm), and once small steps add up to
        // it; at every step, half the lane calls.
        const { assert!(GEOM_SLACK < 0.1) };
        assert!(
            kept.lookups() >= F32x8::LANES / 2 && kept.lookups() < calls / 4,
            "{} lookups in {calls} lane calls",
            kept.lookups()
        );
        calls = 0;
    }
    assert!(
        compared > 500 && active > 50,
        "{compared} compared, {active} active"
    );
}

/// The ground under a robot is looked at again only once its root has
/// moved [`GROUND_SLACK`] from where it was last looked at, and what is
/// kept holds for the robot where it is now: an upper bound of the field
/// over its reach, and level ground only where the field is level.
#[test]
fn the_ground_cache_holds_until_the_robot_moves_its_slack() {
    use gait_sim::collision::{robot_bounds, GroundCache, GROUND_SLACK};
    use gait_sim::heightfield::HeightField;
    use gait_sim::{F32x8, Real};
    // Level at 0 for x < 1, a 10 cm step up beyond.
    let (n, s, o) = (61, 0.1, [-3.0, -3.0]);
    let heights = (0..n * n)
        .map(|k| {
            if o[0] + s * (k % n) as f64 > 1.0 {
                0.1
            } else {
                0.0
            }
        })
        .collect();
    let field = HeightField::new(n, n, s, o, heights).unwrap();
    let reach = 0.4;
    let mut cache = GroundCache::<F32x8>::default();
    let mut root = Xform::<F32x8> {
        rot: M3::splat_from([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
        pos: V3::zero(),
    };
    // Lane i at x = −0.3 + 0.1 i: the step is within reach (and slack)
    // of the last lanes.
    let place = |root: &mut Xform<F32x8>, shift: f64| {
        for i in 0..F32x8::LANES {
            root.pos.0[0].set_lane(i, (-0.3 + 0.1 * i as f64 + shift) as f32);
        }
    };
    place(&mut root, 0.0);
    let first = *cache.bounds(&field, &root, reach);
    // Looked at over the reach and the slack: level short of the step only.
    let wide = robot_bounds(&field, &root, reach + GROUND_SLACK);
    assert_eq!((first.level, first.top), (wide.level, wide.top));
    assert!(
        first.level & 1 != 0 && first.level & 0x80 == 0,
        "{:b}",
        first.level
    );
    // Moved less than the slack: nothing looked at again, and still a
    // bound over the reach where each robot is now.
    place(&mut root, 0.9 * GROUND_SLACK);
    let kept = *cache.bounds(&field, &root, reach);
    assert_eq!((kept.level, kept.top), (first.level, first.top));
    assert_eq!(
        cache.lookups(),
        F32x8::LANES,
        "looked at once, at the start"
    );
    for i in 0..F32x8::LANES {
        let x = -0.3 + 0.1 * i as f64 + 0.9 * GROUND_SLACK;
        let (top, low) = field.bounds_near(x, 0.0, reach);
        assert!(kept.top[i] >= top, "lane {i}: a bound");
        if kept.level & (1 << i) != 0 {
            assert_eq!((top, low), (kept.top[i], kept.top[i]), "lane {i}: level");
        }
    }
    // Moved past it: looked at again from there.
    place(&mut root, 1.5 * GROUND_SLACK);
    let fresh = *cache.bounds(&field, &root, reach);
    let wide = robot_bounds(&field, &root, reach + GROUND_SLACK);
    assert_eq!((fresh.level, fresh.top), (wide.level, wide.top));
    assert_eq!(cache.lookups(), 2 * F32x8::LANES);
    assert_ne!(fresh.level, first.level);
}
