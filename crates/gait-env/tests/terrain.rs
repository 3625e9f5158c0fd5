//! The environment on terrain: robots spread over the tiles and standing
//! on them, heights measured from the ground, the height scan's values and
//! layout on known ground, the curriculum moving a robot's tile.

use gait_env::config::{GroundKind, ScanUse};
use gait_env::terrain::{Course, Terrain, TerrainConfig};
use gait_env::{EnvConfig, LocomotionEnv};

fn small_terrain() -> TerrainConfig {
    TerrainConfig {
        levels: 4,
        columns: 5,
        tile_m: 4.0,
        border_m: 2.0,
        platform_m: 2.0,
        max_init_level: 2,
        ..TerrainConfig::default()
    }
}

fn config(n: usize) -> EnvConfig {
    let mut cfg = EnvConfig {
        num_envs: n,
        threads: 1,
        ..EnvConfig::preset("seed").unwrap()
    };
    cfg.ground.kind = GroundKind::Terrain;
    cfg.ground.terrain = small_terrain();
    cfg
}

#[test]
fn robots_spread_over_the_columns_and_stand_on_their_tiles() {
    let go2 = gait_model::builtin::go2();
    let n = 40;
    let cfg = config(n);
    let env = LocomotionEnv::new(&go2, cfg.clone()).unwrap();
    let t = env.terrain().expect("on terrain");
    let mut per_column = [0usize; 5];
    for e in 0..n {
        let (level, column) = env.tile_of(e);
        per_column[column] += 1;
        assert!(level <= 2, "start levels are 0..=max_init_level: {level}");
        let tile = t.tile(level, column);
        let q = env.state(e).0;
        // Within the spawn jitter of the tile's centre, the start height
        // above the highest ground near it.
        assert!((q[0] as f64 - tile.origin[0]).abs() <= cfg.ground.spawn_jitter + 1e-4);
        assert!((q[1] as f64 - tile.origin[1]).abs() <= cfg.ground.spawn_jitter + 1e-4);
        let top = t.field.max_near(q[0] as f64, q[1] as f64, 0.3);
        assert!(
            (q[2] as f64 - top - cfg.robot.init_height).abs() < 1e-4,
            "{q:?}"
        );
    }
    assert_eq!(per_column, [8; 5]);
}

#[test]
fn the_scan_reads_the_ground_under_a_yaw_aligned_grid() {
    // A course whose stairs rise 10 cm a tread along +x from 1 m ahead.
    let go2 = gait_model::builtin::go2();
    let mut cfg = config(1);
    cfg.observation.height_scan = ScanUse::Actor;
    cfg.episode.init_joint_noise = 0.0;
    cfg.episode.init_velocity_noise = 0.0;
    cfg.ground.spawn_jitter = 0.0;
    let terrain = Terrain::courses(&[Course::StairsUp(0.1)], 0.1, 1);
    let origin = terrain.tile(0, 0).origin;
    let mut env = LocomotionEnv::with_terrain(&go2, cfg.clone(), Some(terrain)).unwrap();
    assert_eq!(env.obs_dim(), 48 + 187);
    // Put the base 1.3 m along the course, 0.35 m up, turned 90° left
    // (facing +y): the scan's x runs along world +y (the same ground
    // throughout), its y along world −x (the first steps).
    let (mut q, v) = (env.state(0).0.to_vec(), vec![0.0f32; 18]);
    let ahead = 1.3;
    q[0] = (origin[0] + ahead) as f32;
    q[1] = origin[1] as f32;
    q[2] = 0.35;
    let half = std::f32::consts::FRAC_PI_4;
    q[3..7].copy_from_slice(&[0.0, 0.0, half.sin(), half.cos()]);
    env.set_state(0, &q, &v);
    env.refresh_observations();
    let scan = &env.observations()[48..];
    let sc = &cfg.observation.scan;
    let mut checked = 0;
    let mut heights = std::collections::BTreeSet::new();
    for (k, &got) in scan.iter().enumerate().take(sc.len()) {
        let [px, py] = sc.point(k);
        // World offset of the point: R(90°) (px, py) = (−py, px).
        let x = origin[0] + ahead - py;
        // The course: flat up to 1 m ahead of the start, then 10 cm a 0.3 m tread.
        let d = x - origin[0] - 1.0;
        let ground = if d < 0.0 {
            0.0
        } else {
            0.1 * ((d / 0.3).floor() + 1.0).min(10.0)
        };
        let want = ((0.35 - ground - 0.5).clamp(-1.0, 1.0) * 5.0) as f32;
        // The points fall on the field's samples (0.1 m apart, as the
        // scan's), where the field is the profile; those exactly on a step's
        // edge could round either way and are skipped.
        let edge = (d / 0.3).fract().min(1.0 - (d / 0.3).fract()) * 0.3;
        if d > -0.01 && edge < 0.01 {
            continue;
        }
        assert!(
            (got - want).abs() < 1e-4,
            "point {k} ({px}, {py}): {got} vs {want}"
        );
        checked += 1;
        heights.insert((ground * 100.0).round() as i64);
    }
    // Most points away from a riser, on the floor and on three steps.
    assert!(checked >= 80, "{checked} points checked");
    assert!(heights.len() >= 3, "{heights:?}");
    // Off: no scan, SPEC's 48.
    let mut off = cfg;
    off.observation.height_scan = ScanUse::Off;
    assert_eq!(LocomotionEnv::new(&go2, off).unwrap().obs_dim(), 48);
}

