//! PPO with a clipped surrogate, for the cat robot, in one file.
//!
//! The model is CleanRL's `ppo_continuous_action.py`, and the file reads in
//! its order, one section each: the trainer's state, the rollout, reward
//! scaling and GAE, the learning phase.
//! * actor and critic MLPs (64-64 tanh; the critic may take its own width),
//!   orthogonal init ([`crate::nn`]);
//! * a diagonal Gaussian with a state-independent log-std;
//! * GAE(γ, λ), advantages normalised per minibatch;
//! * the clipped surrogate, a **clipped** value loss, an entropy bonus, and
//!   rl_games' bound loss on means past the action clip;
//! * global gradient-norm clipping, Adam with a linearly annealed learning rate;
//! * running observation normalisation (updated after each rollout with what it
//!   saw) and reward scaling by the running std of the discounted return;
//! * time-limit truncation bootstrapped (γ V(final obs) added to the reward),
//!   not treated as terminal;
//! * with demonstrations, DAPG's term: the actor's squared error on the
//!   tables' commands ([`crate::demonstrations`]), its weight a schedule.
//!
//! Rollouts act on the host through [`cat_policies::LearnedPolicy`], the same
//! inference `policies eval` uses; candle does the learning, one thread per
//! minibatch shard. Every random number comes from one seeded ChaCha8
//! stream, so a seed and `--envs` fix the final weights bit for bit.

use crate::config::{RunConfig, TrainConfig};
use crate::demonstrations::{self, CloneConfig, Demonstrations, Targets};
use crate::nn::{add_gradients, clip_global_norm, gradients, shuffle, Adam, Net, RunningMeanStd};
use anyhow::{Context, Result};
use candle_core::{Device, Tensor, D};
use cat_env::{EnvConfig, EpisodeOutcome, Preset, VecEnv, ACT_DIM, OBS_DIM, OBS_NAMES};
use cat_policies::checkpoint::{CheckpointMeta, CHECKPOINT_FORMAT};
use cat_policies::LearnedPolicy;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;
use serde::Serialize;

// ---- The trainer's state ---------------------------------------------------

/// Everything a trainer holds between updates (what a checkpoint saves).
pub struct Trainer {
    pub cfg: TrainConfig,
    /// The preset's env config with the run's reward at the first update;
    /// the curriculum derives each update's config from it
    /// ([`Trainer::env_config_now`]).
    pub env_cfg: EnvConfig,
    pub preset: Preset,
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
    /// The run flies without the preset's sensor errors (`--exact-sensors`).
    pub exact_sensors: bool,
    /// The learning phase's threads (the minibatch shards run on them).
    pub learner: rayon::ThreadPool,
    /// The flights of the tables to imitate (`PpoConfig::imitate`).
    pub demos: Option<Demonstrations>,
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
    /// The actor's mean squared error on the demonstrations (0 without them).
    pub imitation_loss: f64,
    /// The curriculum's energy weight during the rollout, reward per J.
    pub energy_weight: f64,
    /// Wall time of the rollout and of the learning phase, s.
    pub collect_s: f64,
    pub learn_s: f64,
}

impl Trainer {
    /// A fresh trainer for `run`, its environments on `threads` threads,
    /// with the demonstrations of the tables it imitates
    /// ([`Demonstrations::of_run`]; None when it imitates none).
    pub fn new(run: &RunConfig, threads: usize, demos: Option<Demonstrations>) -> Result<Self> {
        run.validate()?;
        anyhow::ensure!(
            demos.is_some() == run.train.ppo.imitate.is_some(),
            "a run that imitates tables needs their demonstrations, and only such a run"
        );
        anyhow::ensure!(threads >= 1, "--threads = 0 must be >= 1");
        let (cfg, n_envs) = (run.train.clone(), run.envs);
        let ppo = &cfg.ppo;
        let env_cfg = run.env_config();
        let mut rng = ChaCha8Rng::seed_from_u64(run.seed);
        let inputs = [
            ppo.actor_inputs.actor().len(),
            ppo.actor_inputs.critic().len(),
        ];
        let hidden = [ppo.hidden, ppo.critic_width()];
        let net = Net::new(inputs, hidden, ppo.init_log_std, &mut rng)?;
        let adam = Adam::new(&net, ppo.adam_eps);
        let updates = ppo.num_updates(n_envs);
        let first = cfg.curriculum.env_config_at(&env_cfg, 0, updates);
        let envs = VecEnv::new(first, n_envs, threads, rng.random())?;
        Ok(Trainer {
            demos,
            env_cfg,
            preset: run.preset,
            envs,
            adam,
            net,
            obs_rms: RunningMeanStd::new(OBS_DIM),
            ret_rms: RunningMeanStd::new(1),
            ret_acc: vec![0.0; n_envs],
            rng,
            global_step: 0,
            update: 0,
            seed: run.seed,
            exact_sensors: run.exact_sensors,
            learner: rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()?,
            cfg,
        })
    }

    /// Updates in the whole run.
    pub fn num_updates(&self) -> u64 {
        self.cfg.ppo.num_updates(self.envs.num_envs())
    }

