//! PPO with a clipped surrogate, for the cat robot, in one file.
//!
//! The model is CleanRL's `ppo_continuous_action.py`:
//! * actor and critic MLPs (64-64 tanh), orthogonal init;
//! * a diagonal Gaussian with a state-independent log-std;
//! * GAE(γ, λ), advantages normalised per minibatch;
//! * the clipped surrogate, a **clipped** value loss, an entropy bonus;
//! * global gradient-norm clipping, Adam with a linearly annealed learning rate;
//! * running observation normalisation (updated after each rollout with what it
//!   saw) and reward scaling (saved with the policy);
//! * time-limit truncation bootstrapped (γ V(final obs) added), not treated as terminal.
//!
//! Rollouts act on the host through [`cat_policies::LearnedPolicy`], the same
//! inference `policies eval` uses; candle (one thread) does the learning. Every
//! random number comes from one seeded ChaCha8 stream, so a seed and `--envs`
//! fix the final weights bit for bit.

use anyhow::{Context, Result};
use candle_core::{Device, Tensor, Var, D};
use cat_env::cat_env::{ACT_DIM, OBS_DIM};
use cat_env::{ActionMode, EnvConfig, Randomization, RobotModel, VecEnv};
use cat_policies::learned::{CheckpointMeta, LearnedPolicy, NamedTensors, CHECKPOINT_FORMAT};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// Every hyperparameter, its default, and why.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, clap::Args)]
pub struct PpoConfig {
    /// Environment steps in all. 600k: enough for the `paper` preset to land within 1°.
    #[arg(long, default_value_t = 600_000)]
    pub total_steps: u64,
    /// Control steps per environment per rollout. 256: about 8 whole episodes (~31 steps) per env.
    #[arg(long, default_value_t = 256)]
    pub num_steps: usize,
    /// Adam learning rate (annealed). 2e-3: with CleanRL's 3e-4 the policy kept
    /// the fast twist it found first, at 3.4 to 4.8 J; this one spreads the
    /// motion over the whole fall, at about 0.5 J (README).
    #[arg(long, default_value_t = 2e-3)]
    pub learning_rate: f64,
    /// Anneal the learning rate linearly to 0. Stabilises the last updates.
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    pub anneal_lr: bool,
    /// Discount. 0.995: episodes are ~31 steps and the reward comes at touch-down.
    #[arg(long, default_value_t = 0.995)]
    pub gamma: f64,
    /// GAE λ. 0.95: CleanRL's default.
    #[arg(long, default_value_t = 0.95)]
    pub gae_lambda: f64,
    /// Minibatches per epoch. 4: minibatches of 128 keep candle's per-op cost small.
    #[arg(long, default_value_t = 4)]
    pub num_minibatches: usize,
    /// Epochs over each rollout. 10: CleanRL's default.
    #[arg(long, default_value_t = 10)]
    pub update_epochs: usize,
    /// Surrogate clipping. 0.2: the PPO paper's.
    #[arg(long, default_value_t = 0.2)]
    pub clip_coef: f64,
    /// Entropy bonus. 0: the Gaussian's std is learned; the target is a precise landing.
    #[arg(long, default_value_t = 0.0)]
    pub ent_coef: f64,
    /// Weight of the bound loss, Σ over servos of the squared excess of the mean
    /// action beyond ±1 (rl_games' `bounds_loss_coef`). A mean far past the
    /// clip makes every sample the same clipped action, so exploration of that
    /// servo stops (legs left pinned at their limit). 0: off.
    #[arg(long, default_value_t = 0.0)]
    #[serde(default)]
    pub bound_coef: f64,
    /// Value loss weight. 0.5: CleanRL's default.
    #[arg(long, default_value_t = 0.5)]
    pub vf_coef: f64,
    /// Global gradient-norm bound. 0.5: CleanRL's default.
    #[arg(long, default_value_t = 0.5)]
    pub max_grad_norm: f64,
    /// Stop an update's epochs early past this approximate KL (0: never).
    #[arg(long, default_value_t = 0.0)]
    pub target_kl: f64,
    /// Width of each of the two hidden layers. 64: CleanRL's default.
    #[arg(long, default_value_t = 64)]
    pub hidden: usize,
    /// Initial log-std of the Gaussian. −1: explores ±37 % of the servo range at
    /// first; at −0.5 (±60 %) the legs flail, and some runs kept a costly leg swing.
    #[arg(long, default_value_t = -1.0, allow_negative_numbers = true)]
    pub init_log_std: f64,
    /// Clip of normalised observations and scaled rewards. 10: CleanRL's wrappers'.
    #[arg(long, default_value_t = 10.0)]
    pub obs_clip: f64,
    /// Adam ε. 1e-5: CleanRL's.
    #[arg(long, default_value_t = 1e-5)]
    pub adam_eps: f64,
    /// Energy weight (reward per J) at the start of training. 1: light enough that
    /// an upright, landing-ready landing is found before work is squeezed out.
    #[arg(long, default_value_t = 1.0)]
    pub energy_weight_start: f64,
    /// Energy weight at the end, reached linearly. 2.5: see the reward's `energy_per_j`.
    #[arg(long, default_value_t = 2.5)]
    pub energy_weight_end: f64,
    /// Landing-ready weight at the start of training. 10: the reward's `ready`.
    #[arg(long, default_value_t = 10.0)]
    #[serde(default = "reward_ready")]
    pub ready_weight_start: f64,
    /// Landing-ready weight at the end, reached linearly. 10: the reward's `ready`.
    #[arg(long, default_value_t = 10.0)]
    #[serde(default = "reward_ready")]
    pub ready_weight_end: f64,
    /// Fraction of training over which the landing-ready weight ramps from start
    /// to end (then holds).
    #[arg(long, default_value_t = 1.0)]
    #[serde(default = "one")]
    pub ready_ramp: f64,
    /// Fraction of training over which the release spread widens linearly from
    /// MODEL.md's exact drop to the preset's (then holds). 0: the preset's
    /// spread from the first update.
    #[arg(long, default_value_t = 0.0)]
    #[serde(default)]
    pub spread_ramp: f64,
}