#[test]
fn a_scan_for_the_critic_needs_the_privileged_observation() {
    let go2 = gait_model::builtin::go2();
    let mut cfg = config(1);
    cfg.observation.height_scan = ScanUse::Critic;
    let err = LocomotionEnv::new(&go2, cfg.clone())
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("observation.privileged"), "{err}");
    cfg.observation.privileged = true;
    let env = LocomotionEnv::new(&go2, cfg).unwrap();
    assert_eq!(env.obs_dim(), 48);
    assert_eq!(env.privileged_dim(), 20 + 187);
}

/// With observation noise on, the policy's scan carries ±0.1 m per point and
/// the privileged critic's reads the ground as it is: on flat ground with the
/// base 0.35 m up, every critic point is (0.35 − 0 − 0.5) × 5 = −0.75.
#[test]
fn the_critic_reads_the_scan_without_the_sensor_noise() {
    let go2 = gait_model::builtin::go2();
    let mut cfg = config(1);
    cfg.observation.height_scan = ScanUse::Both;
    cfg.observation.privileged = true;
    cfg.observation.noise = true;
    cfg.ground.spawn_jitter = 0.0;
    let terrain = Terrain::courses(&[Course::Flat], 0.1, 1);
    let origin = terrain.tile(0, 0).origin;
    let mut env = LocomotionEnv::with_terrain(&go2, cfg.clone(), Some(terrain)).unwrap();
    let (mut q, v) = (env.state(0).0.to_vec(), vec![0.0f32; 18]);
    q[0] = (origin[0] + 0.5) as f32;
    q[1] = origin[1] as f32;
    q[2] = 0.35;
    q[3..7].copy_from_slice(&[0.0, 0.0, 0.0, 1.0]);
    env.set_state(0, &q, &v);
    env.refresh_observations();
    let n = cfg.observation.scan.len();
    let critic = &env.privileged()[env.privileged_dim() - n..];
    let actor = &env.observations()[env.obs_dim() - n..];
    for (k, (&c, &a)) in critic.iter().zip(actor).enumerate() {
        assert!((c + 0.75).abs() < 1e-5, "critic point {k}: {c}");
        assert!((a + 0.75).abs() <= 0.5 + 1e-5, "policy point {k}: {a}");
    }
    // The policy's points are noisy: spread over most of ±0.5.
    let (lo, hi) = actor
        .iter()
        .fold((f32::MAX, f32::MIN), |(lo, hi), &a| (lo.min(a), hi.max(a)));
    assert!(hi - lo > 0.6, "policy scan spread {lo}..{hi}");
    // The critic then reads the policy's observation up to its scan (48
    // numbers for the Go2 here) and the clean scan at the privileged end.
    assert_eq!(env.obs_dim(), 48 + n);
    assert_eq!(env.critic_obs_dim(), 48);
    // With the scan on one side only, the critic reads the whole observation.
    for (scan, obs) in [(ScanUse::Actor, 48 + n), (ScanUse::Critic, 48)] {
        let mut one = cfg.clone();
        one.observation.height_scan = scan;
        let terrain = Terrain::courses(&[Course::Flat], 0.1, 1);
        let env = LocomotionEnv::with_terrain(&go2, one, Some(terrain)).unwrap();
        assert_eq!(
            (env.obs_dim(), env.critic_obs_dim()),
            (obs, obs),
            "{scan:?}"
        );
    }
}

