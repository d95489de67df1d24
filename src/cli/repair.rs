//! `bedload repair BROKEN -o FIXED`: rewrite everything readable from a
//! truncated (recorder killed) or damaged log into a complete, indexed log
//! (see [`crate::log::repair`]), and say what was recovered and what was lost.

use std::path::PathBuf;
use std::process::ExitCode;

use crate::log::repair::{repair, RepairOptions};

/// Arguments of `bedload repair`.
#[derive(Debug, clap::Args)]
pub struct RepairArgs {
    /// The truncated or damaged log (never modified).
    pub log: PathBuf,
    /// The repaired log to write.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Overwrite the output file if it exists (never the input).
    #[arg(long)]
    pub force: bool,
}

/// Runs `bedload repair`. Exit code 0 when a complete log was written (even
/// if part of the input was lost: the report says what), 1 on error (the
/// input is not MCAP, the output exists, writing failed).
pub fn run(args: &RepairArgs) -> anyhow::Result<ExitCode> {
    let rep = repair(
        &args.log,
        &args.output,
        &RepairOptions { force: args.force },
    )?;
    println!(
        "input       {} ({} bytes): {}",
        args.log.display(),
        rep.input_len,
        rep.input_end
    );
    println!(
        "recovered   {} chunks ({} bytes of the input): {} messages on {} channels, {} schemas, {} metadata records{}",
        rep.chunks,
        rep.recovered_bytes,
        rep.messages,
        rep.channels,
        rep.schemas,
        rep.metadata,
        if rep.attachments > 0 {
            format!(", {} attachments", rep.attachments)
        } else {
            String::new()
        }
    );
    let times = if rep.last_log_time.is_empty() {
        "no stage messages".to_string()
    } else {
        rep.last_log_time
            .iter()
            .map(|(s, ns)| format!("{s} at t = {} s", *ns as f64 / 1e9))
            .collect::<Vec<_>>()
            .join(", ")
    };
    println!("last data   {times}");
    if rep.lost.is_empty() {
        println!("lost        nothing");
    } else {
        println!(
            "lost        {} bytes in {} range(s)",
            rep.lost_bytes(),
            rep.lost.len()
        );
        for l in &rep.lost {
            println!("  {} bytes at byte {}: {}", l.len, l.offset, l.why);
        }
    }
    if rep.orphan_messages > 0 {
        println!(
            "dropped     {} messages on channels never defined",
            rep.orphan_messages
        );
    }
    for w in &rep.warnings {
        println!("warning     {w}");
    }
    // a stopped rerun kept beside the run this input is of
    let of = args
        .log
        .to_str()
        .and_then(|s| s.strip_suffix(crate::output::PARTIAL_SUFFIX));
    if let Some(s) =
        crate::output::describe_stopped(of.map_or(args.log.as_path(), std::path::Path::new))
    {
        println!("beside it   {s}");
    }
    if rep.added_end {
        println!("added       bedload.end (completed = false, repaired_from, input_end)");
    }
    println!(
        "output      {} ({} bytes): complete, indexed",
        args.output.display(),
        rep.output_len
    );
    Ok(ExitCode::SUCCESS)
}
