//! `bedload repair`: rewrite everything readable from a truncated (recorder
//! killed) or damaged MCAP log into a complete, indexed log.
//!
//! The input is walked front to back, one top-level record at a time, with
//! every length checked against the bytes present (as in
//! [`crate::log::reader`]). Each chunk is decompressed and its CRC checked;
//! only then are its schemas, channels and messages copied. Metadata records
//! and attachments outside chunks are copied too. The output keeps the
//! input's header (`library`, `profile`), its schema and channel ids, topics,
//! encodings and channel metadata, and every message's sequence, log and
//! publish times; it is written by the `mcap` crate's writer with zstd
//! chunks, message and chunk indexes, statistics and a summary.
//!
//! A damaged record (bad CRC, undecodable chunk, impossible length) is
//! skipped: the walk looks for the next complete, valid chunk or metadata
//! record after it, and the bytes in between are reported as lost. A cut
//! (the file ends inside a record) ends the walk. The walk stops at the
//! data-end record (the summary that follows is rebuilt, not copied).
//!
//! If the input has no `bedload.end` record, one is added with
//! `completed = false`, `repaired_from` (the input path), `input_end` (where
//! and how the input ended) and `STAGE.t_end` (the last simulated time read
//! for each stage, s).

use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::io::{BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use mcap::records::{self, Record};
use mcap::{Compression, WriteOptions};

use super::reader::{Cur, MAGIC, MAX_RECORD_BYTES};
use super::records::op::{
    ATTACHMENT as OP_ATTACHMENT, CHANNEL as OP_CHANNEL, CHUNK as OP_CHUNK, DATA_END as OP_DATA_END,
    FOOTER as OP_FOOTER, HEADER as OP_HEADER, MESSAGE as OP_MESSAGE, METADATA as OP_METADATA,
    SCHEMA as OP_SCHEMA,
};
use super::topics::Stage;

/// Name of the metadata record that says how a run ended.
pub const META_END: &str = "bedload.end";

/// Parses the records repair uses (header, schema, channel, message,
/// chunk, metadata, attachment), bounded by the body; `Ok(None)` for the
/// others, which repair skips.
fn parse(op: u8, body: &[u8]) -> Result<Option<Record<'_>>, String> {
    use std::borrow::Cow;
    let mut c = Cur::new(body);
    let c = &mut c;
    Ok(Some(match op {
        OP_HEADER => Record::Header(records::Header {
            profile: c.string("header profile")?,
            library: c.string("header library")?,
        }),
        OP_SCHEMA => Record::Schema {
            header: records::SchemaHeader {
                id: c.u16("schema id")?,
                name: c.string("schema name")?,
                encoding: c.string("schema encoding")?,
            },
            data: Cow::Borrowed(c.bytes32("schema data")?),
        },
        OP_CHANNEL => Record::Channel(records::Channel {
            id: c.u16("channel id")?,
            schema_id: c.u16("channel schema id")?,
            topic: c.string("channel topic")?,
            message_encoding: c.string("channel message encoding")?,
            metadata: c.map("channel metadata")?,
        }),
        OP_MESSAGE => Record::Message {
            header: records::MessageHeader {
                channel_id: c.u16("message channel id")?,
                sequence: c.u32("message sequence")?,
                log_time: c.u64("message log_time")?,
                publish_time: c.u64("message publish_time")?,
            },
            data: Cow::Borrowed(c.rest()),
        },
        OP_CHUNK => {
            let header = records::ChunkHeader {
                message_start_time: c.u64("chunk start time")?,
                message_end_time: c.u64("chunk end time")?,
                uncompressed_size: c.u64("chunk uncompressed size")?,
                uncompressed_crc: c.u32("chunk CRC")?,
                compression: c.string("chunk compression")?,
                compressed_size: c.u64("chunk records length")?,
            };
            let data = c.take(header.compressed_size, "chunk records")?;
            Record::Chunk {
                header,
                data: Cow::Borrowed(data),
            }
        }
        OP_METADATA => Record::Metadata(records::Metadata {
            name: c.string("metadata name")?,
            metadata: c.map("metadata map")?,
        }),
        OP_ATTACHMENT => {
            let header = records::AttachmentHeader {
                log_time: c.u64("attachment log_time")?,
                create_time: c.u64("attachment create_time")?,
                name: c.string("attachment name")?,
                media_type: c.string("attachment media type")?,
            };
            let n = c.u64("attachment data length")?;
            let data = c.take(n, "attachment data")?;
            let crc = c.u32("attachment CRC")?;
            Record::Attachment {
                header,
                data: Cow::Borrowed(data),
                crc,
            }
        }
        _ => return Ok(None),
    }))
}

