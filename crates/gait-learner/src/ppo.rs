//! PPO as rsl_rl does it: rollout storage, GAE with time-out bootstrapping,
//! the clipped surrogate and clipped value losses, an entropy bonus,
//! advantages normalised over the batch (or per mini-batch), Adam with
//! global gradient-norm clipping, a fixed or KL-adaptive learning rate
//! checked every mini-batch, mini-batches reshuffled every epoch.
//!
//! One difference from rsl_rl: gradients are computed by hand (no autograd),
//! and checked against finite differences in the tests.

use serde::{Deserialize, Serialize};

use crate::adam::Adam;
use crate::gae;
use crate::gaussian::{self, HALF_LOG_2PI};
use crate::nn::{Activation, Mlp, PackedWeights, Precision, Tape};
use crate::normalizer::Normalizer;
use crate::symmetry::{Symmetry, SymmetryError};

/// How the policy's standard deviation is parameterised.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum StdType {
    /// σ = p (rsl_rl's default), kept above `MIN_STD`.
    #[default]
    Scalar,
    /// σ = exp(p).
    Log,
}

/// The smallest standard deviation the scalar parameterisation allows.
pub const MIN_STD: f32 = 1e-3;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Schedule {
    #[default]
    Fixed,
    /// ÷1.5 when KL > 2 × desired, ×1.5 when KL < desired / 2, in [1e-5, 1e-2].
    Adaptive,
}

/// SPEC §7's settings (the `seed` preset) with rsl_rl's semantics.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PpoConfig {
    pub actor_hidden: Vec<usize>,
    pub critic_hidden: Vec<usize>,
    pub activation: Activation,
    pub init_noise_std: f64,
    pub std_type: StdType,
    pub learning_rate: f64,
    pub schedule: Schedule,
    pub desired_kl: f64,
    pub num_learning_epochs: usize,
    pub num_mini_batches: usize,
    pub clip_param: f64,
    pub gamma: f64,
    pub lam: f64,
    pub value_loss_coef: f64,
    pub entropy_coef: f64,
    pub max_grad_norm: f64,
    pub use_clipped_value_loss: bool,
    pub normalize_advantage_per_mini_batch: bool,
    pub empirical_normalization: bool,
    pub steps_per_env: usize,
    pub seed: u64,
    /// Threads for the network math (0: every core).
    pub threads: usize,
    /// Weight of the mirror loss (rsl_rl's `mirror_loss_coeff`, see
    /// `symmetry`); 0 turns it off. The task supplies the mirror maps
    /// through `Ppo::set_symmetry`.
    pub symmetry_coef: f64,
    /// The share of mini-batch steps that add the mirror loss (evenly
    /// spread: 0.25 is every fourth). The extra actor pass costs about half
    /// a mini-batch step on a CPU, and it pays more to run it on a whole
    /// mini-batch now and then than on a few rows of each.
    pub symmetry_share: f64,
    /// The update's and the rollout's matrix products: `f32`, or `bf16`
    /// (bf16 inputs, f32 accumulation on AMX or AVX512-BF16, as PyTorch's
    /// autocast; f32 weights, Adam and everything else) where the CPU has
    /// either, f32 where it has neither ([`Ppo::precision`] says which
    /// ran). Evaluation, play and export always run f32.
    pub precision: Precision,
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            actor_hidden: vec![512, 256, 128],
            critic_hidden: vec![512, 256, 128],
            activation: Activation::Elu,
            init_noise_std: 1.0,
            std_type: StdType::Scalar,
            learning_rate: 3e-4,
            schedule: Schedule::Fixed,
            desired_kl: 0.01,
            num_learning_epochs: 5,
            num_mini_batches: 1,
            clip_param: 0.2,
            gamma: 0.99,
            lam: 0.95,
            value_loss_coef: 0.5,
            entropy_coef: 0.01,
            max_grad_norm: 1.0,
            use_clipped_value_loss: true,
            normalize_advantage_per_mini_batch: false,
            empirical_normalization: false,
            steps_per_env: 50,
            seed: 1,
            threads: 0,
            symmetry_coef: 0.0,
            symmetry_share: 1.0,
            precision: Precision::F32,
        }
    }
}

impl PpoConfig {
    /// `seed`: SPEC §7 exactly; `rsl`: rsl_rl's and Genesis' defaults.
    pub fn preset(name: &str) -> Option<Self> {
        match name {
            "seed" => Some(Self::default()),
            "rsl" => Some(Self {
                learning_rate: 1e-3,
                schedule: Schedule::Adaptive,
                steps_per_env: 24,
                num_mini_batches: 4,
                value_loss_coef: 1.0,
                ..Self::default()
            }),
            _ => None,
        }
    }
}

/// rsl_rl's clipped surrogate for one sample, `max(−A r, −A clip(r, 1±ε))`,
/// and its derivative with respect to log π (through r = exp(log π − log π_old)).
pub fn surrogate(ratio: f64, advantage: f64, eps: f64) -> (f64, f64) {
    let clipped = ratio.clamp(1.0 - eps, 1.0 + eps);
    let (s1, s2) = (-advantage * ratio, -advantage * clipped);
    // Through s1 when it is the larger; through the clip, which is flat where it binds.
    let inside = ratio > 1.0 - eps && ratio < 1.0 + eps;
    let d = if s1 >= s2 || inside {
        -advantage * ratio
    } else {
        0.0
    };
    (s1.max(s2), d)
}

/// rsl_rl's clipped value loss for one sample,
/// `max((v − R)², (v_old + clip(v − v_old, ±ε) − R)²)`, and its derivative in v.
pub fn clipped_value_loss(v: f64, v_old: f64, ret: f64, eps: f64) -> (f64, f64) {
    let vc = v_old + (v - v_old).clamp(-eps, eps);
    let (l1, l2) = ((v - ret).powi(2), (vc - ret).powi(2));
    let d = if l1 >= l2 {
        2.0 * (v - ret)
    } else if (v - v_old).abs() < eps {
        2.0 * (vc - ret)
    } else {
        0.0
    };
    (l1.max(l2), d)
}

/// rsl_rl's adaptive learning rate: ÷1.5 when KL > 2 × desired, ×1.5 when
/// 0 < KL < desired / 2, kept in [1e-5, 1e-2].
pub fn adapt_learning_rate(lr: f64, kl: f64, desired: f64) -> f64 {
    if kl > 2.0 * desired {
        (lr / 1.5).max(1e-5)
    } else if kl < desired / 2.0 && kl > 0.0 {
        (lr * 1.5).min(1e-2)
    } else {
        lr
    }
}

/// A small random stream (SplitMix64) with Gaussian draws (Box–Muller).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Rng {
    pub state: u64,
    spare: Option<f64>,
}

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self {
            state: seed ^ 0x6a09_e667_f3bc_c908,
            spare: None,
        }
    }
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn normal(&mut self) -> f64 {
        if let Some(s) = self.spare.take() {
            return s;
        }
        let u1 = self.unit().max(1e-300);
        let u2 = self.unit();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (2.0 * std::f64::consts::PI * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }
}

/// The actor (policy mean), the critic (value) and the standard deviation,
/// with one flat parameter vector: actor | critic | std.
///
/// The critic may see more than the actor (an asymmetric actor-critic): its
/// input is the actor's observation (or its first `critic_obs()` numbers)
/// followed by `critic_extra()` privileged numbers that only the simulator
/// knows (true velocity, contacts, the episode's physics). The value
/// function then need not guess what the policy cannot observe; the
/// policy, which is what gets deployed, still reads the observation alone.
#[derive(Clone, Debug, PartialEq)]
pub struct ActorCritic {
    pub actor: Mlp,
    pub critic: Mlp,
    pub std_type: StdType,
    pub params: Vec<f32>,
    pub normalizer: Option<Normalizer>,
    /// How many of the observation's leading numbers the critic reads.
    critic_obs: usize,
}

/// What an asymmetric critic reads: the observation's first `obs`
/// numbers, then `extra` privileged ones. A task whose privileged numbers
/// hold a clean copy of the observation's tail (a height scan without its
/// sensor noise, say) drops that tail from the critic's copy, so the
/// critic reads each quantity once.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CriticInputs {
    pub obs: usize,
    pub extra: usize,
}

impl CriticInputs {
    /// The whole observation of `obs` numbers, then `extra` privileged ones.
    pub fn whole(obs: usize, extra: usize) -> Self {
        Self { obs, extra }
    }

    /// Whether the critic's rows differ from observations of `obs`
    /// numbers (privileged numbers, or a part of the observation), so
    /// that a mini-batch copies rows of its own for it.
    fn own_rows(&self, obs: usize) -> bool {
        self.extra > 0 || self.obs < obs
    }
}

impl ActorCritic {
    pub fn new(obs: usize, actions: usize, cfg: &PpoConfig, rng: &mut Rng) -> Self {
        Self::asymmetric(obs, 0, actions, cfg, rng)
    }

    /// An actor on `obs` numbers and a critic on `obs + critic_extra`.
    pub fn asymmetric(
        obs: usize,
        critic_extra: usize,
        actions: usize,
        cfg: &PpoConfig,
        rng: &mut Rng,
    ) -> Self {
        Self::with_critic(
            obs,
            CriticInputs::whole(obs, critic_extra),
            actions,
            cfg,
            rng,
        )
    }

