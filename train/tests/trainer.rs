//! The trainer: bit-for-bit determinism, checkpoints that resume, bad folders refused.

mod common;

use cat_env::Preset;
use cat_policies::LearnedPolicy;
use cat_train::config::{PpoConfig, RunConfig, TrainConfig, GEARED_ENERGY_WEIGHT_END};
use cat_train::ppo::Trainer;
use cat_train::run::{resume, save_checkpoint, RunDir, RUN_FILE};
use std::path::Path;
use std::process::{Command, Stdio};

fn small() -> PpoConfig {
    PpoConfig {
        total_steps: 4 * 2 * 64,
        num_steps: 64,
        num_minibatches: 4,
        update_epochs: 2,
        ..PpoConfig::default()
    }
}

/// A trainer of `ppo` on `preset` with 2 envs, reset from `seed`.
fn trainer(ppo: PpoConfig, preset: Preset, threads: usize, seed: u64) -> Trainer {
    let run = RunConfig {
        preset,
        seed,
        envs: 2,
        train: TrainConfig {
            ppo,
            ..TrainConfig::default()
        },
        ..RunConfig::paper()
    };
    Trainer::new(&run, threads, None).unwrap()
}

fn final_weights(threads: usize) -> Vec<u32> {
    final_weights_of(small(), threads)
}

fn final_weights_of(ppo: PpoConfig, threads: usize) -> Vec<u32> {
    let mut t = trainer(ppo, Preset::Robust, threads, 7);
    while t.update < t.num_updates() {
        t.iterate().unwrap();
    }
    let p = t.policy().unwrap();
    p.tensors()
        .values()
        .flat_map(|(_, d)| d.iter().map(|x| x.to_bits()))
        .collect()
}

#[test]
fn same_seed_and_envs_give_the_same_weights_whatever_the_thread_count() {
    let a = final_weights(1);
    let b = final_weights(2);
    assert_eq!(a, b);
    let fresh = trainer(small(), Preset::Robust, 1, 7);
    let init: Vec<u32> = fresh
        .policy()
        .unwrap()
        .tensors()
        .values()
        .flat_map(|(_, d)| d.iter().map(|x| x.to_bits()))
        .collect();
    assert_ne!(a, init, "training must change the weights");
}

/// Minibatch shards run on the learner's threads; the gradient is their sum
/// in shard order, so the weights do not depend on the thread count, and
/// the shards' sum is the minibatch's gradient up to rounding.
#[test]
fn sharded_minibatches_give_the_same_weights_whatever_the_thread_count() {
    let sharded = |shards: usize, updates: u64| PpoConfig {
        learner_shards: shards,
        actor_inputs: cat_train::config::ActorInputs::Onboard,
        total_steps: updates * 2 * 64,
        ..small()
    };
    // Three shards of a 32-row minibatch: 11, 11 and 10 rows.
    let (a, b) = (
        final_weights_of(sharded(3, 4), 1),
        final_weights_of(sharded(3, 4), 2),
    );
    assert_eq!(a, b);
    let one = final_weights_of(sharded(1, 1), 1);
    let three = final_weights_of(sharded(3, 1), 1);
    assert_ne!(one, three, "a different rounding");
    let worst = one
        .iter()
        .zip(&three)
        .map(|(x, y)| (f32::from_bits(*x) - f32::from_bits(*y)).abs())
        .fold(0f32, f32::max);
    assert!(worst < 1e-5, "one update apart by {worst:e}");
}

#[test]
fn a_checkpoint_resumes_with_its_optimiser_state() {
    let dir = tempfile::tempdir().unwrap();
    let mut t = trainer(small(), Preset::Paper, 1, 3);
    t.iterate().unwrap();
    t.iterate().unwrap();
    save_checkpoint(&t, dir.path()).unwrap();
    // A crash mid-write leaves a temporary folder: it must not be taken for a checkpoint.
    std::fs::create_dir_all(dir.path().join("checkpoints").join(".update-000003.tmp-1")).unwrap();
    let held = RunDir::open(dir.path()).unwrap();
    let (r, restarted) = resume(&held, 1, None).unwrap();
    assert!(!restarted);
    assert_eq!(r.update, 2);
    assert_eq!(r.global_step, t.global_step);
    assert_eq!(r.adam.step, t.adam.step);
    assert_eq!(r.obs_rms, t.obs_rms);
    assert_eq!(r.rng.get_word_pos(), t.rng.get_word_pos());
    assert_eq!(r.adam.m, t.adam.m);
    assert_eq!(r.adam.v, t.adam.v);
    assert!(t.adam.m.iter().flatten().any(|x| *x != 0.0));
    assert_eq!(r.policy().unwrap().tensors(), t.policy().unwrap().tensors());
    // The saved policy is what `policies eval --policy RUN_DIR` loads.
    let loaded = LearnedPolicy::load(dir.path()).unwrap();
    assert_eq!(loaded.tensors(), t.policy().unwrap().tensors());
    // And training goes on from there.
    let mut r = r;
    r.iterate().unwrap();
    assert_eq!(r.update, 3);
}

