//! `policies`: evaluate schedules, reproduce the paper's studies, tune and
//! optimise open-loop schedules.

use anyhow::{bail, Context, Result};
use cat_env::landing::{LandingConfig, LandingReport, LandingServos};
use cat_env::table::{fly_table, Ending};
use cat_env::{ActionMode, EnvConfig, Preset, Release, RobotModel, ServoTable};
use cat_policies::evaluate::{
    episodes_csv_rows, evaluate_in_chunks, Actions, Distribution, EvalStats, LandingStats,
    EPISODES_CSV_HEADER, LANDING_CSV_COLUMNS,
};
use cat_policies::learned::CheckpointMeta;
use cat_policies::optimize::{
    land_in_rapier, optimize_from_nothing, optimize_table, OptimizeConfig,
};
use cat_policies::report::EvalReport;
use cat_policies::search::{tune_paper, Found, TuneConfig};
use cat_policies::{run_episode, LearnedPolicy, PaperSchedule, Policy, RunOptions};
use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "policies",
    version,
    about = "Schedules and policies for the free-falling cat robot"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Args, Clone)]
struct Common {
    /// Robot model TOML (default: the paper robot of docs/model.md).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Largest RK4 step of the flight solver, s.
    #[arg(long, default_value_t = cat_env::flight::DEFAULT_MAX_STEP_S)]
    max_step: f64,
}

/// Which policy to fly.
#[derive(Args)]
struct PolicySpec {
    /// `paper` (the paper's schedule for --beta, --leg-rate), `table:FILE.csv`, or a run folder of `train`.
    #[arg(long, default_value = "paper")]
    policy: String,
    /// Swing angle β of the paper schedule, degrees.
    #[arg(long, default_value_t = 60.0)]
    beta: f64,
    /// Leg joint rate ω_L of the paper schedule, rad/s.
    #[arg(long, default_value_t = 8.0)]
    leg_rate: f64,
}

impl Common {
    /// The robot model, once the shared flags are checked.
    fn model(&self) -> Result<RobotModel> {
        use cat_env::flight::{MAX_STEP_S, MIN_STEP_S};
        bounded("max-step", self.max_step, MIN_STEP_S, MAX_STEP_S)?;
        match &self.model {
            Some(p) => {
                RobotModel::load(p).with_context(|| format!("loading robot model {}", p.display()))
            }
            None => Ok(RobotModel::paper()),
        }
    }
}

