//! The metadata records of a finished log, found through its summary
//! without reading the data: the footer at the end gives the summary
//! section, whose Metadata Index records give each Metadata record's offset.
//! A sweep uses it to tell a finished log of the right config (reused) from
//! a cut one (redone) in a few small reads, whatever the log's size.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

use super::records::op;
use super::records::parse::{Cur, MAGIC};

/// The largest summary section read (a log's is a few KiB plus about 100
/// bytes per chunk).
const SUMMARY_LIMIT: u64 = 256 << 20;

/// Metadata records by name (the last of each name wins).
pub type MetadataByName = BTreeMap<String, BTreeMap<String, String>>;

/// The metadata records of the finished log at `path`, or `None` if it has
/// no footer, summary or metadata index (a log cut before it was finished).
/// An error names the file and what is wrong.
pub fn finished_metadata(path: &Path) -> Result<Option<MetadataByName>, String> {
    let io = |e: std::io::Error| format!("cannot read {}: {e}", path.display());
    let mut f = File::open(path).map_err(io)?;
    let len = f.metadata().map_err(io)?.len();
    // footer record (opcode, length, summary start, offsets start, crc), magic
    const TAIL: u64 = 1 + 8 + 8 + 8 + 4 + 8;
    if len < 8 + TAIL {
        return Ok(None);
    }
    let mut tail = [0u8; TAIL as usize];
    read_at(&mut f, len - TAIL, &mut tail).map_err(io)?;
    if tail[TAIL as usize - 8..] != MAGIC || tail[0] != op::FOOTER {
        return Ok(None);
    }
    let summary_start = u64::from_le_bytes(tail[9..17].try_into().expect("8 bytes"));
    let footer_at = len - TAIL;
    if summary_start == 0 || summary_start < 8 || summary_start > footer_at {
        return Ok(None);
    }
    if footer_at - summary_start > SUMMARY_LIMIT {
        return Err(format!(
            "{}: summary section of {} bytes, more than a log's ({SUMMARY_LIMIT})",
            path.display(),
            footer_at - summary_start
        ));
    }
    let mut summary = vec![0u8; (footer_at - summary_start) as usize];
    read_at(&mut f, summary_start, &mut summary).map_err(io)?;
    let bad = |what: String| {
        format!(
            "{}: summary at byte {summary_start}: {what}",
            path.display()
        )
    };
    let mut c = Cur::new(&summary);
    let mut indexes = Vec::new();
    while !c.is_empty() {
        let opcode = c.take(1, "record opcode").map_err(bad)?[0];
        let n = c.u64("record length").map_err(bad)?;
        let mut body = Cur::new(c.take(n, "record body").map_err(bad)?);
        if opcode == op::METADATA_INDEX {
            let at = body.u64("metadata offset").map_err(bad)?;
            let length = body.u64("metadata length").map_err(bad)?;
            indexes.push((at, length));
        }
    }
    if indexes.is_empty() {
        return Ok(None);
    }
    let mut out = MetadataByName::new();
    for (at, length) in indexes {
        if length < 9 || at.saturating_add(length) > summary_start || length > SUMMARY_LIMIT {
            return Err(bad(format!(
                "metadata index points at bytes {at}..+{length}, outside the data section"
            )));
        }
        let mut rec = vec![0u8; length as usize];
        read_at(&mut f, at, &mut rec).map_err(io)?;
        let bad =
            |what: String| format!("{}: metadata record at byte {at}: {what}", path.display());
        if rec[0] != op::METADATA {
            return Err(bad(format!("opcode 0x{:02X}, expected 0x0C", rec[0])));
        }
        let mut c = Cur::new(&rec[9..]);
        let name = c.string("metadata name").map_err(bad)?;
        let map = c.map("metadata map").map_err(bad)?;
        out.insert(name, map);
    }
    Ok(Some(out))
}

fn read_at(f: &mut File, at: u64, buf: &mut [u8]) -> std::io::Result<()> {
    f.seek(SeekFrom::Start(at))?;
    f.read_exact(buf)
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
