//! # cat_train: PPO for the cat robot
//!
//! * [`ppo`]: the whole algorithm and its hyperparameters, in one file.
//! * [`tensorboard`]: event files TensorBoard reads.
//! * [`run`]: a training run: its folder, logs, checkpoints, resume and report.

pub mod ppo;
pub mod report;
pub mod run;
pub mod tensorboard;
