//! # cat_policies: schedules and policies for the cat robot
//!
//! * [`evaluate`]: the [`Policy`] trait, the one episode runner, many releases
//!   in parallel and their statistics, the eval CSV.
//! * [`paper`]: the paper's hand-tuned schedule and its family.
//! * [`checkpoint`]: the checkpoint folder the trainer writes: its JSON, its tensors.
//! * [`learned`]: learned policies: the networks, their inputs, inference.
//! * [`mlp`]: the host's dense tanh networks, portable and AVX, the same bits.
//! * [`expf`]: glibc's `expf`, bit for bit, eight at a time (the tanh's exp).
//! * [`theory`]: the paper's closed-form Section II model.
//! * [`sweep`]: the paper's Section III studies on the exact model.
//! * [`search`]: sep-CMA-ES, the search cost, and `tune-paper`.
//! * [`optimize`]: `optimize`, the cheapest successful open-loop table (restarts, then polish).
//! * [`oracle`]: the per-release oracle's tables, the robust recipe's demonstrations.
//! * [`export`]: the firmware export to C (tables, actors, int8).
//! * [`report`]: one release's figures as JSON and a table.
//! * [`plot`]: PNG plots.
//! * [`animate`]: an episode as a GIF (the env's picture of the robot, with figures).
//!
//! Servo tables and flying them exactly are physics: they live in
//! [`cat_env::table`].

pub mod animate;
pub mod checkpoint;
pub mod evaluate;
pub mod expf;
pub mod export;
pub mod learned;
pub mod mlp;
pub mod optimize;
pub mod oracle;
pub mod paper;
pub mod plot;
pub mod report;
pub mod search;
pub mod sweep;
pub mod theory;

pub use evaluate::{run_episode, Policy, RunOptions};

/// The commit this crate was built from (`git rev-parse HEAD` at build
/// time; "unknown" outside a checkout).
pub const COMMIT: &str = env!("CATROBOT_COMMIT");

/// Where a written result comes from: the command line that made it, the
/// package version and the commit, for the `provenance` field of every
/// `--json` output.
pub fn provenance() -> serde_json::Value {
    serde_json::json!({
        "command": std::env::args().collect::<Vec<_>>(),
        "version": env!("CARGO_PKG_VERSION"),
        "commit": COMMIT,
    })
}
pub use learned::LearnedPolicy;
pub use paper::PaperSchedule;
