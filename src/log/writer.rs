//! The MCAP writer of LOG-FORMAT.md: chunked, zstd-compressed, with summary,
//! statistics and indexes. A chunk closes on its uncompressed size and when
//! it would span more than `chunk_span` of log time (simulated time), never
//! on the wall clock: the same calls give the same bytes under any load,
//! and a killed recorder loses at most the open chunks and the closed ones
//! not yet written (see [`CHUNKS_IN_FLIGHT`]).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::thread::JoinHandle;

use serde::Serialize;

use super::encoding::{Encode, EncodeError, Encoding};
use super::framing::{self, op, Rec};
use super::reader::MAGIC;
use super::schemas;
use super::topics::{time_to_nanos, JSONSCHEMA, SCHEMA_SCENE};

/// What can go wrong writing a log.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// I/O.
    #[error("writing the log failed")]
    Io(#[from] std::io::Error),
    /// Encoding a data message.
    #[error(transparent)]
    Encode(#[from] EncodeError),
    /// JSON encoding of a scene message or metadata.
    #[error("encoding a scene message as JSON failed")]
    Json(#[from] serde_json::Error),
    /// Unknown schema name (a programming error).
    #[error("no schema named {0} in schemas/")]
    UnknownSchema(String),
    /// More channels than MCAP's 16-bit channel ids.
    #[error("too many channels for one MCAP file (at most 65536)")]
    TooManyChannels,
    /// The writer thread stopped without saying why.
    #[error("the log writer stopped unexpectedly")]
    Closed,
}

/// Writer options (from the config's `[log]` table).
#[derive(Debug, Clone)]
pub struct WriterOptions {
    /// Header `library`, `bedload <version>`.
    pub library: String,
    /// Chunk size before compression, bytes.
    pub chunk_size: u64,
    /// Longest span of log time one chunk holds, ns: a message later than
    /// its chunk's first by this much or more goes into a new chunk.
    pub chunk_span: u64,
    /// zstd level.
    pub compression_level: i32,
}

/// Chunks handed to the writer thread and not yet written: bounds the memory
/// (each is about `chunk_size`) and makes the recorder wait for a slow disk.
/// A recorder killed outright loses the open data and scene chunks, this
/// many queued chunks and the one the writer thread is writing.
pub const CHUNKS_IN_FLIGHT: usize = 1;

/// A channel registered in the log.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Channel(u16);

/// An open chunk: its records, uncompressed, and the index of its messages.
/// Handed to the writer thread when it closes and handed back empty, so that
/// after the first few no chunk allocates.
struct ChunkBuf {
    records: Vec<u8>,
    /// By channel id: `(log_time, offset of the record in records)`.
    index: Vec<Vec<(u64, u64)>>,
    /// Earliest and latest log time.
    start: u64,
    end: u64,
}

impl ChunkBuf {
    fn new(capacity: usize) -> ChunkBuf {
        ChunkBuf {
            records: Vec::with_capacity(capacity),
            index: Vec::new(),
            start: u64::MAX,
            end: 0,
        }
    }

    fn is_empty(&self) -> bool {
        self.records.is_empty()
    }

    fn clear(&mut self) {
        self.records.clear();
        self.index.iter_mut().for_each(Vec::clear);
        self.start = u64::MAX;
        self.end = 0;
    }
}

/// Work for the writer thread, in the order the recorder issued it.
enum Op {
    Schema(u16, &'static str, &'static [u8]),
    Channel(u16, u16, String, &'static str),
    Chunk(ChunkBuf),
    Metadata(String, BTreeMap<String, String>),
    Flush,
}

/// The log writer. The caller's thread encodes each message straight into
/// the open chunk, framed as an MCAP Message record; a writer thread
/// compresses each closed chunk whole (zstd), computes its CRC, writes it
/// with its message indexes, and at the end writes the summary (schemas,
/// channels, statistics, chunk and metadata indexes, summary offsets) and
/// the footer. The order of operations, and so every byte of the file, is
/// the caller's.
///
/// Viewer frames (the JSON scene channels) go into chunks of their own,
/// closed at `chunk_size` like the data chunks: a reader of the data skips
/// them without decompressing, a viewer finds them by index.
///
/// Finish it explicitly with [`LogWriter::finish`]. A writer dropped
/// unfinished still writes the summary; a process killed outright leaves a
/// file readable up to its last closed chunk.
pub struct LogWriter<W: Write + Send + 'static> {
    ops: Option<SyncSender<Op>>,
    /// The open data chunk and the open scene chunk.
    data: ChunkBuf,
    scene: ChunkBuf,
    spare: Receiver<ChunkBuf>,
    thread: Option<JoinHandle<Result<W, LogError>>>,
    schema_ids: BTreeMap<&'static str, u16>,
    channel_ids: BTreeMap<(String, u16), u16>,
    /// By channel id: a scene channel, and the last sequence number.
    channels: Vec<(bool, u32)>,
    /// By channel id: the message encoding.
    encodings: Vec<Encoding>,
    /// Message encoding of the data channels added from now on.
    data_encoding: Encoding,
    chunk_size: usize,
    chunk_span: u64,
}

impl LogWriter<BufWriter<File>> {
    /// Create (or truncate) the file at `path`.
    pub fn create(path: &Path, opts: &WriterOptions) -> Result<Self, LogError> {
        let file = File::create(path)?;
        LogWriter::new(BufWriter::with_capacity(1 << 20, file), opts)
    }
}

impl<W: Write + Send + 'static> LogWriter<W> {
    /// A writer over any sink; it writes the magic and the Header record
    /// before it returns.
    pub fn new(sink: W, opts: &WriterOptions) -> Result<Self, LogError> {
        let mut file = FileWriter::new(sink, opts.compression_level)?;
        file.header(&opts.library)?;
        let (ops, ops_rx) = sync_channel(CHUNKS_IN_FLIGHT);
        let (spare_tx, spare) = sync_channel(CHUNKS_IN_FLIGHT + 2);
        let thread = std::thread::Builder::new()
            .name("bedload-log".into())
            .spawn(move || file.run(ops_rx, spare_tx))?;
        let chunk_size = usize::try_from(opts.chunk_size).unwrap_or(usize::MAX);
        let capacity = chunk_size.min(64 << 20) + (64 << 10);
        Ok(LogWriter {
            ops: Some(ops),
            data: ChunkBuf::new(capacity),
            scene: ChunkBuf::new(capacity),
            spare,
            thread: Some(thread),
            schema_ids: BTreeMap::new(),
            channel_ids: BTreeMap::new(),
            channels: Vec::new(),
            encodings: Vec::new(),
            data_encoding: Encoding::Msgpack,
            chunk_size,
            chunk_span: opts.chunk_span,
        })
    }

    fn send(&mut self, op: Op) -> Result<(), LogError> {
        let sent = self.ops.as_ref().is_some_and(|s| s.send(op).is_ok());
        if sent {
            Ok(())
        } else {
            Err(self.stop())
        }
    }

    /// The open scene or data chunk.
    fn open_chunk(&mut self, scene: bool) -> &mut ChunkBuf {
        if scene {
            &mut self.scene
        } else {
            &mut self.data
        }
    }

    /// Close the data or the scene chunk (if it holds anything).
    fn close(&mut self, scene: bool) -> Result<(), LogError> {
        let open = self.open_chunk(scene);
        if open.is_empty() {
            return Ok(());
        }
        let capacity = open.records.capacity();
        let next = self
            .spare
            .try_recv()
            .unwrap_or_else(|_| ChunkBuf::new(capacity));
        let full = std::mem::replace(self.open_chunk(scene), next);
        self.send(Op::Chunk(full))
    }

    /// Close both open chunks, data first.
    fn close_both(&mut self) -> Result<(), LogError> {
        self.close(false)?;
        self.close(true)
    }

    /// Join a writer thread that stopped early and return why.
    fn stop(&mut self) -> LogError {
        self.ops = None;
        match self.thread.take().map(JoinHandle::join) {
            Some(Ok(Err(e))) => e,
            _ => LogError::Closed,
        }
    }

    fn schema(&mut self, name: &'static str) -> Result<u16, LogError> {
        if let Some(&id) = self.schema_ids.get(name) {
            return Ok(id);
        }
        let data = schemas::by_name(name).ok_or_else(|| LogError::UnknownSchema(name.into()))?;
        // schema id 0 means "no schema"
        let id = self.schema_ids.len() as u16 + 1;
        self.send(Op::Schema(id, name, data))?;
        self.schema_ids.insert(name, id);
        Ok(id)
    }

    /// The message encoding of the data channels added from now on
    /// (MessagePack unless set; `log.encoding`).
    pub fn set_data_encoding(&mut self, enc: Encoding) {
        self.data_encoding = enc;
    }

    /// Register a channel whose messages follow the named schema of `schemas/`
    /// (`foxglove.SceneUpdate` channels are JSON, the others in the data
    /// encoding, see [`LogWriter::set_data_encoding`]). The same topic and
    /// schema again give the same channel.
    pub fn add_channel(&mut self, topic: &str, schema: &'static str) -> Result<Channel, LogError> {
        let schema_id = self.schema(schema)?;
        if let Some(&id) = self.channel_ids.get(&(topic.to_string(), schema_id)) {
            return Ok(Channel(id));
        }
        let scene = schema == SCHEMA_SCENE;
        let enc = if scene {
            Encoding::Json
        } else {
            self.data_encoding
        };
        let encoding = enc.name();
        let id = u16::try_from(self.channels.len()).map_err(|_| LogError::TooManyChannels)?;
        self.send(Op::Channel(id, schema_id, topic.to_string(), encoding))?;
        self.channel_ids.insert((topic.to_string(), schema_id), id);
        self.channels.push((scene, 0));
        self.encodings.push(enc);
        Ok(Channel(id))
    }

    /// Frame a message of channel `ch` at log time `time` (ns) whose data
    /// `encode` appends; on an encoding error drop its partial bytes.
    fn message<E>(
        &mut self,
        ch: Channel,
        time: u64,
        encode: impl FnOnce(&mut Vec<u8>) -> Result<(), E>,
    ) -> Result<(), LogError>
    where
        LogError: From<E>,
    {
        let Some(&(scene, seq)) = self.channels.get(ch.0 as usize) else {
            return Err(LogError::Closed);
        };
        let seq = seq.wrapping_add(1);
        let span = self.chunk_span;
        let open = self.open_chunk(scene);
        if !open.is_empty() && time.saturating_sub(open.start) >= span {
            self.close(scene)?;
        }
        let chunk_size = self.chunk_size;
        let chunk = self.open_chunk(scene);
        let at = framing::begin_message(&mut chunk.records, ch.0, seq, time);
        if let Err(e) = encode(&mut chunk.records) {
            chunk.records.truncate(at);
            return Err(e.into());
        }
        framing::end_message(&mut chunk.records, at);
        let i = ch.0 as usize;
        if chunk.index.len() <= i {
            chunk.index.resize_with(i + 1, Vec::new);
        }
        chunk.index[i].push((time, at as u64));
        chunk.start = chunk.start.min(time);
        chunk.end = chunk.end.max(time);
        let full = chunk.records.len() >= chunk_size;
        self.channels[i].1 = seq;
        if full {
            self.close(scene)?;
        }
        Ok(())
    }

    /// Write a data message at simulated time `t` (s) in its channel's
    /// encoding.
    pub fn write<M: Encode + ?Sized>(
        &mut self,
        ch: Channel,
        t: f64,
        msg: &M,
    ) -> Result<(), LogError> {
        self.write_at(ch, time_to_nanos(t), msg)
    }

    /// Write a data message at log time `log_time` (ns) in its channel's
    /// encoding.
    pub fn write_at<M: Encode + ?Sized>(
        &mut self,
        ch: Channel,
        log_time: u64,
        msg: &M,
    ) -> Result<(), LogError> {
        let enc = self
            .encodings
            .get(ch.0 as usize)
            .copied()
            .ok_or(LogError::Closed)?;
        self.message(ch, log_time, |out| msg.encode(enc, out))
    }

    /// Write a message as JSON at simulated time `t` (s).
    pub fn write_json<T: Serialize>(
        &mut self,
        ch: Channel,
        t: f64,
        msg: &T,
    ) -> Result<(), LogError> {
        self.message(ch, time_to_nanos(t), |out| serde_json::to_writer(out, msg))
    }

    /// Write a message that `encode` appends, already encoded for its
    /// channel, at simulated time `t` (s).
    pub fn write_encoded(
        &mut self,
        ch: Channel,
        t: f64,
        encode: impl FnOnce(&mut Vec<u8>),
    ) -> Result<(), LogError> {
        self.write_encoded_at(ch, time_to_nanos(t), encode)
    }

    /// Write a message that `encode` appends, already encoded for its
    /// channel, at log time `log_time` (ns).
    pub fn write_encoded_at(
        &mut self,
        ch: Channel,
        log_time: u64,
        encode: impl FnOnce(&mut Vec<u8>),
    ) -> Result<(), LogError> {
        self.message(ch, log_time, |out| {
            encode(out);
            Ok::<(), LogError>(())
        })
    }

    /// Write a metadata record (closes the open chunks first).
    pub fn write_metadata(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), LogError> {
        self.close_both()?;
        self.send(Op::Metadata(name.to_string(), entries))
    }

    /// Close the open chunks and push them to the file.
    pub fn flush(&mut self) -> Result<(), LogError> {
        self.close_both()?;
        self.send(Op::Flush)
    }

    /// Write the summary, statistics and indexes and the footer, and flush.
    pub fn finish(mut self) -> Result<W, LogError> {
        self.close_both()?;
        self.ops = None; // hang up: the thread finishes the file
        match self.thread.take().map(JoinHandle::join) {
            Some(Ok(r)) => r,
            _ => Err(LogError::Closed),
        }
    }
}

impl<W: Write + Send + 'static> Drop for LogWriter<W> {
    fn drop(&mut self) {
        if self.thread.is_none() {
            return;
        }
        let _ = self.close_both();
        self.ops = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// A Chunk Index record's fields.
struct ChunkIndex {
    start: u64,
    end: u64,
    offset: u64,
    length: u64,
    message_indexes: Vec<(u16, u64)>,
    message_index_length: u64,
    compressed: u64,
    uncompressed: u64,
}

/// The writer thread's side: the sink, its position and CRC, the zstd
/// context, and what the summary needs.
struct FileWriter<W: Write> {
    out: W,
    /// Bytes written so far.
    pos: u64,
    /// CRC of the bytes since the start of the current section.
    crc: crc32fast::Hasher,
    zstd: zstd::bulk::Compressor<'static>,
    compressed: Vec<u8>,
    /// A record being framed.
    rec: Vec<u8>,
    schemas: Vec<(u16, &'static str, &'static [u8])>,
    channels: Vec<(u16, u16, String, &'static str)>,
    chunks: Vec<ChunkIndex>,
    /// Metadata records: offset, length, name.
    metadata: Vec<(u64, u64, String)>,
    /// By channel id: messages written.
    counts: Vec<u64>,
}

impl<W: Write> FileWriter<W> {
    fn new(out: W, level: i32) -> Result<Self, LogError> {
        Ok(FileWriter {
            out,
            pos: 0,
            crc: crc32fast::Hasher::new(),
            // single-threaded: the same bytes on every machine
            zstd: zstd::bulk::Compressor::new(level)?,
            compressed: Vec::new(),
            rec: Vec::with_capacity(1 << 10),
            schemas: Vec::new(),
            channels: Vec::new(),
            chunks: Vec::new(),
            metadata: Vec::new(),
            counts: Vec::new(),
        })
    }

    fn put(&mut self, bytes: &[u8]) -> std::io::Result<()> {
        self.out.write_all(bytes)?;
        self.crc.update(bytes);
        self.pos += bytes.len() as u64;
        Ok(())
    }

    /// Write the record framed in `self.rec`; returns its offset and length.
    fn put_rec(&mut self) -> std::io::Result<(u64, u64)> {
        let rec = std::mem::take(&mut self.rec);
        let at = self.pos;
        let r = self.put(&rec);
        self.rec = rec;
        self.rec.clear();
        r.map(|()| (at, self.pos - at))
    }

    fn header(&mut self, library: &str) -> Result<(), LogError> {
        self.put(&MAGIC)?;
        let mut r = Rec::begin(&mut self.rec, op::HEADER);
        r.str("").str(library);
        r.end();
        self.put_rec()?;
        Ok(())
    }

    fn schema_record(buf: &mut Vec<u8>, id: u16, name: &str, data: &[u8]) {
        let mut r = Rec::begin(buf, op::SCHEMA);
        r.u16(id).str(name).str(JSONSCHEMA).bytes32(data);
        r.end();
    }

    fn channel_record(buf: &mut Vec<u8>, id: u16, schema: u16, topic: &str, enc: &str) {
        let mut r = Rec::begin(buf, op::CHANNEL);
        r.u16(id).u16(schema).str(topic).str(enc).str_map([]);
        r.end();
    }

    /// Compress a closed chunk whole and write it with its message indexes.
    fn chunk(&mut self, c: &ChunkBuf) -> Result<(), LogError> {
        let crc = crc32fast::hash(&c.records);
        self.compressed.clear();
        self.compressed
            .reserve(zstd::zstd_safe::compress_bound(c.records.len()));
        let n = self
            .zstd
            .compress_to_buffer(&c.records[..], &mut self.compressed)?;
        let offset = self.pos;
        let mut r = Rec::begin(&mut self.rec, op::CHUNK);
        r.u64(c.start)
            .u64(c.end)
            .u64(c.records.len() as u64)
            .u32(crc)
            .str("zstd")
            .u64(n as u64);
        // the record's length covers the compressed bytes that follow
        let len = (self.rec.len() - 9 + n) as u64;
        self.rec[1..9].copy_from_slice(&len.to_le_bytes());
        self.put_rec()?;
        let compressed = std::mem::take(&mut self.compressed);
        let w = self.put(&compressed[..n]);
        self.compressed = compressed;
        w?;
        let length = self.pos - offset;
        let index_start = self.pos;
        let mut message_indexes = Vec::new();
        for (ch, entries) in c.index.iter().enumerate() {
            if entries.is_empty() {
                continue;
            }
            let ch = ch as u16;
            let mut r = Rec::begin(&mut self.rec, op::MESSAGE_INDEX);
            r.u16(ch).sized(|r| {
                for &(t, o) in entries {
                    r.u64(t).u64(o);
                }
            });
            r.end();
            let (at, _) = self.put_rec()?;
            message_indexes.push((ch, at));
            if self.counts.len() <= ch as usize {
                self.counts.resize(ch as usize + 1, 0);
            }
            self.counts[ch as usize] += entries.len() as u64;
        }
        self.chunks.push(ChunkIndex {
            start: c.start,
            end: c.end,
            offset,
            length,
            message_indexes,
            message_index_length: self.pos - index_start,
            compressed: n as u64,
            uncompressed: c.records.len() as u64,
        });
        // a closed chunk reaches the file now, not when a buffer fills
        self.out.flush()?;
        Ok(())
    }

    fn run(mut self, ops: Receiver<Op>, spare: SyncSender<ChunkBuf>) -> Result<W, LogError> {
        for op in ops {
            match op {
                Op::Schema(id, name, data) => {
                    Self::schema_record(&mut self.rec, id, name, data);
                    self.put_rec()?;
                    self.schemas.push((id, name, data));
                }
                Op::Channel(id, schema, topic, enc) => {
                    Self::channel_record(&mut self.rec, id, schema, &topic, enc);
                    self.put_rec()?;
                    self.channels.push((id, schema, topic, enc));
                }
                Op::Chunk(mut c) => {
                    self.chunk(&c)?;
                    c.clear();
                    let _ = spare.try_send(c);
                }
                Op::Metadata(name, entries) => {
                    let mut r = Rec::begin(&mut self.rec, op::METADATA);
                    r.str(&name)
                        .str_map(entries.iter().map(|(k, v)| (k.as_str(), v.as_str())));
                    r.end();
                    let (at, len) = self.put_rec()?;
                    self.metadata.push((at, len, name));
                    self.out.flush()?;
                }
                Op::Flush => self.out.flush()?,
            }
        }
        // the sender hung up: finish
        self.finish()?;
        Ok(self.out)
    }

    /// Data End, the summary section, its offsets, the footer and the magic.
    fn finish(&mut self) -> Result<(), LogError> {
        let data_crc = std::mem::take(&mut self.crc).finalize();
        let mut r = Rec::begin(&mut self.rec, op::DATA_END);
        r.u32(data_crc);
        r.end();
        self.put_rec()?;
        self.crc = crc32fast::Hasher::new();

        let summary_start = self.pos;
        type Group<W> = fn(&mut FileWriter<W>) -> Result<(), LogError>;
        let sections: [(u8, Group<W>); 5] = [
            (op::SCHEMA, Self::summary_schemas),
            (op::CHANNEL, Self::summary_channels),
            (op::STATISTICS, Self::summary_statistics),
            (op::CHUNK_INDEX, Self::summary_chunk_indexes),
            (op::METADATA_INDEX, Self::summary_metadata_indexes),
        ];
        let mut groups: Vec<(u8, u64, u64)> = Vec::new();
        for (opcode, write) in sections {
            let start = self.pos;
            write(self)?;
            if self.pos > start {
                groups.push((opcode, start, self.pos - start));
            }
        }

        let offsets_start = self.pos;
        for &(opcode, start, length) in &groups {
            let mut r = Rec::begin(&mut self.rec, op::SUMMARY_OFFSET);
            r.u8(opcode).u64(start).u64(length);
            r.end();
            self.put_rec()?;
        }
        // the summary CRC covers the summary and the footer up to itself
        let mut footer = vec![op::FOOTER];
        footer.extend_from_slice(&20u64.to_le_bytes());
        footer.extend_from_slice(&summary_start.to_le_bytes());
        footer.extend_from_slice(&offsets_start.to_le_bytes());
        self.put(&footer)?;
        let summary_crc = std::mem::take(&mut self.crc).finalize();
        self.put(&summary_crc.to_le_bytes())?;
        self.put(&MAGIC)?;
        self.out.flush()?;
        Ok(())
    }

    /// The summary's copy of every schema record.
    fn summary_schemas(&mut self) -> Result<(), LogError> {
        for i in 0..self.schemas.len() {
            let (id, name, data) = self.schemas[i];
            Self::schema_record(&mut self.rec, id, name, data);
            self.put_rec()?;
        }
        Ok(())
    }

    /// The summary's copy of every channel record.
    fn summary_channels(&mut self) -> Result<(), LogError> {
        for i in 0..self.channels.len() {
            let (id, schema, ref topic, enc) = self.channels[i];
            let topic = topic.clone();
            Self::channel_record(&mut self.rec, id, schema, &topic, enc);
            self.put_rec()?;
        }
        Ok(())
    }

    /// The Statistics record: counts and the log-time range of the chunks.
    fn summary_statistics(&mut self) -> Result<(), LogError> {
        let first = self.chunks.iter().map(|c| c.start).min().unwrap_or(0);
        let last = self.chunks.iter().map(|c| c.end).max().unwrap_or(0);
        let counts = std::mem::take(&mut self.counts);
        let mut r = Rec::begin(&mut self.rec, op::STATISTICS);
        r.u64(counts.iter().sum())
            .u16(self.schemas.len() as u16)
            .u32(self.channels.len() as u32)
            .u32(0) // attachments
            .u32(self.metadata.len() as u32)
            .u32(self.chunks.len() as u32)
            .u64(first)
            .u64(last)
            .sized(|r| {
                for (ch, &n) in counts.iter().enumerate() {
                    if n > 0 {
                        r.u16(ch as u16).u64(n);
                    }
                }
            });
        r.end();
        self.put_rec()?;
        Ok(())
    }

    /// One Chunk Index record per chunk written.
    fn summary_chunk_indexes(&mut self) -> Result<(), LogError> {
        let chunks = std::mem::take(&mut self.chunks);
        for c in &chunks {
            let mut r = Rec::begin(&mut self.rec, op::CHUNK_INDEX);
            r.u64(c.start)
                .u64(c.end)
                .u64(c.offset)
                .u64(c.length)
                .sized(|r| {
                    for &(ch, at) in &c.message_indexes {
                        r.u16(ch).u64(at);
                    }
                })
                .u64(c.message_index_length)
                .str("zstd")
                .u64(c.compressed)
                .u64(c.uncompressed);
            r.end();
            self.put_rec()?;
        }
        Ok(())
    }

    /// One Metadata Index record per metadata record.
    fn summary_metadata_indexes(&mut self) -> Result<(), LogError> {
        let metadata = std::mem::take(&mut self.metadata);
        for (at, len, name) in &metadata {
            let mut r = Rec::begin(&mut self.rec, op::METADATA_INDEX);
            r.u64(*at).u64(*len).str(name);
            r.end();
            self.put_rec()?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::topics::SCHEMA_STATE;
    use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
    use std::io::{Cursor, Read};
    use std::time::Duration;

    fn opts(chunk_size: u64) -> WriterOptions {
        WriterOptions {
            library: "bedload test".into(),
            chunk_size,
            chunk_span: u64::MAX,
            compression_level: -3,
        }
    }

    /// Messages as written: channel id, log time, data.
    type Sent = Vec<(u16, u64, Vec<u8>)>;

    /// A log of two data channels (one added halfway) and a scene channel,
    /// over many chunks, with metadata in between.
    fn sample() -> (Vec<u8>, Sent) {
        let mut w = LogWriter::new(Cursor::new(Vec::new()), &opts(4096)).unwrap();
        let state = w.add_channel("/mpt/state", SCHEMA_STATE).unwrap();
        let scene = w.add_channel("/mpt/scene/particles", SCHEMA_SCENE).unwrap();
        assert_eq!(w.add_channel("/mpt/state", SCHEMA_STATE).unwrap(), state);
        let mut other = None;
        let mut sent = Vec::new();
        for k in 0..2000u64 {
            let t = k as f64 * 0.002;
            let data = format!("state {k} {}", "x".repeat((k % 97) as usize)).into_bytes();
            w.write_encoded(state, t, |o| o.extend_from_slice(&data))
                .unwrap();
            sent.push((state.0, time_to_nanos(t), data));
            if k % 5 == 0 {
                let frame = serde_json::json!({"k": k, "pad": "y".repeat(200)});
                w.write_json(scene, t, &frame).unwrap();
                sent.push((
                    scene.0,
                    time_to_nanos(t),
                    serde_json::to_vec(&frame).unwrap(),
                ));
            }
            if k == 1000 {
                w.write_metadata("half", [("k".into(), "1000".into())].into())
                    .unwrap();
                other = Some(
                    w.add_channel("/mpt/bed", crate::log::topics::SCHEMA_BED)
                        .unwrap(),
                );
            }
            if let (Some(ch), 0) = (other, k % 7) {
                w.write_encoded(ch, t, |o| o.push(k as u8)).unwrap();
                sent.push((ch.0, time_to_nanos(t), vec![k as u8]));
            }
        }
        let bytes = w.finish().unwrap().into_inner();
        (bytes, sent)
    }

    #[test]
    fn the_mcap_crate_reads_our_files_with_every_crc_checked() {
        let (bytes, sent) = sample();
        // front to back, every CRC (chunks, data section, summary) checked
        let mut reader = LinearReader::new_with_options(
            LinearReaderOptions::default()
                .with_validate_chunk_crcs(true)
                .with_validate_data_section_crc(true)
                .with_validate_summary_section_crc(true),
        );
        let mut src = Cursor::new(&bytes);
        let mut read = Vec::new();
        let mut opcodes = Vec::new();
        while let Some(event) = reader.next_event() {
            match event.unwrap() {
                LinearReadEvent::ReadRequest(n) => {
                    let got = src.read(reader.insert(n)).unwrap();
                    reader.notify_read(got);
                }
                LinearReadEvent::Record { opcode, data } => {
                    opcodes.push(opcode);
                    if let mcap::records::Record::Message { header, data } =
                        mcap::parse_record(opcode, data).unwrap()
                    {
                        read.push((header.channel_id, header.log_time, data.to_vec()));
                    }
                }
            }
        }
        // file order is call order within each channel (scene frames go
        // into chunks of their own)
        let per_channel = |v: &[(u16, u64, Vec<u8>)], ch: u16| -> Vec<(u64, Vec<u8>)> {
            v.iter()
                .filter(|m| m.0 == ch)
                .map(|m| (m.1, m.2.clone()))
                .collect()
        };
        assert_eq!(read.len(), sent.len());
        for ch in 0..3 {
            assert!(
                per_channel(&read, ch) == per_channel(&sent, ch),
                "channel {ch}"
            );
        }
        assert!(opcodes.contains(&op::DATA_END) && opcodes.contains(&op::FOOTER));

        // the summary: statistics, and every index entry finds its message
        let s = mcap::Summary::read(&bytes).unwrap().expect("summary");
        let stats = s.stats.as_ref().unwrap();
        assert_eq!(stats.message_count, sent.len() as u64);
        assert_eq!((stats.schema_count, stats.channel_count), (3, 3));
        assert_eq!(stats.metadata_count, 1);
        assert_eq!(stats.chunk_count as usize, s.chunk_indexes.len());
        assert!(s.chunk_indexes.len() > 10, "{}", s.chunk_indexes.len());
        assert_eq!(
            stats.message_end_time,
            sent.iter().map(|m| m.1).max().unwrap()
        );
        assert_eq!(s.metadata_indexes.len(), 1);
        let mut indexed = Vec::new();
        for ci in &s.chunk_indexes {
            let idx = s.read_message_indexes(&bytes, ci).unwrap();
            let scene_chunk = idx.keys().any(|c| c.id == 1);
            assert!(
                !scene_chunk || idx.len() == 1,
                "a chunk mixes scene and data"
            );
            for (ch, entries) in idx {
                for e in entries {
                    let m = s.seek_message(&bytes, ci, &e).unwrap();
                    assert_eq!((m.channel.id, m.log_time), (ch.id, e.log_time));
                    indexed.push((ch.id, m.log_time, m.data.to_vec()));
                }
            }
        }
        let mut want = sent.clone();
        want.sort();
        indexed.sort();
        assert!(indexed == want, "the message indexes miss messages");
        // the mcap crate's own message stream agrees
        let n = mcap::MessageStream::new(&bytes).unwrap().count();
        assert_eq!(n, sent.len());
    }

    #[test]
    fn the_same_calls_give_the_same_bytes() {
        assert_eq!(sample().0, sample().0);
    }

    /// Chunk bounds of a log: (start, end) log times of each chunk.
    fn chunk_bounds(bytes: &[u8]) -> Vec<(u64, u64)> {
        let s = mcap::Summary::read(bytes).unwrap().expect("summary");
        s.chunk_indexes
            .iter()
            .map(|c| (c.message_start_time, c.message_end_time))
            .collect()
    }

    /// 100 messages 0.1 s apart, with a pause of `pause` after the 50th.
    fn spanned(span_ns: u64, pause: Duration) -> Vec<u8> {
        let mut o = opts(1 << 30);
        o.chunk_span = span_ns;
        let mut w = LogWriter::new(Cursor::new(Vec::new()), &o).unwrap();
        let ch = w.add_channel("/spt/state", SCHEMA_STATE).unwrap();
        let scene = w.add_channel("/spt/scene/particles", SCHEMA_SCENE).unwrap();
        for k in 0..100u32 {
            let t = f64::from(k) * 0.1;
            w.write_encoded(ch, t, |b| b.extend_from_slice(&k.to_le_bytes()))
                .unwrap();
            if k % 2 == 0 {
                w.write_json(scene, t, &k).unwrap();
            }
            if k == 50 {
                std::thread::sleep(pause);
            }
        }
        w.finish().unwrap().into_inner()
    }

    /// Chunks close on size and on log-time span, never on the
    /// wall clock: a writer paused for longer than the old 1-s wall-clock
    /// interval writes the same bytes, and each chunk (data or scene) spans
    /// less than `chunk_span` of log time.
    #[test]
    fn chunks_close_on_log_time_span_not_on_the_wall_clock() {
        let a = spanned(1_000_000_000, Duration::ZERO);
        let b = spanned(1_000_000_000, Duration::from_millis(1200));
        assert!(a == b, "a pause changed the bytes");
        let bounds = chunk_bounds(&a);
        // 10 s of data and of scene frames, 1 s per chunk
        assert_eq!(bounds.len(), 20, "{bounds:?}");
        for (start, end) in bounds {
            assert_eq!(start % 1_000_000_000, 0, "chunk starts at {start}");
            assert!(end - start < 1_000_000_000, "{start}..{end}");
        }
        // without the span rule (and far from the size limit): one chunk each
        assert_eq!(chunk_bounds(&spanned(u64::MAX, Duration::ZERO)).len(), 2);
    }
}