#[derive(Subcommand)]
enum Command {
    /// Evaluate a policy: one release (the model's figures) or many (their distribution).
    #[command(allow_negative_numbers = true)]
    Eval {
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
        /// With --landing rapier: plot tilts, joint slips, ground force and kinetic energy after touch-down to this PNG.
        #[arg(long)]
        landing_plot: Option<PathBuf>,
        #[command(flatten)]
        common: Common,
    },
    /// Draw one release of a policy, from release to rest, as a GIF.
    #[command(allow_negative_numbers = true)]
    Animate {
        #[command(flatten)]
        spec: PolicySpec,
        /// Release preset: the model's exact release, or randomised ones.
        #[arg(long, value_enum, default_value_t = Preset::Paper)]
        preset: Preset,
        /// Seed of the release (as `eval --seed` for one episode).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// After touch-down: the animation ends there, or goes on through the rapier landing.
        #[arg(long, value_enum, default_value_t = AfterTouchDown::Rapier)]
        landing: AfterTouchDown,
        /// With --landing rapier: the servos hold the touch-down shape or follow the policy.
        #[arg(long, value_enum, default_value_t = LandingServos::Hold)]
        landing_servos: LandingServos,
        /// With --landing rapier: simulated time after touch-down, s.
        #[arg(long, default_value_t = 1.0)]
        landing_time: f64,
        /// With --landing rapier: the servos' stall torque at the servo shaft, N m.
        #[arg(long, default_value_t = LandingConfig::default().stall_torque_nm)]
        landing_stall_torque: f64,
        /// Frames per second of real time (GIF delays are whole 1/100 s: 25 and 50 are exact).
        #[arg(long, default_value_t = 25.0)]
        fps: f64,
        /// Frame width and height, pixels.
        #[arg(long, num_args = 2, value_names = ["W", "H"], default_values_t = [480, 600])]
        size: Vec<usize>,
        /// The GIF to write (atomically).
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        common: Common,
    },
    /// Export a trained policy for the robot's STM32 firmware.
    #[command(allow_negative_numbers = true)]
    Export {
        /// A run folder of `train` (or one of its checkpoint folders).
        #[arg(long)]
        policy: PathBuf,
        /// What to write.
        #[arg(long, value_enum)]
        format: ExportFormat,
        /// Output file (written atomically).
        #[arg(long)]
        out: PathBuf,
        /// Flash budget of the open-loop table arrays, bytes.
        #[arg(long, default_value_t = 1024)]
        flash_budget: usize,
        /// Emit hobby-servo pulse widths too: pulse centre, µs (needs --pulse-us-per-rad-s).
        #[arg(long, requires = "pulse_us_per_rad_s")]
        pulse_center_us: Option<f64>,
        /// Pulse width per rad/s of servo rate, µs.
        #[arg(long, requires = "pulse_center_us")]
        pulse_us_per_rad_s: Option<f64>,
        /// Shortest and longest pulse, µs.
        #[arg(long, default_value_t = 1000.0)]
        pulse_min_us: f64,
        #[arg(long, default_value_t = 2000.0)]
        pulse_max_us: f64,
        /// With --format c, csv or json: write the table of the policy's episode
        /// on the model's exact drop even though the policy was trained on
        /// randomised releases (flown open loop, it succeeds on that release only).
        #[arg(long)]
        open_loop: bool,
    },
    /// The paper's Section III studies on the exact model: CSV, PNG and summary.md.
    #[command(allow_negative_numbers = true)]
    Sweep {
        /// Output folder.
        #[arg(long, default_value = "results/sweep")]
        out: PathBuf,
        #[command(flatten)]
        common: Common,
    },
    /// Search the paper's family of schedules for the cheapest successful landing.
    #[command(allow_negative_numbers = true)]
    TunePaper {
        /// Independent restarts of the search.
        #[arg(long, default_value_t = 12)]
        restarts: usize,
        /// Evaluations per restart.
        #[arg(long, default_value_t = 1500)]
        evals: usize,
        #[command(flatten)]
        search: SearchArgs,
        #[command(flatten)]
        common: Common,
    },
    /// CMA-ES on the open-loop table itself (a row per 20 ms), from the best tune-paper schedule.
    #[command(allow_negative_numbers = true)]
    Optimize {
        /// Total release evaluations (about 0.1 ms each; the default takes about 140 s on 2 cores).
        #[arg(long, default_value_t = 800_000)]
        evals: usize,
        /// Polish this table only, instead of searching from nothing (restarts on smooth tables, then the polish).
        #[arg(long)]
        start: Option<PathBuf>,
        /// Roll of the release away from upside down, degrees (the robust preset's attitudes: ±45).
        #[arg(long, default_value_t = 0.0)]
        roll: f64,
        /// Pitch of the release, degrees (robust: ±20).
        #[arg(long, default_value_t = 0.0)]
        pitch: f64,
        /// Write the convergence (evaluations, best cost in J) as CSV here.
        #[arg(long)]
        convergence: Option<PathBuf>,
        /// Also stop every servo by touch-down, then land the table in rapier3d for 1 s
        /// (servos holding, default stall torque) and report whether it ends on its feet.
        #[arg(long)]
        land: bool,
        /// With --land: the servos' stall torque in the rapier check, N m (1: a 52 g standard servo).
        #[arg(long, default_value_t = LandingConfig::default().stall_torque_nm, requires = "land")]
        land_stall_torque: f64,
        /// Row period of the table, s.
        #[arg(long, default_value_t = 0.02)]
        period: f64,
        #[command(flatten)]
        search: SearchArgs,
        #[command(flatten)]
        common: Common,
    },
}

/// What happens after touch-down in `eval`.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum AfterTouchDown {
    /// The flight ends at touch-down.
    None,
    /// rapier3d simulates the landing.
    Rapier,
}

/// The landing flags of `eval` and `animate`.
struct LandingFlags {
    after: AfterTouchDown,
    servos: LandingServos,
    time_s: f64,
    substeps: u32,
    stall_torque_nm: f64,
    friction: f64,
}

