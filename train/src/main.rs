//! `train`: PPO on the cat robot. `cargo run -p train -- --envs 2` trains on
//! the `paper` preset with the defaults, writes TensorBoard logs and
//! checkpoints under `runs/<timestamp>`, and ends with a verdict (`report.md`).

use anyhow::{Context, Result};
use cat_env::RobotModel;
use cat_train::ppo::{PpoConfig, Trainer};
use cat_train::report::write_report;
use cat_train::run::{resume, save_checkpoint, EpisodeMeans, RunLog};
use clap::Parser;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Parser)]
#[command(name = "train", version, about = "PPO for the free-falling cat robot")]
struct Cli {
    /// Parallel environments (16 with `--preset robust`).
    #[arg(long, default_value_t = 2)]
    envs: usize,
    /// Worker threads for the environments (default: one per core).
    #[arg(long)]
    threads: Option<usize>,
    /// Random seed: with the same --envs, the same final weights bit for bit.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Release preset: `paper` (MODEL.md's exact drop) or `robust` (randomised).
    /// `robust` also changes the defaults of --envs, --total-steps,
    /// --learning-rate, --update-epochs, --energy-weight-end, --bound-coef,
    /// --precise-scale and --hidden to its recipe (flags given on the command
    /// line win).
    #[arg(long, default_value = "paper")]
    preset: String,
    /// Run folder (default: `runs/<timestamp>`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Continue the run in this folder from its latest checkpoint.
    #[arg(long, conflicts_with = "out")]
    resume: Option<PathBuf>,
    /// Save a checkpoint every this many updates (and at the end).
    #[arg(long, default_value_t = 10)]
    checkpoint_every: u64,
    /// Releases of the `robust` preset in the final evaluation.
    #[arg(long, default_value_t = 1000)]
    eval_episodes: usize,
    /// Robot model TOML (default: the paper robot).
    #[arg(long)]
    model: Option<PathBuf>,
    /// No progress bar (for logs).
    #[arg(long)]
    quiet: bool,
    /// Tilt inside which the reward's sharp attitude term is full, degrees.
    #[arg(long, default_value_t = cat_env::reward::RewardConfig::default().precise_tolerance_deg)]
    precise_tolerance: f64,
    /// Tilt scale of the reward's sharp attitude term, degrees.
    #[arg(long, default_value_t = cat_env::reward::RewardConfig::default().precise_scale_deg)]
    precise_scale: f64,
    #[command(flatten)]
    ppo: PpoConfig,
}

/// The `robust` preset's recipe: the flags whose `paper` defaults do not suit
/// randomised releases (README, "Robust releases", has the runs behind each).
/// Each applies only where the command line leaves the flag at its default.
const ROBUST_RECIPE: &[(&str, &str)] = &[
    // Rollouts of 4096 steps: the gradient must average over many releases.
    ("envs", "16"),
    // With 5 epochs, 12M steps take the wall time of 6M with 10, and reached
    // 74.2 % success against 46.6 % (24 observations; 10 epochs at 12M was not tried).
    ("total_steps", "12000000"),
    ("update_epochs", "5"),
    ("learning_rate", "1e-3"),
    // Energy at 2.5/J outweighs 20° to 30° of tilt: cheap but not upright.
    // Starting at 0.25/J lets the policy find the costlier motions that
    // cancel a spin before energy is squeezed out (seed 1: 85.1 % against 60.0 %).
    ("energy_weight_start", "0.25"),
    ("energy_weight_end", "1"),
    // Keeps the twist means inside the clip, where a change in them shows.
    ("bound_coef", "0.01"),
    // Some credit out to 30° of tilt, where most robust landings start.
    ("precise_scale", "10"),
    // 64-64 cannot hold one flip for every release.
    ("hidden", "128"),
];

