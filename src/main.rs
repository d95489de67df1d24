//! `bedload`: thin entry point. Exit codes: 0 success; 1 error (bad input,
//! failed run, damaged or foreign log file); 2 command-line usage error; 3
//! partial result (`analyse`/`info` on a truncated or otherwise incomplete
//! log, read up to its last complete chunk; `sweep --merge` with entries
//! missing, failed or changed); 130, 143, 129 interrupted by SIGINT (Ctrl-C),
//! SIGTERM or SIGHUP (the log is finished and readable up to the instant it
//! stopped).

use std::process::ExitCode;

mod cli;

// The command line is written against the library's modules as `crate::…`.
use bedload::{analysis, config, formulas, layouts, log, output, physics, record, sweep};

fn main() -> ExitCode {
    match cli::run() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", chain(&e));
            ExitCode::from(1)
        }
    }
}

/// The error and its causes, joined by `: `, each said once: a cause whose
/// text its error already includes (`"{path}: {source}"`) is not repeated.
fn chain(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if out.contains(&text) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
    }
    out
}
