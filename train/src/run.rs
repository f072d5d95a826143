//! A training run on disk: logs, checkpoints, resume, and the verdict.
//!
//! ```text
//! runs/<name>/
//!   .lock                          held (an OS file lock) by the run using the folder
//!   run.json                       the run's config, so that it can always restart
//!   events.out.tfevents.*          TensorBoard scalars
//!   progress.csv                   one row per update (the learning curve)
//!   checkpoints/update-NNNNNN/     policy.safetensors, optimizer.safetensors, checkpoint.json
//!   checkpoints/latest             the newest checkpoint's folder name
//!   report.md, *.png               the verdict against the paper and the baselines
//! ```
//!
//! A fresh run takes only an empty (or new) folder, so nothing of the user's
//! is overwritten; one folder serves one run at a time (the lock names the
//! holder's pid); and a folder is always resumable: from its latest complete
//! checkpoint, or from the start (`run.json`) if none was completed.

use crate::config::{RunConfig, TrainConfig};
use crate::demonstrations::Demonstrations;
use crate::nn::{Adam, Net, RunningMeanStd};
use crate::ppo::{Trainer, UpdateStats};
use crate::tensorboard::EventWriter;
use anyhow::{Context, Result};
use cat_env::io::write_atomic;
use cat_policies::checkpoint::{
    read_safetensors, resolve_checkpoint, safetensors_bytes, NamedTensors,
};
use cat_policies::LearnedPolicy;
use rand::SeedableRng;
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// The lock file of a run folder.
pub const LOCK_FILE: &str = ".lock";
/// The run's config, written when it starts.
pub const RUN_FILE: &str = "run.json";

/// A run folder held by this process: an exclusive OS lock on its
/// [`LOCK_FILE`], released when the `RunDir` drops or the process dies.
pub struct RunDir {
    pub path: PathBuf,
    _lock: std::fs::File,
}

impl RunDir {
    fn lock(path: &Path) -> Result<std::fs::File> {
        let lock_path = path.join(LOCK_FILE);
        let mut f = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&lock_path)
            .with_context(|| format!("opening {}", lock_path.display()))?;
        match f.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                let holder = std::fs::read_to_string(&lock_path).unwrap_or_default();
                anyhow::bail!(
                    "{} is in use by another train run ({}): wait for it, or use another --out",
                    path.display(),
                    holder.trim()
                );
            }
            Err(std::fs::TryLockError::Error(e)) => {
                return Err(e).with_context(|| format!("locking {}", lock_path.display()))
            }
        }
        f.set_len(0)?;
        write!(f, "pid {}", std::process::id())
            .with_context(|| format!("writing {}", lock_path.display()))?;
        Ok(f)
    }

    /// A new run in `path`, which must be empty or not exist yet; `run` is
    /// recorded in [`RUN_FILE`].
    pub fn create(path: &Path, run: &RunConfig) -> Result<Self> {
        std::fs::create_dir_all(path).with_context(|| format!("creating {}", path.display()))?;
        let lock = Self::lock(path)?;
        let mut held: Vec<String> = std::fs::read_dir(path)
            .with_context(|| format!("reading {}", path.display()))?
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n != LOCK_FILE)
            .collect();
        held.sort();
        if !held.is_empty() {
            anyhow::bail!(
                "{} already holds {}: use --resume {} to continue its run, or another --out",
                path.display(),
                held.join(", "),
                path.display()
            );
        }
        let file = path.join(RUN_FILE);
        // The reward as it is in force at the first update.
        let recorded = RunConfig {
            reward: run.reward_at_start(),
            ..run.clone()
        };
        write_atomic(&file, &serde_json::to_vec_pretty(&recorded)?)
            .with_context(|| format!("writing {}", file.display()))?;
        Ok(RunDir {
            path: path.to_path_buf(),
            _lock: lock,
        })
    }

    /// An existing run folder, to resume.
    pub fn open(path: &Path) -> Result<Self> {
        anyhow::ensure!(path.is_dir(), "{}: no such run folder", path.display());
        Ok(RunDir {
            _lock: Self::lock(path)?,
            path: path.to_path_buf(),
        })
    }
}

/// Logs of a run: TensorBoard events and `progress.csv`.
pub struct RunLog {
    tb: EventWriter,
    csv: std::fs::File,
    dir: PathBuf,
}