/// The command line, with the preset's recipe filling the flags it leaves at their defaults.
fn parse_cli() -> Cli {
    use clap::{parser::ValueSource, CommandFactory, FromArgMatches};
    let args: Vec<std::ffi::OsString> = std::env::args_os().collect();
    let matches = Cli::command().get_matches_from(&args);
    let preset = matches.get_one::<String>("preset").map(String::as_str);
    if preset != Some("robust") {
        return Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    }
    let mut args = args;
    for (id, value) in ROBUST_RECIPE {
        if matches.value_source(id) == Some(ValueSource::DefaultValue) {
            args.push(format!("--{}", id.replace('_', "-")).into());
            args.push(value.into());
        }
    }
    Cli::try_parse_from(args).unwrap_or_else(|e| e.exit())
}

fn main() {
    if let Err(e) = run(parse_cli()) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run(cli: Cli) -> Result<()> {
    // candle gets one thread (at PPO sizes more are slower), the envs their own pool.
    std::env::set_var("RAYON_NUM_THREADS", "1");
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build_global();
    let threads = cli.threads.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    let (mut trainer, dir) = match &cli.resume {
        Some(dir) => (resume(dir, threads)?, dir.clone()),
        None => {
            let model = match &cli.model {
                Some(p) => RobotModel::load(p)?,
                None => RobotModel::paper(),
            };
            let dir = cli.out.clone().unwrap_or_else(|| {
                PathBuf::from("runs").join(chrono::Local::now().format("%Y%m%d-%H%M%S").to_string())
            });
            anyhow::ensure!(
                !dir.join("checkpoints").exists(),
                "{} already holds a run: use --resume {} or another --out",
                dir.display(),
                dir.display()
            );
            std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
            let reward = cat_env::reward::RewardConfig {
                precise_tolerance_deg: cli.precise_tolerance,
                precise_scale_deg: cli.precise_scale,
                ..Default::default()
            };
            let trainer = Trainer::with_reward(
                cli.ppo.clone(),
                &cli.preset,
                model,
                reward,
                cli.envs,
                threads,
                cli.seed,
            )?;
            (trainer, dir)
        }
    };
    let total = trainer.num_updates();
    eprintln!(
        "training on `{}` with {} envs, {} updates of {} steps, into {}",
        trainer.preset,
        trainer.envs.num_envs(),
        total,
        trainer.envs.num_envs() * trainer.cfg.num_steps,
        dir.display()
    );
    let mut log = RunLog::open(&dir)?;
    let bar = if cli.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(trainer.cfg.total_steps)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} steps {per_sec} | {msg}")
            .expect("valid template"),
    );
    bar.set_position(trainer.global_step);
    let started = Instant::now();
    let start_step = trainer.global_step;
    while trainer.update < total {
        let t0 = Instant::now();
        let (rollout, upd) = trainer.iterate()?;
        let batch = (trainer.envs.num_envs() * trainer.cfg.num_steps) as f64;
        let sps = batch / t0.elapsed().as_secs_f64();
        let means = EpisodeMeans::of(&rollout.episodes);
        log.update(&trainer, &means, &upd, sps)?;
        bar.set_position(trainer.global_step);
        if means.count > 0 {
            bar.set_message(format!(
                "return {:.2} flip {:.1}° tilt {:.2}°/{:.2}° E {:.3} J success {:.0}%",
                means.ret,
                means.flip,
                means.tilt_front,
                means.tilt_back,
                means.energy,
                100.0 * means.success
            ));
        }
        if trainer.update % cli.checkpoint_every == 0 || trainer.update == total {
            save_checkpoint(&trainer, &dir)?;
        }
    }
    bar.finish_and_clear();
    let wall = started.elapsed().as_secs_f64();
    eprintln!(
        "trained {} steps in {:.1} s ({:.0} steps/s)",
        trainer.global_step - start_step,
        wall,
        (trainer.global_step - start_step) as f64 / wall.max(1e-9)
    );
    drop(log);
    let report = write_report(&trainer.policy()?, &dir, cli.eval_episodes, wall)?;
    println!("{report}");
    Ok(())
}