fn one() -> f64 {
    1.0
}

/// Checkpoints written before the readiness curriculum had the reward's weight.
fn reward_ready() -> f64 {
    cat_env::reward::RewardConfig::default().ready
}

impl Default for PpoConfig {
    /// The defaults declared on the fields (one place for each value).
    fn default() -> Self {
        #[derive(clap::Parser)]
        struct Defaults {
            #[command(flatten)]
            cfg: PpoConfig,
        }
        <Defaults as clap::Parser>::parse_from(["ppo"]).cfg
    }
}

/// The curricula: each weight at update `update` of `updates`.
impl PpoConfig {
    /// A weight going linearly from `start` to `end` over the first `over`
    /// fraction of the updates, then holding.
    fn ramp(start: f64, end: f64, over: f64, update: u64, updates: u64) -> f64 {
        let ramp = updates.max(1) as f64 * over.max(1e-9);
        let frac = (update as f64 / ramp).min(1.0);
        start + frac * (end - start)
    }

    /// The energy weight, reward per J.
    pub fn energy_weight_at(&self, update: u64, updates: u64) -> f64 {
        Self::ramp(
            self.energy_weight_start,
            self.energy_weight_end,
            1.0,
            update,
            updates,
        )
    }

    /// The landing-ready weight.
    pub fn ready_weight_at(&self, update: u64, updates: u64) -> f64 {
        let (start, end) = (self.ready_weight_start, self.ready_weight_end);
        Self::ramp(start, end, self.ready_ramp, update, updates)
    }

    /// How far the release spread has widened, 0 (MODEL.md's exact drop) to 1 (the preset's).
    pub fn spread_at(&self, update: u64, updates: u64) -> f64 {
        if self.spread_ramp <= 0.0 {
            1.0
        } else {
            Self::ramp(0.0, 1.0, self.spread_ramp, update, updates)
        }
    }

    /// `preset` (an env config of [`env_config`]) with the curricula's reward
    /// weights and release spread.
    pub fn env_config_at(&self, preset: &EnvConfig, update: u64, updates: u64) -> EnvConfig {
        let mut cfg = *preset;
        cfg.reward.energy_per_j = self.energy_weight_at(update, updates);
        cfg.reward.ready = self.ready_weight_at(update, updates);
        let spread = self.spread_at(update, updates);
        cfg.randomization = Randomization::PAPER.lerp(&preset.randomization, spread);
        cfg
    }

    /// Updates in a run of `n_envs` environments.
    pub fn num_updates(&self, n_envs: usize) -> u64 {
        self.total_steps.div_ceil((n_envs * self.num_steps) as u64)
    }
}

/// Running mean and variance (Chan et al.), as Gymnasium's normalisation wrappers keep them.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RunningMeanStd {
    pub mean: Vec<f64>,
    pub var: Vec<f64>,
    pub count: f64,
}

