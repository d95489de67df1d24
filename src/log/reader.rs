//! Streaming reader of a recorded log (`LOG-FORMAT.md`, format 1).
//!
//! The reader walks the MCAP file front to back through a small buffered
//! [`File`] reader, one top-level record at a time, and never holds more than
//! one chunk (compressed and decompressed) in memory, so a log of any length
//! is read in the same memory. It yields metadata records and messages in file
//! order ([`Item`]).
//!
//! Chunks are read whole, their CRC checked, and only then are their messages
//! yielded, so a file cut anywhere (a recorder that was killed) yields exactly
//! the messages of its complete chunks; the reader then stops and reports the
//! cut ([`Truncation`]) instead of failing. Damaged input (not MCAP, bad CRC,
//! impossible record lengths, undecodable records) gives a typed
//! [`ReadError`] naming the byte offset and what was expected. No input makes
//! it panic. The records themselves are read by the bounded record layer
//! (`framing::parse`), shared with `repair`; bedload's own rules (topic
//! kinds, the `bedload.run` check, per-stage times) are in `topics` and
//! `run`.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::Path;

use mcap::records::Record;

use super::complete::{check_file, Completeness};
use super::framing::op;
use super::framing::parse::{next_record, parse_record, ChunkDecoder, Frame, Loc, RecordFile};
/// The record layer's error and limits, as the reader's callers see them.
pub use super::framing::parse::{FramingError, MAGIC, MAX_RECORD_BYTES};
use super::run::StageTimes;
use super::topics::{classify, Stage, TopicKind};

/// Errors of the reader. Every message names the byte offset (from the start
/// of the file, or inside a chunk's decompressed records) and what was expected.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The file could not be opened or read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file is empty.
    #[error("the file is empty (0 bytes), expected an MCAP file")]
    Empty,
    /// The file does not start with the MCAP magic.
    #[error(
        "not an MCAP file: bytes 0..{len} are {found:02X?}, expected the MCAP magic {MAGIC:02X?}"
    )]
    BadMagic {
        /// How many bytes were compared.
        len: usize,
        /// The bytes found.
        found: Vec<u8>,
    },
    /// The first record is not an MCAP header.
    #[error(
        "not an MCAP file: record at byte 8 has opcode 0x{opcode:02X}, expected the header (0x01)"
    )]
    NoHeader {
        /// The opcode found.
        opcode: u8,
    },
    /// A record is damaged: an impossible length, a body that does not
    /// parse, a chunk that does not decompress or fails its CRC.
    #[error(transparent)]
    Record(#[from] FramingError),
    /// A message names a channel no channel record defined before it.
    #[error("message at {at} uses channel {channel}, which no earlier channel record defines")]
    UnknownChannel {
        /// Where.
        at: String,
        /// Channel id.
        channel: u16,
    },
}

fn io_err(path: &str, source: std::io::Error) -> ReadError {
    ReadError::Io {
        path: path.to_string(),
        source,
    }
}

fn malformed(at: Loc, opcode: u8, what: &str) -> ReadError {
    ReadError::Record(FramingError::Malformed {
        at: at.to_string(),
        opcode,
        what: what.to_string(),
    })
}

/// A channel record, with its stage and kind.
#[derive(Debug, Clone)]
pub struct ChannelInfo {
    /// Channel id.
    pub id: u16,
    /// Topic name.
    pub topic: String,
    /// Message encoding (`msgpack`, `json`).
    pub message_encoding: String,
    /// Schema name (empty when the channel has no schema).
    pub schema_name: String,
    /// The stage of the topic (`/spt/...`, `/mpt/...`).
    pub stage: Option<Stage>,
    /// What the topic carries.
    pub kind: TopicKind,
    /// Messages read so far on this channel.
    pub message_count: u64,
    /// Smallest and largest `log_time` read so far, ns.
    pub first_log_time: Option<u64>,
    /// Largest `log_time` read so far, ns.
    pub last_log_time: Option<u64>,
}

/// A metadata record.
#[derive(Debug, Clone, PartialEq)]
pub struct Metadata {
    /// Record name (`bedload.run`, ...).
    pub name: String,
    /// Key-value pairs.
    pub map: BTreeMap<String, String>,
}