    /// The current policy with its normalisation, for acting and saving.
    pub fn policy(&self) -> Result<LearnedPolicy> {
        self.policy_with(&self.obs_rms)
    }

    /// The current networks with the observation statistics `obs_rms`.
    fn policy_with(&self, obs_rms: &RunningMeanStd) -> Result<LearnedPolicy> {
        let (hidden, critic) = (self.cfg.ppo.hidden, self.cfg.ppo.critic_width());
        let names = |idx: Vec<usize>| idx.iter().map(|&i| OBS_NAMES[i].to_string()).collect();
        let inputs = self.cfg.ppo.actor_inputs;
        let meta = CheckpointMeta {
            format: CHECKPOINT_FORMAT.into(),
            obs_dim: OBS_DIM,
            obs_names: names((0..OBS_DIM).collect()),
            actor_inputs: names(inputs.actor()),
            critic_inputs: names(inputs.critic()),
            canonical_side: self.cfg.ppo.canonical_side,
            act_dim: ACT_DIM,
            hidden: vec![hidden, hidden],
            critic_hidden: match critic == hidden {
                true => vec![],
                false => vec![critic, critic],
            },
            activation: "tanh".into(),
            obs_mean: obs_rms.mean.clone(),
            obs_var: obs_rms.var.clone(),
            obs_count: obs_rms.count,
            obs_clip: self.cfg.ppo.obs_clip,
            preset: self.preset,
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
                "reward": self.env_config_now().reward,
                "exact_sensors": self.exact_sensors,
            }),
        };
        Ok(LearnedPolicy::from_tensors(
            meta,
            &self.net.tensors()?,
            std::path::Path::new("<trainer>"),
        )?)
    }

    /// One rollout and one learning phase. Returns the episodes that ended and the update's losses.
    pub fn iterate(&mut self) -> Result<(Vec<EpisodeOutcome>, UpdateStats)> {
        let now = self.env_config_now();
        let mut buf = self.collect(&now)?;
        let t_learn = std::time::Instant::now();
        let mut upd = self.learn(&buf)?;
        anyhow::ensure!(
            self.net.is_finite()?,
            "update {} made the network's weights non-finite (NaN or inf): a loss weight, the \
             learning rate or --adam-eps is outside what this run can learn with; nothing of this \
             update is saved",
            self.update + 1
        );
        upd.energy_weight = now.reward.energy_per_j;
        upd.collect_s = buf.collect_s;
        upd.learn_s = t_learn.elapsed().as_secs_f64();
        self.update += 1;
        Ok((std::mem::take(&mut buf.episodes), upd))
    }

    /// Fit the actor to the demonstrations before the first update
    /// ([`demonstrations::clone_actor`]). Returns each epoch's mean loss.
    pub fn clone_actor(&mut self, cfg: &CloneConfig) -> Result<Vec<f64>> {
        let demos = self.demos.take().context("no demonstrations to clone")?;
        let (mut obs_rms, mut rng) = (self.obs_rms.clone(), self.rng.clone());
        let losses = demonstrations::clone_actor(
            &demos,
            cfg,
            &self.net,
            self.cfg.ppo.adam_eps,
            &mut obs_rms,
            &mut rng,
            |rms| self.policy_with(rms),
        );
        (self.obs_rms, self.rng, self.demos) = (obs_rms, rng, Some(demos));
        losses
    }

    /// The environment config at this update: the preset's, with the
    /// curriculum's energy weight.
    pub fn env_config_now(&self) -> EnvConfig {
        let c = &self.cfg.curriculum;
        c.env_config_at(&self.env_cfg, self.update, self.num_updates())
    }
}

// ---- The rollout -----------------------------------------------------------

/// One rollout, step-major: row `step × envs + env` of every buffer.
pub struct RolloutBuffer {
    pub envs: usize,
    /// The actor's normalised inputs, rows × its input count.
    pub actor_obs: Vec<f32>,
    /// The critic's normalised inputs, rows × its input count.
    pub critic_obs: Vec<f32>,
    /// The raw observations (for the running normalisation), rows × OBS_DIM.
    pub raw_obs: Vec<f32>,
    /// Sampled (unclipped) actions, rows × ACT_DIM.
    pub actions: Vec<f32>,
    pub log_probs: Vec<f32>,
    pub values: Vec<f32>,
    /// Rewards as the environments gave them.
    pub rewards: Vec<f64>,
    /// V(final obs) of an episode truncated at this row, else 0.
    pub truncation_values: Vec<f32>,
    pub truncated: Vec<bool>,
    /// The episode ended at this row (terminated or truncated).
    pub dones: Vec<bool>,
    /// V of each env's observation after the last step.
    pub last_values: Vec<f32>,
    /// Episodes that ended during the rollout, in env order.
    pub episodes: Vec<EpisodeOutcome>,
    /// Wall time of the rollout, s.
    pub collect_s: f64,
}