impl LandingFlags {
    /// The rapier landing they ask for (None: the flight ends at touch-down),
    /// every flag checked against its bound whether it is used or not.
    fn config(&self, record_trace: bool) -> Result<Option<LandingConfig>> {
        bounded("landing-time", self.time_s, 0.0, 10.0)?;
        bounded("landing-substeps", self.substeps as f64, 1.0, 256.0)?;
        bounded("landing-stall-torque", self.stall_torque_nm, 0.01, 100.0)?;
        bounded("landing-friction", self.friction, 0.0, 10.0)?;
        Ok(
            (self.after == AfterTouchDown::Rapier).then(|| LandingConfig {
                duration_s: self.time_s,
                substeps: self.substeps,
                servos: self.servos,
                stall_torque_nm: self.stall_torque_nm,
                friction: self.friction,
                record_trace,
                ..LandingConfig::default()
            }),
        )
    }
}

/// The firmware export's formats.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ExportFormat {
    /// The open-loop table as a C99 header.
    C,
    /// The open-loop table as the CSV `eval --policy table:` reads.
    Csv,
    /// The open-loop table as JSON.
    Json,
    /// The closed-loop actor in C, float32.
    CNet,
    /// The closed-loop actor in C, int8 weights.
    CNetInt8,
}

/// What `tune-paper` and `optimize` share.
#[derive(Args, Clone)]
struct SearchArgs {
    /// Tilt bound for success, degrees (both halves).
    #[arg(long, default_value_t = 1.0)]
    tilt: f64,
    /// Random seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Write the best schedule as a servo table CSV.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Release height of the centre of mass, m (the model's drop: 2).
    #[arg(long, default_value_t = 2.0)]
    height: f64,
    /// Print one JSON object (the eval figures, feasibility and, for tune-paper, the parameters).
    #[arg(long)]
    json: bool,
}

/// The env config for flying a policy on `preset`: a learned policy (`meta`)
/// flies the robot and control rate it was trained on.
fn episode_config(
    common: &Common,
    given_model: RobotModel,
    preset: Preset,
    meta: Option<&CheckpointMeta>,
) -> EnvConfig {
    let mut cfg = EnvConfig::for_preset(preset, given_model, ActionMode::ServoRates);
    cfg.max_step_s = common.max_step;
    if let Some(meta) = meta {
        cfg.control_hz = meta.control_hz;
        cfg.max_time_s = meta.max_time_s;
        match &common.model {
            None => cfg.model = meta.model,
            Some(p) if meta.model != given_model => eprintln!(
                "warning: the policy was trained on another robot than {}: flying that one",
                p.display()
            ),
            Some(_) => {}
        }
        if meta.preset != preset {
            eprintln!(
                "note: the policy was trained on the `{}` preset, evaluated on `{preset}`",
                meta.preset
            );
        }
    }
    cfg
}

/// A policy from its command-line spec, and the checkpoint's metadata when
/// it is a learned one. What flying it will assume is said on stderr.
fn parse_policy(
    spec: &PolicySpec,
    int8: bool,
    model: &RobotModel,
) -> Result<(Box<dyn Policy>, Option<CheckpointMeta>)> {
    let PolicySpec {
        policy: spec,
        beta: beta_deg,
        leg_rate,
    } = spec;
    let (spec, beta_deg, leg_rate) = (spec.as_str(), *beta_deg, *leg_rate);
    let learned = |path: &std::path::Path| {
        LearnedPolicy::load(path).with_context(|| format!("loading the policy of {spec}"))
    };
    let path = std::path::Path::new(spec);
    if int8 {
        anyhow::ensure!(
            path.is_dir(),
            "--int8 needs a run folder of `train`: {spec}"
        );
        let p = learned(path)?;
        let meta = p.meta.clone();
        return Ok((Box::new(cat_policies::export::int8_policy(&p)), Some(meta)));
    }
    let table = if spec == "paper" {
        let [lo, hi] = model.limits.leg_swing_rad.map(f64::to_degrees);
        anyhow::ensure!(
            (lo..=hi).contains(&beta_deg),
            "--beta = {beta_deg} must be in [{lo}, {hi}] degrees, the legs' swing range"
        );
        PaperSchedule::paper(beta_deg.to_radians(), leg_rate).to_table()?
    } else if let Some(file) = spec.strip_prefix("table:") {
        ServoTable::load(std::path::Path::new(file))
            .with_context(|| format!("reading servo table {file}"))?
    } else if path.is_dir() {
        let p = learned(path)?;
        let meta = p.meta.clone();
        return Ok((Box::new(p), Some(meta)));
    } else {
        bail!("unknown policy `{spec}`: use `paper`, `table:FILE.csv` or a run folder of `train`")
    };
    for line in table.assumptions(model) {
        eprintln!("warning: {line}");
    }
    Ok((Box::new(table), None))
}

