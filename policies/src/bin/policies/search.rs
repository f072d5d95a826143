//! `policies tune-paper` and `policies optimize`: the searches for the
//! cheapest successful open-loop schedule, in the paper's family or as a
//! whole table.

use crate::flags::{bounded, outputs_first, Common, SearchArgs};
use crate::output::print_found;
use anyhow::Result;
use cat_env::landing::LandingConfig;
use cat_env::ServoTable;
use cat_policies::optimize::{
    land_in_rapier, optimize_from_nothing, optimize_table, OptimizeConfig,
};
use cat_policies::search::TuneConfig;
use clap::Args;
use std::path::PathBuf;

/// Search the paper's family of schedules for the cheapest successful landing.
#[derive(Args)]
pub struct TunePaperArgs {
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
}

/// CMA-ES on the open-loop table itself (a row per 20 ms), from the best tune-paper schedule.
#[derive(Args)]
pub struct OptimizeArgs {
    /// Total release evaluations, each one flight of the table.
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
}

/// Search the paper's family and print the best schedule.
pub fn tune_paper(args: TunePaperArgs) -> Result<()> {
    let TunePaperArgs {
        restarts,
        evals,
        search,
        common,
    } = args;
    outputs_first(
        &[("out", search.out.as_deref())],
        &[("model", common.model.as_deref())],
    )?;
    anyhow::ensure!(
        (1..=1000).contains(&restarts) && (1..=10_000_000).contains(&evals),
        "--restarts = {restarts} must be in [1, 1000] and --evals = {evals} in [1, 10000000]"
    );
    let release = search.checked_release()?;
    let model = common.model()?;
    let cfg = TuneConfig {
        tilt_deg: search.tilt,
        restarts,
        evals_per_restart: evals,
        seed: search.seed,
        max_step_s: common.max_step,
        release,
    };
    let best = cat_policies::search::tune_paper(&model, &cfg)?;
    if let Some(p) = &search.out {
        best.table.save(p)?;
        eprintln!("wrote {}", p.display());
    }
    if !search.json {
        println!("{:#?}", best.schedule);
    }
    print_found(
        &best,
        search.tilt,
        search.json,
        Some(serde_json::to_value(best.schedule)?),
        None,
    )?;
    Ok(())
}

/// Search the table itself and print the best one.
pub fn optimize(args: OptimizeArgs) -> Result<()> {
    let OptimizeArgs {
        evals,
        start,
        roll,
        pitch,
        convergence,
        land,
        land_stall_torque,
        period,
        search,
        common,
    } = args;
    outputs_first(
        &[
            ("out", search.out.as_deref()),
            ("convergence", convergence.as_deref()),
        ],
        &[
            ("start", start.as_deref()),
            ("model", common.model.as_deref()),
        ],
    )?;
    anyhow::ensure!(
        (1..=10_000_000).contains(&evals),
        "--evals = {evals} must be in [1, 10000000]"
    );
    bounded("period", period, 1e-3, 1.0)?;
    let mut release = search.checked_release()?;
    let model = common.model()?;
    bounded("roll", roll, -180.0, 180.0)?;
    bounded("land-stall-torque", land_stall_torque, 0.01, 100.0)?;
    bounded("pitch", pitch, -90.0, 90.0)?;
    if roll != 0.0 || pitch != 0.0 {
        // As the robust preset draws them: roll about world x, then pitch about y.
        use cat_env::nalgebra::{UnitQuaternion, Vector3};
        let (r, p) = (std::f64::consts::PI + roll.to_radians(), pitch.to_radians());
        release.attitude = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), p)
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), r);
    }
    let cfg = OptimizeConfig {
        tilt_deg: search.tilt,
        evals,
        period_s: period,
        seed: search.seed,
        max_step_s: common.max_step,
        release,
        land,
        delay_s: 0.0,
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
    if let Some(p) = &search.out {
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
    print_found(&best, search.tilt, search.json, None, landed.as_ref())?;
    Ok(())
}