impl Trainer {
    /// Collect one rollout of `num_steps` steps in every environment of `now`.
    pub fn collect(&mut self, now: &EnvConfig) -> Result<RolloutBuffer> {
        self.envs.for_each_env(|_, env, _| {
            env.set_reward(now.reward);
            env.set_randomization(now.randomization)
        })?;
        let (n, t_len) = (self.envs.num_envs(), self.cfg.ppo.num_steps);
        let t_collect = std::time::Instant::now();
        // Weights and observation normalisation are fixed for the rollout; each
        // env runs its whole rollout in one task with its own random stream, so
        // the result does not depend on the thread count.
        let policy = self.policy()?;
        let std: Vec<f32> = policy.log_std.iter().map(|l| l.exp()).collect();
        let seeds: Vec<u64> = (0..n).map(|_| self.rng.random()).collect();
        let log_2pi = log_2pi() as f32;
        let per_env = self.envs.for_each_env(|i, env, obs_row| {
            let mut rng = ChaCha8Rng::seed_from_u64(seeds[i]);
            let mut r = EnvRollout::default();
            for _ in 0..t_len {
                let o: [f32; OBS_DIM] = obs_row.try_into().expect("rows are OBS_DIM long");
                // The networks' frame: the mirror image on a canonical
                // policy's other side; `sign` takes the action back.
                let (o, sign) = policy.canonical(&o);
                let (za, zc) = (policy.actor_input(&o), policy.critic_input(&o));
                let mean = policy.actor.forward(&za);
                let mut step = EnvStep {
                    raw_obs: o,
                    value: policy.critic.forward(&zc)[0],
                    actor_obs: za,
                    critic_obs: zc,
                    ..EnvStep::default()
                };
                let mut action = [0f32; ACT_DIM];
                for j in 0..ACT_DIM {
                    let e: f32 = StandardNormal.sample(&mut rng);
                    step.action[j] = mean[j] + std[j] * e;
                    action[j] = sign[j] * step.action[j].clamp(-1.0, 1.0);
                    step.log_prob += -0.5 * e * e - policy.log_std[j] - 0.5 * log_2pi;
                }
                let s = env.step(&action)?;
                step.reward = s.reward;
                step.truncated = s.truncated;
                step.done = s.terminated || s.truncated;
                // Bootstrap through the time limit: the episode would have gone on.
                if s.truncated {
                    step.truncation_value = policy.value(&s.obs);
                }
                r.episodes.extend(s.info.outcome);
                if step.done {
                    obs_row.copy_from_slice(&env.reset(None)?.0);
                } else {
                    obs_row.copy_from_slice(&s.obs);
                }
                r.steps.push(step);
            }
            let last: [f32; OBS_DIM] = obs_row.try_into().expect("rows are OBS_DIM long");
            r.last_value = policy.value(&last);
            Ok(r)
        })?;
        self.global_step += (n * t_len) as u64;
        let mut buf = RolloutBuffer::step_major(&per_env, t_len);
        buf.collect_s = t_collect.elapsed().as_secs_f64();
        Ok(buf)
    }
}

/// One environment's step in a rollout.
#[derive(Default)]
struct EnvStep {
    raw_obs: [f32; OBS_DIM],
    actor_obs: Vec<f32>,
    critic_obs: Vec<f32>,
    action: [f32; ACT_DIM],
    log_prob: f32,
    value: f32,
    reward: f64,
    truncation_value: f32,
    truncated: bool,
    done: bool,
}

/// What one environment collected in a rollout.
#[derive(Default)]
struct EnvRollout {
    steps: Vec<EnvStep>,
    episodes: Vec<EpisodeOutcome>,
    last_value: f32,
}

impl RolloutBuffer {
    /// Rows in the rollout (steps × envs).
    pub fn rows(&self) -> usize {
        self.log_probs.len()
    }

    /// The environments' rollouts of `t_len` steps, step-major.
    fn step_major(per_env: &[EnvRollout], t_len: usize) -> Self {
        let n = per_env.len();
        let rows = n * t_len;
        let first = per_env.first().and_then(|e| e.steps.first());
        let width = |f: fn(&EnvStep) -> usize| first.map_or(0, f);
        let (na, nc) = (width(|s| s.actor_obs.len()), width(|s| s.critic_obs.len()));
        let mut buf = RolloutBuffer {
            envs: n,
            actor_obs: Vec::with_capacity(rows * na),
            critic_obs: Vec::with_capacity(rows * nc),
            raw_obs: Vec::with_capacity(rows * OBS_DIM),
            actions: Vec::with_capacity(rows * ACT_DIM),
            log_probs: Vec::with_capacity(rows),
            values: Vec::with_capacity(rows),
            rewards: Vec::with_capacity(rows),
            truncation_values: Vec::with_capacity(rows),
            truncated: Vec::with_capacity(rows),
            dones: Vec::with_capacity(rows),
            last_values: per_env.iter().map(|e| e.last_value).collect(),
            episodes: per_env.iter().flat_map(|e| e.episodes.clone()).collect(),
            collect_s: 0.0,
        };
        for t in 0..t_len {
            for s in per_env.iter().map(|e| &e.steps[t]) {
                buf.actor_obs.extend_from_slice(&s.actor_obs);
                buf.critic_obs.extend_from_slice(&s.critic_obs);
                buf.raw_obs.extend_from_slice(&s.raw_obs);
                buf.actions.extend_from_slice(&s.action);
                buf.log_probs.push(s.log_prob);
                buf.values.push(s.value);
                buf.rewards.push(s.reward);
                buf.truncation_values.push(s.truncation_value);
                buf.truncated.push(s.truncated);
                buf.dones.push(s.done);
            }
        }
        buf
    }
}

