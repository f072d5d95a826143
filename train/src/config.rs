//! The training config: PPO's hyperparameters ([`PpoConfig`]), the reward
//! curriculum ([`Curriculum`]), and the presets' recipes as typed
//! constructors ([`RunConfig::paper`], [`RunConfig::robust`]). Every field
//! has its default and a one-line reason; `train --help` lists them.
//!
//! Everything that moves over a run (the learning rate, the energy weight,
//! the demonstrations' weight) moves as a [`Schedule`]: linearly in the
//! fraction of the run's updates done.

use cat_env::{EnvConfig, Preset, RewardConfig, RobotModel};
use serde::{Deserialize, Serialize};

/// A value that moves linearly over a run: `start` at the first update,
/// `end` after the last.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Schedule {
    pub start: f64,
    pub end: f64,
}

impl Schedule {
    /// A value that holds.
    pub const fn constant(value: f64) -> Self {
        Schedule {
            start: value,
            end: value,
        }
    }

    /// The value at update `update` (0-based) of `updates`:
    /// `start + (end − start) · update / updates`.
    pub fn at(&self, update: u64, updates: u64) -> f64 {
        let frac = (update as f64 / updates.max(1) as f64).min(1.0);
        self.start + frac * (self.end - self.start)
    }
}

/// PPO's hyperparameters, their defaults, and why.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, clap::Args)]
pub struct PpoConfig {
    /// Environment steps in all. 600k: enough for the `paper` preset to land within 1°.
    #[arg(long, default_value_t = 600_000)]
    pub total_steps: u64,
    /// Control steps per environment per rollout. 256: about 8 whole episodes (~31 steps) per env.
    #[arg(long, default_value_t = 256)]
    pub num_steps: usize,
    /// Adam learning rate at the first update. 2e-3: CleanRL's 3e-4 keeps the
    /// first fast twist PPO finds; this one lets the motion slow down and
    /// spread over the whole fall (studies/default_recipe).
    #[arg(long, default_value_t = 2e-3)]
    pub learning_rate: f64,
    /// Anneal the learning rate linearly to 0 over the run. Stabilises the last updates.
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
    /// What the actor reads. `full` (the `paper` default): the exact state, a
    /// simulation result. `onboard` (the `robust` recipe): only the robot's
    /// sensors and its firmware's estimates, so the policy can fly the robot;
    /// the critic still reads every element (an asymmetric actor-critic).
    #[arg(long, value_enum, default_value_t = ActorInputs::Full)]
    #[serde(default)]
    pub actor_inputs: ActorInputs,
    /// Fly every release as one of side +1 (`CheckpointMeta::canonical_side`):
    /// on the other side the networks read the mirror image and the actions
    /// are mirrored back, so one half of the releases teaches both. Off for
    /// `paper`, which has one release; on in the `robust` recipe
    /// (docs/training.md, The canonical side).
    #[arg(long, default_value_t = false, action = clap::ArgAction::Set)]
    #[serde(default)]
    pub canonical_side: bool,
    /// Shards of each minibatch, whose gradients are computed in parallel
    /// (on `--threads`) and summed in shard order: the result depends on the
    /// shard count, never on the thread count. 1: the `paper` run's
    /// minibatches of 128 are too small to share.
    #[arg(long, default_value_t = 1)]
    #[serde(default = "one_shard")]
    pub learner_shards: usize,
    /// Width of each of the two hidden layers. 64: CleanRL's default.
    #[arg(long, default_value_t = 64)]
    pub hidden: usize,
    /// Width of the critic's two hidden layers, when not `--hidden`'s. The
    /// critic only trains the actor and never flies, so its width costs
    /// training time but nothing on the robot. Unset: `--hidden`.
    #[arg(long)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub critic_hidden: Option<usize>,
    /// Initial log-std of the Gaussian. −1: explores ±37 % of the servo range at
    /// first; at −0.5 (±60 %) the legs flail into a costly swing that some runs keep.
    #[arg(long, default_value_t = -1.0, allow_negative_numbers = true)]
    pub init_log_std: f64,
    /// Clip of normalised observations and scaled rewards. 10: CleanRL's wrappers'.
    #[arg(long, default_value_t = 10.0)]
    pub obs_clip: f64,
    /// Adam ε. 1e-5: CleanRL's.
    #[arg(long, default_value_t = 1e-5)]
    pub adam_eps: f64,
    /// Open-loop tables to imitate (`train --imitate`): the actor is cloned
    /// from them before PPO, and their squared error joins PPO's loss.
    /// Unset: PPO alone.
    #[arg(skip)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub imitate: Option<Imitation>,
}

