//! Stop requests from outside: SIGINT (Ctrl-C), SIGTERM (`scancel`, a
//! scheduler's time limit, `docker stop`, `kill`) and SIGHUP (a closed
//! terminal). Each only sets a flag; the recording checks it after every
//! step, stops there and finishes its file (summary and indexes), so a
//! scheduler's grace period (Slurm's `KillWait`, 30 s by default) is ample.
//! The process then exits with `128 + signal number`: 130 for SIGINT, 143
//! for SIGTERM, 129 for SIGHUP.

use std::process::ExitCode;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use anyhow::Context;
use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};

/// The signals that ask a run to stop and finish its file.
const STOP_SIGNALS: [i32; 3] = [SIGINT, SIGTERM, SIGHUP];

/// Which stop signal arrived last (0: none).
#[derive(Debug, Clone)]
pub struct StopSignal(Arc<AtomicUsize>);

impl StopSignal {
    /// Catch SIGINT, SIGTERM and SIGHUP from now on.
    pub fn install() -> anyhow::Result<StopSignal> {
        let flag = Arc::new(AtomicUsize::new(0));
        for sig in STOP_SIGNALS {
            signal_hook::flag::register_usize(sig, flag.clone(), sig as usize)
                .with_context(|| format!("cannot install a handler for {}", name(sig)))?;
        }
        Ok(StopSignal(flag))
    }

    /// A flag no signal sets (for tests).
    #[cfg(test)]
    pub fn never() -> StopSignal {
        StopSignal(Arc::new(AtomicUsize::new(0)))
    }

    /// The signal that asked to stop, if any.
    pub fn received(&self) -> Option<i32> {
        match self.0.load(Ordering::Relaxed) {
            0 => None,
            s => i32::try_from(s).ok(),
        }
    }

    /// A stop was asked for.
    pub fn requested(&self) -> bool {
        self.received().is_some()
    }

    /// The exit code for a run stopped by the signal received (130 if none
    /// is recorded, as for Ctrl-C).
    pub fn exit_code(&self) -> ExitCode {
        ExitCode::from(exit_code_of(self.received().unwrap_or(SIGINT)))
    }

    /// The name of the signal received (`SIGTERM`, …).
    pub fn name(&self) -> &'static str {
        name(self.received().unwrap_or(SIGINT))
    }
}

/// `128 + signal number`, the shells' convention.
pub fn exit_code_of(sig: i32) -> u8 {
    u8::try_from(128 + sig).unwrap_or(u8::MAX)
}

fn name(sig: i32) -> &'static str {
    match sig {
        SIGINT => "SIGINT",
        SIGTERM => "SIGTERM",
        SIGHUP => "SIGHUP",
        _ => "a signal",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exit_codes_follow_the_shell_convention() {
        assert_eq!(exit_code_of(SIGINT), 130);
        assert_eq!(exit_code_of(SIGTERM), 143);
        assert_eq!(exit_code_of(SIGHUP), 129);
        let s = StopSignal::never();
        assert!(!s.requested());
        s.0.store(SIGTERM as usize, Ordering::Relaxed);
        assert_eq!((s.received(), s.name()), (Some(SIGTERM), "SIGTERM"));
    }
}
