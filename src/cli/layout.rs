//! `bedload layout [STAGE] [--log LOG]`: write a Lichtblick / Foxglove
//! layout (see [`crate::log::layout`]), framed for a recorded log or, without
//! one, for the paper's preset (what `viewer/` ships).

use crate::plan::Plan;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context};

use super::convert::OneStage;
use crate::config::{Config, CouplingMode, ExchangeMode, OptionName, TurbulenceMode};
use crate::log::layout::{layout_text, LayoutSpec};
use crate::log::metadata::{MetaRecord, StageRecord};
use crate::log::reader::{Item, LogReader};
use crate::log::run::check_run;
use crate::log::summary::{finished_metadata, MetadataByName};
use crate::log::topics::{Stage, META_RUN};

/// Arguments of `bedload layout`.
#[derive(Debug, clap::Args)]
pub struct LayoutArgs {
    /// The stage whose topics the layout shows.
    #[arg(value_enum, default_value = "mpt")]
    pub stage: OneStage,
    /// Frame the 3-D view for this log (its L, d and flow depth) and add the
    /// panels of its variant (coupled, turbulent).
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

/// The panels a layout adds to those of every run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Variant {
    /// A coupled flow column (MODEL.md §12).
    pub coupled: bool,
    /// Turbulent fluctuations (MODEL.md §13).
    pub turbulent: bool,
    /// Entrainment and deposition (MODEL.md §15).
    pub exchange: bool,
}

const fn variant(coupled: bool, turbulent: bool, exchange: bool) -> Variant {
    Variant {
        coupled,
        turbulent,
        exchange,
    }
}

/// The layouts shipped in `viewer/`: the paper's variants and the
/// `exchange` and `exchange-coupled` presets'.
pub const SHIPPED: [(Stage, Variant); 7] = [
    (Stage::Mpt, variant(false, false, false)),
    (Stage::Mpt, variant(true, false, false)),
    (Stage::Mpt, variant(false, true, false)),
    (Stage::Mpt, variant(true, true, false)),
    (Stage::Mpt, variant(false, false, true)),
    (Stage::Mpt, variant(true, false, true)),
    (Stage::Spt, variant(false, false, false)),
];

/// The `bedload layout` arguments that write a shipped layout.
pub fn shipped_command(stage: Stage, v: Variant) -> String {
    let mut c = format!("bedload layout {}", stage.name());
    for (on, flag) in [
        (v.coupled, " --coupled"),
        (v.turbulent, " --turbulent"),
        (v.exchange, " --exchange"),
    ] {
        if on {
            c.push_str(flag);
        }
    }
    c
}

/// The spec of a shipped layout: the paper's preset (its nominal length
/// `L0`, since the MPT length comes from the sizing of a run).
pub fn shipped_spec(stage: Stage, v: Variant) -> anyhow::Result<LayoutSpec> {
    let cfg = Config::preset("paper")?;
    let length = match stage {
        Stage::Spt => cfg.spt_length(),
        Stage::Mpt => cfg.sizing.nominal_length,
    };
    Ok(LayoutSpec {
        stage,
        diameter: cfg.particle.diameter,
        length,
        depth: cfg.flow.depth,
        coupled: v.coupled,
        turbulent: v.turbulent,
        exchange: v.exchange,
    })
}

/// The metadata records of a log: through its summary when it is finished,
/// else by reading it through.
fn log_metadata(log: &Path) -> anyhow::Result<MetadataByName> {
    if let Some(m) = finished_metadata(log).map_err(anyhow::Error::msg)? {
        return Ok(m);
    }
    let mut r = LogReader::open(log).with_context(|| format!("reading {}", log.display()))?;
    let mut out = BTreeMap::new();
    while let Some(item) = r
        .next_item()
        .with_context(|| format!("reading {}", log.display()))?
    {
        if let Item::Metadata(m) = item {
            out.insert(m.name, m.map);
        }
    }
    Ok(out)
}

/// The spec for `stage` of the log at `path`, from its `bedload.run` config
/// (d, flow depth) and its stage record (L, coupling, turbulence).
pub fn spec_of_log(path: &Path, stage: Stage) -> anyhow::Result<LayoutSpec> {
    let meta = log_metadata(path)?;
    let name = path.display();
    let run = check_run(meta.get(META_RUN)).with_context(|| format!("{name}"))?;
    let cfg: Config = run.typed_config().with_context(|| format!("{name}"))?;
    let rec = meta.get(&stage.metadata_name()).with_context(|| {
        format!(
            "{name} has no {} record: it holds no {} stage",
            stage.metadata_name(),
            stage.name().to_uppercase()
        )
    })?;
    let rec = StageRecord::from_map(rec).with_context(|| format!("{name}"))?;
    let length = rec.length.with_context(|| {
        format!(
            "{name}: {} has no `length` (the stage's L)",
            stage.metadata_name()
        )
    })?;
    Ok(LayoutSpec {
        stage,
        diameter: cfg.particle.diameter,
        length,
        depth: cfg.flow.depth,
        coupled: named(&rec.coupling) == Some(CouplingMode::TwoWay),
        turbulent: named(&rec.turbulence) == Some(TurbulenceMode::Langevin),
        exchange: stage == Stage::Mpt && named(&rec.exchange) == Some(ExchangeMode::Rate),
    })
}

/// The option value a metadata key names (`None` when absent or unknown).
fn named<T: OptionName>(key: &Option<String>) -> Option<T> {
    key.as_deref().and_then(T::from_name)
}
