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
//! it panic, and no length read from the file is allocated before it is
//! checked against the file size and [`MAX_RECORD_BYTES`].
//!
//! The MCAP records are parsed here (rather than by `mcap::parse_record`) so
//! that every length is bounded by the bytes actually present.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::Path;

use crate::log::topics::{self, Stage};

/// MCAP magic, at both ends of a file.
pub const MAGIC: [u8; 8] = [0x89, b'M', b'C', b'A', b'P', b'0', b'\r', b'\n'];

/// Largest record (or decompressed chunk) the reader accepts. The recorder's
/// chunks are about 1 MiB; anything this large is a damaged length field.
pub const MAX_RECORD_BYTES: u64 = 256 << 20;

use super::records::op::{
    CHANNEL as OP_CHANNEL, CHUNK as OP_CHUNK, DATA_END as OP_DATA_END, FOOTER as OP_FOOTER,
    HEADER as OP_HEADER, MESSAGE as OP_MESSAGE, MESSAGE_INDEX as OP_MESSAGE_INDEX,
    METADATA as OP_METADATA, SCHEMA as OP_SCHEMA,
};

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
    /// A record length is impossible (beyond the end of a complete file,
    /// beyond its chunk, or larger than the reader's limit).
    #[error("bad record length at byte {offset}: record 0x{opcode:02X} claims {len} bytes, {why}")]
    BadRecordLength {
        /// Offset of the record's opcode.
        offset: u64,
        /// Opcode of the record.
        opcode: u8,
        /// The claimed length.
        len: u64,
        /// What it exceeds.
        why: String,
    },
    /// A record's body does not parse.
    #[error("malformed record 0x{opcode:02X} at {at}: {what}")]
    Malformed {
        /// Where (a file offset or a position inside a chunk).
        at: String,
        /// Opcode of the record.
        opcode: u8,
        /// What was expected.
        what: String,
    },
    /// The CRC of a chunk's decompressed records does not match its header.
    #[error("chunk at byte {offset}: CRC mismatch (header says {expected:08X}, data gives {actual:08X})")]
    ChunkCrc {
        /// Offset of the chunk record.
        offset: u64,
        /// CRC in the chunk header.
        expected: u32,
        /// CRC of the decompressed data.
        actual: u32,
    },
    /// A chunk does not decompress.
    #[error("chunk at byte {offset}: cannot decompress {compression} data: {what}")]
    Decompress {
        /// Offset of the chunk record.
        offset: u64,
        /// Compression of the chunk.
        compression: String,
        /// The decompressor's complaint.
        what: String,
    },
    /// A message names a channel no channel record defined before it.
    #[error("message at {at} uses channel {channel}, which no earlier channel record defines")]
    UnknownChannel {
        /// Where.
        at: String,
        /// Channel id.
        channel: u16,
    },
}