/// `--critic-hidden`: the critic takes its own width, the actor keeps
/// `--hidden`'s, and the checkpoint says so and resumes.
#[test]
fn a_critic_of_its_own_width_trains_saves_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let ppo = PpoConfig {
        hidden: 6,
        critic_hidden: Some(4),
        ..small()
    };
    let mut t = trainer(ppo, Preset::Robust, 1, 3);
    t.iterate().unwrap();
    save_checkpoint(&t, dir.path()).unwrap();
    let loaded = LearnedPolicy::load(dir.path()).unwrap();
    assert_eq!(loaded.meta.hidden, [6, 6]);
    assert_eq!(loaded.meta.critic_hidden, [4, 4]);
    let shapes = loaded.tensors();
    assert_eq!(shapes["actor.1.weight"].0, [6, 6]);
    assert_eq!(shapes["critic.1.weight"].0, [4, 4]);
    let (mut r, _) = resume(&RunDir::open(dir.path()).unwrap(), 1, None).unwrap();
    assert_eq!(r.policy().unwrap().tensors(), t.policy().unwrap().tensors());
    r.iterate().unwrap();
    assert_eq!(r.policy().unwrap().tensors()["critic.1.weight"].0, [4, 4]);
}

#[test]
fn exact_sensors_train_without_the_sensor_errors_and_resume_so() {
    use cat_env::SensorErrors;
    for exact in [false, true] {
        let dir = tempfile::tempdir().unwrap();
        let run = RunConfig {
            preset: Preset::Robust,
            envs: 2,
            exact_sensors: exact,
            train: TrainConfig {
                ppo: small(),
                ..TrainConfig::default()
            },
            ..RunConfig::paper()
        };
        let mut t = Trainer::new(&run, 1, None).unwrap();
        let want = if exact {
            SensorErrors::NONE
        } else {
            SensorErrors::ROBUST
        };
        assert_eq!(t.env_config_now().randomization.sensors, want);
        t.iterate().unwrap();
        save_checkpoint(&t, dir.path()).unwrap();
        let (r, _) = resume(&RunDir::open(dir.path()).unwrap(), 1, None).unwrap();
        assert_eq!(
            r.env_config_now().randomization.sensors,
            want,
            "exact: {exact}"
        );
        assert_eq!(r.policy().unwrap().tensors(), t.policy().unwrap().tensors());
    }
}

#[test]
fn resuming_from_a_folder_without_a_checkpoint_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let held = RunDir::open(dir.path()).unwrap();
    let err = match resume(&held, 1, None) {
        Err(e) => format!("{e:#}"),
        Ok(_) => panic!("an empty folder resumed"),
    };
    assert!(err.contains("neither a checkpoint"), "{err}");
    std::fs::create_dir_all(dir.path().join("checkpoints")).unwrap();
    std::fs::write(
        dir.path().join("checkpoints").join("latest"),
        "update-000009",
    )
    .unwrap();
    let err = format!("{:#}", resume(&held, 1, None).err().unwrap());
    assert!(err.contains("holds no whole checkpoint"), "{err}");
}

/// The mean action of a fresh trainer's actor, averaged over the states of a
/// rollout, after its head's biases are set to `bias` and it has learned for
/// `updates` updates.
fn mean_action_after(bound_coef: f64, bias: f32, updates: usize) -> Vec<f32> {
    let cfg = PpoConfig {
        bound_coef,
        ..small()
    };
    let mut t = trainer(cfg, Preset::Paper, 1, 11);
    let i = t
        .net
        .names
        .iter()
        .position(|n| n == "actor.2.bias")
        .unwrap();
    let b = candle_core::Tensor::new(&[bias; 5], &candle_core::Device::Cpu).unwrap();
    t.net.vars[i].set(&b).unwrap();
    for _ in 0..updates {
        t.iterate().unwrap();
    }
    let p = t.policy().unwrap();
    let now = t.env_config_now();
    let r = t.collect(&now).unwrap();
    let width = p.actor_in.len();
    let rows = r.actor_obs.len() / width;
    let mut mean = vec![0.0; 5];
    for z in r.actor_obs.chunks_exact(width) {
        for (m, a) in mean.iter_mut().zip(p.actor.forward(z)) {
            *m += a / rows as f32;
        }
    }
    mean
}

