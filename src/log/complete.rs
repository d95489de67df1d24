//! The one reading of "complete": `info`, `analyse`, `convert`
//! (through [`super::reader::LogReader`]), `sweep --merge` and a sweep
//! task's reuse of a log all decide it here.
//!
//! A log is complete when its records, walked from the header by their
//! lengths (chunk bodies are skipped, not decompressed), reach a data-end
//! record followed by exactly its own summary, footer and end magic, with
//! nothing after them; the summary's CRC (in the footer) holds; and the
//! summary agrees with the data section: the chunk index names every chunk
//! walked at its offset and length with the message-index records found
//! after it (channel and offset), the Statistics record's chunk, metadata
//! and per-channel message counts equal what was walked (a message-index
//! record's length gives its message count), and the metadata index names
//! every metadata record. Message-index records carry no CRC; checked
//! against the CRC-protected chunk index, a reader may trust them to skip
//! chunks. A second header, zeros where a record should start, bytes after
//! the footer (two writers of one file), a cut anywhere, or a summary that
//! does not match its data make the file incomplete, with the byte offset
//! and what was found.

use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::io::{BufReader, Read, Seek};
use std::path::Path;

use super::framing::op;
use super::framing::parse::{Cur, Frame, RecordFile, MAGIC, MAX_RECORD_BYTES, RECORD_HEADER};

/// Metadata records by name (the last of each name wins).
pub type MetadataByName = BTreeMap<String, BTreeMap<String, String>>;

/// The largest region after the data-end record read for the summary (a
/// log's summary is a few KiB plus about 100 bytes per chunk).
const SUMMARY_LIMIT: u64 = 256 << 20;

/// Footer record (opcode, length, summary start, offsets start, CRC).
const FOOTER_LEN: u64 = 1 + 8 + 8 + 8 + 4;

/// What the summary of a complete log says (checked against its data).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Finished {
    /// The metadata records, read through the metadata index.
    pub metadata: MetadataByName,
    /// Messages per channel id (Statistics).
    pub channel_counts: BTreeMap<u16, u64>,
    /// Chunks.
    pub chunks: u64,
    /// Offset of the data-end record.
    pub data_end: u64,
}

/// Why a file is not a complete log.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Problem {
    /// Not an MCAP file at all (empty, or no magic and header).
    NotMcap,
    /// The file ends early: a writer that was stopped or killed.
    Cut,
    /// Damaged or foreign bytes: a second header, bytes after the footer,
    /// a summary that does not match the data.
    Damaged,
}

/// The verdict on a file.
#[derive(Debug, Clone, PartialEq)]
pub enum Completeness {
    /// A complete log.
    Complete(Box<Finished>),
    /// Not one: what kind of problem, at which byte, and what was found.
    Incomplete {
        /// The kind.
        problem: Problem,
        /// Where, bytes from the start of the file.
        offset: u64,
        /// What was found (one line, naming the offset).
        why: String,
    },
}

impl Completeness {
    /// Whether the file is a complete log.
    pub fn is_complete(&self) -> bool {
        matches!(self, Completeness::Complete(_))
    }
}

fn incomplete(problem: Problem, offset: u64, why: String) -> Completeness {
    Completeness::Incomplete {
        problem,
        offset,
        why,
    }
}

/// Decide whether the file at `path` is a complete log. Only an OS error
/// (the file cannot be opened or read) is an error.
pub fn check(path: &Path) -> std::io::Result<Completeness> {
    let f = File::open(path)?;
    let len = f.metadata()?.len();
    let mut file = RecordFile::new(BufReader::with_capacity(64 << 10, f), len, 0);
    check_file(&mut file)
}

/// [`check`] on an open file of records.
pub fn check_file<R: Read + Seek>(file: &mut RecordFile<R>) -> std::io::Result<Completeness> {
    let len = file.file_len();
    if len < 8 {
        let why = match len {
            0 => "the file is empty (0 bytes), not an MCAP file".to_string(),
            n => format!("the file has {n} bytes, fewer than the MCAP magic: not an MCAP file"),
        };
        return Ok(incomplete(Problem::NotMcap, 0, why));
    }
    let mut magic = [0u8; 8];
    file.read_at(0, &mut magic)?;
    if magic != MAGIC {
        let why = format!(
            "not an MCAP file: bytes 0..8 are {magic:02X?}, expected the MCAP magic {MAGIC:02X?}"
        );
        return Ok(incomplete(Problem::NotMcap, 0, why));
    }
    let walked = match walk_data(file)? {
        Ok(w) => w,
        Err(c) => return Ok(c),
    };
    match check_summary(file, &walked)? {
        Ok(f) => Ok(Completeness::Complete(Box::new(f))),
        Err(c) => Ok(c),
    }
}