fn io_err(path: &Path, source: std::io::Error) -> ReadError {
    ReadError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// What a channel carries, decided once from its topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TopicKind {
    /// `/STAGE/state`.
    State,
    /// `/STAGE/bed`.
    Bed,
    /// `/STAGE/pickup`.
    Pickup,
    /// `/mpt/collision`.
    Collision,
    /// `/mpt/flow` (the coupled column, MODEL.md §12).
    Flow,
    /// `/STAGE/scene/...` (viewer frames).
    Scene,
    /// Anything else.
    Other,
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

fn classify(topic: &str) -> (Option<Stage>, TopicKind) {
    let mut parts = topic.trim_start_matches('/').splitn(2, '/');
    let stage = parts.next().and_then(Stage::from_name);
    let rest = parts.next().unwrap_or("");
    let kind = match rest {
        "state" => TopicKind::State,
        "bed" => TopicKind::Bed,
        "pickup" => TopicKind::Pickup,
        "collision" => TopicKind::Collision,
        "flow" => TopicKind::Flow,
        r if r.starts_with("scene/") => TopicKind::Scene,
        _ => TopicKind::Other,
    };
    if stage.is_none() {
        (None, TopicKind::Other)
    } else {
        (stage, kind)
    }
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
}

impl Truncation {
    /// One line for a warning: where the file ends and the simulated time of each stage.
    pub fn describe(&self) -> String {
        let times: Vec<String> = self
            .last_log_time
            .iter()
            .map(|(s, t)| format!("{s} at t = {} s", *t as f64 * 1e-9))
            .collect();
        let times = if times.is_empty() {
            "no messages".to_string()
        } else {
            times.join(", ")
        };
        format!(
            "truncated log: ends at byte {} of {} ({}); complete data up to {}",
            self.offset, self.file_len, self.what, times
        )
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

#[derive(Debug, Clone, Copy)]
enum Pending {
    Message {
        channel: usize,
        log_time: u64,
        start: usize,
        end: usize,
    },
}

/// Where a record is, formatted only for an error message.
#[derive(Debug, Clone, Copy)]
enum Loc {
    /// A top-level record at this file offset.
    File(u64),
    /// A record at `pos` of the decompressed records of the chunk at `chunk`.
    Chunk { pos: usize, chunk: u64 },
}

impl std::fmt::Display for Loc {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Loc::File(o) => write!(f, "byte {o}"),
            Loc::Chunk { pos, chunk } => write!(f, "byte {pos} of chunk at byte {chunk}"),
        }
    }
}

/// A bounded cursor over a record body: every length is checked against
/// the bytes left before anything is taken or allocated (the `mcap` crate's
/// `parse_record` allocates what a length field claims). Used by the reader
/// and by repair.
pub(crate) struct Cur<'a> {
    b: &'a [u8],
    p: usize,
}

impl<'a> Cur<'a> {
    pub(crate) fn new(b: &'a [u8]) -> Self {
        Cur { b, p: 0 }
    }
    /// Whether every byte has been taken.
    pub(crate) fn is_empty(&self) -> bool {
        self.p >= self.b.len()
    }
    pub(crate) fn take(&mut self, n: u64, what: &str) -> Result<&'a [u8], String> {
        let left = (self.b.len() - self.p) as u64;
        if n > left {
            return Err(format!(
                "{what}: needs {n} bytes at body offset {}, only {left} left",
                self.p
            ));
        }
        let s = &self.b[self.p..self.p + n as usize];
        self.p += n as usize;
        Ok(s)
    }
    pub(crate) fn u16(&mut self, what: &str) -> Result<u16, String> {
        let s = self.take(2, what)?;
        Ok(u16::from_le_bytes([s[0], s[1]]))
    }
    pub(crate) fn u32(&mut self, what: &str) -> Result<u32, String> {
        let s = self.take(4, what)?;
        Ok(u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
    }
    pub(crate) fn u64(&mut self, what: &str) -> Result<u64, String> {
        let s = self.take(8, what)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(s);
        Ok(u64::from_le_bytes(a))
    }
    /// Bytes prefixed by a u32 length.
    pub(crate) fn bytes32(&mut self, what: &str) -> Result<&'a [u8], String> {
        let n = self.u32(what)?;
        self.take(u64::from(n), what)
    }
    pub(crate) fn string(&mut self, what: &str) -> Result<String, String> {
        let s = self.bytes32(what)?;
        String::from_utf8(s.to_vec()).map_err(|_| format!("{what}: not UTF-8"))
    }
    pub(crate) fn map(&mut self, what: &str) -> Result<BTreeMap<String, String>, String> {
        let mut c = Cur::new(self.bytes32(what)?);
        let mut m = BTreeMap::new();
        while !c.is_empty() {
            let k = c.string(what)?;
            let v = c.string(what)?;
            m.insert(k, v);
        }
        Ok(m)
    }
    pub(crate) fn rest(&mut self) -> &'a [u8] {
        let s = &self.b[self.p..];
        self.p = self.b.len();
        s
    }
}

