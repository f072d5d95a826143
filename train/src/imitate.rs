//! Behaviour cloning: the actor learns to send the commands of open-loop
//! tables from what the robot senses along their flights, before PPO.
//!
//! The tables are the per-release oracle's (`examples/robust_oracle.rs
//! --tables DIR`): one per release, found by CMA-ES with the release known,
//! each the commands to send every control period. [`fly_tables`] flies each
//! one step by step in its release's environment, so the actor's inputs are
//! the sensors' readings, with their errors and the latency, as a policy
//! meets them. The target of a step is the table's command over the
//! release's rate limit (the actor's normalised action), in the canonical
//! frame when the policy flies one side. [`clone_actor`] fits the actor's
//! mean to it by least squares; the critic and the log-std are left as they
//! are. Minibatches are shuffled with the trainer's RNG, so a seed gives the
//! same weights.

use crate::nn::{Adam, Net};
use crate::ppo::{gradients, shuffle, Trainer};
use anyhow::{Context, Result};
use candle_core::{Device, Tensor};
use cat_env::{ActionMode, CatEnv, EnvConfig, ServoTable, ACT_DIM, OBS_DIM};
use cat_policies::LearnedPolicy;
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

/// A release's table as the oracle keeps it: `release-IIIII.csv`, with its
/// reset seed in `release-IIIII.json`.
pub struct KeptTable {
    pub release: u64,
    pub seed: u64,
    pub table: ServoTable,
    /// The release's drop height as the oracle drew it, m, when its JSON
    /// says: [`fly_tables`] checks that its own release is the same one.
    pub drop_height_m: Option<f64>,
    /// The JSON, for errors.
    pub path: std::path::PathBuf,
}

/// What [`load_tables`] reads of a release's JSON; the oracle writes more
/// (its figures), which are left alone.
#[derive(serde::Deserialize)]
struct KeptRelease {
    seed: u64,
    drop_height_m: Option<f64>,
}

