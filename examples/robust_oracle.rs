//! How many `robust` releases can succeed at all? For each release (the same
//! ones `policies eval --preset robust --seed 0` draws), an open-loop table is
//! optimised for that very release by CMA-ES: an oracle that knows the
//! release, which no policy reading sensors can beat (the dynamics are
//! deterministic). CMA-ES is not a proof of optimality, so the oracle's success
//! rate is a lower bound on what is possible, and an estimate of it.
//!
//! The table is the commands the controller sends, every 20 ms: it is flown
//! the release's control latency late ([`cat_env::ServoTable::delayed`]), as
//! `CatEnv::step` would apply them. So a learned policy's own commands on a
//! release, flown so, are its own flight (tested in `optimize`), and a table
//! found here, sent step by step, is the oracle's flight.
//!
//! Starts: the cheapest tune-paper schedule and its mirror image (unless
//! `--policy-start-only`), and, given `--policy`, the table of that policy's
//! own commands on the release.
//!
//! With `--tables DIR`, each release's best table is kept as
//! `release-IIIII.csv` beside its figures in `release-IIIII.json`, and a
//! release whose JSON is there already is read back instead of searched
//! again: a stopped run resumes where it was.
//!
//! `cargo run --release --example robust_oracle -- --releases 100 --evals 15000 --policy DIR [--tables DIR]`

use cat_env::vec_env::derive_seed;
use cat_env::{CatEnv, EnvConfig, Randomization};
use cat_policies::export::commands_table;
use cat_policies::optimize::{optimize_table, OptimizeConfig};
use cat_policies::paper::PaperSchedule;
use cat_policies::LearnedPolicy;
use clap::Parser;
use rayon::prelude::*;
use std::path::{Path, PathBuf};

#[derive(Parser)]
struct Args {
    /// Releases, the i-th reset with `derive_seed(0, i)`.
    #[arg(long, default_value_t = 100)]
    releases: u64,
    /// CMA-ES evaluations per start.
    #[arg(long, default_value_t = 15_000)]
    evals: usize,
    /// A learned policy: its own commands on each release are a start, and
    /// its control rate and time limit are the env's.
    #[arg(long)]
    policy: Option<PathBuf>,
    /// Start from the policy's commands alone.
    #[arg(long, requires = "policy")]
    policy_start_only: bool,
    /// Keep each release's best table and figures here, and resume from them.
    #[arg(long)]
    tables: Option<PathBuf>,
    /// Success: both halves' landing tilts within this, degrees. Below the
    /// evaluation's 10°, it leaves a margin for a policy that imitates the
    /// tables.
    #[arg(long, default_value_t = 10.0)]
    tilt: f64,
}

/// One release's best, as the JSON beside its table holds it.
#[derive(serde::Serialize, serde::Deserialize)]
struct Row {
    release: u64,
    seed: u64,
    drop_height_m: f64,
    latency_s: f64,
    tilt_front_deg: f64,
    tilt_back_deg: f64,
    success: bool,
    energy_j: f64,
    /// The E of the policy's own flight (its commands, flown the latency late), J.
    policy_energy_j: Option<f64>,
    evaluations: usize,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let learned = args
        .policy
        .as_deref()
        .map(LearnedPolicy::load)
        .transpose()?;
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(
        root.join("results/tune_paper_5deg.json"),
    )?)?;
    let tuned: PaperSchedule = serde_json::from_value(json["parameters"].clone())?;
    let tuned = tuned.to_table()?;
    // Its mirror image: both twists the other way round.
    let mirror = tuned.mirrored();
    let mut cfg = EnvConfig {
        randomization: Randomization::ROBUST,
        ..EnvConfig::default()
    };
    if let Some(p) = &learned {
        cfg.control_hz = p.meta.control_hz;
        cfg.max_time_s = p.meta.max_time_s;
    }
    if let Some(dir) = &args.tables {
        std::fs::create_dir_all(dir)?;
    }
    let schedules = if args.policy_start_only {
        vec![]
    } else {
        vec![tuned, mirror]
    };
    let starts = schedules.len() + learned.is_some() as usize;
    let rows: Vec<anyhow::Result<Row>> = (0..args.releases)
        .into_par_iter()
        .map(|i| {
            let kept = args
                .tables
                .as_ref()
                .map(|d| d.join(format!("release-{i:05}.json")));
            if let Some(path) = kept.as_ref().filter(|p| p.exists()) {
                let text = std::fs::read_to_string(path)?;
                return serde_json::from_str(&text)
                    .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()));
            }
            let seed = derive_seed(0, i);
            let mut env = CatEnv::new(cfg)?;
            let (_, info) = env.reset(Some(seed))?;
            let latency_s = env.sensor_errors().latency_periods / cfg.control_hz;
            let mut tables = schedules.clone();
            let mut policy_energy_j = None;
            if let Some(policy) = &learned {
                let (table, own) = commands_table(policy, &cfg, seed)?;
                policy_energy_j = Some(own.energy.total_j());
                tables.push(table);
            }
            let mut best: Option<cat_policies::search::Found<()>> = None;
            for (k, start) in tables.iter().enumerate() {
                let o = OptimizeConfig {
                    tilt_deg: args.tilt,
                    evals: args.evals,
                    period_s: 1.0 / cfg.control_hz,
                    seed: seed ^ k as u64,
                    max_step_s: cfg.max_step_s,
                    release: info.release,
                    land: false,
                    delay_s: latency_s,
                };
                let found = optimize_table(&info.model, start, &o)?;
                let better = best.as_ref().is_none_or(|b| {
                    (found.feasible && !b.feasible)
                        || (found.feasible == b.feasible
                            && found.summary.energy.total_j() < b.summary.energy.total_j())
                });
                if better {
                    best = Some(found);
                }
            }
            let b = best.ok_or_else(|| anyhow::anyhow!("no start: give --policy"))?;
            let row = Row {
                release: i,
                seed,
                drop_height_m: info.release.com_height_m,
                latency_s,
                tilt_front_deg: b.summary.tilt_front_deg,
                tilt_back_deg: b.summary.tilt_back_deg,
                success: b.feasible,
                energy_j: b.summary.energy.total_j(),
                policy_energy_j,
                evaluations: starts * args.evals,
            };
            if let Some(path) = kept {
                // The table first: a JSON marks a release as done.
                b.table.save(&path.with_extension("csv"))?;
                let text = serde_json::to_string_pretty(&row)?;
                cat_env::io::write_atomic(&path, text.as_bytes())?;
            }
            Ok(row)
        })
        .collect();
    println!("release,drop_height_m,latency_s,tilt_front_deg,tilt_back_deg,success,energy_j,policy_energy_j");
    let mut ok = 0;
    let mut energy = 0.0;
    for r in &rows {
        let r = r.as_ref().map_err(|e| anyhow::anyhow!("{e:#}"))?;
        ok += r.success as usize;
        energy += r.energy_j;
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
    let n = rows.len();
    eprintln!(
        "oracle success (tilts <= {}°): {ok} / {n} = {:.1} %, mean E {:.3} J ({} evaluations per start, {starts} starts)",
        args.tilt,
        100.0 * ok as f64 / n as f64,
        energy / n as f64,
        args.evals,
    );
    Ok(())
}