// ---- Reward scaling and GAE ------------------------------------------------

impl Trainer {
    fn reward_scale(ret_rms: &RunningMeanStd) -> f64 {
        (ret_rms.var[0] + 1e-8).sqrt()
    }

    /// Rewards scaled by the running std of the discounted return (Gymnasium's
    /// `NormalizeReward`), in the rollout's step-major order, and clipped; the
    /// time-limit bootstrap is added first, at the scale then in force.
    pub fn scale_rewards(&mut self, buf: &RolloutBuffer) -> Vec<f32> {
        let (gamma, clip) = (self.cfg.ppo.gamma, self.cfg.ppo.obs_clip);
        let mut out = vec![0f32; buf.rewards.len()];
        for (row, out) in out.iter_mut().enumerate() {
            let i = row % buf.envs;
            let mut r = buf.rewards[row];
            if buf.truncated[row] {
                let v = buf.truncation_values[row] as f64;
                r += gamma * v * Self::reward_scale(&self.ret_rms);
            }
            self.ret_acc[i] = self.ret_acc[i] * gamma + r;
            self.ret_rms.update(&[self.ret_acc[i] as f32]);
            if buf.dones[row] {
                self.ret_acc[i] = 0.0;
            }
            *out = ((r / Self::reward_scale(&self.ret_rms)).clamp(-clip, clip)) as f32;
        }
        out
    }
}

/// Generalised advantage estimation over a step-major rollout of
/// `last_values.len()` environments. `dones[row]` ends the episode at that
/// row (a truncation's bootstrap is already in its reward), and each env's
/// last row bootstraps from `last_values`.
pub fn gae(
    rewards: &[f32],
    values: &[f32],
    dones: &[bool],
    last_values: &[f32],
    gamma: f32,
    lambda: f32,
) -> Vec<f32> {
    let n = last_values.len();
    let t_len = rewards.len() / n;
    let mut adv = vec![0f32; rewards.len()];
    let mut last_gae = vec![0f32; n];
    for step in (0..t_len).rev() {
        for i in 0..n {
            let row = step * n + i;
            let next_value = match step + 1 == t_len {
                true => last_values[i],
                false => values[row + n],
            };
            let not_done = if dones[row] { 0.0 } else { 1.0 };
            let delta = rewards[row] + gamma * next_value * not_done - values[row];
            last_gae[i] = delta + gamma * lambda * not_done * last_gae[i];
            adv[row] = last_gae[i];
        }
    }
    adv
}

// ---- The learning phase ----------------------------------------------------

