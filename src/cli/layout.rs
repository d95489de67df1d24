//! `bedload layout [STAGE] [--log LOG]`: write a Lichtblick / Foxglove
//! layout (see [`crate::log::layout`]), framed for a recorded log or, without
//! one, for the paper's preset (what `viewer/` ships).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context};

use super::convert::OneStage;
use crate::layouts::{shipped_spec, spec_of_log, Variant};
use crate::log::layout::layout_text;
use crate::log::topics::Stage;

/// Arguments of `bedload layout`.
#[derive(Debug, clap::Args)]
pub struct LayoutArgs {
    /// The stage whose topics the layout shows.
    #[arg(value_enum, default_value = "mpt")]
    pub stage: OneStage,
    /// Frame the 3-D view for this log (its L, d and flow depth) and add the
    /// panels of its model options (coupled, turbulent, exchange).
    #[arg(long)]
    pub log: Option<PathBuf>,
    /// Without --log: the panels of a coupled run (MODEL.md §12; MPT only).
    #[arg(long)]
    pub coupled: bool,
    /// Without --log: the panels of a turbulent run (MODEL.md §13).
    #[arg(long)]
    pub turbulent: bool,
    /// Without --log: the panels of a run with entrainment and deposition
    /// (`bed.exchange = "rate"`, MODEL.md §15; MPT only): N(t).
    #[arg(long)]
    pub exchange: bool,
    /// Write the layout here instead of to standard output (overwritten).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
}

/// Runs `bedload layout`.
pub fn run(args: &LayoutArgs) -> anyhow::Result<ExitCode> {
    let stage = match args.stage {
        OneStage::Spt => Stage::Spt,
        OneStage::Mpt => Stage::Mpt,
    };
    let spec = match &args.log {
        Some(log) => {
            if args.coupled || args.turbulent || args.exchange {
                bail!(
                    "--coupled, --turbulent and --exchange are read from the log: give them only \
                     without --log"
                );
            }
            spec_of_log(log, stage)?
        }
        None => {
            if args.coupled && stage == Stage::Spt {
                bail!("--coupled: only the MPT stage has a coupled flow column");
            }
            if args.exchange && stage == Stage::Spt {
                bail!("--exchange: only the MPT stage exchanges grains with the bed");
            }
            let variant = Variant {
                coupled: args.coupled,
                turbulent: args.turbulent,
                exchange: args.exchange,
            };
            shipped_spec(stage, variant)?
        }
    };
    let text = layout_text(&spec);
    match &args.output {
        Some(p) => std::fs::write(p, text)
            .with_context(|| format!("cannot write the layout {}", p.display()))?,
        None => print!("{text}"),
    }
    Ok(ExitCode::SUCCESS)
}
