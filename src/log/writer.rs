//! The MCAP writer of LOG-FORMAT.md: chunked, zstd-compressed, with summary,
//! statistics and indexes; chunks close on size and at least every
//! `chunk_interval` of wall time, so a killed recorder loses at most that.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::Path;
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions};
use serde::Serialize;

use super::schemas;
use super::topics::{time_to_nanos, JSON, JSONSCHEMA, MSGPACK, SCHEMA_SCENE};

/// What can go wrong writing a log.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// The MCAP layer (usually I/O underneath).
    #[error("writing the MCAP log failed")]
    Mcap(#[from] mcap::McapError),
    /// I/O.
    #[error("writing the log failed")]
    Io(#[from] std::io::Error),
    /// MessagePack encoding.
    #[error("encoding a message as MessagePack failed")]
    Msgpack(#[from] rmp_serde::encode::Error),
    /// JSON encoding.
    #[error("encoding a scene message as JSON failed")]
    Json(#[from] serde_json::Error),
    /// Unknown schema name (a programming error).
    #[error("no schema named {0} in schemas/")]
    UnknownSchema(String),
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
    /// Longest wall time a chunk stays open.
    pub chunk_interval: Duration,
    /// zstd level.
    pub compression_level: i32,
}

/// Messages queued before the writer thread is woken.
const BATCH_MESSAGES: usize = 512;
/// Bytes queued before the writer thread is woken.
const BATCH_BYTES: usize = 256 << 10;
/// Longest a queued message waits for the writer thread.
const BATCH_WAIT: Duration = Duration::from_millis(100);

/// A channel registered in the log.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Channel(u16);

/// Encoded messages in one buffer: the unit handed to the writer thread and
/// handed back empty, so that after the first few no message allocates.
#[derive(Default)]
struct Batch {
    bytes: Vec<u8>,
    /// Header and byte range of each message in `bytes`.
    messages: Vec<(MessageHeader, usize, usize)>,
}

impl Batch {
    fn with_capacity() -> Batch {
        Batch {
            bytes: Vec::with_capacity(BATCH_BYTES + (64 << 10)),
            messages: Vec::with_capacity(BATCH_MESSAGES),
        }
    }

    fn clear(&mut self) {
        self.bytes.clear();
        self.messages.clear();
    }
}

/// Work for the writer thread, in the order the recorder issued it.
enum Op {
    Schema(&'static str, SyncSender<Result<u16, LogError>>),
    Channel(u16, String, &'static str, SyncSender<Result<u16, LogError>>),
    Messages(Batch),
    Metadata(Metadata),
    Flush,
}

/// The log writer. Encoding happens on the caller's thread, straight into a
/// batch buffer; MCAP framing, CRCs, indexes and zstd compression on a
/// writer thread, so that the log overlaps the simulation instead of adding
/// to it. The order of operations, and so every byte of the file, is the
/// caller's.
///
/// Viewer frames (the JSON scene channels) are held back by the writer
/// thread and written in chunks of their own, between data chunks, at most
/// `chunk_size` bytes at a time: a reader of the data skips them without
/// decompressing, a viewer finds them by index.
///
/// Finish it explicitly with [`LogWriter::finish`]. A writer dropped
/// unfinished still writes the summary (the `mcap` writer finishes itself on
/// drop); a process killed outright leaves a file readable up to its last
/// closed chunk.
pub struct LogWriter<W: Write + Seek + Send + 'static> {
    ops: Option<SyncSender<Op>>,
    batch: Batch,
    batch_started: Instant,
    thread: Option<JoinHandle<Result<W, LogError>>>,
    spare: Receiver<Batch>,
    schema_ids: BTreeMap<&'static str, u16>,
    sequences: Vec<u32>,
}

impl LogWriter<BufWriter<File>> {
    /// Create (or truncate) the file at `path`.
    pub fn create(path: &Path, opts: &WriterOptions) -> Result<Self, LogError> {
        let file = File::create(path)?;
        LogWriter::new(BufWriter::with_capacity(1 << 20, file), opts)
    }
}

/// Viewer frames held back by the writer thread so that they go into chunks
/// of their own.
#[derive(Default)]
struct SceneHold {
    /// By channel id: a JSON (scene) channel.
    channels: Vec<bool>,
    held: Batch,
}

impl SceneHold {
    fn is_scene(&self, channel: u16) -> bool {
        self.channels
            .get(channel as usize)
            .copied()
            .unwrap_or(false)
    }

    fn hold(&mut self, header: MessageHeader, data: &[u8]) {
        let start = self.held.bytes.len();
        self.held.bytes.extend_from_slice(data);
        self.held
            .messages
            .push((header, start, self.held.bytes.len()));
    }

    /// Close the open (data) chunk, write the held frames, close their chunk.
    fn write_out<W: Write + Seek>(&mut self, mcap: &mut mcap::Writer<W>) -> Result<(), LogError> {
        if self.held.messages.is_empty() {
            return Ok(());
        }
        mcap.flush()?;
        for (header, a, b) in &self.held.messages {
            mcap.write_to_known_channel(header, &self.held.bytes[*a..*b])?;
        }
        self.held.clear();
        mcap.flush()?;
        Ok(())
    }
}

/// The writer thread: owns the `mcap` writer, closes chunks on wall time.
fn writer_thread<W: Write + Seek>(
    mut mcap: mcap::Writer<W>,
    ops: Receiver<Op>,
    spare: SyncSender<Batch>,
    chunk_interval: Duration,
    chunk_size: u64,
) -> Result<W, LogError> {
    let mut chunk_opened = Instant::now();
    let mut scene = SceneHold::default();
    for op in ops {
        match op {
            Op::Schema(name, reply) => {
                let r = match schemas::by_name(name) {
                    Some(data) => mcap
                        .add_schema(name, JSONSCHEMA, data)
                        .map_err(LogError::from),
                    None => Err(LogError::UnknownSchema(name.into())),
                };
                let failed = r.is_err();
                let _ = reply.send(r);
                if failed {
                    return Err(LogError::UnknownSchema(name.into()));
                }
            }
            Op::Channel(schema_id, topic, encoding, reply) => {
                let r = mcap.add_channel(schema_id, &topic, encoding, &BTreeMap::new());
                if let Ok(id) = r {
                    if scene.channels.len() <= id as usize {
                        scene.channels.resize(id as usize + 1, false);
                    }
                    scene.channels[id as usize] = encoding == JSON;
                }
                let failed = r.is_err();
                let _ = reply.send(r.map_err(LogError::from));
                if failed {
                    return Err(LogError::Closed);
                }
            }
            Op::Messages(mut batch) => {
                for (header, a, b) in &batch.messages {
                    let data = &batch.bytes[*a..*b];
                    if scene.is_scene(header.channel_id) {
                        scene.hold(*header, data);
                        if scene.held.bytes.len() as u64 >= chunk_size {
                            scene.write_out(&mut mcap)?;
                        }
                    } else {
                        mcap.write_to_known_channel(header, data)?;
                    }
                }
                batch.clear();
                let _ = spare.try_send(batch);
                if chunk_opened.elapsed() >= chunk_interval {
                    scene.write_out(&mut mcap)?;
                    mcap.flush()?;
                    chunk_opened = Instant::now();
                }
            }
            Op::Metadata(m) => {
                scene.write_out(&mut mcap)?;
                mcap.write_metadata(&m)?;
                mcap.flush()?;
                chunk_opened = Instant::now();
            }
            Op::Flush => {
                scene.write_out(&mut mcap)?;
                mcap.flush()?;
                chunk_opened = Instant::now();
            }
        }
    }
    // the sender hung up: finish
    scene.write_out(&mut mcap)?;
    mcap.finish()?;
    let mut w = mcap.into_inner();
    w.flush()?;
    Ok(w)
}

impl<W: Write + Seek + Send + 'static> LogWriter<W> {
    /// A writer over any seekable sink.
    pub fn new(sink: W, opts: &WriterOptions) -> Result<Self, LogError> {
        let mcap = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            // the mcap crate takes a u32 and hands it to zstd as an i32, so
            // zstd's negative (fast) levels pass through as their two's
            // complement
            .compression_level(opts.compression_level as u32)
            // single-threaded zstd: the same bytes on every machine
            .compression_threads(0)
            .chunk_size(Some(opts.chunk_size))
            .library(opts.library.clone())
            .profile("")
            .create(sink)?;
        let (ops, ops_rx) = sync_channel(16);
        let (spare_tx, spare) = sync_channel(16);
        let (interval, chunk_size) = (opts.chunk_interval, opts.chunk_size);
        let thread = std::thread::Builder::new()
            .name("bedload-log".into())
            .spawn(move || writer_thread(mcap, ops_rx, spare_tx, interval, chunk_size))?;
        Ok(LogWriter {
            ops: Some(ops),
            batch: Batch::with_capacity(),
            batch_started: Instant::now(),
            thread: Some(thread),
            spare,
            schema_ids: BTreeMap::new(),
            sequences: Vec::new(),
        })
    }

    /// Send an operation other than a message: the queued messages first,
    /// so that the order is the caller's.
    fn send(&mut self, op: Op) -> Result<(), LogError> {
        self.send_batch()?;
        self.send_op(op)
    }

    fn send_op(&mut self, op: Op) -> Result<(), LogError> {
        let sent = self.ops.as_ref().is_some_and(|s| s.send(op).is_ok());
        if sent {
            Ok(())
        } else {
            Err(self.stop())
        }
    }

    /// Hand the queued messages to the writer thread.
    fn send_batch(&mut self) -> Result<(), LogError> {
        if self.batch.messages.is_empty() {
            return Ok(());
        }
        let next = self
            .spare
            .try_recv()
            .unwrap_or_else(|_| Batch::with_capacity());
        let batch = std::mem::replace(&mut self.batch, next);
        self.send_op(Op::Messages(batch))
    }

    /// Join a writer thread that stopped early and return why.
    fn stop(&mut self) -> LogError {
        self.ops = None;
        match self.thread.take().map(JoinHandle::join) {
            Some(Ok(Err(e))) => e,
            Some(Err(_)) => LogError::Closed,
            _ => LogError::Closed,
        }
    }

    fn request(
        &mut self,
        make: impl FnOnce(SyncSender<Result<u16, LogError>>) -> Op,
    ) -> Result<u16, LogError> {
        let (tx, rx) = sync_channel(1);
        self.send(make(tx))?;
        match rx.recv() {
            Ok(r) => r,
            Err(_) => Err(self.stop()),
        }
    }

    fn schema(&mut self, name: &'static str) -> Result<u16, LogError> {
        if let Some(&id) = self.schema_ids.get(name) {
            return Ok(id);
        }
        let id = self.request(|tx| Op::Schema(name, tx))?;
        self.schema_ids.insert(name, id);
        Ok(id)
    }

    /// Register a channel whose messages follow the named schema of `schemas/`
    /// (`foxglove.SceneUpdate` channels are JSON, the others MessagePack).
    pub fn add_channel(&mut self, topic: &str, schema: &'static str) -> Result<Channel, LogError> {
        let schema_id = self.schema(schema)?;
        let encoding = if schema == SCHEMA_SCENE {
            JSON
        } else {
            MSGPACK
        };
        let topic = topic.to_string();
        let id = self.request(|tx| Op::Channel(schema_id, topic, encoding, tx))?;
        if self.sequences.len() <= id as usize {
            self.sequences.resize(id as usize + 1, 0);
        }
        Ok(Channel(id))
    }

    /// Queue the message just encoded at `self.batch.bytes[start..]`; on an
    /// encoding error drop its partial bytes instead.
    fn queue<E>(
        &mut self,
        ch: Channel,
        t: f64,
        start: usize,
        encoded: Result<(), E>,
    ) -> Result<(), LogError>
    where
        LogError: From<E>,
    {
        if let Err(e) = encoded {
            self.batch.bytes.truncate(start);
            return Err(e.into());
        }
        let seq = &mut self.sequences[ch.0 as usize];
        *seq = seq.wrapping_add(1);
        let time = time_to_nanos(t);
        let header = MessageHeader {
            channel_id: ch.0,
            sequence: *seq,
            log_time: time,
            publish_time: time,
        };
        let n = self.batch.messages.len();
        if n == 0 {
            self.batch_started = Instant::now();
        }
        let end = self.batch.bytes.len();
        self.batch.messages.push((header, start, end));
        if n + 1 >= BATCH_MESSAGES
            || end >= BATCH_BYTES
            || self.batch_started.elapsed() >= BATCH_WAIT
        {
            self.send_batch()?;
        }
        Ok(())
    }

    /// Write a message as a MessagePack map at simulated time `t` (s).
    pub fn write_msgpack<T: Serialize>(
        &mut self,
        ch: Channel,
        t: f64,
        msg: &T,
    ) -> Result<(), LogError> {
        let start = self.batch.bytes.len();
        let r = rmp_serde::encode::write_named(&mut self.batch.bytes, msg);
        self.queue(ch, t, start, r)
    }

    /// Write a message as JSON at simulated time `t` (s).
    pub fn write_json<T: Serialize>(
        &mut self,
        ch: Channel,
        t: f64,
        msg: &T,
    ) -> Result<(), LogError> {
        let start = self.batch.bytes.len();
        let r = serde_json::to_writer(&mut self.batch.bytes, msg);
        self.queue(ch, t, start, r)
    }

    /// Write a message that `encode` appends, already encoded for its
    /// channel, at simulated time `t` (s).
    pub fn write_encoded(
        &mut self,
        ch: Channel,
        t: f64,
        encode: impl FnOnce(&mut Vec<u8>),
    ) -> Result<(), LogError> {
        let start = self.batch.bytes.len();
        encode(&mut self.batch.bytes);
        self.queue(ch, t, start, Ok::<(), LogError>(()))
    }

    /// Write a metadata record (closes the current chunk).
    pub fn write_metadata(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), LogError> {
        self.send(Op::Metadata(Metadata {
            name: name.to_string(),
            metadata: entries,
        }))
    }

    /// Close the current chunk and push it to the file.
    pub fn flush(&mut self) -> Result<(), LogError> {
        self.send(Op::Flush)
    }

    /// Write the summary, statistics and indexes and the footer, and flush.
    pub fn finish(mut self) -> Result<W, LogError> {
        self.send_batch()?;
        self.ops = None; // hang up: the thread finishes the file
        match self.thread.take().map(JoinHandle::join) {
            Some(Ok(r)) => r,
            _ => Err(LogError::Closed),
        }
    }
}

impl<W: Write + Seek + Send + 'static> Drop for LogWriter<W> {
    fn drop(&mut self) {
        let _ = self.send_batch();
        self.ops = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
