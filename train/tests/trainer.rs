//! The trainer: bit-for-bit determinism, checkpoints that resume, bad folders refused.

use cat_env::RobotModel;
use cat_policies::LearnedPolicy;
use cat_train::ppo::{PpoConfig, Trainer};
use cat_train::run::{resume, save_checkpoint};

fn small() -> PpoConfig {
    PpoConfig {
        total_steps: 4 * 2 * 64,
        num_steps: 64,
        num_minibatches: 4,
        update_epochs: 2,
        ..PpoConfig::default()
    }
}

fn final_weights(threads: usize) -> Vec<u32> {
    let mut t = Trainer::new(small(), "robust", RobotModel::paper(), 2, threads, 7).unwrap();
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
    let fresh = Trainer::new(small(), "robust", RobotModel::paper(), 2, 1, 7).unwrap();
    let init: Vec<u32> = fresh
        .policy()
        .unwrap()
        .tensors()
        .values()
        .flat_map(|(_, d)| d.iter().map(|x| x.to_bits()))
        .collect();
    assert_ne!(a, init, "training must change the weights");
}

#[test]
fn a_checkpoint_resumes_with_its_optimiser_state() {
    let dir = tempfile::tempdir().unwrap();
    let mut t = Trainer::new(small(), "paper", RobotModel::paper(), 2, 1, 3).unwrap();
    t.iterate().unwrap();
    t.iterate().unwrap();
    save_checkpoint(&t, dir.path()).unwrap();
    // A crash mid-write leaves a temporary folder: it must not be taken for a checkpoint.
    std::fs::create_dir_all(dir.path().join("checkpoints").join(".update-000003.tmp-1")).unwrap();
    let r = resume(dir.path(), 1).unwrap();
    assert_eq!(r.update, 2);
    assert_eq!(r.global_step, t.global_step);
    assert_eq!(r.adam.step, t.adam.step);
    assert_eq!(r.obs_rms, t.obs_rms);
    assert_eq!(r.rng.get_word_pos(), t.rng.get_word_pos());
    let m_a: Vec<f32> = t.adam.m[0].flatten_all().unwrap().to_vec1().unwrap();
    let m_b: Vec<f32> = r.adam.m[0].flatten_all().unwrap().to_vec1().unwrap();
    assert_eq!(m_a, m_b);
    assert_eq!(r.policy().unwrap().tensors(), t.policy().unwrap().tensors());
    // The saved policy is what `policies eval --policy RUN_DIR` loads.
    let loaded = LearnedPolicy::load(dir.path()).unwrap();
    assert_eq!(loaded.tensors(), t.policy().unwrap().tensors());
    // And training goes on from there.
    let mut r = r;
    r.iterate().unwrap();
    assert_eq!(r.update, 3);
}

#[test]
fn resuming_from_a_folder_without_a_checkpoint_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let err = match resume(dir.path(), 1) {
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
    let err = format!("{:#}", resume(dir.path(), 1).err().unwrap());
    assert!(err.contains("holds no checkpoint.json"), "{err}");
}
