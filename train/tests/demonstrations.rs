//! Demonstrations: the tables' flights, the clone, and DAPG's term in PPO.

use cat_env::{ActionMode, CatEnv, EnvConfig, Preset, ServoTable, ACT_DIM, OBS_RELEASE_SIDE};
use cat_policies::oracle::{kept_paths, KeptTable, OracleRelease};
use cat_train::config::{RunConfig, Schedule};
use cat_train::demonstrations::{fly_tables, CloneConfig, Demonstrations, Targets};
use cat_train::ppo::Trainer;
use std::path::Path;

/// A table with a row every 20 ms for 0.8 s: legs out, both halves twisting.
fn table() -> ServoTable {
    let times: Vec<f64> = (0..40).map(|k| k as f64 * 0.02).collect();
    let rates = (0..40)
        .map(|k| {
            let s = (k as f64 * 0.3).sin();
            [-3.0 * s, 2.0 * s, 6.0 + s, -2.0 * s, 6.0 - s]
        })
        .collect();
    ServoTable::new(times, rates).unwrap()
}

/// A kept release of `table()` for each seed, with the drop height `cfg`'s
/// environment draws for it.
fn kept(cfg: &EnvConfig, seeds: std::ops::Range<u64>) -> Vec<KeptTable> {
    seeds
        .map(|seed| {
            let mut env = CatEnv::new(*cfg).unwrap();
            let h = env.reset(Some(seed)).unwrap().1.release.com_height_m;
            KeptTable {
                row: OracleRelease {
                    release: seed,
                    seed,
                    drop_height_m: h,
                    latency_s: 0.0,
                    tilt_front_deg: 0.0,
                    tilt_back_deg: 0.0,
                    success: true,
                    energy_j: 0.0,
                    policy_energy_j: None,
                    evaluations: 0,
                },
                table: table(),
                path: format!("release-{seed:05}.json").into(),
            }
        })
        .collect()
}

/// The robust recipe's environment.
fn robust_env() -> EnvConfig {
    let mut run = RunConfig::robust();
    run.train.ppo.imitate = None;
    run.env_config()
}

/// The robust recipe, without the repository's tables.
fn robust_trainer(seed: u64) -> Trainer {
    let mut run = RunConfig::robust();
    run.train.ppo.imitate = None;
    run.seed = seed;
    run.envs = 2;
    run.train.ppo.hidden = 32;
    run.train.ppo.num_steps = 64;
    run.train.ppo.total_steps = 4 * 2 * 64;
    Trainer::new(&run, 1, None).unwrap()
}

#[test]
fn a_table_flown_step_by_step_is_its_open_loop_flight() {
    let cfg = EnvConfig::for_preset(
        Preset::Paper,
        cat_env::RobotModel::paper(),
        ActionMode::Normalized,
    );
    let d = fly_tables(&cfg, &kept(&cfg, 0..1)).unwrap();
    let mut env = CatEnv::new(cfg).unwrap();
    env.reset(Some(0)).unwrap();
    env.run_table(&table(), None).unwrap();
    let s = env.flight().summary();
    assert!((d.tilt_deg[0] - s.tilt_front_deg.max(s.tilt_back_deg)).abs() < 1e-6);
    assert!((d.energy_j[0] - s.energy.total_j()).abs() < 1e-9);
    // One step a control period to touch-down, each the row over the limit.
    assert_eq!(d.obs.len(), (s.t_end_s * 50.0).ceil() as usize);
    let limits = cfg.model.servos.rate_limit_rad_s;
    for (k, a) in d.actions.iter().enumerate() {
        let row = table().rates[k];
        for j in 0..ACT_DIM {
            assert_eq!(a[j], (row[j] / limits[j]) as f32);
        }
    }
}

#[test]
fn the_clone_sends_the_commands_on_both_sides_and_a_seed_fixes_it() {
    let env_cfg = robust_env();
    let demos = fly_tables(&env_cfg, &kept(&env_cfg, 0..8)).unwrap();
    let sides: Vec<bool> = demos
        .obs
        .iter()
        .map(|o| o[OBS_RELEASE_SIDE] < 0.0)
        .collect();
    assert!(
        sides.iter().any(|&s| s) && sides.iter().any(|&s| !s),
        "both sides"
    );
    let cfg = CloneConfig {
        epochs: 300,
        minibatch: 64,
        learning_rate: 3e-3,
    };
    let run = || {
        let mut t = robust_trainer(3);
        t.demos = Some(demos.clone());
        let losses = t.clone_actor(&cfg).unwrap();
        (t, losses)
    };
    let (t, losses) = run();
    assert!(
        losses[losses.len() - 1] < 0.05 * losses[0],
        "{} -> {}",
        losses[0],
        losses[losses.len() - 1]
    );
    // In the robot's frame, the mirrored side's actions come back mirrored.
    let policy = t.policy().unwrap();
    for side in [true, false] {
        let (mut err, mut n) = (0.0, 0);
        for ((o, a), _) in demos
            .obs
            .iter()
            .zip(&demos.actions)
            .zip(&sides)
            .filter(|(_, &s)| s == side)
        {
            let m = policy.action_mean(o);
            err += (0..ACT_DIM).map(|j| (m[j] - a[j]).powi(2)).sum::<f32>() / ACT_DIM as f32;
            n += 1;
        }
        assert!(
            err / (n as f32) < 0.01,
            "side {side}: mean squared error {}",
            err / n as f32
        );
    }
    let bits = |t: &Trainer| -> Vec<u32> {
        t.net
            .tensors()
            .unwrap()
            .values()
            .flat_map(|(_, d)| d.iter().map(|x| x.to_bits()).collect::<Vec<_>>())
            .collect()
    };
    assert_eq!(bits(&t), bits(&run().0));
    assert_eq!(t.obs_rms.count as usize, demos.obs.len());
}

