//! Behaviour of the simulator's interface: lanes and threads do not change
//! results, pushes and impulses act as Newton says, resets touch only the
//! worlds reset, a broken world is reported and disturbs no other, joint
//! limits hold, torques stay within their limits.

use std::path::Path;

use gait_model::Model;
use gait_sim::{F32x16, F32x8, F64x4, Real, Scalar, Sim, SimConfig};

fn stand(model: &Model) -> Vec<f64> {
    gait_model::builtin::go2_default_pose(model)
}

fn of<T: Real>(x: &[f64]) -> Vec<T::Scalar> {
    x.iter().map(|&v| T::Scalar::of(v)).collect()
}

/// `worlds` Go2s dropped from slightly different heights, stepped `steps` times.
fn dropped<T: Real>(worlds: usize, threads: usize, steps: usize) -> Sim<T> {
    let go2 = gait_model::builtin::go2();
    let pose = stand(&go2);
    let cfg = SimConfig {
        armature: Some(0.1),
        ..SimConfig::default()
    };
    let mut sim = Sim::<T>::new(&go2, cfg, worlds, threads).unwrap();
    for w in 0..worlds {
        let mut q = vec![0.0, 0.0, 0.40 + 0.001 * w as f64, 0.0, 0.0, 0.0, 1.0];
        q.extend(&pose);
        sim.set_state(w, &of::<T>(&q), &of::<T>(&[0.0; 18]));
        sim.set_targets(w, &of::<T>(&pose));
    }
    for _ in 0..steps {
        sim.step();
    }
    sim
}

#[test]
fn f32_lanes_agree_with_f64() {
    let a = dropped::<F32x8>(10, 1, 50);
    let b = dropped::<f64>(1, 1, 50);
    let (za, zb) = (a.q(0)[2] as f64, b.q(0)[2]);
    assert!((za - zb).abs() < 1e-3, "f32 {za} vs f64 {zb}");
    let c = dropped::<F64x4>(5, 1, 50);
    assert!((c.q(0)[2] - zb).abs() < 1e-9);
}

#[test]
fn thread_count_does_not_change_the_numbers() {
    let a = dropped::<F32x8>(100, 1, 20);
    let b = dropped::<F32x8>(100, 2, 20);
    for w in 0..100 {
        assert_eq!(a.q(w), b.q(w), "world {w}");
        assert_eq!(a.v(w), b.v(w), "world {w}");
    }
    assert_ne!(a.q(0), a.q(99));
}

/// Worlds on 4 cm stairs, each with its own PD targets (so that the lanes
/// of a pack touch down on different feet at different times), stepped in
/// packs of 16 and of 8: a pack solves the contacts any of its lanes has,
/// and a contact a lane lacks is masked out of its rows exactly, so each
/// world moves bit for bit alike. 37 worlds: the last pack is partial.
#[test]
fn packs_of_16_move_every_world_as_packs_of_8() {
    use gait_sim::collision::Terrain;
    use gait_sim::heightfield::HeightField;
    let go2 = gait_model::builtin::go2();
    let pose = stand(&go2);
    let n = 61;
    let heights = (0..n * n)
        .map(|k| (0.04 * ((-3.0 + 0.1 * (k % n) as f64) / 0.3).floor()) as f32)
        .collect();
    let field = HeightField::new(n, n, 0.1, [-3.0, -3.0], heights).unwrap();
    let cfg = SimConfig {
        armature: Some(0.1),
        terrain: Terrain::HeightField(std::sync::Arc::new(field)),
        ..SimConfig::default()
    };
    fn run<T: Real>(cfg: &SimConfig, pose: &[f64]) -> Sim<T> {
        let go2 = gait_model::builtin::go2();
        let worlds = 37;
        let mut sim = Sim::<T>::new(&go2, cfg.clone(), worlds, 1).unwrap();
        for w in 0..worlds {
            let mut q = vec![0.1 * (w % 7) as f64 - 0.3, 0.0, 0.36, 0.0, 0.0, 0.0, 1.0];
            q.extend(pose);
            sim.set_state(w, &of::<T>(&q), &of::<T>(&[0.0; 18]));
        }
        for step in 0..40 {
            for w in 0..worlds {
                let t: Vec<f64> = pose
                    .iter()
                    .enumerate()
                    .map(|(j, p)| p + 0.4 * (0.7 * (step * (w + 1) + 3 * j) as f64).sin())
                    .collect();
                sim.set_targets(w, &of::<T>(&t));
            }
            sim.step();
        }
        sim
    }
    let (a, b) = (run::<F32x16>(&cfg, &pose), run::<F32x8>(&cfg, &pose));
    let mut contacts = std::collections::BTreeSet::new();
    for w in 0..37 {
        assert!(a.q(w).iter().all(|x| x.is_finite()), "world {w}");
        assert_eq!(a.q(w), b.q(w), "world {w}");
        assert_eq!(a.v(w), b.v(w), "world {w}");
        assert_eq!(a.torques(w), b.torques(w), "world {w}");
        assert_eq!(a.contact_count(w), b.contact_count(w), "world {w}");
        contacts.insert(a.contact_count(w));
    }
    // The lanes differ in their contacts (else the masking is not tested).
    assert!(contacts.len() > 1, "every world has {contacts:?} contacts");
}