/// Refuse `value` outside `[lo, hi]`, naming the flag (NaN is outside).
fn bounded(flag: &str, value: f64, lo: f64, hi: f64) -> Result<()> {
    anyhow::ensure!(
        (lo..=hi).contains(&value),
        "--{flag} = {} must be in [{}, {}]",
        cat_env::model::readable(value),
        cat_env::model::readable(lo),
        cat_env::model::readable(hi)
    );
    Ok(())
}

/// The longest free fall, s: the paper's studies fly 0.65 s.
const MAX_FREE_FALL_S: f64 = 10.0;
/// The most releases one `eval` runs: a million take about a minute.
const MAX_EPISODES: usize = 1_000_000;

fn ending(free_fall: Option<f64>) -> Result<Ending> {
    match free_fall {
        None => Ok(Ending::DROP),
        Some(t) if t > 0.0 && t <= MAX_FREE_FALL_S => Ok(Ending::FreeFall { time_s: t }),
        Some(t) => bail!("--free-fall = {t} must be in (0, {MAX_FREE_FALL_S}] seconds"),
    }
}

/// The distribution of many releases as a readable table.
fn stats_table(s: &EvalStats) -> String {
    let out = format!(
        "{} releases: success (10 deg) {:.1} %, landing-ready {:.1} %\n{:<18} {:>10} {:>10} {:>10} {:>10}\n",
        s.episodes,
        100.0 * s.success_rate,
        100.0 * s.landing_ready_rate,
        "",
        "mean",
        "p5",
        "p95",
        "worst"
    );
    out + &distribution_rows(&[
        ("flip (deg)", s.flip_deg),
        ("tilt front (deg)", s.tilt_front_deg),
        ("tilt back (deg)", s.tilt_back_deg),
        ("E (J)", s.energy_j),
        ("W1 (J)", s.w1_j),
        ("W2 (J)", s.w2_j),
        ("W7 (J)", s.w7_j),
        ("touch-down (s)", s.touchdown_s),
    ])
}

/// One row per figure: its mean, 5th and 95th percentiles and worst.
fn distribution_rows(rows: &[(&str, Distribution)]) -> String {
    rows.iter()
        .map(|(name, d)| {
            format!(
                "{name:<18} {:>10.3} {:>10.3} {:>10.3} {:>10.3}\n",
                d.mean, d.p5, d.p95, d.max
            )
        })
        .collect()
}

/// Print a search's best: the eval figures, whether it meets the bound, and
/// (for tune-paper) its parameters.
fn print_found<S>(
    best: &Found<S>,
    tilt: f64,
    json: bool,
    parameters: Option<serde_json::Value>,
    landing: Option<&cat_env::LandingReport>,
) -> Result<()> {
    let report = EvalReport::from(&best.summary);
    if json {
        let mut v = serde_json::to_value(report)?;
        if let Some(p) = parameters {
            v["parameters"] = p;
        }
        if let Some(l) = landing {
            v["landing"] = serde_json::to_value(l)?;
        }
        v["feasible"] = best.feasible.into();
        v["tilt_bound_deg"] = tilt.into();
        v["evaluations"] = best.evaluations.into();
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print!("{}", report.to_table());
        println!(
            "meets the {tilt} deg bound: {} ({} evaluations)",
            best.feasible, best.evaluations
        );
        if let Some(l) = landing {
            println!(
                "landed in rapier3d for {:.1} s: {}, rest tilts {:.1}°/{:.1}°",
                l.duration_s,
                if l.on_feet {
                    "on its feet"
                } else {
                    "not on its feet"
                },
                l.rest_tilt_front_deg,
                l.rest_tilt_back_deg
            );
        }
    }
    Ok(())
}

