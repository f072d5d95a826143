//! What the `train` integration tests share.

use std::path::{Path, PathBuf};

/// `parent/tables`, a folder of one table as the oracle keeps it
/// (`release-00000.csv` beside its `release-00000.json`): both halves
/// twisting at 6 rad/s for 0.4 s, then every servo still.
pub fn tables_dir(parent: &Path) -> PathBuf {
    tables_dir_of(parent, cat_env::Preset::Robust)
}

/// The same for the releases of `preset`: `parent/tables-<preset>`.
pub fn tables_dir_of(parent: &Path, preset: cat_env::Preset) -> PathBuf {
    let tables = parent.join(format!("tables-{preset}"));
    std::fs::create_dir(&tables).unwrap();
    std::fs::write(
        tables.join("release-00000.csv"),
        "t_s,servo2,servo3,servo5,servo7,servo9\n0,0,0,6,0,6\n0.4,0,0,0,0,0\n",
    )
    .unwrap();
    // Reset seed 3 of the preset's releases, with the drop height it draws.
    let mut run = cat_train::config::RunConfig::of(preset);
    run.train.ppo.imitate = None;
    let mut env = cat_env::CatEnv::new(run.env_config()).unwrap();
    let h = env.reset(Some(3)).unwrap().1.release.com_height_m;
    let row = cat_policies::oracle::OracleRelease {
        release: 0,
        seed: 3,
        drop_height_m: h,
        latency_s: 0.0,
        tilt_front_deg: 0.0,
        tilt_back_deg: 0.0,
        success: false,
        energy_j: 0.0,
        policy_energy_j: None,
        evaluations: 0,
    };
    std::fs::write(
        tables.join("release-00000.json"),
        serde_json::to_string(&row).unwrap(),
    )
    .unwrap();
    tables
}