/// The tables the `robust` recipe imitates, relative to the repository's
/// root: the per-release oracle's (`policies oracle`).
pub const ROBUST_TABLES: &str = "results/robust_oracle_tables";

/// The `paper` recipe's energy weight after the last update on a robot with
/// a landing gear ([`RunConfig::for_robot`]).
pub const GEARED_ENERGY_WEIGHT_END: f64 = 5.0;

/// Where the `robust` recipe's tables are: [`ROBUST_TABLES`] under the
/// working folder when it is there, else under the checkout this binary
/// was built from. The error names both places and how to make the tables.
pub fn robust_tables() -> Result<std::path::PathBuf, String> {
    let built = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    find_tables(&[ROBUST_TABLES.into(), built.join(ROBUST_TABLES)])
}

/// The first of `places` that is a folder, or an error that names them all
/// and how to make the tables.
pub fn find_tables(places: &[std::path::PathBuf]) -> Result<std::path::PathBuf, String> {
    match places.iter().find(|p| p.is_dir()) {
        Some(dir) => Ok(dir.clone()),
        None => Err(format!(
            "the `robust` recipe imitates the oracle's tables, which are in none of {}: \
             give --imitate DIR (made by `policies oracle --tables DIR`), or --no-imitate for PPO alone",
            places
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )),
    }
}

/// Imitation of open-loop tables ([`crate::imitate`]).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Imitation {
    /// The folder of tables, `release-IIIII.csv` beside `release-IIIII.json`
    /// (`policies oracle --tables`).
    pub tables: std::path::PathBuf,
    /// Epochs of cloning before the first update.
    pub epochs: usize,
    /// Weight of the tables' mean squared error (normalised actions) in
    /// each minibatch's loss at the first update, moving linearly to
    /// `coef_end` at the last: DAPG's demonstration term (Rajeswaran et al.
    /// 2018). 0 and 0: cloning only.
    pub coef: f64,
    /// The weight at the last update. 0 (DAPG's): PPO alone by the end.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub coef_end: f64,
}

impl Imitation {
    /// The demonstrations' weight over the run.
    pub fn weight(&self) -> Schedule {
        Schedule {
            start: self.coef,
            end: self.coef_end,
        }
    }
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

/// Which observation elements ([`cat_env::OBS_NAMES`]) the actor reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum ActorInputs {
    /// Every `[sensor]` and `[privileged]` element: the exact state.
    #[default]
    Full,
    /// The `[sensor]` and `[estimate]` elements: what the robot has on board,
    /// but the release side, which the actor of a canonical policy always
    /// reads as +1 and any other reads through its mirror-odd inputs.
    Onboard,
}

impl ActorInputs {
    /// The actor's inputs, as indices into the observation.
    pub fn actor(self) -> Vec<usize> {
        let estimate = |i: usize| cat_env::OBS_NAMES[i].ends_with("[estimate]");
        (0..cat_env::OBS_DIM)
            .filter(|&i| match self {
                ActorInputs::Full => !estimate(i),
                ActorInputs::Onboard => cat_env::is_onboard(i) && i != cat_env::OBS_RELEASE_SIDE,
            })
            .collect()
    }