impl RunningMeanStd {
    pub fn new(n: usize) -> Self {
        RunningMeanStd {
            mean: vec![0.0; n],
            var: vec![1.0; n],
            count: 1e-4,
        }
    }
    /// Update with a batch of rows of width `mean.len()`.
    pub fn update(&mut self, batch: &[f32]) {
        let n = self.mean.len();
        let rows = batch.len() / n;
        if rows == 0 {
            return;
        }
        for i in 0..n {
            let col = (0..rows).map(|r| batch[r * n + i] as f64);
            let bm = col.clone().sum::<f64>() / rows as f64;
            let bv = col.map(|x| (x - bm) * (x - bm)).sum::<f64>() / rows as f64;
            let tot = self.count + rows as f64;
            let delta = bm - self.mean[i];
            let m2 = self.var[i] * self.count
                + bv * rows as f64
                + delta * delta * self.count * rows as f64 / tot;
            self.mean[i] += delta * rows as f64 / tot;
            self.var[i] = m2 / tot;
        }
        self.count += rows as f64;
    }
}

/// The networks as candle variables, in one fixed (sorted) order.
pub struct Net {
    pub names: Vec<String>,
    pub vars: Vec<Var>,
    pub hidden: usize,
}

/// Orthogonal matrix (rows × cols) scaled by `gain`, from a seeded Gaussian (QR).
fn orthogonal(rows: usize, cols: usize, gain: f64, rng: &mut ChaCha8Rng) -> Vec<f32> {
    use cat_env::nalgebra::DMatrix;
    let (r, c) = (rows.max(cols), rows.min(cols));
    let a = DMatrix::<f64>::from_fn(r, c, |_, _| StandardNormal.sample(rng));
    let qr = a.qr();
    let (mut q, rr) = (qr.q(), qr.r());
    for j in 0..c {
        if rr[(j, j)] < 0.0 {
            q.column_mut(j).neg_mut();
        }
    }
    let m = if rows >= cols { q } else { q.transpose() };
    (0..rows)
        .flat_map(|i| (0..cols).map(move |j| (i, j)))
        .map(|(i, j)| (gain * m[(i, j)]) as f32)
        .collect()
}

impl Net {
    /// Fresh networks: orthogonal weights (gain √2 hidden, 0.01 actor head, 1 critic head), zero biases.
    pub fn new(cfg: &PpoConfig, rng: &mut ChaCha8Rng) -> Result<Self> {
        let h = cfg.hidden;
        let mut t: NamedTensors = NamedTensors::new();
        for (prefix, out, head_gain) in [("actor", ACT_DIM, 0.01), ("critic", 1, 1.0)] {
            let dims = [
                (OBS_DIM, h, 2f64.sqrt()),
                (h, h, 2f64.sqrt()),
                (h, out, head_gain),
            ];
            for (k, (i, o, g)) in dims.into_iter().enumerate() {
                t.insert(
                    format!("{prefix}.{k}.weight"),
                    (vec![o, i], orthogonal(o, i, g, rng)),
                );
                t.insert(format!("{prefix}.{k}.bias"), (vec![o], vec![0.0; o]));
            }
        }
        t.insert(
            "actor.log_std".into(),
            (vec![ACT_DIM], vec![cfg.init_log_std as f32; ACT_DIM]),
        );
        Self::from_tensors(&t, h)
    }

    pub fn from_tensors(t: &NamedTensors, hidden: usize) -> Result<Self> {
        let mut names = Vec::new();
        let mut vars = Vec::new();
        for (name, (shape, data)) in t {
            names.push(name.clone());
            vars.push(Var::from_tensor(&Tensor::from_vec(
                data.clone(),
                shape.as_slice(),
                &Device::Cpu,
            )?)?);
        }
        Ok(Net {
            names,
            vars,
            hidden,
        })
    }

    fn var(&self, name: &str) -> &Tensor {
        let i = self
            .names
            .binary_search_by(|n| n.as_str().cmp(name))
            .expect("known parameter name");
        self.vars[i].as_tensor()
    }

    /// tanh as 2σ(2x) − 1: equal to 1e-7 and 3.5–4× faster than candle's scalar tanh.
    fn tanh(x: &Tensor) -> Result<Tensor> {
        Ok(candle_nn::ops::sigmoid(&x.affine(2.0, 0.0)?)?.affine(2.0, -1.0)?)
    }

    fn mlp(&self, prefix: &str, x: &Tensor) -> Result<Tensor> {
        let mut h = x.clone();
        for k in 0..3 {
            let w = self.var(&format!("{prefix}.{k}.weight"));
            let b = self.var(&format!("{prefix}.{k}.bias"));
            h = h.matmul(&w.t()?)?.broadcast_add(b)?;
            if k < 2 {
                h = Self::tanh(&h)?;
            }
        }
        Ok(h)
    }

    /// The actor's mean action for a batch of normalised observations (rows × OBS_DIM).
    pub fn actor_mean(&self, obs: &Tensor) -> Result<Tensor> {
        self.mlp("actor", obs)
    }