/// One message, borrowed from the reader until the next call.
#[derive(Debug, Clone, Copy)]
pub struct MessageRef<'a> {
    /// Its channel.
    pub channel: &'a ChannelInfo,
    /// `log_time`, ns.
    pub log_time: u64,
    /// The encoded message.
    pub data: &'a [u8],
}

/// One item of the log, in file order.
#[derive(Debug)]
pub enum Item<'a> {
    /// A metadata record.
    Metadata(Metadata),
    /// A message.
    Message(MessageRef<'a>),
}

/// Where a truncated file ends.
#[derive(Debug, Clone, PartialEq)]
pub struct Truncation {
    /// Offset of the first byte not read (start of the incomplete record).
    pub offset: u64,
    /// The file's length.
    pub file_len: u64,
    /// What was cut (e.g. "chunk record of 1048600 bytes, 52 present").
    pub what: String,
    /// Last `log_time` of a data message (not a viewer frame) read for
    /// each stage, ns: the same whether scene chunks are read or skipped.
    pub last_log_time: BTreeMap<&'static str, u64>,
    /// The file ends early (a writer stopped or killed); `false`: it was
    /// read to its data-end record but is not a complete log
    /// ([`super::complete`]: bytes after its footer, a summary that does
    /// not match its data).
    pub cut: bool,
}

impl Truncation {
    /// One line for a warning: where the file ends and the simulated time of each stage.
    pub fn describe(&self) -> String {
        let times = super::run::describe_times(&self.last_log_time);
        if self.cut {
            format!(
                "truncated log: ends at byte {} of {} ({}); complete data up to {times}",
                self.offset, self.file_len, self.what,
            )
        } else {
            format!(
                "not a complete log: {} (file of {} bytes); its data section read up to {times}",
                self.what, self.file_len,
            )
        }
    }
}

/// Totals over the chunks read so far.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ChunkTotals {
    /// Chunks read.
    pub chunks: u64,
    /// Compressed bytes of their records.
    pub compressed_bytes: u64,
    /// Decompressed bytes of their records.
    pub uncompressed_bytes: u64,
    /// Compression names seen, with chunk counts.
    pub compressions: BTreeMap<String, u64>,
    /// Chunks holding only viewer frames, skipped undecompressed (see
    /// [`LogReader::skip_scene_chunks`]).
    pub skipped_scene_chunks: u64,
}

/// A message found, its data at `start..end` of the chunk buffer.
#[derive(Debug, Clone, Copy)]
struct Pending {
    channel: usize,
    log_time: u64,
    start: usize,
    end: usize,
}

/// The streaming reader.
pub struct LogReader {
    path: String,
    file: RecordFile<BufReader<File>>,
    has_end_magic: bool,
    /// Offset of the next top-level record.
    pos: u64,
    library: Option<String>,
    profile: Option<String>,
    schemas: HashMap<u16, String>,
    /// Channel id → index in `channels` (`usize::MAX`: none).
    channel_index: Vec<usize>,
    channels: Vec<ChannelInfo>,
    /// Body of the current top-level record (reused).
    raw: Vec<u8>,
    /// Decompressed records of the current chunk (reused).
    chunk: Vec<u8>,
    chunk_pos: usize,
    chunk_offset: u64,
    in_chunk: bool,
    decoder: ChunkDecoder,
    totals: ChunkTotals,
    stage_times: StageTimes,
    truncation: Option<Truncation>,
    data_end: bool,
    done: bool,
    skip_scene: bool,
    /// A top-level record read ahead (opcode, offset, body), returned next.
    lookahead: Option<(u8, u64, Vec<u8>)>,
    /// A spare record buffer (the buffers rotate through the lookahead).
    spare_raw: Vec<u8>,
    /// Channel ids of the message indexes after the held chunk.
    index_channels: Vec<u16>,
    /// Offsets of the first chunks skipped as viewer-only (for messages).
    skipped_chunks: Vec<u64>,
}

impl std::fmt::Debug for LogReader {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LogReader")
            .field("path", &self.path)
            .field("pos", &self.pos)
            .finish()
    }
}