/// The timed step (`gait bench sim`'s stage breakdown) is the same
/// arithmetic as the step: identical states, and every stage takes time.
#[test]
fn the_timed_step_gives_the_same_numbers_and_times_every_stage() {
    let mut a = dropped::<F32x8>(20, 2, 5);
    let mut b = dropped::<F32x8>(20, 2, 5);
    let mut total = [0.0; gait_sim::STAGES.len()];
    for _ in 0..10 {
        a.step();
        for (t, x) in total.iter_mut().zip(b.step_timed()) {
            *t += x;
        }
    }
    for w in 0..20 {
        assert_eq!(a.q(w), b.q(w), "world {w}");
        assert_eq!(a.v(w), b.v(w), "world {w}");
    }
    for (name, t) in gait_sim::STAGES.iter().zip(total) {
        assert!(t > 0.0, "{name}: {t} s");
    }
}

fn free_box() -> Model {
    gait_model::load_file(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/box.urdf"),
        &Default::default(),
    )
    .unwrap()
}

#[test]
fn a_push_and_an_impulse_in_free_flight_follow_newton() {
    let model = free_box();
    let cfg = SimConfig {
        kp: 0.0,
        kd: 0.0,
        ..SimConfig::default()
    };
    let mut sim = Sim::<f64>::new(&model, cfg, 2, 1).unwrap();
    for w in 0..2 {
        sim.set_state(w, &[0.0, 0.0, 5.0, 0.0, 0.0, 0.0, 1.0], &[0.0; 6]);
    }
    // World 0: 10 N along x for one policy step; world 1: nothing.
    sim.set_external_wrench(0, 0, [10.0, 0.0, 0.0], [0.0; 3]);
    sim.step();
    sim.clear_external();
    let v0 = sim.v(0);
    let v1 = sim.v(1);
    assert!(
        (v0[0] - 10.0 * 0.02).abs() < 1e-12,
        "Δv = F/m · dt: {}",
        v0[0]
    );
    assert!((v0[2] + 9.81 * 0.02).abs() < 1e-12, "gravity: {}", v0[2]);
    assert_eq!(v1[0], 0.0);
    // An impulse of 1 m/s along y (base frame = world frame here).
    sim.add_velocity(1, &[0.0, 1.0, 0.0, 0.0, 0.0, 0.0]);
    let y = sim.q(1)[1];
    sim.step();
    assert!((sim.q(1)[1] - y - 0.02).abs() < 1e-12);
}

#[test]
fn a_reset_touches_only_the_worlds_reset() {
    let mut sim = dropped::<F32x8>(12, 1, 10);
    let before: Vec<_> = (0..12).map(|w| sim.q(w)).collect();
    let go2 = gait_model::builtin::go2();
    let mut q = vec![1.0, 2.0, 0.5, 0.0, 0.0, 0.0, 1.0];
    q.extend(stand(&go2));
    sim.reset(&[3, 9], &of::<F32x8>(&q), &of::<F32x8>(&[0.0; 18]));
    for (w, old) in before.iter().enumerate() {
        if w == 3 || w == 9 {
            assert_eq!(sim.q(w), of::<F32x8>(&q));
        } else {
            assert_eq!(&sim.q(w), old);
        }
    }
}

#[test]
fn a_broken_world_is_reported_and_disturbs_no_other() {
    let mut control = dropped::<F32x8>(16, 2, 5);
    let mut broken = dropped::<F32x8>(16, 2, 5);
    let mut v = broken.v(5);
    v[7] = f32::NAN;
    let q = broken.q(5);
    broken.set_state(5, &q, &v);
    for _ in 0..5 {
        control.step();
        broken.step();
    }
    assert_eq!(broken.nonfinite_worlds(), vec![5]);
    assert!(control.nonfinite_worlds().is_empty());
    for w in (0..16).filter(|&w| w != 5) {
        assert_eq!(broken.q(w), control.q(w), "world {w} was disturbed");
    }
}