    /// An actor on `obs` numbers and a critic on what `critic` names.
    pub fn with_critic(
        obs: usize,
        critic: CriticInputs,
        actions: usize,
        cfg: &PpoConfig,
        rng: &mut Rng,
    ) -> Self {
        assert!(
            critic.obs <= obs,
            "the critic reads at most the {obs} observation numbers"
        );
        let sizes = |inputs: usize, hidden: &[usize], out: usize| {
            std::iter::once(inputs)
                .chain(hidden.iter().copied())
                .chain([out])
                .collect()
        };
        let actor = Mlp::new(sizes(obs, &cfg.actor_hidden, actions), cfg.activation);
        let critic_obs = critic.obs;
        let critic = Mlp::new(
            sizes(critic.obs + critic.extra, &cfg.critic_hidden, 1),
            cfg.activation,
        );
        let (na, nc) = (actor.parameter_count(), critic.parameter_count());
        let mut params = vec![0.0; na + nc + actions];
        actor.init(&mut params[..na], || rng.unit() as f32);
        critic.init(&mut params[na..na + nc], || rng.unit() as f32);
        let std0 = cfg.init_noise_std as f32;
        for p in &mut params[na + nc..] {
            *p = match cfg.std_type {
                StdType::Scalar => std0,
                StdType::Log => std0.ln(),
            };
        }
        let normalizer = cfg.empirical_normalization.then(|| Normalizer::new(obs));
        Self {
            actor,
            critic,
            std_type: cfg.std_type,
            params,
            normalizer,
            critic_obs,
        }
    }

    pub fn num_obs(&self) -> usize {
        self.actor.inputs()
    }
    pub fn num_actions(&self) -> usize {
        self.actor.outputs()
    }
    /// Privileged numbers the critic reads after the observation (0: symmetric).
    pub fn critic_extra(&self) -> usize {
        self.critic.inputs() - self.critic_obs
    }
    /// Leading observation numbers the critic reads (all of them unless a
    /// [`CriticInputs`] said fewer).
    pub fn critic_obs(&self) -> usize {
        self.critic_obs
    }
    pub fn critic_inputs(&self) -> CriticInputs {
        CriticInputs {
            obs: self.critic_obs,
            extra: self.critic_extra(),
        }
    }
    fn split(&self) -> (usize, usize) {
        let na = self.actor.parameter_count();
        (na, na + self.critic.parameter_count())
    }
    pub fn actor_params(&self) -> &[f32] {
        &self.params[..self.split().0]
    }
    pub fn critic_params(&self) -> &[f32] {
        let (a, c) = self.split();
        &self.params[a..c]
    }

    /// Actor and critic forward passes over `rows` (already normalised)
    /// observations and the critic's rows (the same observations, then the
    /// privileged numbers), into their tapes.
    pub fn forward(
        &self,
        actor_input: &[f32],
        critic_input: &[f32],
        rows: usize,
        actor_tape: &mut Tape,
        critic_tape: &mut Tape,
        threads: usize,
    ) {
        self.forward_packed(
            None,
            actor_input,
            critic_input,
            rows,
            actor_tape,
            critic_tape,
            threads,
        );
    }

    /// [`ActorCritic::forward`] with both networks' weights packed for bf16
    /// ([`ActorCritic::pack_weights`]).
    #[allow(clippy::too_many_arguments)]
    fn forward_packed(
        &self,
        packed: Option<&[PackedWeights; 2]>,
        actor_input: &[f32],
        critic_input: &[f32],
        rows: usize,
        actor_tape: &mut Tape,
        critic_tape: &mut Tape,
        threads: usize,
    ) {
        let (a, c) = self.split();
        let (pa, pc) = (packed.map(|p| &p[0]), packed.map(|p| &p[1]));
        self.actor.forward_packed(
            &self.params[..a],
            pa,
            actor_input,
            rows,
            actor_tape,
            threads,
        );
        self.critic.forward_packed(
            &self.params[a..c],
            pc,
            critic_input,
            rows,
            critic_tape,
            threads,
        );
    }

    /// Both networks' weights packed for bf16 passes.
    fn pack_weights(&self, packed: &mut [PackedWeights; 2]) {
        let (a, c) = self.split();
        self.actor.pack_weights(&self.params[..a], &mut packed[0]);
        self.critic.pack_weights(&self.params[a..c], &mut packed[1]);
    }

    /// Lowers every action std above `max` to `max`.
    pub fn clamp_std(&mut self, max: f32) {
        let (_, c) = self.split();
        let bound = match self.std_type {
            StdType::Scalar => max,
            StdType::Log => max.ln(),
        };
        for p in &mut self.params[c..] {
            *p = p.min(bound);
        }
    }

    /// The standard deviation of each action.
    pub fn sigma(&self) -> Vec<f32> {
        let mut out = Vec::new();
        self.sigma_into(&mut out);
        out
    }

    /// [`ActorCritic::sigma`] into a buffer (no allocation once it has room).
    pub fn sigma_into(&self, out: &mut Vec<f32>) {
        let (_, c) = self.split();
        out.clear();
        out.extend(self.params[c..].iter().map(|&p| match self.std_type {
            StdType::Scalar => p.max(MIN_STD),
            StdType::Log => p.exp(),
        }));
    }

    /// The deterministic action (the mean) of `batch` raw observations: what
    /// evaluation and export use (normalisation included).
    pub fn act_inference(
        &self,
        obs: &[f32],
        batch: usize,
        tape: &mut Tape,
        threads: usize,
    ) -> Vec<f32> {
        let mut x = obs.to_vec();
        if let Some(n) = &self.normalizer {
            n.apply(&mut x);
        }
        self.actor
            .forward(self.actor_params(), &x, batch, tape, threads);
        tape.output().to_vec()
    }
}

/// What one update reports (means over all mini-batches).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct UpdateStats {
    pub value_loss: f64,
    pub surrogate_loss: f64,
    pub entropy: f64,
    pub kl: f64,
    pub learning_rate: f64,
    pub mean_std: f64,
    /// The mirror loss, when one is trained.
    pub symmetry_loss: Option<f64>,
}

/// The PPO learner: acts, stores transitions, updates.
pub struct Ppo {
    pub cfg: PpoConfig,
    pub ac: ActorCritic,
    pub adam: Adam,
    pub learning_rate: f64,
    /// Upper bound on the action std, applied after every optimiser step.
    max_std: Option<f32>,
    pub rng: Rng,
    envs: usize,
    step: usize,
    threads: usize,
    // Rollout storage, step-major (step × env × dim).
    obs: Vec<f32>,
    /// The critic's privileged numbers (empty when it is symmetric).
    critic_extra: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    dones: Vec<bool>,
    timeouts: Vec<bool>,
    values: Vec<f32>,
    log_probs: Vec<f32>,
    mus: Vec<f32>,
    sigmas: Vec<f32>,
    advantages: Vec<f32>,
    returns: Vec<f32>,
    // Scratch.
    actor_tape: Tape,
    critic_tape: Tape,
    grads: Vec<f32>,
    /// The action std of the current parameters (a buffer, so that acting allocates nothing).
    sigma: Vec<f32>,
    /// Per-thread buffers of the sharded mini-batch step.
    shards: Vec<Shard>,
    action_out: Vec<f32>,
    /// The critic's input rows of one step (observation, then privileged).
    critic_input: Vec<f32>,
    /// Mini-batch scratch, kept between updates.
    minibatch: Option<MiniBatch>,
    grad_mu: Vec<f32>,
    grad_v: Vec<f32>,
    mu: Vec<f32>,
    value_out: Vec<f32>,
    /// The task's mirror maps, when the mirror loss is on.
    symmetry: Option<Symmetry>,
    mirror_obs: Vec<f32>,
    mirror_target: Vec<f32>,
    mirror_tape: Tape,
    /// The matrix products' arithmetic as run (`cfg.precision` where the CPU allows).
    precision: Precision,
    /// Actor and critic weights packed for bf16, once per mini-batch step.
    packed: [PackedWeights; 2],
}

impl Ppo {
    /// The matrix products' arithmetic this learner runs.
    pub fn precision(&self) -> Precision {
        self.precision
    }

    pub fn new(obs: usize, actions: usize, envs: usize, cfg: PpoConfig) -> Self {
        Self::asymmetric(obs, 0, actions, envs, cfg)
    }

    /// A learner whose critic also reads `critic_extra` privileged numbers
    /// per environment (`act_asymmetric`, `update_asymmetric`).
    pub fn asymmetric(
        obs: usize,
        critic_extra: usize,
        actions: usize,
        envs: usize,
        cfg: PpoConfig,
    ) -> Self {
        Self::with_critic(
            obs,
            CriticInputs::whole(obs, critic_extra),
            actions,
            envs,
            cfg,
        )
    }

