//! Time one PPO update's collection and learning at the default sizes:
//! `cargo run --release -p train --example timing`.
use cat_env::RobotModel;
use cat_train::ppo::{PpoConfig, Trainer};

fn main() -> anyhow::Result<()> {
    std::env::set_var("RAYON_NUM_THREADS", "1");
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build_global();
    let mut t = Trainer::new(
        PpoConfig {
            num_minibatches: 4,
            ..PpoConfig::default()
        },
        "paper",
        RobotModel::paper(),
        2,
        std::env::args()
            .nth(1)
            .and_then(|s| s.parse().ok())
            .unwrap_or(2),
        1,
    )?;
    for _ in 0..10 {
        let (_, u) = t.iterate()?;
        println!(
            "collect {:.1} ms  learn {:.1} ms",
            1e3 * u.collect_s,
            1e3 * u.learn_s
        );
    }
    Ok(())
}
