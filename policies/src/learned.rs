//! Learned policies: a checkpoint's networks and their inputs, and inference.
//!
//! Inference runs on the host in f32 ([`crate::mlp`]): the same code the
//! trainer uses to act while collecting, so evaluation and training see the
//! same network. The files are [`crate::checkpoint`]'s.

use crate::checkpoint::{
    read_safetensors, resolve_checkpoint, write_checkpoint_dir, CheckpointError, CheckpointMeta,
    Input, NamedTensors,
};
use crate::mlp::{Dense, Mlp};
use cat_env::{ACT_DIM, MIRROR_ACT_SIGN, MIRROR_OBS_SIGN, OBS_DIM, OBS_RELEASE_SIDE};
use std::collections::BTreeMap;
use std::path::Path;

/// A learned actor-critic policy with its observation normalisation.
#[derive(Debug, Clone, PartialEq)]
pub struct LearnedPolicy {
    pub meta: CheckpointMeta,
    /// The actor's and the critic's inputs, in order.
    pub actor_in: Vec<Input>,
    pub critic_in: Vec<Input>,
    pub actor: Mlp,
    /// State-independent log standard deviation of the Gaussian policy.
    pub log_std: Vec<f32>,
    pub critic: Mlp,
}

/// Gather `inputs` from `obs` and normalise them as during training,
/// clipped to ± `clip`.
fn gather(inputs: &[Input], obs: &[f32; OBS_DIM], clip: f64) -> Vec<f32> {
    inputs
        .iter()
        .map(|i| {
            let z = (obs[i.obs_index] as f64 - i.mean) / (i.var + 1e-8).sqrt();
            z.clamp(-clip, clip) as f32
        })
        .collect()
}

impl LearnedPolicy {
    /// The observation the networks read (see `canonical_side`: the mirror
    /// image on a release of side −1), and the signs that take their actions
    /// back to the robot's.
    pub fn canonical(&self, obs: &[f32; OBS_DIM]) -> ([f32; OBS_DIM], [f32; ACT_DIM]) {
        match self.meta.canonical_side && obs[OBS_RELEASE_SIDE] < 0.0 {
            false => (*obs, [1.0; ACT_DIM]),
            true => (
                std::array::from_fn(|i| MIRROR_OBS_SIGN[i] * obs[i]),
                MIRROR_ACT_SIGN,
            ),
        }
    }

    /// The actor's input vector of an observation: gathered and normalised.
    pub fn actor_input(&self, obs: &[f32; OBS_DIM]) -> Vec<f32> {
        gather(&self.actor_in, &self.canonical(obs).0, self.meta.obs_clip)
    }

    /// The critic's input vector of an observation.
    pub fn critic_input(&self, obs: &[f32; OBS_DIM]) -> Vec<f32> {
        gather(&self.critic_in, &self.canonical(obs).0, self.meta.obs_clip)
    }

    /// The mean action (normalised, not yet clipped to [−1, 1]), in the robot's frame.
    pub fn action_mean(&self, obs: &[f32; OBS_DIM]) -> [f32; ACT_DIM] {
        let (o, sign) = self.canonical(obs);
        let a = self
            .actor
            .forward(&gather(&self.actor_in, &o, self.meta.obs_clip));
        std::array::from_fn(|j| sign[j] * a[j])
    }

    /// The critic's value estimate.
    pub fn value(&self, obs: &[f32; OBS_DIM]) -> f32 {
        self.critic.forward(&self.critic_input(obs))[0]
    }

    /// What the robot hands the actor (`policy_act`'s `obs` in the exported
    /// C), as indices into the observation: the actor's inputs, then, for a
    /// canonical policy, the release side.
    pub fn firmware_inputs(&self) -> Vec<usize> {
        let mut v: Vec<usize> = self.actor_in.iter().map(|i| i.obs_index).collect();
        if self.meta.canonical_side {
            v.push(OBS_RELEASE_SIDE);
        }
        v
    }

    /// Whether the actor reads only what the robot has on board.
    pub fn is_onboard(&self) -> bool {
        self.actor_in
            .iter()
            .all(|i| cat_env::is_onboard(i.obs_index))
    }

    /// Tensors by name, in the layout of `policy.safetensors`.
    pub fn tensors(&self) -> NamedTensors {
        let mut t = BTreeMap::new();
        for (prefix, mlp) in [("actor", &self.actor), ("critic", &self.critic)] {
            for (k, l) in mlp.layers.iter().enumerate() {
                t.insert(
                    format!("{prefix}.{k}.weight"),
                    (vec![l.outputs, l.inputs], l.weight.clone()),
                );
                t.insert(
                    format!("{prefix}.{k}.bias"),
                    (vec![l.outputs], l.bias.clone()),
                );
            }
        }
        t.insert(
            "actor.log_std".into(),
            (vec![self.log_std.len()], self.log_std.clone()),
        );
        t
    }