#[test]
fn a_joint_limit_stops_a_driven_arm() {
    // A fixed-base one-joint arm whose PD target lies beyond its limit.
    let urdf = r#"<robot name="arm"><link name="world"/>
      <link name="rod"><inertial><origin xyz="0.25 0 0"/><mass value="1"/>
        <inertia ixx="0.001" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial></link>
      <joint name="hinge" type="revolute"><parent link="world"/><child link="rod"/><axis xyz="0 0 1"/>
        <limit lower="-0.5" upper="0.5" effort="5" velocity="10"/></joint></robot>"#;
    let model = gait_model::parse_str(urdf, None, &Default::default()).unwrap();
    let mut sim = Sim::<f64>::new(&model, SimConfig::default(), 1, 1).unwrap();
    sim.set_state(0, &[0.0], &[0.0]);
    sim.set_targets(0, &[1.5]);
    let mut highest: f64 = 0.0;
    for _ in 0..100 {
        sim.step();
        highest = highest.max(sim.q(0)[0]);
    }
    let q = sim.q(0)[0];
    // Soft limit: a small steady violation under the PD torque (20 N·m/rad × 1 rad).
    assert!(q > 0.49 && q < 0.52, "settled at {q}");
    // It hits the limit at about 7.7 rad/s; the soft constraint (time constant
    // 0.02 s) lets it overshoot by a few hundredths of a radian.
    assert!(highest < 0.6, "overshoot to {highest}");
    // The torque is the clamped PD law: 20 · (1.5 − q) > 5 N·m, so the effort limit.
    assert!((sim.torques(0)[0] - 5.0).abs() < 1e-12);
}

#[test]
fn standing_torques_respect_the_effort_limits() {
    let sim = dropped::<F32x8>(8, 1, 100);
    let go2 = gait_model::builtin::go2();
    for w in 0..8 {
        let tau = sim.torques(w);
        assert!(
            tau.iter().any(|t| t.abs() > 1.0),
            "standing needs torque: {tau:?}"
        );
        for (t, j) in tau.iter().zip(go2.joints()) {
            assert!((*t as f64).abs() <= j.limits.effort + 1e-4);
        }
    }
}

#[test]
fn per_world_parameters_change_only_their_world() {
    use gait_sim::sim::WorldParams;
    let go2 = gait_model::builtin::go2();
    let pose = stand(&go2);
    let cfg = SimConfig {
        armature: Some(0.1),
        ..SimConfig::default()
    };
    let mut sim = Sim::<F64x4>::new(&go2, cfg, 4, 1).unwrap();
    let nominal = sim.nominal_params();
    let mut q = vec![0.0, 0.0, 0.40, 0.0, 0.0, 0.0, 1.0];
    q.extend(&pose);
    for w in 0..4 {
        sim.set_state(w, &q, &[0.0; 18]);
        sim.set_targets(w, &pose);
    }
    sim.set_world_params(
        1,
        &WorldParams {
            added_base_mass: 3.0,
            ..nominal
        },
    );
    sim.set_world_params(
        2,
        &WorldParams {
            motor_strength: 0.8,
            ..nominal
        },
    );
    sim.set_world_params(
        3,
        &WorldParams {
            kp_scale: 2.0,
            ..nominal
        },
    );
    for _ in 0..100 {
        sim.step();
    }
    let z: Vec<f64> = (0..4).map(|w| sim.q(w)[2]).collect();
    // A heavier base or weaker motors sag; stiffer gains stand taller.
    assert!(
        z[1] < z[0] - 0.005 && z[2] < z[0] - 0.005 && z[3] > z[0] + 0.005,
        "{z:?}"
    );
    // Contacts: the calves (which carry the feet) touch, the base does not.
    let mut contacts = vec![false; 4 * sim.body_count()];
    sim.export_body_contacts(&mut contacts);
    let calves: Vec<usize> = ["FL_calf", "FR_calf", "RL_calf", "RR_calf"]
        .iter()
        .map(|n| go2.body_index(n).unwrap())
        .collect();
    assert!(calves.iter().all(|&b| contacts[b]));
    assert!(!contacts[0], "the base is off the ground");
}

