//! Fuzz target: `bedload repair` (`src/log/repair.rs`) on arbitrary bytes.
//! The bytes are written to a scratch file and repaired into another; a
//! repair that succeeds must give a file that the log reader reads to its
//! end with no error and no truncation. Errors of the repair itself (not
//! MCAP, ...) are fine; a panic, or a repaired file the reader rejects, is
//! a bug.
#![no_main]

use libfuzzer_sys::fuzz_target;

use bedload::log::{reader, repair};

fn scratch(what: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!(
        "bedload-fuzz-repair-{}-{what}.mcap",
        std::process::id()
    ))
}

fuzz_target!(|data: &[u8]| {
    let input = scratch("in");
    let output = scratch("out");
    std::fs::write(&input, data).expect("scratch file");
    let opts = repair::RepairOptions { force: true };
    if let Ok(rep) = repair::repair(&input, &output, &opts) {
        let mut r = reader::LogReader::open(&output).expect("a repaired file opens");
        let mut n = 0u64;
        while let Some(item) = r.next_item().expect("a repaired file reads") {
            if let reader::Item::Message(_) = item {
                n += 1;
            }
        }
        assert!(r.truncation().is_none(), "a repaired file is complete");
        assert_eq!(n, rep.messages, "every message copied is read back");
    }
});