    /// Build from named tensors (as [`LearnedPolicy::tensors`] gives them).
    pub fn from_tensors(
        meta: CheckpointMeta,
        tensors: &NamedTensors,
        path: &Path,
    ) -> Result<Self, CheckpointError> {
        let corrupt = |message: String| CheckpointError::Corrupt {
            path: path.display().to_string(),
            message,
        };
        meta.check().map_err(corrupt)?;
        let mlp = |prefix: &str,
                   inputs: usize,
                   hidden: &[usize],
                   out: usize|
         -> Result<Mlp, CheckpointError> {
            let mut w = vec![inputs];
            w.extend(hidden);
            w.push(out);
            let layers = w
                .windows(2)
                .enumerate()
                .map(|(k, io)| {
                    let get =
                        |name: String, shape: Vec<usize>| -> Result<Vec<f32>, CheckpointError> {
                            match tensors.get(&name) {
                                Some((s, d)) if *s == shape => Ok(d.clone()),
                                Some((s, _)) => Err(corrupt(format!(
                                    "{name} has shape {s:?}, expected {shape:?}"
                                ))),
                                None => Err(corrupt(format!("missing tensor {name}"))),
                            }
                        };
                    Ok(Dense {
                        weight: get(format!("{prefix}.{k}.weight"), vec![io[1], io[0]])?,
                        bias: get(format!("{prefix}.{k}.bias"), vec![io[1]])?,
                        inputs: io[0],
                        outputs: io[1],
                    })
                })
                .collect::<Result<Vec<_>, _>>()?;
            Ok(Mlp { layers })
        };
        let actor = mlp(
            "actor",
            meta.actor_input_names().len(),
            &meta.hidden,
            meta.act_dim,
        )?;
        let critic = mlp(
            "critic",
            meta.critic_input_names().len(),
            meta.critic_widths(),
            1,
        )?;
        let log_std = match tensors.get("actor.log_std") {
            Some((s, d)) if *s == vec![meta.act_dim] => d.clone(),
            _ => return Err(corrupt("missing or misshapen actor.log_std".into())),
        };
        let all_finite = tensors
            .values()
            .all(|(_, d)| d.iter().all(|x| x.is_finite()));
        if !all_finite {
            return Err(corrupt("non-finite weights".into()));
        }
        Self::new(meta, actor, log_std, critic).map_err(corrupt)
    }

    /// A policy of `meta` with these networks, its inputs resolved from the
    /// meta's names; networks whose first layer does not take those inputs
    /// are refused.
    pub fn new(
        meta: CheckpointMeta,
        actor: Mlp,
        log_std: Vec<f32>,
        critic: Mlp,
    ) -> Result<Self, String> {
        let (actor_in, critic_in) = meta.inputs()?;
        for (name, mlp, inputs) in [
            ("actor", &actor, &actor_in),
            ("critic", &critic, &critic_in),
        ] {
            let width = mlp.layers.first().map_or(0, |l| l.inputs);
            if width != inputs.len() {
                return Err(format!(
                    "{name}: its first layer takes {width} inputs, its inputs are {}",
                    inputs.len()
                ));
            }
        }
        Ok(LearnedPolicy {
            meta,
            actor_in,
            critic_in,
            actor,
            log_std,
            critic,
        })
    }

    /// Load a checkpoint folder, or a run folder (its latest checkpoint).
    pub fn load(path: &Path) -> Result<Self, CheckpointError> {
        let dir = resolve_checkpoint(path)?;
        let meta_path = dir.join("checkpoint.json");
        let meta = CheckpointMeta::load(&meta_path)?;
        // The JSON's own fields first, so their errors name the JSON.
        meta.check()
            .and_then(|_| meta.inputs().map(|_| ()))
            .map_err(|message| CheckpointError::Corrupt {
                path: meta_path.display().to_string(),
                message,
            })?;
        let weights_path = dir.join("policy.safetensors");
        let tensors = read_safetensors(&weights_path)?;
        Self::from_tensors(meta, &tensors, &weights_path)
    }

