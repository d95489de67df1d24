//! The metadata records of a finished log, found through its summary
//! without reading the data: the footer at the end gives the summary
//! section, whose Metadata Index records give each Metadata record's offset.
//! Whether the log is finished is decided by [`super::complete::check`],
//! the one reading of "complete".

use std::path::Path;

pub use super::complete::MetadataByName;
use super::complete::{check, Completeness};

/// The metadata records of the complete log at `path`, or `None` if it is
/// not complete (cut, damaged, not MCAP: [`check`] says why). An error
/// names the file and the OS error.
pub fn finished_metadata(path: &Path) -> Result<Option<MetadataByName>, String> {
    match check(path) {
        Ok(Completeness::Complete(f)) => Ok(Some(f.metadata)),
        Ok(Completeness::Incomplete { .. }) => Ok(None),
        Err(e) => Err(format!("cannot read {}: {e}", path.display())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::writer::{LogWriter, WriterOptions};

    #[test]
    fn metadata_of_finished_logs_only() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.mcap");
        let opts = WriterOptions {
            library: "test".into(),
            chunk_size: 4096,
            chunk_span: u64::MAX,
            compression_level: 1,
        };
        let mut w = LogWriter::create(&path, &opts).unwrap();
        let ch = w
            .add_channel("/spt/state", crate::log::topics::SCHEMA_STATE)
            .unwrap();
        w.write_metadata("first", [("k".into(), "v,1\n".into())].into())
            .unwrap();
        for k in 0..500 {
            w.write_encoded(ch, k as f64, |o| o.extend_from_slice(&[7; 40]))
                .unwrap();
        }
        w.write_metadata("bedload.end", [("completed".into(), "true".into())].into())
            .unwrap();
        w.finish().unwrap();
        let m = finished_metadata(&path).unwrap().expect("finished");
        assert_eq!(m["first"]["k"], "v,1\n");
        assert_eq!(m["bedload.end"]["completed"], "true");
        // every cut of the finished file is "not finished", never an error
        let bytes = std::fs::read(&path).unwrap();
        let cut = dir.path().join("cut.mcap");
        for n in (0..bytes.len()).step_by(97) {
            std::fs::write(&cut, &bytes[..n]).unwrap();
            assert_eq!(finished_metadata(&cut), Ok(None), "cut at {n}");
        }
    }
}
