//! Terrain from the command line: `gait env --describe` of a task with a
//! height scan on terrain, and `gait eval --terrain` of the pretrained
//! (flat) policy on the courses.

use std::process::Command;

mod common;
use common::gait;

#[test]
fn describe_shows_the_scan_and_the_ground() {
    // `gait env --describe` on terrain with the scan to the actor, and `extra` settings.
    let describe = |extra: &[&str]| {
        let mut args = vec![
            "env",
            "--describe",
            "--set",
            "ground.kind=\"terrain\"",
            "--set",
            "observation.height_scan=\"actor\"",
        ];
        args.extend(extra);
        gait(&args)
    };
    let out = describe(&[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("observation (235 numbers"), "{text}");
    assert!(text.contains("48..235"), "{text}");
    assert!(text.contains("17 × 11 points over 1.6 × 1 m"), "{text}");
    // With the base velocity, it comes before the scan.
    let with_velocity = describe(&["--set", "observation.base_lin_vel=true"]);
    let v = String::from_utf8_lossy(&with_velocity.stdout);
    assert!(v.contains("observation (238 numbers"), "{v}");
    assert!(
        v.contains("48..51") && v.contains("base linear velocity"),
        "{v}"
    );
    assert!(v.contains("51..238"), "{v}");
    assert!(
        text.contains("ground: terrain, 10 levels × 20 columns of 8 m tiles"),
        "{text}"
    );
    // A scan for the critic without a privileged observation is refused by
    // the environment, naming the setting.
    let bad = gait(&[
        "env",
        "--describe",
        "--set",
        "observation.height_scan=\"sideways\"",
    ]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("height_scan"));
}

#[test]
fn a_training_presets_task_is_a_task_preset_too() {
    // `--preset rough` names the rough run's task: terrain, and the
    // policy's 280 numbers (SPEC's 48, one past frame of 6 + 3 × 12, the
    // base velocity's 3, the scan's 187).
    let out = gait(&["env", "--preset", "rough", "--describe"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("observation (280 numbers"), "{text}");
    assert!(text.contains("ground: terrain"), "{text}");
    let bad = gait(&["env", "--preset", "bumpy", "--describe"]);
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(!bad.status.success());
    assert!(
        err.contains("'bumpy'") && err.contains("genesis") && err.contains("rough"),
        "{err}"
    );
}

#[test]
fn the_pretrained_policy_on_the_terrain_courses() {
    let dir = std::env::temp_dir().join(format!("gait-eval-terrain-{}", std::process::id()));
    let out = Command::new(env!("CARGO_BIN_EXE_gait"))
        .args(["eval", "--terrain", "--envs", "2", "--json", "--out"])
        .arg(&dir)
        .env("GAIT_EVAL_DEBUG", "1")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // Two robots a course, spread over ±1 m: the first starts 0.5 m to the
    // right of the flat course's centre line (y = 3 m, the middle of the
    // first 6 m course), as its path (GAIT_EVAL_DEBUG) shows.
    assert_eq!(report["spread_m"], 1.0);
    let debug = String::from_utf8_lossy(&out.stderr);
    let y0: f64 = debug
        .lines()
        .find(|l| l.starts_with("path: course 0 t 0.0 s"))
        .and_then(|l| l.split(" y ").nth(1))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no start in\n{debug}"));
    assert!(
        (y0 - 2.5).abs() < 0.01,
        "the first robot starts at y = {y0}"
    );
    let courses = report["courses"].as_array().unwrap();
    let names: Vec<&str> = courses
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "flat",
            "stairs up 10 cm",
            "stairs up 15 cm",
            "stairs down 10 cm",
            "stairs down 15 cm",
            "slope 20°",
            "rough 5 cm",
            "obstacles 10 cm"
        ]
    );
    for c in courses {
        let (s, f) = (
            c["success_rate"].as_f64().unwrap(),
            c["fall_rate"].as_f64().unwrap(),
        );
        assert!(
            (0.0..=1.0).contains(&s) && (0.0..=1.0).contains(&f) && s + f <= 1.0,
            "{c}"
        );
        // Every robot set off along its course (the flat policy walks).
        assert!(c["mean_progress_m"].as_f64().unwrap() > 0.3, "{c}");
    }
    // On the flat course the pretrained policy crosses: the courses' field,
    // spawn and scoring hold for a robot that walks.
    assert!(
        courses[0]["success_rate"].as_f64().unwrap() >= 0.99,
        "{}",
        courses[0]
    );
    assert!(dir.join("eval_terrain_model.json").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_exported_terrain_is_the_same_surface_in_mujoco() {
    let dir = std::env::temp_dir().join(format!("gait-export-terrain-{}", std::process::id()));
    let out = gait(&["export", "--terrain", dir.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("terrain.json")).unwrap()).unwrap();
    assert_eq!(meta["tiles"].as_array().unwrap().len(), 200);
    // MuJoCo's binary height field: int32 rows, int32 columns, float32 samples.
    let bin = std::fs::read(dir.join("terrain.bin")).unwrap();
    let (rows, cols) = (
        meta["rows"].as_u64().unwrap() as usize,
        meta["cols"].as_u64().unwrap() as usize,
    );
    assert_eq!(
        i32::from_le_bytes(bin[..4].try_into().unwrap()) as usize,
        rows
    );
    assert_eq!(
        i32::from_le_bytes(bin[4..8].try_into().unwrap()) as usize,
        cols
    );
    assert_eq!(bin.len(), 8 + 4 * rows * cols);
    // MuJoCo itself, casting rays at the probe points.
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../tools/check_terrain_mujoco.py"
    );
    match Command::new("python3").arg(script).arg(&dir).output() {
        // It printed its report (a missing `mujoco` exits 1 too, silently).
        Ok(o) if String::from_utf8_lossy(&o.stdout).contains("max_height_error_m") => {
            let report = String::from_utf8_lossy(&o.stdout);
            eprintln!("{report}");
            assert!(o.status.success(), "MuJoCo sees another surface: {report}");
        }
        other => {
            let why = format!("python3 with mujoco did not run: {other:?}");
            assert!(
                std::env::var_os("GAIT_REQUIRE_PYTHON_READERS").is_none(),
                "{why}"
            );
            eprintln!("skipped: {why}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn play_names_the_grounds_it_knows() {
    for (spec, why) in [
        ("stairs", "stepping_stones, gap"),
        ("stairs_up:2", "the difficulty is a number from 0 to 1"),
        ("grid:0.5", "expected plane, grid, courses"),
    ] {
        let out = gait(&["play", "--stand", "--port", "0", "--terrain", spec]);
        assert!(!out.status.success(), "{spec} was taken");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains(&format!("--terrain '{spec}'")) && err.contains(why),
            "{spec}: {err}"
        );
    }
}

#[test]
fn eval_levels_refuses_a_policy_trained_on_a_plane() {
    // The pretrained Go2 learned on the plane: it has no curriculum to run.
    let out = gait(&["eval", "--levels", "1", "--envs", "4"]);
    assert!(!out.status.success(), "a flat policy was taken");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("policies/go2/model.safetensors")
            && err.contains("trained on a plane")
            && err.contains("ground.kind"),
        "{err}"
    );
    let out = gait(&["eval", "--as-trained"]);
    assert!(!out.status.success(), "--as-trained was taken alone");
    assert!(String::from_utf8_lossy(&out.stderr).contains("--levels"));
}
