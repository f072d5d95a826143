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
use cat_policies::evaluate::run_episode;
use cat_policies::paper::PaperSchedule;
use cat_policies::search::{optimize_table, OptimizeConfig};
use cat_policies::{LearnedPolicy, Policy, ServoTable};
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
    let learned: Option<Box<dyn Policy>> = args
        .next()
        .map(|dir| -> anyhow::Result<Box<dyn Policy>> {
            Ok(Box::new(LearnedPolicy::load(Path::new(&dir))?))
        })
        .transpose()?;
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(
        root.join("results/tune_paper_5deg.json"),
    )?)?;
    let tuned: PaperSchedule = serde_json::from_value(json["parameters"].clone())?;
    let tuned = tuned.to_table()?;
    // Its mirror image: both twists the other way round.
    let mirror = tuned.mirrored();
    let cfg = EnvConfig {
        randomization: Randomization::ROBUST,
        ..EnvConfig::default()
    };
    let starts = 2 + learned.is_some() as usize;
    let rows: Vec<anyhow::Result<Row>> = (0..n)
        .into_par_iter()
        .map(|i| {
            let seed = derive_seed(0, i as u64);
            let mut env = CatEnv::new(cfg)?;
            let (_, info) = env.reset(Some(seed))?;
            let mut tables = vec![tuned.clone(), mirror.clone()];
            if let Some(policy) = &learned {
                // The policy's own commands on this release, one row per control step.
                let episode = run_episode(policy.as_ref(), &cfg, seed, true)?;
                let (times, rates) = episode.trace.iter().map(|p| (p.t_s, p.servo_rates)).unzip();
                tables.push(ServoTable::new(times, rates)?);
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