/// The streaming reader.
pub struct LogReader {
    path: String,
    file: BufReader<File>,
    file_len: u64,
    has_end_magic: bool,
    /// Offset of the next top-level record.
    pos: u64,
    library: Option<String>,
    profile: Option<String>,
    schemas: HashMap<u16, String>,
    /// Channel id → index in `channels` (`usize::MAX`: none).
    channel_index: Vec<usize>,
    channels: Vec<ChannelInfo>,
    /// Compressed record body of the current chunk (reused).
    raw: Vec<u8>,
    /// Decompressed records of the current chunk (reused).
    chunk: Vec<u8>,
    chunk_pos: usize,
    chunk_offset: u64,
    in_chunk: bool,
    decompressor: Option<zstd::bulk::Decompressor<'static>>,
    totals: ChunkTotals,
    /// Last log_time per stage (indexed by `Stage as usize`).
    last_stage_time: [Option<u64>; 2],
    truncation: Option<Truncation>,
    data_end: bool,
    done: bool,
    validate_crc: bool,
    skip_scene: bool,
    /// A top-level record read ahead (opcode, offset, body), returned next.
    lookahead: Option<(u8, u64, Vec<u8>)>,
    /// A spare record buffer (the buffers rotate through the lookahead).
    spare_raw: Vec<u8>,
    /// Channel ids of the message indexes after the held chunk.
    index_channels: Vec<u16>,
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
        let mut f = File::open(path).map_err(|e| io_err(path, e))?;
        let file_len = f.metadata().map_err(|e| io_err(path, e))?.len();
        if file_len == 0 {
            return Err(ReadError::Empty);
        }
        let mut head = vec![0u8; file_len.min(8) as usize];
        f.read_exact(&mut head).map_err(|e| io_err(path, e))?;
        if head[..] != MAGIC[..head.len()] || head.len() < 8 {
            return Err(ReadError::BadMagic {
                len: head.len(),
                found: head,
            });
        }
        let mut has_end_magic = false;
        if file_len >= 16 {
            let mut tail = [0u8; 8];
            f.seek(SeekFrom::End(-8)).map_err(|e| io_err(path, e))?;
            f.read_exact(&mut tail).map_err(|e| io_err(path, e))?;
            has_end_magic = tail == MAGIC;
            f.seek(SeekFrom::Start(8)).map_err(|e| io_err(path, e))?;
        }
        let mut r = LogReader {
            path: path.display().to_string(),
            file: BufReader::with_capacity(64 << 10, f),
            file_len,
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
            decompressor: None,
            totals: ChunkTotals::default(),
            last_stage_time: [None; 2],
            truncation: None,
            data_end: false,
            done: false,
            validate_crc: true,
            skip_scene: false,
            lookahead: None,
            spare_raw: Vec::new(),
            index_channels: Vec::new(),
        };
        // The first record must be the header.
        match r.read_top_record()? {
            None => {}
            Some((op, _)) if op != OP_HEADER => return Err(ReadError::NoHeader { opcode: op }),
            Some((_, off)) => {
                let mut c = Cur::new(&r.raw);
                let mal = |what: String| ReadError::Malformed {
                    at: format!("byte {off}"),
                    opcode: OP_HEADER,
                    what,
                };
                r.profile = Some(c.string("header profile").map_err(mal)?);
                r.library = Some(c.string("header library").map_err(mal)?);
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
        self.file_len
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
    pub fn skip_scene_chunks(&mut self, on: bool) {
        self.skip_scene = on;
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
            file_len: self.file_len,
            what,
            last_log_time: Stage::ALL
                .iter()
                .filter_map(|&s| Some((s.name(), self.last_stage_time[s as usize]?)))
                .collect(),
        });
        self.done = true;
    }