#[test]
fn the_bound_loss_brings_a_saturated_mean_back_into_range() {
    // Mean actions of 3, far past the ±1 clip: every sample is the same full
    // rate, so the surrogate alone cannot tell where to move them.
    let free = mean_action_after(0.0, 3.0, 3);
    let bound = mean_action_after(1.0, 3.0, 3);
    for j in 0..5 {
        assert!(
            free[j] > 2.9,
            "servo {j}: {} without the bound loss",
            free[j]
        );
        assert!(
            bound[j] < free[j] - 0.2,
            "servo {j}: {} with the bound loss, {} without",
            bound[j],
            free[j]
        );
    }
}

#[test]
fn the_energy_weight_moves_by_its_schedule_and_the_checkpoint_records_the_weight_in_force() {
    let run = RunConfig {
        seed: 3,
        envs: 2,
        train: TrainConfig {
            ppo: small(),
            curriculum: cat_train::config::Curriculum {
                energy_weight_start: 1.0,
                energy_weight_end: 3.0,
            },
        },
        ..RunConfig::paper()
    };
    let mut t = Trainer::new(&run, 1, None).unwrap();
    let reward_now = |t: &Trainer| t.policy().unwrap().meta.trainer_state["reward"].clone();
    assert_eq!(reward_now(&t)["energy_per_j"], 1.0);
    let mut seen = Vec::new();
    while t.update < t.num_updates() {
        let (_, upd) = t.iterate().unwrap();
        seen.push(upd.energy_weight);
    }
    // 4 updates: 1 + 2 · update / 4 during each rollout, 3 after the last.
    assert_eq!(seen, [1.0, 1.5, 2.0, 2.5]);
    assert_eq!(reward_now(&t)["energy_per_j"], 3.0);
    // The run's file records the weight at the first update, not the
    // reward's own default.
    let dir = tempfile::tempdir().unwrap();
    RunDir::create(dir.path(), &run).unwrap();
    let recorded: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join(RUN_FILE)).unwrap()).unwrap();
    assert_eq!(recorded["reward"]["energy_per_j"], 1.0);
}

