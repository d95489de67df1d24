//! `bedload convert IN -o OUT`: transcode a recorded log without rerunning
//! it (see [`crate::log::convert`]): another data encoding, one stage, a
//! range of log time, some topics, without the scene channels.

use std::path::PathBuf;
use std::process::ExitCode;

use crate::config::Config;
use crate::log::convert::{convert, estimate, ConvertOptions};
use crate::log::encoding::Encoding;
use crate::log::topics::Stage;

/// A stage on the command line.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum OneStage {
    /// Single-particle tracing.
    Spt,
    /// Multiple-particle tracing.
    Mpt,
}

/// Arguments of `bedload convert`.
#[derive(Debug, clap::Args)]
pub struct ConvertArgs {
    /// The recorded log (never modified).
    pub log: PathBuf,
    /// The log to write.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Message encoding of the output's data channels (`json` opens in
    /// Foxglove and Lichtblick).
    #[arg(long, value_enum, default_value = "json")]
    pub encoding: Encoding,
    /// Keep only this stage's channels and metadata (its time axis is then
    /// the whole timeline).
    #[arg(long, value_enum)]
    pub stage: Option<OneStage>,
    /// Keep messages from this log time on, s.
    #[arg(long, value_name = "T")]
    pub from: Option<f64>,
    /// Keep messages up to this log time, s (inclusive).
    #[arg(long, value_name = "T")]
    pub to: Option<f64>,
    /// Keep only these topics (comma-separated or repeated), e.g.
    /// `/mpt/state,/mpt/bed`.
    #[arg(long, value_delimiter = ',', num_args = 1..)]
    pub topics: Option<Vec<String>>,
    /// Keep every K-th message of each state channel, of each grains'
    /// scene and of its plotted values (`/STAGE/scene/plots`; the first one
    /// in the range included); events, flow profiles
    /// and the other scene channels are kept whole. The stride is recorded
    /// in the `bedload.convert` metadata and written in the bed scene's note.
    #[arg(long, value_name = "K", default_value_t = 1)]
    pub every: u64,
    /// Drop the scene (viewer) channels.
    #[arg(long)]
    pub no_scene: bool,
    /// Overwrite the output file if it exists (never the input).
    #[arg(long)]
    pub force: bool,
}

/// Runs `bedload convert`: exit 0 when the output was written, 1 on error.
pub fn run(args: &ConvertArgs) -> anyhow::Result<ExitCode> {
    let writer = Config::preset("paper")?.log.writer_options();
    let o = ConvertOptions {
        encoding: args.encoding,
        stage: args.stage.map(|s| match s {
            OneStage::Spt => Stage::Spt,
            OneStage::Mpt => Stage::Mpt,
        }),
        from: args.from,
        to: args.to,
        topics: args.topics.clone(),
        scene: !args.no_scene,
        every: args.every,
        force: args.force,
        writer,
    };
    crate::output::check_target(&args.output, o.force, &[&args.log])?;
    let est = estimate(&args.log, &o)?;
    println!(
        "estimate {:.1} MB{}",
        est.bytes as f64 / 1e6,
        if est.exact {
            String::new()
        } else {
            format!(
                " (from the first {:.3} s, scaled to the {:.3} s kept)",
                est.sampled_s, est.kept_s
            )
        }
    );
    if let Some(advice) = est.advice(&o) {
        eprintln!("warning: {advice}; converting all the same");
    }
    let rep = convert(&args.log, &args.output, &o)?;
    println!(
        "input   {}: {} messages",
        args.log.display(),
        rep.messages_in
    );
    for (topic, n) in &rep.topics {
        println!("  {topic:<24} {n} messages");
    }
    println!(
        "output  {} ({:.1} MB): {} messages, {} metadata records, {} data channels",
        args.output.display(),
        rep.output_len as f64 / 1e6,
        rep.messages_out(),
        rep.metadata,
        args.encoding.name()
    );
    Ok(ExitCode::SUCCESS)
}