/// What the walk of the data section found.
#[derive(Debug, Default)]
struct Walked {
    /// Chunks: offset, record length (with its 9-byte frame).
    chunks: Vec<(u64, u64)>,
    /// Per chunk (same order): its message-index records, channel → offset.
    indexes: Vec<BTreeMap<u16, u64>>,
    /// Messages per channel, from the message-index records.
    counts: BTreeMap<u16, u64>,
    /// Metadata records: offset, record length.
    metadata: Vec<(u64, u64)>,
    /// Offset of the data-end record, and the byte after it.
    data_end: u64,
    end: u64,
}

/// What the walk does after a record.
enum Walk {
    /// Go on to the next record.
    On,
    /// The data-end record: the data section is walked.
    DataEnd,
}

impl Walked {
    /// Takes the record at `pos` (its opcode and body length) into the walk.
    fn take<R: Read + Seek>(
        &mut self,
        file: &mut RecordFile<R>,
        pos: u64,
        opcode: u8,
        body: u64,
    ) -> std::io::Result<Verdict<Walk>> {
        match opcode {
            op::HEADER => {
                return Ok(damaged(pos, format!(
                    "a second header record at byte {pos}: another file starts inside this one (two writers of one path?)"
                )))
            }
            0x00 => {
                return Ok(damaged(pos, format!(
                    "zero bytes at byte {pos}, where a record should start (two writers of one path, or a damaged file)"
                )))
            }
            op::CHUNK => {
                self.chunks.push((pos, RECORD_HEADER + body));
                self.indexes.push(BTreeMap::new());
            }
            op::MESSAGE_INDEX => {
                // channel id, then a u32 byte length of (time, offset) pairs
                if body < 6 || (body - 6) % 16 != 0 {
                    return Ok(damaged(pos, format!(
                        "message-index record at byte {pos} of {body} bytes: expected 6 + 16 per message"
                    )));
                }
                let Some(index) = self.indexes.last_mut() else {
                    return Ok(damaged(pos, format!(
                        "message-index record at byte {pos} before any chunk"
                    )));
                };
                let mut ch = [0u8; 2];
                file.read_at(pos + RECORD_HEADER, &mut ch)?;
                let ch = u16::from_le_bytes(ch);
                if index.insert(ch, pos).is_some() {
                    let chunk = self.chunks.last().map_or(0, |c| c.0);
                    return Ok(damaged(pos, format!(
                        "the message-index records after the chunk at byte {chunk} name channel {ch} twice (again at byte {pos}); they carry no CRC"
                    )));
                }
                *self.counts.entry(ch).or_insert(0) += (body - 6) / 16;
            }
            op::METADATA => self.metadata.push((pos, RECORD_HEADER + body)),
            op::DATA_END => {
                self.data_end = pos;
                self.end = pos + RECORD_HEADER + body;
                return Ok(Ok(Walk::DataEnd));
            }
            op::FOOTER => {
                return Ok(damaged(pos, format!(
                    "a footer record at byte {pos} with no data-end record before it"
                )))
            }
            op::SCHEMA | op::CHANNEL | op::MESSAGE | op::ATTACHMENT => {}
            other => {
                return Ok(damaged(pos, format!(
                    "record opcode 0x{other:02X} at byte {pos}, which has no place in a log's data section"
                )))
            }
        }
        Ok(Ok(Walk::On))
    }
}

