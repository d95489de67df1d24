//! The command line: clap definitions, one file per subcommand.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

pub mod analyse;
pub mod config;
pub mod convert;
pub mod info;
pub mod layout;
mod provenance;
pub mod record;
pub mod repair;
pub mod signals;
pub mod sweep;

/// Simulate the bed-load layer (MPT model of Gotoh, Tsujimoto & Nakagawa),
/// record it into MCAP, and analyse recorded logs.
#[derive(Debug, Parser)]
#[command(name = "bedload", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run SPT, sizing and MPT and write every step into an MCAP log.
    Record(record::RecordArgs),
    /// Print the full resolved config as commented TOML.
    Config(config::ConfigArgs),
    /// Analyse recorded logs into tables, figures and summary.json.
    Analyse(analyse::AnalyseArgs),
    /// Describe a recorded log without analysing it.
    Info(info::InfoArgs),
    /// Rewrite what is readable from a truncated or damaged log into a complete one.
    Repair(repair::RepairArgs),
    /// Run a grid of cases × seeds in parallel, one log each, with a manifest.
    Sweep(sweep::SweepArgs),
    /// Transcode a recorded log (encoding, one stage, a time range, topics) without rerunning it.
    Convert(convert::ConvertArgs),
    /// Write a Lichtblick/Foxglove layout for a stage, framed for a log (or the paper's preset).
    Layout(layout::LayoutArgs),
}

/// Parse the command line and run the subcommand.
pub fn run() -> anyhow::Result<ExitCode> {
    let cli = Cli::parse();
    match &cli.command {
        Command::Record(a) => record::run(a),
        Command::Config(a) => config::run(a),
        Command::Analyse(a) => analyse::run(a),
        Command::Info(a) => info::run(a),
        Command::Repair(a) => repair::run(a),
        Command::Sweep(a) => sweep::run(a),
        Command::Convert(a) => convert::run(a),
        Command::Layout(a) => layout::run(a),
    }
}