#[test]
fn the_base_height_is_measured_from_the_ground_under_it() {
    // On a 10 cm landing (stairs down start there) the height term sees
    // the base's height above the landing: standing there scores as on
    // the plane.
    let go2 = gait_model::builtin::go2();
    let mut cfg = config(1);
    cfg.observation.privileged = true;
    cfg.episode.init_joint_noise = 0.0;
    cfg.episode.init_velocity_noise = 0.0;
    cfg.ground.spawn_jitter = 0.0;
    let terrain = Terrain::courses(&[Course::StairsDown(0.1)], 0.1, 1);
    let landing = terrain.tile(0, 0).origin[2];
    assert!((landing - 1.0).abs() < 1e-6, "ten 10 cm steps: {landing}");
    let env = LocomotionEnv::with_terrain(&go2, cfg.clone(), Some(terrain)).unwrap();
    assert!((env.ground_height(0) - 1.0).abs() < 1e-6);
    let q = env.state(0).0;
    assert!((q[2] as f64 - 1.0 - cfg.robot.init_height).abs() < 1e-5);
    // The privileged base height: (z − ground − nominal) × 4.
    let want = 4.0 * (q[2] as f64 - 1.0 - cfg.robot.nominal_height);
    assert!((env.privileged()[3] as f64 - want).abs() < 1e-4);
}

#[test]
fn the_curriculum_moves_a_robot_up_after_it_walks_out_of_its_tile() {
    let go2 = gait_model::builtin::go2();
    let mut cfg = config(1);
    cfg.episode.init_joint_noise = 0.0;
    cfg.episode.init_velocity_noise = 0.0;
    cfg.ground.spawn_jitter = 0.0;
    cfg.commands.held = true;
    let mut env = LocomotionEnv::new(&go2, cfg.clone()).unwrap();
    let (level, column) = env.tile_of(0);
    assert!(level < 3);
    // Teleport the robot 3 m (over half a 4 m tile) from its start, tipped
    // over so that the episode ends at the next step.
    let (q, v) = env.state(0);
    let (mut q, v) = (q.to_vec(), v.to_vec());
    q[0] += 3.0;
    q[3..7].copy_from_slice(&[1.0, 0.0, 0.0, 0.0]);
    env.set_state(0, &q, &v);
    env.step(&[0.0; 12]).unwrap();
    assert!(env.terminated()[0]);
    assert_eq!(env.tile_of(0), (level + 1, column));
    let t = env.terrain().unwrap();
    let tile = *t.tile(level + 1, column);
    let q = env.state(0).0;
    assert!((q[0] as f64 - tile.origin[0]).abs() < 1e-4);
    assert!((env.mean_terrain_level().unwrap() - (level + 1) as f64).abs() < 1e-12);
    assert_eq!(
        env.last_level_move(0),
        Some(gait_env::terrain::LevelMove::Up)
    );
    let kind = t.config.kind_of_column(column);
    assert_eq!(
        env.mean_terrain_level_by_kind(),
        vec![(kind, (level + 1) as f64)]
    );
}