/// Walk the data section from the header to the data-end record.
fn walk_data<R: Read + Seek>(
    file: &mut RecordFile<R>,
) -> std::io::Result<Result<Walked, Completeness>> {
    let mut w = Walked::default();
    let mut pos = 8;
    let mut first = true;
    loop {
        let frame = file.frame_at(pos)?;
        let (opcode, body) = match frame {
            Frame::Whole { op, len } => (op, len),
            Frame::Short { present: 0 } if first => {
                let why = "the file holds only the MCAP magic: no header record".to_string();
                return Ok(Err(incomplete(Problem::NotMcap, pos, why)));
            }
            Frame::Short { present: 0 } => {
                let why = format!(
                    "the file ends at byte {pos}, between records, with no data-end record: it was not finished"
                );
                return Ok(Err(incomplete(Problem::Cut, pos, why)));
            }
            _ => {
                let why = format!(
                    "cut at byte {pos}: {} (the file was not finished)",
                    frame.cut_description(pos)
                );
                return Ok(Err(incomplete(Problem::Cut, pos, why)));
            }
        };
        let damaged = |why: String| Ok(Err(incomplete(Problem::Damaged, pos, why)));
        if first {
            if opcode != op::HEADER {
                let why = format!(
                    "not an MCAP file: the record at byte 8 has opcode 0x{opcode:02X}, expected the header (0x01)"
                );
                return Ok(Err(incomplete(Problem::NotMcap, pos, why)));
            }
            first = false;
            pos += RECORD_HEADER + body;
            continue;
        }
        if body > MAX_RECORD_BYTES {
            return damaged(format!(
                "record 0x{opcode:02X} at byte {pos} claims {body} bytes, more than the limit of {MAX_RECORD_BYTES}"
            ));
        }
        match w.take(file, pos, opcode, body)? {
            Ok(Walk::On) => {}
            Ok(Walk::DataEnd) => return Ok(Ok(w)),
            Err(c) => return Ok(Err(c)),
        }
        pos += RECORD_HEADER + body;
    }
}

/// The summary's records, parsed.
#[derive(Debug, Default)]
struct Summary {
    stats: Option<Stats>,
    /// offset, length, message-index offsets
    chunk_index: Vec<(u64, u64, BTreeMap<u16, u64>)>,
    /// offset, length, name
    metadata_index: Vec<(u64, u64, String)>,
}

#[derive(Debug, Default)]
struct Stats {
    message_count: u64,
    metadata_count: u32,
    chunk_count: u32,
    channel_counts: BTreeMap<u16, u64>,
}

/// A check's verdict: what it found, or the file's [`Completeness`] when
/// it is not a complete log.
type Verdict<T> = Result<T, Completeness>;

fn damaged<T>(at: u64, why: String) -> Verdict<T> {
    Err(incomplete(Problem::Damaged, at, why))
}

/// Read and check what follows the data-end record: the summary and the
/// footer, the summary against the data section, and the metadata records
/// the summary indexes.
fn check_summary<R: Read + Seek>(
    file: &mut RecordFile<R>,
    w: &Walked,
) -> std::io::Result<Verdict<Finished>> {
    let len = file.file_len();
    let end = w.end;
    let left = len - end;
    if left < FOOTER_LEN + 8 {
        let why = format!(
            "the data section ends at byte {end}, but no summary and footer follow it ({left} bytes): the file was not finished"
        );
        return Ok(Err(incomplete(Problem::Cut, end, why)));
    }
    let mut region = vec![0u8; left.min(SUMMARY_LIMIT) as usize];
    file.read_at(end, &mut region)?;
    let (sum, footer_at) = match parse_summary(&region, end) {
        Ok(s) => s,
        Err((problem, at, why)) => return Ok(Err(incomplete(problem, at, why))),
    };
    let checked = check_footer(&region, end, footer_at, len).and_then(|_| {
        let stats = sum.stats.as_ref().ok_or_else(|| {
            incomplete(
                Problem::Damaged,
                end,
                format!("the summary at byte {end} has no Statistics record"),
            )
        })?;
        check_chunks(&sum, stats, w)?;
        check_counts(stats, w)?;
        check_metadata_index(&sum, stats, w)?;
        Ok(stats)
    });
    let stats = match checked {
        Ok(s) => s,
        Err(c) => return Ok(Err(c)),
    };
    let metadata = match read_metadata(file, &sum)? {
        Ok(m) => m,
        Err(c) => return Ok(Err(c)),
    };
    Ok(Ok(Finished {
        metadata,
        channel_counts: stats.channel_counts.clone(),
        chunks: w.chunks.len() as u64,
        data_end: w.data_end,
    }))
}