/// How many columns `progress.csv` has.
pub const PROGRESS_COLUMNS: usize = 21;

/// The columns of `progress.csv`.
pub const PROGRESS_HEADER: &str = "update,global_step,episodes,episodic_return,episodic_length,flip_deg,tilt_front_deg,tilt_back_deg,energy_j,w1_j,w2_j,w7_j,success_rate,policy_loss,value_loss,entropy,approx_kl,clip_fraction,explained_variance,learning_rate,steps_per_second";

/// Means of the episodes that ended in one update.
#[derive(Debug, Clone, Copy, Default)]
pub struct EpisodeMeans {
    pub count: usize,
    pub ret: f64,
    pub length: f64,
    pub flip: f64,
    pub tilt_front: f64,
    pub tilt_back: f64,
    pub energy: f64,
    pub w1: f64,
    pub w2: f64,
    pub w7: f64,
    pub success: f64,
}

impl EpisodeMeans {
    pub fn of(eps: &[cat_env::EpisodeOutcome]) -> Self {
        let n = eps.len() as f64;
        if eps.is_empty() {
            return EpisodeMeans::default();
        }
        let m = |f: &dyn Fn(&cat_env::EpisodeOutcome) -> f64| eps.iter().map(f).sum::<f64>() / n;
        EpisodeMeans {
            count: eps.len(),
            ret: m(&|e| e.episode_return),
            length: m(&|e| e.length as f64),
            flip: m(&|e| e.flip_deg),
            tilt_front: m(&|e| e.tilt_front_deg),
            tilt_back: m(&|e| e.tilt_back_deg),
            energy: m(&|e| e.energy.total_j()),
            w1: m(&|e| e.energy.w1_j()),
            w2: m(&|e| e.energy.w2_j()),
            w7: m(&|e| e.energy.w7_j()),
            success: m(&|e| if e.success { 1.0 } else { 0.0 }),
        }
    }
}

impl RunLog {
    /// Open the logs of `dir` for a trainer at update `update`: `progress.csv`
    /// keeps its whole rows of earlier updates (a torn last row, or rows past
    /// the checkpoint a resume starts from, are cut) and is appended to.
    pub fn open(dir: &Path, update: u64) -> Result<Self> {
        let tb = EventWriter::new(dir)
            .with_context(|| format!("creating TensorBoard events in {}", dir.display()))?;
        let path = dir.join("progress.csv");
        let old = match std::fs::read_to_string(&path) {
            Ok(text) => text,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
            Err(e) => return Err(e).with_context(|| format!("reading {}", path.display())),
        };
        let mut keep = format!("{PROGRESS_HEADER}\n");
        for line in old.split_inclusive('\n').skip(1) {
            let whole = line.ends_with('\n') && line.split(',').count() == PROGRESS_COLUMNS;
            let row_update = line.split(',').next().and_then(|u| u.parse::<u64>().ok());
            match (whole, row_update) {
                (true, Some(u)) if u <= update => keep.push_str(line),
                _ => break,
            }
        }
        if keep != old {
            write_atomic(&path, keep.as_bytes())
                .with_context(|| format!("writing {}", path.display()))?;
        }
        let csv = std::fs::OpenOptions::new()
            .append(true)
            .open(&path)
            .with_context(|| format!("opening {}", path.display()))?;
        Ok(RunLog {
            tb,
            csv,
            dir: dir.to_path_buf(),
        })
    }

