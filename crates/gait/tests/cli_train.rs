//! `gait train` and `gait eval` end to end on the `tiny` preset: a run
//! folder with config, checkpoints, TensorBoard events and metrics.csv;
//! resume continues the iteration count; Ctrl-C saves; eval runs on the
//! result; bad settings are named.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn gait() -> Command {
    Command::new(env!("CARGO_BIN_EXE_gait"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("gait-cli-train-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn run_ok(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn csv_rows(dir: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    text.lines()
        .map(|l| l.split(',').map(String::from).collect())
        .collect()
}

#[test]
fn train_resume_and_eval_the_tiny_preset() {
    let dir = scratch("run");
    let out = run_ok(
        gait()
            .args([
                "train",
                "--preset",
                "tiny",
                "--iterations",
                "2",
                "--run-dir",
            ])
            .arg(&dir),
    );
    assert!(out.contains("Learning iteration 2/2"), "{out}");
    for file in [
        "config.toml",
        "model_2.safetensors",
        "metrics.csv",
        "learning_curve.png",
    ] {
        assert!(dir.join(file).exists(), "{file} missing");
    }
    let events = std::fs::read_dir(&dir)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .contains("tfevents")
        })
        .count();
    assert_eq!(events, 1);
    let rows = csv_rows(&dir);
    assert_eq!(rows.len(), 3, "header and two iterations");
    let col = |name: &str| rows[0].iter().position(|c| c == name).unwrap();
    for row in &rows[1..] {
        for name in ["value_loss", "surrogate_loss", "mean_std"] {
            let x: f64 = row[col(name)].parse().unwrap();
            assert!(x.is_finite(), "{name} = {x}");
        }
    }

    // Resume to 4: iterations 3 and 4 follow on.
    let out = run_ok(
        gait()
            .args(["train", "--iterations", "4", "--resume"])
            .arg(&dir),
    );
    assert!(out.contains("Learning iteration 4/4"), "{out}");
    assert!(dir.join("model_4.safetensors").exists());
    let rows = csv_rows(&dir);
    let iterations: Vec<&str> = rows[1..].iter().map(|r| r[0].as_str()).collect();
    assert_eq!(iterations, ["1", "2", "3", "4"]);
    // The run's clock goes on over the resume: the seconds before it come
    // from the checkpoint, so the ETA (the run's seconds over its
    // iterations, `IterationRecord::eta_s`) keeps the run's pace.
    let elapsed: Vec<f64> = rows[1..]
        .iter()
        .map(|r| r[col("elapsed_s")].parse().unwrap())
        .collect();
    assert!(
        elapsed.windows(2).all(|w| w[1] > w[0]),
        "elapsed_s restarted at the resume: {elapsed:?}"
    );

    // --print-config with --resume prints the run's own config (its end
    // moved) and trains nothing; settings the run would not follow are
    // refused, naming its config.toml.
    let printed = run_ok(
        gait()
            .args(["train", "--iterations", "9", "--print-config", "--resume"])
            .arg(&dir),
    );
    assert!(printed.contains("iterations = 9"), "{printed}");
    assert!(!dir.join("model_5.safetensors").exists());
    assert_eq!(csv_rows(&dir).len(), 5, "--print-config trained");
    let out = gait()
        .args(["train", "--set", "ppo.learning_rate=1e-4", "--resume"])
        .arg(&dir)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("config.toml") && err.contains("--set"),
        "{err}"
    );

    // Eval on the result: every scenario reported, numbers finite.
    let json = run_ok(
        gait()
            .args(["eval", "--envs", "2", "--json", "--checkpoint"])
            .arg(dir.join("model_4.safetensors")),
    );
    let report: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(report["iteration"], 4);
    assert_eq!(report["scenarios"].as_array().unwrap().len(), 14);
    for key in [
        "lin_vel_error",
        "yaw_rate_error",
        "fall_rate",
        "standing_height_m",
    ] {
        assert!(report[key].as_f64().unwrap().is_finite(), "{key}");
    }
    assert!(dir.join("eval_model_4.json").exists());
    let (w, h) = png_size(&dir.join("eval_model_4_velocity.png"));
    // 3 columns of 400 px; one row of 270 px per 3 velocity scenarios and a title.
    assert_eq!(w, 1200);
    assert!(h > 270 * 3 && (h - 34) % 270 == 0, "{h}");
    // `gait plot` redraws both figures from the files (eval's 0.2 s traces).
    let redrawn = dir.join("redrawn.png");
    run_ok(
        gait()
            .args(["plot", "eval"])
            .arg(dir.join("eval_model_4.json"))
            .arg("-o")
            .arg(&redrawn),
    );
    assert_eq!(png_size(&redrawn), (w, h));
    run_ok(
        gait()
            .args(["plot", "curve"])
            .arg(&dir)
            .arg("-o")
            .arg(&redrawn),
    );
    assert_eq!(
        png_size(&redrawn).0,
        3 * 460,
        "return, length and tracking panels"
    );
    // A file that is not an eval report is named, with what it lacks.
    let bad = dir.join("config.toml");
    let out = gait().args(["plot", "eval"]).arg(&bad).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("config.toml") && err.contains("not JSON"),
        "{err}"
    );
    let metrics_only = dir.join("eval_model_4.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&metrics_only).unwrap()).unwrap();
    v.as_object_mut().unwrap().remove("velocity_traces");
    let stripped = dir.join("stripped.json");
    std::fs::write(&stripped, v.to_string()).unwrap();
    let out = gait()
        .args(["plot", "eval"])
        .arg(&stripped)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("stripped.json") && err.contains("velocity_traces"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap();
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    let info = decoder.read_info().unwrap().info().clone();
    (info.width, info.height)
}

#[test]
fn ctrl_c_saves_a_checkpoint_and_exits_cleanly() {
    let dir = scratch("ctrlc");
    let child = gait()
        .args([
            "train",
            "--preset",
            "tiny",
            "--iterations",
            "100000",
            "--run-dir",
        ])
        .arg(&dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait for the first iterations to be logged.
    let start = Instant::now();
    while csv_rows_if_any(&dir) < 3 {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "training did not start"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let out = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("interrupted: saved"), "{stdout}");
    let saved = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with("model_"))
        .count();
    assert!(saved >= 1);
    std::fs::remove_dir_all(&dir).unwrap();
}

fn csv_rows_if_any(dir: &Path) -> usize {
    std::fs::read_to_string(dir.join("metrics.csv")).map_or(0, |t| t.lines().count())
}

#[test]
fn bad_training_settings_are_named() {
    let out = gait()
        .args([
            "train",
            "--preset",
            "tiny",
            "--print-config",
            "--set",
            "ppo.learning_rat=1",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("learning_rat"), "{err}");
    let out = gait().args(["train", "--preset", "fast"]).output().unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown training preset 'fast'"));
    let out = run_ok(gait().args(["train", "--preset", "tiny", "--print-config"]));
    let parsed: toml::Value = toml::from_str(&out).unwrap();
    assert_eq!(parsed["env"]["num_envs"].as_integer(), Some(16));
    // The default preset's stages read back as written.
    let out = run_ok(gait().args(["train", "--print-config"]));
    let parsed: toml::Value = toml::from_str(&out).unwrap();
    let stages = parsed["run"]["stages"].as_array().unwrap();
    let names: Vec<_> = stages.iter().map(|s| s["name"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        [
            "jumps",
            "full commands",
            "randomisation",
            "damping to 1.5, pushes",
            "damping to 2.5",
            "seed kernel"
        ]
    );
    assert_eq!(
        stages[0]["env"]["commands"]["jump_rate"].as_float(),
        Some(0.1)
    );
    assert_eq!(
        stages[1]["env"]["commands"]["vx"].as_array().unwrap()[1].as_float(),
        Some(2.0)
    );
    assert_eq!(
        stages[2]["env"]["randomization"]["damping"]["range"]
            .as_array()
            .unwrap()[1]
            .as_float(),
        Some(0.5)
    );
    assert_eq!(
        stages[5]["env"]["rewards"]["kernel"].as_str(),
        Some("sigma_squared")
    );
}

/// Stages change the task from their iteration on, over a resume too, and
/// the checkpoint records the task as it ran; a stage's bad key or order is
/// named.
#[test]
fn training_stages_change_the_task_from_their_iteration() {
    let dir = scratch("stages");
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.with_extension("toml");
    std::fs::write(
        &config,
        "[[run.stages]]\n\
         name = \"jumps\"\n\
         from_iteration = 2\n\
         [run.stages.env]\n\
         commands.jump_rate = 0.5\n\
         episode.jump_max_tilt_deg = 30.0\n\
         rewards.trot = 0.2\n",
    )
    .unwrap();
    let run_dir = dir.join("run");
    let train = |iterations: &str, resume: bool| {
        let mut cmd = gait();
        cmd.args(["train", "--preset", "tiny", "--iterations", iterations]);
        if resume {
            cmd.arg("--resume").arg(&run_dir);
        } else {
            cmd.arg("--config")
                .arg(&config)
                .arg("--run-dir")
                .arg(&run_dir);
        }
        let out = cmd.output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let task_of = |it: u64| {
        let path = run_dir.join(format!("model_{it}.safetensors"));
        let (_, info) = gait_learner::Ppo::load_checkpoint(&path, 16).unwrap();
        let env: gait_env::EnvConfig = toml::from_str(&info.extra["env_config"]).unwrap();
        env
    };
    let log = train("2", false);
    assert!(!log.contains("stage 'jumps' begins"), "{log}");
    let before = task_of(2);
    assert_eq!(
        before.commands.jump_rate, 0.05,
        "the tiny preset's own rate"
    );
    assert_eq!(before.episode.jump_max_tilt_deg, 10.0);
    // Iteration 3 is the first with from_iteration = 2 iterations done.
    let log = train("4", true);
    assert!(log.contains("iteration 3: stage 'jumps' begins"), "{log}");
    let after = task_of(4);
    assert_eq!(after.commands.jump_rate, 0.5);
    assert_eq!(after.episode.jump_max_tilt_deg, 30.0);
    assert_eq!(after.sim, before.sim);
    // A term weighted only by a stage has its column from the first row
    // (every row the same columns); an unweighted new term has none.
    let rows = csv_rows(&run_dir);
    let trot = rows[0].iter().position(|c| c == "episode_trot");
    assert!(trot.is_some(), "{:?}", rows[0]);
    assert!(!rows[0].iter().any(|c| c == "episode_foot_clearance"));
    assert!(rows.iter().all(|r| r.len() == rows[0].len()));

    // A config refused when it is read: its error message.
    let refused = |text: &str| {
        std::fs::write(&config, text).unwrap();
        let out = gait()
            .args(["train", "--preset", "tiny", "--print-config", "--config"])
            .arg(&config)
            .output()
            .unwrap();
        assert!(!out.status.success());
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    // A key the task does not have, named with its stage.
    let err = refused(
        "[[run.stages]]\nname = \"jumps\"\nfrom_iteration = 2\n\
         [run.stages.env]\ncommands.jump_rat = 0.5\n",
    );
    assert!(
        err.contains("run.stages[0] ('jumps')") && err.contains("jump_rat"),
        "{err}"
    );
    // Stages out of iteration order.
    let err = refused(
        "[[run.stages]]\nname = \"late\"\nfrom_iteration = 5\n[run.stages.env]\n\
         [[run.stages]]\nname = \"early\"\nfrom_iteration = 1\n[run.stages.env]\n",
    );
    assert!(
        err.contains("'early'") && err.contains("iteration order"),
        "{err}"
    );
    // A stage may not rebuild the robot: refused before any training.
    let err = refused(
        "[[run.stages]]\nname = \"stiff\"\nfrom_iteration = 1\n\
         [run.stages.env]\nsim.substeps = 8\n",
    );
    assert!(err.contains("`sim`"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_file(&config);
}