#[test]
fn friction_is_a_per_world_setting() {
    use gait_sim::sim::WorldParams;
    let model = free_box();
    let mut sim = Sim::<f64>::new(
        &model,
        SimConfig {
            kp: 0.0,
            kd: 0.0,
            substeps: 20,
            ..SimConfig::default()
        },
        2,
        1,
    )
    .unwrap();
    let nominal = sim.nominal_params();
    sim.set_world_params(
        1,
        &WorldParams {
            friction: 0.5,
            ..nominal
        },
    );
    for w in 0..2 {
        sim.set_state(
            w,
            &[0.0, 0.0, 0.0499, 0.0, 0.0, 0.0, 1.0],
            &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        );
    }
    for _ in 0..50 {
        sim.step();
    }
    let (a, b) = (sim.q(0)[0], sim.q(1)[0]);
    // v²/(2μg): half the friction, twice the distance.
    assert!((b / a - 2.0).abs() < 0.05, "{a} {b}");
}

/// Go2s stepping in place (targets swinging about the pose) for `steps`.
fn swinging(sim: &mut Sim<F64x4>, worlds: usize, pose: &[f64], steps: usize) {
    // On the ground, or well above it without gravity.
    let z = if sim.config().gravity[2] == 0.0 {
        1.0
    } else {
        0.34
    };
    let mut q = vec![0.0, 0.0, z, 0.0, 0.0, 0.0, 1.0];
    q.extend(pose);
    for w in 0..worlds {
        sim.set_state(w, &q, &[0.0; 18]);
    }
    for n in 0..steps {
        let phase = n as f64 * 0.3;
        let targets: Vec<f64> = (0..worlds)
            .flat_map(|_| {
                pose.iter()
                    .enumerate()
                    .map(move |(j, &p)| p + 0.4 * (phase + j as f64).sin())
            })
            .collect();
        sim.set_all_targets(&targets);
        sim.step();
    }
}

/// Per-world damping, friction loss and armature (domain randomisation) act
/// exactly as the same values configured for every world (the path the
/// MuJoCo traces check), and only in their world.
#[test]
fn per_world_actuator_parameters_equal_the_configured_ones() {
    use gait_sim::sim::WorldParams;
    let go2 = gait_model::builtin::go2();
    let pose = stand(&go2);
    let gap = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    };
    let run = |base: &SimConfig, own: WorldParams, configured: SimConfig| {
        let mut mixed = Sim::<F64x4>::new(&go2, base.clone(), 2, 1).unwrap();
        let nominal = mixed.nominal_params();
        mixed.set_world_params(
            1,
            &WorldParams {
                damping: own.damping,
                frictionloss: own.frictionloss,
                armature: own.armature,
                ..nominal
            },
        );
        let mut plain = Sim::<F64x4>::new(&go2, base.clone(), 1, 1).unwrap();
        let mut same = Sim::<F64x4>::new(&go2, configured, 1, 1).unwrap();
        swinging(&mut mixed, 2, &pose, 60);
        swinging(&mut plain, 1, &pose, 60);
        swinging(&mut same, 1, &pose, 60);
        assert_eq!(
            mixed.q(0),
            plain.q(0),
            "world 0 keeps the configured values"
        );
        (gap(&mixed.q(1), &same.q(0)), gap(&mixed.q(1), &mixed.q(0)))
    };
    let base = SimConfig {
        armature: Some(0.01),
        damping: Some(0.0),
        frictionloss: Some(0.0),
        ..SimConfig::default()
    };
    let mut own = base.clone();
    let nominal = Sim::<f64>::new(&go2, base.clone(), 1, 1)
        .unwrap()
        .nominal_params();
    // Damping and friction loss, on the ground (contacts, limits, friction rows).
    let (same, changed) = run(
        &base,
        WorldParams {
            damping: Some(2.0),
            frictionloss: Some(0.2),
            ..nominal
        },
        SimConfig {
            damping: Some(2.0),
            frictionloss: Some(0.2),
            ..base.clone()
        },
    );
    assert!(same < 1e-12, "damping and friction loss: {same}");
    assert!(changed > 1e-2, "they slow the legs: {changed}");
    // Armature, in the air without gravity: a delta on the mass matrix's
    // diagonal instead of the composite-rigid-body pass, equal to rounding.
    // (On the ground the constraints' regularisation still uses the
    // configured armature's inverse weights, as a compiled MuJoCo model would.)
    own.gravity = [0.0; 3];
    let (same, changed) = run(
        &own,
        WorldParams {
            armature: Some(0.04),
            ..nominal
        },
        SimConfig {
            armature: Some(0.04),
            ..own.clone()
        },
    );
    assert!(same < 1e-9, "armature: {same}");
    assert!(changed > 1e-3, "armature slows the legs: {changed}");
}

