//! A play session on terrain: the model message carries the height field
//! exactly (the page draws what the simulator collides with), each frame
//! the height scan's points where they read the ground, and the height
//! read-out is above the ground, not above z = 0.

use gait_env::config::GroundKind;
use gait_env::terrain::{Terrain, TerrainConfig, TileKind};
use gait_env::EnvConfig;
use gait_viewer::{play_config, Session};

fn stairs_session() -> (Session, Terrain) {
    let mut task = EnvConfig::preset("seed").unwrap();
    task.ground.kind = GroundKind::Terrain;
    task.ground.spawn_jitter = 0.0;
    let cfg = TerrainConfig {
        levels: 3,
        columns: 3,
        border_m: 1.0,
        ..TerrainConfig::default()
    };
    // Steps of 5 + 0.5 · 18 = 14 cm, eight down to each tile's platform.
    let terrain = Terrain::uniform(&cfg, TileKind::StairsUp, 0.5);
    let mut s = Session::with_terrain(
        gait_model::builtin::go2(),
        play_config(task, 2),
        None,
        Some(terrain.clone()),
    )
    .unwrap();
    s.place_on_tiles(&[(1, 1), (2, 1)]);
    (s, terrain)
}

#[test]
fn the_page_gets_the_field_and_the_scan_on_the_ground() {
    let (mut s, terrain) = stairs_session();
    let model = s.model_message(&[]);
    let t = &model["terrain"];
    let f = &terrain.field;
    assert_eq!(t["rows"], f.rows());
    assert_eq!(t["cols"], f.cols());
    // 1 m border + 3 tiles of 8 m at 0.1 m: 261 samples a side.
    assert_eq!((f.rows(), f.cols()), (261, 261));
    let bytes = data_encoding::BASE64
        .decode(t["heights_f32_base64"].as_str().unwrap().as_bytes())
        .unwrap();
    let heights: Vec<f32> = bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    assert_eq!(
        heights,
        f.heights(),
        "the page's heights are the simulator's"
    );
    assert_eq!(t["scan"]["points"], serde_json::json!([17, 11]));
    assert_eq!(t["scan"]["actor"], false);

    for _ in 0..25 {
        s.step().unwrap();
    }
    let frame = s.frame();
    for (e, centre) in [(0, [13.0, 13.0]), (1, [21.0, 13.0])] {
        let env = &frame["envs"][e];
        let base = env["bodies"][0].as_array().unwrap();
        let (bx, by) = (base[0].as_f64().unwrap(), base[1].as_f64().unwrap());
        // Standing where it was put: the centre of tile (level, column),
        // 1 m of border and half a tile in.
        assert!(
            (bx - centre[0]).abs() < 0.1 && (by - centre[1]).abs() < 0.1,
            "env {e} at {bx}, {by}"
        );
        let scan: Vec<f64> = env["scan"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert_eq!(scan.len(), 3 * 187);
        // Every point within the 1.6 × 1.0 m grid around the base (any
        // yaw), and, the platform being 3 m across, on it: 8 × 14 cm down.
        for p in scan.chunks_exact(3) {
            let r = (p[0] - bx).hypot(p[1] - by);
            assert!(r <= 0.8f64.hypot(0.5) + 1e-3, "{p:?}");
            assert!((p[2] + 8.0 * 0.14).abs() < 1e-3, "{p:?}");
        }
        // The corners span the grid's diagonal.
        let first = &scan[..3];
        let last = &scan[scan.len() - 3..];
        let diagonal = (first[0] - last[0]).hypot(first[1] - last[1]);
        assert!((diagonal - 1.6f64.hypot(1.0)).abs() < 2e-3, "{diagonal}");
        // Standing under PD about 0.3 m above the platform, 1.12 m down.
        let height = env["actual"][3].as_f64().unwrap();
        let z = base[2].as_f64().unwrap();
        assert!((0.2..0.4).contains(&height), "height {height}");
        assert!((z - (height - 1.12)).abs() < 0.02, "z {z}, height {height}");
    }
}

#[test]
fn on_the_plane_there_is_no_terrain_or_scan() {
    let cfg = play_config(EnvConfig::preset("seed").unwrap(), 1);
    let mut s = Session::new(gait_model::builtin::go2(), cfg, None).unwrap();
    assert!(s.model_message(&[])["terrain"].is_null());
    s.step().unwrap();
    assert!(s.frame()["envs"][0]["scan"].is_null());
}