/// The footer: its fields, then the magic, then nothing; the summary where
/// it says, with its CRC.
fn check_footer(region: &[u8], end: u64, footer_at: u64, len: u64) -> Verdict<()> {
    let f = &region[(footer_at - end) as usize..];
    let summary_start = u64::from_le_bytes(f[9..17].try_into().expect("8 bytes"));
    let summary_crc = u32::from_le_bytes(f[25..29].try_into().expect("4 bytes"));
    let file_end = footer_at + FOOTER_LEN + 8;
    if f.len() < (FOOTER_LEN + 8) as usize || f[FOOTER_LEN as usize..][..8] != MAGIC {
        return Err(incomplete(
            Problem::Cut,
            footer_at,
            format!("the footer at byte {footer_at} is not followed by the MCAP magic"),
        ));
    }
    if file_end != len {
        return damaged(
            file_end,
            format!(
                "the file goes on for {} bytes after its footer (at byte {footer_at}) and end magic: bytes of another writer of the same path, or appended data",
                len - file_end
            ),
        );
    }
    if summary_start != end {
        return damaged(
            footer_at,
            format!(
                "the footer at byte {footer_at} puts the summary at byte {summary_start}, but the data section ends at byte {end}"
            ),
        );
    }
    if summary_crc != 0 {
        let crc = crc32fast::hash(&region[..(footer_at - end + FOOTER_LEN - 4) as usize]);
        if crc != summary_crc {
            return damaged(
                end,
                format!(
                    "the summary section at byte {end} fails its CRC (footer says {summary_crc:08X}, the bytes give {crc:08X})"
                ),
            );
        }
    }
    Ok(())
}

/// The chunk index against the chunks and message-index records walked.
fn check_chunks(sum: &Summary, stats: &Stats, w: &Walked) -> Verdict<()> {
    let end = w.end;
    if stats.chunk_count as usize != w.chunks.len() || sum.chunk_index.len() != w.chunks.len() {
        return damaged(
            end,
            format!(
                "the summary counts {} chunks ({} chunk-index records), the data section holds {}",
                stats.chunk_count,
                sum.chunk_index.len(),
                w.chunks.len()
            ),
        );
    }
    for (k, ((off, length), walked)) in w.chunks.iter().zip(&w.indexes).enumerate() {
        let (i_off, i_len, i_idx) = &sum.chunk_index[k];
        if (i_off, i_len) != (off, length) {
            return damaged(
                *off,
                format!(
                    "chunk {k} is at byte {off} ({length} bytes); the chunk index says byte {i_off} ({i_len} bytes)"
                ),
            );
        }
        if i_idx != walked {
            return damaged(
                *off,
                format!(
                    "the message-index records after the chunk at byte {off} name channels {:?}; the chunk index (CRC-protected) says {:?}",
                    walked.iter().collect::<Vec<_>>(),
                    i_idx.iter().collect::<Vec<_>>()
                ),
            );
        }
    }
    Ok(())
}

/// The Statistics record's message counts against the message indexes.
fn check_counts(stats: &Stats, w: &Walked) -> Verdict<()> {
    let nonzero = |m: &BTreeMap<u16, u64>| -> BTreeMap<u16, u64> {
        m.iter()
            .filter(|(_, n)| **n > 0)
            .map(|(k, v)| (*k, *v))
            .collect()
    };
    if nonzero(&stats.channel_counts) != nonzero(&w.counts)
        || stats.message_count != w.counts.values().sum::<u64>()
    {
        return damaged(
            w.end,
            format!(
                "the Statistics record counts {} messages ({:?} by channel); the message indexes of the data section give {} ({:?})",
                stats.message_count,
                nonzero(&stats.channel_counts),
                w.counts.values().sum::<u64>(),
                nonzero(&w.counts)
            ),
        );
    }
    Ok(())
}

/// The metadata index against the metadata records walked.
fn check_metadata_index(sum: &Summary, stats: &Stats, w: &Walked) -> Verdict<()> {
    let index: BTreeSet<(u64, u64)> = sum.metadata_index.iter().map(|m| (m.0, m.1)).collect();
    let walked: BTreeSet<(u64, u64)> = w.metadata.iter().copied().collect();
    if stats.metadata_count as usize != w.metadata.len() || index != walked {
        return damaged(
            w.end,
            format!(
                "the summary indexes {} metadata records (Statistics: {}), the data section holds {} at other offsets",
                index.len(),
                stats.metadata_count,
                w.metadata.len()
            ),
        );
    }
    Ok(())
}

/// The metadata records the summary indexes, each with the name the index
/// gives it.
fn read_metadata<R: Read + Seek>(
    file: &mut RecordFile<R>,
    sum: &Summary,
) -> std::io::Result<Verdict<MetadataByName>> {
    let mut metadata = MetadataByName::new();
    let mut buf = Vec::new();
    for (at, length, name) in &sum.metadata_index {
        file.body(*at, length - RECORD_HEADER, &mut buf)?;
        let mut c = Cur::new(&buf);
        let parsed = c
            .string("metadata name")
            .and_then(|n| Ok((n, c.map("metadata map")?)));
        match parsed {
            Ok((n, map)) if n == *name => {
                metadata.insert(n, map);
            }
            Ok((n, _)) => {
                return Ok(damaged(
                    *at,
                    format!("the metadata record at byte {at} is `{n}`, the index says `{name}`"),
                ))
            }
            Err(e) => return Ok(damaged(*at, format!("metadata record at byte {at}: {e}"))),
        }
    }
    Ok(Ok(metadata))
}

