//! What the `train` integration tests share.

use std::path::{Path, PathBuf};

/// `parent/tables`, a folder of one table as the oracle keeps it
/// (`release-00000.csv` beside its `release-00000.json`): both halves
/// twisting at 6 rad/s for 0.4 s, then every servo still.
pub fn tables_dir(parent: &Path) -> PathBuf {
    let tables = parent.join("tables");
    std::fs::create_dir(&tables).unwrap();
    std::fs::write(
        tables.join("release-00000.csv"),
        "t_s,servo2,servo3,servo5,servo7,servo9\n0,0,0,6,0,6\n0.4,0,0,0,0,0\n",
    )
    .unwrap();
    std::fs::write(tables.join("release-00000.json"), "{\"seed\": 3}").unwrap();
    tables
}