/// A tables folder as the oracle writes it, releases 0..n.
fn tables_dir(n: u64) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    for k in kept(&robust_env(), 0..n) {
        let (json, csv) = kept_paths(dir.path(), k.row.release);
        k.table.save(&csv).unwrap();
        std::fs::write(&json, serde_json::to_string(&k.row).unwrap()).unwrap();
    }
    dir
}

/// The robust trainer imitating `dir`'s tables with weight `coef`, cloned.
fn imitating(dir: &Path, coef: f64, threads: usize) -> Trainer {
    let mut run = RunConfig::robust();
    run.envs = 2;
    run.train.ppo.hidden = 32;
    run.train.ppo.num_steps = 64;
    run.train.ppo.total_steps = 4 * 2 * 64;
    run.train.ppo.imitate = Some(cat_train::config::Imitation {
        tables: dir.to_path_buf(),
        epochs: 20,
        coef,
        coef_end: 0.0,
    });
    let demos = Demonstrations::of_run(&run).unwrap();
    let mut t = Trainer::new(&run, threads, demos).unwrap();
    let cfg = CloneConfig {
        epochs: 20,
        ..CloneConfig::default()
    };
    t.clone_actor(&cfg).unwrap();
    t
}

/// The actor's mean squared error on its demonstrations.
fn imitation_error(t: &Trainer) -> f64 {
    let targets = Targets::of(&t.policy().unwrap(), t.demos.as_ref().unwrap());
    let rows: Vec<usize> = (0..targets.rows()).collect();
    targets.loss(&t.net, &rows, 1.0).unwrap().0
}

#[test]
fn the_demonstrations_term_holds_the_actor_to_them_on_any_thread_count() {
    let dir = tables_dir(4);
    let trained = |coef: f64, threads: usize| {
        let mut t = imitating(dir.path(), coef, threads);
        let before = imitation_error(&t);
        while t.update < t.num_updates() {
            let (_, stats) = t.iterate().unwrap();
            assert_eq!(stats.imitation_loss > 0.0, coef > 0.0, "{stats:?}");
        }
        (t, before)
    };
    let (held, before) = trained(50.0, 1);
    let (free, same_start) = trained(0.0, 1);
    assert_eq!(before, same_start, "the same clone");
    let (h, f) = (imitation_error(&held), imitation_error(&free));
    assert!(h < f, "held {h}, free {f}, cloned {before}");
    let bits = |t: &Trainer| -> Vec<u32> {
        let t = t.net.tensors().unwrap();
        t.values()
            .flat_map(|(_, d)| d.iter().map(|x| x.to_bits()).collect::<Vec<_>>())
            .collect()
    };
    assert_eq!(bits(&held), bits(&trained(50.0, 2).0));
}

#[test]
fn the_demonstrations_weight_moves_from_coef_to_coef_end() {
    let im = cat_train::config::Imitation {
        tables: "t".into(),
        epochs: 0,
        coef: 4.0,
        coef_end: 1.0,
    };
    assert_eq!(
        im.weight(),
        Schedule {
            start: 4.0,
            end: 1.0
        }
    );
    let w = im.weight();
    assert_eq!(
        [w.at(0, 4), w.at(2, 4), w.at(4, 4), w.at(9, 4)],
        [4.0, 2.5, 1.0, 1.0]
    );
    // A weight that ends above 0 is still in the last update's loss.
    let dir = tables_dir(2);
    let mut t = imitating(dir.path(), 0.0, 1);
    t.cfg.ppo.imitate.as_mut().unwrap().coef_end = 3.0;
    let mut last = 0.0;
    while t.update < t.num_updates() {
        last = t.iterate().unwrap().1.imitation_loss;
    }
    assert!(last > 0.0, "{last}");
}

#[test]
fn a_resumed_run_imitates_the_same_tables() {
    let dir = tables_dir(3);
    let mut t = imitating(dir.path(), 5.0, 1);
    t.iterate().unwrap();
    let run = tempfile::tempdir().unwrap();
    let run_dir = cat_train::run::RunDir::create(run.path(), &RunConfig::robust()).unwrap();
    cat_train::run::save_checkpoint(&t, &run_dir.path).unwrap();
    drop(run_dir);
    let (r, restarted) =
        cat_train::run::resume(&cat_train::run::RunDir::open(run.path()).unwrap(), 1, None)
            .unwrap();
    assert!(!restarted);
    assert_eq!(r.cfg.ppo.imitate, t.cfg.ppo.imitate);
    let (a, b) = (r.demos.unwrap(), t.demos.unwrap());
    assert_eq!((a.obs, a.actions), (b.obs, b.actions));
}

#[test]
fn a_table_made_for_another_release_is_refused_by_name() {
    let cfg = robust_env();
    let mut kept = kept(&cfg, 5..6);
    kept[0].row.drop_height_m = 9.5;
    let e = format!("{:#}", fly_tables(&cfg, &kept).err().unwrap());
    assert!(e.contains("release-00005.json") && e.contains("9.5"), "{e}");
}