    /// A learner whose critic reads what `critic` names.
    pub fn with_critic(
        obs: usize,
        critic: CriticInputs,
        actions: usize,
        envs: usize,
        cfg: PpoConfig,
    ) -> Self {
        let mut rng = Rng::new(cfg.seed);
        let ac = ActorCritic::with_critic(obs, critic, actions, &cfg, &mut rng);
        let critic_extra = critic.extra;
        let n = cfg.steps_per_env * envs;
        let threads = if cfg.threads == 0 {
            rayon::current_num_threads()
        } else {
            cfg.threads
        };
        let precision = match cfg.precision {
            Precision::Bf16 if !crate::bf16::available() => Precision::F32,
            p => p,
        };
        Self {
            precision,
            packed: Default::default(),
            adam: Adam::new(ac.params.len()),
            max_std: None,
            learning_rate: cfg.learning_rate,
            rng,
            envs,
            step: 0,
            threads,
            obs: vec![0.0; n * obs],
            critic_extra: vec![0.0; n * critic_extra],
            actions: vec![0.0; n * actions],
            rewards: vec![0.0; n],
            dones: vec![false; n],
            timeouts: vec![false; n],
            values: vec![0.0; n],
            log_probs: vec![0.0; n],
            mus: vec![0.0; n * actions],
            sigmas: vec![0.0; n * actions],
            advantages: vec![0.0; n],
            returns: vec![0.0; n],
            actor_tape: Tape::with_precision(precision),
            critic_tape: Tape::with_precision(precision),
            grads: vec![0.0; ac.params.len()],
            sigma: Vec::with_capacity(actions),
            shards: Vec::new(),
            action_out: vec![0.0; envs * actions],
            critic_input: Vec::new(),
            minibatch: None,
            grad_mu: Vec::new(),
            grad_v: Vec::new(),
            mu: Vec::new(),
            value_out: Vec::new(),
            symmetry: None,
            mirror_obs: Vec::new(),
            mirror_target: Vec::new(),
            mirror_tape: Tape::with_precision(precision),
            ac,
            cfg,
        }
    }

    /// The task's mirror maps, for the mirror loss (`cfg.symmetry_coef`).
    pub fn set_symmetry(&mut self, symmetry: Symmetry) -> Result<(), SymmetryError> {
        symmetry.check(self.ac.num_obs(), self.ac.num_actions())?;
        self.symmetry = Some(symmetry);
        Ok(())
    }

    /// Adds the mirror loss's gradient to the actor's part of `self.grads`
    /// and returns the loss: `c · mean (μ(M_o o) − M_a μ(o))²` over the
    /// mini-batch's rows and actions, the target `M_a μ(o)` held fixed (as
    /// rsl_rl detaches it). `mu` is μ(o) of the rows of `obs`.
    fn mirror_loss(&mut self, obs: &[f32], mu: &[f32], rows: usize) -> Option<f64> {
        let coef = self.cfg.symmetry_coef;
        let symmetry = self.symmetry.as_ref().filter(|_| coef > 0.0)?;
        let (no, na) = (self.ac.num_obs(), self.ac.num_actions());
        self.mirror_obs.resize(rows * no, 0.0);
        self.mirror_target.resize(rows * na, 0.0);
        // Stored observations are normalised: mirror the raw ones.
        match &self.ac.normalizer {
            Some(norm) => {
                let mut raw = obs.to_vec();
                norm.invert(&mut raw);
                symmetry.observation.apply_rows(&raw, &mut self.mirror_obs);
                norm.apply(&mut self.mirror_obs);
            }
            None => symmetry.observation.apply_rows(obs, &mut self.mirror_obs),
        }
        symmetry.action.apply_rows(mu, &mut self.mirror_target);
        let (a_end, _) = self.ac.split();
        let params = &self.ac.params[..a_end];
        self.ac.actor.forward(
            params,
            &self.mirror_obs,
            rows,
            &mut self.mirror_tape,
            self.threads,
        );
        let scale = 1.0 / (rows * na) as f64;
        let mut loss = 0.0;
        // The target buffer becomes dL/dμ(M_o o).
        for (target, &out) in self.mirror_target.iter_mut().zip(self.mirror_tape.output()) {
            let d = (out - *target) as f64;
            loss += d * d;
            *target = (2.0 * coef * d * scale) as f32;
        }
        self.ac.actor.backward(
            params,
            &self.mirror_obs,
            &mut self.mirror_tape,
            &self.mirror_target,
            &mut self.grads[..a_end],
            self.threads,
        );
        Some(coef * loss * scale)
    }

    pub fn envs(&self) -> usize {
        self.envs
    }

    /// Samples actions for the `envs` observations of this step and stores
    /// the transition's first half. Returns the actions (`envs × actions`).
    pub fn act(&mut self, obs: &[f32]) -> &[f32] {
        self.act_asymmetric(obs, &[])
    }

    /// `act`, with the critic's privileged numbers (`envs × critic_extra`).
    pub fn act_asymmetric(&mut self, obs: &[f32], privileged: &[f32]) -> &[f32] {
        let (no, na, n) = (self.ac.num_obs(), self.ac.num_actions(), self.envs);
        let ce = self.ac.critic_extra();
        assert_eq!(obs.len(), n * no, "observations: envs × obs");
        assert_eq!(privileged.len(), n * ce, "privileged: envs × critic_extra");
        assert!(
            self.step < self.cfg.steps_per_env,
            "storage full: call update()"
        );
        let base = self.step * n;
        let stored = &mut self.obs[base * no..(base + n) * no];
        stored.copy_from_slice(obs);
        if let Some(norm) = &mut self.ac.normalizer {
            norm.update(obs, n);
            norm.apply(stored);
        }
        self.critic_extra[base * ce..(base + n) * ce].copy_from_slice(privileged);
        let critic_obs = self.ac.critic_obs;
        let critic_input = critic_rows(stored, critic_obs, privileged, n, &mut self.critic_input);
        self.ac.sigma_into(&mut self.sigma);
        let sigma = &self.sigma;
        self.ac.forward(
            stored,
            critic_input,
            n,
            &mut self.actor_tape,
            &mut self.critic_tape,
            self.threads,
        );
        let mu = self.actor_tape.output();
        for e in 0..n {
            let i = base + e;
            let mut lp = 0.0;
            for j in 0..na {
                let m = mu[e * na + j];
                let a = m + sigma[j] * self.rng.normal() as f32;
                self.action_out[e * na + j] = a;
                self.actions[i * na + j] = a;
                self.mus[i * na + j] = m;
                self.sigmas[i * na + j] = sigma[j];
                let (d, s) = ((a - m) as f64, sigma[j] as f64);
                lp += -d * d / (2.0 * s * s) - s.ln() - HALF_LOG_2PI;
            }
            self.log_probs[i] = lp as f32;
            self.values[i] = self.critic_tape.output()[e];
        }
        &self.action_out
    }

    /// The second half of the transition: rewards, episode ends, time-outs.
    pub fn process_step(&mut self, rewards: &[f32], dones: &[bool], timeouts: &[bool]) {
        let base = self.step * self.envs;
        self.rewards[base..base + self.envs].copy_from_slice(rewards);
        self.dones[base..base + self.envs].copy_from_slice(dones);
        self.timeouts[base..base + self.envs].copy_from_slice(timeouts);
        self.step += 1;
    }

    /// Keeps the action std at or below `max` from now on (and lowers it
    /// now): a bound a training schedule can move between updates.
    pub fn set_max_std(&mut self, max: f64) {
        self.max_std = Some(max as f32);
        self.clamp_std();
    }

    fn clamp_std(&mut self) {
        if let Some(max) = self.max_std {
            self.ac.clamp_std(max);
        }
    }

    /// Returns and advantages from the stored rollout and the observations
    /// after it, then `num_learning_epochs` × `num_mini_batches` gradient steps.
    pub fn update(&mut self, last_obs: &[f32]) -> UpdateStats {
        self.update_asymmetric(last_obs, &[])
    }

    /// `update`, with the critic's privileged numbers after the rollout.
    /// CleanRL's loop: bootstrap, GAE, then epochs of shuffled mini-batches.
    pub fn update_asymmetric(&mut self, last_obs: &[f32], last_privileged: &[f32]) -> UpdateStats {
        let total = self.step * self.envs;
        let last_values = self.bootstrap_values(last_obs, last_privileged);
        self.compute_advantages(&last_values);
        let mb_size = total / self.cfg.num_mini_batches.max(1);
        let mut mb = match self.minibatch.take() {
            Some(mb) if mb.fits(mb_size, self.takes_shards(mb_size)) => mb,
            _ => MiniBatch::new(
                mb_size,
                self.ac.num_obs(),
                self.ac.critic_inputs(),
                self.ac.num_actions(),
                !self.takes_shards(mb_size),
            ),
        };
        let mut order: Vec<usize> = (0..total).collect();
        let mut sum = StatsSum::default();
        for _ in 0..self.cfg.num_learning_epochs {
            self.shuffle(&mut order);
            for chunk in order.chunks(mb_size).take(self.cfg.num_mini_batches.max(1)) {
                // The shards copy their own rows a block at a time, so
                // that the forward pass reads them from cache.
                mb.gather(self, chunk, !self.takes_shards(chunk.len()));
                if self.cfg.normalize_advantage_per_mini_batch {
                    normalize(&mut mb.advantages);
                }
                let with_mirror = self.mirror_due(sum.updates);
                sum.add(self.minibatch_step(&mut mb, with_mirror));
            }
        }
        self.minibatch = Some(mb);
        self.step = 0;
        let sigma = self.ac.sigma();
        let mean_std = sigma.iter().map(|&s| s as f64).sum::<f64>() / sigma.len() as f64;
        sum.mean(self.learning_rate, mean_std)
    }

