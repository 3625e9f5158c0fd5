//! `gait plot`: redraws a figure from the files a run, an eval or the
//! sim-to-sim tool wrote (the same figures `train` and `eval` draw).

use crate::plot::{self, ScenarioTraces, GAIT, MUJOCO};
use anyhow::{anyhow, bail, Context, Result};
use clap::Subcommand;
use serde_json::Value;
use std::path::{Path, PathBuf};

#[derive(Subcommand)]
pub enum PlotCommand {
    /// A run's learning curve from its metrics.csv (default: RUN/learning_curve.png).
    Curve {
        /// A run folder or its metrics.csv.
        #[arg(value_name = "RUN|CSV")]
        run: PathBuf,
        #[arg(short, long, value_name = "PNG")]
        out: Option<PathBuf>,
    },
    /// Commanded against actual velocity from `gait eval`'s JSON (its
    /// 0.2 s traces; default: beside it, `_velocity.png`).
    Eval {
        #[arg(value_name = "EVAL.json")]
        eval: PathBuf,
        #[arg(short, long, value_name = "PNG")]
        out: Option<PathBuf>,
    },
    /// gait and MuJoCo side by side from `tools/sim2sim_mujoco.py --out`'s
    /// JSON, with gait eval's JSON of the same checkpoint when given.
    Sim2sim {
        #[arg(value_name = "REPORT.json")]
        report: PathBuf,
        /// gait eval's JSON of the same checkpoint.
        #[arg(long, value_name = "EVAL.json")]
        gait_eval: Option<PathBuf>,
        #[arg(short, long, value_name = "PNG")]
        out: Option<PathBuf>,
    },
}

pub fn run(cmd: &PlotCommand) -> Result<PathBuf> {
    let (png, out) = match cmd {
        PlotCommand::Curve { run, out } => {
            let csv_path = if run.is_dir() {
                run.join("metrics.csv")
            } else {
                run.clone()
            };
            let csv = std::fs::read_to_string(&csv_path)
                .with_context(|| format!("cannot read {}", csv_path.display()))?;
            let dir = csv_path.parent().unwrap_or(Path::new("."));
            let name = std::fs::canonicalize(dir)
                .ok()
                .and_then(|d| d.file_name().map(|n| n.to_string_lossy().into_owned()))
                .unwrap_or_else(|| dir.display().to_string());
            let png = plot::learning_curve(&csv, &name)
                .with_context(|| csv_path.display().to_string())?
                .ok_or_else(|| anyhow!("{}: fewer than two rows", csv_path.display()))?;
            let out = out
                .clone()
                .unwrap_or_else(|| dir.join("learning_curve.png"));
            (png, out)
        }
        PlotCommand::Eval { eval, out } => {
            let report = read_json(eval)?;
            let scenarios = traces_of(&report, eval, "gait", GAIT)?;
            let title = format!(
                "gait eval: commanded and actual velocity, mean of {} environments ({})",
                number(&report, "envs_per_scenario", eval)?,
                report["checkpoint"].as_str().unwrap_or("?")
            );
            let png = plot::velocity_figure(&title, &scenarios)?;
            (
                png,
                out.clone().unwrap_or_else(|| beside(eval, "_velocity")),
            )
        }
        PlotCommand::Sim2sim {
            report,
            gait_eval,
            out,
        } => {
            let mj = read_json(report)?;
            let gait = gait_eval.as_ref().map(|p| read_json(p).map(|v| (v, p)));
            let gait = gait.transpose()?;
            let mut scenarios = traces_of(&mj, report, "MuJoCo", MUJOCO)?;
            if let Some((g, path)) = &gait {
                // gait's traces of the same scenarios, matched by name.
                let gs = traces_of(g, path, "gait", GAIT)?;
                for s in &mut scenarios {
                    if let Some(t) = gs.iter().find(|t| t.name == s.name) {
                        let rows = resample(&t.actual[0].2, t.dt, s.dt);
                        s.actual.insert(0, ("gait".into(), GAIT, rows));
                    }
                }
            }
            let title = format!(
                "Sim-to-sim: commanded and actual velocity, {}MuJoCo ({}, mean of {} environments)",
                if gait.is_some() { "gait and " } else { "" },
                mj["mjcf"]
                    .as_str()
                    .and_then(|p| Path::new(p).file_name())
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_else(|| "?".into()),
                number(&mj, "envs_per_scenario", report)?
            );
            let png = plot::velocity_figure(&title, &scenarios)?;
            (png, out.clone().unwrap_or_else(|| beside(report, "_plot")))
        }
    };
    gait_learner::checkpoint::write_atomic(&out, &png)
        .with_context(|| format!("cannot write {}", out.display()))?;
    Ok(out)
}