#[test]
fn the_mirror_of_a_scan_is_the_scan_of_the_mirrored_robot() {
    // Ground symmetric about y = 3: z = 0.2 sin(x) cos(y − 3).
    let (rows, cols, s) = (61, 61, 0.1);
    let heights = (0..rows * cols)
        .map(|i| {
            let (x, y) = ((i % cols) as f64 * s, (i / cols) as f64 * s);
            (0.2 * x.sin() * (y - 3.0).cos()) as f32
        })
        .collect();
    let field =
        gait_sim::heightfield::HeightField::new(rows, cols, s, [0.0, 0.0], heights).unwrap();
    let terrain = Terrain {
        field,
        tiles: vec![gait_env::terrain::Tile {
            level: 0,
            column: 0,
            kind: gait_env::terrain::TileKind::SlopeUp,
            difficulty: 0.0,
            origin: [3.0, 3.0, 0.0],
        }],
        config: TerrainConfig {
            levels: 1,
            columns: 1,
            ..TerrainConfig::default()
        },
    };
    let go2 = gait_model::builtin::go2();
    let mut cfg = config(2);
    cfg.observation.height_scan = ScanUse::Actor;
    let mut env = LocomotionEnv::with_terrain(&go2, cfg, Some(terrain)).unwrap();
    let mirror = env.mirror().unwrap().clone();
    let d = env.obs_dim();
    assert_eq!(mirror.observation_index.len(), d);
    // A robot left of the line heading 0.4 rad left; its mirror right of
    // it heading 0.4 rad right.
    let q_at = |y: f32, yaw: f32| {
        let mut q = env.state(0).0.to_vec();
        q[0] = 2.7;
        q[1] = y;
        q[2] = 0.4;
        q[3..7].copy_from_slice(&[0.0, 0.0, (yaw / 2.0).sin(), (yaw / 2.0).cos()]);
        q
    };
    let (a, b) = (q_at(3.35, 0.4), q_at(2.65, -0.4));
    env.set_state(0, &a, &[0.0; 18]);
    env.set_state(1, &b, &[0.0; 18]);
    env.refresh_observations();
    let obs = env.observations();
    let scan_start = 48;
    let mut varied = false;
    for i in scan_start..d {
        let want = mirror.observation_sign[i] * obs[mirror.observation_index[i]];
        // Up to the field's triangles: each cell's diagonal runs one way,
        // so between samples a point and its mirror see the surface
        // interpolated on different triangles, each within ½ · diameter² ·
        // max‖∇²z‖ = ½ · 0.02 · 0.2 = 2 mm of it (0.01 after the scan's
        // scale of 5), against the 20 cm the scan spans here.
        assert!(
            (obs[d + i] - want).abs() < 0.01,
            "scan entry {}: {} vs {want}",
            i - scan_start,
            obs[d + i]
        );
        varied |= (obs[i] - obs[scan_start]).abs() > 0.5;
    }
    assert!(varied, "the ground under the scan varies");
}

/// The curriculum compares the distance walked with where the commands
/// led, not with their path's length: a robot commanded 2 m ahead and then
/// 1 m back, which ends 1 m ahead, tracked them and keeps its level; one
/// that ends where it started goes down.
#[test]
fn the_curriculum_demotes_by_the_commanded_displacement_not_the_path() {
    let go2 = gait_model::builtin::go2();
    let mut cfg = config(16);
    cfg.episode.init_joint_noise = 0.0;
    cfg.episode.init_velocity_noise = 0.0;
    cfg.ground.spawn_jitter = 0.0;
    cfg.commands.held = true;
    let steps_per_s = (1.0 / cfg.sim.dt).round() as usize;
    for (ends_at, demoted) in [(1.0, false), (0.0, true)] {
        let mut env = LocomotionEnv::new(&go2, cfg.clone()).unwrap();
        let w = (0..16)
            .find(|&w| env.tile_of(w).0 >= 1)
            .expect("a robot above the lowest level");
        let (level, column) = env.tile_of(w);
        let start = env.state(w).0.to_vec();
        let [x, y, z, qw] = [start[3], start[4], start[5], start[6]].map(|c| c as f64);
        let yaw = (2.0 * (qw * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
        for (speed, seconds) in [(1.0, 2), (-1.0, 1)] {
            env.set_command(w, [speed, 0.0, 0.0, 0.3]);
            for _ in 0..seconds * steps_per_s {
                env.step(&vec![0.0; 12 * 16]).unwrap();
            }
        }
        // Put it `ends_at` along its heading from the start, tipped over
        // so that the episode ends at the next step.
        let (q, v) = env.state(w);
        let (mut q, v) = (q.to_vec(), v.to_vec());
        q[0] = start[0] + (ends_at * yaw.cos()) as f32;
        q[1] = start[1] + (ends_at * yaw.sin()) as f32;
        q[3..7].copy_from_slice(&[1.0, 0.0, 0.0, 0.0]);
        env.set_state(w, &q, &v);
        env.step(&vec![0.0; 12 * 16]).unwrap();
        assert!(env.terminated()[w]);
        let expected = if demoted { level - 1 } else { level };
        assert_eq!(
            env.tile_of(w),
            (expected, column),
            "ended {ends_at} m ahead of a 1 m commanded displacement (3 m path)"
        );
    }
}