    /// Log one update.
    pub fn update(
        &mut self,
        t: &Trainer,
        e: &EpisodeMeans,
        u: &UpdateStats,
        sps: f64,
    ) -> Result<()> {
        let step = t.global_step;
        let mut scalars = vec![
            ("losses/policy_loss", u.policy_loss),
            ("losses/value_loss", u.value_loss),
            ("losses/entropy", u.entropy),
            ("losses/approx_kl", u.approx_kl),
            ("losses/clipfrac", u.clip_fraction),
            ("losses/explained_variance", u.explained_variance),
            ("charts/learning_rate", u.learning_rate),
            ("charts/energy_weight", u.energy_weight),
            ("charts/SPS", sps),
        ];
        if t.cfg.ppo.imitate.is_some() {
            scalars.push(("losses/imitation_loss", u.imitation_loss));
        }
        if e.count > 0 {
            scalars.extend([
                ("charts/episodic_return", e.ret),
                ("charts/episodic_length", e.length),
                ("charts/flip_deg", e.flip),
                ("charts/tilt_front_deg", e.tilt_front),
                ("charts/tilt_back_deg", e.tilt_back),
                ("charts/energy_j", e.energy),
                ("charts/w1_j", e.w1),
                ("charts/w2_j", e.w2),
                ("charts/w7_j", e.w7),
                ("charts/success_rate", e.success),
            ]);
        }
        for (tag, v) in scalars {
            self.tb
                .scalar(tag, v as f32, step)
                .with_context(|| format!("writing TensorBoard events in {}", self.dir.display()))?;
        }
        self.tb
            .flush()
            .with_context(|| format!("writing TensorBoard events in {}", self.dir.display()))?;
        // One whole row per write, so a kill cannot tear it.
        let row = format!(
            "{},{},{},{:.6},{:.3},{:.4},{:.4},{:.4},{:.5},{:.5},{:.5},{:.5},{:.4},{:.6},{:.6},{:.6},{:.6},{:.5},{:.5},{:.3e},{:.1}\n",
            t.update,
            step,
            e.count,
            e.ret,
            e.length,
            e.flip,
            e.tilt_front,
            e.tilt_back,
            e.energy,
            e.w1,
            e.w2,
            e.w7,
            e.success,
            u.policy_loss,
            u.value_loss,
            u.entropy,
            u.approx_kl,
            u.clip_fraction,
            u.explained_variance,
            u.learning_rate,
            sps
        );
        self.csv
            .write_all(row.as_bytes())
            .with_context(|| format!("appending to {}", self.dir.join("progress.csv").display()))?;
        Ok(())
    }
}

/// The checkpoint folder name of an update.
pub fn checkpoint_name(update: u64) -> String {
    format!("update-{update:06}")
}

/// Save the trainer: policy, optimiser, RNG position; then point `latest` at it.
/// Older checkpoints beyond the newest two are removed.
pub fn save_checkpoint(t: &Trainer, run_dir: &Path) -> Result<PathBuf> {
    let mut policy = t.policy()?;
    let (seed, word_pos) = (t.rng.get_seed(), t.rng.get_word_pos());
    policy.meta.trainer_state["rng_seed_hex"] = seed
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect::<String>()
        .into();
    policy.meta.trainer_state["rng_word_pos"] = word_pos.to_string().into();
    policy.meta.trainer_state["obs_rms"] = serde_json::to_value(&t.obs_rms)?;
    let mut opt: NamedTensors = NamedTensors::new();
    for (i, name) in t.net.names.iter().enumerate() {
        let dims = t.net.vars[i].as_tensor().dims().to_vec();
        for (kind, x) in [("m", &t.adam.m[i]), ("v", &t.adam.v[i])] {
            opt.insert(format!("{kind}.{name}"), (dims.clone(), x.clone()));
        }
    }
    let dir = run_dir.join("checkpoints");
    let name = checkpoint_name(t.update);
    let target = dir.join(&name);
    policy.save(
        &target,
        &[("optimizer.safetensors", safetensors_bytes(&opt)?)],
    )?;
    write_atomic(&dir.join("latest"), name.as_bytes())?;
    let mut old: Vec<PathBuf> = std::fs::read_dir(&dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.is_dir()
                && p.file_name()
                    .is_some_and(|n| n.to_string_lossy().starts_with("update-"))
        })
        .collect();
    old.sort();
    for p in old.iter().rev().skip(2) {
        let _ = std::fs::remove_dir_all(p);
    }
    Ok(target)
}

/// A run folder's trainer, to go on with: from its latest complete
/// checkpoint, or (none was completed: a crash during the first save) from
/// the start of the run its [`RUN_FILE`] records. `total_steps` extends (or
/// shortens) the run. Returns the trainer and whether it restarted.
pub fn resume(dir: &RunDir, threads: usize, total_steps: Option<u64>) -> Result<(Trainer, bool)> {
    let run_file = dir.path.join(RUN_FILE);
    let mut t = match resolve_checkpoint(&dir.path) {
        Ok(ck) => from_checkpoint(&ck, threads)?,
        Err(e) if run_file.is_file() => {
            let text = std::fs::read_to_string(&run_file)
                .with_context(|| format!("reading {}", run_file.display()))?;
            let mut run: RunConfig = serde_json::from_str(&text)
                .with_context(|| format!("{}: not a run config", run_file.display()))?;
            if let Some(n) = total_steps {
                run.train.ppo.total_steps = n;
            }
            eprintln!(
                "{} has no complete checkpoint ({e}): starting its run from the beginning",
                dir.path.display()
            );
            let demos = Demonstrations::of_run(&run)?;
            return Ok((Trainer::new(&run, threads, demos)?, true));
        }
        Err(e) => return Err(e.into()),
    };
    if let Some(n) = total_steps {
        anyhow::ensure!(
            n > t.global_step,
            "--total-steps = {n} must be more than the {} steps already trained",
            t.global_step
        );
        t.cfg.ppo.total_steps = n;
    }
    Ok((t, false))
}