impl LogReader {
    /// Opens a file and checks its magic and header record.
    pub fn open(path: &Path) -> Result<LogReader, ReadError> {
        let name = path.display().to_string();
        let mut f = File::open(path).map_err(|e| io_err(&name, e))?;
        let file_len = f.metadata().map_err(|e| io_err(&name, e))?.len();
        if file_len == 0 {
            return Err(ReadError::Empty);
        }
        let mut head = vec![0u8; file_len.min(8) as usize];
        f.read_exact(&mut head).map_err(|e| io_err(&name, e))?;
        if head[..] != MAGIC[..head.len()] || head.len() < 8 {
            return Err(ReadError::BadMagic {
                len: head.len(),
                found: head,
            });
        }
        let mut file = RecordFile::new(BufReader::with_capacity(64 << 10, f), file_len, 8);
        let mut has_end_magic = false;
        if file_len >= 16 {
            let mut tail = [0u8; 8];
            file.read_at(file_len - 8, &mut tail)
                .map_err(|e| io_err(&name, e))?;
            has_end_magic = tail == MAGIC;
        }
        let mut r = LogReader {
            path: name,
            file,
            has_end_magic,
            pos: 8,
            library: None,
            profile: None,
            schemas: HashMap::new(),
            channel_index: Vec::new(),
            channels: Vec::new(),
            raw: Vec::new(),
            chunk: Vec::new(),
            chunk_pos: 0,
            chunk_offset: 0,
            in_chunk: false,
            decoder: ChunkDecoder::default(),
            totals: ChunkTotals::default(),
            stage_times: StageTimes::default(),
            truncation: None,
            data_end: false,
            done: false,
            skip_scene: false,
            lookahead: None,
            spare_raw: Vec::new(),
            index_channels: Vec::new(),
            skipped_chunks: Vec::new(),
        };
        // The first record must be the header.
        match r.read_top_record()? {
            None => {}
            Some((op, _)) if op != op::HEADER => return Err(ReadError::NoHeader { opcode: op }),
            Some((op, off)) => {
                if let Some(Record::Header(h)) = parse_record(op, &r.raw, Loc::File(off))? {
                    r.profile = Some(h.profile);
                    r.library = Some(h.library);
                }
            }
        }
        Ok(r)
    }

    /// The file's path as given.
    pub fn path(&self) -> &str {
        &self.path
    }
    /// The file's length, bytes.
    pub fn file_len(&self) -> u64 {
        self.file.file_len()
    }
    /// The header's `library` field.
    pub fn library(&self) -> Option<&str> {
        self.library.as_deref()
    }
    /// The header's `profile` field.
    pub fn profile(&self) -> Option<&str> {
        self.profile.as_deref()
    }
    /// Channels read so far, with message counts and time ranges.
    pub fn channels(&self) -> &[ChannelInfo] {
        &self.channels
    }
    /// Skip chunks that hold only viewer frames (`/STAGE/scene/...`): they
    /// are neither decompressed nor checked, and their messages are not
    /// yielded. A chunk is known to be one by the message-index records the
    /// recorder writes after it; a chunk without them is read as usual.
    ///
    /// Message-index records carry no CRC: chunks are skipped on their word
    /// only in a file that is complete ([`super::complete`]), where they
    /// were checked against the CRC-protected chunk index; in any other
    /// file every chunk is read.
    pub fn skip_scene_chunks(&mut self, on: bool) {
        self.skip_scene = on && check_file(&mut self.file).is_ok_and(|c| c.is_complete());
    }

    /// Chunk totals so far.
    pub fn chunk_totals(&self) -> &ChunkTotals {
        &self.totals
    }
    /// Where the file was cut, once the reader has reached the cut.
    pub fn truncation(&self) -> Option<&Truncation> {
        self.truncation.as_ref()
    }
    /// Whether the data section ended properly (a DataEnd record was read).
    pub fn data_end_seen(&self) -> bool {
        self.data_end
    }
    /// Whether the file ends with the MCAP magic.
    pub fn has_end_magic(&self) -> bool {
        self.has_end_magic
    }

    fn truncate(&mut self, offset: u64, what: String) {
        self.truncation = Some(Truncation {
            offset,
            file_len: self.file.file_len(),
            what,
            last_log_time: self.stage_times.by_name(),
            cut: true,
        });
        self.done = true;
    }

