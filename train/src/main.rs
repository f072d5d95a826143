//! `train`: PPO on the cat robot. `cargo run -p train -- --envs 2` trains on
//! the `paper` preset with the defaults, writes TensorBoard logs and
//! checkpoints under `runs/<timestamp>`, and ends with a verdict (`report.md`).

use anyhow::{Context, Result};
use cat_env::{Preset, RobotModel};
use cat_train::config::{robust_tables, Imitation, RunConfig, TrainConfig};
use cat_train::demonstrations::{CloneConfig, Demonstrations};
use cat_train::ppo::Trainer;
use cat_train::report::write_report;
use cat_train::run::{resume, save_checkpoint, EpisodeMeans, RunDir, RunLog};
use clap::Parser;
use std::path::PathBuf;
use std::time::Instant;

/// mimalloc keeps the learner's freed tensors for the next op; with glibc's
/// allocator candle's half-megabyte buffers go back to the kernel and come
/// back as fresh zeroed pages at every op (studies/robust_recipe). The
/// weights are the same bit for bit with either.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

#[derive(Parser)]
#[command(
    name = "train",
    version,
    about = "PPO for the free-falling cat robot",
    allow_negative_numbers = true
)]
struct Cli {
    /// Parallel environments.
    #[arg(long, default_value_t = 2)]
    envs: usize,
    /// Worker threads for the environments (default: one per core).
    #[arg(long)]
    threads: Option<usize>,
    /// Random seed: with the same --envs, the same final weights bit for bit.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Release preset: the model's exact drop, or randomised releases.
    /// Each brings its recipe (`RunConfig::paper`, `RunConfig::robust`) as
    /// the other flags' defaults (`--preset robust --help` shows them);
    /// `robust` also imitates the oracle's tables (--imitate). Flags given
    /// on the command line win.
    #[arg(long, value_enum, default_value_t = Preset::Paper)]
    preset: Preset,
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
    /// Tilt inside which the reward's precise attitude term is full, degrees.
    #[arg(long, default_value_t = cat_env::reward::RewardConfig::default().precise_tolerance_deg)]
    precise_tolerance: f64,
    /// Tilt scale of the reward's precise attitude term, degrees.
    #[arg(long, default_value_t = cat_env::reward::RewardConfig::default().precise_scale_deg)]
    precise_scale: f64,
    /// Weight of the reward's precise attitude term.
    #[arg(long, default_value_t = cat_env::reward::RewardConfig::default().precise)]
    precise_weight: f64,
    /// Tilt bound of the reward's success bonus, degrees (the success that the
    /// log and the evaluation count stays the model's 10°): a tighter bound
    /// trains a margin.
    #[arg(long, default_value_t = cat_env::reward::RewardConfig::default().success_tilt_deg)]
    success_tilt: f64,
    /// Train without the preset's sensor errors and latency, keeping its
    /// releases and servo spread: an ablation (`eval --exact-sensors` flies
    /// the same).
    #[arg(long)]
    exact_sensors: bool,
    /// Weight of the reward's still term, servos stopped at touch-down (the
    /// `robust` recipe: 0; docs/landing.md says why).
    #[arg(long, default_value_t = cat_env::reward::RewardConfig::default().still)]
    still_weight: f64,
    /// Imitate these open-loop tables (`policies oracle --tables`): clone the
    /// actor from them before PPO, then keep their squared error in PPO's
    /// loss (`cat_train::demonstrations`). The `robust` recipe imitates
    /// `results/robust_oracle_tables`, found under the working folder or
    /// the checkout the binary was built from.
    #[arg(long, conflicts_with = "no_imitate")]
    imitate: Option<PathBuf>,
    /// PPO alone: no tables, even the `robust` recipe's.
    #[arg(long)]
    no_imitate: bool,
    /// Epochs of cloning before the first update (default 200).
    #[arg(long, conflicts_with = "no_imitate")]
    imitate_epochs: Option<usize>,
    /// Weight of the tables' squared error in PPO's loss at the first update,
    /// moving linearly to --imitate-coef-end (0 and 0: cloning only).
    /// Default 5 (docs/imitation.md).
    #[arg(long, conflicts_with = "no_imitate")]
    imitate_coef: Option<f64>,
    /// The tables' weight at the last update (default 0, DAPG's: PPO alone
    /// by the end; the `robust` recipe holds 5).
    #[arg(long, conflicts_with = "no_imitate")]
    imitate_coef_end: Option<f64>,
    #[command(flatten)]
    train: TrainConfig,
}