    /// The critic's values of the observations after the rollout.
    fn bootstrap_values(&mut self, last_obs: &[f32], last_privileged: &[f32]) -> Vec<f32> {
        assert_eq!(
            last_privileged.len(),
            self.envs * self.ac.critic_extra(),
            "privileged: envs × critic_extra"
        );
        let mut last = last_obs.to_vec();
        if let Some(norm) = &self.ac.normalizer {
            norm.apply(&mut last);
        }
        let critic_obs = self.ac.critic_obs;
        let last = critic_rows(
            &last,
            critic_obs,
            last_privileged,
            self.envs,
            &mut self.critic_input,
        );
        let (a_end, c_end) = self.ac.split();
        self.ac.critic.forward(
            &self.ac.params[a_end..c_end],
            last,
            self.envs,
            &mut self.critic_tape,
            self.threads,
        );
        self.critic_tape.output().to_vec()
    }

    /// Advantages and returns of the stored rollout by GAE (normalised over
    /// the whole rollout unless per mini-batch).
    fn compute_advantages(&mut self, last_values: &[f32]) {
        let (steps, envs) = (self.step, self.envs);
        let total = steps * envs;
        gae::compute(
            steps,
            envs,
            &self.rewards[..total],
            &self.values[..total],
            &self.dones[..total],
            &self.timeouts[..total],
            last_values,
            self.cfg.gamma,
            self.cfg.lam,
            &mut self.advantages[..total],
            &mut self.returns[..total],
        );
        if !self.cfg.normalize_advantage_per_mini_batch {
            normalize(&mut self.advantages[..total]);
        }
    }

    /// Fisher–Yates, every epoch.
    fn shuffle(&mut self, order: &mut [usize]) {
        for i in (1..order.len()).rev() {
            let j = (self.rng.next_u64() % (i as u64 + 1)) as usize;
            order.swap(i, j);
        }
    }

    /// Whether mini-batch step `updates` adds the mirror loss: every
    /// (1/share)-th step, by a running sum that hits each integer once per
    /// 1/share steps.
    fn mirror_due(&self, updates: usize) -> bool {
        let share = self.cfg.symmetry_share.clamp(0.0, 1.0);
        ((updates + 1) as f64 * share).floor() > (updates as f64 * share).floor()
    }

    /// Losses and their gradients on one mini-batch, then an Adam step:
    /// on one thread, or on `threads` shards of its rows.
    fn minibatch_step(&mut self, mb: &mut MiniBatch, with_mirror: bool) -> UpdateStats {
        // bf16 always takes the shards' path: its row blocks keep the
        // activations in cache, which AMX's speed needs. (f32 keeps the
        // numbers of the path it had.)
        if self.takes_shards(mb.size) {
            return self.sharded_step(mb, with_mirror);
        }
        assert!(mb.rows_gathered, "the serial step reads the gathered rows");
        self.serial_step(mb, with_mirror)
    }

    /// Whether a mini-batch of `size` rows takes [`Ppo::sharded_step`].
    fn takes_shards(&self, size: usize) -> bool {
        (self.threads > 1 && size >= 2 * SHARD_MIN_ROWS) || self.precision == Precision::Bf16
    }

    /// [`Ppo::minibatch_step`] on `threads` shards of rows, in parallel.
    fn sharded_step(&mut self, mb: &mut MiniBatch, with_mirror: bool) -> UpdateStats {
        use rayon::prelude::*;
        let na = self.ac.num_actions();
        let (_, c_end) = self.ac.split();
        let shards = self.threads.min(mb.size / SHARD_MIN_ROWS).max(1);
        let precision = self.precision;
        self.shards
            .resize_with(shards, || Shard::with_precision(precision));
        self.ac.sigma_into(&mut self.sigma);
        let per = mb.size.div_ceil(shards);
        let bf16 = precision == Precision::Bf16;
        if bf16 {
            self.ac.pack_weights(&mut self.packed);
        }
        {
            let input = ShardInput {
                ac: &self.ac,
                cfg: &self.cfg,
                symmetry: self.symmetry.as_ref(),
                mb,
                rollout: RolloutRows::new(&self.ac, &self.obs, &self.critic_extra),
                sigma: &self.sigma,
                with_mirror,
                packed: bf16.then_some(&self.packed),
            };
            let size = mb.size;
            if shards > 1 {
                self.shards[..shards]
                    .par_iter_mut()
                    .enumerate()
                    .for_each(|(k, sh)| shard_step(&input, k * per..((k + 1) * per).min(size), sh));
            } else {
                // One shard (bf16 on one thread): on this thread, no pool.
                shard_step(&input, 0..size, &mut self.shards[0]);
            }
        }
        // The shards' sums, in shard order.
        let used = &self.shards[..shards];
        let kl_mean = used.iter().map(|s| s.kl).sum::<f64>() / mb.size as f64;
        if self.cfg.schedule == Schedule::Adaptive {
            self.learning_rate =
                adapt_learning_rate(self.learning_rate, kl_mean, self.cfg.desired_kl);
        }
        self.grads.copy_from_slice(&used[0].grads);
        for sh in &used[1..] {
            for (g, x) in self.grads.iter_mut().zip(&sh.grads) {
                *g += x;
            }
        }
        let sigma = &self.sigma;
        let entropy = gaussian::entropy(sigma);
        for j in 0..na {
            let grad = used.iter().map(|s| s.grad_sigma[j]).sum::<f64>()
                - self.cfg.entropy_coef / sigma[j] as f64;
            let p = self.ac.params[c_end + j];
            self.grads[c_end + j] = match self.ac.std_type {
                StdType::Scalar => {
                    if p > MIN_STD {
                        grad as f32
                    } else {
                        0.0
                    }
                }
                StdType::Log => (grad * sigma[j] as f64) as f32,
            };
        }
        let mirrored = with_mirror && self.symmetry.is_some() && self.cfg.symmetry_coef > 0.0;
        let symmetry_loss = mirrored.then(|| used.iter().map(|s| s.mirror_loss).sum::<f64>());
        let stats = UpdateStats {
            value_loss: used.iter().map(|s| s.value_loss).sum(),
            surrogate_loss: used.iter().map(|s| s.surrogate).sum(),
            entropy,
            kl: kl_mean,
            learning_rate: 0.0,
            mean_std: 0.0,
            symmetry_loss,
        };
        Adam::clip_grad_norm(&mut self.grads, self.cfg.max_grad_norm);
        self.adam
            .update(&mut self.ac.params, &self.grads, self.learning_rate);
        self.clamp_std();
        UpdateStats {
            learning_rate: self.learning_rate,
            ..stats
        }
    }

    /// [`Ppo::minibatch_step`] on the calling thread's pool, layer by layer.
    fn serial_step(&mut self, mb: &mut MiniBatch, with_mirror: bool) -> UpdateStats {
        let cfg = &self.cfg;
        let (na, b) = (self.ac.num_actions(), mb.size);
        let (a_end, c_end) = self.ac.split();
        let sigma = self.ac.sigma();
        self.ac.forward(
            &mb.obs,
            mb.critic_input(),
            b,
            &mut self.actor_tape,
            &mut self.critic_tape,
            self.threads,
        );
        let mut mu = std::mem::take(&mut self.mu);
        let mut values = std::mem::take(&mut self.value_out);
        mu.clear();
        mu.extend_from_slice(self.actor_tape.output());
        values.clear();
        values.extend_from_slice(self.critic_tape.output());

        // KL-adaptive learning rate, checked every mini-batch (before the step, as rsl_rl).
        let mut kl_mean = 0.0;
        for i in 0..b {
            let r = i * na..(i + 1) * na;
            kl_mean += gaussian::kl(&mb.mus[r.clone()], &mb.sigmas[r.clone()], &mu[r], &sigma);
        }
        kl_mean /= b as f64;
        if cfg.schedule == Schedule::Adaptive {
            self.learning_rate = adapt_learning_rate(self.learning_rate, kl_mean, cfg.desired_kl);
        }

        let eps = cfg.clip_param;
        let inv_b = 1.0 / b as f64;
        let mut grad_mu = std::mem::take(&mut self.grad_mu);
        grad_mu.resize(b * na, 0.0);
        let mut grad_sigma = vec![0.0f64; na];
        let mut grad_v = std::mem::take(&mut self.grad_v);
        grad_v.resize(b, 0.0);
        let (mut surrogate_total, mut value_loss) = (0.0, 0.0);
        for i in 0..b {
            let r = i * na..(i + 1) * na;
            let logp = gaussian::log_prob(&mb.actions[r.clone()], &mu[r.clone()], &sigma);
            let ratio = (logp - mb.log_probs[i] as f64).exp();
            let (loss, d) = surrogate(ratio, mb.advantages[i] as f64, eps);
            surrogate_total += loss * inv_b;
            let dlogp = d * inv_b;
            for j in 0..na {
                let (a, m, s) = (
                    mb.actions[i * na + j] as f64,
                    mu[i * na + j] as f64,
                    sigma[j] as f64,
                );
                grad_mu[i * na + j] = (dlogp * (a - m) / (s * s)) as f32;
                grad_sigma[j] += dlogp * ((a - m).powi(2) / (s * s * s) - 1.0 / s);
            }
            // Value loss, clipped as rsl_rl.
            let (v, v_old, ret) = (values[i] as f64, mb.values[i] as f64, mb.returns[i] as f64);
            let dv = if cfg.use_clipped_value_loss {
                let (loss, d) = clipped_value_loss(v, v_old, ret, eps);
                value_loss += loss * inv_b;
                d
            } else {
                value_loss += (v - ret).powi(2) * inv_b;
                2.0 * (v - ret)
            };
            grad_v[i] = (cfg.value_loss_coef * dv * inv_b) as f32;
        }
        // Entropy bonus: −c_e Σ_j ln σ_j (+ const), the same for every sample.
        let entropy = gaussian::entropy(&sigma);
        for j in 0..na {
            grad_sigma[j] -= cfg.entropy_coef / sigma[j] as f64;
        }

        self.grads.iter_mut().for_each(|g| *g = 0.0);
        let (ga, rest) = self.grads.split_at_mut(a_end);
        let (gc, gs) = rest.split_at_mut(c_end - a_end);
        self.ac.actor.backward(
            &self.ac.params[..a_end],
            &mb.obs,
            &mut self.actor_tape,
            &grad_mu,
            ga,
            self.threads,
        );
        self.ac.critic.backward(
            &self.ac.params[a_end..c_end],
            mb.critic_input(),
            &mut self.critic_tape,
            &grad_v,
            gc,
            self.threads,
        );
        for j in 0..na {
            let p = self.ac.params[c_end + j];
            gs[j] = match self.ac.std_type {
                StdType::Scalar => {
                    if p > MIN_STD {
                        grad_sigma[j] as f32
                    } else {
                        0.0
                    }
                }
                StdType::Log => (grad_sigma[j] * sigma[j] as f64) as f32,
            };
        }
        let max_grad_norm = cfg.max_grad_norm;
        let symmetry_loss = if with_mirror {
            self.mirror_loss(&mb.obs, &mu, b)
        } else {
            None
        };
        Adam::clip_grad_norm(&mut self.grads, max_grad_norm);
        self.adam
            .update(&mut self.ac.params, &self.grads, self.learning_rate);
        self.clamp_std();
        // The scratch buffers go back for the next mini-batch.
        (self.mu, self.value_out) = (mu, values);
        (self.grad_mu, self.grad_v) = (grad_mu, grad_v);
        UpdateStats {
            value_loss,
            surrogate_loss: surrogate_total,
            entropy,
            kl: kl_mean,
            learning_rate: self.learning_rate,
            mean_std: 0.0,
            symmetry_loss,
        }
    }

