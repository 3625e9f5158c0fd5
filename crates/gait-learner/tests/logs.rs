//! Training logs: TensorBoard itself reads the event file (when Python's
//! `tensorboard` is installed; CI installs it and sets
//! `GAIT_REQUIRE_PYTHON_READERS`), and `metrics.csv` has one row per
//! iteration, appended to on resumption.

mod common;

use common::python_reader;
use gait_learner::{IterationRecord, TrainingLog, UpdateStats};

fn record(iteration: u64) -> IterationRecord {
    IterationRecord {
        iteration,
        last_iteration: 10,
        steps: 1000,
        total_steps: 1000 * iteration,
        collection_s: 0.5,
        learning_s: 0.25,
        elapsed_s: 0.75 * iteration as f64,
        update: UpdateStats {
            value_loss: 0.125 * iteration as f64,
            surrogate_loss: -0.01,
            entropy: 17.0,
            kl: 0.01,
            learning_rate: 1e-3,
            mean_std: 0.875,
            symmetry_loss: Some(0.0625),
        },
        mean_reward: Some(iteration as f64 * 2.0),
        mean_episode_length: Some(100.0),
        episode_terms: vec![("tracking_lin_vel".into(), Some(0.5 + iteration as f64))],
    }
}

/// Iteration 1 of a run in which no episode has finished yet: no means.
fn before_any_episode_ends() -> IterationRecord {
    IterationRecord {
        mean_reward: None,
        mean_episode_length: None,
        episode_terms: vec![("tracking_lin_vel".into(), None)],
        ..record(1)
    }
}

const READ_EVENTS: &str = r#"
import sys, json
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
acc = EventAccumulator(sys.argv[1])
acc.Reload()
out = {tag: [[e.step, e.value] for e in acc.Scalars(tag)] for tag in acc.Tags()["scalars"]}
print(json.dumps(out))
"#;

#[test]
fn tensorboard_reads_the_events_under_rsl_rl_tags_and_the_csv_has_a_row_per_iteration() {
    let dir = std::env::temp_dir().join(format!("gait-logs-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    {
        let mut log = TrainingLog::open(&dir).unwrap();
        log.record(&before_any_episode_ends()).unwrap();
        for it in 2..=3 {
            log.record(&record(it)).unwrap();
        }
    }
    // A resumed run: a second event file, the CSV appended to.
    {
        let mut log = TrainingLog::open(&dir).unwrap();
        log.record(&record(4)).unwrap();
    }
    let csv = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 5, "{csv}");
    assert!(lines[0].starts_with("iteration,total_steps,"));
    assert!(lines[0].ends_with(",episode_tracking_lin_vel"));
    assert!(lines[4].starts_with("4,4000,3.000,1333.3,"), "{}", lines[4]);
    assert!(lines[4].ends_with(",8,100,0.0625,4.5"), "{}", lines[4]);
    // Before an episode ends the means are empty cells, not NaN.
    assert!(lines[1].ends_with(",,,0.0625,"), "{}", lines[1]);
    let first = before_any_episode_ends().console_block();
    assert!(!first.contains("Mean episode"), "{first}");

    let block = record(2).console_block();
    for text in [
        "Learning iteration 2/10",
        "Computation: 1333 steps/s (collection: 0.500s, learning 0.250s)",
        "Value function loss: 0.2500",
        "Symmetry loss: 0.0625",
        "Mean episode tracking_lin_vel: 2.5000",
        "ETA: 6.0s",
    ] {
        assert!(block.contains(text), "{text:?} missing from\n{block}");
    }

    // Each event file read by TensorBoard: the first run's holds iterations 1–3.
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().contains("tfevents"))
        .collect();
    files.sort();
    assert!(!files.is_empty());
    let Some(json) = python_reader(READ_EVENTS, &dir) else {
        std::fs::remove_dir_all(&dir).unwrap();
        return;
    };
    let scalars: serde_json::Value = serde_json::from_str(&json).unwrap();
    for tag in [
        "Loss/value_function",
        "Loss/surrogate",
        "Loss/entropy",
        "Loss/symmetry",
        "Loss/learning_rate",
        "Policy/mean_noise_std",
        "Perf/total_fps",
        "Perf/collection time",
        "Perf/learning_time",
        "Train/mean_reward",
        "Train/mean_episode_length",
        "Episode/tracking_lin_vel",
    ] {
        assert!(
            scalars.get(tag).is_some(),
            "TensorBoard lacks {tag}: {json}"
        );
    }
    let values: Vec<(i64, f64)> = scalars["Loss/value_function"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| (p[0].as_i64().unwrap(), p[1].as_f64().unwrap()))
        .collect();
    assert_eq!(values, [(1, 0.125), (2, 0.25), (3, 0.375), (4, 0.5)]);
    // The episode means begin at the first iteration that has them.
    for tag in ["Episode/tracking_lin_vel", "Train/mean_reward"] {
        let steps: Vec<i64> = scalars[tag]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| p[0].as_i64().unwrap())
            .collect();
        assert_eq!(steps, [2, 3, 4], "{tag}");
    }
    assert_eq!(
        scalars["Episode/tracking_lin_vel"][0][1].as_f64(),
        Some(2.5)
    );
    let fps = scalars["Perf/total_fps"][0][1].as_f64().unwrap();
    assert!((fps - 1000.0 / 0.75).abs() < 1e-3, "{fps}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_resumed_runs_eta_is_the_runs_pace_times_the_iterations_left() {
    // Resumed at 1,300 of 1,700 (the first iteration of this process is
    // 1,301), 4,400 s on the run's clock: 4400 / 1301 × 399 = 1349.42 s.
    // The bug this pins took the run's seconds over this process's
    // iterations: 4400 / 1 × 399.
    let r = IterationRecord {
        last_iteration: 1700,
        elapsed_s: 4400.0,
        ..record(1301)
    };
    assert!((r.eta_s() - 1349.423).abs() < 1e-3, "{}", r.eta_s());
    assert!(r.console_block().contains("ETA: 1349.4s"));
    // At the last iteration nothing is left.
    let done = IterationRecord {
        iteration: 1700,
        ..r.clone()
    };
    assert_eq!(done.eta_s(), 0.0);
}
