//! What a training run reports each iteration, in three forms: a console
//! block laid out like rsl_rl's, TensorBoard scalars under rsl_rl's tags,
//! and one row of `metrics.csv`.

use std::fmt::Write as _;
use std::fs::{File, OpenOptions};
use std::io::Write as _;
use std::path::{Path, PathBuf};

use crate::tensorboard::EventWriter;
use crate::UpdateStats;

/// One learning iteration's figures.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct IterationRecord {
    /// Iterations completed, this one included (1-based).
    pub iteration: u64,
    /// The iteration the run stops at.
    pub last_iteration: u64,
    /// Environment steps taken in this iteration (envs × steps per env).
    pub steps: u64,
    /// Environment steps since the run began.
    pub total_steps: u64,
    pub collection_s: f64,
    pub learning_s: f64,
    /// Seconds of training in the run so far (a resumed run's include those
    /// before it was stopped).
    pub elapsed_s: f64,
    pub update: UpdateStats,
    /// Means over recently finished episodes (rsl_rl: the last 100); None
    /// before any episode has finished.
    pub mean_reward: Option<f64>,
    pub mean_episode_length: Option<f64>,
    /// Per-episode means of named quantities (reward terms), logged under
    /// `Episode/`; None (an empty CSV cell, no TensorBoard point) before
    /// any episode has finished, as for the mean reward.
    pub episode_terms: Vec<(String, Option<f64>)>,
}

impl IterationRecord {
    pub fn steps_per_second(&self) -> f64 {
        self.steps as f64 / (self.collection_s + self.learning_s).max(1e-9)
    }

    /// Seconds left at the run's pace so far (its seconds over its
    /// iterations: both count from the run's start, resumed or not).
    pub fn eta_s(&self) -> f64 {
        let left = self.last_iteration.saturating_sub(self.iteration) as f64;
        self.elapsed_s / self.iteration.max(1) as f64 * left
    }

    /// The console block, after rsl_rl's `OnPolicyRunner.log`.
    pub fn console_block(&self) -> String {
        const WIDTH: usize = 80;
        const PAD: usize = 35;
        let mut s = String::new();
        let title = format!(
            " Learning iteration {}/{} ",
            self.iteration, self.last_iteration
        );
        let _ = writeln!(s, "{}", "#".repeat(WIDTH));
        let _ = writeln!(s, "{title:^WIDTH$}");
        let _ = writeln!(s);
        let mut line = |key: &str, value: String| {
            let _ = writeln!(s, "{key:>PAD$} {value}");
        };
        line(
            "Computation:",
            format!(
                "{:.0} steps/s (collection: {:.3}s, learning {:.3}s)",
                self.steps_per_second(),
                self.collection_s,
                self.learning_s
            ),
        );
        let u = &self.update;
        line("Value function loss:", format!("{:.4}", u.value_loss));
        line("Surrogate loss:", format!("{:.4}", u.surrogate_loss));
        if let Some(l) = u.symmetry_loss {
            line("Symmetry loss:", format!("{l:.4}"));
        }
        line("Entropy:", format!("{:.4}", u.entropy));
        line("Approximate KL:", format!("{:.5}", u.kl));
        line("Learning rate:", format!("{:.2e}", u.learning_rate));
        line("Mean action noise std:", format!("{:.2}", u.mean_std));
        if let Some(r) = self.mean_reward {
            line("Mean reward:", format!("{r:.2}"));
        }
        if let Some(l) = self.mean_episode_length {
            line("Mean episode length:", format!("{l:.2}"));
        }
        for (name, value) in &self.episode_terms {
            if let Some(value) = value {
                line(&format!("Mean episode {name}:"), format!("{value:.4}"));
            }
        }
        let _ = writeln!(s, "{}", "-".repeat(WIDTH));
        let mut line = |key: &str, value: String| {
            let _ = writeln!(s, "{key:>PAD$} {value}");
        };
        line("Total timesteps:", self.total_steps.to_string());
        line(
            "Iteration time:",
            format!("{:.2}s", self.collection_s + self.learning_s),
        );
        line("Total time:", format!("{:.2}s", self.elapsed_s));
        line("ETA:", format!("{:.1}s", self.eta_s()));
        s
    }
}

/// The fixed columns of `metrics.csv`; episode terms follow.
const CSV_COLUMNS: [&str; 15] = [
    "iteration",
    "total_steps",
    "elapsed_s",
    "steps_per_s",
    "collection_s",
    "learning_s",
    "value_loss",
    "surrogate_loss",
    "entropy",
    "kl",
    "learning_rate",
    "mean_std",
    "mean_reward",
    "mean_episode_length",
    "symmetry_loss",
];

#[derive(Debug, thiserror::Error)]
#[error("{path}: {source}")]
pub struct LogError {
    pub path: PathBuf,
    pub source: std::io::Error,
}

