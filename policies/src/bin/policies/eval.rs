//! `policies eval`: fly a policy on one release (its figures) or on many
//! (their distribution, a CSV, a histogram), optionally through the rapier
//! landing.

use crate::flags::{
    episode_config, outputs_first, parse_policy, spec_file, AfterTouchDown, Common, LandingFlags,
    PolicySpec,
};
use crate::output::{
    landing_stats_table, landing_table, print_json, stats_table, with_actor_inputs,
};
use anyhow::{bail, Result};
use cat_env::landing::{LandingConfig, LandingServos};
use cat_env::table::{fly_table, Ending};
use cat_env::{Preset, Release};
use cat_policies::evaluate::{
    episodes_csv_rows, evaluate_in_chunks, Actions, EvalStats, LandingStats, EPISODES_CSV_HEADER,
    LANDING_CSV_COLUMNS,
};
use cat_policies::report::EvalReport;
use cat_policies::{run_episode, RunOptions};
use clap::Args;
use std::path::PathBuf;

/// Evaluate a policy: one release (the model's figures) or many (their distribution).
#[derive(Args)]
pub struct EvalArgs {
    #[command(flatten)]
    spec: PolicySpec,
    /// No ground: fly to this time, s (the paper's studies use 0.65). Default: the 2 m drop to touch-down.
    #[arg(long, conflicts_with = "episodes")]
    free_fall: Option<f64>,
    /// Releases to evaluate (more than one: the distribution of the figures).
    #[arg(long, default_value_t = 1)]
    episodes: usize,
    /// Release preset: the model's exact release, or randomised ones.
    #[arg(long, value_enum, default_value_t = Preset::Paper)]
    preset: Preset,
    /// Seed of the releases (episode i uses a seed derived from it).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// A learned policy samples its actions instead of taking the mean.
    #[arg(long)]
    stochastic: bool,
    /// Evaluate a learned policy's actor with int8 weights, as `export --format c-net-int8` writes it.
    #[arg(long)]
    int8: bool,
    /// The preset's releases and servo spread without its sensor errors
    /// and latency (as `train --exact-sensors` trains).
    #[arg(long)]
    exact_sensors: bool,
    /// With --episodes: write one row per episode to this CSV file.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// With --episodes: write a PNG histogram of the landing tilt (worse half) here.
    #[arg(long)]
    histogram: Option<PathBuf>,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
    /// After touch-down: the flight ends there, or rapier3d simulates the
    /// landing on the ground (the JSON gains a `landing` object).
    #[arg(long, value_enum, default_value_t = AfterTouchDown::None, conflicts_with = "free_fall")]
    landing: AfterTouchDown,
    /// With --landing rapier: the servos hold the touch-down shape or follow the policy.
    #[arg(long, value_enum, default_value_t = LandingServos::Hold)]
    landing_servos: LandingServos,
    /// With --landing rapier: simulated time after touch-down, s.
    #[arg(long, default_value_t = 0.5)]
    landing_time: f64,
    /// With --landing rapier: rapier steps per 1/60 s frame.
    #[arg(long, default_value_t = 16)]
    landing_substeps: u32,
    /// With --landing rapier: the servos' stall torque at the servo shaft,
    /// N m (the legs get it through their gear). 1: a 52 g standard servo.
    #[arg(long, default_value_t = LandingConfig::default().stall_torque_nm)]
    landing_stall_torque: f64,
    /// With --landing rapier: the ground's (and the robot's) friction coefficient.
    #[arg(long, default_value_t = LandingConfig::default().friction)]
    landing_friction: f64,
    /// With --landing rapier: the natural frequency of rapier's contact
    /// spring, Hz (higher is a harder ground; docs/landing.md).
    #[arg(long, default_value_t = LandingConfig::default().contact_hz)]
    landing_contact_hz: f64,
    /// With --landing rapier: plot tilts, joint slips, ground force and kinetic energy after touch-down to this PNG.
    #[arg(long)]
    landing_plot: Option<PathBuf>,
    #[command(flatten)]
    common: Common,
}