#[test]
fn the_robust_preset_brings_its_recipe_and_the_command_line_still_wins() {
    let dir = tempfile::tempdir().unwrap();
    let run_with = |preset: &str, out: &str, extra: &[&str]| {
        let status = std::process::Command::new(env!("CARGO_BIN_EXE_train"))
            .args(["--preset", preset, "--envs", "2", "--total-steps", "256"])
            .args(extra)
            .args([
                "--num-steps",
                "64",
                "--eval-episodes",
                "2",
                "--quiet",
                "--threads",
                "1",
            ])
            .arg("--out")
            .arg(dir.path().join(out))
            .stdout(std::process::Stdio::null())
            .status()
            .unwrap();
        assert!(status.success());
        LearnedPolicy::load(&dir.path().join(out)).unwrap().meta
    };
    let run = |preset: &str, out: &str| run_with(preset, out, &[]);
    let tables = common::tables_dir(dir.path());
    let tables = tables.to_str().unwrap();
    let robust = run_with("robust", "r", &["--imitate", tables]);
    let h = &robust.hyperparameters;
    assert_eq!(robust.hidden, [128, 128]);
    assert_eq!(h["learning_rate"], 1e-3);
    assert_eq!(h["energy_weight_start"], 1.0);
    assert_eq!(h["energy_weight_end"], 4.0);
    assert_eq!(h["init_log_std"], -1.6);
    let recipe = serde_json::json!({"tables": tables, "epochs": 200, "coef": 5.0, "coef_end": 5.0});
    assert_eq!(h["imitate"], recipe);
    assert_eq!(h["bound_coef"], 0.01);
    assert_eq!(h["update_epochs"], 5);
    assert_eq!(h["canonical_side"], true);
    assert!(robust.canonical_side);
    assert_eq!(robust.trainer_state["reward"]["precise_scale_deg"], 10.0);
    assert_eq!(robust.trainer_state["reward"]["still"], 0.0);
    // Given on the command line: kept.
    assert_eq!(h["total_steps"], 256);
    assert_eq!(robust.trainer_state["num_envs"], 2);
    let one_sided = run_with(
        "robust",
        "r1",
        &["--canonical-side", "false", "--no-imitate"],
    );
    assert!(!one_sided.canonical_side);
    assert!(one_sided.hyperparameters.get("imitate").is_none());
    let own = [
        "--imitate",
        tables,
        "--imitate-epochs",
        "3",
        "--imitate-coef",
        "0.5",
        "--imitate-coef-end",
        "0.25",
    ];
    let own = run_with("robust", "r2", &own).hyperparameters;
    let want = serde_json::json!({"tables": tables, "epochs": 3, "coef": 0.5, "coef_end": 0.25});
    assert_eq!(own["imitate"], want);
    // On `paper`, --imitate brings the robust recipe's epochs and weight.
    let paper_tables = common::tables_dir_of(dir.path(), Preset::Paper);
    let paper_tables = paper_tables.to_str().unwrap();
    let recipe =
        serde_json::json!({"tables": paper_tables, "epochs": 200, "coef": 5.0, "coef_end": 5.0});
    assert_eq!(
        run_with("paper", "p1", &["--imitate", paper_tables]).hyperparameters["imitate"],
        recipe
    );
    let paper = run("paper", "p");
    assert_eq!(paper.hidden, [64, 64]);
    assert_eq!(paper.trainer_state["reward"]["still"], 10.0);
    assert_eq!(
        paper.hyperparameters,
        serde_json::to_value(TrainConfig {
            ppo: PpoConfig {
                total_steps: 256,
                num_steps: 64,
                ..PpoConfig::default()
            },
            ..TrainConfig::default()
        })
        .unwrap()
    );
    // On a robot with a landing gear the `paper` recipe's energy weight ends
    // at 5; the command line still wins, in either spelling of `--model`.
    // The `robust` recipe does not move.
    let gear = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/gear.toml");
    let geared = run_with("paper", "g", &["--model", gear]);
    let h = &geared.hyperparameters;
    assert_eq!(h["energy_weight_end"], GEARED_ENERGY_WEIGHT_END);
    assert_eq!(geared.trainer_state["reward"]["still"], 10.0);
    let mut rigid_rest = paper.hyperparameters.clone();
    rigid_rest["energy_weight_end"] = h["energy_weight_end"].clone();
    assert_eq!(
        *h, rigid_rest,
        "of the hyperparameters only the energy weight's end moves"
    );
    let model_eq = format!("--model={gear}");
    let own = run_with(
        "paper",
        "g1",
        &[&model_eq, "--energy-weight-end", "3", "--still-weight", "7"],
    );
    assert_eq!(own.hyperparameters["energy_weight_end"], 3.0);
    assert_eq!(own.trainer_state["reward"]["still"], 7.0);
    let robust_geared = run_with("robust", "rg", &["--model", gear, "--imitate", tables]);
    assert_eq!(robust_geared.hyperparameters["energy_weight_end"], 4.0);
    assert_eq!(robust_geared.trainer_state["reward"]["still"], 0.0);
}

/// The `train` binary on `args`, its exit status and stderr.
fn train(args: &[&str], out: &Path) -> (bool, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_train"))
        .args(["--quiet", "--threads", "1", "--eval-episodes", "2"])
        .args(args)
        .arg(out)
        .stdout(Stdio::null())
        .output()
        .unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

const TINY: [&str; 4] = ["--total-steps", "256", "--num-steps", "64"];

#[test]
fn a_fresh_run_never_takes_a_folder_that_holds_anything() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("report.md"), "the user's").unwrap();
    let (ok, err) = train(&[&TINY[..], &["--out"]].concat(), &out);
    assert!(!ok && err.contains("already holds report.md"), "{err}");
    assert_eq!(
        std::fs::read_to_string(out.join("report.md")).unwrap(),
        "the user's"
    );
    // And a finished run's folder cannot be run into again either.
    let fresh = dir.path().join("fresh");
    assert!(train(&[&TINY[..], &["--out"]].concat(), &fresh).0);
    let (ok, err) = train(&[&TINY[..], &["--out"]].concat(), &fresh);
    assert!(!ok && err.contains("use --resume"), "{err}");
}

#[test]
fn a_second_run_on_a_held_folder_is_told_who_holds_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let mut first = Command::new(env!("CARGO_BIN_EXE_train"))
        .args([
            "--total-steps",
            "100000000",
            "--quiet",
            "--threads",
            "1",
            "--out",
        ])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Wait until the first run holds the folder (its progress begins).
    let t0 = std::time::Instant::now();
    while !out.join("progress.csv").exists() {
        assert!(t0.elapsed().as_secs() < 60, "the first run never started");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let (ok, err) = train(&["--resume"], &out);
    let pid = first.id();
    first.kill().unwrap();
    first.wait().unwrap();
    assert!(!ok, "a second run went on beside the first");
    assert!(
        err.contains("in use by another train run") && err.contains(&format!("pid {pid}")),
        "{err}"
    );
    // Killed, the first run's lock is gone with it.
    assert!(RunDir::open(&out).is_ok());
}