    /// The critic's inputs: the exact state, and whatever else the actor reads.
    pub fn critic(self) -> Vec<usize> {
        let (full, actor) = (ActorInputs::Full.actor(), self.actor());
        (0..cat_env::OBS_DIM)
            .filter(|i| full.contains(i) || actor.contains(i))
            .collect()
    }
}

/// How the reward's energy weight moves over training (the reward's other
/// weights hold).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, clap::Args)]
pub struct Curriculum {
    /// Energy weight (reward per J) at the first update. 1: light enough that
    /// an upright, landing-ready landing is found before work is squeezed out.
    #[arg(long, default_value_t = 1.0)]
    pub energy_weight_start: f64,
    /// Energy weight after the last update, reached linearly. 2.5: see the
    /// reward's `energy_per_j`; 5 on a robot with a landing gear (`--model`),
    /// which forgives a less precise touch-down.
    #[arg(long, default_value_t = 2.5)]
    pub energy_weight_end: f64,
}

/// Everything a checkpoint records as its hyperparameters: PPO's and the
/// curriculum's, flat (the layout of `checkpoint.json`'s `hyperparameters`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, clap::Args)]
pub struct TrainConfig {
    #[command(flatten)]
    #[serde(flatten)]
    pub ppo: PpoConfig,
    #[command(flatten)]
    #[serde(flatten)]
    pub curriculum: Curriculum,
}

fn one_shard() -> usize {
    1
}

impl Default for TrainConfig {
    /// The defaults declared on the fields (one place for each value).
    fn default() -> Self {
        #[derive(clap::Parser)]
        struct Defaults {
            #[command(flatten)]
            cfg: TrainConfig,
        }
        <Defaults as clap::Parser>::parse_from(["train"]).cfg
    }
}

impl Default for PpoConfig {
    fn default() -> Self {
        TrainConfig::default().ppo
    }
}

impl Default for Curriculum {
    fn default() -> Self {
        TrainConfig::default().curriculum
    }
}

/// Flags that add up to more work than a run can mean.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct WorkError(pub String);