type SummaryError = (Problem, u64, String);

/// The summary records in `region` (the bytes from `end` on), up to the
/// footer; the footer's offset.
fn parse_summary(region: &[u8], end: u64) -> Result<(Summary, u64), SummaryError> {
    let mut s = Summary::default();
    let mut p = 0usize;
    loop {
        let at = end + p as u64;
        if region.len() - p < RECORD_HEADER as usize {
            let why = format!(
                "the summary section from byte {end} is cut at byte {at}, before its footer (the file was not finished)"
            );
            return Err((Problem::Cut, at, why));
        }
        let opcode = region[p];
        let n = u64::from_le_bytes(region[p + 1..p + 9].try_into().expect("8 bytes"));
        let body_at = p + RECORD_HEADER as usize;
        if n > (region.len() - body_at) as u64 {
            let why = format!(
                "summary record 0x{opcode:02X} at byte {at} claims {n} bytes, {} present (the file was not finished, or is damaged)",
                region.len() - body_at
            );
            return Err((Problem::Cut, at, why));
        }
        let body = &region[body_at..body_at + n as usize];
        let bad = |what: String| {
            (
                Problem::Damaged,
                at,
                format!("summary record 0x{opcode:02X} at byte {at}: {what}"),
            )
        };
        let mut c = Cur::new(body);
        match opcode {
            op::FOOTER => {
                if n != FOOTER_LEN - RECORD_HEADER {
                    return Err(bad(format!("footer of {n} bytes, expected 20")));
                }
                return Ok((s, at));
            }
            op::STATISTICS => {
                let message_count = c.u64("message count").map_err(bad)?;
                c.u16("schema count").map_err(bad)?;
                c.u32("channel count").map_err(bad)?;
                c.u32("attachment count").map_err(bad)?;
                let metadata_count = c.u32("metadata count").map_err(bad)?;
                let chunk_count = c.u32("chunk count").map_err(bad)?;
                c.u64("message start time").map_err(bad)?;
                c.u64("message end time").map_err(bad)?;
                let mut m = Cur::new(c.bytes32("channel message counts").map_err(bad)?);
                let mut channel_counts = BTreeMap::new();
                while !m.is_empty() {
                    let ch = m.u16("channel id").map_err(bad)?;
                    let k = m.u64("message count").map_err(bad)?;
                    channel_counts.insert(ch, k);
                }
                s.stats = Some(Stats {
                    message_count,
                    metadata_count,
                    chunk_count,
                    channel_counts,
                });
            }
            op::CHUNK_INDEX => {
                c.u64("message start time").map_err(bad)?;
                c.u64("message end time").map_err(bad)?;
                let offset = c.u64("chunk start offset").map_err(bad)?;
                let length = c.u64("chunk length").map_err(bad)?;
                let mut m = Cur::new(c.bytes32("message index offsets").map_err(bad)?);
                let mut idx = BTreeMap::new();
                while !m.is_empty() {
                    let ch = m.u16("channel id").map_err(bad)?;
                    let o = m.u64("message index offset").map_err(bad)?;
                    idx.insert(ch, o);
                }
                s.chunk_index.push((offset, length, idx));
            }
            op::METADATA_INDEX => {
                let offset = c.u64("metadata offset").map_err(bad)?;
                let length = c.u64("metadata length").map_err(bad)?;
                let name = c.string("metadata name").map_err(bad)?;
                if !(RECORD_HEADER..=SUMMARY_LIMIT).contains(&length)
                    || offset.saturating_add(length) > end
                {
                    return Err(bad(format!(
                        "metadata index points at bytes {offset}..+{length}, outside the data section"
                    )));
                }
                s.metadata_index.push((offset, length, name));
            }
            op::SCHEMA | op::CHANNEL | op::SUMMARY_OFFSET | op::ATTACHMENT_INDEX => {}
            0x00 => {
                return Err(bad(
                    "zero bytes where a summary record should start".to_string()
                ))
            }
            other => {
                return Err(bad(format!(
                    "opcode 0x{other:02X} has no place in a summary section"
                )))
            }
        }
        p = body_at + n as usize;
    }
}