    /// At the data-end record: whether the file is a complete log
    /// ([`super::complete::check_file`], the one reading of "complete"),
    /// and whether every channel read has the messages the summary's
    /// Statistics count (scene channels only when their chunks were read).
    /// If not, the file is reported as not complete ([`Truncation`] with
    /// `cut = false`), never as a complete one.
    fn verify_complete(&mut self) -> Result<(), ReadError> {
        let verdict = check_file(&mut self.file).map_err(|e| io_err(&self.path, e))?;
        let last_log_time = self.stage_times.by_name();
        let file_len = self.file.file_len();
        let (offset, what) = match verdict {
            Completeness::Incomplete { offset, why, .. } => (offset, why),
            Completeness::Complete(f) => {
                let short = self.channels.iter().find(|c| {
                    let counted = !(self.skip_scene && c.kind == TopicKind::Scene);
                    counted && f.channel_counts.get(&c.id).copied().unwrap_or(0) != c.message_count
                });
                let Some(c) = short else {
                    return Ok(());
                };
                let skipped = match &self.skipped_chunks[..] {
                    [] => String::new(),
                    s => format!(
                        "; chunks skipped as viewer-only at bytes {}",
                        s.iter().map(u64::to_string).collect::<Vec<_>>().join(", ")
                    ),
                };
                (
                    f.data_end,
                    format!(
                        "channel {} (id {}): {} messages read, the summary's Statistics count {}{skipped}",
                        c.topic,
                        c.id,
                        c.message_count,
                        f.channel_counts.get(&c.id).copied().unwrap_or(0)
                    ),
                )
            }
        };
        self.truncation = Some(Truncation {
            offset,
            file_len,
            what,
            last_log_time,
            cut: false,
        });
        Ok(())
    }

    /// Reads the next top-level record into `self.raw`; returns its opcode and
    /// offset, or `None` at a cut (recorded as truncation).
    ///
    /// A record running past the end of a file without end magic is a cut,
    /// whatever its length: a killed recorder leaves the chunk it was
    /// writing part-written. In a file that ends with the magic, or when the
    /// record fits but exceeds [`MAX_RECORD_BYTES`], it is a damaged length.
    fn read_top_record(&mut self) -> Result<Option<(u8, u64)>, ReadError> {
        if let Some((op, off, body)) = self.lookahead.take() {
            let used = std::mem::replace(&mut self.raw, body);
            self.spare_raw = used;
            return Ok(Some((op, off)));
        }
        let off = self.pos;
        let frame = self.file.frame_at(off).map_err(|e| io_err(&self.path, e))?;
        let bad = |opcode, len, why| FramingError::BadRecordLength {
            offset: off,
            opcode,
            len,
            why,
        };
        let (op, len) = match frame {
            Frame::Whole { op, len } if len > MAX_RECORD_BYTES => {
                let why = format!("more than the reader's limit of {MAX_RECORD_BYTES} bytes");
                return Err(bad(op, len, why).into());
            }
            Frame::Whole { op, len } => (op, len),
            Frame::PastEnd { op, len, present } if self.has_end_magic => {
                let why = if len > MAX_RECORD_BYTES {
                    format!("more than the reader's limit of {MAX_RECORD_BYTES} bytes")
                } else {
                    format!("only {present} bytes follow in a file that ends with the MCAP magic")
                };
                return Err(bad(op, len, why).into());
            }
            Frame::PastEnd { .. } | Frame::Short { .. } => {
                self.truncate(off, frame.cut_description(off));
                return Ok(None);
            }
        };
        self.file
            .body(off, len, &mut self.raw)
            .map_err(|e| io_err(&self.path, e))?;
        self.pos = off + 9 + len;
        Ok(Some((op, off)))
    }

    /// Registers a schema or channel record (a top-level one, or one inside
    /// the current chunk).
    fn register(&mut self, rec: Record<'_>) {
        match rec {
            Record::Schema { header, .. } => {
                self.schemas.insert(header.id, header.name);
            }
            Record::Channel(c) => self.register_channel(c),
            _ => {}
        }
    }

    fn register_channel(&mut self, c: mcap::records::Channel) {
        let (stage, kind) = classify(&c.topic);
        let schema_name = self.schemas.get(&c.schema_id).cloned().unwrap_or_default();
        let mut info = ChannelInfo {
            id: c.id,
            topic: c.topic,
            message_encoding: c.message_encoding,
            schema_name,
            stage,
            kind,
            message_count: 0,
            first_log_time: None,
            last_log_time: None,
        };
        let id = c.id as usize;
        match self
            .channel_index
            .get(id)
            .copied()
            .filter(|&i| i != usize::MAX)
        {
            Some(i) => {
                // A repeated channel record (allowed by MCAP): keep the counts.
                let old = &self.channels[i];
                info.message_count = old.message_count;
                info.first_log_time = old.first_log_time;
                info.last_log_time = old.last_log_time;
                self.channels[i] = info;
            }
            None => {
                if self.channel_index.len() <= id {
                    self.channel_index.resize(id + 1, usize::MAX);
                }
                self.channel_index[id] = self.channels.len();
                self.channels.push(info);
            }
        }
    }