/// TensorBoard events and `metrics.csv` in a run folder.
pub struct TrainingLog {
    events: EventWriter,
    csv_path: PathBuf,
    csv: Option<File>,
}

impl TrainingLog {
    /// Opens the logs of a run in `dir`: a new event file beside any earlier
    /// ones (TensorBoard joins them), and `metrics.csv`, appended to when
    /// it exists (a resumed run).
    pub fn open(dir: &Path) -> Result<Self, LogError> {
        let err = |path: &Path| {
            let path = path.to_path_buf();
            move |source| LogError { path, source }
        };
        let events = EventWriter::create(dir).map_err(err(dir))?;
        let csv_path = dir.join("metrics.csv");
        Ok(Self {
            events,
            csv_path,
            csv: None,
        })
    }

    pub fn event_file(&self) -> &Path {
        self.events.path()
    }
    pub fn csv_file(&self) -> &Path {
        &self.csv_path
    }

    /// Writes one iteration to TensorBoard and `metrics.csv`. Each CSV row
    /// goes out in one write and is flushed, so a crash loses at most the row
    /// being written.
    pub fn record(&mut self, r: &IterationRecord) -> Result<(), LogError> {
        self.write_events(r).map_err(|source| LogError {
            path: self.events.path().to_path_buf(),
            source,
        })?;
        self.write_csv(r).map_err(|source| LogError {
            path: self.csv_path.clone(),
            source,
        })
    }

    fn write_events(&mut self, r: &IterationRecord) -> std::io::Result<()> {
        let it = r.iteration as i64;
        let u = &r.update;
        let w = &mut self.events;
        for (name, value) in &r.episode_terms {
            if let Some(value) = value {
                w.add_scalar(&format!("Episode/{name}"), *value, it)?;
            }
        }
        w.add_scalar("Loss/value_function", u.value_loss, it)?;
        w.add_scalar("Loss/surrogate", u.surrogate_loss, it)?;
        w.add_scalar("Loss/entropy", u.entropy, it)?;
        if let Some(l) = u.symmetry_loss {
            w.add_scalar("Loss/symmetry", l, it)?;
        }
        w.add_scalar("Loss/learning_rate", u.learning_rate, it)?;
        w.add_scalar("Policy/mean_noise_std", u.mean_std, it)?;
        w.add_scalar("Policy/approx_kl", u.kl, it)?;
        w.add_scalar("Perf/total_fps", r.steps_per_second(), it)?;
        w.add_scalar("Perf/collection time", r.collection_s, it)?;
        w.add_scalar("Perf/learning_time", r.learning_s, it)?;
        if let Some(reward) = r.mean_reward {
            w.add_scalar("Train/mean_reward", reward, it)?;
            w.add_scalar("Train/mean_reward/time", reward, r.elapsed_s as i64)?;
        }
        if let Some(len) = r.mean_episode_length {
            w.add_scalar("Train/mean_episode_length", len, it)?;
            w.add_scalar("Train/mean_episode_length/time", len, r.elapsed_s as i64)?;
        }
        w.flush()
    }

    fn write_csv(&mut self, r: &IterationRecord) -> std::io::Result<()> {
        let mut row = String::new();
        if self.csv.is_none() {
            let fresh = std::fs::metadata(&self.csv_path).map_or(true, |m| m.len() == 0);
            self.csv = Some(
                OpenOptions::new()
                    .create(true)
                    .append(true)
                    .open(&self.csv_path)?,
            );
            if fresh {
                let names = CSV_COLUMNS
                    .iter()
                    .map(|c| c.to_string())
                    .chain(r.episode_terms.iter().map(|(n, _)| format!("episode_{n}")));
                row.push_str(&names.collect::<Vec<_>>().join(","));
                row.push('\n');
            }
        }
        let u = &r.update;
        let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v}"));
        let values = [
            r.iteration.to_string(),
            r.total_steps.to_string(),
            format!("{:.3}", r.elapsed_s),
            format!("{:.1}", r.steps_per_second()),
            format!("{:.4}", r.collection_s),
            format!("{:.4}", r.learning_s),
            format!("{}", u.value_loss),
            format!("{}", u.surrogate_loss),
            format!("{}", u.entropy),
            format!("{}", u.kl),
            format!("{}", u.learning_rate),
            format!("{}", u.mean_std),
            opt(r.mean_reward),
            opt(r.mean_episode_length),
            opt(u.symmetry_loss),
        ];
        let terms = r.episode_terms.iter().map(|&(_, v)| opt(v));
        row.push_str(
            &values
                .into_iter()
                .chain(terms)
                .collect::<Vec<_>>()
                .join(","),
        );
        row.push('\n');
        let file = self.csv.as_mut().expect("opened above");
        file.write_all(row.as_bytes())?;
        file.flush()
    }
}