    /// The total PPO loss of a mini-batch at the current parameters, for the
    /// gradient tests: surrogate + c_v · value − c_e · entropy.
    #[cfg(test)]
    fn loss_of_stored(&mut self, indices: &[usize]) -> f64 {
        let (no, na) = (self.ac.num_obs(), self.ac.num_actions());
        let mut mb = MiniBatch::new(indices.len(), no, self.ac.critic_inputs(), na, true);
        mb.gather(self, indices, true);
        let sigma = self.ac.sigma();
        self.ac.forward(
            &mb.obs,
            mb.critic_input(),
            mb.size,
            &mut self.actor_tape,
            &mut self.critic_tape,
            1,
        );
        let (mu, values) = (
            self.actor_tape.output().to_vec(),
            self.critic_tape.output().to_vec(),
        );
        let eps = self.cfg.clip_param;
        let mut total = 0.0;
        for i in 0..mb.size {
            let r = i * na..(i + 1) * na;
            let ratio = (gaussian::log_prob(&mb.actions[r.clone()], &mu[r], &sigma)
                - mb.log_probs[i] as f64)
                .exp();
            total += surrogate(ratio, mb.advantages[i] as f64, eps).0;
            let (v, v_old, ret) = (values[i] as f64, mb.values[i] as f64, mb.returns[i] as f64);
            total += self.cfg.value_loss_coef * clipped_value_loss(v, v_old, ret, eps).0;
        }
        total / mb.size as f64 - self.cfg.entropy_coef * gaussian::entropy(&sigma)
    }

    /// The gradient `minibatch_step` would apply, without applying it.
    #[cfg(test)]
    fn gradient_of_stored(&mut self, indices: &[usize]) -> Vec<f32> {
        let (no, na) = (self.ac.num_obs(), self.ac.num_actions());
        let mut mb = MiniBatch::new(indices.len(), no, self.ac.critic_inputs(), na, true);
        mb.gather(self, indices, true);
        let saved = (
            self.ac.params.clone(),
            self.adam.clone(),
            self.learning_rate,
            self.cfg.max_grad_norm,
        );
        self.cfg.max_grad_norm = f64::INFINITY;
        self.minibatch_step(&mut mb, false);
        let grads = self.grads.clone();
        self.ac.params = saved.0;
        self.adam = saved.1;
        self.learning_rate = saved.2;
        self.cfg.max_grad_norm = saved.3;
        grads
    }
}

fn normalize(x: &mut [f32]) {
    let n = x.len() as f64;
    let mean = x.iter().map(|&v| v as f64).sum::<f64>() / n;
    // rsl_rl: (a − mean) / (std + 1e-8), std unbiased.
    let var = x.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    let std = var.sqrt();
    for v in x.iter_mut() {
        *v = ((*v as f64 - mean) / (std + 1e-8)) as f32;
    }
}

/// Sums of the mini-batch steps' figures, for their means.
#[derive(Default)]
struct StatsSum {
    stats: UpdateStats,
    updates: usize,
    mirrored: usize,
}

impl StatsSum {
    fn add(&mut self, s: UpdateStats) {
        self.stats.value_loss += s.value_loss;
        self.stats.surrogate_loss += s.surrogate_loss;
        self.stats.entropy += s.entropy;
        self.stats.kl += s.kl;
        if let Some(l) = s.symmetry_loss {
            *self.stats.symmetry_loss.get_or_insert(0.0) += l;
            self.mirrored += 1;
        }
        self.updates += 1;
    }

    fn mean(mut self, learning_rate: f64, mean_std: f64) -> UpdateStats {
        let k = self.updates.max(1) as f64;
        let st = &mut self.stats;
        st.value_loss /= k;
        st.surrogate_loss /= k;
        st.entropy /= k;
        st.kl /= k;
        if let Some(l) = &mut st.symmetry_loss {
            *l /= self.mirrored.max(1) as f64;
        }
        st.learning_rate = learning_rate;
        st.mean_std = mean_std;
        self.stats
    }
}

/// The critic's input rows: the first `critic_obs` numbers of each
/// observation row, then its privileged numbers; the observations
/// themselves when the critic reads them whole and nothing else.
fn critic_rows<'a>(
    obs: &'a [f32],
    critic_obs: usize,
    privileged: &[f32],
    rows: usize,
    out: &'a mut Vec<f32>,
) -> &'a [f32] {
    let (no, ce) = (obs.len() / rows, privileged.len() / rows);
    if ce == 0 && critic_obs == no {
        return obs;
    }
    out.clear();
    for (k, o) in obs.chunks_exact(no).enumerate() {
        out.extend_from_slice(&o[..critic_obs]);
        out.extend_from_slice(&privileged[k * ce..(k + 1) * ce]);
    }
    out
}

/// One mini-batch gathered from the storage.
/// One thread's rows of a mini-batch: its buffers and partial sums. Each
/// shard runs both networks forward and backward on its rows alone (the
/// activations stay in its core's cache, and threads meet once per
/// mini-batch, not once per layer); the shards' gradients are then summed
/// in a fixed order, so the result depends on the thread count only.
#[derive(Default)]
struct Shard {
    actor_tape: Tape,
    critic_tape: Tape,
    mirror_tape: Tape,
    grad_mu: Vec<f32>,
    grad_v: Vec<f32>,
    grads: Vec<f32>,
    grad_sigma: Vec<f64>,
    mirror_raw: Vec<f32>,
    mirror_obs: Vec<f32>,
    mirror_target: Vec<f32>,
    /// A block's observation and critic rows, copied from the rollout.
    obs_rows: Vec<f32>,
    critic_rows: Vec<f32>,
    kl: f64,
    surrogate: f64,
    value_loss: f64,
    mirror_loss: f64,
}

impl Shard {
    fn with_precision(precision: Precision) -> Self {
        Self {
            actor_tape: Tape::with_precision(precision),
            critic_tape: Tape::with_precision(precision),
            mirror_tape: Tape::with_precision(precision),
            ..Self::default()
        }
    }
}

/// What every shard reads: the networks, the settings, the mini-batch.
struct ShardInput<'a> {
    ac: &'a ActorCritic,
    cfg: &'a PpoConfig,
    symmetry: Option<&'a Symmetry>,
    mb: &'a MiniBatch,
    /// Where a block's rows come from when the mini-batch holds none.
    rollout: RolloutRows<'a>,
    sigma: &'a [f32],
    with_mirror: bool,
    /// The networks' weights packed for bf16 passes.
    packed: Option<&'a [PackedWeights; 2]>,
}

/// Rows a bf16 shard takes through forward and backward at once: their
/// activations (≤ 512 KB a layer at 512 units) stay in the core's L2 cache
/// through both passes, instead of going to memory and back (measured
/// beside a training run: the bf16 update 1.6× faster than on whole shards).
const BLOCK_ROWS: usize = 256;

/// The losses' gradients on rows `rows` of the mini-batch, into the shard
/// (means over the whole mini-batch: each row weighs 1 / `mb.size`), taken
/// [`BLOCK_ROWS`] rows at a time. Each row's loss is its own, so the blocks'
/// gradients add up to the whole shard's.
fn shard_step(inp: &ShardInput<'_>, rows: std::ops::Range<usize>, sh: &mut Shard) {
    let na = inp.ac.num_actions();
    (sh.kl, sh.surrogate, sh.value_loss, sh.mirror_loss) = (0.0, 0.0, 0.0, 0.0);
    sh.grad_sigma.clear();
    sh.grad_sigma.resize(na, 0.0);
    sh.grads.clear();
    sh.grads.resize(inp.ac.params.len(), 0.0);
    // f32 takes the shard whole, as before row blocks (its numbers unchanged).
    let block = if inp.packed.is_some() {
        BLOCK_ROWS
    } else {
        rows.len().max(1)
    };
    let mut start = rows.start;
    while start < rows.end {
        let end = (start + block).min(rows.end);
        block_step(inp, start..end, sh);
        start = end;
    }
}

