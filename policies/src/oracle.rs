//! The per-release oracle: for each robust release, the cheapest open-loop
//! table that lands it, found by CMA-ES with the release known. No policy
//! that reads sensors can beat it (the dynamics are deterministic), and
//! CMA-ES is no proof of optimality, so its success rate is a lower bound
//! on what is possible.
//!
//! A table is the commands the controller sends every control period. It
//! is flown the release's control latency late ([`cat_env::ServoTable::delayed`]),
//! as `CatEnv::step` applies them, so a table sent step by step is the
//! oracle's flight, and a policy's own commands flown so are its flight.
//!
//! Each release's table is kept as `release-IIIII.csv` beside its figures
//! in `release-IIIII.json` ([`OracleRelease`], the one type the writer and
//! every reader use). A release whose JSON is there is read back instead of
//! searched again, so a stopped search resumes where it was.

use crate::export::commands_table;
use crate::optimize::{optimize_table, OptimizeConfig};
use crate::search::Found;
use crate::LearnedPolicy;
use anyhow::{Context, Result};
use cat_env::vec_env::derive_seed;
use cat_env::{CatEnv, EnvConfig, Randomization, ServoTable};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// One release's best table, as `release-IIIII.json` holds it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OracleRelease {
    /// The release's index: its reset seed is `derive_seed(0, release)`.
    pub release: u64,
    /// The reset seed (the releases of `policies eval --preset robust --seed 0`).
    pub seed: u64,
    /// The release's centre-of-mass height, m.
    pub drop_height_m: f64,
    /// The release's control latency, s.
    pub latency_s: f64,
    /// The table's landing tilts, degrees.
    pub tilt_front_deg: f64,
    pub tilt_back_deg: f64,
    /// Both tilts within the search's bound.
    pub success: bool,
    /// The table's servo work, J.
    pub energy_j: f64,
    /// The E of the starting policy's own flight (its commands, flown the latency late), J.
    pub policy_energy_j: Option<f64>,
    /// Flights the search spent on this release.
    pub evaluations: usize,
}

/// A kept release's table, read back with its figures.
#[derive(Debug, Clone)]
pub struct KeptTable {
    pub row: OracleRelease,
    pub table: ServoTable,
    /// The JSON it was read from, for errors.
    pub path: PathBuf,
}

/// The file names of release `i` in a tables folder: its JSON and its CSV.
pub fn kept_paths(dir: &Path, i: u64) -> (PathBuf, PathBuf) {
    let json = dir.join(format!("release-{i:05}.json"));
    let csv = json.with_extension("csv");
    (json, csv)
}

/// Read one kept release: its JSON into [`OracleRelease`], its table beside it.
pub fn read_kept(json: &Path) -> Result<KeptTable> {
    let text =
        std::fs::read_to_string(json).with_context(|| format!("reading {}", json.display()))?;
    let row: OracleRelease =
        serde_json::from_str(&text).with_context(|| format!("reading {}", json.display()))?;
    let table = ServoTable::load(&json.with_extension("csv"))?;
    Ok(KeptTable {
        row,
        table,
        path: json.to_path_buf(),
    })
}

/// Every kept release in `dir` (each table that has its JSON: a release the
/// oracle finished), in release order.
pub fn load_tables(dir: &Path) -> Result<Vec<KeptTable>> {
    let mut kept = Vec::new();
    let entries = std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))?;
    for entry in entries {
        let path = entry?.path();
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned());
        let Some(index) = name
            .as_deref()
            .and_then(|n| n.strip_prefix("release-"))
            .and_then(|n| n.strip_suffix(".json"))
        else {
            continue;
        };
        let release: u64 = index
            .parse()
            .with_context(|| format!("{}: not a release number", path.display()))?;
        let k = read_kept(&path)?;
        anyhow::ensure!(
            k.row.release == release,
            "{}: its JSON says release {}",
            path.display(),
            k.row.release
        );
        kept.push(k);
    }
    kept.sort_by_key(|k| k.row.release);
    anyhow::ensure!(
        !kept.is_empty(),
        "{}: no release-*.json tables",
        dir.display()
    );
    Ok(kept)
}

/// What the oracle searches, and from where.
pub struct OracleConfig<'a> {
    /// Releases `0..releases`, the i-th reset with `derive_seed(0, i)`.
    pub releases: u64,
    /// CMA-ES evaluations per start.
    pub evals: usize,
    /// Success: both landing tilts within this, degrees.
    pub tilt_deg: f64,
    /// A learned policy: its own commands on each release are a start, and
    /// its control rate and time limit are the environment's.
    pub policy: Option<&'a LearnedPolicy>,
    /// Further starts, the same for every release.
    pub starts: Vec<ServoTable>,
    /// Keep each release here, and read back the releases kept already.
    pub tables: Option<&'a Path>,
}

