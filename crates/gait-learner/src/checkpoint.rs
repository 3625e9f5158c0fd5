//! Checkpoints: one safetensors file with everything a run needs to go on
//! exactly where it stopped.
//!
//! Tensors use rsl_rl's names, so the weights load into an rsl_rl
//! `ActorCritic` as they are: `actor.{2l}.weight` (`out × in`),
//! `actor.{2l}.bias`, the same for `critic`, and `std` (scalar σ) or
//! `log_std`. Beside them: Adam's moments (`optimizer.exp_avg`,
//! `optimizer.exp_avg_sq`, flat in parameter order) and the observation
//! normaliser (`normalizer.mean`, `normalizer.var`, f64). The header's
//! metadata holds the rest as text: the PPO config (JSON), the observation
//! and action sizes (and `critic_extra_dim`, the privileged inputs of an
//! asymmetric critic, when there are any, and `critic_obs_dim`, the
//! observation numbers it reads, when fewer than all), the iteration, the
//! learning rate, Adam's step, the random stream, and whatever strings the
//! caller adds under `extra.` (the trainer stores its environment config).
//!
//! Files are written atomically: to a temporary file beside the target,
//! synced, then renamed over it, so a crash leaves the old checkpoint or the
//! new one, never half of one.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use safetensors::tensor::TensorView;
use safetensors::{Dtype, SafeTensors};

use crate::adam::Adam;
use crate::nn::Mlp;
use crate::normalizer::Normalizer;
use crate::ppo::{ActorCritic, CriticInputs, Ppo, PpoConfig, Rng, StdType};

const FORMAT: &str = "gait-checkpoint-1";

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: not a gait checkpoint: {message}")]
    Format { path: PathBuf, message: String },
}

/// What a checkpoint says besides the learner's state.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CheckpointInfo {
    /// Learning iterations completed when it was written.
    pub iteration: u64,
    /// The caller's own entries (`extra.` in the file).
    pub extra: BTreeMap<String, String>,
}