    /// Named f32 tensors (the layout of `policy.safetensors`).
    pub fn tensors(&self) -> Result<NamedTensors> {
        let mut t = NamedTensors::new();
        for (n, v) in self.names.iter().zip(&self.vars) {
            let x = v.as_tensor();
            t.insert(
                n.clone(),
                (x.dims().to_vec(), x.flatten_all()?.to_vec1::<f32>()?),
            );
        }
        Ok(t)
    }
}

/// Adam whose moments we own (candle-nn's are private), so they can be
/// checkpointed. It runs on the host, over flat f32 slices: at these sizes a
/// dozen candle ops per parameter tensor cost more than the arithmetic.
pub struct Adam {
    /// First and second moments, one flat vector per parameter (the net's order).
    pub m: Vec<Vec<f32>>,
    pub v: Vec<Vec<f32>>,
    pub step: u64,
    pub eps: f64,
}

impl Adam {
    const BETA1: f64 = 0.9;
    const BETA2: f64 = 0.999;

    pub fn new(net: &Net, eps: f64) -> Self {
        let zeros: Vec<Vec<f32>> = net
            .vars
            .iter()
            .map(|v| vec![0.0; v.as_tensor().elem_count()])
            .collect();
        Adam {
            m: zeros.clone(),
            v: zeros,
            step: 0,
            eps,
        }
    }

    /// One step with gradients `grads` (flat, already clipped), learning rate `lr`.
    pub fn step(&mut self, net: &Net, grads: &[Vec<f32>], lr: f64) -> Result<()> {
        self.step += 1;
        let (b1, b2) = (Self::BETA1 as f32, Self::BETA2 as f32);
        let bc1 = (1.0 - Self::BETA1.powi(self.step as i32)) as f32;
        let bc2 = (1.0 - Self::BETA2.powi(self.step as i32)) as f32;
        let (eps, lr) = (self.eps as f32, lr as f32);
        for (i, (var, g)) in net.vars.iter().zip(grads).enumerate() {
            let x = var.as_tensor();
            let mut w = x.flatten_all()?.to_vec1::<f32>()?;
            let (m, v) = (&mut self.m[i], &mut self.v[i]);
            for k in 0..w.len() {
                m[k] = b1 * m[k] + (1.0 - b1) * g[k];
                v[k] = b2 * v[k] + (1.0 - b2) * g[k] * g[k];
                w[k] -= lr * (m[k] / bc1) / ((v[k] / bc2).sqrt() + eps);
            }
            var.set(&Tensor::from_vec(w, x.dims(), &Device::Cpu)?)?;
        }
        Ok(())
    }
}

/// What one update measured.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct UpdateStats {
    pub policy_loss: f64,
    pub value_loss: f64,
    pub entropy: f64,
    pub approx_kl: f64,
    pub clip_fraction: f64,
    pub explained_variance: f64,
    pub learning_rate: f64,
    /// The curriculum's energy weight (reward per J) and release spread
    /// (0 exact drop, 1 the preset's) during the rollout.
    pub energy_weight: f64,
    pub release_spread: f64,
    /// Wall time of the rollout and of the learning phase, s.
    pub collect_s: f64,
    pub learn_s: f64,
}

/// Episodes that ended during a rollout.
#[derive(Debug, Clone, Default)]
pub struct RolloutStats {
    pub episodes: Vec<cat_env::EpisodeOutcome>,
}

/// One rollout, ready to learn from (rows are step-major: row = step × envs + env).
pub struct Rollout {
    /// Normalised observations the policy saw, rows × OBS_DIM.
    pub obs: Vec<f32>,
    /// Sampled (unclipped) actions, rows × ACT_DIM.
    pub actions: Vec<f32>,
    pub log_probs: Vec<f32>,
    pub advantages: Vec<f32>,
    pub returns: Vec<f32>,
    pub values: Vec<f32>,
    pub stats: RolloutStats,
    /// Wall time of the rollout, s.
    pub collect_s: f64,
}

/// What one environment collected in a rollout (rows are its steps).
#[derive(Default)]
struct EnvRollout {
    raw_obs: Vec<f32>,
    obs: Vec<f32>,
    actions: Vec<f32>,
    log_probs: Vec<f32>,
    values: Vec<f32>,
    rewards: Vec<f64>,
    final_values: Vec<f32>,
    truncated: Vec<bool>,
    dones: Vec<bool>,
    episodes: Vec<(usize, cat_env::EpisodeOutcome)>,
    last_value: f32,
}

/// Everything a trainer holds between updates (what a checkpoint saves).
pub struct Trainer {
    pub cfg: PpoConfig,
    pub env_cfg: EnvConfig,
    pub preset: String,
    pub envs: VecEnv,
    pub net: Net,
    pub adam: Adam,
    pub obs_rms: RunningMeanStd,
    /// Running variance of the discounted return, for reward scaling.
    pub ret_rms: RunningMeanStd,
    /// Each env's running discounted return.
    pub ret_acc: Vec<f64>,
    pub rng: ChaCha8Rng,
    pub global_step: u64,
    pub update: u64,
    pub seed: u64,
}