    /// Reads the next top-level record into `self.raw`; returns its opcode and
    /// offset, or `None` at a cut (recorded as truncation).
    fn read_top_record(&mut self) -> Result<Option<(u8, u64)>, ReadError> {
        if let Some((op, off, body)) = self.lookahead.take() {
            let used = std::mem::replace(&mut self.raw, body);
            self.spare_raw = used;
            return Ok(Some((op, off)));
        }
        let off = self.pos;
        let remaining = self.file_len.saturating_sub(off);
        if remaining < 9 {
            let what = if remaining == 0 {
                "the file ends between records, with no data-end record".to_string()
            } else {
                format!("record header of 9 bytes, {remaining} present")
            };
            self.truncate(off, what);
            return Ok(None);
        }
        let mut h = [0u8; 9];
        self.file
            .read_exact(&mut h)
            .map_err(|e| io_err(Path::new(&self.path), e))?;
        let op = h[0];
        let mut lb = [0u8; 8];
        lb.copy_from_slice(&h[1..]);
        let len = u64::from_le_bytes(lb);
        // A record running past the end of a file without end magic is a cut,
        // whatever its length: a killed recorder leaves the chunk it was
        // writing part-written (ours with its true length; the `mcap`
        // crate's writer, and so logs of earlier versions, with the
        // placeholder length u64::MAX).
        if len > MAX_RECORD_BYTES && (self.has_end_magic || len <= remaining - 9) {
            return Err(ReadError::BadRecordLength {
                offset: off,
                opcode: op,
                len,
                why: format!("more than the reader's limit of {MAX_RECORD_BYTES} bytes"),
            });
        }
        if len > remaining - 9 {
            if self.has_end_magic {
                return Err(ReadError::BadRecordLength {
                    offset: off,
                    opcode: op,
                    len,
                    why: format!(
                        "only {} bytes follow in a file that ends with the MCAP magic",
                        remaining - 9
                    ),
                });
            }
            let what = if len == u64::MAX {
                // the mcap writer's placeholder, overwritten when a chunk closes
                format!(
                    "record 0x{op:02X} at byte {off} was never finished (its length is still the writer's placeholder), {} bytes present",
                    remaining - 9
                )
            } else {
                format!(
                    "record 0x{op:02X} of {len} bytes at byte {off}, {} present",
                    remaining - 9
                )
            };
            self.truncate(off, what);
            return Ok(None);
        }
        self.raw.clear();
        self.raw.resize(len as usize, 0);
        self.file
            .read_exact(&mut self.raw)
            .map_err(|e| io_err(Path::new(&self.path), e))?;
        self.pos = off + 9 + len;
        Ok(Some((op, off)))
    }

    fn register_schema(&mut self, body: &[u8], at: Loc) -> Result<(), ReadError> {
        let mut c = Cur::new(body);
        let mal = |what: String| ReadError::Malformed {
            at: at.to_string(),
            opcode: OP_SCHEMA,
            what,
        };
        let id = c.u16("schema id").map_err(mal)?;
        let name = c.string("schema name").map_err(mal)?;
        self.schemas.insert(id, name);
        Ok(())
    }

    fn register_channel(&mut self, body: &[u8], at: Loc) -> Result<(), ReadError> {
        let mut c = Cur::new(body);
        let mal = |what: String| ReadError::Malformed {
            at: at.to_string(),
            opcode: OP_CHANNEL,
            what,
        };
        let id = c.u16("channel id").map_err(mal)?;
        let schema_id = c.u16("channel schema id").map_err(mal)?;
        let topic = c.string("channel topic").map_err(mal)?;
        let message_encoding = c.string("channel message encoding").map_err(mal)?;
        let _meta = c.map("channel metadata").map_err(mal)?;
        let (stage, kind) = classify(&topic);
        let schema_name = self.schemas.get(&schema_id).cloned().unwrap_or_default();
        let info = ChannelInfo {
            id,
            topic,
            message_encoding,
            schema_name,
            stage,
            kind,
            message_count: 0,
            first_log_time: None,
            last_log_time: None,
        };
        match self
            .channel_index
            .get(id as usize)
            .copied()
            .filter(|&i| i != usize::MAX)
        {
            Some(i) => {
                // A repeated channel record (allowed by MCAP): keep the counts.
                let old = &self.channels[i];
                let mut info = info;
                info.message_count = old.message_count;
                info.first_log_time = old.first_log_time;
                info.last_log_time = old.last_log_time;
                self.channels[i] = info;
            }
            None => {
                if self.channel_index.len() <= id as usize {
                    self.channel_index.resize(id as usize + 1, usize::MAX);
                }
                self.channel_index[id as usize] = self.channels.len();
                self.channels.push(info);
            }
        }
        Ok(())
    }