/// The model's release from a centre-of-mass height of `height_m`.
fn drop_release(height_m: f64) -> Release {
    Release {
        com_height_m: height_m,
        ..Release::paper()
    }
}

/// Many landings as a readable table.
fn landing_stats_table(l: &LandingStats) -> String {
    let f = l.failures;
    let out = format!(
        "landings (rapier3d): on its feet {:.1} %, at rest {:.1} %\n  not on its feet: {} still moving, {} on its back, {} on its side, {} never touched down\n",
        100.0 * l.on_feet_rate,
        100.0 * l.at_rest_rate,
        f.still_moving,
        f.on_its_back,
        f.on_its_side,
        f.no_touchdown
    );
    out + &distribution_rows(&[
        ("rest tilt F (deg)", l.rest_tilt_front_deg),
        ("rest tilt B (deg)", l.rest_tilt_back_deg),
        ("peak force (N)", l.peak_force_n),
        ("E after (J)", l.energy_after_touchdown_j),
    ])
}

/// The landing's outcome as a table for the terminal.
fn landing_table(r: &LandingReport) -> String {
    let slip: Vec<String> = r
        .joint_slip_rad
        .iter()
        .zip(cat_env::flight::JOINT_NAMES)
        .map(|(s, n)| format!("{n} {:.1}°", s.to_degrees()))
        .collect();
    format!(
        "landing (rapier3d, {:.2} s at {:.3} ms steps)\n  first contact        {}\n  peak ground force    {:.0} N (5 ms mean)\n  on its feet          {}\n  at rest              {}\n  rest tilt F / B      {:.1}° / {:.1}°\n  joint slip           {}\n  servo work after     {:.3} J\n  kinetic energy left  {:.2e} J\n",
        r.duration_s,
        r.step_s * 1e3,
        r.first_contact,
        r.peak_force_n,
        r.on_feet,
        r.at_rest,
        r.rest_tilt_front_deg,
        r.rest_tilt_back_deg,
        slip.join(", "),
        r.energy_after_touchdown_j,
        r.kinetic_energy_end_j,
    )
}