impl Trainer {
    /// The learning phase: epochs of shuffled minibatches over a rollout.
    pub fn learn(&mut self, buf: &RolloutBuffer) -> Result<UpdateStats> {
        let rewards = self.scale_rewards(buf);
        self.obs_rms.update(&buf.raw_obs);
        let ppo = self.cfg.ppo.clone();
        let (g, lam) = (ppo.gamma as f32, ppo.gae_lambda as f32);
        let adv = gae(&rewards, &buf.values, &buf.dones, &buf.last_values, g, lam);
        let returns: Vec<f32> = adv.iter().zip(&buf.values).map(|(a, v)| a + v).collect();
        let b = buf.log_probs.len();
        let mb = b / ppo.num_minibatches;
        let (update, updates) = (self.update, self.num_updates());
        let lr = ppo.learning_rate().at(update, updates);
        let mut s = UpdateStats {
            learning_rate: lr,
            ..Default::default()
        };
        // The demonstrations' term (off without `imitate`).
        let weight = ppo
            .imitate
            .as_ref()
            .map_or(0.0, |im| im.weight().at(update, updates));
        let imitation = match &self.demos {
            Some(d) if weight > 0.0 => {
                let policy = self.policy()?;
                Some((self.learner.install(|| Targets::of(&policy, d)), weight))
            }
            _ => None,
        };
        let mut n_mb = 0.0f64;
        let mut idx: Vec<u32> = (0..b as u32).collect();
        let c = ppo.clip_coef;
        'epochs: for _ in 0..ppo.update_epochs {
            shuffle(&mut idx, &mut self.rng);
            for chunk in idx.chunks_exact(mb) {
                let norm = AdvantageNorm::of(&adv, chunk);
                // The minibatch's loss is the sum of its shards' (each shard's
                // mean weighted by its share of the rows), and so is its
                // gradient: summed in shard order, the same for any thread count.
                let shards = shard_rows(chunk, ppo.learner_shards);
                let demo_rows: Vec<usize> = match &imitation {
                    Some((targets, _)) => (0..IMITATION_ROWS)
                        .map(|_| self.rng.random_range(0..targets.rows()))
                        .collect(),
                    None => Vec::new(),
                };
                let net = &self.net;
                // The shards and the demonstrations' term run side by side.
                let (outs, demo) = self.learner.install(|| {
                    rayon::join(
                        || {
                            shards
                                .par_iter()
                                .enumerate()
                                .map(|(k, (rows, w))| {
                                    let m = Shard::gather(buf, &adv, norm, &returns, rows)?;
                                    shard_loss(net, &m, *w, k == 0, &ppo)
                                })
                                .collect::<Result<Vec<ShardOut>>>()
                        },
                        || {
                            imitation
                                .as_ref()
                                .map(|(targets, weight)| targets.loss(net, &demo_rows, *weight))
                                .transpose()
                        },
                    )
                });
                let (outs, demo) = (outs?, demo?);
                let mut grads = outs[0].grads.clone();
                for o in &outs[1..] {
                    add_gradients(&mut grads, &o.grads);
                }
                if let Some((loss, g)) = demo {
                    s.imitation_loss += loss;
                    add_gradients(&mut grads, &g);
                }
                clip_global_norm(&mut grads, ppo.max_grad_norm);
                self.adam.step(&self.net, &grads, lr)?;

                let lr_v: Vec<f32> = outs
                    .iter()
                    .flat_map(|o| o.logratio.iter().copied())
                    .collect();
                let ra_v: Vec<f32> = outs.iter().flat_map(|o| o.ratio.iter().copied()).collect();
                let kl = lr_v
                    .iter()
                    .zip(&ra_v)
                    .map(|(l, r)| (r - 1.0) - l)
                    .sum::<f32>()
                    / lr_v.len() as f32;
                s.approx_kl += kl as f64;
                let clipped = ra_v.iter().filter(|r| (**r as f64 - 1.0).abs() > c).count();
                s.clip_fraction += clipped as f64 / ra_v.len() as f64;
                s.policy_loss += outs.iter().map(|o| o.policy_loss).sum::<f64>();
                s.value_loss += outs.iter().map(|o| o.value_loss).sum::<f64>();
                s.entropy += outs[0].entropy;
                n_mb += 1.0;
                if ppo.target_kl > 0.0 && kl as f64 > ppo.target_kl {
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
            &mut s.imitation_loss,
        ] {
            *x /= n_mb.max(1.0);
        }
        let var_y = variance(&returns);
        let resid: Vec<f32> = returns
            .iter()
            .zip(&buf.values)
            .map(|(r, v)| r - v)
            .collect();
        s.explained_variance = match var_y == 0.0 {
            true => f64::NAN,
            false => 1.0 - variance(&resid) / var_y,
        };
        Ok(s)
    }
}

/// Demonstration rows in each minibatch's imitation term.
const IMITATION_ROWS: usize = 256;

/// One shard's part of a minibatch's update.
struct ShardOut {
    /// The gradient of the shard's weighted loss, flat, in the net's order.
    grads: Vec<Vec<f32>>,
    logratio: Vec<f32>,
    ratio: Vec<f32>,
    /// The shard's weighted policy and value losses, and the entropy.
    policy_loss: f64,
    value_loss: f64,
    entropy: f64,
}

/// The PPO loss of a shard `m` of a minibatch, weighted by `w` (its share of
/// the minibatch's rows), and its gradient: the clipped surrogate, the
/// clipped value loss, the bound loss and (`with_entropy`: the first shard
/// only, unweighted) the entropy bonus.
fn shard_loss(
    net: &Net,
    m: &Shard,
    w: f64,
    with_entropy: bool,
    ppo: &crate::config::PpoConfig,
) -> Result<ShardOut> {
    let c = ppo.clip_coef;
    let mu = net.actor_mean(&m.actor_obs)?;
    let log_std = net.log_std();
    let new_lp = gaussian_log_prob(&m.actions, &mu, log_std)?;
    let entropy = gaussian_entropy(log_std)?;
    let logratio = (&new_lp - &m.log_probs)?;
    let ratio = logratio.exp()?;
    let pg1 = (m.advantages.neg()? * &ratio)?;
    let pg2 = (m.advantages.neg()? * ratio.clamp(1.0 - c, 1.0 + c)?)?;
    let pg_loss = pg1.maximum(&pg2)?.mean_all()?;
    let v = net.value(&m.critic_obs)?.squeeze(1)?;
    let v_unclipped = (&v - &m.returns)?.sqr()?;
    let v_clipped = ((&m.values + (&v - &m.values)?.clamp(-c, c)?)? - &m.returns)?.sqr()?;
    let v_loss = (v_unclipped.maximum(&v_clipped)?.mean_all()? * 0.5)?;
    let ent_coef = if with_entropy { ppo.ent_coef / w } else { 0.0 };
    let mut loss = ((&pg_loss - (&entropy * ent_coef)?)? + (&v_loss * ppo.vf_coef)?)?;
    if ppo.bound_coef > 0.0 {
        let excess = (mu.abs()? - 1.0)?.relu()?;
        let bound_loss = excess.sqr()?.sum(D::Minus1)?.mean_all()?;
        loss = (loss + (bound_loss * ppo.bound_coef)?)?;
    }
    let grads = gradients(net, &(loss * w)?)?;
    Ok(ShardOut {
        grads,
        logratio: logratio.to_vec1::<f32>()?,
        ratio: ratio.to_vec1::<f32>()?,
        policy_loss: pg_loss.to_scalar::<f32>()? as f64 * w,
        value_loss: v_loss.to_scalar::<f32>()? as f64 * w,
        entropy: entropy.to_scalar::<f32>()? as f64,
    })
}

/// ln(2π), for the Gaussian's log-density.
fn log_2pi() -> f64 {
    (2.0 * std::f64::consts::PI).ln()
}

/// Log-density of actions `a` (rows × ACT_DIM) under the diagonal Gaussian
/// of means `mu` and state-independent `log_std` (ACT_DIM), one per row.
pub fn gaussian_log_prob(a: &Tensor, mu: &Tensor, log_std: &Tensor) -> Result<Tensor> {
    let log_std = log_std.unsqueeze(0)?;
    let z = (a - mu)?.broadcast_div(&log_std.exp()?)?;
    let lp = ((z.sqr()? * -0.5)?.broadcast_sub(&log_std)? - 0.5 * log_2pi())?;
    Ok(lp.sum(D::Minus1)?)
}

/// Entropy of the diagonal Gaussian with `log_std` (ACT_DIM), a scalar.
pub fn gaussian_entropy(log_std: &Tensor) -> Result<Tensor> {
    Ok((log_std + 0.5 * (1.0 + log_2pi()))?.sum_all()?)
}

/// One shard of a minibatch as tensors, its advantages normalised by the
/// whole minibatch's mean and std.
struct Shard {
    actor_obs: Tensor,
    critic_obs: Tensor,
    actions: Tensor,
    log_probs: Tensor,
    advantages: Tensor,
    returns: Tensor,
    values: Tensor,
}

/// The minibatch's advantage mean and sample std, which every shard's
/// advantages are normalised by.
#[derive(Clone, Copy)]
struct AdvantageNorm {
    mean: f32,
    sd: f32,
}

impl AdvantageNorm {
    fn of(adv: &[f32], rows: &[u32]) -> Self {
        let n = rows.len() as f32;
        let mean = rows.iter().map(|&k| adv[k as usize]).sum::<f32>() / n;
        let sq = rows.iter().map(|&k| (adv[k as usize] - mean).powi(2));
        let var = sq.sum::<f32>() / (n - 1.0).max(1.0);
        AdvantageNorm {
            mean,
            sd: var.sqrt(),
        }
    }
}

/// A minibatch's rows cut into `n` shards of consecutive rows (as even as
/// can be), each with its share of the rows. One shard is the minibatch.
fn shard_rows(rows: &[u32], n: usize) -> Vec<(&[u32], f64)> {
    let k = rows.len();
    let n = n.clamp(1, k);
    let mut out = Vec::with_capacity(n);
    let mut start = 0;
    for s in 0..n {
        let len = k / n + usize::from(s < k % n);
        out.push((&rows[start..start + len], len as f64 / k as f64));
        start += len;
    }
    out
}

impl Shard {
    /// The buffers' `rows` as tensors, the advantages normalised by `norm`.
    fn gather(
        buf: &RolloutBuffer,
        adv: &[f32],
        norm: AdvantageNorm,
        ret: &[f32],
        rows: &[u32],
    ) -> Result<Self> {
        let dev = Device::Cpu;
        let take = |src: &[f32], width: usize| -> Vec<f32> {
            let mut out = Vec::with_capacity(rows.len() * width);
            for &k in rows {
                out.extend_from_slice(&src[k as usize * width..(k as usize + 1) * width]);
            }
            out
        };
        let mut mb_adv = take(adv, 1);
        mb_adv
            .iter_mut()
            .for_each(|x| *x = (*x - norm.mean) / (norm.sd + 1e-8));
        let k = rows.len();
        let (na, nc) = (
            buf.actor_obs.len() / buf.rows(),
            buf.critic_obs.len() / buf.rows(),
        );
        Ok(Shard {
            actor_obs: Tensor::from_vec(take(&buf.actor_obs, na), (k, na), &dev)?,
            critic_obs: Tensor::from_vec(take(&buf.critic_obs, nc), (k, nc), &dev)?,
            actions: Tensor::from_vec(take(&buf.actions, ACT_DIM), (k, ACT_DIM), &dev)?,
            log_probs: Tensor::from_vec(take(&buf.log_probs, 1), k, &dev)?,
            advantages: Tensor::from_vec(mb_adv, k, &dev)?,
            returns: Tensor::from_vec(take(ret, 1), k, &dev)?,
            values: Tensor::from_vec(take(&buf.values, 1), k, &dev)?,
        })
    }
}

fn variance(x: &[f32]) -> f64 {
    let n = x.len() as f64;
    let m = x.iter().map(|v| *v as f64).sum::<f64>() / n;
    x.iter().map(|v| (*v as f64 - m).powi(2)).sum::<f64>() / n
}

#[cfg(test)]
mod tests {
    use super::*;