/// [`shard_step`] on one block of rows, adding to the shard's sums.
fn block_step(inp: &ShardInput<'_>, rows: std::ops::Range<usize>, sh: &mut Shard) {
    let (ac, cfg, mb, sigma) = (inp.ac, inp.cfg, inp.mb, inp.sigma);
    let (no, na) = (ac.num_obs(), ac.num_actions());
    let ci = ac.critic.inputs();
    let (a_end, c_end) = ac.split();
    let n = rows.len();
    let (obs, critic_in): (&[f32], &[f32]) = if mb.rows_gathered {
        (
            &mb.obs[rows.start * no..rows.end * no],
            &mb.critic_input()[rows.start * ci..rows.end * ci],
        )
    } else {
        // Copied here, a block at a time, the rows are still in cache when
        // the forward pass reads them.
        let (source, indices) = (&inp.rollout, &mb.indices[rows.clone()]);
        sh.obs_rows.resize(n * no, 0.0);
        for (row, &i) in sh.obs_rows.chunks_exact_mut(no).zip(indices) {
            source.obs_row(i, row);
        }
        if source.own_critic_rows {
            sh.critic_rows.resize(n * ci, 0.0);
            for (row, &i) in sh.critic_rows.chunks_exact_mut(ci).zip(indices) {
                source.critic_row(i, row);
            }
            (&sh.obs_rows, &sh.critic_rows)
        } else {
            (&sh.obs_rows, &sh.obs_rows)
        }
    };
    let packed = inp.packed;
    let (pa, pc) = (packed.map(|p| &p[0]), packed.map(|p| &p[1]));
    ac.forward_packed(
        packed,
        obs,
        critic_in,
        n,
        &mut sh.actor_tape,
        &mut sh.critic_tape,
        1,
    );
    let mu = sh.actor_tape.output();
    let values = sh.critic_tape.output();
    let inv_b = 1.0 / mb.size as f64;
    let eps = cfg.clip_param;
    sh.grad_mu.resize(n * na, 0.0);
    sh.grad_v.resize(n, 0.0);
    let (mut kl, mut surrogate_total, mut value_loss) = (0.0, 0.0, 0.0);
    for (e, i) in rows.clone().enumerate() {
        let r = i * na..(i + 1) * na;
        let mine = e * na..(e + 1) * na;
        kl += gaussian::kl(
            &mb.mus[r.clone()],
            &mb.sigmas[r.clone()],
            &mu[mine.clone()],
            sigma,
        );
        let logp = gaussian::log_prob(&mb.actions[r.clone()], &mu[mine], sigma);
        let ratio = (logp - mb.log_probs[i] as f64).exp();
        let (loss, d) = surrogate(ratio, mb.advantages[i] as f64, eps);
        surrogate_total += loss * inv_b;
        let dlogp = d * inv_b;
        for j in 0..na {
            let (a, m, s) = (
                mb.actions[i * na + j] as f64,
                mu[e * na + j] as f64,
                sigma[j] as f64,
            );
            sh.grad_mu[e * na + j] = (dlogp * (a - m) / (s * s)) as f32;
            sh.grad_sigma[j] += dlogp * ((a - m).powi(2) / (s * s * s) - 1.0 / s);
        }
        let (v, v_old, ret) = (values[e] as f64, mb.values[i] as f64, mb.returns[i] as f64);
        let dv = if cfg.use_clipped_value_loss {
            let (loss, d) = clipped_value_loss(v, v_old, ret, eps);
            value_loss += loss * inv_b;
            d
        } else {
            value_loss += (v - ret).powi(2) * inv_b;
            2.0 * (v - ret)
        };
        sh.grad_v[e] = (cfg.value_loss_coef * dv * inv_b) as f32;
    }
    sh.kl += kl;
    sh.surrogate += surrogate_total;
    sh.value_loss += value_loss;
    let (ga, rest) = sh.grads.split_at_mut(a_end);
    let (gc, _) = rest.split_at_mut(c_end - a_end);
    ac.actor.backward_packed(
        &ac.params[..a_end],
        pa,
        obs,
        &mut sh.actor_tape,
        &sh.grad_mu,
        ga,
        1,
    );
    ac.critic.backward_packed(
        &ac.params[a_end..c_end],
        pc,
        critic_in,
        &mut sh.critic_tape,
        &sh.grad_v,
        gc,
        1,
    );
    let coef = cfg.symmetry_coef;
    if let Some(symmetry) = inp.symmetry.filter(|_| inp.with_mirror && coef > 0.0) {
        sh.mirror_obs.resize(n * no, 0.0);
        sh.mirror_target.resize(n * na, 0.0);
        // Stored observations are normalised: mirror the raw ones.
        match &ac.normalizer {
            Some(norm) => {
                sh.mirror_raw.clear();
                sh.mirror_raw.extend_from_slice(obs);
                norm.invert(&mut sh.mirror_raw);
                symmetry
                    .observation
                    .apply_rows(&sh.mirror_raw, &mut sh.mirror_obs);
                norm.apply(&mut sh.mirror_obs);
            }
            None => symmetry.observation.apply_rows(obs, &mut sh.mirror_obs),
        }
        symmetry
            .action
            .apply_rows(sh.actor_tape.output(), &mut sh.mirror_target);
        let params = &ac.params[..a_end];
        ac.actor
            .forward_packed(params, pa, &sh.mirror_obs, n, &mut sh.mirror_tape, 1);
        let scale = 1.0 / (mb.size * na) as f64;
        let mut loss = 0.0;
        for (target, &out) in sh.mirror_target.iter_mut().zip(sh.mirror_tape.output()) {
            let d = (out - *target) as f64;
            loss += d * d;
            *target = (2.0 * coef * d * scale) as f32;
        }
        ac.actor.backward_packed(
            params,
            pa,
            &sh.mirror_obs,
            &mut sh.mirror_tape,
            &sh.mirror_target,
            &mut sh.grads[..a_end],
            1,
        );
        sh.mirror_loss += coef * loss * scale;
    }
}

/// Fewest rows a shard takes (below, threads cost more than they save).
const SHARD_MIN_ROWS: usize = 512;

struct MiniBatch {
    size: usize,
    capacity: usize,
    /// The rollout rows it holds, in order.
    indices: Vec<usize>,
    /// Whether `obs` and `critic_obs` hold those rows (else the shards
    /// copy them block by block).
    rows_gathered: bool,
    /// Whether it has room for the rows' observations and critic inputs.
    with_rows: bool,
    /// Whether the critic reads rows of its own (`CriticInputs::own_rows`).
    own_critic_rows: bool,
    /// Empty unless the mini-batch was made `with_rows`.
    obs: Vec<f32>,
    /// The critic's rows when they differ from the observations (else empty).
    critic_obs: Vec<f32>,
    actions: Vec<f32>,
    log_probs: Vec<f32>,
    values: Vec<f32>,
    mus: Vec<f32>,
    sigmas: Vec<f32>,
    advantages: Vec<f32>,
    returns: Vec<f32>,
}

impl MiniBatch {
    /// Room for `size` rows; for their observations and critic inputs too
    /// only `with_rows` (the serial step's: the shards copy their own).
    fn new(size: usize, no: usize, critic: CriticInputs, na: usize, with_rows: bool) -> Self {
        let rows = if with_rows { size } else { 0 };
        let own_critic_rows = critic.own_rows(no);
        Self {
            size,
            capacity: size,
            indices: Vec::with_capacity(size),
            with_rows,
            rows_gathered: false,
            own_critic_rows,
            obs: vec![0.0; rows * no],
            critic_obs: vec![
                0.0;
                if own_critic_rows {
                    rows * (critic.obs + critic.extra)
                } else {
                    0
                }
            ],
            actions: vec![0.0; size * na],
            log_probs: vec![0.0; size],
            values: vec![0.0; size],
            mus: vec![0.0; size * na],
            sigmas: vec![0.0; size * na],
            advantages: vec![0.0; size],
            returns: vec![0.0; size],
        }
    }

    /// Whether it holds `size` rows, with their observations unless
    /// `sharded` (the shards copy their own).
    fn fits(&self, size: usize, sharded: bool) -> bool {
        self.capacity >= size && (sharded || self.with_rows)
    }

    /// The critic's input: its own rows, or the observations.
    fn critic_input(&self) -> &[f32] {
        if self.own_critic_rows {
            &self.critic_obs
        } else {
            &self.obs
        }
    }