fn main() {
    if let Err(e) = run(Cli::parse()) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Eval {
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
            landing_plot,
            common,
        } => {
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
                    Some(_) => {
                        EPISODES_CSV_HEADER.trim_end().to_string() + LANDING_CSV_COLUMNS + "\n"
                    }
                    None => EPISODES_CSV_HEADER.to_string(),
                };
                let mut rows = csv.as_ref().map(|_| header);
                let mut landings = Vec::new();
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
                    }
                    let report = Report {
                        stats,
                        landing: landed,
                    };
                    let v = with_actor_inputs(serde_json::to_value(report)?, meta.as_ref());
                    println!("{}", serde_json::to_string_pretty(&v)?);
                } else {
                    print!("{}", stats_table(&stats));
                    if let Some(l) = landed {
                        print!("{}", landing_stats_table(&l));
                    }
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
                    let v = with_actor_inputs(v, meta.as_ref());
                    println!("{}", serde_json::to_string_pretty(&v)?);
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
                let v = with_actor_inputs(serde_json::to_value(report)?, meta.as_ref());
                println!("{}", serde_json::to_string_pretty(&v)?);
            } else {
                print!("{}", report.to_table());
            }
        }
        Command::Animate {
            spec,
            preset,
            seed,
            landing,
            landing_servos,
            landing_time,
            landing_stall_torque,
            fps,
            size,
            out,
            common,
        } => {
            let landing = LandingFlags {
                after: landing,
                servos: landing_servos,
                time_s: landing_time,
                substeps: LandingConfig::default().substeps,
                stall_torque_nm: landing_stall_torque,
                friction: LandingConfig::default().friction,
            }
            .config(true)?;
            bounded("fps", fps, 1.0, 100.0)?;
            let [width, height] = [size[0], size[1]];
            bounded("size W", width as f64, 16.0, 2048.0)?;
            bounded("size H", height as f64, 16.0, 2048.0)?;
            let given_model = common.model()?;
            let (policy, meta) = parse_policy(&spec, false, &given_model)?;
            let mut cfg = episode_config(&common, given_model, preset, meta.as_ref());
            cfg.landing = landing;
            let episode = run_episode(policy.as_ref(), &cfg, seed, RunOptions::TRACED)?;
            let anim = cat_policies::animate::AnimationConfig { width, height, fps };
            let frames = cat_policies::animate::keyframes(&episode, fps);
            let title = format!("{} ({preset}, seed {seed})", spec.policy);
            let bytes = cat_policies::animate::gif(&cfg.model, &frames, &title, &anim)?;
            cat_env::io::write_atomic(&out, &bytes)?;
            let o = &episode.outcome;
            let rest = o.landing.map_or(String::new(), |l| {
                format!(
                    "; at rest {:.1}°/{:.1}° after {:.1} s, {}",
                    l.rest_tilt_front_deg,
                    l.rest_tilt_back_deg,
                    l.duration_s,
                    if l.on_feet {
                        "on its feet"
                    } else {
                        "not on its feet"
                    }
                )
            });
            eprintln!(
                "wrote {} ({} frames at {fps} fps): touch-down tilts {:.2}°/{:.2}°{rest}",
                out.display(),
                frames.len(),
                o.tilt_front_deg,
                o.tilt_back_deg
            );
        }
        Command::Export {
            policy,
            format,
            out,
            flash_budget,
            pulse_center_us,
            pulse_us_per_rad_s,
            pulse_min_us,
            pulse_max_us,
            open_loop,
        } => {
            use cat_policies::export::*;
            anyhow::ensure!(
                pulse_min_us > 0.0 && pulse_min_us < pulse_max_us && pulse_max_us <= 20_000.0,
                "--pulse-min-us = {pulse_min_us} and --pulse-max-us = {pulse_max_us} must satisfy 0 < min < max <= 20000 (a 50 Hz frame)"
            );
            if let (Some(c), Some(k)) = (pulse_center_us, pulse_us_per_rad_s) {
                anyhow::ensure!(
                    (pulse_min_us..=pulse_max_us).contains(&c),
                    "--pulse-center-us = {c} must be within [--pulse-min-us, --pulse-max-us]"
                );
                anyhow::ensure!(
                    k.is_finite() && k != 0.0 && k.abs() <= 1e4,
                    "--pulse-us-per-rad-s = {k} must be finite, non-zero and at most 1e4 in size"
                );
            }
            let p = LearnedPolicy::load(&policy)
                .with_context(|| format!("loading the policy of {}", policy.display()))?;
            let table_format = matches!(
                format,
                ExportFormat::C | ExportFormat::Csv | ExportFormat::Json
            );
            anyhow::ensure!(
                !table_format || p.meta.preset == Preset::Paper || open_loop,
                "{} was trained on `{}` releases: its table (one episode, on the exact drop, flown open loop) does not do what the policy does; export the closed-loop actor with --format c-net or c-net-int8, or ask for that table with --open-loop",
                policy.display(),
                p.meta.preset
            );
            let h = hashes(&p);
            let period = 1.0 / p.meta.control_hz;
            let pulse = pulse_center_us
                .zip(pulse_us_per_rad_s)
                .map(|(c, k)| PulseMapping {
                    center_us: c,
                    us_per_rad_s: k,
                    min_us: pulse_min_us,
                    max_us: pulse_max_us,
                });
            let text = match format {
                ExportFormat::CNet => network_c(&p, false, h),
                ExportFormat::CNetInt8 => network_c(&p, true, h),
                ExportFormat::C | ExportFormat::Csv | ExportFormat::Json => {
                    let (table, _) = open_loop_table(&p)?;
                    match format {
                        ExportFormat::C => {
                            table_header_c(&table, period, h, pulse.as_ref(), flash_budget)?
                        }
                        ExportFormat::Csv => quantized(&table).to_csv_string(),
                        _ => table_json(&table, period, h),
                    }
                }
            };
            cat_env::io::write_atomic(&out, text.as_bytes())
                .with_context(|| format!("writing {}", out.display()))?;
            eprintln!("wrote {}", out.display());
        }
        Command::Sweep { out, common } => {
            let model = common.model()?;
            let summary = cat_policies::sweep::run_sweep(&model, &out, common.max_step)?;
            println!("{summary}");
            eprintln!("wrote {}", out.display());
        }
        Command::TunePaper {
            restarts,
            evals,
            search:
                SearchArgs {
                    tilt,
                    seed,
                    out,
                    height,
                    json,
                },
            common,
        } => {
            anyhow::ensure!(
                (1..=1000).contains(&restarts) && (1..=10_000_000).contains(&evals),
                "--restarts = {restarts} must be in [1, 1000] and --evals = {evals} in [1, 10000000]"
            );
            bounded("tilt", tilt, 0.0, 180.0)?;
            bounded("height", height, 0.1, 100.0)?;
            let model = common.model()?;
            let cfg = TuneConfig {
                tilt_deg: tilt,
                restarts,
                evals_per_restart: evals,
                seed,
                max_step_s: common.max_step,
                release: drop_release(height),
            };
            let best = tune_paper(&model, &cfg)?;
            if let Some(p) = &out {
                best.table.save(p)?;
                eprintln!("wrote {}", p.display());
            }
            if !json {
                println!("{:#?}", best.schedule);
            }
            print_found(
                &best,
                tilt,
                json,
                Some(serde_json::to_value(best.schedule)?),
                None,
            )?;
        }
        Command::Optimize {
            evals,
            start,
            roll,
            pitch,
            convergence,
            land,
            land_stall_torque,
            period,
            search:
                SearchArgs {
                    tilt,
                    seed,
                    out,
                    height,
                    json,
                },
            common,
        } => {
            anyhow::ensure!(
                (1..=10_000_000).contains(&evals),
                "--evals = {evals} must be in [1, 10000000]"
            );
            bounded("period", period, 1e-3, 1.0)?;
            bounded("tilt", tilt, 0.0, 180.0)?;
            bounded("height", height, 0.1, 100.0)?;
            let model = common.model()?;
            bounded("roll", roll, -180.0, 180.0)?;
            bounded("land-stall-torque", land_stall_torque, 0.01, 100.0)?;
            bounded("pitch", pitch, -90.0, 90.0)?;
            let mut release = drop_release(height);
            if roll != 0.0 || pitch != 0.0 {
                // As the robust preset draws them: roll about world x, then pitch about y.
                use cat_env::nalgebra::{UnitQuaternion, Vector3};
                let (r, p) = (std::f64::consts::PI + roll.to_radians(), pitch.to_radians());
                release.attitude = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), p)
                    * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), r);
            }
            let cfg = OptimizeConfig {
                tilt_deg: tilt,
                evals,
                period_s: period,
                seed,
                max_step_s: common.max_step,
                release,
                land,
            };
            let best = match start {
                Some(p) => optimize_table(&model, &ServoTable::load(&p)?, &cfg)?,
                None => optimize_from_nothing(&model, &cfg)?,
            };
            if let Some(p) = &convergence {
                let mut csv = String::from("evaluations,best_cost_j\n");
                for (n, c) in &best.convergence {
                    csv.push_str(&format!("{n},{c}\n"));
                }
                cat_env::io::write_atomic(p, csv.as_bytes())?;
                eprintln!("wrote {}", p.display());
            }
            if let Some(p) = &out {
                best.table.save(p)?;
                eprintln!("wrote {}", p.display());
            }
            let landed = match land {
                true => Some(land_in_rapier(
                    &model,
                    &best.table,
                    &cfg,
                    Some(land_stall_torque),
                )?),
                false => None,
            };
            print_found(&best, tilt, json, None, landed.as_ref())?;
        }
    }
    Ok(())
}

/// `v` with a learned policy's `"actor_inputs"`: the observation elements
/// its actor reads, by name, each tagged `[sensor]`, `[estimate]` or
/// `[privileged]` (a canonical policy's release side last).
fn with_actor_inputs(
    mut v: serde_json::Value,
    meta: Option<&cat_policies::learned::CheckpointMeta>,
) -> serde_json::Value {
    if let (Some(m), serde_json::Value::Object(o)) = (meta, &mut v) {
        o.insert("actor_inputs".into(), m.firmware_input_names().into());
    }
    v
}