    fn message_header(&mut self, body: &[u8], at: Loc) -> Result<(usize, u64), ReadError> {
        let mut c = Cur::new(body);
        let mal = |what: String| ReadError::Malformed {
            at: at.to_string(),
            opcode: OP_MESSAGE,
            what,
        };
        let ch = c.u16("message channel id").map_err(mal)?;
        let _seq = c.u32("message sequence").map_err(mal)?;
        let log_time = c.u64("message log_time").map_err(mal)?;
        let _pub = c.u64("message publish_time").map_err(mal)?;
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
        // the data a cut leaves: viewer frames live in chunks of their own,
        // which may close later than the data around them
        if let (Some(stage), false) = (info.stage, info.kind == TopicKind::Scene) {
            let e = &mut self.last_stage_time[stage as usize];
            *e = Some(e.map_or(log_time, |t| t.max(log_time)));
        }
        Ok((idx, log_time))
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
                Some((OP_MESSAGE_INDEX, _)) => {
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
        let last = Stage::ALL
            .iter()
            .filter_map(|&s| Some((s.name(), self.last_stage_time[s as usize]?)))
            .collect();
        if let Some(t) = &mut self.truncation {
            t.last_log_time = last;
        }
    }

    fn load_chunk(&mut self, off: u64) -> Result<(), ReadError> {
        let at = Loc::File(off);
        let raw = std::mem::take(&mut self.raw);
        let res = self.load_chunk_inner(&raw, off, &at);
        self.raw = raw;
        res
    }

    fn load_chunk_inner(&mut self, raw: &[u8], off: u64, at: &Loc) -> Result<(), ReadError> {
        let mut c = Cur::new(raw);
        let mal = |what: String| ReadError::Malformed {
            at: at.to_string(),
            opcode: OP_CHUNK,
            what,
        };
        let _start = c.u64("chunk message_start_time").map_err(mal)?;
        let _end = c.u64("chunk message_end_time").map_err(mal)?;
        let usize_ = c.u64("chunk uncompressed_size").map_err(mal)?;
        let crc = c.u32("chunk uncompressed_crc").map_err(mal)?;
        let compression = c.string("chunk compression").map_err(mal)?;
        let csize = c.u64("chunk records length").map_err(mal)?;
        let data = c.rest();
        if csize != data.len() as u64 {
            return Err(ReadError::BadRecordLength {
                offset: off,
                opcode: OP_CHUNK,
                len: csize,
                why: format!(
                    "as compressed records length, but the chunk record holds {} bytes of records",
                    data.len()
                ),
            });
        }
        if usize_ > MAX_RECORD_BYTES {
            return Err(ReadError::BadRecordLength {
                offset: off,
                opcode: OP_CHUNK,
                len: usize_,
                why: format!(
                    "as uncompressed size, more than the reader's limit of {MAX_RECORD_BYTES} bytes"
                ),
            });
        }
        self.chunk.clear();
        match compression.as_str() {
            "" => {
                if usize_ != data.len() as u64 {
                    return Err(ReadError::BadRecordLength {
                        offset: off,
                        opcode: OP_CHUNK,
                        len: usize_,
                        why: format!(
                            "as uncompressed size of an uncompressed chunk of {} bytes",
                            data.len()
                        ),
                    });
                }
                self.chunk.extend_from_slice(data);
            }
            "zstd" => {
                if self.decompressor.is_none() {
                    self.decompressor = Some(zstd::bulk::Decompressor::new().map_err(|e| {
                        ReadError::Decompress {
                            offset: off,
                            compression: compression.clone(),
                            what: e.to_string(),
                        }
                    })?);
                }
                let dec = self.decompressor.as_mut().expect("decompressor just set");
                self.chunk.reserve(usize_ as usize);
                let n = dec
                    .decompress_to_buffer(data, &mut self.chunk)
                    .map_err(|e| ReadError::Decompress {
                        offset: off,
                        compression: compression.clone(),
                        what: e.to_string(),
                    })?;
                if n as u64 != usize_ {
                    return Err(ReadError::Decompress {
                        offset: off,
                        compression,
                        what: format!("gave {n} bytes, the header says {usize_}"),
                    });
                }
            }
            other => {
                return Err(ReadError::Decompress {
                    offset: off,
                    compression: other.to_string(),
                    what: "this build reads only zstd and uncompressed chunks".to_string(),
                })
            }
        }
        if self.validate_crc && crc != 0 {
            let actual = crc32fast::hash(&self.chunk);
            if actual != crc {
                return Err(ReadError::ChunkCrc {
                    offset: off,
                    expected: crc,
                    actual,
                });
            }
        }
        self.totals.chunks += 1;
        self.totals.compressed_bytes += data.len() as u64;
        self.totals.uncompressed_bytes += usize_;
        *self.totals.compressions.entry(compression).or_insert(0) += 1;
        self.chunk_pos = 0;
        self.chunk_offset = off;
        self.in_chunk = true;
        Ok(())
    }

    /// The next record inside the current chunk that is a message; schema and
    /// channel records are registered on the way.
    fn next_in_chunk(&mut self) -> Result<Option<Pending>, ReadError> {
        while self.chunk_pos < self.chunk.len() {
            let p = self.chunk_pos;
            let at = Loc::Chunk {
                pos: p,
                chunk: self.chunk_offset,
            };
            let left = self.chunk.len() - p;
            if left < 9 {
                return Err(ReadError::Malformed {
                    at: at.to_string(),
                    opcode: self.chunk[p],
                    what: format!("record header needs 9 bytes, {left} left in the chunk"),
                });
            }
            let op = self.chunk[p];
            let mut lb = [0u8; 8];
            lb.copy_from_slice(&self.chunk[p + 1..p + 9]);
            let len = u64::from_le_bytes(lb);
            if len > (left - 9) as u64 {
                return Err(ReadError::BadRecordLength {
                    offset: self.chunk_offset,
                    opcode: op,
                    len,
                    why: format!("at {at}, only {} bytes left in the chunk", left - 9),
                });
            }
            let start = p + 9;
            let end = start + len as usize;
            self.chunk_pos = end;
            match op {
                OP_MESSAGE => {
                    let body = std::mem::take(&mut self.chunk);
                    let r = self.message_header(&body[start..end], at);
                    self.chunk = body;
                    let (channel, log_time) = r?;
                    return Ok(Some(Pending::Message {
                        channel,
                        log_time,
                        start: start + 22,
                        end,
                    }));
                }
                OP_SCHEMA | OP_CHANNEL => {
                    let body = std::mem::take(&mut self.chunk);
                    let r = if op == OP_SCHEMA {
                        self.register_schema(&body[start..end], at)
                    } else {
                        self.register_channel(&body[start..end], at)
                    };
                    self.chunk = body;
                    r?;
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
                OP_CHUNK if self.skip_scene => {
                    if self.scene_only_chunk()? {
                        self.totals.skipped_scene_chunks += 1;
                        if self.done {
                            self.refresh_truncation();
                        }
                    } else {
                        self.load_chunk(off)?;
                    }
                }
                OP_CHUNK => self.load_chunk(off)?,
                OP_METADATA => {
                    let mut c = Cur::new(&self.raw);
                    let mal = |what: String| ReadError::Malformed {
                        at: at.to_string(),
                        opcode: OP_METADATA,
                        what,
                    };
                    let name = c.string("metadata name").map_err(mal)?;
                    let map = c.map("metadata map").map_err(mal)?;
                    return Ok(Some(Err(Metadata { name, map })));
                }
                OP_SCHEMA | OP_CHANNEL => {
                    let body = std::mem::take(&mut self.raw);
                    let r = if op == OP_SCHEMA {
                        self.register_schema(&body, at)
                    } else {
                        self.register_channel(&body, at)
                    };
                    self.raw = body;
                    r?;
                }
                OP_MESSAGE => {
                    let body = std::mem::take(&mut self.raw);
                    let r = self.message_header(&body, at);
                    self.raw = body;
                    let (channel, log_time) = r?;
                    if self.raw.len() < 22 {
                        return Err(ReadError::Malformed {
                            at: at.to_string(),
                            opcode: OP_MESSAGE,
                            what: "message header needs 22 bytes".into(),
                        });
                    }
                    // Unchunked message: move it into the chunk buffer so both
                    // kinds are borrowed the same way.
                    self.chunk.clear();
                    self.chunk.extend_from_slice(&self.raw);
                    self.chunk_pos = self.chunk.len();
                    self.in_chunk = false;
                    return Ok(Some(Ok(Pending::Message {
                        channel,
                        log_time,
                        start: 22,
                        end: self.chunk.len(),
                    })));
                }
                OP_DATA_END | OP_FOOTER => {
                    self.data_end = true;
                    self.done = true;
                    return Ok(None);
                }
                OP_HEADER => {
                    return Err(ReadError::Malformed {
                        at: at.to_string(),
                        opcode: op,
                        what: "a second header record".into(),
                    })
                }
                _ => {}
            }
        }
    }

    /// The next metadata record or message, `None` at the end of the data
    /// section or at a cut (then [`LogReader::truncation`] says where).
    pub fn next_item(&mut self) -> Result<Option<Item<'_>>, ReadError> {
        match self.advance()? {
            None => Ok(None),
            Some(Err(m)) => Ok(Some(Item::Metadata(m))),
            Some(Ok(Pending::Message {
                channel,
                log_time,
                start,
                end,
            })) => Ok(Some(Item::Message(MessageRef {
                channel: &self.channels[channel],
                log_time,
                data: &self.chunk[start..end],
            }))),
        }
    }
}

/// Errors of the `bedload.run` check.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// No `bedload.run` metadata.
    #[error("not a bedload log: no `bedload.run` metadata record{0}")]
    NotBedload(String),
    /// An unknown format version.
    #[error("unknown format version {0}, this build reads format {FORMAT}", FORMAT = topics::FORMAT_VERSION)]
    UnknownFormat(String),
    /// `config` is not JSON.
    #[error("`bedload.run` has a `config` that is not JSON: {0}")]
    BadConfig(String),
}

/// The `bedload.run` metadata, checked.
#[derive(Debug, Clone, PartialEq)]
pub struct RunInfo {
    /// `format`.
    pub format: String,
    /// `software`.
    pub software: String,
    /// `seed`.
    pub seed: String,
    /// `preset`.
    pub preset: String,
    /// `config`, parsed.
    pub config: serde_json::Value,
}

/// Checks a `bedload.run` record (or its absence, `None`).
pub fn check_run(meta: Option<&Metadata>) -> Result<RunInfo, RunError> {
    let m = meta.ok_or_else(|| RunError::NotBedload(String::new()))?;
    let format = m.map.get("format").cloned().unwrap_or_default();
    if format != topics::FORMAT_VERSION {
        return Err(RunError::UnknownFormat(if format.is_empty() {
            "(none)".to_string()
        } else {
            format
        }));
    }
    let config = serde_json::from_str(m.map.get("config").map(String::as_str).unwrap_or(""))
        .map_err(|e| RunError::BadConfig(e.to_string()))?;
    let get = |k: &str| m.map.get(k).cloned().unwrap_or_default();
    Ok(RunInfo {
        format,
        software: get("software"),
        seed: get("seed"),
        preset: get("preset"),
        config,
    })
}
