//! The built-in Go2 against the URDF the seed trained on, and against the
//! figures of SPEC §2.

// The limits are the published decimal figures (1.0472, 1.5708...), not π/3, π/2.
#![allow(clippy::approx_constant)]

mod common;

use common::*;
use gait_model::{builtin, JointKind, Model, RootJoint, Shape};

const TOL: f64 = 1e-12;

#[test]
fn builtin_go2_equals_the_genesis_urdf() {
    let Some(shared) = shared_dir() else { return };
    let theirs = load(shared.join("robots/go2/urdf-genesis/urdf/go2.urdf"));
    let ours = builtin::go2();
    assert_same_model(&ours, &theirs);
}

fn assert_same_model(a: &Model, b: &Model) {
    assert_eq!(a.root_joint, b.root_joint);
    assert_eq!(a.bodies.len(), b.bodies.len());
    for (x, y) in a.bodies.iter().zip(&b.bodies) {
        let what = format!("body {}", x.name);
        assert_eq!(x.name, y.name);
        assert_eq!(x.parent, y.parent, "{what} parent");
        assert_close(&format!("{what} mass"), x.inertia.mass, y.inertia.mass, TOL);
        assert_vec_close(&format!("{what} com"), x.inertia.com, y.inertia.com, TOL);
        let d = max_abs_mat(&x.inertia.inertia_com, &y.inertia.inertia_com);
        assert!(d <= TOL, "{what} inertia differs by {d:e}");
        match (&x.joint, &y.joint) {
            (None, None) => {}
            (Some(jx), Some(jy)) => {
                let what = format!("joint {}", jx.name);
                assert_eq!(jx.name, jy.name);
                assert_eq!(jx.kind, jy.kind, "{what} kind");
                assert_vec_close(&format!("{what} axis"), jx.axis, jy.axis, TOL);
                assert_pose_close(&format!("{what} origin"), &jx.placement, &jy.placement, TOL);
                let (lx, ly) = (jx.limits, jy.limits);
                for (n, p, q) in [
                    ("lower", lx.lower, ly.lower),
                    ("upper", lx.upper, ly.upper),
                    ("effort", lx.effort, ly.effort),
                    ("velocity", lx.velocity, ly.velocity),
                ] {
                    assert_close(&format!("{what} {n}"), p, q, TOL);
                }
                assert_eq!(jx.dynamics, jy.dynamics, "{what} dynamics");
            }
            _ => panic!("{what}: one model has a joint, the other not"),
        }
    }
    assert_eq!(a.frames.len(), b.frames.len(), "frame count");
    for (x, y) in a.frames.iter().zip(&b.frames) {
        assert_eq!((&x.name, x.body, x.merged), (&y.name, y.body, y.merged));
        assert_pose_close(
            &format!("frame {}", x.name),
            &x.placement,
            &y.placement,
            TOL,
        );
    }
    assert_eq!(a.collisions.len(), b.collisions.len(), "collision count");
    for (x, y) in a.collisions.iter().zip(&b.collisions) {
        let what = format!("collision on {}", x.link);
        assert_eq!((&x.link, x.body), (&y.link, y.body));
        assert_pose_close(&what, &x.placement, &y.placement, TOL);
        match (x.shape, y.shape) {
            (Shape::Box { size: p }, Shape::Box { size: q }) => assert_vec_close(&what, p, q, TOL),
            (Shape::Sphere { radius: p }, Shape::Sphere { radius: q }) => {
                assert_close(&what, p, q, TOL)
            }
            (
                Shape::Cylinder {
                    radius: r1,
                    length: l1,
                },
                Shape::Cylinder {
                    radius: r2,
                    length: l2,
                },
            ) => {
                assert_close(&what, r1, r2, TOL);
                assert_close(&what, l1, l2, TOL);
            }
            (p, q) => panic!("{what}: shapes differ: {p:?} vs {q:?}"),
        }
    }
    assert_close("total mass", a.total_mass(), b.total_mass(), TOL);
}

#[test]
fn builtin_go2_has_the_figures_of_the_spec() {
    let go2 = builtin::go2();
    assert_eq!(go2.root_joint, RootJoint::Floating);
    assert_eq!((go2.nq(), go2.nv(), go2.joint_count()), (19, 18, 12));
    assert_close("total mass", go2.total_mass(), 15.019, 1e-12);
    // Base 6.921 plus the two 1 g head links merged into it.
    assert_close("base", go2.bodies[0].inertia.mass, 6.923, 1e-12);
    for leg in ["FL", "FR", "RL", "RR"] {
        let mass = |link: &str| {
            go2.bodies[go2.body_index(&format!("{leg}_{link}")).unwrap()]
                .inertia
                .mass
        };
        assert_close("hip", mass("hip"), 0.678, 1e-12);
        assert_close("thigh", mass("thigh"), 1.152, 1e-12);
        assert_close("calf + foot", mass("calf"), 0.154 + 0.04, 1e-12);
        let joint = |j: &str| {
            go2.joints()
                .find(|x| x.name == format!("{leg}_{j}_joint"))
                .unwrap()
                .clone()
        };
        let (hip, thigh, calf) = (joint("hip"), joint("thigh"), joint("calf"));
        assert!(hip.kind == JointKind::Revolute && hip.axis == glam::DVec3::X);
        assert!(thigh.axis == glam::DVec3::Y && calf.axis == glam::DVec3::Y);
        assert_eq!((hip.limits.lower, hip.limits.upper), (-1.0472, 1.0472));
        let thigh_range = if leg.starts_with('F') {
            (-1.5708, 3.4907)
        } else {
            (-0.5236, 4.5379)
        };
        assert_eq!((thigh.limits.lower, thigh.limits.upper), thigh_range);
        assert_eq!((calf.limits.lower, calf.limits.upper), (-2.7227, -0.83776));
        assert_eq!(
            (hip.limits.effort, thigh.limits.effort, calf.limits.effort),
            (23.7, 23.7, 35.55)
        );
        // Thigh and calf are 0.213 m long.
        assert_eq!(
            calf.placement.translation,
            glam::DVec3::new(0.0, 0.0, -0.213)
        );
        let foot = &go2.frames[go2.frame_index(&format!("{leg}_foot")).unwrap()];
        assert!(foot.merged);
        assert_eq!(
            foot.placement.translation,
            glam::DVec3::new(0.0, 0.0, -0.213)
        );
    }
    // Feet are spheres of radius 0.022.
    let feet = go2
        .collisions
        .iter()
        .filter(|c| c.link.ends_with("_foot"))
        .map(|c| c.shape)
        .collect::<Vec<_>>();
    assert_eq!(feet, vec![Shape::Sphere { radius: 0.022 }; 4]);
    for name in builtin::GO2_POLICY_JOINT_ORDER {
        assert!(go2.joint_index(name).is_some(), "{name}");
    }
}