/// The environment config of a training preset.
pub fn env_config(preset: &str, model: RobotModel) -> Result<EnvConfig> {
    let randomization = Randomization::preset(preset)
        .with_context(|| format!("unknown preset `{preset}`: use paper or robust"))?;
    Ok(EnvConfig {
        model,
        randomization,
        action_mode: ActionMode::Normalized,
        ..EnvConfig::default()
    })
}

impl Trainer {
    /// A fresh trainer: `n_envs` environments of `preset` on `threads` threads,
    /// with the default reward.
    pub fn new(
        cfg: PpoConfig,
        preset: &str,
        model: RobotModel,
        n_envs: usize,
        threads: usize,
        seed: u64,
    ) -> Result<Self> {
        let reward = cat_env::reward::RewardConfig::default();
        Self::with_reward(cfg, preset, model, reward, n_envs, threads, seed)
    }

    /// A fresh trainer with reward weights of its own.
    pub fn with_reward(
        cfg: PpoConfig,
        preset: &str,
        model: RobotModel,
        reward: cat_env::reward::RewardConfig,
        n_envs: usize,
        threads: usize,
        seed: u64,
    ) -> Result<Self> {
        anyhow::ensure!(n_envs >= 1, "--envs must be at least 1");
        anyhow::ensure!(
            cfg.num_steps >= 1 && cfg.num_minibatches >= 1,
            "num-steps and num-minibatches must be >= 1"
        );
        anyhow::ensure!(
            n_envs * cfg.num_steps >= cfg.num_minibatches,
            "a rollout of {} steps cannot make {} minibatches",
            n_envs * cfg.num_steps,
            cfg.num_minibatches
        );
        let mut env_cfg = env_config(preset, model)?;
        env_cfg.reward = reward;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let net = Net::new(&cfg, &mut rng)?;
        let adam = Adam::new(&net, cfg.adam_eps);
        let first = cfg.env_config_at(&env_cfg, 0, cfg.num_updates(n_envs));
        let envs = VecEnv::new(first, n_envs, threads, rng.random())?;
        Ok(Trainer {
            env_cfg,
            preset: preset.to_string(),
            envs,
            adam,
            net,
            obs_rms: RunningMeanStd::new(OBS_DIM),
            ret_rms: RunningMeanStd::new(1),
            ret_acc: vec![0.0; n_envs],
            rng,
            global_step: 0,
            update: 0,
            seed,
            cfg,
        })
    }

    /// Updates in the whole run.
    pub fn num_updates(&self) -> u64 {
        self.cfg.num_updates(self.envs.num_envs())
    }

    /// The current policy with its normalisation, for acting and saving.
    pub fn policy(&self) -> Result<LearnedPolicy> {
        let meta = CheckpointMeta {
            format: CHECKPOINT_FORMAT.into(),
            obs_dim: OBS_DIM,
            act_dim: ACT_DIM,
            hidden: vec![self.cfg.hidden, self.cfg.hidden],
            activation: "tanh".into(),
            obs_mean: self.obs_rms.mean.clone(),
            obs_var: self.obs_rms.var.clone(),
            obs_count: self.obs_rms.count,
            obs_clip: self.cfg.obs_clip,
            preset: self.preset.clone(),
            model: self.env_cfg.model,
            control_hz: self.env_cfg.control_hz,
            max_time_s: self.env_cfg.max_time_s,
            hyperparameters: serde_json::to_value(&self.cfg)?,
            update: self.update,
            global_step: self.global_step,
            trainer_state: serde_json::json!({
                "seed": self.seed,
                "num_envs": self.envs.num_envs(),
                "ret_rms": self.ret_rms,
                "ret_acc": self.ret_acc,
                "adam_step": self.adam.step,
                "reward": self.env_cfg.reward,
            }),
        };
        Ok(LearnedPolicy::from_tensors(
            meta,
            &self.net.tensors()?,
            std::path::Path::new("<trainer>"),
        )?)
    }

    /// One rollout and one learning phase. Returns the episodes that ended and the update's losses.
    pub fn iterate(&mut self) -> Result<(RolloutStats, UpdateStats)> {
        let (energy_weight, release_spread) = (self.energy_weight(), self.spread());
        let mut r = self.collect()?;
        let t_learn = std::time::Instant::now();
        let mut upd = self.learn(&r)?;
        upd.energy_weight = energy_weight;
        upd.release_spread = release_spread;
        upd.collect_s = r.collect_s;
        upd.learn_s = t_learn.elapsed().as_secs_f64();
        self.update += 1;
        Ok((std::mem::take(&mut r.stats), upd))
    }