/// The flags a `--resume` may be given with: the rest are the run's own,
/// recorded in its folder.
const RESUME_FLAGS: [&str; 6] = [
    "resume",
    "total_steps",
    "threads",
    "quiet",
    "checkpoint_every",
    "eval_episodes",
];

/// The most releases of the final evaluation: a million take about a minute.
const MAX_EVAL_EPISODES: usize = 1_000_000;

/// The value of `flag` on the command line (`FLAG X` or `FLAG=X`), read
/// before the parse proper; `None` when it is not there or not UTF-8 (the
/// parse proper then reads it).
fn flag_given<'a>(args: &'a [std::ffi::OsString], flag: &str) -> Option<&'a str> {
    args.iter()
        .enumerate()
        .find_map(|(i, a)| match a.to_str()?.strip_prefix(flag) {
            Some(v) if v.starts_with('=') => Some(&v[1..]),
            Some("") => args.get(i + 1)?.to_str(),
            _ => None,
        })
}

/// The `--preset` given, so that its recipe can give every other flag its
/// default; anything unreadable leaves it to the parse.
fn preset_given(args: &[std::ffi::OsString]) -> Preset {
    use clap::ValueEnum;
    flag_given(args, "--preset")
        .and_then(|v| Preset::from_str(v, false).ok())
        .unwrap_or(Preset::Paper)
}

/// The robot of the `--model` given, so that its recipe
/// (`RunConfig::for_robot`) can give the other flags their defaults; without
/// the flag, or with a file that does not load (the parse proper then says
/// why), the paper robot.
fn model_given(args: &[std::ffi::OsString]) -> RobotModel {
    flag_given(args, "--model")
        .and_then(|p| RobotModel::load(std::path::Path::new(p)).ok())
        .unwrap_or_else(RobotModel::paper)
}

/// Each flag's default from `recipe`: the hyperparameters field by field
/// (clap's ids are the field names), the run's own and the reward's.
fn recipe_defaults(recipe: &RunConfig) -> Vec<(String, String)> {
    let mut defaults = Vec::new();
    if let Ok(serde_json::Value::Object(fields)) = serde_json::to_value(&recipe.train) {
        for (field, value) in fields {
            let text = match value {
                serde_json::Value::Number(n) => n.to_string(),
                serde_json::Value::Bool(b) => b.to_string(),
                serde_json::Value::String(s) => s,
                _ => continue,
            };
            defaults.push((field, text));
        }
    }
    let r = &recipe.reward;
    defaults.extend([
        ("envs".to_string(), recipe.envs.to_string()),
        (
            "precise_tolerance".into(),
            r.precise_tolerance_deg.to_string(),
        ),
        ("precise_scale".into(), r.precise_scale_deg.to_string()),
        ("precise_weight".into(), r.precise.to_string()),
        ("success_tilt".into(), r.success_tilt_deg.to_string()),
        ("still_weight".into(), r.still.to_string()),
    ]);
    defaults
}

/// The command with the defaults of `preset`'s recipe on `model`.
fn command_for(preset: Preset, model: RobotModel) -> clap::Command {
    use clap::CommandFactory;
    let mut cmd = Cli::command();
    for (id, value) in recipe_defaults(&RunConfig::for_robot(preset, model)) {
        cmd = cmd.mut_arg(id, |a| a.default_value(value));
    }
    cmd
}