/// Errors that stop a repair (nothing usable was written).
#[derive(Debug, thiserror::Error)]
pub enum RepairError {
    /// The input could not be read.
    #[error("cannot read {path}: {source}")]
    Input {
        /// The input.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The input is not MCAP (no magic or no header record).
    #[error("{path} is not an MCAP file: {why}; nothing to repair")]
    NotMcap {
        /// The input.
        path: String,
        /// What was found.
        why: String,
    },
    /// The output exists and `force` was not given.
    #[error("output {0} exists: pass --force to overwrite it, or choose another path with -o")]
    OutputExists(String),
    /// The output is the input.
    #[error("output {0} is the input file: repair never overwrites its input")]
    OutputIsInput(String),
    /// Writing the output failed.
    #[error("writing {path} failed: {source}")]
    Output {
        /// The output.
        path: String,
        /// What failed.
        source: anyhow::Error,
    },
}

/// A byte range of the input that could not be used.
#[derive(Debug, Clone, PartialEq)]
pub struct Lost {
    /// First byte.
    pub offset: u64,
    /// Length, bytes.
    pub len: u64,
    /// Why.
    pub why: String,
}

/// What a repair recovered and lost.
#[derive(Debug, Clone, Default)]
pub struct RepairReport {
    /// Input length, bytes.
    pub input_len: u64,
    /// Output length, bytes.
    pub output_len: u64,
    /// Whether the input's data section ended with a data-end record.
    pub data_end_seen: bool,
    /// Where and how the input ended (one line).
    pub input_end: String,
    /// Complete chunks copied.
    pub chunks: u64,
    /// Input bytes of the records copied (chunks, metadata, ...).
    pub recovered_bytes: u64,
    /// Messages copied.
    pub messages: u64,
    /// Metadata records copied (not counting an added `bedload.end`).
    pub metadata: u64,
    /// Schemas and channels copied.
    pub schemas: u64,
    /// Channels copied.
    pub channels: u64,
    /// Attachments copied.
    pub attachments: u64,
    /// Messages dropped because their channel was never defined.
    pub orphan_messages: u64,
    /// Unusable byte ranges of the input.
    pub lost: Vec<Lost>,
    /// Oddities that did not stop the repair.
    pub warnings: Vec<String>,
    /// Last `log_time` copied per stage (`spt`, `mpt`), ns.
    pub last_log_time: BTreeMap<&'static str, u64>,
    /// Whether a `bedload.end` record was added.
    pub added_end: bool,
}

impl RepairReport {
    /// Bytes of the input that were lost.
    pub fn lost_bytes(&self) -> u64 {
        self.lost.iter().map(|l| l.len).sum()
    }
}

/// Options of a repair.
#[derive(Debug, Clone, Default)]
pub struct RepairOptions {
    /// Replace an existing output file.
    pub force: bool,
}

/// The input, read at offsets, every length checked against its size.
struct Input {
    file: File,
    len: u64,
    path: String,
}

impl Input {
    fn read_at(&mut self, off: u64, n: u64) -> std::io::Result<Vec<u8>> {
        self.file.seek(SeekFrom::Start(off))?;
        let mut b = vec![0u8; n as usize];
        self.file.read_exact(&mut b)?;
        Ok(b)
    }
}

/// A record that is usable as it stands (checked), or why not.
enum Frame {
    /// A record of `len` body bytes at `off`, with its body.
    Record { op: u8, body: Vec<u8> },
    /// The file ends inside this record.
    Cut(String),
    /// The record is impossible (its length).
    Bad(String),
}

fn frame(input: &mut Input, off: u64) -> std::io::Result<Frame> {
    let remaining = input.len.saturating_sub(off);
    if remaining < 9 {
        return Ok(Frame::Cut(if remaining == 0 {
            "the file ends between records, with no data-end record".into()
        } else {
            format!("record header of 9 bytes, {remaining} present")
        }));
    }
    let h = input.read_at(off, 9)?;
    let op = h[0];
    let len = u64::from_le_bytes(h[1..9].try_into().expect("8 bytes"));
    if len > remaining - 9 {
        return Ok(Frame::Cut(if len == u64::MAX {
            // the mcap writer's placeholder, filled in when the chunk closes
            format!(
                "record 0x{op:02X} still being written (length not filled in), {} bytes present",
                remaining - 9
            )
        } else {
            format!(
                "record 0x{op:02X} of {len} bytes, {} present",
                remaining - 9
            )
        }));
    }
    if len > MAX_RECORD_BYTES {
        return Ok(Frame::Bad(format!(
            "record 0x{op:02X} claims {len} bytes, more than the limit of {MAX_RECORD_BYTES}"
        )));
    }
    let body = input.read_at(off + 9, len)?;
    Ok(Frame::Record { op, body })
}

/// The decompressed records of a chunk body, CRC checked.
fn chunk_records(body: &[u8]) -> Result<Vec<u8>, String> {
    let rec = parse(OP_CHUNK, body).map_err(|e| format!("malformed chunk: {e}"))?;
    let Some(Record::Chunk { header, data }) = rec else {
        return Err("malformed chunk".into());
    };
    if header.uncompressed_size > MAX_RECORD_BYTES {
        return Err(format!(
            "chunk claims {} uncompressed bytes, more than the limit of {MAX_RECORD_BYTES}",
            header.uncompressed_size
        ));
    }
    let out = match header.compression.as_str() {
        "" => data.to_vec(),
        "zstd" => zstd::bulk::decompress(&data, header.uncompressed_size as usize)
            .map_err(|e| format!("zstd data does not decompress: {e}"))?,
        other => return Err(format!("{other} compression is not supported")),
    };
    if out.len() as u64 != header.uncompressed_size {
        return Err(format!(
            "decompresses to {} bytes, the header says {}",
            out.len(),
            header.uncompressed_size
        ));
    }
    if header.uncompressed_crc != 0 {
        let crc = crc32fast::hash(&out);
        if crc != header.uncompressed_crc {
            return Err(format!(
                "CRC mismatch (header says {:08X}, data gives {crc:08X})",
                header.uncompressed_crc
            ));
        }
    }
    Ok(out)
}

/// Splits decompressed chunk records into (opcode, body) pairs, bounded.
fn split_records(b: &[u8]) -> Result<Vec<(u8, &[u8])>, String> {
    let mut v = Vec::new();
    let mut p = 0usize;
    while p < b.len() {
        if b.len() - p < 9 {
            return Err(format!("record header at chunk byte {p} cut"));
        }
        let op = b[p];
        let len = u64::from_le_bytes(b[p + 1..p + 9].try_into().expect("8 bytes"));
        if len > (b.len() - p - 9) as u64 {
            return Err(format!(
                "record 0x{op:02X} at chunk byte {p} claims {len} bytes, beyond the chunk"
            ));
        }
        v.push((op, &b[p + 9..p + 9 + len as usize]));
        p += 9 + len as usize;
    }
    Ok(v)
}

/// A metadata body that parses exactly (used when resynchronising).
fn exact_metadata(body: &[u8]) -> bool {
    let u32_at = |p: usize| -> Option<usize> {
        Some(u32::from_le_bytes(body.get(p..p + 4)?.try_into().ok()?) as usize)
    };
    let Some(n) = u32_at(0) else { return false };
    if n == 0 || body.len() < 4 + n {
        return false;
    }
    if std::str::from_utf8(&body[4..4 + n]).is_err() {
        return false;
    }
    let Some(m) = u32_at(4 + n) else { return false };
    body.len() == 8 + n + m && parse(OP_METADATA, body).is_ok()
}

/// The next offset after `from` where a complete, valid chunk, metadata or
/// data-end record starts, if any.
fn resync(input: &mut Input, from: u64) -> std::io::Result<Option<u64>> {
    const WIN: u64 = 1 << 20;
    let mut start = from;
    while start + 9 <= input.len {
        let n = (WIN + 9).min(input.len - start);
        let w = input.read_at(start, n)?;
        for i in 0..(w.len() - 8) {
            let op = w[i];
            if op != OP_CHUNK && op != OP_METADATA && op != OP_DATA_END {
                continue;
            }
            let off = start + i as u64;
            let len = u64::from_le_bytes(w[i + 1..i + 9].try_into().expect("8 bytes"));
            if len > MAX_RECORD_BYTES || len > input.len - off - 9 {
                continue;
            }
            if op == OP_DATA_END {
                if len == 4 {
                    return Ok(Some(off));
                }
                continue;
            }
            let body = input.read_at(off + 9, len)?;
            let ok = if op == OP_CHUNK {
                chunk_records(&body).is_ok_and(|r| split_records(&r).is_ok())
            } else {
                exact_metadata(&body)
            };
            if ok {
                return Ok(Some(off));
            }
        }
        start += WIN;
    }
    Ok(None)
}

/// Whether a well-formed record (known opcode, length within the file,
/// body that parses) starts at `off`, or the file ends there.
fn record_starts(input: &mut Input, off: u64) -> std::io::Result<bool> {
    if off == input.len {
        return Ok(true);
    }
    Ok(match frame(input, off)? {
        Frame::Record { op, body } => {
            (OP_HEADER + 1..=OP_DATA_END).contains(&op) && parse(op, &body).is_ok()
        }
        _ => false,
    })
}

/// The output being written, with the input's ids.
struct Out {
    w: mcap::Writer<BufWriter<File>>,
    /// Input schema id → whether it is in the output.
    schemas: BTreeSet<u16>,
    /// Input channel id → stage of its topic.
    channels: BTreeMap<u16, Option<Stage>>,
    end_seen: bool,
}

impl Out {
    fn record(&mut self, rec: Record<'_>, rep: &mut RepairReport) -> Result<(), mcap::McapError> {
        match rec {
            Record::Schema { header, data } => {
                if header.id == 0 {
                    rep.warnings
                        .push("a schema record with the invalid id 0 was skipped".into());
                    return Ok(());
                }
                match self
                    .w
                    .add_schema_with_id(header.id, &header.name, &header.encoding, &data)
                {
                    Ok(_) => {
                        if self.schemas.insert(header.id) {
                            rep.schemas += 1;
                        }
                    }
                    Err(mcap::McapError::ConflictingSchemas(n)) => rep.warnings.push(format!(
                        "schema {} ({n}) is defined twice with different content; the first is kept",
                        header.id
                    )),
                    Err(e) => return Err(e),
                }
            }
            Record::Channel(c) => {
                let mut schema_id = c.schema_id;
                if schema_id != 0 && !self.schemas.contains(&schema_id) {
                    rep.warnings.push(format!(
                        "channel {} ({}) refers to schema {schema_id}, which was lost; written without a schema",
                        c.id, c.topic
                    ));
                    schema_id = 0;
                }
                match self.w.add_channel_with_id(
                    c.id,
                    schema_id,
                    &c.topic,
                    &c.message_encoding,
                    &c.metadata,
                ) {
                    Ok(_) => {
                        if let std::collections::btree_map::Entry::Vacant(e) =
                            self.channels.entry(c.id)
                        {
                            e.insert(
                                c.topic
                                    .trim_start_matches('/')
                                    .split('/')
                                    .next()
                                    .and_then(Stage::from_name),
                            );
                            rep.channels += 1;
                        }
                    }
                    Err(mcap::McapError::ConflictingChannels(t)) => rep.warnings.push(format!(
                        "channel {} ({t}) is defined twice with different content; the first is kept",
                        c.id
                    )),
                    Err(e) => return Err(e),
                }
            }
            Record::Message { header, data } => match self.channels.get(&header.channel_id) {
                Some(stage) => {
                    self.w.write_to_known_channel(&header, &data)?;
                    rep.messages += 1;
                    if let Some(s) = stage {
                        let e = rep.last_log_time.entry(s.name()).or_insert(header.log_time);
                        *e = (*e).max(header.log_time);
                    }
                }
                None => rep.orphan_messages += 1,
            },
            Record::Metadata(m) => {
                if m.name == META_END {
                    self.end_seen = true;
                }
                self.w.write_metadata(&m)?;
                rep.metadata += 1;
            }
            Record::Attachment { header, data, .. } => {
                self.w.attach(&mcap::Attachment {
                    log_time: header.log_time,
                    create_time: header.create_time,
                    name: header.name,
                    media_type: header.media_type,
                    data,
                })?;
                rep.attachments += 1;
            }
            _ => {}
        }
        Ok(())
    }
}

fn describe_times(t: &BTreeMap<&'static str, u64>) -> String {
    if t.is_empty() {
        return "no messages".into();
    }
    t.iter()
        .map(|(s, ns)| format!("{s} at t = {} s", *ns as f64 * 1e-9))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Repairs `input` into `output` (see the module documentation). The output
/// is written to a temporary file beside it and renamed into place only when
/// complete, so a failed repair never leaves a file at `output`.
pub fn repair(
    input: &Path,
    output: &Path,
    opts: &RepairOptions,
) -> Result<RepairReport, RepairError> {
    let in_err = |source| RepairError::Input {
        path: input.display().to_string(),
        source,
    };
    let file = File::open(input).map_err(in_err)?;
    let len = file.metadata().map_err(in_err)?.len();
    if let (Ok(a), Ok(b)) = (input.canonicalize(), output.canonicalize()) {
        if a == b {
            return Err(RepairError::OutputIsInput(output.display().to_string()));
        }
    }
    if output.exists() && !opts.force {
        return Err(RepairError::OutputExists(output.display().to_string()));
    }
    let mut inp = Input {
        file,
        len,
        path: input.display().to_string(),
    };
    let not_mcap = |why: String| RepairError::NotMcap {
        path: input.display().to_string(),
        why,
    };
    if len < 8 {
        return Err(not_mcap(format!(
            "{len} bytes, shorter than the MCAP magic"
        )));
    }
    let magic = inp.read_at(0, 8).map_err(in_err)?;
    if magic != MAGIC {
        return Err(not_mcap(format!(
            "bytes 0..8 are {magic:02X?}, expected the MCAP magic"
        )));
    }
    let header = match frame(&mut inp, 8).map_err(in_err)? {
        Frame::Record {
            op: OP_HEADER,
            body,
        } => match parse(OP_HEADER, &body) {
            Ok(Some(Record::Header(h))) => h,
            _ => return Err(not_mcap("the header record at byte 8 is malformed".into())),
        },
        Frame::Record { op, .. } => {
            return Err(not_mcap(format!(
                "the record at byte 8 has opcode 0x{op:02X}, expected the header (0x01)"
            )))
        }
        Frame::Cut(w) | Frame::Bad(w) => {
            return Err(not_mcap(format!("the header at byte 8 is incomplete: {w}")))
        }
    };

    let dir = output
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."));
    let out_err = |source: anyhow::Error| RepairError::Output {
        path: output.display().to_string(),
        source,
    };
    let tmp = tempfile_in(&dir, output).map_err(|e| out_err(e.into()))?;
    let result = (|| -> Result<RepairReport, RepairError> {
        let f = File::create(&tmp).map_err(|e| out_err(e.into()))?;
        let w = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .compression_level(1)
            .compression_threads(0)
            .chunk_size(Some(1 << 20))
            .library(header.library.clone())
            .profile(header.profile.clone())
            .create(BufWriter::with_capacity(1 << 20, f))
            .map_err(|e| out_err(e.into()))?;
        let mut out = Out {
            w,
            schemas: BTreeSet::new(),
            channels: BTreeMap::new(),
            end_seen: false,
        };
        let mut rep = RepairReport {
            input_len: len,
            ..Default::default()
        };
        walk(&mut inp, &mut out, &mut rep).map_err(|e| match e {
            WalkError::Input(e) => in_err(e),
            WalkError::Output(e) => out_err(e.into()),
        })?;
        if !out.end_seen {
            let mut m = BTreeMap::from([
                ("completed".to_string(), "false".to_string()),
                ("repaired_from".to_string(), inp.path.clone()),
                ("input_end".to_string(), rep.input_end.clone()),
            ]);
            for (s, ns) in &rep.last_log_time {
                m.insert(format!("{s}.t_end"), (*ns as f64 * 1e-9).to_string());
            }
            out.w
                .write_metadata(&records::Metadata {
                    name: META_END.into(),
                    metadata: m,
                })
                .map_err(|e| out_err(e.into()))?;
            rep.added_end = true;
        }
        out.w.finish().map_err(|e| out_err(e.into()))?;
        let mut bw = out.w.into_inner();
        bw.flush().map_err(|e| out_err(e.into()))?;
        let f = bw
            .into_inner()
            .map_err(|e| out_err(e.into_error().into()))?;
        f.sync_all().map_err(|e| out_err(e.into()))?;
        rep.output_len = f.metadata().map_err(|e| out_err(e.into()))?.len();
        Ok(rep)
    })();
    match result {
        Ok(rep) => {
            if output.exists() && !opts.force {
                let _ = std::fs::remove_file(&tmp);
                return Err(RepairError::OutputExists(output.display().to_string()));
            }
            std::fs::rename(&tmp, output).map_err(|e| {
                let _ = std::fs::remove_file(&tmp);
                out_err(e.into())
            })?;
            Ok(rep)
        }
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(e)
        }
    }
}

/// A fresh path in `dir` for the temporary output.
pub(crate) fn tempfile_in(dir: &Path, output: &Path) -> std::io::Result<PathBuf> {
    let stem = output
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "repair".into());
    for k in 0..1000u32 {
        let p = dir.join(format!(".{stem}.repair-{}-{k}.tmp", std::process::id()));
        match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&p)
        {
            Ok(_) => return Ok(p),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e),
        }
    }
    Err(std::io::Error::other("no free temporary file name"))
}

