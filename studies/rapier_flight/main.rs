//! rapier3d as a second opinion on the flight: the paper's schedule flown by
//! rapier's multibody (velocity motors along the exact shape trajectory), its
//! flip angle against the exact solver's, as the step shrinks.
//!
//! `cargo run --release -p studies --bin rapier_flight`

use cat_env::rapier_robot::rapier_flip;
use cat_env::table::{fly_table, Ending};
use cat_env::RapierRobotConfig;
use cat_env::{Release, RobotModel};
use cat_policies::paper::PaperSchedule;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let model = RobotModel::paper();
    let release = Release::paper();
    let table = PaperSchedule::baseline().to_table()?;
    let t_end = 0.65;
    let (exact, _) = fly_table(
        &model,
        &release,
        &table,
        Ending::FreeFall { time_s: t_end },
        1e-4,
    )?;
    println!("exact flip: {:.4}°", exact.flip_deg);
    println!(
        "| rapier step | solver iterations | flip, ° | error, ° | max |L|, kg m²/s | wall, s |"
    );
    println!("|---|---|---|---|---|---|");
    for iterations in [1, 4] {
        for dt in [2e-3, 1e-3, 5e-4, 2e-4, 1e-4] {
            let start = std::time::Instant::now();
            let cfg = RapierRobotConfig {
                dt_s: dt,
                solver_iterations: iterations,
                ..RapierRobotConfig::default()
            };
            let mut max_l: f64 = 0.0;
            let flip = rapier_flip(&model, &release, &table, t_end, cfg, |r| {
                max_l = max_l.max(r.angular_momentum().norm());
            })?;
            println!(
                "| {:.1} ms | {iterations} | {flip:.3} | {:+.3} | {max_l:.1e} | {:.2} |",
                dt * 1e3,
                flip - exact.flip_deg,
                start.elapsed().as_secs_f64()
            );
        }
    }
    Ok(())
}