#[test]
fn a_run_killed_before_its_first_checkpoint_restarts_from_the_beginning() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let run = RunConfig {
        train: TrainConfig {
            ppo: PpoConfig {
                total_steps: 256,
                num_steps: 64,
                ..PpoConfig::default()
            },
            ..TrainConfig::default()
        },
        ..RunConfig::paper()
    };
    // What a kill -9 during the first save leaves: the run's config, a torn
    // progress row, a half-written checkpoint folder and no `latest`.
    drop(RunDir::create(&out, &run).unwrap());
    let header = cat_train::run::PROGRESS_HEADER;
    std::fs::write(out.join("progress.csv"), format!("{header}\n1,128,4,-3.2")).unwrap();
    std::fs::create_dir_all(out.join("checkpoints/.update-000001.tmp-99")).unwrap();
    let (ok, err) = train(&["--resume"], &out);
    assert!(ok, "{err}");
    assert!(err.contains("starting its run from the beginning"), "{err}");
    let progress = std::fs::read_to_string(out.join("progress.csv")).unwrap();
    let rows: Vec<&str> = progress.lines().collect();
    assert_eq!(rows[0], header);
    // Whole rows only, one per update, the torn one gone.
    assert_eq!(rows.len(), 1 + 2, "{progress}");
    assert!(rows[1..]
        .iter()
        .all(|r| r.split(',').count() == cat_train::run::PROGRESS_COLUMNS));
    assert!(rows[1].starts_with("1,128,") && rows[2].starts_with("2,256,"));
    assert!(out.join(RUN_FILE).is_file() && LearnedPolicy::load(&out).is_ok());
}

#[test]
fn a_missing_tables_folder_is_refused_by_name_and_leaves_nothing() {
    // Outside the checkout, the recipe finds the checkout's own tables
    // (`config::find_tables` is tested for the folder it cannot find).
    let dir = tempfile::tempdir().unwrap();
    let attempt = |args: &[&str]| {
        let o = Command::new(env!("CARGO_BIN_EXE_train"))
            .current_dir(dir.path())
            .args(TINY)
            .args(["--quiet", "--out", "run"])
            .args(args)
            .stdout(Stdio::null())
            .output()
            .unwrap();
        assert!(!o.status.success(), "{args:?}");
        assert!(!dir.path().join("run").exists(), "{args:?}");
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let err = attempt(&["--preset", "robust", "--imitate", "nowhere"]);
    assert!(err.contains("nowhere is not a folder of tables"), "{err}");
    let err = attempt(&["--imitate-coef", "2"]);
    assert!(err.contains("--imitate-coef needs tables"), "{err}");
    let err = attempt(&["--imitate-coef-end", "2"]);
    assert!(err.contains("--imitate-coef-end needs tables"), "{err}");
    let err = attempt(&[
        "--preset",
        "robust",
        "--no-imitate",
        "--imitate-epochs",
        "9",
    ]);
    assert!(err.contains("cannot be used with"), "{err}");
}

#[test]
fn resume_cuts_progress_back_to_its_checkpoint_and_takes_only_flags_that_can_change() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    assert!(
        train(
            &[&TINY[..], &["--checkpoint-every", "1", "--out"]].concat(),
            &out
        )
        .0
    );
    // Rows past the checkpoint (a crash after logging, before saving) are cut.
    let path = out.join("progress.csv");
    let before = std::fs::read_to_string(&path).unwrap();
    let ghost = before.lines().last().unwrap().replacen("2,", "3,", 1);
    std::fs::write(&path, format!("{before}{ghost}\n")).unwrap();
    for flags in [
        &["--envs", "4"][..],
        &["--preset", "robust"],
        &["--learning-rate", "1e-4"],
        &["--seed", "5"],
    ] {
        let (ok, err) = train(&[flags, &["--resume"]].concat(), &out);
        assert!(
            !ok && err.contains(&flags[0].to_string()) && err.contains("cannot change"),
            "{flags:?}: {err}"
        );
    }
    // --total-steps extends the run.
    let (ok, err) = train(&["--total-steps", "512", "--resume"], &out);
    assert!(ok, "{err}");
    let rows: Vec<u64> = std::fs::read_to_string(&path)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(rows, (1..=4).collect::<Vec<_>>());
    assert_eq!(LearnedPolicy::load(&out).unwrap().meta.global_step, 512);
}