    /// The energy weight of the curriculum at this update.
    pub fn energy_weight(&self) -> f64 {
        self.cfg.energy_weight_at(self.update, self.num_updates())
    }

    /// How far the release spread has widened at this update, 0 (MODEL.md's
    /// exact drop) to 1 (the preset's).
    pub fn spread(&self) -> f64 {
        self.cfg.spread_at(self.update, self.num_updates())
    }

    /// The environment config at this update: the preset's, with the
    /// curriculum's reward weights and release spread.
    pub fn env_config_now(&self) -> EnvConfig {
        self.cfg
            .env_config_at(&self.env_cfg, self.update, self.num_updates())
    }

    /// Collect one rollout of `num_steps` steps in every environment, with GAE.
    pub fn collect(&mut self) -> Result<Rollout> {
        let now = self.env_config_now();
        self.env_cfg.reward = now.reward;
        self.envs.for_each_env(|_, env, _| {
            env.set_reward(now.reward);
            env.set_randomization(now.randomization)
        })?;
        let (n, t_len) = (self.envs.num_envs(), self.cfg.num_steps);
        let batch = n * t_len;
        let t_collect = std::time::Instant::now();
        // Weights and observation normalisation are fixed for the rollout; each
        // env runs its whole rollout in one task with its own random stream, so
        // the result does not depend on the thread count.
        let policy = self.policy()?;
        let std: Vec<f32> = policy.log_std.iter().map(|l| l.exp()).collect();
        let seeds: Vec<u64> = (0..n).map(|_| self.rng.random()).collect();
        let log_2pi = (2.0 * std::f64::consts::PI).ln() as f32;
        let per_env = self.envs.for_each_env(|i, env, obs_row| {
            let mut rng = ChaCha8Rng::seed_from_u64(seeds[i]);
            let mut r = EnvRollout::default();
            for step in 0..t_len {
                let o: [f32; OBS_DIM] = obs_row.try_into().expect("rows are OBS_DIM long");
                r.raw_obs.extend_from_slice(&o);
                let z = policy.normalize(&o);
                let mean = policy.actor.forward(&z);
                r.values.push(policy.critic.forward(&z)[0]);
                r.obs.extend_from_slice(&z);
                let mut action = [0f32; ACT_DIM];
                let mut lp = 0.0;
                for j in 0..ACT_DIM {
                    let e: f32 = StandardNormal.sample(&mut rng);
                    let a = mean[j] + std[j] * e;
                    r.actions.push(a);
                    action[j] = a.clamp(-1.0, 1.0);
                    lp += -0.5 * e * e - policy.log_std[j] - 0.5 * log_2pi;
                }
                r.log_probs.push(lp);
                let s = env.step(&action)?;
                r.rewards.push(s.reward);
                // Bootstrap through the time limit: the episode would have gone on.
                r.final_values.push(if s.truncated {
                    policy.value(&s.obs)
                } else {
                    0.0
                });
                r.truncated.push(s.truncated);
                r.dones.push(s.terminated || s.truncated);
                if let Some(out) = s.info.outcome {
                    r.episodes.push((step, out));
                }
                if s.terminated || s.truncated {
                    obs_row.copy_from_slice(&env.reset(None)?.0);
                } else {
                    obs_row.copy_from_slice(&s.obs);
                }
            }
            let last: [f32; OBS_DIM] = obs_row.try_into().expect("rows are OBS_DIM long");
            r.last_value = policy.value(&last);
            Ok(r)
        })?;
        self.global_step += batch as u64;
        // Step-major rows (row = step × n + env), and reward scaling replayed in that order.
        let mut obs_buf = vec![0f32; batch * OBS_DIM];
        let mut act_buf = vec![0f32; batch * ACT_DIM];
        let mut logp_buf = vec![0f32; batch];
        let mut rew_buf = vec![0f32; batch];
        let mut done_buf = vec![0f32; batch];
        let mut val_buf = vec![0f32; batch];
        let mut raw_obs = vec![0f32; batch * OBS_DIM];
        let mut stats = RolloutStats::default();
        for step in 0..t_len {
            for (i, e) in per_env.iter().enumerate() {
                let row = step * n + i;
                obs_buf[row * OBS_DIM..(row + 1) * OBS_DIM]
                    .copy_from_slice(&e.obs[step * OBS_DIM..(step + 1) * OBS_DIM]);
                raw_obs[row * OBS_DIM..(row + 1) * OBS_DIM]
                    .copy_from_slice(&e.raw_obs[step * OBS_DIM..(step + 1) * OBS_DIM]);
                act_buf[row * ACT_DIM..(row + 1) * ACT_DIM]
                    .copy_from_slice(&e.actions[step * ACT_DIM..(step + 1) * ACT_DIM]);
                logp_buf[row] = e.log_probs[step];
                val_buf[row] = e.values[step];
                let mut r = e.rewards[step];
                if e.truncated[step] {
                    r += self.cfg.gamma * (e.final_values[step] as f64) * self.reward_scale();
                }
                // Reward scaling by the running std of the discounted return.
                self.ret_acc[i] = self.ret_acc[i] * self.cfg.gamma + r;
                self.ret_rms.update(&[self.ret_acc[i] as f32]);
                if e.dones[step] {
                    self.ret_acc[i] = 0.0;
                }
                rew_buf[row] =
                    ((r / self.reward_scale()).clamp(-self.cfg.obs_clip, self.cfg.obs_clip)) as f32;
                done_buf[row] = if e.dones[step] { 1.0 } else { 0.0 };
            }
        }
        for e in &per_env {
            stats.episodes.extend(e.episodes.iter().map(|(_, o)| *o));
        }
        self.obs_rms.update(&raw_obs);
        // GAE over the rollout, bootstrapped from the last observation.
        let mut adv = vec![0f32; batch];
        let mut last_gae = vec![0f32; n];
        let (g, lam) = (self.cfg.gamma as f32, self.cfg.gae_lambda as f32);
        for step in (0..t_len).rev() {
            for i in 0..n {
                let row = step * n + i;
                let next_value = if step + 1 == t_len {
                    per_env[i].last_value
                } else {
                    val_buf[row + n]
                };
                let not_done = 1.0 - done_buf[row];
                let delta = rew_buf[row] + g * next_value * not_done - val_buf[row];
                last_gae[i] = delta + g * lam * not_done * last_gae[i];
                adv[row] = last_gae[i];
            }
        }
        let returns: Vec<f32> = adv.iter().zip(&val_buf).map(|(a, v)| a + v).collect();
        Ok(Rollout {
            obs: obs_buf,
            actions: act_buf,
            log_probs: logp_buf,
            advantages: adv,
            returns,
            values: val_buf,
            stats,
            collect_s: t_collect.elapsed().as_secs_f64(),
        })
    }

