//! How many `robust` releases can succeed at all? For each release (the same
//! ones `policies eval --preset robust --seed 0` draws), an open-loop table is
//! optimised for that very release by CMA-ES: an oracle that knows the
//! release, which no policy reading sensors can beat (the dynamics are
//! deterministic). CMA-ES is not a proof of optimality, so the oracle's success
//! rate is a lower bound on what is possible, and an estimate of it.
//!
//! Starts: the cheapest tune-paper schedule and its mirror image, and, given a
//! learned policy, the table of its own commands on that release.
//!
//! `cargo run --release --example robust_oracle -- [releases] [evals per start] [policy dir]`

use cat_env::vec_env::derive_seed;
use cat_env::{CatEnv, EnvConfig, Randomization};
use cat_policies::export::commands_table;
use cat_policies::optimize::{optimize_table, OptimizeConfig};
use cat_policies::paper::PaperSchedule;
use cat_policies::LearnedPolicy;
use rayon::prelude::*;
use std::path::Path;

/// One release's best: index, drop height (m), tilts F and B (°), success, E (J).
type Row = (u64, f64, f64, f64, bool, f64);

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().map(|a| a.parse()).transpose()?.unwrap_or(100);
    let evals: usize = args
        .next()
        .map(|a| a.parse())
        .transpose()?
        .unwrap_or(20_000);
    let learned = args
        .next()
        .map(|dir| LearnedPolicy::load(Path::new(&dir)))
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
        // The policy's own control rate and time limit.
        cfg.control_hz = p.meta.control_hz;
        cfg.max_time_s = p.meta.max_time_s;
    }
    let starts = 2 + learned.is_some() as usize;
    let rows: Vec<anyhow::Result<Row>> = (0..n)
        .into_par_iter()
        .map(|i| {
            let seed = derive_seed(0, i as u64);
            let mut env = CatEnv::new(cfg)?;
            let (_, info) = env.reset(Some(seed))?;
            let mut tables = vec![tuned.clone(), mirror.clone()];
            if let Some(policy) = &learned {
                // The policy's own commands on this release.
                tables.push(commands_table(policy, &cfg, seed)?.0);
            }
            let mut best: Option<cat_policies::search::Found<()>> = None;
            for (k, start) in tables.iter().enumerate() {
                let o = OptimizeConfig {
                    tilt_deg: 10.0,
                    evals,
                    period_s: 0.02,
                    seed: seed ^ k as u64,
                    max_step_s: cfg.max_step_s,
                    release: info.release,
                    land: false,
                };
                let found = optimize_table(&info.model, start, &o)?;
                let better = match &best {
                    None => true,
                    Some(b) => {
                        (found.feasible && !b.feasible)
                            || (found.feasible == b.feasible
                                && found.summary.energy.total_j() < b.summary.energy.total_j())
                    }
                };
                if better {
                    best = Some(found);
                }
            }
            let b = best.expect("at least two starts");
            Ok((
                i as u64,
                info.release.com_height_m,
                b.summary.tilt_front_deg,
                b.summary.tilt_back_deg,
                b.feasible,
                b.summary.energy.total_j(),
            ))
        })
        .collect();
    println!("release,drop_height_m,tilt_front_deg,tilt_back_deg,success,energy_j");
    let mut ok = 0;
    for r in &rows {
        let (i, h, tf, tb, s, e) = r.as_ref().map_err(|e| anyhow::anyhow!("{e:#}"))?;
        ok += *s as usize;
        println!("{i},{h:.3},{tf:.3},{tb:.3},{s},{e:.4}");
    }
    eprintln!(
        "oracle success: {ok} / {n} = {:.1} % ({evals} evaluations per start, {starts} starts)",
        100.0 * ok as f64 / n as f64
    );
    Ok(())
}
