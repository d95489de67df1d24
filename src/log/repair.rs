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
use std::io::{BufWriter, Write};
use std::path::Path;

use mcap::records::{self, Record};
use mcap::{Compression, WriteOptions};

use super::framing::op;
use super::framing::parse::{
    parse_record, ChunkDecoder, ChunkRecords, Frame, FramingError, Loc, RecordFile, MAGIC,
    MAX_RECORD_BYTES,
};
use super::metadata::{EndFields, EndRecord, MetaRecord};
use super::run::StageTimes;
use super::topics::{classify, Stage, TopicKind, META_END};
use crate::output::{
    describe_partial, partial_state, Output, OutputError, PartialState, PARTIAL_SUFFIX,
};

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
    /// The output cannot be placed: it is the input, a directory, or it
    /// exists and `force` was not given ([`crate::output::check_target`]).
    #[error(transparent)]
    Place(OutputError),
    /// Writing the output failed.
    #[error("writing {path} failed: {source}")]
    Output {
        /// The output.
        path: String,
        /// What failed.
        source: WriteFailure,
    },
    /// The input does not exist, but the partial file of a recording of
    /// that name does (a killed or running writer's).
    #[error("{path} does not exist, but {state}; repair that file instead")]
    OnlyPartial {
        /// The input.
        path: String,
        /// What the partial file is.
        state: String,
    },
}

/// What failed while writing a repaired log.
#[derive(Debug, thiserror::Error)]
pub enum WriteFailure {
    /// An OS error.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// The MCAP writer.
    #[error(transparent)]
    Mcap(#[from] mcap::McapError),
    /// The output file could not be put in place.
    #[error(transparent)]
    Output(#[from] OutputError),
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
    file: RecordFile<File>,
    len: u64,
    path: String,
}

impl Input {
    fn read_at(&mut self, off: u64, n: u64) -> std::io::Result<Vec<u8>> {
        let mut b = vec![0u8; n as usize];
        self.file.read_at(off, &mut b)?;
        Ok(b)
    }
}

/// A record that is usable as it stands (checked), or why not.
enum Framed {
    /// A record of opcode `op`, with its body.
    Record { op: u8, body: Vec<u8> },
    /// The file ends inside this record.
    Cut(String),
    /// The record is impossible (its length).
    Bad(String),
}

fn frame(input: &mut Input, off: u64) -> std::io::Result<Framed> {
    Ok(match input.file.frame_at(off)? {
        Frame::Whole { op, len } if len > MAX_RECORD_BYTES => Framed::Bad(format!(
            "record 0x{op:02X} claims {len} bytes, more than the limit of {MAX_RECORD_BYTES}"
        )),
        Frame::Whole { op, len } => {
            let mut body = Vec::new();
            input.file.body(off, len, &mut body)?;
            Framed::Record { op, body }
        }
        f => Framed::Cut(f.cut_description(off)),
    })
}

/// The decompressed records of the chunk record body `body` at `off`, CRC
/// checked.
fn chunk_records(body: &[u8], off: u64) -> Result<Vec<u8>, FramingError> {
    let Some(Record::Chunk { header, data }) = parse_record(op::CHUNK, body, Loc::File(off))?
    else {
        unreachable!("parse_record gives a chunk for a chunk opcode")
    };
    let mut out = Vec::new();
    ChunkDecoder::default().decode(&header, &data, off, &mut out)?;
    Ok(out)
}

/// Whether every record of a chunk's decompressed records is framed within it.
fn records_fit(recs: &[u8], off: u64) -> bool {
    ChunkRecords::new(recs, off).all(|r| r.is_ok())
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
    body.len() == 8 + n + m && parse_record(op::METADATA, body, Loc::File(0)).is_ok()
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
            if op != op::CHUNK && op != op::METADATA && op != op::DATA_END {
                continue;
            }
            let off = start + i as u64;
            let len = u64::from_le_bytes(w[i + 1..i + 9].try_into().expect("8 bytes"));
            if len > MAX_RECORD_BYTES || len > input.len - off - 9 {
                continue;
            }
            if op == op::DATA_END {
                if len == 4 {
                    return Ok(Some(off));
                }
                continue;
            }
            let body = input.read_at(off + 9, len)?;
            let ok = if op == op::CHUNK {
                chunk_records(&body, off).is_ok_and(|r| records_fit(&r, off))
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
        Framed::Record { op, body } => {
            (op::HEADER + 1..=op::DATA_END).contains(&op)
                && parse_record(op, &body, Loc::File(off)).is_ok()
        }
        _ => false,
    })
}

/// The output being written, with the input's ids.
struct Out {
    w: mcap::Writer<BufWriter<File>>,
    /// Input schema id → whether it is in the output.
    schemas: BTreeSet<u16>,
    /// Input channel id → stage and kind of its topic.
    channels: BTreeMap<u16, (Option<Stage>, TopicKind)>,
    /// Last data time copied per stage.
    times: StageTimes,
    end_seen: bool,
}

impl Out {
    /// Copies one record of the input (with its ids) into the output.
    fn record(&mut self, rec: Record<'_>, rep: &mut RepairReport) -> Result<(), mcap::McapError> {
        match rec {
            Record::Schema { header, data } => self.schema(&header, &data, rep),
            Record::Channel(c) => self.channel(&c, rep),
            Record::Message { header, data } => {
                match self.channels.get(&header.channel_id) {
                    Some(&(stage, kind)) => {
                        self.w.write_to_known_channel(&header, &data)?;
                        rep.messages += 1;
                        self.times.observe(stage, kind, header.log_time);
                    }
                    None => rep.orphan_messages += 1,
                }
                Ok(())
            }
            Record::Metadata(m) => {
                if m.name == META_END {
                    self.end_seen = true;
                }
                self.w.write_metadata(&m)?;
                rep.metadata += 1;
                Ok(())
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
                Ok(())
            }
            _ => Ok(()),
        }
    }