/// Why a run's config was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RunConfigError {
    #[error(transparent)]
    Flag(#[from] ConfigError),
    #[error(transparent)]
    Work(#[from] WorkError),
}

/// A flag's value outside what it can mean.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("--{flag} = {value} must be {bound}")]
pub struct ConfigError {
    pub flag: &'static str,
    pub value: String,
    pub bound: &'static str,
}

/// Check `value` against `ok`, naming the flag.
fn check<T: std::fmt::Display>(
    flag: &'static str,
    value: T,
    ok: bool,
    bound: &'static str,
) -> Result<(), ConfigError> {
    match ok {
        true => Ok(()),
        false => Err(ConfigError {
            flag,
            value: value.to_string(),
            bound,
        }),
    }
}

/// The most environments a run may have: a rollout of 1024 × 256 steps is
/// already 262k steps a update.
pub const MAX_ENVS: usize = 1024;

/// The most steps one update may collect (environments × steps each): its
/// rollout buffers take about 0.5 KB a step, so 0.5 GB at this bound.
pub const MAX_ROLLOUT_STEPS: usize = 1 << 20;

/// The most updates a run may plan: about 4000 updates of the robust recipe
/// take ten minutes.
pub const MAX_UPDATES: u64 = 1_000_000;

/// The widest hidden layer: the orthogonal init of a 1024-wide layer takes
/// about a second, and the work grows with the cube of the width.
pub const MAX_HIDDEN: usize = 1024;

/// The largest loss or reward weight: past it one update's gradients or
/// returns overflow what f32 networks can learn from.
pub const MAX_WEIGHT: f64 = 1e6;

impl PpoConfig {
    /// Refuse values no run can mean, naming the flag.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let finite_pos = |v: f64| v > 0.0 && v.is_finite();
        check(
            "total-steps",
            self.total_steps,
            self.total_steps >= 1,
            ">= 1",
        )?;
        check(
            "num-steps",
            self.num_steps,
            (1..=100_000).contains(&self.num_steps),
            "in [1, 100000]",
        )?;
        check(
            "learning-rate",
            self.learning_rate,
            finite_pos(self.learning_rate) && self.learning_rate <= 1.0,
            "in (0, 1]",
        )?;
        check(
            "gamma",
            self.gamma,
            self.gamma > 0.0 && self.gamma <= 1.0,
            "in (0, 1]",
        )?;
        check(
            "gae-lambda",
            self.gae_lambda,
            (0.0..=1.0).contains(&self.gae_lambda),
            "in [0, 1]",
        )?;
        check(
            "num-minibatches",
            self.num_minibatches,
            self.num_minibatches >= 1,
            ">= 1",
        )?;
        check(
            "update-epochs",
            self.update_epochs,
            (1..=1000).contains(&self.update_epochs),
            "in [1, 1000]",
        )?;
        check(
            "clip-coef",
            self.clip_coef,
            finite_pos(self.clip_coef) && self.clip_coef <= 10.0,
            "in (0, 10]",
        )?;
        check(
            "ent-coef",
            self.ent_coef,
            (0.0..=MAX_WEIGHT).contains(&self.ent_coef),
            "in [0, 1e6]",
        )?;
        check(
            "bound-coef",
            self.bound_coef,
            (0.0..=MAX_WEIGHT).contains(&self.bound_coef),
            "in [0, 1e6]",
        )?;
        check(
            "vf-coef",
            self.vf_coef,
            (0.0..=MAX_WEIGHT).contains(&self.vf_coef),
            "in [0, 1e6]",
        )?;
        check(
            "max-grad-norm",
            self.max_grad_norm,
            finite_pos(self.max_grad_norm) && self.max_grad_norm <= MAX_WEIGHT,
            "in (0, 1e6]",
        )?;
        check(
            "target-kl",
            self.target_kl,
            self.target_kl >= 0.0 && self.target_kl.is_finite(),
            ">= 0 and finite (0: off)",
        )?;
        check(
            "learner-shards",
            self.learner_shards,
            (1..=64).contains(&self.learner_shards),
            "in [1, 64]",
        )?;
        check(
            "hidden",
            self.hidden,
            (1..=MAX_HIDDEN).contains(&self.hidden),
            "in [1, 1024]",
        )?;
        if let Some(w) = self.critic_hidden {
            check(
                "critic-hidden",
                w,
                (1..=MAX_HIDDEN).contains(&w),
                "in [1, 1024]",
            )?;
        }
        check(
            "init-log-std",
            self.init_log_std,
            (-20.0..=5.0).contains(&self.init_log_std),
            "in [-20, 5]",
        )?;
        check(
            "obs-clip",
            self.obs_clip,
            finite_pos(self.obs_clip) && self.obs_clip <= MAX_WEIGHT,
            "in (0, 1e6]",
        )?;
        check(
            "adam-eps",
            self.adam_eps,
            (1e-12..1.0).contains(&self.adam_eps),
            "in [1e-12, 1) (Adam runs in f32, where a smaller ε is 0)",
        )?;
        if let Some(im) = &self.imitate {
            check(
                "imitate-epochs",
                im.epochs,
                im.epochs <= 100_000,
                "in [0, 100000]",
            )?;
            check(
                "imitate-coef",
                im.coef,
                (0.0..=1e6).contains(&im.coef),
                "in [0, 1e6]",
            )?;
            check(
                "imitate-coef-end",
                im.coef_end,
                (0.0..=1e6).contains(&im.coef_end),
                "in [0, 1e6]",
            )?;
        }
        Ok(())
    }

    /// The learning rate over the run: annealed to 0, or held.
    pub fn learning_rate(&self) -> Schedule {
        Schedule {
            start: self.learning_rate,
            end: if self.anneal_lr {
                0.0
            } else {
                self.learning_rate
            },
        }
    }

    /// Width of the critic's hidden layers: `critic_hidden`, else `hidden`.
    pub fn critic_width(&self) -> usize {
        self.critic_hidden.unwrap_or(self.hidden)
    }

    /// Updates in a run of `n_envs` environments.
    pub fn num_updates(&self, n_envs: usize) -> u64 {
        self.total_steps.div_ceil((n_envs * self.num_steps) as u64)
    }
}

