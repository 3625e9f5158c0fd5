//! Recordings of a play session: JSON lines, the `model` message first,
//! then one `frame` per policy step. Written to `FILE.partial` and renamed
//! to `FILE` when the session ends, flushed every second in between.

use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}, line {line}: {message}")]
    Format {
        path: PathBuf,
        line: usize,
        message: String,
    },
}

pub struct Recorder {
    path: PathBuf,
    partial: PathBuf,
    out: BufWriter<File>,
    flushed: Instant,
    frames: u64,
}

impl Recorder {
    pub fn create(path: &Path) -> Result<Self, RecordError> {
        let mut partial = path.as_os_str().to_owned();
        partial.push(".partial");
        let partial = PathBuf::from(partial);
        let file = File::create(&partial).map_err(|source| RecordError::Io {
            path: partial.clone(),
            source,
        })?;
        Ok(Self {
            path: path.into(),
            partial,
            out: BufWriter::new(file),
            flushed: Instant::now(),
            frames: 0,
        })
    }

    pub fn model(&mut self, model: &str) {
        let _ = writeln!(self.out, "{model}");
    }

    pub fn frame(&mut self, frame: &str) {
        let _ = writeln!(self.out, "{frame}");
        self.frames += 1;
        if self.flushed.elapsed().as_secs_f64() >= 1.0 {
            let _ = self.out.flush();
            self.flushed = Instant::now();
        }
    }

    /// Flushes and moves the recording into place.
    pub fn finish(mut self) {
        let done = self
            .out
            .flush()
            .and_then(|_| self.out.get_ref().sync_all())
            .and_then(|_| std::fs::rename(&self.partial, &self.path));
        match done {
            Ok(()) => tracing::info!("recorded {} frames to {}", self.frames, self.path.display()),
            Err(e) => tracing::error!("recording {}: {e}", self.path.display()),
        }
    }
}

/// A recording read back.
pub struct Replay {
    pub model: String,
    pub frames: Vec<String>,
    pub dt: f64,
}

impl Replay {
    pub fn open(path: &Path) -> Result<Self, RecordError> {
        let io = |source| RecordError::Io {
            path: path.into(),
            source,
        };
        let bad = |line: usize, message: String| RecordError::Format {
            path: path.into(),
            line,
            message,
        };
        let reader = BufReader::new(File::open(path).map_err(io)?);
        let mut model = None;
        let mut frames = Vec::new();
        for (i, line) in reader.lines().enumerate() {
            let line = line.map_err(io)?;
            if line.trim().is_empty() {
                continue;
            }
            let value: serde_json::Value =
                serde_json::from_str(&line).map_err(|e| bad(i + 1, e.to_string()))?;
            match value["type"].as_str() {
                Some("model") if model.is_none() => model = Some(value),
                Some("frame") if model.is_some() => frames.push(line),
                Some(t) => return Err(bad(i + 1, format!("unexpected `{t}` message"))),
                None => return Err(bad(i + 1, "a message without `type`".into())),
            }
        }
        let model =
            model.ok_or_else(|| bad(1, "no `model` message: not a gait recording".into()))?;
        if frames.is_empty() {
            return Err(bad(2, "the recording has no frames".into()));
        }
        let dt = model["dt"].as_f64().unwrap_or(0.02);
        Ok(Self {
            model: model.to_string(),
            frames,
            dt,
        })
    }
}
