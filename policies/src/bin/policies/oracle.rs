//! `policies oracle`: the per-release oracle's tables (`cat_policies::oracle`),
//! the robust recipe's demonstrations (`train --preset robust` imitates them).

use crate::flags::bounded;
use anyhow::{Context, Result};
use cat_env::ServoTable;
use cat_policies::oracle::{run_oracle, OracleConfig};
use cat_policies::LearnedPolicy;
use clap::Args;
use std::path::PathBuf;

/// For each robust release, the cheapest open-loop table that lands it, found
/// with the release known. Prints a CSV row per release.
#[derive(Args)]
pub struct OracleArgs {
    /// Releases, the i-th reset with `derive_seed(0, i)` (those of `eval --preset robust --seed 0`).
    #[arg(long, default_value_t = 100)]
    releases: u64,
    /// CMA-ES evaluations per start and release.
    #[arg(long, default_value_t = 15_000)]
    evals: usize,
    /// A learned policy (a `train` run folder): its own commands on each
    /// release are a start, and its control rate and time limit are the environment's.
    #[arg(long)]
    policy: Option<PathBuf>,
    /// A table to start from on every release (repeatable); its mirror image is a start too.
    #[arg(long)]
    start: Vec<PathBuf>,
    /// Keep each release's best table and figures in this folder
    /// (`release-IIIII.csv` and `.json`), and resume from the releases kept there.
    #[arg(long)]
    tables: Option<PathBuf>,
    /// Success: both halves' landing tilts within this, degrees.
    #[arg(long, default_value_t = 10.0)]
    tilt: f64,
}

pub fn run(args: OracleArgs) -> Result<()> {
    bounded("releases", args.releases as f64, 1.0, 1e6)?;
    bounded("evals", args.evals as f64, 10.0, 1e8)?;
    bounded("tilt", args.tilt, 1e-3, 180.0)?;
    let learned = args
        .policy
        .as_deref()
        .map(LearnedPolicy::load)
        .transpose()?;
    let mut starts = Vec::new();
    for path in &args.start {
        let table =
            ServoTable::load(path).with_context(|| format!("--start {}", path.display()))?;
        starts.push(table.mirrored());
        starts.push(table);
    }
    let cfg = OracleConfig {
        releases: args.releases,
        evals: args.evals,
        tilt_deg: args.tilt,
        policy: learned.as_ref(),
        starts,
        tables: args.tables.as_deref(),
    };
    let bar = indicatif::ProgressBar::new(args.releases);
    let t0 = std::time::Instant::now();
    let rows = run_oracle(&cfg, || bar.inc(1))?;
    bar.finish_and_clear();
    println!("release,drop_height_m,latency_s,tilt_front_deg,tilt_back_deg,success,energy_j,policy_energy_j");
    for r in &rows {
        let own = r
            .policy_energy_j
            .map_or(String::new(), |e| format!("{e:.4}"));
        println!(
            "{},{:.3},{:.4},{:.3},{:.3},{},{:.4},{own}",
            r.release,
            r.drop_height_m,
            r.latency_s,
            r.tilt_front_deg,
            r.tilt_back_deg,
            r.success,
            r.energy_j
        );
    }
    let ok = rows.iter().filter(|r| r.success).count();
    let energy: f64 = rows.iter().map(|r| r.energy_j).sum();
    eprintln!(
        "oracle success (tilts <= {}°): {ok} / {} = {:.1} %, mean E {:.3} J ({} evaluations per start, {} starts) in {:.1} s",
        args.tilt,
        rows.len(),
        100.0 * ok as f64 / rows.len() as f64,
        energy / rows.len() as f64,
        args.evals,
        cfg.start_count(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}