/// The command line, the run it asks for (the preset's recipe, with every
/// flag given on the command line winning: clap parses each into its typed
/// field, the recipe's value its default), and the `--total-steps` given on
/// the command line, if any (with `--resume`, it extends the run).
fn parse_cli() -> Result<(Cli, RunConfig, Option<u64>)> {
    use clap::{parser::ValueSource, FromArgMatches};
    let args: Vec<std::ffi::OsString> = std::env::args_os().collect();
    let preset = preset_given(&args);
    let model = model_given(&args);
    let cmd = command_for(preset, model);
    let matches = cmd.clone().get_matches_from(&args);
    let cli = Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    let given = |id: &str| matches.value_source(id) == Some(ValueSource::CommandLine);
    if cli.resume.is_some() {
        let mut refused: Vec<String> = cmd
            .get_arguments()
            .map(|a| a.get_id().as_str())
            .filter(|id| given(id) && !RESUME_FLAGS.contains(id))
            .map(|id| format!("--{}", id.replace('_', "-")))
            .collect();
        refused.sort();
        anyhow::ensure!(
            refused.is_empty(),
            "--resume continues the run as its folder records it: {} cannot change (only --total-steps, --threads, --quiet, --checkpoint-every and --eval-episodes can)",
            refused.join(", ")
        );
    }
    anyhow::ensure!(
        cli.checkpoint_every >= 1,
        "--checkpoint-every = 0 must be >= 1 (updates between checkpoints)"
    );
    anyhow::ensure!(
        (1..=MAX_EVAL_EPISODES).contains(&cli.eval_episodes),
        "--eval-episodes = {} must be in [1, {MAX_EVAL_EPISODES}]",
        cli.eval_episodes
    );
    if let Some(t) = cli.threads {
        anyhow::ensure!(
            (1..=256).contains(&t),
            "--threads = {t} must be in [1, 256]"
        );
    }
    let mut run = RunConfig::for_robot(cli.preset, model);
    let recipe_imitates = run.train.ppo.imitate.take();
    run.train = cli.train.clone();
    run.envs = cli.envs;
    run.reward.precise_tolerance_deg = cli.precise_tolerance;
    run.reward.precise_scale_deg = cli.precise_scale;
    run.reward.precise = cli.precise_weight;
    run.reward.success_tilt_deg = cli.success_tilt;
    run.reward.still = cli.still_weight;
    run.train.ppo.imitate = match (&cli.imitate, cli.no_imitate) {
        (_, true) => None,
        // On a preset without tables, the `robust` recipe's epochs and weight.
        (Some(tables), false) => Some(Imitation {
            tables: tables.clone(),
            ..recipe_imitates
                .clone()
                .or(RunConfig::robust().train.ppo.imitate)
                .expect("the robust recipe imitates")
        }),
        (None, false) => match recipe_imitates {
            Some(im) => Some(Imitation {
                tables: robust_tables().map_err(anyhow::Error::msg)?,
                ..im
            }),
            None => None,
        },
    };
    match run.train.ppo.imitate.as_mut() {
        Some(im) => {
            im.epochs = cli.imitate_epochs.unwrap_or(im.epochs);
            im.coef = cli.imitate_coef.unwrap_or(im.coef);
            im.coef_end = cli.imitate_coef_end.unwrap_or(im.coef_end);
            anyhow::ensure!(
                im.tables.is_dir(),
                "--imitate: {} is not a folder of tables",
                im.tables.display(),
            );
        }
        None => {
            for (flag, given) in [
                ("--imitate-epochs", cli.imitate_epochs.is_some()),
                ("--imitate-coef", cli.imitate_coef.is_some()),
                ("--imitate-coef-end", cli.imitate_coef_end.is_some()),
            ] {
                anyhow::ensure!(
                    !given,
                    "{flag} needs tables to imitate: --imitate DIR (the `robust` recipe has its own)"
                );
            }
        }
    }
    run.exact_sensors = cli.exact_sensors;
    run.seed = cli.seed;
    if let Some(p) = &cli.model {
        run.model = RobotModel::load(p).with_context(|| format!("loading {}", p.display()))?;
    }
    run.validate()?;
    let total_steps = given("total_steps").then_some(run.train.ppo.total_steps);
    Ok((cli, run, total_steps))
}

