//! `policies export`: a trained policy for the robot's STM32 firmware, as a C
//! header (the closed-loop actor, float or int8, or an open-loop table), a
//! CSV or JSON.

use anyhow::{Context, Result};
use cat_env::Preset;
use cat_policies::LearnedPolicy;
use clap::{Args, ValueEnum};
use std::path::PathBuf;

/// Export a trained policy for the robot's STM32 firmware.
#[derive(Args)]
pub struct ExportArgs {
    /// A run folder of `train` (or one of its checkpoint folders).
    #[arg(long)]
    policy: PathBuf,
    /// What to write.
    #[arg(long, value_enum)]
    format: ExportFormat,
    /// Output file (written atomically).
    #[arg(long)]
    out: PathBuf,
    /// With --format c: flash budget of the table's arrays, bytes (default 1024).
    #[arg(long)]
    flash_budget: Option<usize>,
    /// With --format c: emit hobby-servo pulse widths too: pulse centre, µs (needs --pulse-us-per-rad-s).
    #[arg(long, requires = "pulse_us_per_rad_s")]
    pulse_center_us: Option<f64>,
    /// With --format c: pulse width per rad/s of servo rate, µs.
    #[arg(long, requires = "pulse_center_us")]
    pulse_us_per_rad_s: Option<f64>,
    /// With the pulse flags: shortest pulse, µs (default 1000).
    #[arg(long, requires = "pulse_center_us")]
    pulse_min_us: Option<f64>,
    /// With the pulse flags: longest pulse, µs (default 2000).
    #[arg(long, requires = "pulse_center_us")]
    pulse_max_us: Option<f64>,
    /// With --format c, csv or json: write the table of the policy's episode
    /// on the model's exact drop even though the policy was trained on
    /// randomised releases (flown open loop, it succeeds on that release only).
    #[arg(long)]
    open_loop: bool,
}

/// The firmware export's formats.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ExportFormat {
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

/// Write the export the arguments ask for.
pub fn run(args: ExportArgs) -> Result<()> {
    let ExportArgs {
        policy,
        format,
        out,
        flash_budget,
        pulse_center_us,
        pulse_us_per_rad_s,
        pulse_min_us,
        pulse_max_us,
        open_loop,
    } = args;
    use cat_policies::export::*;
    crate::flags::outputs_first(&[("out", Some(&out))], &[])?;
    // Each flag means something for some formats only: refuse it elsewhere.
    let table_format = matches!(
        format,
        ExportFormat::C | ExportFormat::Csv | ExportFormat::Json
    );
    let c_table_only = [
        ("flash-budget", flash_budget.is_some()),
        ("pulse-center-us", pulse_center_us.is_some()),
        ("pulse-us-per-rad-s", pulse_us_per_rad_s.is_some()),
        ("pulse-min-us", pulse_min_us.is_some()),
        ("pulse-max-us", pulse_max_us.is_some()),
    ];
    for (flag, given) in c_table_only {
        anyhow::ensure!(
            !given || format == ExportFormat::C,
            "--{flag} shapes the C table header (--format c): it means nothing with this --format"
        );
    }
    anyhow::ensure!(
        !open_loop || table_format,
        "--open-loop asks for a table (--format c, csv or json): the closed-loop actor has no table"
    );
    let flash_budget = flash_budget.unwrap_or(1024);
    anyhow::ensure!(
        (64..=1 << 20).contains(&flash_budget),
        "--flash-budget = {flash_budget} must be in [64, 1048576] bytes"
    );
    let (pulse_min_us, pulse_max_us) = (
        pulse_min_us.unwrap_or(1000.0),
        pulse_max_us.unwrap_or(2000.0),
    );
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
            (1e-2..=1e4).contains(&k.abs()),
            "--pulse-us-per-rad-s = {} must be in [1e-2, 1e4] in size (a servo that moves)",
            cat_env::model::readable(k)
        );
    }
    let p = LearnedPolicy::load(&policy)
        .with_context(|| format!("loading the policy of {}", policy.display()))?;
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
                ExportFormat::C => table_header_c(&table, period, h, pulse.as_ref(), flash_budget)?,
                ExportFormat::Csv => quantized(&table).to_csv_string(),
                _ => table_json(&table, period, h),
            }
        }
    };
    cat_env::io::write_atomic(&out, text.as_bytes())
        .with_context(|| format!("writing {}", out.display()))?;
    eprintln!("wrote {}", out.display());
    Ok(())
}

/// The robot description formats of `export-model`.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModelFormat {
    /// MuJoCo's MJCF.
    Mjcf,
    /// URDF (PyBullet, ROS): no springs, actuators or ground.
    Urdf,
}

/// Write the robot as a description other engines load (docs/export.md).
#[derive(Args)]
pub struct ModelArgs {
    /// What to write.
    #[arg(long, value_enum)]
    format: ModelFormat,
    /// Output file (written atomically).
    #[arg(long)]
    out: PathBuf,
    /// Robot model TOML (default: the paper robot of docs/model.md).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Each waist yoke's mass at the waist point, kg (default: the landing's
    /// 52 g servo housing; the flight's yokes are massless, and 1e-7 stands
    /// for them in an engine that needs mass).
    #[arg(long)]
    yoke_mass_kg: Option<f64>,
}

/// Write the description `args` asks for.
pub fn run_model(args: ModelArgs) -> Result<()> {
    crate::flags::outputs_first(
        &[("out", Some(&args.out))],
        &[("model", args.model.as_deref())],
    )?;
    let model = match &args.model {
        Some(p) => cat_env::RobotModel::load(p)
            .with_context(|| format!("loading robot model {}", p.display()))?,
        None => cat_env::RobotModel::paper(),
    };
    let mut cfg = cat_env::description::DescriptionConfig::default();
    if let Some(y) = args.yoke_mass_kg {
        cfg.landing.yoke_mass_kg = y;
    }
    let from = args
        .model
        .as_ref()
        .map_or("the paper robot".to_string(), |p| p.display().to_string());
    let provenance = format!(
        "written by `{}` (catrobot {}, commit {}) from {from}",
        std::env::args().collect::<Vec<_>>().join(" "),
        env!("CARGO_PKG_VERSION"),
        cat_policies::COMMIT
    );
    let text = match args.format {
        ModelFormat::Mjcf => cat_env::description::mjcf(&model, &cfg, &provenance),
        ModelFormat::Urdf => cat_env::description::urdf(&model, &cfg, &provenance),
    }
    .map_err(|e| anyhow::anyhow!("--yoke-mass-kg or --model: {e}"))?;
    cat_env::io::write_atomic(&args.out, text.as_bytes())
        .with_context(|| format!("writing {}", args.out.display()))?;
    eprintln!("wrote {}", args.out.display());
    Ok(())
}