    /// A schema with its input id; a conflicting second definition is a
    /// warning and the first is kept.
    fn schema(
        &mut self,
        header: &records::SchemaHeader,
        data: &[u8],
        rep: &mut RepairReport,
    ) -> Result<(), mcap::McapError> {
        if header.id == 0 {
            rep.warnings
                .push("a schema record with the invalid id 0 was skipped".into());
            return Ok(());
        }
        match self
            .w
            .add_schema_with_id(header.id, &header.name, &header.encoding, data)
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
        Ok(())
    }

    /// A channel with its input id, without its schema if that was lost; a
    /// conflicting second definition is a warning and the first is kept.
    fn channel(
        &mut self,
        c: &records::Channel,
        rep: &mut RepairReport,
    ) -> Result<(), mcap::McapError> {
        let mut schema_id = c.schema_id;
        if schema_id != 0 && !self.schemas.contains(&schema_id) {
            rep.warnings.push(format!(
                "channel {} ({}) refers to schema {schema_id}, which was lost; written without a schema",
                c.id, c.topic
            ));
            schema_id = 0;
        }
        let added =
            self.w
                .add_channel_with_id(c.id, schema_id, &c.topic, &c.message_encoding, &c.metadata);
        match added {
            Ok(_) => {
                if let std::collections::btree_map::Entry::Vacant(e) = self.channels.entry(c.id) {
                    e.insert(classify(&c.topic));
                    rep.channels += 1;
                }
            }
            Err(mcap::McapError::ConflictingChannels(t)) => rep.warnings.push(format!(
                "channel {} ({t}) is defined twice with different content; the first is kept",
                c.id
            )),
            Err(e) => return Err(e),
        }
        Ok(())
    }
}

/// Repairs `input` into `output` (see the module documentation). The output
/// is written to a temporary file beside it and renamed into place only when
/// complete, so a failed repair never leaves a file at `output`.
pub fn repair(
    input: &Path,
    output: &Path,
    opts: &RepairOptions,
) -> Result<RepairReport, RepairError> {
    if !input.exists() {
        if let Some(state) = describe_partial(input) {
            return Err(RepairError::OnlyPartial {
                path: input.display().to_string(),
                state,
            });
        }
    }
    let (mut inp, header) = open_input(input, output, opts)?;
    let out = Output::create_from(output, opts.force, &[input]).map_err(RepairError::Place)?;
    let file = out.writer().map_err(|e| output_error(output, e.into()))?;
    // (a failure drops `out`, which removes the partial output)
    let mut rep = write_repaired(&mut inp, &header, file, output)?;
    if let Some(w) = still_written(input) {
        rep.warnings.push(w);
    }
    out.commit().map_err(|e| match e {
        e @ OutputError::Exists(_) => RepairError::Place(e),
        e => output_error(output, e.into()),
    })?;
    Ok(rep)
}

/// A warning if `input` is the partial file of a recording still running.
fn still_written(input: &Path) -> Option<String> {
    let name = input.to_str()?.strip_suffix(PARTIAL_SUFFIX)?;
    match partial_state(Path::new(name)) {
        PartialState::Writing(who) => Some(format!(
            "{} is still being written by {who}: this repair holds what it held when read",
            input.display()
        )),
        _ => None,
    }
}

fn input_error(input: &str, source: std::io::Error) -> RepairError {
    RepairError::Input {
        path: input.to_string(),
        source,
    }
}

fn output_error(output: &Path, source: WriteFailure) -> RepairError {
    RepairError::Output {
        path: output.display().to_string(),
        source,
    }
}

/// Opens the input, refuses an output that is the input or exists without
/// `force`, and checks the magic and the header record.
fn open_input(
    input: &Path,
    output: &Path,
    opts: &RepairOptions,
) -> Result<(Input, records::Header), RepairError> {
    let name = input.display().to_string();
    let in_err = |e| input_error(&name, e);
    let file = File::open(input).map_err(in_err)?;
    let len = file.metadata().map_err(in_err)?.len();
    crate::output::check_target(output, opts.force, &[input]).map_err(RepairError::Place)?;
    let mut inp = Input {
        file: RecordFile::new(file, len, 0),
        len,
        path: name.clone(),
    };
    let not_mcap = |why: String| RepairError::NotMcap {
        path: name.clone(),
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
        Framed::Record {
            op: op::HEADER,
            body,
        } => match parse_record(op::HEADER, &body, Loc::File(8)) {
            Ok(Some(Record::Header(h))) => h,
            _ => return Err(not_mcap("the header record at byte 8 is malformed".into())),
        },
        Framed::Record { op, .. } => {
            return Err(not_mcap(format!(
                "the record at byte 8 has opcode 0x{op:02X}, expected the header (0x01)"
            )))
        }
        Framed::Cut(w) | Framed::Bad(w) => {
            return Err(not_mcap(format!("the header at byte 8 is incomplete: {w}")))
        }
    };
    Ok((inp, header))
}

/// Walks the input into a complete log in `f` (the `mcap` crate's
/// writer), adds `bedload.end` if the input had none, and syncs the file.
fn write_repaired(
    inp: &mut Input,
    header: &records::Header,
    f: File,
    output: &Path,
) -> Result<RepairReport, RepairError> {
    let out_err = |e: WriteFailure| output_error(output, e);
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
        times: StageTimes::default(),
        end_seen: false,
    };
    let mut rep = RepairReport {
        input_len: inp.len,
        ..Default::default()
    };
    walk(inp, &mut out, &mut rep).map_err(|e| match e {
        WalkError::Input(e) => input_error(&inp.path, e),
        WalkError::Output(e) => out_err(e.into()),
    })?;
    rep.last_log_time = out.times.by_name();
    if !out.end_seen {
        let mut end = EndRecord {
            run: EndFields {
                completed: Some(false),
                repaired_from: Some(inp.path.clone()),
                input_end: Some(rep.input_end.clone()),
                ..EndFields::default()
            },
            stages: BTreeMap::new(),
        };
        for (s, ns) in &rep.last_log_time {
            if let Some(stage) = Stage::from_name(s) {
                let e = end.stages.entry(stage).or_default();
                e.t_end = Some(*ns as f64 * 1e-9);
            }
        }
        let end = records::Metadata {
            name: META_END.into(),
            metadata: end.to_map(),
        };
        out.w.write_metadata(&end).map_err(|e| out_err(e.into()))?;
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

/// Copies the records of a chunk (its decompressed `recs`, the chunk at
/// `off`); what stopped the copy early, if anything (the records before it
/// are kept).
fn copy_chunk(
    recs: &[u8],
    off: u64,
    out: &mut Out,
    rep: &mut RepairReport,
) -> Result<Option<String>, WalkError> {
    if !records_fit(recs, off) {
        // a record claims more than its chunk: nothing of it is trusted
        let e = ChunkRecords::new(recs, off).find_map(Result::err);
        return Ok(e.map(|e| e.to_string()));
    }
    for r in ChunkRecords::new(recs, off) {
        let (at, op, body) = r.expect("records checked to fit");
        match parse_record(op, body, at) {
            Ok(Some(r)) => out.record(r, rep)?,
            Ok(None) => {}
            Err(e) => return Ok(Some(e.to_string())),
        }
    }
    Ok(None)
}

/// Where the walk goes after a record.
enum Next {
    /// On to the record at this offset.
    At(u64),
    /// The walk is over (`rep.input_end` says why).
    Done,
    /// The record is damaged, for this reason: look for the next good one.
    Damaged(String),
}

/// Walks the data section after the header.
fn walk(inp: &mut Input, out: &mut Out, rep: &mut RepairReport) -> Result<(), WalkError> {
    let mut off = match frame(inp, 8)? {
        Framed::Record { body, .. } => 8 + 9 + body.len() as u64,
        _ => unreachable!("the header was checked"),
    };
    rep.recovered_bytes = off;
    loop {
        let next = match frame(inp, off)? {
            Framed::Record { op, body } => take_record(inp, out, rep, off, op, &body)?,
            Framed::Bad(w) => Next::Damaged(format!("at byte {off}: {w}")),
            Framed::Cut(w) => at_cut(inp, out, rep, off, &w)?,
        };
        off = match next {
            Next::At(o) => o,
            Next::Done => return Ok(()),
            Next::Damaged(why) => match resync(inp, off + 1)? {
                Some(next) => {
                    rep.lost.push(Lost {
                        offset: off,
                        len: next - off,
                        why,
                    });
                    next
                }
                None => {
                    rep.input_end = format!(
                        "damaged at byte {off} of {} ({why}), nothing readable after it; complete data up to {}",
                        inp.len,
                        out.times.describe()
                    );
                    rep.lost.push(Lost {
                        offset: off,
                        len: inp.len - off,
                        why,
                    });
                    return Ok(());
                }
            },
        };
    }
}

/// A whole record of opcode `op` at `off`: copied (a chunk's records, a
/// schema, channel, message, metadata or attachment), skipped (other
/// records), the end of the data section, or damaged.
fn take_record(
    inp: &mut Input,
    out: &mut Out,
    rep: &mut RepairReport,
    off: u64,
    op: u8,
    body: &[u8],
) -> Result<Next, WalkError> {
    let size = 9 + body.len() as u64;
    match op {
        op::DATA_END | op::FOOTER => {
            rep.data_end_seen = op == op::DATA_END;
            rep.recovered_bytes += size;
            let what = if op == op::DATA_END {
                "data-end"
            } else {
                "footer"
            };
            rep.input_end = format!(
                "complete data section: {what} record at byte {off} of {}",
                inp.len
            );
            Ok(Next::Done)
        }
        op::CHUNK => match chunk_records(body, off) {
            Ok(recs) => {
                if let Some(e) = copy_chunk(&recs, off, out, rep)? {
                    rep.warnings.push(format!(
                        "chunk at byte {off}: {e}; its records up to there were kept"
                    ));
                }
                rep.chunks += 1;
                rep.recovered_bytes += size;
                Ok(Next::At(off + size))
            }
            Err(e) => {
                // The chunk's length field held (the record fits): lose
                // just this record if a valid one follows.
                let next = off + size;
                let why = format!("chunk at byte {off}: {e}");
                if record_starts(inp, next)? {
                    rep.lost.push(Lost {
                        offset: off,
                        len: size,
                        why,
                    });
                    return Ok(Next::At(next));
                }
                Ok(Next::Damaged(why))
            }
        },
        _ => match parse_record(op, body, Loc::File(off)) {
            Ok(None) => Ok(Next::At(off + size)),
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
                Ok(Next::At(off + size))
            }
            Err(e) => Ok(Next::Damaged(format!(
                "record 0x{op:02X} at byte {off} is malformed: {e}"
            ))),
        },
    }
}

/// The file ends inside the record at `off` (`what`): the rest cannot hold
/// a complete record of its own, unless the length field was damaged, so
/// look once for a good record after it.
fn at_cut(
    inp: &mut Input,
    out: &mut Out,
    rep: &mut RepairReport,
    off: u64,
    what: &str,
) -> Result<Next, WalkError> {
    if let Some(next) = resync(inp, off + 1)? {
        rep.lost.push(Lost {
            offset: off,
            len: next - off,
            why: format!("damaged record at byte {off}: {what}"),
        });
        return Ok(Next::At(next));
    }
    if off < inp.len {
        rep.lost.push(Lost {
            offset: off,
            len: inp.len - off,
            why: format!("incomplete at the end of the file: {what}"),
        });
    }
    rep.input_end = format!(
        "cut at byte {off} of {} ({what}); complete data up to {}",
        inp.len,
        out.times.describe()
    );
    Ok(Next::Done)
}