/// `dir/stem{suffix}.png` beside `path`.
fn beside(path: &Path, suffix: &str) -> PathBuf {
    let stem = path.file_stem().unwrap_or_default().to_string_lossy();
    path.with_file_name(format!("{stem}{suffix}.png"))
}

fn read_json(path: &Path) -> Result<Value> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))
}

fn number(v: &Value, key: &str, path: &Path) -> Result<f64> {
    v[key]
        .as_f64()
        .ok_or_else(|| anyhow!("{}: no number '{key}'", path.display()))
}

/// The scenarios' names, commands and `velocity_traces` of an eval-shaped
/// report (gait eval's JSON or the sim-to-sim tool's), its traces labelled
/// as the actual velocity of `label`, drawn in `color`.
fn traces_of(
    v: &Value,
    path: &Path,
    label: &str,
    color: plotters::style::RGBColor,
) -> Result<Vec<ScenarioTraces>> {
    let at = |what: &str| format!("{}: {what}", path.display());
    let dt = number(v, "trace_interval_s", path)?;
    if dt <= 0.0 {
        bail!(at("'trace_interval_s' must be positive"));
    }
    let scenarios = v["scenarios"]
        .as_array()
        .ok_or_else(|| anyhow!(at("no 'scenarios' list")))?;
    let traces = v["velocity_traces"].as_array().ok_or_else(|| {
        anyhow!(at(
            "no 'velocity_traces' (written by gait eval and sim2sim_mujoco.py --out)"
        ))
    })?;
    if traces.len() != scenarios.len() {
        bail!(at(&format!(
            "{} velocity traces for {} scenarios",
            traces.len(),
            scenarios.len()
        )));
    }
    scenarios
        .iter()
        .zip(traces)
        .enumerate()
        .map(|(i, (s, t))| {
            let name = s["name"]
                .as_str()
                .ok_or_else(|| anyhow!(at(&format!("scenario {i} has no 'name'"))))?
                .to_string();
            let c = s["command"].as_array().map(|c| {
                let f = |k: usize| c.get(k).and_then(Value::as_f64).unwrap_or(0.0);
                [f(0), f(1), f(2)]
            });
            let command =
                c.ok_or_else(|| anyhow!(at(&format!("scenario '{name}' has no 'command'"))))?;
            let rows = t
                .as_array()
                .ok_or_else(|| anyhow!(at(&format!("the traces of '{name}' are not a list"))))?
                .iter()
                .map(|r| {
                    let r = r.as_array().filter(|r| r.len() == 6)?;
                    let mut row = [0.0; 6];
                    for (k, x) in r.iter().enumerate() {
                        row[k] = x.as_f64().unwrap_or(f64::NAN);
                    }
                    Some(row)
                })
                .collect::<Option<Vec<[f64; 6]>>>()
                .ok_or_else(|| {
                    anyhow!(at(&format!("a row of '{name}''s traces is not 6 numbers")))
                })?;
            Ok(ScenarioTraces {
                name,
                command,
                dt,
                commanded: rows.clone(),
                actual: vec![(label.to_string(), color, rows)],
            })
        })
        .collect()
}

/// Rows at `from` seconds apart, as rows `to` apart (the nearest earlier
/// row; the two tools' traces share 0.2 s, so this is the identity there).
fn resample(rows: &[[f64; 6]], from: f64, to: f64) -> Vec<[f64; 6]> {
    if (from - to).abs() < 1e-9 || rows.is_empty() {
        return rows.to_vec();
    }
    let n = ((rows.len() as f64 * from) / to).floor() as usize;
    (0..n)
        .map(|i| rows[((i as f64 * to / from) as usize).min(rows.len() - 1)])
        .collect()
}