/// The longest free fall, s: the paper's studies fly 0.65 s.
const MAX_FREE_FALL_S: f64 = 10.0;
/// The most releases one `eval` runs: a million take about a minute.
const MAX_EPISODES: usize = 1_000_000;

/// The flight's end: the drop to touch-down, or a free fall of `free_fall` s.
fn ending(free_fall: Option<f64>) -> Result<Ending> {
    match free_fall {
        None => Ok(Ending::DROP),
        Some(t) if t > 0.0 && t <= MAX_FREE_FALL_S => Ok(Ending::FreeFall { time_s: t }),
        Some(t) => bail!("--free-fall = {t} must be in (0, {MAX_FREE_FALL_S}] seconds"),
    }
}

/// Evaluate, as the arguments ask, and print the figures.
pub fn run(args: EvalArgs) -> Result<()> {
    let EvalArgs {
        spec,
        free_fall,
        episodes,
        preset,
        seed,
        stochastic,
        int8,
        exact_sensors,
        csv,
        histogram,
        json,
        landing,
        landing_servos,
        landing_time,
        landing_substeps,
        landing_stall_torque,
        landing_friction,
        landing_contact_hz,
        landing_plot,
        common,
    } = args;
    outputs_first(
        &[
            ("csv", csv.as_deref()),
            ("histogram", histogram.as_deref()),
            ("landing-plot", landing_plot.as_deref()),
        ],
        &[
            ("policy", spec_file(&spec.policy)),
            ("model", common.model.as_deref()),
        ],
    )?;
    anyhow::ensure!(
        (1..=MAX_EPISODES).contains(&episodes),
        "--episodes = {episodes} must be in [1, {MAX_EPISODES}]"
    );
    let landing = LandingFlags {
        after: landing,
        servos: landing_servos,
        time_s: landing_time,
        substeps: landing_substeps,
        stall_torque_nm: landing_stall_torque,
        friction: landing_friction,
        contact_hz: landing_contact_hz,
    }
    .config(landing_plot.is_some() && episodes == 1)?;
    anyhow::ensure!(
        landing_plot.is_none() || episodes == 1,
        "--landing-plot draws one release's landing: drop --episodes"
    );
    let given_model = common.model()?;
    let (policy, meta) = parse_policy(&spec, int8, &given_model)?;
    let mut cfg = episode_config(&common, given_model, preset, meta.as_ref());
    if exact_sensors {
        cfg.randomization = cfg.randomization.without_sensor_errors();
    }
    let model = cfg.model;
    let actions = match stochastic {
        true => Actions::Sampled,
        false => Actions::Mean,
    };
    let opts = RunOptions {
        trace: false,
        actions,
    };
    cfg.landing = landing;
    if episodes > 1 || csv.is_some() || histogram.is_some() {
        // A chunk at a time: only each release's figures (and CSV row) are kept.
        let bar = indicatif::ProgressBar::new(episodes as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:30} {pos}/{len} releases {per_sec} {eta}",
            )
            .expect("valid template"),
        );
        let mut flights = Vec::with_capacity(episodes);
        let header = match cfg.landing {
            Some(_) => EPISODES_CSV_HEADER.trim_end().to_string() + LANDING_CSV_COLUMNS + "\n",
            None => EPISODES_CSV_HEADER.to_string(),
        };
        let mut rows = csv.as_ref().map(|_| header);
        let mut landings = Vec::new();
        let clock = std::time::Instant::now();
        evaluate_in_chunks(
            policy.as_ref(),
            &cfg,
            episodes,
            seed,
            opts,
            |first, chunk| {
                if let Some(rows) = rows.as_mut() {
                    rows.push_str(&episodes_csv_rows(first, &chunk));
                }
                flights.extend(chunk.iter().map(|e| e.summary));
                landings.extend(chunk.iter().map(|e| e.landing().copied()));
                bar.inc(chunk.len() as u64);
                Ok(())
            },
        )?;
        bar.finish_and_clear();
        let wall_s = clock.elapsed().as_secs_f64();
        let threads = rayon::current_num_threads();
        if let (Some(p), Some(rows)) = (&csv, &rows) {
            cat_env::io::write_atomic(p, rows.as_bytes())?;
            eprintln!("wrote {}", p.display());
        }
        if let Some(p) = &histogram {
            let worst: Vec<f64> = flights
                .iter()
                .map(|s| s.tilt_front_deg.max(s.tilt_back_deg))
                .collect();
            let title = format!("Landing tilt, worse half, {episodes} releases ({preset})");
            cat_policies::plot::histogram(p, &title, "landing tilt (deg)", &worst, 36)?;
            eprintln!("wrote {}", p.display());
        }
        let stats = EvalStats::of_flights(&flights);
        let landed = cfg.landing.and_then(|_| LandingStats::of(&landings));
        if json {
            // The statistics in their fields' order, then the landings.
            #[derive(serde::Serialize)]
            struct Report {
                #[serde(flatten)]
                stats: EvalStats,
                #[serde(skip_serializing_if = "Option::is_none")]
                landing: Option<LandingStats>,
                /// Wall time of the releases' flights and landings, s.
                wall_s: f64,
                /// Threads they ran on.
                threads: usize,
            }
            let report = Report {
                stats,
                landing: landed,
                wall_s,
                threads,
            };
            print_json(with_actor_inputs(
                serde_json::to_value(report)?,
                meta.as_ref(),
            ))?;
        } else {
            if let (Some(l), Some(c)) = (landed, cfg.landing) {
                // The headline: does it stand, and beside it, did it fly.
                println!(
                    "on its feet: {:.1} % of {episodes} releases, {} s after touch-down at {} N m (flight success {:.1} %)",
                    100.0 * l.on_feet_rate,
                    c.duration_s,
                    c.stall_torque_nm,
                    100.0 * stats.flight_success_rate
                );
            }
            print!("{}", stats_table(&stats));
            if let Some(l) = landed {
                print!("{}", landing_stats_table(&l));
            }
            println!("{episodes} releases in {wall_s:.1} s on {threads} threads");
        }
        return Ok(());
    }
    let seed = cat_env::vec_env::derive_seed(seed, 0);
    if cfg.landing.is_some() {
        let episode = run_episode(policy.as_ref(), &cfg, seed, RunOptions::default())?;
        let report = *episode.landing().ok_or_else(|| {
            anyhow::anyhow!("the flight did not touch down by {} s", cfg.max_time_s)
        })?;
        if let Some(p) = &landing_plot {
            cat_policies::plot::landing(p, &episode.landing_trace)?;
            eprintln!("wrote {}", p.display());
        }
        let flight = EvalReport::from(&episode.summary);
        if json {
            let mut v = serde_json::to_value(flight)?;
            v["landing"] = serde_json::to_value(report)?;
            print_json(with_actor_inputs(v, meta.as_ref()))?;
        } else {
            print!("{}", flight.to_table());
            print!("{}", landing_table(&report));
        }
        return Ok(());
    }
    let summary = match (policy.as_table(), free_fall) {
        (Some(table), Some(_)) if preset == Preset::Paper => {
            fly_table(
                &model,
                &Release::paper(),
                table,
                ending(free_fall)?,
                common.max_step,
            )?
            .0
        }
        (_, Some(_)) => bail!("--free-fall needs an open-loop table on the paper preset"),
        _ => run_episode(policy.as_ref(), &cfg, seed, opts)?.summary,
    };
    let report = EvalReport::from(&summary);
    if json {
        print_json(with_actor_inputs(
            serde_json::to_value(report)?,
            meta.as_ref(),
        ))?;
    } else {
        print!("{}", report.to_table());
    }
    Ok(())
}