/// Rebuild a trainer from a checkpoint folder, on `threads` env threads.
fn from_checkpoint(ck: &Path, threads: usize) -> Result<Trainer> {
    let policy = LearnedPolicy::load(ck)?;
    let cfg: TrainConfig = serde_json::from_value(policy.meta.hyperparameters.clone())
        .with_context(|| format!("{}: hyperparameters are not this trainer's", ck.display()))?;
    let st = &policy.meta.trainer_state;
    let get = |k: &str| {
        st.get(k)
            .with_context(|| format!("{}: trainer_state has no {k}", ck.display()))
    };
    let seed: u64 = serde_json::from_value(get("seed")?.clone())?;
    let num_envs: usize = serde_json::from_value(get("num_envs")?.clone())?;
    let reward: cat_env::reward::RewardConfig = serde_json::from_value(get("reward")?.clone())?;
    // A checkpoint without the flag trained on the preset's sensors.
    let exact_sensors = match st.get("exact_sensors") {
        Some(v) => serde_json::from_value(v.clone())?,
        None => false,
    };
    let run = RunConfig {
        preset: policy.meta.preset,
        model: policy.meta.model,
        reward,
        envs: num_envs,
        seed,
        train: cfg.clone(),
        exact_sensors,
    };
    let demos = Demonstrations::of_run(&run)?;
    let mut t = Trainer::new(&run, threads, demos)?;
    let tensors = read_safetensors(&ck.join("policy.safetensors"))?;
    t.net = Net::from_tensors(&tensors)?;
    let opt = read_safetensors(&ck.join("optimizer.safetensors"))?;
    let mut adam = Adam::new(&t.net, cfg.ppo.adam_eps);
    for (i, name) in t.net.names.iter().enumerate() {
        for (kind, slot) in [("m", &mut adam.m[i]), ("v", &mut adam.v[i])] {
            let (shape, data) = opt.get(&format!("{kind}.{name}")).with_context(|| {
                format!("{}: optimizer state lacks {kind}.{name}", ck.display())
            })?;
            anyhow::ensure!(
                shape.as_slice() == t.net.vars[i].as_tensor().dims(),
                "{}: optimizer state {kind}.{name} has shape {shape:?}, not the network's",
                ck.display()
            );
            *slot = data.clone();
        }
    }
    adam.step = serde_json::from_value(get("adam_step")?.clone())?;
    t.adam = adam;
    t.obs_rms = serde_json::from_value::<RunningMeanStd>(get("obs_rms")?.clone())?;
    t.ret_rms = serde_json::from_value(get("ret_rms")?.clone())?;
    t.update = policy.meta.update;
    t.global_step = policy.meta.global_step;
    let hex: String = serde_json::from_value(get("rng_seed_hex")?.clone())?;
    let mut seed_bytes = [0u8; 32];
    for (k, b) in seed_bytes.iter_mut().enumerate() {
        *b = u8::from_str_radix(hex.get(2 * k..2 * k + 2).context("rng seed")?, 16)?;
    }
    t.rng = rand_chacha::ChaCha8Rng::from_seed(seed_bytes);
    let pos: String = serde_json::from_value(get("rng_word_pos")?.clone())?;
    t.rng.set_word_pos(pos.parse()?);
    // Fresh episodes from a seed of their own: the envs' mid-episode state is not saved.
    t.envs = cat_env::VecEnv::new(
        t.env_config_now(),
        num_envs,
        threads,
        cat_env::vec_env::derive_seed(seed, t.update),
    )?;
    t.ret_acc = vec![0.0; num_envs];
    Ok(t)
}
