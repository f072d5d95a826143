//! What the env's integration tests share.

use cat_env::ServoTable;

/// The paper's baseline schedule (β = 60°, ω_L = 8 rad/s) as `docs/model.md`
/// states it, row by row at its switches: written here from the contract, not
/// taken from `policies`' `PaperSchedule`, so that env is tested on its own.
pub fn paper_baseline() -> ServoTable {
    let swing_s = 60f64.to_radians() / 8.0;
    let leg = 0.607 * 8.0; // the leg servos' rate for ω_L = 8 rad/s
    let twist = 12.56;
    ServoTable::new(
        vec![0.0, swing_s, 0.5 - swing_s, 0.5, 0.5 + 0.14],
        vec![
            [leg, leg, twist, 0.0, twist],
            [0.0, 0.0, twist, 0.0, twist],
            [-leg, -leg, twist, 0.0, twist],
            [0.0, 0.0, 0.0, -7.48, 0.0],
            [0.0; 5],
        ],
    )
    .expect("the baseline's rows are sorted and finite")
}