impl Curriculum {
    /// Refuse values no run can mean, naming the flag.
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (flag, v) in [
            ("energy-weight-start", self.energy_weight_start),
            ("energy-weight-end", self.energy_weight_end),
        ] {
            check(flag, v, (0.0..=1e6).contains(&v), "in [0, 1e6]")?;
        }
        Ok(())
    }

    /// The energy weight over the run, reward per J.
    pub fn energy_weight(&self) -> Schedule {
        Schedule {
            start: self.energy_weight_start,
            end: self.energy_weight_end,
        }
    }

    /// `base` (a preset's env config) with the energy weight in force at
    /// `update` of `updates`.
    pub fn env_config_at(&self, base: &EnvConfig, update: u64, updates: u64) -> EnvConfig {
        let mut cfg = *base;
        cfg.reward.energy_per_j = self.energy_weight().at(update, updates);
        cfg
    }
}

/// A whole training run's config: what a preset's recipe fixes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunConfig {
    pub preset: Preset,
    pub model: RobotModel,
    /// The reward's weights at the first update: the energy weight is the
    /// curriculum's start ([`RunConfig::env_config`] keeps them one), and the
    /// others hold.
    pub reward: RewardConfig,
    /// Parallel environments.
    pub envs: usize,
    /// With the same `envs`, the same final weights bit for bit.
    pub seed: u64,
    pub train: TrainConfig,
    /// Train on exact sensors: the preset's releases and servo spread
    /// without its sensor errors and latency (an ablation).
    #[serde(default)]
    pub exact_sensors: bool,
}

impl RunConfig {
    /// Refuse a run no one can mean, naming the flag.
    pub fn validate(&self) -> Result<(), RunConfigError> {
        self.train.ppo.validate()?;
        self.train.curriculum.validate()?;
        check(
            "envs",
            self.envs,
            (1..=MAX_ENVS).contains(&self.envs),
            "in [1, 1024]",
        )?;
        let r = &self.reward;
        check(
            "precise-scale",
            r.precise_scale_deg,
            r.precise_scale_deg > 0.0 && r.precise_scale_deg <= 180.0,
            "in (0, 180] degrees",
        )?;
        check(
            "precise-weight",
            r.precise,
            (0.0..=MAX_WEIGHT).contains(&r.precise),
            "in [0, 1e6]",
        )?;
        check(
            "success-tilt",
            r.success_tilt_deg,
            r.success_tilt_deg > 0.0 && r.success_tilt_deg <= 180.0,
            "in (0, 180] degrees",
        )?;
        check(
            "still-weight",
            r.still,
            (0.0..=MAX_WEIGHT).contains(&r.still),
            "in [0, 1e6]",
        )?;
        self.check_work()?;
        check(
            "precise-tolerance",
            r.precise_tolerance_deg,
            (0.0..=180.0).contains(&r.precise_tolerance_deg),
            "in [0, 180] degrees",
        )?;
        Ok(())
    }