    fn reward_scale(&self) -> f64 {
        (self.ret_rms.var[0] + 1e-8).sqrt()
    }

    /// The learning phase: epochs of shuffled minibatches over a rollout.
    pub fn learn(&mut self, r: &Rollout) -> Result<UpdateStats> {
        let (obs, act, logp, adv, ret, val) = (
            &r.obs,
            &r.actions,
            &r.log_probs,
            &r.advantages,
            &r.returns,
            &r.values,
        );
        let dev = Device::Cpu;
        let b = logp.len();
        let mb = b / self.cfg.num_minibatches;
        let frac = 1.0 - self.update as f64 / self.num_updates() as f64;
        let lr = if self.cfg.anneal_lr {
            frac.max(0.0) * self.cfg.learning_rate
        } else {
            self.cfg.learning_rate
        };
        let obs_t = Tensor::from_slice(obs, (b, OBS_DIM), &dev)?;
        let act_t = Tensor::from_slice(act, (b, ACT_DIM), &dev)?;
        let mut s = UpdateStats {
            learning_rate: lr,
            ..Default::default()
        };
        let mut n_mb = 0.0f64;
        let mut idx: Vec<u32> = (0..b as u32).collect();
        let c = self.cfg.clip_coef;
        let log_2pi = (2.0 * std::f64::consts::PI).ln();
        'epochs: for _ in 0..self.cfg.update_epochs {
            // Fisher-Yates with our own RNG.
            for i in (1..idx.len()).rev() {
                idx.swap(i, self.rng.random_range(0..=i));
            }
            for chunk in idx.chunks_exact(mb) {
                let ids = Tensor::from_slice(chunk, chunk.len(), &dev)?;
                let o = obs_t.index_select(&ids, 0)?;
                let a = act_t.index_select(&ids, 0)?;
                let old_lp = Tensor::from_vec(
                    chunk.iter().map(|&k| logp[k as usize]).collect::<Vec<_>>(),
                    chunk.len(),
                    &dev,
                )?;
                let mut mb_adv: Vec<f32> = chunk.iter().map(|&k| adv[k as usize]).collect();
                let mean = mb_adv.iter().sum::<f32>() / mb_adv.len() as f32;
                let sd = (mb_adv.iter().map(|x| (x - mean).powi(2)).sum::<f32>()
                    / (mb_adv.len() as f32 - 1.0).max(1.0))
                .sqrt();
                mb_adv
                    .iter_mut()
                    .for_each(|x| *x = (*x - mean) / (sd + 1e-8));
                let adv_t = Tensor::from_vec(mb_adv, chunk.len(), &dev)?;
                let ret_t = Tensor::from_vec(
                    chunk.iter().map(|&k| ret[k as usize]).collect::<Vec<_>>(),
                    chunk.len(),
                    &dev,
                )?;
                let val_t = Tensor::from_vec(
                    chunk.iter().map(|&k| val[k as usize]).collect::<Vec<_>>(),
                    chunk.len(),
                    &dev,
                )?;

                let mu = self.net.mlp("actor", &o)?;
                let log_std = self.net.var("actor.log_std").unsqueeze(0)?;
                let z = (a - &mu)?.broadcast_div(&log_std.exp()?)?;
                let new_lp = ((z.sqr()? * -0.5)?.broadcast_sub(&log_std)? - 0.5 * log_2pi)?
                    .sum(D::Minus1)?;
                let entropy = (self.net.var("actor.log_std") + 0.5 * (1.0 + log_2pi))?.sum_all()?;
                let logratio = (&new_lp - &old_lp)?;
                let ratio = logratio.exp()?;
                let pg1 = (adv_t.neg()? * &ratio)?;
                let pg2 = (adv_t.neg()? * ratio.clamp(1.0 - c, 1.0 + c)?)?;
                let pg_loss = pg1.maximum(&pg2)?.mean_all()?;
                let v = self.net.mlp("critic", &o)?.squeeze(1)?;
                let v_unclipped = (&v - &ret_t)?.sqr()?;
                let v_clipped = ((&val_t + (&v - &val_t)?.clamp(-c, c)?)? - &ret_t)?.sqr()?;
                let v_loss = (v_unclipped.maximum(&v_clipped)?.mean_all()? * 0.5)?;
                let mut loss = ((&pg_loss - (&entropy * self.cfg.ent_coef)?)?
                    + (&v_loss * self.cfg.vf_coef)?)?;
                if self.cfg.bound_coef > 0.0 {
                    let excess = (mu.abs()? - 1.0)?.relu()?;
                    let bound_loss = excess.sqr()?.sum(D::Minus1)?.mean_all()?;
                    loss = (loss + (bound_loss * self.cfg.bound_coef)?)?;
                }
                let grads = loss.backward()?;
                let mut gs: Vec<Vec<f32>> = self
                    .net
                    .vars
                    .iter()
                    .map(|v| match grads.get(v.as_tensor()) {
                        Some(g) => g.flatten_all()?.to_vec1::<f32>(),
                        None => Ok(vec![0.0; v.as_tensor().elem_count()]),
                    })
                    .collect::<candle_core::Result<_>>()?;
                let norm = gs
                    .iter()
                    .flatten()
                    .map(|g| (*g as f64) * (*g as f64))
                    .sum::<f64>()
                    .sqrt();
                if norm > self.cfg.max_grad_norm {
                    let k = (self.cfg.max_grad_norm / (norm + 1e-6)) as f32;
                    gs.iter_mut().flatten().for_each(|g| *g *= k);
                }
                self.adam.step(&self.net, &gs, lr)?;

                let lr_v = logratio.to_vec1::<f32>()?;
                let ra_v = ratio.to_vec1::<f32>()?;
                let kl = lr_v
                    .iter()
                    .zip(&ra_v)
                    .map(|(l, r)| (r - 1.0) - l)
                    .sum::<f32>()
                    / lr_v.len() as f32;
                s.approx_kl += kl as f64;
                s.clip_fraction += ra_v.iter().filter(|r| (**r as f64 - 1.0).abs() > c).count()
                    as f64
                    / ra_v.len() as f64;
                s.policy_loss += pg_loss.to_scalar::<f32>()? as f64;
                s.value_loss += v_loss.to_scalar::<f32>()? as f64;
                s.entropy += entropy.to_scalar::<f32>()? as f64;
                n_mb += 1.0;
                if self.cfg.target_kl > 0.0 && kl as f64 > self.cfg.target_kl {
                    break 'epochs;
                }
            }
        }
        for x in [
            &mut s.approx_kl,
            &mut s.clip_fraction,
            &mut s.policy_loss,
            &mut s.value_loss,
            &mut s.entropy,
        ] {
            *x /= n_mb.max(1.0);
        }
        let var_y = variance(ret);
        let resid: Vec<f32> = ret.iter().zip(val).map(|(r, v)| r - v).collect();
        s.explained_variance = if var_y == 0.0 {
            f64::NAN
        } else {
            1.0 - variance(&resid) / var_y
        };
        Ok(s)
    }
}

fn variance(x: &[f32]) -> f64 {
    let n = x.len() as f64;
    let m = x.iter().map(|v| *v as f64).sum::<f64>() / n;
    x.iter().map(|v| (*v as f64 - m).powi(2)).sum::<f64>() / n
}
