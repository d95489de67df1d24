//! `bedload`: thin entry point. Exit codes: 0 success; 1 error (bad input,
//! failed run, damaged or foreign log file); 2 command-line usage error; 3
//! partial result (`analyse`/`info` on a truncated log, read up to its last
//! complete chunk; `sweep --merge` with entries missing or failed); 130,
//! 143, 129 interrupted by SIGINT (Ctrl-C), SIGTERM or SIGHUP (the log is
//! finished and readable up to the instant it stopped).

use std::process::ExitCode;

fn main() -> ExitCode {
    match bedload::cli::run() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}