    /// The mini-batch's `indices` and their per-row numbers; with `rows`,
    /// their observations and critic inputs too (else the shards gather
    /// theirs block by block, [`block_step`]).
    fn gather(&mut self, p: &Ppo, indices: &[usize], rows: bool) {
        use rayon::prelude::*;
        let na = p.ac.num_actions();
        let source = RolloutRows::of(p);
        let (no, ci) = (p.ac.num_obs(), p.ac.critic.inputs());
        self.size = indices.len();
        self.indices.clear();
        self.indices.extend_from_slice(indices);
        self.rows_gathered = rows;
        // The observation rows, the bulk of the copying, on the learner's
        // threads (a copy: the same numbers whatever the split).
        assert!(
            !rows || self.with_rows,
            "a mini-batch made without rows gathers none"
        );
        let own_rows = self.own_critic_rows;
        let (obs, critic) = (
            &mut self.obs[..if rows { indices.len() * no } else { 0 }],
            &mut self.critic_obs[..if rows && own_rows {
                indices.len() * ci
            } else {
                0
            }],
        );
        if p.threads > 1 {
            obs.par_chunks_mut(no)
                .zip(indices.par_iter())
                .with_min_len(256)
                .for_each(|(row, &i)| source.obs_row(i, row));
            critic
                .par_chunks_mut(ci)
                .zip(indices.par_iter())
                .with_min_len(256)
                .for_each(|(row, &i)| source.critic_row(i, row));
        } else {
            obs.chunks_mut(no)
                .zip(indices)
                .for_each(|(row, &i)| source.obs_row(i, row));
            critic
                .chunks_mut(ci)
                .zip(indices)
                .for_each(|(row, &i)| source.critic_row(i, row));
        }
        for (k, &i) in indices.iter().enumerate() {
            self.actions[k * na..(k + 1) * na].copy_from_slice(&p.actions[i * na..(i + 1) * na]);
            self.mus[k * na..(k + 1) * na].copy_from_slice(&p.mus[i * na..(i + 1) * na]);
            self.sigmas[k * na..(k + 1) * na].copy_from_slice(&p.sigmas[i * na..(i + 1) * na]);
            self.log_probs[k] = p.log_probs[i];
            self.values[k] = p.values[i];
            self.advantages[k] = p.advantages[i];
            self.returns[k] = p.returns[i];
        }
    }
}

/// The stored rollout's observation rows and the critic's rows made from
/// them: what a mini-batch copies out, row by row.
#[derive(Clone, Copy)]
struct RolloutRows<'a> {
    obs: &'a [f32],
    extra: &'a [f32],
    /// Observation length, the critic's share of it, privileged length.
    no: usize,
    co: usize,
    ce: usize,
    /// Whether the critic's rows differ from the observations.
    own_critic_rows: bool,
}

impl<'a> RolloutRows<'a> {
    fn of(p: &'a Ppo) -> Self {
        Self::new(&p.ac, &p.obs, &p.critic_extra)
    }

    /// The rows of `obs` and `extra` as `ac`'s networks read them.
    fn new(ac: &ActorCritic, obs: &'a [f32], extra: &'a [f32]) -> Self {
        let (no, ce) = (ac.num_obs(), ac.critic_extra());
        Self {
            obs,
            extra,
            no,
            co: ac.critic_obs,
            ce,
            own_critic_rows: ac.critic_inputs().own_rows(no),
        }
    }

    fn obs_row(&self, i: usize, row: &mut [f32]) {
        row.copy_from_slice(&self.obs[i * self.no..(i + 1) * self.no]);
    }

