//! Robot files: their errors name the file, the key and the joint or body;
//! mirror pairs derived from joint names match hand-written ones; every
//! built-in robot's task stays finite under random actions.
//!
//! The robots other than the Go2 come from PyPI's `example-robot-data`;
//! their tests skip with a message when it is not installed, and fail
//! instead when `GAIT_REQUIRE_ROBOTS` is set (CI sets it once it installs).

use gait_env::robot::RobotError;
use gait_env::{EnvConfig, LocomotionEnv, RobotConfig};

/// A Go2 robot file with `edit` applied to its text.
fn go2_file(edit: impl Fn(String) -> String) -> String {
    let text = gait_env::robot::BUILTIN_ROBOTS[0].1.to_string();
    edit(text)
}

/// Parses and resolves a robot file against the Go2; the error's message.
fn error_of(text: &str) -> String {
    let go2 = gait_model::builtin::go2();
    match RobotConfig::parse(text, "my_robot.toml", None).and_then(|r| r.resolve(&go2)) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

fn assert_names(message: &str, needles: &[&str]) {
    for n in needles {
        assert!(message.contains(n), "'{n}' missing from: {message}");
    }
}

#[test]
fn robot_file_errors_name_the_file_the_key_and_the_joint_or_body() {
    // A joint the robot lacks, in the policy order.
    let e = error_of(&go2_file(|t| {
        t.replace("\"RL_calf_joint\",\n]", "\"RL_knee\",\n]")
    }));
    assert_names(&e, &["my_robot.toml", "joint_order", "RL_knee"]);
    // A joint no default-angle pattern matches.
    let e = error_of(&go2_file(|t| {
        t.replace("\".._calf_joint\" = -1.5", "\".._shin\" = -1.5")
    }));
    assert_names(
        &e,
        &["my_robot.toml", "default_joint_angles", "FR_calf_joint"],
    );
    // A joint two actuator patterns match.
    let e = error_of(&go2_file(|t| {
        t + "\n[actuators.\"FL_.*\"]\nkp = 10.0\nkd = 0.1\n"
    }));
    assert_names(&e, &["actuators", "FL_hip_joint", "'.*'", "'FL_.*'"]);
    // A foot that matches nothing, a contact body that matches nothing.
    let e = error_of(&go2_file(|t| t.replace("\"RR_foot\"]", "\"RR_toe\"]")));
    assert_names(&e, &["my_robot.toml", "feet", "RR_toe"]);
    let e = error_of(&go2_file(|t| t.replace("\".._thigh\"]", "\".._femur\"]")));
    assert_names(&e, &["terminate_contacts", ".._femur", "FL_thigh"]);
    // A termination body that carries a foot would end every step.
    let e = error_of(&go2_file(|t| t.replace("\".._thigh\"]", "\".._calf\"]")));
    assert_names(&e, &["terminate_contacts", "FL_calf", "foot"]);
    // A pattern that is not a regular expression.
    let e = error_of(&go2_file(|t| {
        t.replace("\"F._thigh_joint\"", "\"F(._thigh_joint\"")
    }));
    assert_names(
        &e,
        &[
            "default_joint_angles",
            "F(._thigh_joint",
            "regular expression",
        ],
    );
    // TOML errors name the line; a missing key is named.
    let e = error_of(&go2_file(|t| {
        t.replace("action_scale = 0.5", "action_scale = ")
    }));
    assert_names(&e, &["my_robot.toml", "line"]);
    let e = error_of(&go2_file(|t| t.replace("init_height = 0.42\n", "")));
    assert_names(&e, &["my_robot.toml", "init_height"]);
    // Numbers no robot can have.
    let e = error_of(&go2_file(|t| t.replace("kp = 35.0", "kp = -35.0")));
    assert_names(&e, &["actuators", "'.*'"]);
    let e = error_of(&go2_file(|t| t.replace("damping = 2.0", "damping = -2.0")));
    assert_names(&e, &["my_robot.toml", "actuators", "'.*'", "damping"]);
    // A URDF that cannot be found names the package paths searched.
    let robot = RobotConfig::parse(
        &go2_file(|t| t.replace("builtin:go2", "package://no_such_package/robot.urdf")),
        "my_robot.toml",
        None,
    )
    .unwrap();
    let e = robot.load_model(&[]).unwrap_err().to_string();
    assert_names(&e, &["my_robot.toml", "no_such_package", "--package-path"]);
    // An unknown name is neither a file nor a built-in robot.
    assert!(matches!(
        RobotConfig::find("spot"),
        Err(RobotError::Unknown(_))
    ));
    let e = RobotConfig::find("missing.toml").unwrap_err().to_string();
    assert_names(&e, &["missing.toml", "no such file"]);
}

#[test]
fn a_relative_urdf_resolves_against_the_robot_files_folder() {
    let dir = std::env::temp_dir().join(format!("gait-robot-file-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("go2.urdf"), gait_model::builtin::GO2_URDF).unwrap();
    std::fs::write(
        dir.join("robot.toml"),
        go2_file(|t| t.replace("builtin:go2", "go2.urdf")),
    )
    .unwrap();
    let robot = RobotConfig::find(dir.join("robot.toml").to_str().unwrap()).unwrap();
    let (model, hash) = robot.load_model(&[]).unwrap();
    assert_eq!(model.joint_count(), 12);
    // The same text as the built-in Go2: the same hash, and a record of a
    // different one is refused.
    let (_, builtin) = RobotConfig::go2().load_model(&[]).unwrap();
    assert_eq!(hash, builtin);
    let mut recorded = robot.clone();
    recorded.urdf_sha256 = "0".repeat(64);
    let e = recorded.load_model(&[]).unwrap_err().to_string();
    assert!(e.contains("changed"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A built-in robot's model, or `None` (with a message) when its package
/// is not installed and `GAIT_REQUIRE_ROBOTS` is not set.
fn robot(name: &str) -> Option<(RobotConfig, gait_model::Model)> {
    let robot = RobotConfig::builtin(name).unwrap();
    match robot.load_model(&[]) {
        Ok((model, _)) => Some((robot, model)),
        Err(e) if std::env::var_os("GAIT_REQUIRE_ROBOTS").is_none() => {
            eprintln!("skipped {name}: {e}");
            None
        }
        Err(e) => panic!("{name}: {e}"),
    }
}

/// Each joint's share of the damping and friction loss, from the robot
/// file's own values (MuJoCo Menagerie's): the A1's hips are damped 1
/// N·m·s/rad, its thighs and knees 2, every joint has 0.2 N·m of friction
/// loss; the Go2's joints are all alike.
#[test]
fn joints_share_the_damping_as_the_robot_file_gives_it() {
    let go2 = RobotConfig::go2();
    assert_eq!(go2.passive_levels(), [Some(2.0), Some(0.2)]);
    let (model, _) = go2.load_model(&[]).unwrap();
    let resolved = go2.resolve(&model).unwrap();
    assert!(resolved.passive_shares.iter().all(|&s| s == [1.0, 1.0]));
    // A file without them: every joint takes all of `sim.damping`.
    let bare = RobotConfig::parse(
        &go2_file(|t| t.replace("damping = 2.0\nfrictionloss = 0.2\n", "")),
        "my_robot.toml",
        None,
    )
    .unwrap();
    assert_eq!(bare.passive_levels(), [None, None]);
    let shares = bare.resolve(&model).unwrap().passive_shares;
    assert!(shares.iter().all(|&s| s == [1.0, 1.0]));
    let Some((a1, model)) = robot("a1") else {
        return;
    };
    assert_eq!(a1.passive_levels(), [Some(2.0), Some(0.2)]);
    let resolved = a1.resolve(&model).unwrap();
    for (j, share) in model.joints().zip(&resolved.passive_shares) {
        let damping = if j.name.ends_with("_hip_joint") {
            0.5
        } else {
            1.0
        };
        assert_eq!(*share, [damping, 1.0], "{}", j.name);
    }
}

/// The mirror's joint pairs and signs, derived from the names and axes,
/// against ones written by hand from each robot's description.
#[test]
fn mirror_pairs_match_hand_written_ones() {
    // (name, pairs in policy order: (joint, partner, angle flips)).
    let unitree = [
        ("FR_hip_joint", "FL_hip_joint", true),
        ("FR_thigh_joint", "FL_thigh_joint", false),
        ("FR_calf_joint", "FL_calf_joint", false),
        ("RR_hip_joint", "RL_hip_joint", true),
        ("RR_thigh_joint", "RL_thigh_joint", false),
        ("RR_calf_joint", "RL_calf_joint", false),
    ];
    let anymal = [
        ("LF_HAA", "RF_HAA", true),
        ("LF_HFE", "RF_HFE", false),
        ("LF_KFE", "RF_KFE", false),
        ("LH_HAA", "RH_HAA", true),
        ("LH_HFE", "RH_HFE", false),
        ("LH_KFE", "RH_KFE", false),
    ];
    let mut checked = 0;
    for (name, pairs) in [("go2", &unitree), ("a1", &unitree), ("anymal_b", &anymal)] {
        let Some((robot, model)) = robot(name) else {
            continue;
        };
        let cfg = EnvConfig {
            num_envs: 1,
            threads: 1,
            ..EnvConfig::preset("seed").unwrap().with_robot(robot)
        };
        let env = LocomotionEnv::new(&model, cfg).unwrap();
        let m = env.mirror().unwrap_or_else(|e| panic!("{name}: {e}"));
        let names = &env.robot().joint_names;
        let index = |n: &str| names.iter().position(|x| x == n).unwrap();
        for &(a, b, flips) in pairs {
            let (i, j) = (index(a), index(b));
            let sign = if flips { -1.0 } else { 1.0 };
            assert_eq!(
                (m.action_index[i], m.action_sign[i]),
                (j, sign),
                "{name}: {a}"
            );
            assert_eq!(
                (m.action_index[j], m.action_sign[j]),
                (i, sign),
                "{name}: {b}"
            );
        }
        checked += 1;
    }
    assert!(checked >= 1);
}

/// 16 worlds of every built-in robot under random actions for 1000 steps:
/// every observation and reward stays finite, and no world had to be reset
/// for a non-finite state.
#[test]
fn every_robot_stays_finite_for_1000_random_steps() {
    for name in ["go2", "a1", "anymal_b", "b1"] {
        let Some((robot, model)) = robot(name) else {
            continue;
        };
        let mut cfg = EnvConfig {
            num_envs: 16,
            threads: 2,
            ..EnvConfig::preset("seed").unwrap().with_robot(robot)
        };
        // Every term on, so the feet's and joints' terms are exercised too.
        let r = &mut cfg.rewards;
        r.feet_air_time = 1.0;
        r.foot_slip = -0.1;
        r.penalised_contact = -1.0;
        r.joint_limit = -1.0;
        r.joint_acceleration = -1e-7;
        r.foot_clearance = -10.0;
        r.trot = 0.5;
        let mut env = LocomotionEnv::new(&model, cfg).unwrap();
        // The diagonal pairs: mutual, and each foot's partner on the
        // other side and the other end (by the feet's names: their first
        // letters, F/R for the Go2 family's FL, L/R and F/H for ANYmal's LF).
        let feet = &env.robot().foot_names;
        let d = env.diagonal_feet();
        assert_eq!(d.len(), 4, "{name}");
        for (i, &j) in d.iter().enumerate() {
            assert_eq!(d[j], i, "{name}");
            let (a, b) = (feet[i].to_uppercase(), feet[j].to_uppercase());
            let (a, b) = (a.as_bytes(), b.as_bytes());
            assert!(
                a[0] != b[0] && a[1] != b[1],
                "{name}: {} ↔ {}",
                feet[i],
                feet[j]
            );
        }
        if name == "go2" {
            // FL, FR, RL, RR in the robot file: FL ↔ RR, FR ↔ RL.
            assert_eq!(d, [3, 2, 1, 0]);
        }
        let n = env.num_envs() * env.num_actions();
        let mut state = 12345u64;
        let mut actions = vec![0.0f32; n];
        let mut ended = 0;
        for _ in 0..1000 {
            for a in &mut actions {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                *a = ((state >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 2.0;
            }
            env.step(&actions).unwrap();
            assert!(env.observations().iter().all(|x| x.is_finite()), "{name}");
            assert!(env.rewards().iter().all(|x| x.is_finite()), "{name}");
            ended += env.episode_infos().len();
        }
        assert_eq!(env.nonfinite_resets(), 0, "{name}");
        // Random actions make robots fall: the terminations work.
        assert!(ended > 0, "{name}: no episode ended in 1000 steps");
    }
}