    /// Counts a message of channel `ch` at `log_time` found at `at`; its
    /// index in `channels`.
    fn count_message(&mut self, ch: u16, log_time: u64, at: Loc) -> Result<usize, ReadError> {
        let idx = self
            .channel_index
            .get(ch as usize)
            .copied()
            .filter(|&i| i != usize::MAX)
            .ok_or_else(|| ReadError::UnknownChannel {
                at: at.to_string(),
                channel: ch,
            })?;
        let info = &mut self.channels[idx];
        info.message_count += 1;
        info.first_log_time = Some(info.first_log_time.map_or(log_time, |t| t.min(log_time)));
        info.last_log_time = Some(info.last_log_time.map_or(log_time, |t| t.max(log_time)));
        self.stage_times.observe(info.stage, info.kind, log_time);
        Ok(idx)
    }

    /// With the chunk just read in `self.raw`: read the message-index records
    /// that follow it (the next other record is kept as the lookahead) and
    /// say whether every channel they name is a known scene channel. The
    /// chunk stays in `self.raw`.
    fn scene_only_chunk(&mut self) -> Result<bool, ReadError> {
        let chunk = std::mem::replace(&mut self.raw, std::mem::take(&mut self.spare_raw));
        self.index_channels.clear();
        loop {
            match self.read_top_record()? {
                Some((op::MESSAGE_INDEX, _)) => {
                    if let [a, b, ..] = self.raw[..] {
                        self.index_channels.push(u16::from_le_bytes([a, b]));
                    }
                }
                Some((op, off)) => {
                    let body = std::mem::take(&mut self.raw);
                    self.lookahead = Some((op, off, body));
                    break;
                }
                // a cut after the chunk: the chunk itself is whole
                None => break,
            }
        }
        self.spare_raw = std::mem::replace(&mut self.raw, chunk);
        let scene = |id: &u16| {
            self.channel_index
                .get(*id as usize)
                .and_then(|&k| self.channels.get(k))
                .is_some_and(|c| c.kind == TopicKind::Scene)
        };
        Ok(!self.index_channels.is_empty() && self.index_channels.iter().all(scene))
    }

    /// A cut found while reading ahead was recorded before the chunk in
    /// front of it was read: bring its last times up to date.
    fn refresh_truncation(&mut self) {
        let last = self.stage_times.by_name();
        if let Some(t) = &mut self.truncation {
            t.last_log_time = last;
        }
    }

    /// Decompresses the chunk record in `self.raw`, at file offset `off`.
    fn load_chunk(&mut self, off: u64) -> Result<(), ReadError> {
        let Some(Record::Chunk { header, data }) =
            parse_record(op::CHUNK, &self.raw, Loc::File(off))?
        else {
            unreachable!("parse_record gives a chunk for a chunk opcode")
        };
        self.decoder.decode(&header, &data, off, &mut self.chunk)?;
        self.totals.chunks += 1;
        self.totals.compressed_bytes += data.len() as u64;
        self.totals.uncompressed_bytes += header.uncompressed_size;
        *self
            .totals
            .compressions
            .entry(header.compression)
            .or_insert(0) += 1;
        self.chunk_pos = 0;
        self.chunk_offset = off;
        self.in_chunk = true;
        Ok(())
    }

    /// The next record inside the current chunk that is a message; schema and
    /// channel records are registered on the way.
    fn next_in_chunk(&mut self) -> Result<Option<Pending>, ReadError> {
        while let Some(r) = next_record(&self.chunk, self.chunk_pos, self.chunk_offset)? {
            self.chunk_pos = r.end;
            match r.op {
                op::MESSAGE => {
                    let (ch, log_time) = message_header(&self.chunk[r.start..r.end], r.at)?;
                    let channel = self.count_message(ch, log_time, r.at)?;
                    return Ok(Some(Pending {
                        channel,
                        log_time,
                        start: r.start + MESSAGE_HEADER,
                        end: r.end,
                    }));
                }
                op::SCHEMA | op::CHANNEL => {
                    let body = std::mem::take(&mut self.chunk);
                    let rec = parse_record(r.op, &body[r.start..r.end], r.at)
                        .map(|x| x.map(Record::into_owned));
                    self.chunk = body;
                    if let Some(rec) = rec? {
                        self.register(rec);
                    }
                }
                _ => {}
            }
        }
        self.in_chunk = false;
        if self.done {
            self.refresh_truncation();
        }
        Ok(None)
    }

