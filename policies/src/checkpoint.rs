//! The checkpoint: the folder that [`LearnedPolicy::save`](crate::LearnedPolicy::save)
//! writes (the trainer's) and [`LearnedPolicy::load`](crate::LearnedPolicy::load) reads.
//!
//! A checkpoint is a folder holding
//! * `policy.safetensors`: f32 tensors `actor.{k}.weight` (out × in),
//!   `actor.{k}.bias`, `actor.log_std`, `critic.{k}.weight`, `critic.{k}.bias`;
//! * `checkpoint.json`: [`CheckpointMeta`] (format tag, network shape,
//!   observation normalisation, environment preset, robot model, hyperparameters);
//! * optionally `optimizer.safetensors` (the trainer's Adam state, opaque here).
//!
//! A run folder keeps its checkpoints under `checkpoints/update-NNNNNN/`, each
//! written whole under a temporary name and renamed into place; the file
//! `checkpoints/latest` names the newest. A killed run leaves the last one whole.

use cat_env::RobotModel;
use cat_env::{ACT_DIM, OBS_DIM, OBS_NAMES, OBS_RELEASE_SIDE};
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// f32 tensors by name: (shape, row-major data).
pub type NamedTensors = BTreeMap<String, (Vec<usize>, Vec<f32>)>;

/// The format tag of checkpoints this code reads and writes.
pub const CHECKPOINT_FORMAT: &str = "catrobot-ppo-v1";

/// Why a checkpoint was refused.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("{path}: {message}")]
    Io { path: String, message: String },
    #[error("{path}: not a catrobot checkpoint: {message}")]
    Foreign { path: String, message: String },
    #[error("{path}: corrupt checkpoint: {message}")]
    Corrupt { path: String, message: String },
}

/// The JSON half of a checkpoint.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CheckpointMeta {
    /// Always [`CHECKPOINT_FORMAT`].
    pub format: String,
    /// Length of `obs_names` (and of `obs_mean`, `obs_var`).
    pub obs_dim: usize,
    /// The observation elements the normalisation covers, as
    /// [`cat_env::OBS_NAMES`] spells them, tag included. Empty in checkpoints
    /// written before it: the first `obs_dim` of today's names.
    #[serde(default)]
    pub obs_names: Vec<String>,
    /// The actor's inputs by name, in order: what the robot must feed it.
    /// Empty: every one of `obs_names`.
    #[serde(default)]
    pub actor_inputs: Vec<String>,
    /// The critic's inputs by name (training only; it may read privileged
    /// state). Empty: every one of `obs_names`.
    #[serde(default)]
    pub critic_inputs: Vec<String>,
    /// Fly every release as one of side +1: on a release of side −1
    /// (`cat_env::OBS_RELEASE_SIDE`) both networks read the mirrored
    /// observation (`cat_env::MIRROR_OBS_SIGN`) and the actions are mirrored
    /// back (`cat_env::MIRROR_ACT_SIGN`), an exact symmetry of the robot.
    /// False in checkpoints written before it.
    #[serde(default)]
    pub canonical_side: bool,
    pub act_dim: usize,
    /// Hidden layer widths of the actor, and of the critic unless `critic_hidden`.
    pub hidden: Vec<usize>,
    /// Hidden layer widths of the critic, when not `hidden`'s. Empty: `hidden`
    /// (written only when they differ, so older checkpoints read the same).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub critic_hidden: Vec<usize>,
    /// Hidden activation: always "tanh".
    pub activation: String,
    /// Running observation mean and variance, and how many samples made them.
    pub obs_mean: Vec<f64>,
    pub obs_var: Vec<f64>,
    pub obs_count: f64,
    /// Normalised observations are clipped to ± this.
    pub obs_clip: f64,
    /// Environment preset the policy was trained on (`paper` or `robust`).
    pub preset: cat_env::Preset,
    pub model: RobotModel,
    pub control_hz: f64,
    pub max_time_s: f64,
    /// The trainer's hyperparameters, as it wrote them.
    pub hyperparameters: serde_json::Value,
    pub update: u64,
    pub global_step: u64,
    /// Anything else the trainer needs to resume (opaque here).
    pub trainer_state: serde_json::Value,
}

/// One input of a network: which observation element, and its normalisation.
#[derive(Debug, Clone, PartialEq)]
pub struct Input {
    /// Index into [`cat_env::OBS_NAMES`].
    pub obs_index: usize,
    pub mean: f64,
    pub var: f64,
}

