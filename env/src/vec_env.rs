//! `VecEnv`: N environments stepped in parallel over contiguous f32 buffers.
//!
//! * Buffers: observations N × [`OBS_DIM`] (row-major), rewards, terminated and
//!   truncated flags, and for episodes that ended this step their final
//!   observation and [`EpisodeOutcome`].
//! * Autoreset is **same-step**: when an episode ends, `obs` already holds the
//!   first observation of the next episode, and the last one is kept in
//!   `final_obs` with the outcome in `final_outcome` (Stable-Baselines3's
//!   convention; Gymnasium's default instead resets on the next step).
//! * Seeds: sub-environment i is reset with seed `derive_seed(master, i)` once,
//!   and continues its own random stream from there, so results are bit-for-bit
//!   the same whatever the number of threads.
//! * Parallelism: a rayon pool of its own (`threads`), so a trainer can keep
//!   other work (candle) off these threads.

use crate::cat_env::{CatEnv, EnvConfig, EnvError, EpisodeOutcome};
use crate::spaces::{Space, ACT_DIM, ACT_NAMES, OBS_DIM};
use rayon::prelude::*;

/// A seed for sub-environment `index` from the master seed (SplitMix64).
pub fn derive_seed(master: u64, index: u64) -> u64 {
    let mut z = master ^ index.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// N environments and their buffers.
pub struct VecEnv {
    envs: Vec<CatEnv>,
    pool: rayon::ThreadPool,
    /// N × OBS_DIM current observations.
    pub obs: Vec<f32>,
    /// The step's rewards, as [`crate::StepResult::reward`].
    pub rewards: Vec<f64>,
    pub terminated: Vec<bool>,
    pub truncated: Vec<bool>,
    /// N × OBS_DIM: the last observation of an episode that ended this step.
    pub final_obs: Vec<f32>,
    /// The outcome of an episode that ended this step.
    pub final_outcome: Vec<Option<EpisodeOutcome>>,
    /// How many actions were clipped this step, per environment.
    pub clipped: Vec<u8>,
}

impl VecEnv {
    /// `n` environments of `cfg`, on `threads` worker threads, reset from `seed`.
    pub fn new(cfg: EnvConfig, n: usize, threads: usize, seed: u64) -> Result<Self, EnvError> {
        if n == 0 {
            return Err(EnvError::Config(
                "a VecEnv needs at least one environment".into(),
            ));
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads.max(1))
            .thread_name(|i| format!("vec-env-{i}"))
            .build()
            .map_err(|e| EnvError::Config(format!("thread pool: {e}")))?;
        let mut envs = Vec::with_capacity(n);
        let mut obs = vec![0.0; n * OBS_DIM];
        for i in 0..n {
            let mut e = CatEnv::new(cfg)?;
            let (o, _) = e.reset(Some(derive_seed(seed, i as u64)))?;
            obs[i * OBS_DIM..(i + 1) * OBS_DIM].copy_from_slice(&o);
            envs.push(e);
        }
        Ok(VecEnv {
            envs,
            pool,
            obs,
            rewards: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            final_obs: vec![0.0; n * OBS_DIM],
            final_outcome: vec![None; n],
            clipped: vec![0; n],
        })
    }

    pub fn num_envs(&self) -> usize {
        self.envs.len()
    }

    pub fn observation_space(&self) -> Space {
        self.envs[0].observation_space()
    }

    pub fn action_space(&self) -> Space {
        self.envs[0].action_space()
    }

    /// The sub-environments (read-only).
    pub fn envs(&self) -> &[CatEnv] {
        &self.envs
    }

    /// Run `f(i, env, obs_row)` for every environment on the pool, one task per
    /// environment: for work that drives an environment for many steps at once
    /// (a whole rollout), without a pool round-trip per step. `obs_row` is the
    /// environment's row of [`VecEnv::obs`], to be kept current by `f`.
    pub fn for_each_env<F, R>(&mut self, f: F) -> Result<Vec<R>, EnvError>
    where
        F: Fn(usize, &mut CatEnv, &mut [f32]) -> Result<R, EnvError> + Sync,
        R: Send,
    {
        let VecEnv {
            envs, pool, obs, ..
        } = self;
        pool.install(|| {
            envs.par_iter_mut()
                .zip(obs.par_chunks_mut(OBS_DIM))
                .enumerate()
                .map(|(i, (env, o))| f(i, env, o))
                .collect()
        })
    }

    /// Reset every environment, environment i from `seeds[i]`, or with `None`
    /// each from where its own random stream is. The step buffers are cleared.
    pub fn reset(&mut self, seeds: Option<&[u64]>) -> Result<(), EnvError> {
        let n = self.envs.len();
        if let Some(s) = seeds {
            if s.len() != n {
                return Err(EnvError::Config(format!(
                    "expected {n} seeds (one per env), got {}",
                    s.len()
                )));
            }
        }
        self.for_each_env(|i, env, o| {
            let (first, _) = env.reset(seeds.map(|s| s[i]))?;
            o.copy_from_slice(&first);
            Ok(())
        })?;
        self.rewards.fill(0.0);
        self.terminated.fill(false);
        self.truncated.fill(false);
        self.final_obs.fill(0.0);
        self.final_outcome.fill(None);
        self.clipped.fill(0);
        Ok(())
    }

    /// Step every environment with `actions` (N × ACT_DIM, row-major). A non-finite
    /// action anywhere is refused before any environment moves.
    pub fn step(&mut self, actions: &[f32]) -> Result<(), EnvError> {
        let n = self.envs.len();
        if actions.len() != n * ACT_DIM {
            return Err(EnvError::Config(format!(
                "expected {} actions ({n} envs × {ACT_DIM}), got {}",
                n * ACT_DIM,
                actions.len()
            )));
        }
        if let Some(k) = actions.iter().position(|a| !a.is_finite()) {
            return Err(EnvError::NonFiniteAction {
                index: k % ACT_DIM,
                name: ACT_NAMES[k % ACT_DIM],
                value: actions[k],
            });
        }
        let VecEnv {
            envs,
            pool,
            obs,
            rewards,
            terminated,
            truncated,
            final_obs,
            final_outcome,
            clipped,
        } = self;
        pool.install(|| {
            envs.par_iter_mut()
                .zip(obs.par_chunks_mut(OBS_DIM))
                .zip(final_obs.par_chunks_mut(OBS_DIM))
                .zip(actions.par_chunks(ACT_DIM))
                .zip(rewards.par_iter_mut())
                .zip(terminated.par_iter_mut())
                .zip(truncated.par_iter_mut())
                .zip(final_outcome.par_iter_mut())
                .zip(clipped.par_iter_mut())
                .try_for_each(
                    |((((((((env, o), fo), a), r), te), tr), out), cl)| -> Result<(), EnvError> {
                        let a: &[f32; ACT_DIM] = a.try_into().expect("chunks of ACT_DIM");
                        let s = env.step(a)?;
                        *r = s.reward;
                        *te = s.terminated;
                        *tr = s.truncated;
                        *cl = s.info.clipped.iter().filter(|c| **c).count() as u8;
                        *out = s.info.outcome;
                        if s.terminated || s.truncated {
                            fo.copy_from_slice(&s.obs);
                            let (first, _) = env.reset(None)?;
                            o.copy_from_slice(&first);
                        } else {
                            o.copy_from_slice(&s.obs);
                        }
                        Ok(())
                    },
                )
        })
    }
}
