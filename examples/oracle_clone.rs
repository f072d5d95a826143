//! Behaviour cloning of the oracle's tables (`robust_oracle --tables DIR`):
//! the robust recipe's actor learns to send the tables' commands from the
//! robot's own sensors (`cat_train::imitate`), and the result is written as a
//! run folder at update 0: `policies eval --policy OUT` evaluates the clone,
//! and `train --resume OUT` goes on with PPO from it.
//!
//! `cargo run --release --example oracle_clone -- --tables DIR --out OUT [--epochs 200] [--seed 1]`
//! (`--help` for the PPO settings the run folder records)

use cat_train::config::{Imitation, RunConfig};
use cat_train::imitate::{clone_actor, CloneConfig};
use cat_train::ppo::Trainer;
use cat_train::run::{save_checkpoint, RunDir};
use clap::Parser;
use std::path::PathBuf;

#[derive(Parser)]
struct Args {
    /// The oracle's tables.
    #[arg(long)]
    tables: PathBuf,
    /// The run folder to create.
    #[arg(long)]
    out: PathBuf,
    #[arg(long, default_value_t = 200)]
    epochs: usize,
    #[arg(long, default_value_t = 256)]
    minibatch: usize,
    #[arg(long, default_value_t = 1e-3)]
    learning_rate: f64,
    /// The actor's initial log-std for PPO after it (the recipe's: −1).
    #[arg(long, allow_negative_numbers = true)]
    log_std: Option<f64>,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The energy weight of the PPO after it, per J, from start to end (the
    /// recipe's rises from 0.25 to 1).
    #[arg(long)]
    energy_weight: Option<f64>,
    /// Weight of the tables' squared error in PPO's loss after it, falling
    /// linearly to 0 (0: cloning only).
    #[arg(long, default_value_t = 0.0)]
    imitate_coef: f64,
    /// The PPO run's length after it, steps (the recipe's 24M).
    #[arg(long)]
    total_steps: Option<u64>,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let mut run = RunConfig::robust();
    run.seed = args.seed;
    if let Some(l) = args.log_std {
        run.train.ppo.init_log_std = l;
    }
    if let Some(w) = args.energy_weight {
        run.train.curriculum.energy_weight_start = w;
        run.train.curriculum.energy_weight_end = w;
    }
    if let Some(n) = args.total_steps {
        run.train.ppo.total_steps = n;
    }
    run.train.ppo.imitate = Some(Imitation {
        tables: args.tables.clone(),
        epochs: args.epochs,
        coef: args.imitate_coef,
        coef_end: 0.0,
    });
    run.validate()?;
    let dir = RunDir::create(&args.out, &run)?;
    let t0 = std::time::Instant::now();
    let mut trainer = Trainer::new(&run, rayon::current_num_threads())?;
    let demos = trainer
        .demos
        .as_ref()
        .expect("the trainer flies its tables");
    let n = demos.tilt_deg.len() as f64;
    let ok = demos.tilt_deg.iter().filter(|&&t| t <= 10.0).count();
    eprintln!(
        "{} tables flown step by step in {:.1} s: {} steps, success {:.1} %, mean E {:.3} J, worst tilt {:.2}°",
        demos.tilt_deg.len(),
        t0.elapsed().as_secs_f64(),
        demos.obs.len(),
        100.0 * ok as f64 / n,
        demos.energy_j.iter().sum::<f64>() / n,
        demos.tilt_deg.iter().cloned().fold(0.0, f64::max),
    );
    let cfg = CloneConfig {
        epochs: args.epochs,
        minibatch: args.minibatch,
        learning_rate: args.learning_rate,
    };
    let t0 = std::time::Instant::now();
    let losses = clone_actor(&mut trainer, &cfg)?;
    for (e, l) in losses.iter().enumerate() {
        if e % 20 == 0 || e + 1 == losses.len() {
            eprintln!("epoch {e}: mean squared error {l:.6}");
        }
    }
    eprintln!("cloned in {:.1} s", t0.elapsed().as_secs_f64());
    let ck = save_checkpoint(&trainer, &dir.path)?;
    eprintln!("wrote {}", ck.display());
    Ok(())
}
