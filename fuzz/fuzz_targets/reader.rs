//! Fuzz target: the streaming log reader (`src/log/reader.rs`) on arbitrary
//! bytes. The bytes are written to a temporary file (the reader reads files),
//! opened with `LogReader::open` and every item is read to the end, then the
//! truncation report and the `bedload.run` check are exercised; twice, the
//! second time skipping chunks of viewer frames (as the analyser does).
//! Errors are fine; a panic, an abort or an out-of-memory is a bug.
//!
//! The target uses the bedload library without its `analysis` feature, so
//! the fuzz build does not instrument polars.
#![no_main]

use std::io::Write;

use libfuzzer_sys::fuzz_target;

use bedload::log::reader::{Item, LogReader};
use bedload::log::run::check_run;

thread_local! {
    static FILE: tempfile_path::TempPath = tempfile_path::TempPath::new();
}

mod tempfile_path {
    /// One scratch file per fuzzing thread, removed at exit.
    pub struct TempPath(pub std::path::PathBuf);
    impl TempPath {
        pub fn new() -> Self {
            let p = std::env::temp_dir().join(format!(
                "bedload-fuzz-{}-{:?}.mcap",
                std::process::id(),
                std::thread::current().id()
            ));
            TempPath(p)
        }
    }
    impl Drop for TempPath {
        fn drop(&mut self) {
            let _ = std::fs::remove_file(&self.0);
        }
    }
}

fuzz_target!(|data: &[u8]| {
    FILE.with(|f| {
        let path = &f.0;
        {
            let mut file = std::fs::File::create(path).expect("scratch file");
            file.write_all(data).expect("write scratch file");
        }
        for skip in [false, true] {
            read_all(path, skip);
        }
    });
});

fn read_all(path: &std::path::Path, skip: bool) {
        let Ok(mut r) = LogReader::open(path) else {
            return;
        };
        r.skip_scene_chunks(skip);
        let mut run = None;
        loop {
            match r.next_item() {
                Ok(Some(Item::Metadata(m))) => {
                    if m.name == "bedload.run" && run.is_none() {
                        run = Some(m);
                    }
                }
                Ok(Some(Item::Message(m))) => {
                    std::hint::black_box(m.data.len());
                }
                Ok(None) => break,
                Err(e) => {
                    std::hint::black_box(e.to_string());
                    break;
                }
            }
        }
        if let Some(t) = r.truncation() {
            std::hint::black_box(t.describe());
        }
        std::hint::black_box((r.channels().len(), r.chunk_totals().chunks));
        let _ = check_run(run.as_ref().map(|m| &m.map));
}