    /// GAE written out for one env, from the definitions: δ_t = r_t +
    /// γ V_{t+1} (1 − done_t) − V_t, A_t = δ_t + γ λ (1 − done_t) A_{t+1}.
    #[test]
    fn gae_matches_the_recursion_by_hand_across_a_termination_and_a_truncation() {
        let (g, l) = (0.9f32, 0.8f32);
        // Two envs, three steps, step-major. Env 0 ends an episode at step 1
        // (its reward already holds a truncation's bootstrap, if any); env 1
        // runs on and bootstraps from its last value.
        let rewards = [1.0, 0.5, 2.0, -1.0, 0.25, 3.0];
        let values = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6];
        let dones = [false, false, true, false, false, false];
        let last = [0.7, 0.8];
        let adv = gae(&rewards, &values, &dones, &last, g, l);
        // Env 0: rows 0, 2, 4. Step 2 starts a new episode.
        let a0_2 = 0.25 + g * 0.7 - 0.5;
        let a0_1 = 2.0 - 0.3; // done: no bootstrap, no carry
        let a0_0 = (1.0 + g * 0.3 - 0.1) + g * l * a0_1;
        // Env 1: rows 1, 3, 5.
        let a1_2 = 3.0 + g * 0.8 - 0.6;
        let a1_1 = (-1.0 + g * 0.6 - 0.4) + g * l * a1_2;
        let a1_0 = (0.5 + g * 0.4 - 0.2) + g * l * a1_1;
        let want = [a0_0, a1_0, a0_1, a1_1, a0_2, a1_2];
        for (k, (a, w)) in adv.iter().zip(want).enumerate() {
            assert!((a - w).abs() < 1e-6, "row {k}: {a} vs {w}");
        }
    }