    /// Refuse a run whose flags add up to more work than any run can mean:
    /// the steps of one update, the updates planned, the minibatches a
    /// rollout can make. Each error gives the numbers and the limit.
    pub fn check_work(&self) -> Result<(), WorkError> {
        let ppo = &self.train.ppo;
        let rollout = self.envs.saturating_mul(ppo.num_steps);
        if rollout > MAX_ROLLOUT_STEPS {
            return Err(WorkError(format!(
                "--envs {} × --num-steps {} = {rollout} steps in one update, more than the {MAX_ROLLOUT_STEPS} \
                 a rollout may hold (about 0.5 KB of buffers a step)",
                self.envs, ppo.num_steps
            )));
        }
        let updates = ppo.num_updates(self.envs);
        if updates > MAX_UPDATES {
            return Err(WorkError(format!(
                "--total-steps {} in updates of {rollout} steps (--envs {} × --num-steps {}) is {updates} updates, \
                 more than the {MAX_UPDATES} a run may plan",
                ppo.total_steps, self.envs, ppo.num_steps
            )));
        }
        if rollout < ppo.num_minibatches {
            return Err(WorkError(format!(
                "a rollout of {rollout} steps (--envs {} × --num-steps {}) cannot make --num-minibatches {} minibatches",
                self.envs, ppo.num_steps, ppo.num_minibatches
            )));
        }
        Ok(())
    }

    /// The `paper` preset: the model's exact drop, every default as declared.
    pub fn paper() -> Self {
        RunConfig {
            preset: Preset::Paper,
            model: RobotModel::paper(),
            reward: RewardConfig::default(),
            envs: 2,
            seed: 1,
            train: TrainConfig::default(),
            exact_sensors: false,
        }
    }

    /// The `robust` preset's recipe: the values whose `paper` defaults do not
    /// suit randomised releases (`studies/robust_recipe` has the runs behind each).
    pub fn robust() -> Self {
        let base = RunConfig::paper();
        let mut train = base.train.clone();
        let (ppo, cur) = (&mut train.ppo, &mut train.curriculum);
        // Imitating the oracle's tables (below), the energy's squeeze needs
        // this long to mend the clone.
        ppo.total_steps = 16_000_000;
        // One side of the releases teaches both, by the robot's mirror symmetry.
        ppo.canonical_side = true;
        // Fewer epochs a rollout buy more rollouts in the same time.
        ppo.update_epochs = 5;
        ppo.learning_rate = 1e-3;
        // Keeps the twist means inside the clip, where a change in them shows.
        ppo.bound_coef = 0.01;
        // 64-64 cannot hold one flip for every release.
        ppo.hidden = 128;
        // The robot's policy: its own sensors only.
        ppo.actor_inputs = ActorInputs::Onboard;
        // Minibatches of 1024 split over the two cores.
        ppo.learner_shards = 2;
        // The clone already has a motion: the energy weight starts light and
        // rises once PPO has mended the clone.
        cur.energy_weight_start = 1.0;
        cur.energy_weight_end = 4.0;
        // The per-release oracle's tables, cloned before PPO and kept in its
        // loss at a weight of 5 to the end, so the energy's squeeze keeps the
        // oracle's motions.
        ppo.imitate = Some(Imitation {
            tables: ROBUST_TABLES.into(),
            epochs: 200,
            coef: 5.0,
            coef_end: 5.0,
        });
        // Exploring ±20 % of the servo range (−1: ±37 %): the first rollouts
        // fly near the clone.
        ppo.init_log_std = -1.6;
        RunConfig {
            preset: Preset::Robust,
            // Some credit out to 30° of tilt, where most robust landings
            // start, and a precise term strong enough that a joule does not
            // buy degrees of tilt. No still term: a still robot tilted in
            // roll falls anyway (docs/landing.md, The still touch-down).
            reward: RewardConfig {
                precise: 40.0,
                precise_scale_deg: 10.0,
                still: 0.0,
                ..base.reward
            },
            // Rollouts of 4096 steps: the gradient must average over many releases.
            envs: 16,
            train,
            ..base
        }
    }

    /// The recipe of `preset` on the paper robot.
    pub fn of(preset: Preset) -> Self {
        match preset {
            Preset::Paper => Self::paper(),
            Preset::Robust => Self::robust(),
        }
    }