/// Joints' shares of the damping and friction loss (a robot whose hips are
/// damped less than its knees, as Menagerie's A1): a world's own values in
/// those shares, and the configured ones, act as the same per-joint values
/// written into the model (the URDF's `<dynamics>`, which no share touches).
#[test]
fn joints_take_their_share_of_the_damping_and_friction_loss() {
    use gait_sim::sim::WorldParams;
    let go2 = gait_model::builtin::go2();
    let pose = stand(&go2);
    // Hips half the damping and no friction loss; thighs and calves all of it.
    let shares: Vec<[f64; 2]> = go2
        .joints()
        .map(|j| {
            if j.name.ends_with("hip_joint") {
                [0.5, 0.0]
            } else {
                [1.0, 1.0]
            }
        })
        .collect();
    let mut in_model = go2.clone();
    let joints = in_model.bodies.iter_mut().filter_map(|b| b.joint.as_mut());
    for (j, [ds, fs]) in joints.zip(&shares) {
        j.dynamics.damping = 2.0 * ds;
        j.dynamics.friction = 0.2 * fs;
    }
    let base = SimConfig {
        armature: Some(0.01),
        ..SimConfig::default()
    };
    let swing = |model: &gait_model::Model, config: SimConfig, own: Option<WorldParams>| {
        let mut sim = Sim::<F64x4>::new(model, config, 1, 1).unwrap();
        if let Some(p) = own {
            sim.set_world_params(0, &p);
        }
        swinging(&mut sim, 1, &pose, 60);
        sim.q(0)
    };
    let reference = swing(&in_model, base.clone(), None);
    let shared = SimConfig {
        passive_shares: Some(shares.clone()),
        ..base.clone()
    };
    let configured = swing(
        &go2,
        SimConfig {
            damping: Some(2.0),
            frictionloss: Some(0.2),
            ..shared.clone()
        },
        None,
    );
    let free = SimConfig {
        damping: Some(0.0),
        frictionloss: Some(0.0),
        ..shared
    };
    let nominal = Sim::<f64>::new(&go2, free.clone(), 1, 1)
        .unwrap()
        .nominal_params();
    let own = swing(
        &go2,
        free,
        Some(WorldParams {
            damping: Some(2.0),
            frictionloss: Some(0.2),
            ..nominal
        }),
    );
    let uniform = swing(
        &go2,
        SimConfig {
            damping: Some(2.0),
            frictionloss: Some(0.2),
            ..base
        },
        None,
    );
    let gap = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    };
    assert!(gap(&configured, &reference) < 1e-12, "configured in shares");
    assert!(gap(&own, &reference) < 1e-12, "a world's own in shares");
    assert!(
        gap(&uniform, &reference) > 1e-3,
        "the shares change the swing: {}",
        gap(&uniform, &reference)
    );
    let wrong = SimConfig {
        passive_shares: Some(vec![[1.0; 2]; 3]),
        ..SimConfig::default()
    };
    let err = Sim::<f64>::new(&go2, wrong, 1, 1)
        .err()
        .expect("3 shares for 12 joints");
    assert!(
        err.to_string().contains("passive_shares has 3 values"),
        "{err}"
    );
}

/// A new PD target takes effect at the substep the switch names: four
/// substeps that switch at the second equal two substeps on the old target
/// then two on the new, stepped one substep at a time.
#[test]
fn a_target_switch_takes_effect_at_its_substep() {
    let go2 = gait_model::builtin::go2();
    let pose = stand(&go2);
    let cfg = SimConfig {
        armature: Some(0.01),
        ..SimConfig::default()
    };
    let fine = SimConfig {
        dt: cfg.dt / cfg.substeps as f64,
        substeps: 1,
        ..cfg.clone()
    };
    let mut q = vec![0.0, 0.0, 0.34, 0.0, 0.0, 0.0, 1.0];
    q.extend(&pose);
    let before: Vec<f64> = pose.iter().map(|p| p + 0.3).collect();
    let after: Vec<f64> = pose.iter().map(|p| p - 0.3).collect();
    for switch in [0u32, 2, 4] {
        let mut a = Sim::<f64>::new(&go2, cfg.clone(), 1, 1).unwrap();
        a.set_state(0, &q, &[0.0; 18]);
        a.set_all_targets_switching(&before, &after, &[switch]);
        a.step();
        let mut b = Sim::<f64>::new(&go2, fine.clone(), 1, 1).unwrap();
        b.set_state(0, &q, &[0.0; 18]);
        for i in 0..4 {
            b.set_all_targets(if i < switch { &before } else { &after });
            b.step();
        }
        let d = a
            .q(0)
            .iter()
            .zip(b.q(0))
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(d < 1e-12, "switch at {switch}: {d}");
    }
}