    #[test]
    fn the_truncation_bootstrap_enters_the_reward_at_the_scale_in_force() {
        let mut t = Trainer::new(&RunConfig::paper(), 1, None).unwrap();
        t.ret_rms.var[0] = 4.0; // scale 2
        let (gamma, clip) = (t.cfg.ppo.gamma, t.cfg.ppo.obs_clip);
        let buf = RolloutBuffer {
            envs: 2,
            actor_obs: vec![],
            critic_obs: vec![],
            raw_obs: vec![],
            actions: vec![],
            log_probs: vec![0.0; 2],
            values: vec![0.0; 2],
            rewards: vec![1.0, 1.0],
            truncation_values: vec![3.0, 0.0],
            truncated: vec![true, false],
            dones: vec![true, false],
            last_values: vec![0.0; 2],
            episodes: vec![],
            collect_s: 0.0,
        };
        let before = t.ret_rms.clone();
        let scaled = t.scale_rewards(&buf);
        // Env 0: r + γ V(final) × the scale before this row's update.
        let r0 = 1.0 + gamma * 3.0 * (4.0f64 + 1e-8).sqrt();
        let mut rms = before;
        rms.update(&[r0 as f32]);
        let want0 = (r0 / (rms.var[0] + 1e-8).sqrt()).clamp(-clip, clip) as f32;
        assert_eq!(scaled[0], want0);
        // A done episode's discounted return restarts; a running one carries on.
        assert_eq!(t.ret_acc, vec![0.0, 1.0]);
    }

    #[test]
    fn the_gaussian_log_prob_and_entropy_are_the_closed_forms() {
        let dev = Device::Cpu;
        let log_std = [-1.0f32, -0.5, 0.0, 0.3, 1.0];
        let mu = [[0.1f32, -0.2, 0.3, 0.0, 0.5], [1.0, 0.0, -1.0, 2.0, -0.5]];
        let a = [[0.0f32, 0.1, 0.2, 0.3, 0.4], [0.9, -0.3, -1.2, 1.0, 0.0]];
        let t = |x: &[[f32; 5]; 2]| Tensor::new(x, &dev).unwrap();
        let ls = Tensor::new(&log_std, &dev).unwrap();
        let lp = gaussian_log_prob(&t(&a), &t(&mu), &ls).unwrap();
        let lp = lp.to_vec1::<f32>().unwrap();
        for r in 0..2 {
            let want: f64 = (0..5)
                .map(|j| {
                    let s = (log_std[j] as f64).exp();
                    let z = (a[r][j] - mu[r][j]) as f64 / s;
                    -0.5 * z * z - s.ln() - 0.5 * (2.0 * std::f64::consts::PI).ln()
                })
                .sum();
            assert!((lp[r] as f64 - want).abs() < 1e-5, "{} vs {want}", lp[r]);
        }
        let h = gaussian_entropy(&ls).unwrap().to_scalar::<f32>().unwrap() as f64;
        let e = std::f64::consts::E;
        let want: f64 = log_std
            .iter()
            .map(|l| (2.0 * std::f64::consts::PI * e).sqrt().ln() + *l as f64)
            .sum();
        assert!((h - want).abs() < 1e-5, "{h} vs {want}");
    }

