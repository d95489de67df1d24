//! One verdict per file: a log whose summary says complete may still hold
//! a damaged chunk (a flipped byte fails its chunk's CRC or its
//! decompression). [`damage`] reads every chunk, as `info` and `analyse`
//! do, so that a sweep reuses, and a merge passes, only a log they can
//! read.

use std::path::Path;

use super::reader::LogReader;

/// The first damage found reading every chunk and record of the log at
/// `path` (decompressed, CRCs checked), named with its byte offset; `None`
/// if every record reads.
pub fn damage(path: &Path) -> Option<String> {
    let mut r = match LogReader::open(path) {
        Ok(r) => r,
        Err(e) => return Some(e.to_string()),
    };
    loop {
        match r.next_item() {
            Ok(Some(_)) => {}
            Ok(None) => break,
            Err(e) => return Some(e.to_string()),
        }
    }
    r.truncation().map(|t| t.describe())
}