fn io_err(path: &Path, e: impl std::fmt::Display) -> CheckpointError {
    CheckpointError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

impl CheckpointMeta {
    /// Why these fields cannot describe a policy this code can run, naming
    /// the field: every field is either used or refused, never ignored.
    pub fn check(&self) -> Result<(), String> {
        let field = |name: &str, why: String| Err(format!("{name}: {why}"));
        if self.format != CHECKPOINT_FORMAT {
            return field(
                "format",
                format!("`{}` is not `{CHECKPOINT_FORMAT}`", self.format),
            );
        }
        if self.obs_dim > OBS_DIM || self.act_dim != ACT_DIM {
            return field(
                "obs_dim, act_dim",
                format!(
                    "{} and {} do not fit this environment's {OBS_DIM} and {ACT_DIM}",
                    self.obs_dim, self.act_dim
                ),
            );
        }
        if self.activation != "tanh" {
            return field(
                "activation",
                format!("`{}`: only tanh is implemented", self.activation),
            );
        }
        if self.hidden.is_empty() || self.hidden.iter().any(|h| !(1..=4096).contains(h)) {
            return field(
                "hidden",
                format!("{:?}: each width must be in [1, 4096]", self.hidden),
            );
        }
        if self.critic_hidden.iter().any(|h| !(1..=4096).contains(h)) {
            return field(
                "critic_hidden",
                format!("{:?}: each width must be in [1, 4096]", self.critic_hidden),
            );
        }
        if !(self.obs_clip > 0.0 && self.obs_clip.is_finite()) {
            return field(
                "obs_clip",
                format!("{} must be > 0 and finite", self.obs_clip),
            );
        }
        // Normalisation statistics of real observations: radians, metres and
        // seconds, never near 1e6, with a positive, finite variance.
        let n = self.obs_dim;
        self.inputs()?;
        if self.obs_mean.len() != n || self.obs_var.len() != n {
            return field("obs_mean, obs_var", format!("must have {n} elements each"));
        }
        let plausible = |m: &f64| m.is_finite() && m.abs() < 1e6;
        if let Some(i) = self.obs_mean.iter().position(|m| !plausible(m)) {
            let v = self.obs_mean[i];
            return field(
                &format!("obs_mean[{i}]"),
                format!("{v:e} must be finite and below 1e6 in size"),
            );
        }
        if let Some(i) = self.obs_var.iter().position(|v| !(*v >= 0.0 && *v < 1e12)) {
            let v = self.obs_var[i];
            return field(
                &format!("obs_var[{i}]"),
                format!("{v:e} must be in [0, 1e12)"),
            );
        }
        if !(self.control_hz >= 1.0 && self.control_hz <= 10_000.0) {
            return field(
                "control_hz",
                format!("{} must be in [1, 10000]", self.control_hz),
            );
        }
        if !(self.max_time_s > 0.0 && self.max_time_s <= 60.0) {
            return field(
                "max_time_s",
                format!("{} must be in (0, 60]", self.max_time_s),
            );
        }
        self.model
            .validate()
            .or_else(|e| field("model", e.to_string()))
    }

    /// The observation names the normalisation covers (see `obs_names`).
    pub fn obs_names(&self) -> Vec<String> {
        match self.obs_names.is_empty() {
            true => OBS_NAMES
                .iter()
                .take(self.obs_dim)
                .map(|n| n.to_string())
                .collect(),
            false => self.obs_names.clone(),
        }
    }

    /// The actor's inputs by name (see `actor_inputs`).
    pub fn actor_input_names(&self) -> Vec<String> {
        match self.actor_inputs.is_empty() {
            true => self.obs_names(),
            false => self.actor_inputs.clone(),
        }
    }

    /// What the robot hands the actor, by name: its inputs, then, for a
    /// canonical policy, the release side that decides the mirroring.
    pub fn firmware_input_names(&self) -> Vec<String> {
        let mut names = self.actor_input_names();
        if self.canonical_side {
            names.push(OBS_NAMES[OBS_RELEASE_SIDE].to_string());
        }
        names
    }

    /// The critic's hidden layer widths (see `critic_hidden`).
    pub fn critic_widths(&self) -> &[usize] {
        match self.critic_hidden.is_empty() {
            true => &self.hidden,
            false => &self.critic_hidden,
        }
    }

    /// The critic's inputs by name (see `critic_inputs`).
    pub fn critic_input_names(&self) -> Vec<String> {
        match self.critic_inputs.is_empty() {
            true => self.obs_names(),
            false => self.critic_inputs.clone(),
        }
    }

    /// The actor's and critic's inputs, resolved against today's
    /// observation; a name it does not have is refused by field.
    pub fn inputs(&self) -> Result<(Vec<Input>, Vec<Input>), String> {
        let names = self.obs_names();
        if names.len() != self.obs_dim {
            return Err(format!(
                "obs_names: {} names for obs_dim {}",
                names.len(),
                self.obs_dim
            ));
        }
        if self.obs_mean.len() != names.len() || self.obs_var.len() != names.len() {
            return Err(format!(
                "obs_mean, obs_var: must have {} elements each",
                names.len()
            ));
        }
        let resolve = |field: &str, wanted: Vec<String>| -> Result<Vec<Input>, String> {
            if wanted.is_empty() {
                return Err(format!("{field}: no inputs"));
            }
            if let Some((k, w)) = wanted
                .iter()
                .enumerate()
                .find(|(k, w)| wanted[..*k].contains(w))
            {
                return Err(format!("{field}: `{w}` is named twice (at {k} and before)"));
            }
            wanted
                .iter()
                .map(|w| {
                    let k = names
                        .iter()
                        .position(|n| n == w)
                        .ok_or_else(|| format!("{field}: `{w}` is not one of obs_names"))?;
                    let obs_index = OBS_NAMES.iter().position(|n| n == w).ok_or_else(|| {
                        format!("{field}: `{w}` is not an observation of this environment")
                    })?;
                    Ok(Input {
                        obs_index,
                        mean: self.obs_mean[k],
                        var: self.obs_var[k],
                    })
                })
                .collect()
        };
        Ok((
            resolve("actor_inputs", self.actor_input_names())?,
            resolve("critic_inputs", self.critic_input_names())?,
        ))
    }

    /// Read `checkpoint.json`: a file of another format is refused as
    /// foreign, one of this format whose fields do not parse as corrupt.
    pub fn load(meta_path: &Path) -> Result<Self, CheckpointError> {
        let text = std::fs::read_to_string(meta_path).map_err(|e| io_err(meta_path, e))?;
        let value: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| CheckpointError::Corrupt {
                path: meta_path.display().to_string(),
                message: e.to_string(),
            })?;
        if value.get("format").and_then(|f| f.as_str()) != Some(CHECKPOINT_FORMAT) {
            return Err(CheckpointError::Foreign {
                path: meta_path.display().to_string(),
                message: format!(
                    "format is {:?}, expected {CHECKPOINT_FORMAT:?}",
                    value.get("format")
                ),
            });
        }
        let meta: CheckpointMeta =
            serde_json::from_value(value).map_err(|e| CheckpointError::Corrupt {
                path: meta_path.display().to_string(),
                message: e.to_string(),
            })?;
        if meta.act_dim != ACT_DIM || meta.obs_dim > OBS_DIM {
            return Err(CheckpointError::Foreign {
                path: meta_path.display().to_string(),
                message: format!(
                    "observation/action sizes {}/{} do not fit this environment's {OBS_DIM}/{ACT_DIM}",
                    meta.obs_dim, meta.act_dim
                ),
            });
        }
        Ok(meta)
    }
}