    /// Row `t × envs + e` of every buffer is env e's step t, and a
    /// minibatch takes whole rows, in the order its indices give.
    #[test]
    fn rollouts_are_step_major_and_minibatches_take_whole_rows() {
        let (n, t_len, na, nc) = (3, 2, 2, 3);
        // Every value names its env, step and column: 100 e + 10 t + c.
        let v = |e: usize, t: usize, c: usize| (100 * e + 10 * t + c) as f32;
        let per_env: Vec<EnvRollout> = (0..n)
            .map(|e| EnvRollout {
                steps: (0..t_len)
                    .map(|t| EnvStep {
                        raw_obs: std::array::from_fn(|c| v(e, t, c)),
                        actor_obs: (0..na).map(|c| v(e, t, c)).collect(),
                        critic_obs: (0..nc).map(|c| v(e, t, c)).collect(),
                        action: std::array::from_fn(|c| v(e, t, c)),
                        log_prob: v(e, t, 1),
                        value: v(e, t, 2),
                        reward: v(e, t, 3) as f64,
                        truncation_value: v(e, t, 4),
                        truncated: e == 1 && t == 0,
                        done: e == 2,
                    })
                    .collect(),
                episodes: vec![],
                last_value: v(e, 9, 0),
            })
            .collect();
        let buf = RolloutBuffer::step_major(&per_env, t_len);
        assert_eq!(buf.rows(), n * t_len);
        for t in 0..t_len {
            for e in 0..n {
                let row = t * n + e;
                let cols = |w: usize| (0..w).map(|c| v(e, t, c)).collect::<Vec<_>>();
                assert_eq!(buf.actor_obs[row * na..(row + 1) * na], cols(na));
                assert_eq!(buf.critic_obs[row * nc..(row + 1) * nc], cols(nc));
                assert_eq!(
                    buf.raw_obs[row * OBS_DIM..(row + 1) * OBS_DIM],
                    cols(OBS_DIM)
                );
                assert_eq!(
                    buf.actions[row * ACT_DIM..(row + 1) * ACT_DIM],
                    cols(ACT_DIM)
                );
                assert_eq!(buf.log_probs[row], v(e, t, 1));
                assert_eq!(buf.values[row], v(e, t, 2));
                assert_eq!(buf.rewards[row], v(e, t, 3) as f64);
                assert_eq!(buf.truncation_values[row], v(e, t, 4));
                assert_eq!(buf.truncated[row], e == 1 && t == 0);
                assert_eq!(buf.dones[row], e == 2);
            }
        }
        assert_eq!(buf.last_values, vec![v(0, 9, 0), v(1, 9, 0), v(2, 9, 0)]);
        let rows = [4u32, 0, 5];
        let adv: Vec<f32> = (0..buf.rows()).map(|r| r as f32).collect();
        let ret: Vec<f32> = (0..buf.rows()).map(|r| -(r as f32)).collect();
        let norm = AdvantageNorm::of(&adv, &rows);
        let m = Shard::gather(&buf, &adv, norm, &ret, &rows).unwrap();
        let critic = m.critic_obs.to_vec2::<f32>().unwrap();
        let want: Vec<Vec<f32>> = rows
            .iter()
            .map(|&r| buf.critic_obs[r as usize * nc..(r as usize + 1) * nc].to_vec())
            .collect();
        assert_eq!(critic, want);
        assert_eq!(m.returns.to_vec1::<f32>().unwrap(), vec![-4.0, 0.0, -5.0]);
        // The advantages 4, 0, 5, normalised (sample std 2.6458).
        let a = m.advantages.to_vec1::<f32>().unwrap();
        let (mean, sd) = (3.0f32, (7.0f32).sqrt());
        for (a, r) in a.iter().zip([4.0f32, 0.0, 5.0]) {
            assert!((a - (r - mean) / (sd + 1e-8)).abs() < 1e-6, "{a}");
        }
    }

    /// The whole algorithm learns: on the paper's drop, a short run's return
    /// rises well above its start.
    #[test]
    fn ppo_raises_the_return_on_the_paper_drop_within_a_short_run() {
        let mut run = RunConfig::paper();
        run.train.ppo.total_steps = 40 * 512;
        let mut t = Trainer::new(&run, 1, None).unwrap();
        let mean = |eps: &[EpisodeOutcome]| {
            eps.iter().map(|e| e.episode_return).sum::<f64>() / eps.len().max(1) as f64
        };
        let (first, _) = t.iterate().unwrap();
        let mut last = Vec::new();
        while t.update < t.num_updates() {
            last = t.iterate().unwrap().0;
        }
        let (r0, r1) = (mean(&first), mean(&last));
        assert!(
            r1 > r0 + 5.0,
            "return {r0:.2} at the start, {r1:.2} after 40 updates"
        );
    }
}
