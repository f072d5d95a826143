//! The flags and policy specs that several commands share, and the checks
//! that name the flag at fault.

use anyhow::{bail, Context, Result};
use cat_env::landing::{LandingConfig, LandingServos};
use cat_env::{ActionMode, EnvConfig, Preset, Release, RobotModel, ServoTable};
use cat_policies::checkpoint::CheckpointMeta;
use cat_policies::{LearnedPolicy, PaperSchedule, Policy};
use clap::{Args, ValueEnum};
use std::path::{Path, PathBuf};

#[derive(Args, Clone)]
pub struct Common {
    /// Robot model TOML (default: the paper robot of docs/model.md).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Largest RK4 step of the flight solver, s.
    #[arg(long, default_value_t = cat_env::flight::DEFAULT_MAX_STEP_S)]
    pub max_step: f64,
}

/// Refuse, before any work, outputs that cannot be written or that collide
/// (`cat_env::io::check_outputs`): each pair is (the flag, its path, if given).
pub fn outputs_first(
    outputs: &[(&str, Option<&Path>)],
    inputs: &[(&str, Option<&Path>)],
) -> Result<()> {
    fn given<'a>(l: &[(&'a str, Option<&'a Path>)]) -> Vec<(&'a str, &'a Path)> {
        l.iter().filter_map(|&(f, p)| p.map(|p| (f, p))).collect()
    }
    cat_env::io::check_outputs(&given(outputs), &given(inputs))?;
    Ok(())
}

/// The file a policy spec reads, if it is a table (`table:FILE.csv`).
pub fn spec_file(spec: &str) -> Option<&Path> {
    spec.strip_prefix("table:").map(Path::new)
}

/// Which policy to fly.
#[derive(Args)]
pub struct PolicySpec {
    /// `paper` (the paper's schedule for --beta, --leg-rate), `table:FILE.csv`, or a run folder of `train`.
    #[arg(long, default_value = "paper")]
    pub policy: String,
    /// Swing angle β of the paper schedule, degrees (default 60; only with `--policy paper`).
    #[arg(long)]
    pub beta: Option<f64>,
    /// Leg joint rate ω_L of the paper schedule, rad/s (default 8; only with `--policy paper`).
    #[arg(long)]
    pub leg_rate: Option<f64>,
}

impl Common {
    /// The robot model, once the shared flags are checked.
    pub fn model(&self) -> Result<RobotModel> {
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

/// What happens after touch-down in `eval`.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum AfterTouchDown {
    /// The flight ends at touch-down.
    None,
    /// rapier3d simulates the landing.
    Rapier,
}

/// The landing flags of `eval` and `animate`.
pub struct LandingFlags {
    pub after: AfterTouchDown,
    pub servos: LandingServos,
    pub time_s: f64,
    pub substeps: u32,
    pub stall_torque_nm: f64,
    pub friction: f64,
    pub contact_hz: f64,
}

impl LandingFlags {
    /// The rapier landing they ask for (None: the flight ends at touch-down),
    /// every flag checked against its bound whether it is used or not.
    pub fn config(&self, record_trace: bool) -> Result<Option<LandingConfig>> {
        bounded("landing-time", self.time_s, 0.0, 10.0)?;
        bounded("landing-substeps", self.substeps as f64, 1.0, 256.0)?;
        bounded("landing-stall-torque", self.stall_torque_nm, 0.01, 100.0)?;
        bounded("landing-friction", self.friction, 0.0, 10.0)?;
        bounded("landing-contact-hz", self.contact_hz, 1.0, 1e5)?;
        Ok(
            (self.after == AfterTouchDown::Rapier).then(|| LandingConfig {
                duration_s: self.time_s,
                substeps: self.substeps,
                servos: self.servos,
                stall_torque_nm: self.stall_torque_nm,
                friction: self.friction,
                contact_hz: self.contact_hz,
                record_trace,
                ..LandingConfig::default()
            }),
        )
    }
}

/// What `tune-paper` and `optimize` share.
#[derive(Args, Clone)]
pub struct SearchArgs {
    /// Tilt bound for success, degrees (both halves).
    #[arg(long, default_value_t = 1.0)]
    pub tilt: f64,
    /// Random seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Write the best schedule as a servo table CSV.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Release height of the centre of mass, m (the model's drop: 2).
    #[arg(long, default_value_t = 2.0)]
    pub height: f64,
    /// Print one JSON object (the eval figures, feasibility and, for tune-paper, the parameters).
    #[arg(long)]
    pub json: bool,
}

impl SearchArgs {
    /// The model's drop from `--height`, once `--tilt` and `--height` are checked.
    pub fn checked_release(&self) -> Result<Release> {
        bounded("tilt", self.tilt, 0.0, 180.0)?;
        bounded("height", self.height, 0.1, 100.0)?;
        Ok(Release {
            com_height_m: self.height,
            ..Release::paper()
        })
    }
}

/// The env config for flying a policy on `preset`: a learned policy (`meta`)
/// flies the robot and control rate it was trained on.
pub fn episode_config(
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
pub fn parse_policy(
    spec: &PolicySpec,
    int8: bool,
    model: &RobotModel,
) -> Result<(Box<dyn Policy>, Option<CheckpointMeta>)> {
    let PolicySpec {
        policy: spec,
        beta: beta_deg,
        leg_rate,
    } = spec;
    let spec = spec.as_str();
    if spec != "paper" {
        for (flag, given) in [
            ("beta", beta_deg.is_some()),
            ("leg-rate", leg_rate.is_some()),
        ] {
            anyhow::ensure!(
                !given,
                "--{flag} shapes the paper's schedule: it means nothing with --policy {spec}"
            );
        }
    }
    let (beta_deg, leg_rate) = (beta_deg.unwrap_or(60.0), leg_rate.unwrap_or(8.0));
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
        bounded("leg-rate", leg_rate, 0.0, 1e3)?;
        let table = PaperSchedule::paper(beta_deg.to_radians(), leg_rate)
            .to_table()
            .with_context(|| {
                format!("the paper's schedule at --beta {beta_deg} --leg-rate {leg_rate}")
            })?;
        // Past a servo's limit, said in the flags' words: there is no file.
        let past: Vec<&str> = table
            .servos_past_limits(model)
            .into_iter()
            .map(|j| cat_env::ACT_NAMES[j])
            .collect();
        if !past.is_empty() {
            eprintln!(
                "warning: at --beta {beta_deg} --leg-rate {leg_rate} the paper's schedule commands past the rate limit of {}: held to it",
                past.join("; ")
            );
        }
        return Ok((Box::new(table), None));
    } else if let Some(file) = spec.strip_prefix("table:") {
        ServoTable::load(std::path::Path::new(file))?
    } else if path.is_dir() {
        let p = learned(path)?;
        let meta = p.meta.clone();
        return Ok((Box::new(p), Some(meta)));
    } else {
        bail!("unknown policy `{spec}`: use `paper`, `table:FILE.csv` or a run folder of `train`")
    };
    for line in table.assumptions(model) {
        eprintln!("warning: {}: {line}", spec.trim_start_matches("table:"));
    }
    Ok((Box::new(table), None))
}

/// Refuse `value` outside `[lo, hi]`, naming the flag (NaN is outside).
pub fn bounded(flag: &str, value: f64, lo: f64, hi: f64) -> Result<()> {
    anyhow::ensure!(
        (lo..=hi).contains(&value),
        "--{flag} = {} must be in [{}, {}]",
        cat_env::model::readable(value),
        cat_env::model::readable(lo),
        cat_env::model::readable(hi)
    );
    Ok(())
}
