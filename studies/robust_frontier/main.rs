//! Success against energy for every robust run that was evaluated on the
//! usual 1000 unseen releases (`policies eval --preset robust --episodes 1000
//! --seed 12345 --json`), beside the per-release oracle's tables. It reads
//! the recipe's seeds (`results/train_robust/seeds/`), the steps towards it
//! (`studies/robust_recipe/ablation/`), PPO alone's seeds and ablations
//! (`studies/robust_ppo_alone/`), the oracles of `studies/robust_frontier/oracle_exact_state.csv`
//! and `results/robust_oracle_tables/`, and draws
//! `studies/robust_frontier/frontier.png`.
//!
//! `cargo run --release -p studies --bin robust_frontier`

use anyhow::{Context, Result};
use cat_policies::oracle::load_tables;
use cat_policies::plot::{line_chart, Series};
use std::path::Path;

/// (mean E in J, success in %) of one `eval --json` file.
fn point(path: &Path) -> Result<(f64, f64)> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let v: serde_json::Value = serde_json::from_str(&text)?;
    let e = v["energy_j"]["mean"].as_f64().context("no energy_j.mean")?;
    let s = v["flight_success_rate"]
        .as_f64()
        .context("no flight_success_rate")?;
    Ok((e, 100.0 * s))
}

/// The evaluations in `dir` whose run name (the file name before
/// `.eval.json`) `keep` accepts.
fn points(dir: &Path, keep: impl Fn(&str) -> bool) -> Result<Vec<(f64, f64)>> {
    let mut names: Vec<_> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().into_owned()))
        .filter(|n| n.strip_suffix(".eval.json").is_some_and(&keep))
        .collect();
    names.sort();
    names.iter().map(|n| point(&dir.join(n))).collect()
}

/// One series of markers for each (file-name prefix, label) of `groups`
/// among the evaluations in `dir`, then one of every other run there,
/// labelled `rest`.
fn grouped(
    dir: &Path,
    groups: &[(&str, &'static str)],
    rest: &'static str,
) -> Result<Vec<Series<'static>>> {
    let series = |label, points| Series {
        label,
        points,
        markers_only: true,
    };
    let mut out = Vec::new();
    for (prefix, label) in groups {
        out.push(series(label, points(dir, |n| n.starts_with(prefix))?));
    }
    let others = points(dir, |n| !groups.iter().any(|(p, _)| n.starts_with(p)))?;
    out.push(series(rest, others));
    Ok(out)
}

/// The runs of the imitation recipe's `ablation/` drawn as one series each.
const IMITATION_GROUPS: [(&str, &str); 2] = [
    (
        "recipe12m",
        "the first imitation recipe: 12M steps, energy 1/J, the term falling, seeds 1-5",
    ),
    (
        "energy_end",
        "imitation: the energy weight rising to 2.5-5/J, the term held or not, seed 1",
    ),
];

/// The runs of PPO alone's `ablation/` drawn as one series each: (file-name
/// prefix, label).
const GROUPS: [(&str, &str); 9] = [
    (
        "precise_weight5_seed",
        "one-sided, 12M, sharp term 5, seeds 1-5",
    ),
    (
        "precise_weight20_seed",
        "one-sided, 12M, sharp term 20, seeds 1-5",
    ),
    (
        "precise_weight40_seed",
        "one-sided, 12M, sharp term 40, seeds 1-5",
    ),
    ("steps24m_seed", "one-sided, 24M, sharp term 40, seeds 1-5"),
    ("canonical_seed", "canonical side, 12M, seeds 1-5"),
    (
        "energy_end2_seed",
        "PPO alone, energy to 2 per J, seeds 1-5",
    ),
    ("epochs3_seed", "PPO alone, 3 epochs a rollout"),
    ("hidden96_seed", "PPO alone, 96-wide layers"),
    ("critic64_seed", "PPO alone, a 64-wide critic"),
];

fn main() -> Result<()> {
    let top = Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the workspace")
        .to_path_buf();
    let ppo = top.join("studies/robust_ppo_alone");
    let ppo_recipe = points(&ppo.join("seeds"), |_| true)?;
    let oracle = {
        let text =
            std::fs::read_to_string(top.join("studies/robust_frontier/oracle_exact_state.csv"))?;
        let rows: Vec<Vec<String>> = text
            .lines()
            .skip(1)
            .map(|l| l.split(',').map(str::to_string).collect())
            .collect();
        let wins: Vec<f64> = rows
            .iter()
            .filter(|r| r[4] == "true")
            .map(|r| r[5].parse().unwrap())
            .collect();
        let e = wins.iter().sum::<f64>() / wins.len() as f64;
        vec![(e, 100.0 * wins.len() as f64 / rows.len() as f64)]
    };
    let series = |label, points| Series {
        label,
        points,
        markers_only: true,
    };
    // The oracle that flies its tables the release's latency late, from the
    // committed policy, tilts within 5° (docs/imitation.md).
    let late_oracle = {
        let kept = load_tables(&top.join("results/robust_oracle_tables"))?;
        let wins: Vec<f64> = kept
            .iter()
            .filter(|k| k.row.success)
            .map(|k| k.row.energy_j)
            .collect();
        let e = wins.iter().sum::<f64>() / wins.len() as f64;
        vec![(e, 100.0 * wins.len() as f64 / kept.len() as f64)]
    };
    let mut runs = vec![series(
        "the recipe: imitating the oracle's tables, 16M steps, energy to 4/J, seeds 1-5",
        points(&top.join("results/train_robust/seeds"), |_| true)?,
    )];
    runs.extend(grouped(
        &top.join("studies/robust_recipe/ablation"),
        &IMITATION_GROUPS,
        "imitation: the clone alone, 6M-step runs, 701 tables, std 0.14 (docs/imitation.md)",
    )?);
    runs.push(series(
        "PPO alone: canonical side, 24M steps, seeds 1-5",
        ppo_recipe,
    ));
    // Every other run of PPO alone: one seed of one change each.
    runs.extend(grouped(
        &ppo.join("ablation"),
        &GROUPS,
        "other single runs (ablation/README.md)",
    )?);
    runs.push(series(
        "oracle: a table per release, exact state (mean E of its successes)",
        oracle,
    ));
    runs.push(series(
        "oracle, the release's latency, tilts ≤ 5°, from PPO alone's seed 1",
        late_oracle,
    ));
    let out = top.join("studies/robust_frontier/frontier.png");
    line_chart(
        &out,
        "Robust releases: success against energy, every evaluated run",
        "mean E over 1000 releases (J)",
        "success, both tilts ≤ 10° and landing-ready (%)",
        &runs,
    )?;
    println!("wrote {}", out.display());
    Ok(())
}