/// Read every f32 tensor of a safetensors file.
pub fn read_safetensors(path: &Path) -> Result<NamedTensors, CheckpointError> {
    let bytes = std::fs::read(path).map_err(|e| io_err(path, e))?;
    let st = SafeTensors::deserialize(&bytes).map_err(|e| CheckpointError::Corrupt {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    let mut out = BTreeMap::new();
    for name in st.names() {
        let t = st.tensor(name).map_err(|e| CheckpointError::Corrupt {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        if t.dtype() != Dtype::F32 {
            return Err(CheckpointError::Corrupt {
                path: path.display().to_string(),
                message: format!("{name} is {:?}, expected F32", t.dtype()),
            });
        }
        let data = t
            .data()
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        out.insert(name.to_string(), (t.shape().to_vec(), data));
    }
    Ok(out)
}

/// Serialise named f32 tensors as safetensors bytes.
pub fn safetensors_bytes(tensors: &NamedTensors) -> Result<Vec<u8>, CheckpointError> {
    let raw: Vec<(String, Vec<usize>, Vec<u8>)> = tensors
        .iter()
        .map(|(n, (s, d))| {
            (
                n.clone(),
                s.clone(),
                d.iter().flat_map(|x| x.to_le_bytes()).collect(),
            )
        })
        .collect();
    let views: Vec<(String, TensorView)> = raw
        .iter()
        .map(|(n, s, b)| Ok((n.clone(), TensorView::new(Dtype::F32, s.clone(), b)?)))
        .collect::<Result<_, safetensors::SafeTensorError>>()
        .map_err(|e| CheckpointError::Corrupt {
            path: "<memory>".into(),
            message: e.to_string(),
        })?;
    safetensors::serialize(views, None).map_err(|e| CheckpointError::Corrupt {
        path: "<memory>".into(),
        message: e.to_string(),
    })
}

/// The checkpoint folder a path names: itself if it holds `checkpoint.json`,
/// else the run folder's `checkpoints/latest`.
pub fn resolve_checkpoint(path: &Path) -> Result<PathBuf, CheckpointError> {
    if path.join("checkpoint.json").is_file() {
        return Ok(path.to_path_buf());
    }
    let checkpoints = path.join("checkpoints");
    let complete = |dir: &Path| {
        dir.join("checkpoint.json").is_file() && dir.join("policy.safetensors").is_file()
    };
    // The newest `update-N` folder that holds a whole checkpoint, for a run
    // whose `latest` is missing or names a folder that is not there.
    let newest = || {
        std::fs::read_dir(&checkpoints)
            .ok()?
            .filter_map(|e| e.ok())
            .filter_map(|e| {
                let name = e.file_name().to_string_lossy().into_owned();
                let n: u64 = name.strip_prefix("update-")?.parse().ok()?;
                complete(&e.path()).then(|| (n, e.path()))
            })
            .max_by_key(|(n, _)| *n)
            .map(|(_, p)| p)
    };
    let latest = checkpoints.join("latest");
    match std::fs::read_to_string(&latest) {
        Ok(name) => {
            let dir = checkpoints.join(name.trim());
            if complete(&dir) {
                Ok(dir)
            } else {
                newest().ok_or_else(|| CheckpointError::Corrupt {
                    path: latest.display().to_string(),
                    message: format!(
                        "names {}, which holds no whole checkpoint, and no other update-* folder does",
                        dir.display()
                    ),
                })
            }
        }
        Err(_) => match newest() {
            Some(dir) => Ok(dir),
            None if !path.exists() => Err(io_err(path, "no such folder")),
            None => Err(CheckpointError::Foreign {
                path: path.display().to_string(),
                message:
                    "neither a checkpoint (checkpoint.json) nor a run folder (checkpoints/latest)"
                        .into(),
            }),
        },
    }
}

/// Write a checkpoint folder whole: files into a temporary folder beside the
/// target, then one rename. `extra` files (e.g. the optimiser state) go with it.
/// [`LearnedPolicy::save`](crate::LearnedPolicy::save) is the way in.
pub(crate) fn write_checkpoint_dir(
    target: &Path,
    meta: &CheckpointMeta,
    tensors: &NamedTensors,
    extra: &[(&str, Vec<u8>)],
) -> Result<(), CheckpointError> {
    let parent = target.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent).map_err(|e| io_err(parent, e))?;
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = parent.join(format!(".{name}.tmp-{}", std::process::id()));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(|e| io_err(&tmp, e))?;
    }
    std::fs::create_dir_all(&tmp).map_err(|e| io_err(&tmp, e))?;
    let write = |file: &str, bytes: &[u8]| -> Result<(), CheckpointError> {
        let p = tmp.join(file);
        cat_env::io::write_atomic(&p, bytes).map_err(|e| io_err(&p, e))
    };
    write("policy.safetensors", &safetensors_bytes(tensors)?)?;
    for (file, bytes) in extra {
        write(file, bytes)?;
    }
    let json = serde_json::to_vec_pretty(meta).map_err(|e| io_err(target, e))?;
    write("checkpoint.json", &json)?;
    if target.exists() {
        std::fs::remove_dir_all(target).map_err(|e| io_err(target, e))?;
    }
    std::fs::rename(&tmp, target).map_err(|e| io_err(target, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn update(run: &Path, n: u64, whole: bool) -> PathBuf {
        let dir = run.join("checkpoints").join(format!("update-{n:06}"));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("checkpoint.json"), "{}").unwrap();
        if whole {
            std::fs::write(dir.join("policy.safetensors"), "").unwrap();
        }
        dir
    }

    #[test]
    fn without_a_good_latest_the_newest_whole_update_is_the_checkpoint() {
        let run = tempfile::tempdir().unwrap();
        let (old, new) = (update(run.path(), 10, true), update(run.path(), 20, true));
        update(run.path(), 30, false); // cut off while written
        let latest = run.path().join("checkpoints/latest");
        std::fs::write(&latest, "update-000010").unwrap();
        assert_eq!(resolve_checkpoint(run.path()).unwrap(), old);
        std::fs::write(&latest, "update-000040").unwrap();
        assert_eq!(resolve_checkpoint(run.path()).unwrap(), new);
        std::fs::remove_file(&latest).unwrap();
        assert_eq!(resolve_checkpoint(run.path()).unwrap(), new);
        let empty = tempfile::tempdir().unwrap();
        assert!(resolve_checkpoint(empty.path()).is_err());
    }
}