/// Every table in `dir` that has its JSON (a release the oracle finished), in
/// release order.
pub fn load_tables(dir: &Path) -> Result<Vec<KeptTable>> {
    let mut kept = Vec::new();
    let entries = std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))?;
    for entry in entries {
        let path = entry?.path();
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned());
        let Some(index) = name
            .as_deref()
            .and_then(|n| n.strip_prefix("release-"))
            .and_then(|n| n.strip_suffix(".json"))
        else {
            continue;
        };
        let release: u64 = index
            .parse()
            .with_context(|| format!("{}: not a release number", path.display()))?;
        let row: KeptRelease = serde_json::from_str(&std::fs::read_to_string(&path)?)
            .with_context(|| format!("reading {}", path.display()))?;
        let table = ServoTable::load(&path.with_extension("csv"))?;
        kept.push(KeptTable {
            release,
            seed: row.seed,
            table,
            drop_height_m: row.drop_height_m,
            path,
        });
    }
    kept.sort_by_key(|k| k.release);
    anyhow::ensure!(
        !kept.is_empty(),
        "{}: no release-*.json tables",
        dir.display()
    );
    Ok(kept)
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
            let (mut obs, info) = env.reset(Some(k.seed))?;
            if let Some(h) = k.drop_height_m {
                anyhow::ensure!(
                    (h - info.release.com_height_m).abs() <= 1e-9,
                    "{}: its release dropped from {h} m, this environment's from {} m: \
                     the tables were made for other releases",
                    k.path.display(),
                    info.release.com_height_m
                );
            }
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
            .iter()
            .flat_map(|o| policy.actor_input(o))
            .collect();
        let y = demos
            .obs
            .iter()
            .zip(&demos.actions)
            .flat_map(|(o, a)| {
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

/// Fit the trainer's actor to its demonstrations ([`Trainer::demos`]): its
/// observation normalisation first (from the demonstrations, in the
/// networks' frame), then Adam on the mean squared error of the actor's
/// mean. Returns each epoch's mean loss. The trainer's own Adam moments are
/// left fresh for PPO.
pub fn clone_actor(t: &mut Trainer, cfg: &CloneConfig) -> Result<Vec<f64>> {
    let demos = t
        .demos
        .take()
        .context("the trainer has no demonstrations to clone")?;
    let losses = fit(t, &demos, cfg);
    t.demos = Some(demos);
    losses
}

fn fit(t: &mut Trainer, demos: &Demonstrations, cfg: &CloneConfig) -> Result<Vec<f64>> {
    anyhow::ensure!(!demos.obs.is_empty(), "no demonstrations to clone");
    anyhow::ensure!(cfg.minibatch >= 1, "a minibatch of 0 rows");
    let flat: Vec<f32> = {
        let policy = t.policy()?;
        demos
            .obs
            .iter()
            .flat_map(|o| policy.canonical(o).0)
            .collect()
    };
    t.obs_rms.update(&flat);
    let targets = Targets::of(&t.policy()?, demos);
    let rows = targets.rows();
    let mut adam = Adam::new(&t.net, t.cfg.ppo.adam_eps);
    let mut idx: Vec<usize> = (0..rows).collect();
    let mut losses = Vec::with_capacity(cfg.epochs);
    for _ in 0..cfg.epochs {
        shuffle(&mut idx, &mut t.rng);
        let (mut sum, mut n) = (0.0, 0usize);
        for chunk in idx.chunks(cfg.minibatch) {
            let (loss, grads) = targets.loss(&t.net, chunk, 1.0)?;
            sum += loss * chunk.len() as f64;
            n += chunk.len();
            adam.step(&t.net, &grads, cfg.learning_rate)?;
        }
        losses.push(sum / n as f64);
    }
    Ok(losses)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::RunConfig;
    use cat_env::{Preset, Randomization, OBS_RELEASE_SIDE};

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

    fn kept(seeds: std::ops::Range<u64>) -> Vec<KeptTable> {
        seeds
            .map(|seed| KeptTable {
                release: seed,
                seed,
                table: table(),
                drop_height_m: None,
                path: format!("release-{seed:05}.json").into(),
            })
            .collect()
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
        Trainer::new(&run, 1).unwrap()
    }

    #[test]
    fn a_table_flown_step_by_step_is_its_open_loop_flight() {
        let cfg = EnvConfig::for_preset(
            Preset::Paper,
            cat_env::RobotModel::paper(),
            ActionMode::Normalized,
        );
        let d = fly_tables(&cfg, &kept(0..1)).unwrap();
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
        let env_cfg = EnvConfig {
            randomization: Randomization::ROBUST,
            ..robust_trainer(1).env_cfg
        };
        let demos = fly_tables(&env_cfg, &kept(0..8)).unwrap();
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
            let losses = clone_actor(&mut t, &cfg).unwrap();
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
        for k in kept(0..n) {
            let path = dir.path().join(format!("release-{:05}.json", k.release));
            k.table.save(&path.with_extension("csv")).unwrap();
            std::fs::write(&path, format!("{{\"seed\": {}}}", k.seed)).unwrap();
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
        run.train.ppo.imitate = Some(crate::config::Imitation {
            tables: dir.to_path_buf(),
            epochs: 20,
            coef,
            coef_end: 0.0,
        });
        let mut t = Trainer::new(&run, threads).unwrap();
        let cfg = CloneConfig {
            epochs: 20,
            ..CloneConfig::default()
        };
        clone_actor(&mut t, &cfg).unwrap();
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
        let im = crate::config::Imitation {
            tables: "t".into(),
            epochs: 0,
            coef: 4.0,
            coef_end: 1.0,
        };
        assert_eq!(
            [im.coef_at(1.0), im.coef_at(0.5), im.coef_at(0.0)],
            [4.0, 2.5, 1.0]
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
        let run_dir = crate::run::RunDir::create(run.path(), &RunConfig::robust()).unwrap();
        crate::run::save_checkpoint(&t, &run_dir.path).unwrap();
        drop(run_dir);
        let (r, restarted) =
            crate::run::resume(&crate::run::RunDir::open(run.path()).unwrap(), 1, None).unwrap();
        assert!(!restarted);
        assert_eq!(r.cfg.ppo.imitate, t.cfg.ppo.imitate);
        let (a, b) = (r.demos.unwrap(), t.demos.unwrap());
        assert_eq!((a.obs, a.actions), (b.obs, b.actions));
    }

    #[test]
    fn kept_tables_load_in_release_order_and_a_bad_one_is_named() {
        let dir = tempfile::tempdir().unwrap();
        for (release, seed) in [(12u64, 5u64), (3, 9)] {
            let path = dir.path().join(format!("release-{release:05}.json"));
            table().save(&path.with_extension("csv")).unwrap();
            std::fs::write(
                &path,
                format!("{{\"release\": {release}, \"seed\": {seed}}}"),
            )
            .unwrap();
        }
        // A table whose search had not finished: no JSON, so not kept.
        table().save(&dir.path().join("release-00007.csv")).unwrap();
        let kept = load_tables(dir.path()).unwrap();
        let got: Vec<(u64, u64)> = kept.iter().map(|k| (k.release, k.seed)).collect();
        assert_eq!(got, [(3, 9), (12, 5)]);
        assert_eq!(kept[0].table, table());
        std::fs::write(dir.path().join("release-00004.json"), "{\"release\": 4}").unwrap();
        let e = format!("{:#}", load_tables(dir.path()).err().unwrap());
        assert!(
            e.contains("release-00004.json") && e.contains("seed"),
            "{e}"
        );
        // A drop height that is not a number is refused, not read as absent.
        std::fs::write(
            dir.path().join("release-00004.json"),
            "{\"seed\": 4, \"drop_height_m\": \"high\"}",
        )
        .unwrap();
        let e = format!("{:#}", load_tables(dir.path()).err().unwrap());
        assert!(
            e.contains("release-00004.json") && e.contains("invalid type"),
            "{e}"
        );
        let empty = tempfile::tempdir().unwrap();
        assert!(load_tables(empty.path()).is_err());
        // A table of another release than the environment draws is refused.
        let other = tempfile::tempdir().unwrap();
        let path = other.path().join("release-00000.json");
        table().save(&path.with_extension("csv")).unwrap();
        std::fs::write(&path, "{\"seed\": 5, \"drop_height_m\": 9.5}").unwrap();
        let cfg = EnvConfig {
            randomization: Randomization::ROBUST,
            ..EnvConfig::default()
        };
        let e = format!(
            "{:#}",
            fly_tables(&cfg, &load_tables(other.path()).unwrap())
                .err()
                .unwrap()
        );
        assert!(e.contains("release-00000.json") && e.contains("9.5"), "{e}");
        // With its own drop height it flies.
        let mut env = CatEnv::new(cfg).unwrap();
        let h = env.reset(Some(5)).unwrap().1.release.com_height_m;
        std::fs::write(&path, format!("{{\"seed\": 5, \"drop_height_m\": {h}}}")).unwrap();
        assert!(fly_tables(&cfg, &load_tables(other.path()).unwrap()).is_ok());
    }
}
