//! `policies`: evaluate schedules, reproduce the paper's studies, tune and
//! optimise open-loop schedules, search the per-release oracle's tables,
//! animate and export policies. A module per
//! command; `flags` holds what they share and `output` what they print.

mod animate;
mod eval;
mod export;
mod flags;
mod oracle;
mod output;
mod search;

use anyhow::Result;
use clap::{Parser, Subcommand};
use flags::Common;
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

#[derive(Subcommand)]
enum Command {
    #[command(allow_negative_numbers = true)]
    Eval(eval::EvalArgs),
    #[command(allow_negative_numbers = true)]
    Animate(animate::AnimateArgs),
    #[command(allow_negative_numbers = true)]
    Export(export::ExportArgs),
    /// The paper's Section III studies on the exact model: CSV, PNG and summary.md.
    #[command(allow_negative_numbers = true)]
    Sweep {
        /// Output folder.
        #[arg(long, default_value = "results/sweep")]
        out: PathBuf,
        #[command(flatten)]
        common: Common,
    },
    #[command(allow_negative_numbers = true)]
    TunePaper(search::TunePaperArgs),
    #[command(allow_negative_numbers = true)]
    Optimize(search::OptimizeArgs),
    Oracle(oracle::OracleArgs),
    ExportModel(export::ModelArgs),
}

fn main() {
    if let Err(e) = run(Cli::parse()) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Eval(args) => eval::run(args),
        Command::Animate(args) => animate::run(args),
        Command::Export(args) => export::run(args),
        Command::Sweep { out, common } => {
            let model = common.model()?;
            let summary = cat_policies::sweep::run_sweep(&model, &out, common.max_step)?;
            println!("{summary}");
            eprintln!("wrote {}", out.display());
            Ok(())
        }
        Command::TunePaper(args) => search::tune_paper(args),
        Command::Optimize(args) => search::optimize(args),
        Command::Oracle(args) => oracle::run(args),
        Command::ExportModel(args) => export::run_model(args),
    }
}
