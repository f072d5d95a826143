//! # cat_train: PPO for the cat robot
//!
//! * [`ppo`]: the whole algorithm, in one file that reads like CleanRL's.
//! * [`nn`]: its network pieces: normalisation, orthogonal init, the MLPs,
//!   Adam, the gradient helpers.
//! * [`demonstrations`]: the flights of open-loop tables, cloned before PPO
//!   and kept in its loss.
//! * [`config`]: the hyperparameters, the curriculum, the presets' recipes.
//! * [`run`]: a training run on disk: logs, checkpoints, resume.
//! * [`report`]: the verdict of a run, with its plots.
//! * [`tensorboard`]: event files TensorBoard reads.

pub mod config;
pub mod demonstrations;
pub mod nn;
pub mod ppo;
pub mod report;
pub mod run;
pub mod tensorboard;