fn main() {
    if let Err(e) = parse_cli().and_then(|(cli, run_cfg, steps)| run(cli, run_cfg, steps)) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run(cli: Cli, run_cfg: RunConfig, given_total_steps: Option<u64>) -> Result<()> {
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
        Some(path) => {
            let dir = RunDir::open(path)?;
            let (trainer, _restarted) = resume(&dir, threads, given_total_steps)?;
            (trainer, dir)
        }
        None => {
            let path = cli.out.clone().unwrap_or_else(|| {
                PathBuf::from("runs").join(chrono::Local::now().format("%Y%m%d-%H%M%S").to_string())
            });
            // The trainer first: a bad --imitate folder leaves no run folder behind.
            let demos = Demonstrations::of_run(&run_cfg)?;
            let mut trainer = Trainer::new(&run_cfg, threads, demos)?;
            let dir = RunDir::create(&path, &run_cfg)?;
            if let Some(im) = &run_cfg.train.ppo.imitate {
                let t0 = Instant::now();
                let cfg = CloneConfig {
                    epochs: im.epochs,
                    ..CloneConfig::default()
                };
                let losses = trainer.clone_actor(&cfg)?;
                let demos = trainer.demos.as_ref().expect("cloned from them");
                let n = demos.tilt_deg.len();
                eprintln!(
                    "cloned the actor from {n} table{} ({} steps) in {:.1} s: mean squared error {:.4}",
                    if n == 1 { "" } else { "s" },
                    demos.obs.len(),
                    t0.elapsed().as_secs_f64(),
                    losses.last().copied().unwrap_or(f64::NAN)
                );
            }
            (trainer, dir)
        }
    };
    let fresh = cli.resume.is_none();
    let result = train_and_report(&cli, &mut trainer, &dir);
    if let Err(e) = result {
        // A fresh run that failed before its first checkpoint leaves nothing
        // to resume: its folder (created empty) goes, and the error says so.
        if fresh && cat_policies::checkpoint::resolve_checkpoint(&dir.path).is_err() {
            let path = dir.path.clone();
            drop(dir);
            if std::fs::remove_dir_all(&path).is_ok() {
                return Err(e.context(format!(
                    "{} held no checkpoint yet and was removed",
                    path.display()
                )));
            }
        }
        return Err(e);
    }
    Ok(())
}

/// The training loop to the last update, then the final evaluation and report.
fn train_and_report(cli: &Cli, trainer: &mut Trainer, dir: &RunDir) -> Result<()> {
    let total = trainer.num_updates();
    eprintln!(
        "training on `{}` with {} envs, {} updates of {} steps, into {}",
        trainer.preset,
        trainer.envs.num_envs(),
        total,
        trainer.envs.num_envs() * trainer.cfg.ppo.num_steps,
        dir.path.display()
    );
    let mut log = RunLog::open(&dir.path, trainer.update)?;
    let bar = if cli.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(trainer.cfg.ppo.total_steps)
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
        let batch = (trainer.envs.num_envs() * trainer.cfg.ppo.num_steps) as f64;
        let sps = batch / t0.elapsed().as_secs_f64();
        let means = EpisodeMeans::of(&rollout);
        log.update(trainer, &means, &upd, sps)?;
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
        if trainer.update.is_multiple_of(cli.checkpoint_every) || trainer.update == total {
            save_checkpoint(trainer, &dir.path)?;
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
    // The report's releases and landings on every thread, as in training.
    let policy = trainer.policy()?;
    let report = trainer
        .learner
        .install(|| write_report(&policy, &dir.path, cli.eval_episodes, wall))?;
    println!("{report}");
    Ok(())
}
