//! Demonstrations: the flights of open-loop tables, which the actor learns
//! to send from what the robot senses, before and during PPO.
//!
//! The tables are the per-release oracle's (`policies oracle --tables DIR`,
//! [`cat_policies::oracle`]): one per release, found by CMA-ES with the
//! release known, each the commands to send every control period.
//! [`fly_tables`] flies each one step by step in its release's environment,
//! so the actor's inputs are the sensors' readings, with their errors and
//! the latency, as a policy meets them. The target of a step is the table's
//! command over the release's rate limit (the actor's normalised action), in
//! the canonical frame when the policy flies one side. [`clone_actor`] fits
//! the actor's mean to it by least squares; the critic and the log-std are
//! left as they are. Minibatches are shuffled with the caller's RNG, so a
//! seed gives the same weights. [`Targets::loss`] is the term PPO adds to
//! its loss (DAPG's). Nothing here knows PPO.

use crate::config::RunConfig;
use crate::nn::{gradients, shuffle, Adam, Net, RunningMeanStd};
use anyhow::Result;
use candle_core::{Device, Tensor};
use cat_env::{ActionMode, CatEnv, EnvConfig, ACT_DIM, OBS_DIM};
use cat_policies::oracle::{load_tables, KeptTable};
use cat_policies::LearnedPolicy;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::path::Path;

/// The steps of the tables' flights: what the robot sensed, and the command
/// the table sent, over the release's rate limits.
#[derive(Debug, Clone, Default)]
pub struct Demonstrations {
    pub obs: Vec<[f32; OBS_DIM]>,
    pub actions: Vec<[f32; ACT_DIM]>,
    /// The flights' landing tilts (worse half), degrees, one per table.
    pub tilt_deg: Vec<f64>,
    /// Their servo work, J.
    pub energy_j: Vec<f64>,
}

impl Demonstrations {
    /// The flights of the tables `run` imitates, in its preset's environment
    /// (None when it imitates none).
    pub fn of_run(run: &RunConfig) -> Result<Option<Self>> {
        match &run.train.ppo.imitate {
            Some(im) => Ok(Some(Self::load(&run.env_config(), &im.tables)?)),
            None => Ok(None),
        }
    }

    /// The flights of the tables in `dir`, in `cfg`'s environment.
    pub fn load(cfg: &EnvConfig, dir: &Path) -> Result<Self> {
        fly_tables(cfg, &load_tables(dir)?)
    }
}

/// Fly each table step by step in `cfg`'s environment reset with its seed,
/// to touch-down, recording every control step.
pub fn fly_tables(cfg: &EnvConfig, tables: &[KeptTable]) -> Result<Demonstrations> {
    let cfg = EnvConfig {
        action_mode: ActionMode::ServoRates,
        landing: None,
        ..*cfg
    };
    let dt = 1.0 / cfg.control_hz;
    let flights: Vec<Result<Demonstrations>> = tables
        .par_iter()
        .map(|k| {
            let mut env = CatEnv::new(cfg)?;
            let (mut obs, info) = env.reset(Some(k.row.seed))?;
            let h = k.row.drop_height_m;
            anyhow::ensure!(
                (h - info.release.com_height_m).abs() <= 1e-9,
                "{}: its release dropped from {h} m, this environment's from {} m: \
                 the tables were made for other releases",
                k.path.display(),
                info.release.com_height_m
            );
            let limits = info.model.servos.rate_limit_rad_s;
            let mut d = Demonstrations::default();
            for step in 0.. {
                let rates = k.table.command_at(step as f64 * dt);
                let action: [f32; ACT_DIM] = std::array::from_fn(|j| rates[j] as f32);
                d.obs.push(obs);
                d.actions
                    .push(std::array::from_fn(|j| (rates[j] / limits[j]) as f32));
                let s = env.step(&action)?;
                obs = s.obs;
                if s.terminated || s.truncated {
                    break;
                }
            }
            let summary = env.flight().summary();
            d.tilt_deg
                .push(summary.tilt_front_deg.max(summary.tilt_back_deg));
            d.energy_j.push(summary.energy.total_j());
            Ok(d)
        })
        .collect();
    let mut all = Demonstrations::default();
    for d in flights {
        let d = d?;
        all.obs.extend(d.obs);
        all.actions.extend(d.actions);
        all.tilt_deg.extend(d.tilt_deg);
        all.energy_j.extend(d.energy_j);
    }
    Ok(all)
}