    /// The next message or metadata record of the file.
    fn advance(&mut self) -> Result<Option<Result<Pending, Metadata>>, ReadError> {
        loop {
            if self.in_chunk {
                if let Some(p) = self.next_in_chunk()? {
                    return Ok(Some(Ok(p)));
                }
                continue;
            }
            if self.done {
                return Ok(None);
            }
            let Some((op, off)) = self.read_top_record()? else {
                return Ok(None);
            };
            let at = Loc::File(off);
            match op {
                op::CHUNK if self.skip_scene => {
                    if self.scene_only_chunk()? {
                        self.totals.skipped_scene_chunks += 1;
                        if self.skipped_chunks.len() < 8 {
                            self.skipped_chunks.push(off);
                        }
                        if self.done {
                            self.refresh_truncation();
                        }
                    } else {
                        self.load_chunk(off)?;
                    }
                }
                op::CHUNK => self.load_chunk(off)?,
                op::METADATA => {
                    if let Some(Record::Metadata(m)) = parse_record(op, &self.raw, at)? {
                        return Ok(Some(Err(Metadata {
                            name: m.name,
                            map: m.metadata,
                        })));
                    }
                }
                op::SCHEMA | op::CHANNEL => {
                    let rec = parse_record(op, &self.raw, at)?.map(Record::into_owned);
                    if let Some(rec) = rec {
                        self.register(rec);
                    }
                }
                op::MESSAGE => return self.unchunked_message(at).map(|p| Some(Ok(p))),
                op::DATA_END | op::FOOTER => {
                    self.data_end = true;
                    self.done = true;
                    self.verify_complete()?;
                    return Ok(None);
                }
                op::HEADER => return Err(malformed(at, op, "a second header record")),
                _ => {}
            }
        }
    }

    /// A message outside any chunk, in `self.raw`: moved into the chunk
    /// buffer so that both kinds are borrowed the same way.
    fn unchunked_message(&mut self, at: Loc) -> Result<Pending, ReadError> {
        let (ch, log_time) = message_header(&self.raw, at)?;
        let channel = self.count_message(ch, log_time, at)?;
        self.chunk.clear();
        self.chunk.extend_from_slice(&self.raw);
        self.chunk_pos = self.chunk.len();
        self.in_chunk = false;
        Ok(Pending {
            channel,
            log_time,
            start: MESSAGE_HEADER,
            end: self.chunk.len(),
        })
    }

    /// The next metadata record or message, `None` at the end of the data
    /// section or at a cut (then [`LogReader::truncation`] says where).
    pub fn next_item(&mut self) -> Result<Option<Item<'_>>, ReadError> {
        match self.advance()? {
            None => Ok(None),
            Some(Err(m)) => Ok(Some(Item::Metadata(m))),
            Some(Ok(p)) => Ok(Some(Item::Message(MessageRef {
                channel: &self.channels[p.channel],
                log_time: p.log_time,
                data: &self.chunk[p.start..p.end],
            }))),
        }
    }
}

/// Bytes of a message record's body before its data: channel id, sequence,
/// log time, publish time.
const MESSAGE_HEADER: usize = 2 + 4 + 8 + 8;

/// The channel id and log time of a message body (the hot path: no parse of
/// the rest).
fn message_header(body: &[u8], at: Loc) -> Result<(u16, u64), ReadError> {
    if body.len() < MESSAGE_HEADER {
        return Err(malformed(
            at,
            op::MESSAGE,
            &format!(
                "message header needs {MESSAGE_HEADER} bytes, {} present",
                body.len()
            ),
        ));
    }
    let ch = u16::from_le_bytes([body[0], body[1]]);
    let log_time = u64::from_le_bytes(body[6..14].try_into().expect("8 bytes"));
    Ok((ch, log_time))
}