enum WalkError {
    Input(std::io::Error),
    Output(mcap::McapError),
}

impl From<mcap::McapError> for WalkError {
    fn from(e: mcap::McapError) -> Self {
        WalkError::Output(e)
    }
}

impl From<std::io::Error> for WalkError {
    fn from(e: std::io::Error) -> Self {
        WalkError::Input(e)
    }
}

/// Walks the data section after the header.
fn walk(inp: &mut Input, out: &mut Out, rep: &mut RepairReport) -> Result<(), WalkError> {
    let mut off = match frame(inp, 8)? {
        Frame::Record { body, .. } => 8 + 9 + body.len() as u64,
        _ => unreachable!("the header was checked"),
    };
    rep.recovered_bytes = off;
    loop {
        // Why the record at `off` is unusable, if it is.
        let damage = match frame(inp, off)? {
            Frame::Record { op, body } => {
                let size = 9 + body.len() as u64;
                match op {
                    OP_DATA_END | OP_FOOTER => {
                        rep.data_end_seen = op == OP_DATA_END;
                        rep.recovered_bytes += size;
                        rep.input_end = format!(
                            "complete data section: {} record at byte {off} of {}",
                            if op == OP_DATA_END {
                                "data-end"
                            } else {
                                "footer"
                            },
                            inp.len
                        );
                        return Ok(());
                    }
                    OP_CHUNK => match chunk_records(&body) {
                        Ok(recs) => {
                            let (parts, bad) = match split_records(&recs) {
                                Ok(p) => (p, None),
                                Err(e) => (Vec::new(), Some(e)),
                            };
                            let mut failed = bad;
                            for (op, b) in parts {
                                match parse(op, b) {
                                    Ok(Some(r)) => out.record(r, rep)?,
                                    Ok(None) => {}
                                    Err(e) => {
                                        failed = Some(format!("record 0x{op:02X}: {e}"));
                                        break;
                                    }
                                }
                            }
                            if let Some(e) = failed {
                                rep.warnings.push(format!(
                                    "chunk at byte {off}: {e}; its records up to there were kept"
                                ));
                            }
                            rep.chunks += 1;
                            rep.recovered_bytes += size;
                            off += size;
                            continue;
                        }
                        Err(e) => {
                            // The chunk's length field held (the record fits):
                            // lose just this record if a valid one follows.
                            let next = off + size;
                            if record_starts(inp, next)? {
                                rep.lost.push(Lost {
                                    offset: off,
                                    len: size,
                                    why: format!("chunk at byte {off}: {e}"),
                                });
                                off = next;
                                continue;
                            }
                            format!("chunk at byte {off}: {e}")
                        }
                    },
                    _ => match parse(op, &body) {
                        Ok(None) => {
                            off += size;
                            continue;
                        }
                        Ok(Some(r)) => {
                            let copied = matches!(
                                r,
                                Record::Schema { .. }
                                    | Record::Channel(_)
                                    | Record::Message { .. }
                                    | Record::Metadata(_)
                                    | Record::Attachment { .. }
                            );
                            out.record(r, rep)?;
                            if copied {
                                rep.recovered_bytes += size;
                            }
                            off += size;
                            continue;
                        }
                        Err(e) => format!("record 0x{op:02X} at byte {off} is malformed: {e}"),
                    },
                }
            }
            Frame::Bad(w) => format!("at byte {off}: {w}"),
            Frame::Cut(w) => {
                // A cut: the rest cannot hold a complete record of its own,
                // unless the length field was damaged; look once.
                match resync(inp, off + 1)? {
                    Some(next) => {
                        rep.lost.push(Lost {
                            offset: off,
                            len: next - off,
                            why: format!("damaged record at byte {off}: {w}"),
                        });
                        off = next;
                        continue;
                    }
                    None => {
                        if off < inp.len {
                            rep.lost.push(Lost {
                                offset: off,
                                len: inp.len - off,
                                why: format!("incomplete at the end of the file: {w}"),
                            });
                        }
                        rep.input_end = format!(
                            "cut at byte {off} of {} ({w}); complete data up to {}",
                            inp.len,
                            describe_times(&rep.last_log_time)
                        );
                        return Ok(());
                    }
                }
            }
        };
        match resync(inp, off + 1)? {
            Some(next) => {
                rep.lost.push(Lost {
                    offset: off,
                    len: next - off,
                    why: damage,
                });
                off = next;
            }
            None => {
                rep.lost.push(Lost {
                    offset: off,
                    len: inp.len - off,
                    why: damage.clone(),
                });
                rep.input_end = format!(
                    "damaged at byte {off} of {} ({damage}), nothing readable after it; complete data up to {}",
                    inp.len,
                    describe_times(&rep.last_log_time)
                );
                return Ok(());
            }
        }
    }
}