/// Writes `bytes` to `path` atomically: a temporary file in the same
/// folder, synced to disk, then renamed over `path`.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty());
    let name = path.file_name().ok_or_else(|| {
        std::io::Error::new(std::io::ErrorKind::InvalidInput, "path has no file name")
    })?;
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(".tmp{}", std::process::id()));
    let tmp = dir.map_or_else(|| PathBuf::from(&tmp_name), |d| d.join(&tmp_name));
    let result = (|| {
        let mut file = std::fs::File::create(&tmp)?;
        file.write_all(bytes)?;
        file.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

fn f32_bytes(x: &[f32]) -> Vec<u8> {
    x.iter().flat_map(|v| v.to_le_bytes()).collect()
}
fn f64_bytes(x: &[f64]) -> Vec<u8> {
    x.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// The tensors of an actor-critic under rsl_rl's names: (name, shape, offset) into `params`.
fn layer_tensors(prefix: &str, mlp: &Mlp, base: usize) -> Vec<(String, Vec<usize>, usize)> {
    let mut out = Vec::new();
    for l in 0..mlp.layers() {
        let (w, b) = mlp.layout(l);
        let (n_in, n_out) = (mlp.sizes[l], mlp.sizes[l + 1]);
        // rsl_rl's nn.Sequential interleaves activations: Linear layers sit at even indices.
        out.push((
            format!("{prefix}.{}.weight", 2 * l),
            vec![n_out, n_in],
            base + w,
        ));
        out.push((format!("{prefix}.{}.bias", 2 * l), vec![n_out], base + b));
    }
    out
}

fn std_name(std_type: StdType) -> &'static str {
    match std_type {
        StdType::Scalar => "std",
        StdType::Log => "log_std",
    }
}

impl Ppo {
    /// Writes the whole learner state (weights, optimiser, normaliser,
    /// learning rate, random stream, config) with `iteration` and the
    /// caller's `extra` entries, atomically.
    pub fn save_checkpoint(
        &self,
        path: &Path,
        iteration: u64,
        extra: &BTreeMap<String, String>,
    ) -> Result<(), CheckpointError> {
        let ac = &self.ac;
        let na = ac.actor.parameter_count();
        let nc = ac.critic.parameter_count();
        let mut buffers: Vec<(String, Dtype, Vec<usize>, Vec<u8>)> = Vec::new();
        for (prefix, mlp, base) in [("actor", &ac.actor, 0), ("critic", &ac.critic, na)] {
            for (name, shape, offset) in layer_tensors(prefix, mlp, base) {
                let len: usize = shape.iter().product();
                let data = f32_bytes(&ac.params[offset..offset + len]);
                buffers.push((name, Dtype::F32, shape, data));
            }
        }
        let std = &ac.params[na + nc..];
        buffers.push((
            std_name(ac.std_type).into(),
            Dtype::F32,
            vec![std.len()],
            f32_bytes(std),
        ));
        let p = ac.params.len();
        buffers.push((
            "optimizer.exp_avg".into(),
            Dtype::F32,
            vec![p],
            f32_bytes(&self.adam.m),
        ));
        buffers.push((
            "optimizer.exp_avg_sq".into(),
            Dtype::F32,
            vec![p],
            f32_bytes(&self.adam.v),
        ));
        let mut meta = HashMap::new();
        if let Some(n) = &ac.normalizer {
            let d = n.mean.len();
            buffers.push((
                "normalizer.mean".into(),
                Dtype::F64,
                vec![d],
                f64_bytes(&n.mean),
            ));
            buffers.push((
                "normalizer.var".into(),
                Dtype::F64,
                vec![d],
                f64_bytes(&n.var),
            ));
            meta.insert("normalizer.count".into(), format!("{:?}", n.count));
            meta.insert("normalizer.eps".into(), format!("{:?}", n.eps));
        }
        meta.insert("format".into(), FORMAT.into());
        meta.insert(
            "ppo_config".into(),
            serde_json::to_string(&self.cfg).expect("configs serialise"),
        );
        meta.insert("obs_dim".into(), ac.num_obs().to_string());
        meta.insert("action_dim".into(), ac.num_actions().to_string());
        if ac.critic_extra() > 0 {
            meta.insert("critic_extra_dim".into(), ac.critic_extra().to_string());
        }
        if ac.critic_obs() < ac.num_obs() {
            meta.insert("critic_obs_dim".into(), ac.critic_obs().to_string());
        }
        meta.insert("iteration".into(), iteration.to_string());
        // `{:?}` prints the shortest text that parses back to the same f64.
        meta.insert("learning_rate".into(), format!("{:?}", self.learning_rate));
        meta.insert("optimizer.step".into(), self.adam.step.to_string());
        meta.insert(
            "rng".into(),
            serde_json::to_string(&self.rng).expect("the stream serialises"),
        );
        for (k, v) in extra {
            meta.insert(format!("extra.{k}"), v.clone());
        }
        let views: Vec<(String, TensorView<'_>)> = buffers
            .iter()
            .map(|(name, dtype, shape, data)| {
                let view = TensorView::new(*dtype, shape.clone(), data)
                    .expect("tensor sizes are computed from their shapes");
                (name.clone(), view)
            })
            .collect();
        let bytes =
            safetensors::serialize(views, Some(meta)).map_err(|e| CheckpointError::Format {
                path: path.into(),
                message: e.to_string(),
            })?;
        write_atomic(path, &bytes).map_err(|source| CheckpointError::Io {
            path: path.into(),
            source,
        })
    }

    /// A learner for `envs` environments, in the state a checkpoint holds.
    pub fn load_checkpoint(
        path: &Path,
        envs: usize,
    ) -> Result<(Ppo, CheckpointInfo), CheckpointError> {
        let file = CheckpointFile::read(path)?;
        let cfg: PpoConfig = file.json("ppo_config")?;
        let (obs, actions) = (file.number("obs_dim")?, file.number("action_dim")?);
        let mut ppo = Ppo::with_critic(obs, file.critic_inputs(obs)?, actions, envs, cfg);
        file.fill_actor_critic(&mut ppo.ac)?;
        let p = ppo.ac.params.len();
        ppo.adam = Adam {
            m: file.f32_tensor("optimizer.exp_avg", &[p])?,
            v: file.f32_tensor("optimizer.exp_avg_sq", &[p])?,
            step: file.number("optimizer.step")?,
            ..Adam::new(0)
        };
        ppo.learning_rate = file.number("learning_rate")?;
        ppo.rng = file.json::<Rng>("rng")?;
        Ok((ppo, file.info()?))
    }
}

impl ActorCritic {
    /// The policy (and critic) of a checkpoint, for evaluation and export.
    pub fn load(path: &Path) -> Result<(ActorCritic, CheckpointInfo), CheckpointError> {
        let file = CheckpointFile::read(path)?;
        let cfg: PpoConfig = file.json("ppo_config")?;
        let (obs, actions) = (file.number("obs_dim")?, file.number("action_dim")?);
        let critic = file.critic_inputs(obs)?;
        let mut ac = ActorCritic::with_critic(obs, critic, actions, &cfg, &mut Rng::new(0));
        file.fill_actor_critic(&mut ac)?;
        Ok((ac, file.info()?))
    }
}

/// A checkpoint read into memory, with errors that name the file and entry.
struct CheckpointFile {
    path: PathBuf,
    bytes: Vec<u8>,
    meta: HashMap<String, String>,
}

impl CheckpointFile {
    fn read(path: &Path) -> Result<Self, CheckpointError> {
        let bytes = std::fs::read(path).map_err(|source| CheckpointError::Io {
            path: path.into(),
            source,
        })?;
        let (_, metadata) =
            SafeTensors::read_metadata(&bytes).map_err(|e| CheckpointError::Format {
                path: path.into(),
                message: format!("not a safetensors file ({e})"),
            })?;
        let meta = metadata.metadata().clone().unwrap_or_default();
        let file = Self {
            path: path.into(),
            bytes,
            meta,
        };
        let format = file.text("format")?;
        if format != FORMAT {
            return Err(file.error(format!("format {format:?}, expected {FORMAT:?}")));
        }
        Ok(file)
    }

    fn error(&self, message: String) -> CheckpointError {
        CheckpointError::Format {
            path: self.path.clone(),
            message,
        }
    }

    fn text(&self, key: &str) -> Result<&str, CheckpointError> {
        self.meta
            .get(key)
            .map(String::as_str)
            .ok_or_else(|| self.error(format!("metadata entry `{key}` is missing")))
    }

    fn number<T: std::str::FromStr>(&self, key: &str) -> Result<T, CheckpointError>
    where
        T::Err: std::fmt::Display,
    {
        let text = self.text(key)?;
        text.parse()
            .map_err(|e| self.error(format!("metadata entry `{key}` = {text:?}: {e}")))
    }

    /// What the critic reads: files without `critic_extra_dim` have a
    /// symmetric critic, files without `critic_obs_dim` one that reads the
    /// whole observation.
    fn critic_inputs(&self, obs: usize) -> Result<CriticInputs, CheckpointError> {
        let extra = match self.meta.contains_key("critic_extra_dim") {
            true => self.number("critic_extra_dim")?,
            false => 0,
        };
        let critic_obs = match self.meta.contains_key("critic_obs_dim") {
            true => self.number("critic_obs_dim")?,
            false => obs,
        };
        if critic_obs > obs {
            return Err(self.error(format!(
                "metadata entry `critic_obs_dim` = {critic_obs} is more than `obs_dim` = {obs}"
            )));
        }
        Ok(CriticInputs {
            obs: critic_obs,
            extra,
        })
    }

    fn json<T: serde::de::DeserializeOwned>(&self, key: &str) -> Result<T, CheckpointError> {
        let text = self.text(key)?;
        serde_json::from_str(text).map_err(|e| self.error(format!("metadata entry `{key}`: {e}")))
    }

    fn tensor_bytes(
        &self,
        name: &str,
        dtype: Dtype,
        shape: &[usize],
    ) -> Result<&[u8], CheckpointError> {
        let tensors = SafeTensors::deserialize(&self.bytes)
            .map_err(|e| self.error(format!("unreadable tensors ({e})")))?;
        let view = tensors
            .tensor(name)
            .map_err(|_| self.error(format!("tensor `{name}` is missing")))?;
        if view.dtype() != dtype || view.shape() != shape {
            return Err(self.error(format!(
                "tensor `{name}` is {:?} {:?}, expected {dtype:?} {shape:?}",
                view.dtype(),
                view.shape()
            )));
        }
        // The view borrows `self.bytes`: find its place there.
        let data = view.data();
        let start = data.as_ptr() as usize - self.bytes.as_ptr() as usize;
        Ok(&self.bytes[start..start + data.len()])
    }

    fn f32_tensor(&self, name: &str, shape: &[usize]) -> Result<Vec<f32>, CheckpointError> {
        let data = self.tensor_bytes(name, Dtype::F32, shape)?;
        Ok(data
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
            .collect())
    }

    fn f64_tensor(&self, name: &str, shape: &[usize]) -> Result<Vec<f64>, CheckpointError> {
        let data = self.tensor_bytes(name, Dtype::F64, shape)?;
        Ok(data
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
            .collect())
    }

    /// Weights, standard deviation and normaliser into an actor-critic of the config's shape.
    fn fill_actor_critic(&self, ac: &mut ActorCritic) -> Result<(), CheckpointError> {
        let na = ac.actor.parameter_count();
        let nc = ac.critic.parameter_count();
        let mut tensors = layer_tensors("actor", &ac.actor, 0);
        tensors.extend(layer_tensors("critic", &ac.critic, na));
        for (name, shape, offset) in tensors {
            let values = self.f32_tensor(&name, &shape)?;
            ac.params[offset..offset + values.len()].copy_from_slice(&values);
        }
        let actions = ac.num_actions();
        let std = self.f32_tensor(std_name(ac.std_type), &[actions])?;
        ac.params[na + nc..].copy_from_slice(&std);
        if let Some(n) = &mut ac.normalizer {
            let d = n.mean.len();
            *n = Normalizer {
                mean: self.f64_tensor("normalizer.mean", &[d])?,
                var: self.f64_tensor("normalizer.var", &[d])?,
                count: self.number("normalizer.count")?,
                eps: self.number("normalizer.eps")?,
            };
        }
        Ok(())
    }

    fn info(&self) -> Result<CheckpointInfo, CheckpointError> {
        let extra = self
            .meta
            .iter()
            .filter_map(|(k, v)| Some((k.strip_prefix("extra.")?.to_string(), v.clone())))
            .collect();
        Ok(CheckpointInfo {
            iteration: self.number("iteration")?,
            extra,
        })
    }
}
