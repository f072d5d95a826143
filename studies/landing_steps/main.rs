//! The landing after the exact flight, simulated by rapier3d: outcome against
//! the rapier step, for the paper's schedule, the cheapest hand-tuned schedule
//! (`results/tune_paper_5deg.json`) and the CMA-ES table
//! (`results/optimize_1deg.csv`).
//!
//! `cargo run --release -p studies --bin landing_steps`

use cat_env::flight::DEFAULT_MAX_STEP_S;
use cat_env::landing::{Landing, LandingConfig};
use cat_env::table::{fly_table, Ending, ServoTable};
use cat_env::{Release, RobotModel};
use cat_policies::paper::PaperSchedule;
use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the workspace");
    let stall: f64 = match std::env::args().nth(1) {
        Some(a) => a.parse()?,
        None => LandingConfig::default().stall_torque_nm,
    };
    let tuned: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(
        root.join("results/tune_paper_5deg.json"),
    )?)?;
    let tuned: PaperSchedule = serde_json::from_value(tuned["parameters"].clone())?;
    let schedules = [
        (
            "paper β = 60°, 8 rad/s",
            PaperSchedule::baseline().to_table()?,
        ),
        ("tune-paper --tilt 5", tuned.to_table()?),
        (
            "optimize --tilt 1",
            ServoTable::load(&root.join("results/optimize_1deg.csv"))?,
        ),
    ];
    println!("| schedule | substeps per 1/60 s | step, ms | first contact | peak force, N | on feet | rest tilts, ° | max slip, ° | E after, J | KE end, J | wall, ms |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    for (name, table) in &schedules {
        let (_, flight) = fly_table(
            &RobotModel::paper(),
            &Release::paper(),
            table,
            Ending::DROP,
            DEFAULT_MAX_STEP_S,
        )?;
        for substeps in [1, 2, 4, 8, 16, 32, 64] {
            let cfg = LandingConfig {
                substeps,
                stall_torque_nm: stall,
                ..LandingConfig::default()
            };
            let start = std::time::Instant::now();
            let report = Landing::start(&flight, cfg).and_then(|mut l| l.finish());
            let wall = start.elapsed().as_secs_f64() * 1e3;
            match report {
                Ok(r) if r.diverged_at_s.is_some() => println!(
                    "| {name} | {substeps} | | rapier diverged at {:.4} s after touch-down |",
                    r.diverged_at_s.unwrap_or_default()
                ),
                Ok(r) => println!(
                    "| {name} | {substeps} | {:.3} | {} | {:.0} | {} | {:.1} / {:.1} | {:.1} | {:.3} | {:.2e} | {wall:.0} |",
                    r.step_s * 1e3,
                    r.first_contact,
                    r.peak_force_n,
                    r.on_feet,
                    r.rest_tilt_front_deg,
                    r.rest_tilt_back_deg,
                    r.joint_slip_rad.iter().fold(0.0f64, |a, &b| a.max(b)).to_degrees(),
                    r.energy_after_touchdown_j,
                    r.kinetic_energy_end_j,
                ),
                Err(e) => println!("| {name} | {substeps} | | {e} |"),
            }
        }
    }
    Ok(())
}
