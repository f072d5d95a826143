//! What the `policies` integration tests share.

use cat_env::{Preset, RobotModel, ACT_DIM, OBS_DIM};
use cat_policies::checkpoint::{CheckpointMeta, CHECKPOINT_FORMAT};
use cat_policies::mlp::{Dense, Mlp};
use cat_policies::LearnedPolicy;
use std::path::Path;

/// A small policy, as `train` would write it for `preset`.
pub fn checkpoint(dir: &Path, preset: Preset) {
    let dense = |i: usize, o: usize| Dense {
        weight: (0..i * o).map(|k| ((k % 5) as f32 - 2.0) * 0.05).collect(),
        bias: vec![0.0; o],
        inputs: i,
        outputs: o,
    };
    let mlp = |out| Mlp {
        layers: vec![dense(OBS_DIM, 4), dense(4, 4), dense(4, out)],
    };
    let meta = CheckpointMeta {
        format: CHECKPOINT_FORMAT.into(),
        obs_dim: OBS_DIM,
        obs_names: vec![],
        actor_inputs: vec![],
        critic_inputs: vec![],
        canonical_side: false,
        act_dim: ACT_DIM,
        hidden: vec![4, 4],
        critic_hidden: vec![],
        activation: "tanh".into(),
        obs_mean: vec![0.0; OBS_DIM],
        obs_var: vec![1.0; OBS_DIM],
        obs_count: 1.0,
        obs_clip: 10.0,
        preset,
        model: RobotModel::paper(),
        control_hz: 50.0,
        max_time_s: 1.5,
        hyperparameters: serde_json::json!({}),
        update: 1,
        global_step: 1,
        trainer_state: serde_json::json!({}),
    };
    let p = LearnedPolicy::new(meta, mlp(ACT_DIM), vec![-1.0; ACT_DIM], mlp(1)).unwrap();
    p.save(dir, &[]).unwrap();
}