impl OracleConfig<'_> {
    /// The robust releases' environment, at the policy's control rate.
    pub fn env_config(&self) -> EnvConfig {
        let mut cfg = EnvConfig {
            randomization: Randomization::ROBUST,
            ..EnvConfig::default()
        };
        if let Some(p) = self.policy {
            cfg.control_hz = p.meta.control_hz;
            cfg.max_time_s = p.meta.max_time_s;
        }
        cfg
    }

    /// Starts per release.
    pub fn start_count(&self) -> usize {
        self.starts.len() + self.policy.is_some() as usize
    }
}

/// Search every release (on the current rayon pool), keeping each as it is
/// found; `done` is called after each release.
pub fn run_oracle(cfg: &OracleConfig, done: impl Fn() + Sync) -> Result<Vec<OracleRelease>> {
    anyhow::ensure!(
        cfg.start_count() >= 1,
        "the oracle needs a start: --policy DIR or --start TABLE.csv"
    );
    if let Some(dir) = cfg.tables {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    (0..cfg.releases)
        .into_par_iter()
        .map(|i| {
            let row = search_release(cfg, i)?;
            done();
            Ok(row)
        })
        .collect()
}

/// Release `i`: read back when kept, else searched (and kept, the table first:
/// its JSON marks the release as done).
fn search_release(cfg: &OracleConfig, i: u64) -> Result<OracleRelease> {
    let kept = cfg.tables.map(|d| kept_paths(d, i));
    if let Some((json, _)) = kept.as_ref().filter(|(j, _)| j.exists()) {
        return Ok(read_kept(json)?.row);
    }
    let env_cfg = cfg.env_config();
    let seed = derive_seed(0, i);
    let mut env = CatEnv::new(env_cfg)?;
    let (_, info) = env.reset(Some(seed))?;
    let latency_s = env.sensor_errors().latency_periods / env_cfg.control_hz;
    let mut starts = cfg.starts.clone();
    let mut policy_energy_j = None;
    if let Some(policy) = cfg.policy {
        let (table, own) = commands_table(policy, &env_cfg, seed)?;
        policy_energy_j = Some(own.energy.total_j());
        starts.push(table);
    }
    let mut best: Option<Found<()>> = None;
    for (k, start) in starts.iter().enumerate() {
        let o = OptimizeConfig {
            tilt_deg: cfg.tilt_deg,
            evals: cfg.evals,
            period_s: 1.0 / env_cfg.control_hz,
            seed: seed ^ k as u64,
            max_step_s: env_cfg.max_step_s,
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
    let b = best.context("no start")?;
    let row = OracleRelease {
        release: i,
        seed,
        drop_height_m: info.release.com_height_m,
        latency_s,
        tilt_front_deg: b.summary.tilt_front_deg,
        tilt_back_deg: b.summary.tilt_back_deg,
        success: b.feasible,
        energy_j: b.summary.energy.total_j(),
        policy_energy_j,
        evaluations: starts.len() * cfg.evals,
    };
    if let Some((json, csv)) = kept {
        b.table.save(&csv)?;
        let text = serde_json::to_string_pretty(&row)?;
        cat_env::io::write_atomic(&json, text.as_bytes())?;
    }
    Ok(row)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::PaperSchedule;

    #[test]
    fn a_kept_release_is_read_back_not_searched_and_a_bad_json_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let cfg = OracleConfig {
            releases: 1,
            evals: 40,
            tilt_deg: 10.0,
            policy: None,
            starts: vec![PaperSchedule::baseline().to_table().unwrap()],
            tables: Some(dir.path()),
        };
        let first = run_oracle(&cfg, || {}).unwrap();
        assert_eq!(first[0].evaluations, 40);
        assert_eq!(first[0].seed, derive_seed(0, 0));
        // Read back: the same row, even with a different budget asked for.
        let again = run_oracle(
            &OracleConfig {
                evals: 10_000,
                ..cfg
            },
            || {},
        )
        .unwrap();
        assert_eq!(again, first);
        let kept = load_tables(dir.path()).unwrap();
        assert_eq!(kept.len(), 1);
        assert_eq!(kept[0].row, first[0]);
        let (json, _) = kept_paths(dir.path(), 0);
        std::fs::write(&json, "{\"release\": 0, \"seed\": \"zero\"}").unwrap();
        let err = format!("{:#}", load_tables(dir.path()).unwrap_err());
        assert!(err.contains("release-00000.json"), "{err}");
    }

    #[test]
    fn an_oracle_without_a_start_is_refused() {
        let cfg = OracleConfig {
            releases: 1,
            evals: 10,
            tilt_deg: 10.0,
            policy: None,
            starts: vec![],
            tables: None,
        };
        let err = run_oracle(&cfg, || {}).unwrap_err().to_string();
        assert!(err.contains("--policy"), "{err}");
    }
}