    /// The recipe of `preset` on `model`. On a robot with a landing gear the
    /// `paper` run's energy weight ends at 5, not 2.5: the gear forgives a
    /// touch-down a little less precise, so a joule can weigh more
    /// (`studies/landing_gear/energy_weight.md`). Rigid legs keep 2.5, which
    /// they need to stand at all.
    pub fn for_robot(preset: Preset, model: RobotModel) -> Self {
        let mut run = Self::of(preset);
        if model.gear.is_some() && preset == Preset::Paper {
            run.train.curriculum.energy_weight_end = GEARED_ENERGY_WEIGHT_END;
        }
        RunConfig { model, ..run }
    }

    /// The reward at the first update: `reward` with the curriculum's
    /// starting energy weight.
    pub fn reward_at_start(&self) -> RewardConfig {
        RewardConfig {
            energy_per_j: self.train.curriculum.energy_weight_start,
            ..self.reward
        }
    }

    /// The environment config of the run's preset at the first update.
    pub fn env_config(&self) -> EnvConfig {
        let mut cfg = EnvConfig {
            reward: self.reward_at_start(),
            ..EnvConfig::for_preset(self.preset, self.model, cat_env::ActionMode::Normalized)
        };
        if self.exact_sensors {
            cfg.randomization = cfg.randomization.without_sensor_errors();
        }
        cfg
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_schedule_moves_linearly_and_holds_after_the_last_update() {
        let s = Schedule {
            start: 2.0,
            end: 0.0,
        };
        assert_eq!(
            [s.at(0, 4), s.at(1, 4), s.at(4, 4), s.at(7, 4)],
            [2.0, 1.5, 0.0, 0.0]
        );
        assert_eq!(Schedule::constant(3.0).at(5, 9), 3.0);
        let held = PpoConfig {
            anneal_lr: false,
            ..PpoConfig::default()
        };
        assert_eq!(held.learning_rate().at(9, 10), held.learning_rate);
    }

    #[test]
    fn the_robust_tables_are_found_or_every_place_looked_in_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a"), dir.path().join("b"));
        let err = find_tables(&[a.clone(), b.clone()]).unwrap_err();
        assert!(
            err.contains(&*a.to_string_lossy())
                && err.contains(&*b.to_string_lossy())
                && err.contains("policies oracle")
                && err.contains("--no-imitate"),
            "{err}"
        );
        std::fs::create_dir(&b).unwrap();
        assert_eq!(find_tables(&[a, b.clone()]).unwrap(), b);
    }

    #[test]
    fn what_the_flags_add_up_to_is_bounded_before_a_run_starts() {
        let run = |f: &dyn Fn(&mut RunConfig)| {
            let mut r = RunConfig::paper();
            f(&mut r);
            r.validate().map_err(|e| e.to_string())
        };
        assert!(run(&|_| {}).is_ok());
        let e = run(&|r| r.train.ppo.total_steps = u64::MAX).unwrap_err();
        assert!(e.contains("--total-steps") && e.contains("1000000"), "{e}");
        let e = run(&|r| {
            r.envs = 1024;
            r.train.ppo.num_steps = 100_000;
            r.train.ppo.total_steps = 1;
        })
        .unwrap_err();
        assert!(e.contains("--envs 1024 × --num-steps 100000"), "{e}");
        let e = run(&|r| r.train.ppo.hidden = 4096).unwrap_err();
        assert!(e.contains("--hidden"), "{e}");
        type Set = fn(&mut RunConfig);
        let cases: [(&str, Set); 6] = [
            ("precise-weight", |r| r.reward.precise = 1e300),
            ("still-weight", |r| r.reward.still = 1e300),
            ("ent-coef", |r| r.train.ppo.ent_coef = 1e300),
            ("bound-coef", |r| r.train.ppo.bound_coef = 1e300),
            ("vf-coef", |r| r.train.ppo.vf_coef = 1e300),
            ("learning-rate", |r| r.train.ppo.learning_rate = f64::NAN),
        ];
        for (flag, set) in cases {
            let e = run(&set).unwrap_err();
            assert!(e.contains(&format!("--{flag}")), "{flag}: {e}");
        }
    }
}