    /// Write this policy as a checkpoint folder `target`, whole or not at
    /// all; `extra` files (e.g. the optimiser state) go with it.
    pub fn save(&self, target: &Path, extra: &[(&str, Vec<u8>)]) -> Result<(), CheckpointError> {
        write_checkpoint_dir(target, &self.meta, &self.tensors(), extra)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::checkpoint::{safetensors_bytes, CHECKPOINT_FORMAT};
    use cat_env::{RobotModel, OBS_NAMES};

    /// An `i`-input, `o`-output layer of small weights scaled by `s`.
    fn dense(i: usize, o: usize, s: f32) -> Dense {
        Dense {
            weight: (0..i * o)
                .map(|k| s * ((k % 7) as f32 - 3.0) / 10.0)
                .collect(),
            bias: (0..o).map(|k| k as f32 / 100.0).collect(),
            inputs: i,
            outputs: o,
        }
    }

    pub(crate) fn tiny_policy() -> LearnedPolicy {
        let meta = CheckpointMeta {
            format: CHECKPOINT_FORMAT.into(),
            obs_dim: OBS_DIM,
            obs_names: vec![],
            actor_inputs: vec![],
            critic_inputs: vec![],
            canonical_side: false,
            act_dim: ACT_DIM,
            hidden: vec![8, 8],
            critic_hidden: vec![],
            activation: "tanh".into(),
            obs_mean: vec![0.1; OBS_DIM],
            obs_var: vec![2.0; OBS_DIM],
            obs_count: 10.0,
            obs_clip: 10.0,
            preset: cat_env::Preset::Paper,
            model: RobotModel::paper(),
            control_hz: 50.0,
            max_time_s: 1.5,
            hyperparameters: serde_json::json!({}),
            update: 3,
            global_step: 300,
            trainer_state: serde_json::json!({}),
        };
        LearnedPolicy::new(
            meta,
            Mlp {
                layers: vec![
                    dense(OBS_DIM, 8, 1.0),
                    dense(8, 8, -1.0),
                    dense(8, ACT_DIM, 0.5),
                ],
            },
            vec![-0.5; ACT_DIM],
            Mlp {
                layers: vec![dense(OBS_DIM, 8, 0.3), dense(8, 8, 1.0), dense(8, 1, 1.0)],
            },
        )
        .unwrap()
    }

    #[test]
    fn a_canonical_policy_flies_the_other_side_as_its_mirror_image() {
        let mut p = tiny_policy();
        p.meta.canonical_side = true;
        let plain = LearnedPolicy {
            meta: CheckpointMeta {
                canonical_side: false,
                ..p.meta.clone()
            },
            ..p.clone()
        };
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for _ in 0..20 {
            let mut obs: [f32; OBS_DIM] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
            obs[OBS_RELEASE_SIDE] = 1.0;
            // The mirror image: a release of side -1.
            let twin: [f32; OBS_DIM] = std::array::from_fn(|i| MIRROR_OBS_SIGN[i] * obs[i]);
            assert_eq!(twin[OBS_RELEASE_SIDE], -1.0);
            let (a, b) = (p.action_mean(&obs), p.action_mean(&twin));
            let mirrored: [f32; ACT_DIM] = std::array::from_fn(|j| MIRROR_ACT_SIGN[j] * a[j]);
            assert_eq!(b, mirrored);
            assert_eq!(p.value(&twin), p.value(&obs));
            assert_eq!(p.actor_input(&twin), p.actor_input(&obs));
            // Side +1 is flown as it is; without the flag, side -1 is too.
            assert_eq!(plain.action_mean(&obs), a);
            assert_ne!(plain.action_mean(&twin), b);
        }
    }

    #[test]
    fn checkpoint_fields_that_cannot_be_run_are_refused_by_name() {
        let dir = tempfile::tempdir().unwrap();
        type Spoil = fn(&mut CheckpointMeta);
        let cases: [(&str, Spoil); 7] = [
            ("obs_clip", |m| m.obs_clip = -1.0),
            ("critic_hidden", |m| m.critic_hidden = vec![0, 8]),
            ("obs_mean[3]", |m| m.obs_mean[3] = 1e308),
            ("obs_var[0]", |m| m.obs_var[0] = -1.0),
            ("activation", |m| m.activation = "relu".into()),
            ("control_hz", |m| m.control_hz = 0.0),
            ("model", |m| m.model.torso.mass_kg = 1e160),
        ];
        for (k, (field, spoil)) in cases.into_iter().enumerate() {
            let mut p = tiny_policy();
            spoil(&mut p.meta);
            // As a file on disk would hold it: written, then loaded.
            let ck = dir.path().join(format!("ck{k}"));
            std::fs::create_dir_all(&ck).unwrap();
            std::fs::write(
                ck.join("policy.safetensors"),
                safetensors_bytes(&p.tensors()).unwrap(),
            )
            .unwrap();
            std::fs::write(
                ck.join("checkpoint.json"),
                serde_json::to_vec(&p.meta).unwrap(),
            )
            .unwrap();
            let err = LearnedPolicy::load(&ck).unwrap_err().to_string();
            assert!(err.contains(field), "{field}: {err}");
        }
    }

    /// A checkpoint written before the inputs were named (27 observations,
    /// no `obs_names`) reads its actor's inputs as the first 27 of today's.
    #[test]
    fn a_checkpoint_from_before_named_inputs_reads_the_first_observations() {
        let mut p = tiny_policy();
        let n = 27;
        p.meta.obs_dim = n;
        p.meta.obs_mean.truncate(n);
        p.meta.obs_var.truncate(n);
        for mlp in [&mut p.actor, &mut p.critic] {
            let l = &mut mlp.layers[0];
            l.weight = (0..l.outputs * n).map(|k| (k % 5) as f32 / 10.0).collect();
            l.inputs = n;
        }
        let dir = tempfile::tempdir().unwrap();
        let ck = dir.path().join("old");
        p.save(&ck, &[]).unwrap();
        let back = LearnedPolicy::load(&ck).unwrap();
        let idx: Vec<usize> = back.actor_in.iter().map(|i| i.obs_index).collect();
        assert_eq!(idx, (0..n).collect::<Vec<_>>());
        assert_eq!(back.meta.actor_input_names()[26], OBS_NAMES[26]);
        assert!(!back.is_onboard());
        // A name this environment does not have is refused by field.
        let mut bad = back.meta.clone();
        bad.actor_inputs = vec!["a thermometer [sensor]".into()];
        assert!(bad.inputs().unwrap_err().contains("actor_inputs"));
    }

    /// A critic narrower than the actor: its widths are written, read back,
    /// and a critic of the actor's widths is refused by the tensor it misses.
    #[test]
    fn a_critic_of_its_own_width_round_trips() {
        let mut p = tiny_policy();
        p.critic = Mlp {
            layers: vec![dense(OBS_DIM, 3, 0.3), dense(3, 3, 1.0), dense(3, 1, 1.0)],
        };
        p.meta.critic_hidden = vec![3, 3];
        let dir = tempfile::tempdir().unwrap();
        let ck = dir.path().join("narrow");
        p.save(&ck, &[]).unwrap();
        let back = LearnedPolicy::load(&ck).unwrap();
        assert_eq!(back, p);
        assert_eq!(back.meta.critic_widths(), [3, 3]);
        let obs = [0.3f32; OBS_DIM];
        assert_eq!(back.value(&obs), p.value(&obs));
        // Read as a critic of the actor's widths, the weights do not fit.
        let mut meta = p.meta.clone();
        meta.critic_hidden.clear();
        std::fs::write(
            ck.join("checkpoint.json"),
            serde_json::to_vec(&meta).unwrap(),
        )
        .unwrap();
        let err = LearnedPolicy::load(&ck).unwrap_err().to_string();
        assert!(err.contains("critic.0.weight has shape [3, "), "{err}");
        // An actor-wide critic writes no `critic_hidden`: older readers see the same file.
        let json = serde_json::to_string(&tiny_policy().meta).unwrap();
        assert!(!json.contains("critic_hidden"));
    }

    #[test]
    fn checkpoint_round_trip_and_refusals() {
        let dir = tempfile::tempdir().unwrap();
        let p = tiny_policy();
        let run = dir.path().join("run");
        let ck = run.join("checkpoints").join("update-000003");
        p.save(&ck, &[]).unwrap();
        cat_env::io::write_atomic(&run.join("checkpoints").join("latest"), b"update-000003")
            .unwrap();
        let back = LearnedPolicy::load(&run).unwrap();
        assert_eq!(back, p);
        let obs = [0.3f32; OBS_DIM];
        assert_eq!(back.action_mean(&obs), p.action_mean(&obs));
        // Foreign format.
        let mut meta = p.meta.clone();
        meta.format = "something-else".into();
        std::fs::write(
            ck.join("checkpoint.json"),
            serde_json::to_vec(&meta).unwrap(),
        )
        .unwrap();
        assert!(matches!(
            LearnedPolicy::load(&ck),
            Err(CheckpointError::Foreign { .. })
        ));
        // Corrupt weights.
        std::fs::write(
            ck.join("checkpoint.json"),
            serde_json::to_vec(&p.meta).unwrap(),
        )
        .unwrap();
        std::fs::write(ck.join("policy.safetensors"), b"garbage").unwrap();
        assert!(matches!(
            LearnedPolicy::load(&ck),
            Err(CheckpointError::Corrupt { .. })
        ));
        // Not a run at all.
        assert!(LearnedPolicy::load(dir.path()).is_err());
    }
}