    /// The critic's input for row `i`: the observation's first `co`
    /// numbers, then the privileged ones.
    fn critic_row(&self, i: usize, row: &mut [f32]) {
        let (no, co, ce) = (self.no, self.co, self.ce);
        row[..co].copy_from_slice(&self.obs[i * no..i * no + co]);
        row[co..].copy_from_slice(&self.extra[i * ce..(i + 1) * ce]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_clipped_surrogate_on_hand_made_numbers() {
        // Positive advantage, ratio above 1 + ε: clipped, flat.
        assert_eq!(surrogate(1.5, 2.0, 0.2), (-2.4, 0.0));
        // Positive advantage, ratio below 1 − ε: −A r is the larger (less negative? no: −1.0 vs −1.6).
        let (l, d) = surrogate(0.5, 2.0, 0.2);
        assert_eq!((l, d), (-1.0, -1.0));
        // Negative advantage, ratio above 1 + ε: −A r = 1.5 beats −A 1.2 = 1.2.
        assert_eq!(surrogate(1.5, -1.0, 0.2), (1.5, 1.5));
        // Inside the trust region: plain −A r.
        assert_eq!(
            surrogate(1.1, 3.0, 0.2),
            (-3.3000000000000003, -3.3000000000000003)
        );
    }

    #[test]
    fn the_clipped_value_loss_on_hand_made_numbers() {
        // v moved 0.5 from v_old = 0 towards R = 1 with ε 0.2: max((0.5)², (0.8)²) through the clip, flat.
        let (l, d) = clipped_value_loss(0.5, 0.0, 1.0, 0.2);
        assert!((l - 0.64).abs() < 1e-12 && d == 0.0);
        // v moved past R: the unclipped error is larger.
        let (l, d) = clipped_value_loss(1.5, 0.0, 1.0, 0.2);
        assert!((l - 0.64).abs() < 1e-12 && d == 0.0, "{l} {d}");
        let (l, d) = clipped_value_loss(-0.5, 0.0, 1.0, 0.2);
        assert!((l - 2.25).abs() < 1e-12 && (d + 3.0).abs() < 1e-12);
    }

    #[test]
    fn the_learning_rate_rule() {
        assert!((adapt_learning_rate(1e-3, 0.03, 0.01) - 1e-3 / 1.5).abs() < 1e-15);
        assert!((adapt_learning_rate(1e-3, 0.004, 0.01) - 1.5e-3).abs() < 1e-15);
        assert_eq!(adapt_learning_rate(1e-3, 0.01, 0.01), 1e-3);
        assert_eq!(adapt_learning_rate(1e-3, 0.0, 0.01), 1e-3);
        assert_eq!(adapt_learning_rate(1e-5, 1.0, 0.01), 1e-5);
        assert_eq!(adapt_learning_rate(9e-3, 0.0001, 0.01), 1e-2);
    }

    /// The hand-written gradient of the whole PPO loss (actor, critic,
    /// standard deviation) against central finite differences, with a
    /// symmetric critic, one that reads two privileged numbers, and one that
    /// reads the observation's first two numbers and two privileged ones.
    #[test]
    fn the_ppo_gradient_matches_finite_differences() {
        for (std_type, co, ce) in [
            (StdType::Scalar, 3, 0),
            (StdType::Log, 3, 0),
            (StdType::Scalar, 3, 2),
            (StdType::Scalar, 2, 2),
        ] {
            let cfg = PpoConfig {
                actor_hidden: vec![8, 6],
                critic_hidden: vec![7],
                steps_per_env: 1,
                std_type,
                init_noise_std: 0.7,
                threads: 1,
                ..PpoConfig::default()
            };
            let (no, na, b) = (3, 2, 6);
            let critic = CriticInputs { obs: co, extra: ce };
            let mut ppo = Ppo::with_critic(no, critic, na, b, cfg);
            let mut rng = Rng::new(5);
            let obs: Vec<f32> = (0..b * no).map(|_| rng.normal() as f32).collect();
            let privileged: Vec<f32> = (0..b * ce).map(|_| rng.normal() as f32).collect();
            ppo.act_asymmetric(&obs, &privileged);
            ppo.process_step(&vec![0.0; b], &vec![false; b], &vec![false; b]);
            // Advantages and returns by hand; old values a little off the current
            // ones (inside the value clip), old log-probs a little off (inside the ratio clip).
            for i in 0..b {
                ppo.advantages[i] = rng.normal() as f32;
                ppo.returns[i] = rng.normal() as f32;
                ppo.values[i] += 0.05 * rng.normal() as f32;
                ppo.log_probs[i] += 0.05 * rng.normal() as f32;
            }
            let idx: Vec<usize> = (0..b).collect();
            let analytic = ppo.gradient_of_stored(&idx);
            let params = ppo.ac.params.clone();
            let mut worst: f64 = 0.0;
            for k in 0..params.len() {
                let h = 1e-3;
                ppo.ac.params[k] = params[k] + h;
                let up = ppo.loss_of_stored(&idx);
                ppo.ac.params[k] = params[k] - h;
                let down = ppo.loss_of_stored(&idx);
                ppo.ac.params[k] = params[k];
                let numeric = (up - down) / (2.0 * h as f64);
                worst = worst.max((numeric - analytic[k] as f64).abs() / (1e-2 + numeric.abs()));
            }
            assert!(
                worst < 2e-2,
                "{std_type:?}, critic on {co} + {ce}: worst relative gradient error {worst:e}"
            );
        }
    }

    /// The shards copy their own rows from the rollout, a block at a time,
    /// when the mini-batch holds none: the same update, bit for bit, as from
    /// the gathered rows, in f32 on two threads (whole shards) and in bf16
    /// where the CPU has it (blocks of 256 rows), with the critic on rows of
    /// its own and on the observations.
    #[test]
    fn shards_copying_their_own_rows_step_as_from_the_gathered_ones() {
        let mut precisions = vec![Precision::F32];
        if crate::bf16::available() {
            precisions.push(Precision::Bf16);
        }
        for precision in precisions {
            for critic in [
                CriticInputs { obs: 2, extra: 3 },
                CriticInputs { obs: 5, extra: 0 },
            ] {
                let (no, na, b) = (5, 2, 2100);
                let step = |rows_gathered: bool| {
                    let cfg = PpoConfig {
                        actor_hidden: vec![16],
                        critic_hidden: vec![16],
                        steps_per_env: 1,
                        threads: 2,
                        precision,
                        ..PpoConfig::default()
                    };
                    let mut ppo = Ppo::with_critic(no, critic, na, b, cfg);
                    let mut rng = Rng::new(3);
                    let obs: Vec<f32> = (0..b * no).map(|_| rng.normal() as f32).collect();
                    let privileged: Vec<f32> =
                        (0..b * critic.extra).map(|_| rng.normal() as f32).collect();
                    ppo.act_asymmetric(&obs, &privileged);
                    ppo.process_step(&vec![0.0; b], &vec![false; b], &vec![false; b]);
                    for i in 0..b {
                        ppo.advantages[i] = rng.normal() as f32;
                        ppo.returns[i] = rng.normal() as f32;
                    }
                    let mut order: Vec<usize> = (0..b).collect();
                    ppo.shuffle(&mut order);
                    let mut mb = MiniBatch::new(b, no, ppo.ac.critic_inputs(), na, rows_gathered);
                    mb.gather(&ppo, &order, rows_gathered);
                    assert!(ppo.takes_shards(b));
                    ppo.minibatch_step(&mut mb, false);
                    ppo.ac.params
                };
                let (gathered, copied) = (step(true), step(false));
                let differ = gathered.iter().zip(&copied).filter(|(a, b)| a != b).count();
                assert_eq!(
                    differ, 0,
                    "{precision:?}, critic on {critic:?}: parameters differ"
                );
            }
        }
    }

    /// A critic on the observation's first two numbers and three privileged
    /// ones: its values are its network on rows built by hand from those,
    /// at acting and at bootstrapping, so changing the other observation
    /// numbers moves the actor's means and not the values.
    #[test]
    fn a_critic_on_the_observations_first_numbers_reads_only_those() {
        let cfg = PpoConfig {
            actor_hidden: vec![8],
            critic_hidden: vec![7],
            steps_per_env: 1,
            threads: 1,
            ..PpoConfig::default()
        };
        let (no, na, b) = (5, 2, 4);
        let critic = CriticInputs { obs: 2, extra: 3 };
        let mut rng = Rng::new(9);
        let obs: Vec<f32> = (0..b * no).map(|_| rng.normal() as f32).collect();
        let privileged: Vec<f32> = (0..b * 3).map(|_| rng.normal() as f32).collect();
        let mut other = obs.clone();
        for (k, x) in other.iter_mut().enumerate() {
            if k % no >= 2 {
                *x += 1.0;
            }
        }
        let mut rows = Vec::new();
        for e in 0..b {
            rows.extend_from_slice(&obs[e * no..e * no + 2]);
            rows.extend_from_slice(&privileged[e * 3..(e + 1) * 3]);
        }
        let mut one = Ppo::with_critic(no, critic, na, b, cfg.clone());
        let mut two = Ppo::with_critic(no, critic, na, b, cfg);
        one.act_asymmetric(&obs, &privileged);
        two.act_asymmetric(&other, &privileged);
        let (a_end, c_end) = one.ac.split();
        let mut tape = Tape::default();
        one.ac
            .critic
            .forward(&one.ac.params[a_end..c_end], &rows, b, &mut tape, 1);
        assert_eq!(&one.values[..b], tape.output());
        assert_eq!(one.values, two.values);
        assert_ne!(one.mus, two.mus);
        assert_eq!(one.bootstrap_values(&other, &privileged), tape.output());
    }

    /// A one-step task whose reward is a number only the critic is shown:
    /// the asymmetric critic learns the value (the reward itself, episodes
    /// end every step), the symmetric one can do no better than its mean,
    /// the variance of a uniform ±1 (1/3); the actor reads no more than it did.
    #[test]
    fn an_asymmetric_critic_learns_a_value_only_privileged_numbers_reveal() {
        let cfg = PpoConfig {
            actor_hidden: vec![8],
            critic_hidden: vec![16],
            steps_per_env: 8,
            num_mini_batches: 4,
            learning_rate: 3e-3,
            use_clipped_value_loss: false,
            threads: 1,
            ..PpoConfig::default()
        };
        let (envs, no) = (64, 2);
        let value_error = |ce: usize| {
            let mut ppo = Ppo::asymmetric(no, ce, 1, envs, cfg.clone());
            assert_eq!(ppo.ac.num_obs(), no);
            let mut rng = Rng::new(3);
            let obs = vec![0.5f32; envs * no];
            let mut hidden = vec![0.0f32; envs];
            let mut last = 0.0;
            for _ in 0..60 {
                for _ in 0..cfg.steps_per_env {
                    hidden
                        .iter_mut()
                        .for_each(|h| *h = (2.0 * rng.unit() - 1.0) as f32);
                    let privileged = if ce > 0 { hidden.clone() } else { Vec::new() };
                    ppo.act_asymmetric(&obs, &privileged);
                    ppo.process_step(&hidden, &vec![true; envs], &vec![false; envs]);
                }
                let privileged = if ce > 0 { vec![0.0; envs] } else { Vec::new() };
                last = ppo.update_asymmetric(&obs, &privileged).value_loss;
            }
            last
        };
        let (symmetric, asymmetric) = (value_error(0), value_error(1));
        assert!(symmetric > 0.25, "symmetric value loss {symmetric}");
        assert!(asymmetric < 0.03, "asymmetric value loss {asymmetric}");
    }

    /// The mirror loss's gradient against finite differences of
    /// `c · mean (μ(M_o o) − T)²` with the target `T = M_a μ(o)` held at the
    /// starting parameters; and the loss alone, descended, makes the actor
    /// answer a mirrored observation with the mirrored action.
    #[test]
    fn the_mirror_loss_gradient_matches_finite_differences_and_descending_it_mirrors_the_actor() {
        use crate::symmetry::SignedPermutation;
        let cfg = PpoConfig {
            actor_hidden: vec![8, 6],
            critic_hidden: vec![4],
            steps_per_env: 1,
            threads: 1,
            symmetry_coef: 0.5,
            ..PpoConfig::default()
        };
        let (no, na, b) = (4, 2, 6);
        let mut ppo = Ppo::new(no, na, b, cfg);
        let wrong = Symmetry {
            observation: SignedPermutation {
                index: vec![1, 0, 2],
                sign: vec![1.0; 3],
            },
            action: SignedPermutation {
                index: vec![1, 0],
                sign: vec![1.0; 2],
            },
        };
        assert!(ppo.set_symmetry(wrong).is_err());
        // Observations: 0 ↔ 1, 2 negated, 3 kept; actions: 0 ↔ 1.
        let symmetry = Symmetry {
            observation: SignedPermutation {
                index: vec![1, 0, 2, 3],
                sign: vec![1.0, 1.0, -1.0, 1.0],
            },
            action: SignedPermutation {
                index: vec![1, 0],
                sign: vec![1.0, 1.0],
            },
        };
        ppo.set_symmetry(symmetry.clone()).unwrap();
        let mut rng = Rng::new(9);
        let obs: Vec<f32> = (0..b * no).map(|_| rng.normal() as f32).collect();
        let mut mirrored = vec![0.0; b * no];
        symmetry.observation.apply_rows(&obs, &mut mirrored);
        let mean_action = |ppo: &Ppo, x: &[f32]| {
            let mut tape = Tape::default();
            ppo.ac
                .actor
                .forward(ppo.ac.actor_params(), x, b, &mut tape, 1);
            tape.output().to_vec()
        };
        let mu = mean_action(&ppo, &obs);
        let mut target = vec![0.0; b * na];
        symmetry.action.apply_rows(&mu, &mut target);
        let loss_at = |ppo: &Ppo| {
            let out = mean_action(ppo, &mirrored);
            let sq: f64 = out
                .iter()
                .zip(&target)
                .map(|(o, t)| (*o as f64 - *t as f64).powi(2))
                .sum();
            0.5 * sq / (b * na) as f64
        };
        ppo.grads.iter_mut().for_each(|g| *g = 0.0);
        let loss = ppo.mirror_loss(&obs, &mu, b).unwrap();
        assert!((loss - loss_at(&ppo)).abs() < 1e-6 * (1.0 + loss));
        let analytic = ppo.grads.clone();
        let (a_end, _) = ppo.ac.split();
        assert!(analytic[a_end..].iter().all(|&g| g == 0.0), "actor only");
        let params = ppo.ac.params.clone();
        let mut worst: f64 = 0.0;
        for k in 0..a_end {
            let h = 1e-3;
            ppo.ac.params[k] = params[k] + h;
            let up = loss_at(&ppo);
            ppo.ac.params[k] = params[k] - h;
            let down = loss_at(&ppo);
            ppo.ac.params[k] = params[k];
            let numeric = (up - down) / (2.0 * h as f64);
            worst = worst.max((numeric - analytic[k] as f64).abs() / (1e-2 + numeric.abs()));
        }
        assert!(worst < 2e-2, "worst relative gradient error {worst:e}");

        // Descent on the mirror loss alone.
        for _ in 0..300 {
            let mu = mean_action(&ppo, &obs);
            ppo.grads.iter_mut().for_each(|g| *g = 0.0);
            ppo.mirror_loss(&obs, &mu, b);
            ppo.adam.update(&mut ppo.ac.params, &ppo.grads, 1e-2);
        }
        let mu = mean_action(&ppo, &obs);
        let after = ppo.mirror_loss(&obs, &mu, b).unwrap();
        assert!(after < loss / 20.0, "mirror loss {loss} → {after}");
    }
}