/// Settings of [`clone_actor`].
#[derive(Debug, Clone, Copy)]
pub struct CloneConfig {
    pub epochs: usize,
    /// Rows a step. 256: about eight flights.
    pub minibatch: usize,
    /// Adam's. 1e-3: the loss still falls at 200 epochs, without noise.
    pub learning_rate: f64,
}

impl Default for CloneConfig {
    fn default() -> Self {
        CloneConfig {
            epochs: 200,
            minibatch: 256,
            learning_rate: 1e-3,
        }
    }
}

/// The demonstrations as the actor reads them now: its inputs, normalised
/// with `policy`'s statistics (rows × `inputs`), and the targets in its own
/// frame, sign · action (rows × [`ACT_DIM`]).
pub struct Targets {
    pub inputs: usize,
    pub x: Vec<f32>,
    pub y: Vec<f32>,
}

impl Targets {
    pub fn of(policy: &LearnedPolicy, demos: &Demonstrations) -> Self {
        let inputs = policy.actor_input(&demos.obs[0]).len();
        let x = demos
            .obs
            .par_iter()
            .flat_map_iter(|o| policy.actor_input(o))
            .collect();
        let y = demos
            .obs
            .par_iter()
            .zip(&demos.actions)
            .flat_map_iter(|(o, a)| {
                let sign = policy.canonical(o).1;
                std::array::from_fn::<f32, ACT_DIM, _>(|j| sign[j] * a[j])
            })
            .collect();
        Targets { inputs, x, y }
    }

    pub fn rows(&self) -> usize {
        self.y.len() / ACT_DIM
    }

    /// The actor's mean squared error on `rows`, times `weight`, and its
    /// gradient (flat, in the net's order).
    pub fn loss(&self, net: &Net, rows: &[usize], weight: f64) -> Result<(f64, Vec<Vec<f32>>)> {
        let n = self.inputs;
        let xs: Vec<f32> = rows
            .iter()
            .flat_map(|&r| self.x[r * n..(r + 1) * n].iter().copied())
            .collect();
        let ys: Vec<f32> = rows
            .iter()
            .flat_map(|&r| self.y[r * ACT_DIM..(r + 1) * ACT_DIM].iter().copied())
            .collect();
        let xs = Tensor::from_vec(xs, (rows.len(), n), &Device::Cpu)?;
        let ys = Tensor::from_vec(ys, (rows.len(), ACT_DIM), &Device::Cpu)?;
        let loss = (net.actor_mean(&xs)? - ys)?.sqr()?.mean_all()?;
        let value = loss.to_scalar::<f32>()? as f64;
        Ok((value, gradients(net, &(loss * weight)?)?))
    }
}

/// Fit the actor of `net` to `demos`: the observation normalisation
/// `obs_rms` first (from the demonstrations, in the networks' frame), then
/// Adam on the mean squared error of the actor's mean, minibatches shuffled
/// with `rng`, a fresh Adam of ε `adam_eps`. `policy` is the learner's
/// policy with a given normalisation. Returns each epoch's mean loss. The
/// learner's own Adam moments are not touched.
pub fn clone_actor(
    demos: &Demonstrations,
    cfg: &CloneConfig,
    net: &Net,
    adam_eps: f64,
    obs_rms: &mut RunningMeanStd,
    rng: &mut ChaCha8Rng,
    policy: impl Fn(&RunningMeanStd) -> Result<LearnedPolicy>,
) -> Result<Vec<f64>> {
    anyhow::ensure!(!demos.obs.is_empty(), "no demonstrations to clone");
    anyhow::ensure!(cfg.minibatch >= 1, "a minibatch of 0 rows");
    let flat: Vec<f32> = {
        let policy = policy(obs_rms)?;
        demos
            .obs
            .iter()
            .flat_map(|o| policy.canonical(o).0)
            .collect()
    };
    obs_rms.update(&flat);
    let targets = Targets::of(&policy(obs_rms)?, demos);
    let rows = targets.rows();
    let mut adam = Adam::new(net, adam_eps);
    let mut idx: Vec<usize> = (0..rows).collect();
    let mut losses = Vec::with_capacity(cfg.epochs);
    for _ in 0..cfg.epochs {
        shuffle(&mut idx, rng);
        let (mut sum, mut n) = (0.0, 0usize);
        for chunk in idx.chunks(cfg.minibatch) {
            let (loss, grads) = targets.loss(net, chunk, 1.0)?;
            sum += loss * chunk.len() as f64;
            n += chunk.len();
            adam.step(net, &grads, cfg.learning_rate)?;
        }
        losses.push(sum / n as f64);
    }
    Ok(losses)
}
