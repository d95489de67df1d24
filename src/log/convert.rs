//! `bedload convert`: transcode a recorded log without rerunning it.
//!
//! The input is read front to back by [`LogReader`] (every chunk CRC
//! checked); each kept data message is decoded by its channel's encoding
//! into its message type and written again through [`LogWriter`] in the
//! chosen encoding, so the output has the writer's chunks, message and chunk
//! indexes, statistics, summary and CRCs. Scene messages (JSON either way)
//! are copied as they are. Log times, metadata records and their order are
//! kept; a `bedload.convert` record names the source and the options.
//!
//! Filters: one stage (its channels and metadata only, so the viewer's time
//! axis is that stage's), a range of log time, a list of topics, no scene
//! channels. The bed scene, written once at t = 0, is kept at the start of
//! the range so that a viewer still draws the bed; its note is rewritten for
//! the output (the data encoding, and the other stage dropped with `stage`).
//!
//! A damaged or truncated input is an error (run `bedload repair` first); the
//! output is written to a temporary file beside it and renamed into place
//! only when complete.

use std::collections::BTreeMap;
use std::path::Path;

use super::encoding::{Encode, Encoding};
use super::messages::{BedCollision, FlowProfile, ParticleCollision, Pickup, State};
use super::reader::{Item, LogReader, ReadError};
use super::scene::renote_bed_scene;
use super::schemas;
use super::topics::{
    Stage, TopicKind, META_END, META_RUN, META_STAGE_PREFIX, SCHEMA_BED, SCHEMA_COLLISION,
    SCHEMA_FLOW, SCHEMA_PICKUP, SCHEMA_SCENE, SCHEMA_STATE,
};
use super::writer::{Channel, LogError, LogWriter, WriterOptions};
use crate::output::{Output, OutputError};

/// Metadata record written by `convert`: its source and options.
pub const META_CONVERT: &str = "bedload.convert";

/// What to keep and how to write it.
#[derive(Debug, Clone)]
pub struct ConvertOptions {
    /// Encoding of the output's data channels.
    pub encoding: Encoding,
    /// Keep only this stage's channels and metadata.
    pub stage: Option<Stage>,
    /// Keep messages from this log time on, s.
    pub from: Option<f64>,
    /// Keep messages up to this log time, s (inclusive).
    pub to: Option<f64>,
    /// Keep only these topics (after the other filters).
    pub topics: Option<Vec<String>>,
    /// Keep the scene (viewer) channels.
    pub scene: bool,
    /// Keep every `every`-th message of each state channel, of each
    /// grains' scene channel and of its plotted values (1: all); events,
    /// flow profiles and the other
    /// scene channels are kept whole.
    pub every: u64,
    /// Overwrite an existing output.
    pub force: bool,
    /// The output writer's options.
    pub writer: WriterOptions,
}

/// What a conversion wrote.
#[derive(Debug, Clone, Default)]
pub struct ConvertReport {
    /// Messages read.
    pub messages_in: u64,
    /// Messages written, per topic.
    pub topics: BTreeMap<String, u64>,
    /// Metadata records written (including `bedload.convert`).
    pub metadata: u64,
    /// Output length, bytes.
    pub output_len: u64,
    /// Latest log time read, ns.
    pub last_log_time: u64,
    /// The walk stopped after the first part of the input (an estimate's
    /// sample).
    pub sampled: bool,
}

impl ConvertReport {
    /// Messages written.
    pub fn messages_out(&self) -> u64 {
        self.topics.values().sum()
    }
}

/// Why a conversion failed.
#[derive(Debug, thiserror::Error)]
pub enum ConvertError {
    /// Bad options.
    #[error("{0}")]
    Options(String),
    /// The input cannot be read or is damaged.
    #[error("{path}: {source}")]
    Input {
        /// The input.
        path: String,
        /// What is wrong, and where.
        source: ReadError,
    },
    /// The input ends early (a killed recorder).
    #[error("{path} is truncated ({what}): run `bedload repair` on it first, then convert the repaired log")]
    Truncated {
        /// The input.
        path: String,
        /// Where it ends.
        what: String,
    },
    /// A message that does not decode as its schema and encoding (the
    /// input, topic, log time, encoding, schema and the decoder's complaint).
    #[error("{0}")]
    Decode(String),
    /// A channel whose schema or encoding this version does not know.
    #[error("{path}: channel {topic} has schema `{schema}` in encoding `{encoding}`, which this version cannot convert")]
    Unsupported {
        /// The input.
        path: String,
        /// Topic.
        topic: String,
        /// Schema name.
        schema: String,
        /// Encoding.
        encoding: String,
    },
    /// Writing the output failed.
    #[error("writing {path} failed: {source}")]
    Output {
        /// The output.
        path: String,
        /// What failed.
        source: LogError,
    },
    /// The output file could not be created or put in place (another
    /// process writes it, an OS error).
    #[error(transparent)]
    Place(OutputError),
}

/// The kept range of log time, ns (inclusive).
fn range_ns(o: &ConvertOptions) -> Result<(u64, u64), ConvertError> {
    if o.every == 0 {
        return Err(ConvertError::Options(
            "--every 0: expected a whole number ≥ 1 (1 keeps every state message)".into(),
        ));
    }
    let ns = |name: &str, t: Option<f64>, default: u64| match t {
        None => Ok(default),
        Some(t) if t.is_finite() && t >= 0.0 => Ok(super::topics::time_to_nanos(t)),
        Some(t) => Err(ConvertError::Options(format!(
            "--{name} {t}: expected a log time ≥ 0, s"
        ))),
    };
    let (from, to) = (ns("from", o.from, 0)?, ns("to", o.to, u64::MAX)?);
    if from > to {
        return Err(ConvertError::Options(format!(
            "--from {} s is after --to {} s: nothing to keep",
            from as f64 * 1e-9,
            to as f64 * 1e-9
        )));
    }
    Ok((from, to))
}

/// Whether a metadata record belongs to the kept stage; `bedload.end` loses
/// the other stage's keys.
fn keep_metadata(
    name: &str,
    map: &mut BTreeMap<String, String>,
    stage: Option<Stage>,
    enc: Encoding,
) -> bool {
    if name == META_RUN {
        retag_run(map, enc);
    }
    let Some(keep) = stage else {
        return true;
    };
    if let Some(s) = name.strip_prefix(META_STAGE_PREFIX) {
        return Stage::from_name(s) == Some(keep);
    }
    if name == META_END {
        map.retain(|k, _| match k.split_once('.') {
            Some((s, _)) => Stage::from_name(s).is_none_or(|s| s == keep),
            None => true,
        });
    }
    true
}

/// `bedload.run` of the output: the data encoding it now has, in the
/// `encoding` key and in the config's `log.encoding`.
fn retag_run(map: &mut BTreeMap<String, String>, enc: Encoding) {
    map.insert("encoding".into(), enc.name().into());
    let Some(cfg) = map.get("config") else {
        return;
    };
    if let Ok(mut v) = serde_json::from_str::<serde_json::Value>(cfg) {
        if let Some(log) = v.get_mut("log").and_then(|l| l.as_object_mut()) {
            log.insert("encoding".into(), enc.name().into());
            map.insert("config".into(), v.to_string());
        }
    }
}

/// `bedload.convert`: the source and the options.
/// `log.scene_every` of a `bedload.run` record's config: the steps between
/// scene frames.
fn run_scene_every(run: &BTreeMap<String, String>) -> Option<u64> {
    let config: serde_json::Value = serde_json::from_str(run.get("config")?).ok()?;
    config["log"]["scene_every"].as_u64().filter(|&f| f > 0)
}

/// The stride of the plotted values (`/STAGE/scene/plots`, one with each
/// scene frame) under `--every K`: the one that keeps them about as dense
/// as the kept states (every `K`-th), not as the kept frames, which are
/// `scene_every` times sparser again and would plot hops as scattered
/// points. `input_every` is the stride of an earlier conversion of the
/// input (its plotted values then lie `scene_every·max(1, input_every /
/// scene_every)` steps apart, its states `input_every`). Without the run's
/// record the values go with the frames.
fn plots_stride(every: u64, input_every: u64, scene_every: Option<u64>) -> u64 {
    let Some(f) = scene_every else {
        return every;
    };
    let plots_apart = f * (input_every / f).max(1);
    (every * input_every / plots_apart).max(1)
}

fn convert_metadata(input: &Path, len: u64, o: &ConvertOptions) -> BTreeMap<String, String> {
    let opt = |t: Option<f64>| t.map(|t| t.to_string()).unwrap_or_default();
    BTreeMap::from([
        ("source".into(), input.display().to_string()),
        ("source_bytes".into(), len.to_string()),
        ("software".into(), crate::software()),
        ("encoding".into(), o.encoding.name().into()),
        (
            "stage".into(),
            o.stage.map(|s| s.name()).unwrap_or("all").into(),
        ),
        ("from".into(), opt(o.from)),
        ("to".into(), opt(o.to)),
        (
            "topics".into(),
            o.topics.as_ref().map(|t| t.join(",")).unwrap_or_default(),
        ),
        ("scene".into(), o.scene.to_string()),
        ("every".into(), o.every.to_string()),
    ])
}

/// A data message decoded from its channel's encoding.
fn decode<T: serde::de::DeserializeOwned>(enc: Encoding, data: &[u8]) -> Result<T, String> {
    match enc {
        Encoding::Msgpack => rmp_serde::from_slice(data).map_err(|e| e.to_string()),
        Encoding::Json => serde_json::from_slice(data).map_err(|e| e.to_string()),
    }
}

/// Re-encode one data message of schema `schema` (None: the message
/// could not be decoded, with why).
fn transcode<W: std::io::Write + Send + 'static>(
    log: &mut LogWriter<W>,
    ch: Channel,
    schema: &str,
    enc: Encoding,
    log_time: u64,
    data: &[u8],
) -> Result<Result<(), String>, LogError> {
    fn put<T, W>(
        log: &mut LogWriter<W>,
        ch: Channel,
        t: u64,
        m: Result<T, String>,
    ) -> Result<Result<(), String>, LogError>
    where
        T: Encode,
        W: std::io::Write + Send + 'static,
    {
        match m {
            Ok(m) => log.write_at(ch, t, &m).map(Ok),
            Err(e) => Ok(Err(e)),
        }
    }
    match schema {
        SCHEMA_STATE => put(log, ch, log_time, decode::<State>(enc, data)),
        SCHEMA_BED => put(log, ch, log_time, decode::<BedCollision>(enc, data)),
        SCHEMA_PICKUP => put(log, ch, log_time, decode::<Pickup>(enc, data)),
        SCHEMA_COLLISION => put(log, ch, log_time, decode::<ParticleCollision>(enc, data)),
        SCHEMA_FLOW => put(log, ch, log_time, decode::<FlowProfile>(enc, data)),
        _ => Ok(Err(format!("no message type for schema {schema}"))),
    }
}

/// Converts `input` into `output` (see the module documentation).
pub fn convert(
    input: &Path,
    output: &Path,
    o: &ConvertOptions,
) -> Result<ConvertReport, ConvertError> {
    let (from, to) = range_ns(o)?;
    crate::output::check_target(output, o.force, &[input]).map_err(ConvertError::Place)?;
    let path = input.display().to_string();
    let in_err = |source| ConvertError::Input {
        path: path.clone(),
        source,
    };
    let mut reader = LogReader::open(input).map_err(in_err)?;
    reader.skip_scene_chunks(!o.scene);
    let out_err = |source| ConvertError::Output {
        path: output.display().to_string(),
        source,
    };
    let out = Output::create_from(output, o.force, &[input]).map_err(ConvertError::Place)?;
    let file = out.writer().map_err(ConvertError::Place)?;
    // (a failure drops `out`, which removes the partial output)
    let mut log = LogWriter::new(std::io::BufWriter::with_capacity(1 << 20, file), &o.writer)
        .map_err(out_err)?;
    log.set_data_encoding(o.encoding);
    let len = reader.file_len();
    let rep = copy(
        &mut reader,
        &mut log,
        o,
        (from, to),
        &path,
        || convert_metadata(input, len, o),
        None,
    )?;
    if let Some(t) = reader.truncation() {
        return Err(ConvertError::Truncated {
            path: path.clone(),
            what: t.describe(),
        });
    }
    let known: Vec<&str> = reader.channels().iter().map(|c| c.topic.as_str()).collect();
    for t in o.topics.iter().flatten() {
        if !known.contains(&t.as_str()) {
            return Err(ConvertError::Options(format!(
                "--topics: {path} has no topic {t} (its topics: {})",
                known.join(", ")
            )));
        }
    }
    let f = log.finish().map_err(out_err)?;
    let f = f
        .into_inner()
        .map_err(|e| out_err(LogError::Io(e.into_error())))?;
    let output_len = f.metadata().map_err(|e| out_err(e.into()))?.len();
    drop(f);
    out.commit().map_err(ConvertError::Place)?;
    Ok(ConvertReport { output_len, ..rep })
}

/// Where a sampling walk stops: after this many compressed input bytes.
#[derive(Debug, Clone, Copy)]
struct Sample {
    input_bytes: u64,
}

/// Output size above which `convert` advises `--every` or `--to`, bytes:
/// Lichtblick and Foxglove load a whole file into memory before playing, and
/// a browser tab holds about this much JSON before it becomes unusable.
pub const SIZE_BOUND: u64 = 1_000_000_000;

/// Compressed input converted for a [`SizeEstimate`] of a larger log, bytes.
const SAMPLE_INPUT: u64 = 8 << 20;

/// How large the output of a conversion will be, found before converting:
/// a log of up to 8 MiB (`SAMPLE_INPUT`) of compressed bytes is converted into a
/// byte counter (exact); of a larger one, its first 8 MiB
/// are, and the output's bytes per input byte of that sample are scaled to
/// the input's chunks that hold kept channels in the kept range (by the
/// summary's chunk index; without one, by the stage durations of the log's
/// metadata). The sample is the log's first part (the SPT stage's frames
/// before the MPT stage's): within about a factor of two.
#[derive(Debug, Clone, PartialEq)]
pub struct SizeEstimate {
    /// Output length, bytes.
    pub bytes: u64,
    /// The whole input was converted: `bytes` is the output's length.
    pub exact: bool,
    /// Log time converted in the sample, s.
    pub sampled_s: f64,
    /// Log time kept, s.
    pub kept_s: f64,
}

impl SizeEstimate {
    /// Above [`SIZE_BOUND`]: which `--every` or `--to` brings the output to
    /// about 0.9 of it (thinning shrinks the state and grain frames, nearly
    /// all of a large log).
    pub fn advice(&self, o: &ConvertOptions) -> Option<String> {
        if self.bytes <= SIZE_BOUND {
            return None;
        }
        let target = 0.9 * SIZE_BOUND as f64;
        let factor = self.bytes as f64 / target;
        let every = (factor.ceil() as u64).max(2) * o.every.max(1);
        let from = o.from.unwrap_or(0.0);
        let to = from + self.kept_s / factor;
        Some(format!(
            "the output would be above {:.0} GB, more than Lichtblick and Foxglove load comfortably: \
             add `--every {every}` (every {every}th state and grain frame, about {:.2} GB) \
             or `--to {}` (the first {} s, about {:.2} GB)",
            SIZE_BOUND as f64 / 1e9,
            self.bytes as f64 * o.every.max(1) as f64 / every as f64 / 1e9,
            round_sig(to, 3),
            round_sig(to - from, 3),
            target / 1e9,
        ))
    }
}

/// `x` to `n` significant digits, for printing.
fn round_sig(x: f64, n: i32) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let scale = 10f64.powi(n - 1 - x.abs().log10().floor() as i32);
    (x * scale).round() / scale
}

/// A byte counter as the estimate's output.
struct Counting(u64);

impl std::io::Write for Counting {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.0 += b.len() as u64;
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// The log time the input ends at, s: the longest stage's configured
/// duration (of the kept stage with `stage`), from its metadata.
fn planned_end(input: &Path, stage: Option<Stage>) -> Option<f64> {
    let meta = super::summary::finished_metadata(input).ok()??;
    meta.iter()
        .filter_map(|(name, m)| {
            let s = Stage::from_name(name.strip_prefix(META_STAGE_PREFIX)?)?;
            stage.is_none_or(|k| k == s).then_some(())?;
            m.get("duration")?.parse::<f64>().ok()
        })
        .filter(|t| t.is_finite() && *t > 0.0)
        .reduce(f64::max)
}

/// The compressed input bytes of the kept channels in the kept range (the
/// summary's chunk indexes: chunks holding a kept channel, by the share of
/// their time span in the range) and the kept span of log time, s; `None`
/// without a summary.
fn kept_input(input: &Path, o: &ConvertOptions, (from, to): (u64, u64)) -> Option<(f64, f64)> {
    use std::io::{Read, Seek, SeekFrom};
    let mut f = std::fs::File::open(input).ok()?;
    let len = f.metadata().ok()?.len();
    // footer: opcode, length, summary start, summary offset start, CRC; magic
    const TAIL: u64 = 1 + 8 + 8 + 8 + 4 + 8;
    if len < TAIL + 8 {
        return None;
    }
    f.seek(SeekFrom::Start(len - TAIL)).ok()?;
    let mut tail = [0u8; TAIL as usize];
    f.read_exact(&mut tail).ok()?;
    let start = u64::from_le_bytes(tail[9..17].try_into().ok()?);
    if tail[0] != 0x02 || start == 0 || start >= len - TAIL {
        return None;
    }
    let mut summary = vec![0u8; (len - TAIL - start) as usize];
    f.seek(SeekFrom::Start(start)).ok()?;
    f.read_exact(&mut summary).ok()?;
    let mut kept_ids = std::collections::BTreeSet::new();
    let mut chunks = Vec::new();
    for rec in mcap::read::LinearReader::sans_magic(&summary) {
        match rec.ok()? {
            mcap::records::Record::Channel(c) => {
                let (stage, kind) = super::topics::classify(&c.topic);
                let keep = (o.scene || kind != TopicKind::Scene)
                    && o.stage.is_none_or(|s| stage == Some(s))
                    && o.topics.as_ref().is_none_or(|t| t.contains(&c.topic));
                if keep {
                    kept_ids.insert(c.id);
                }
            }
            mcap::records::Record::ChunkIndex(c) => chunks.push(c),
            _ => {}
        }
    }
    let (mut bytes, mut first, mut last) = (0.0, u64::MAX, 0);
    for c in &chunks {
        if !c
            .message_index_offsets
            .keys()
            .any(|id| kept_ids.contains(id))
        {
            continue;
        }
        let (a, b) = (c.message_start_time, c.message_end_time);
        let (lo, hi) = (a.max(from), b.min(to));
        if lo > hi {
            continue;
        }
        let share = if b > a {
            (hi - lo) as f64 / (b - a) as f64
        } else {
            1.0
        };
        bytes += share * c.compressed_size as f64;
        (first, last) = (first.min(lo), last.max(hi));
    }
    let kept_s = if last >= first {
        (last - first) as f64 * 1e-9
    } else {
        0.0
    };
    Some((bytes, kept_s))
}

/// Estimates the output of `convert(input, _, o)` (see [`SizeEstimate`]).
pub fn estimate(input: &Path, o: &ConvertOptions) -> Result<SizeEstimate, ConvertError> {
    estimate_from(input, o, SAMPLE_INPUT)
}

/// [`estimate`] from a sample of `sample_bytes` compressed input bytes.
#[doc(hidden)]
pub fn estimate_from(
    input: &Path,
    o: &ConvertOptions,
    sample_bytes: u64,
) -> Result<SizeEstimate, ConvertError> {
    let (from, to) = range_ns(o)?;
    let path = input.display().to_string();
    let run = |range: (u64, u64), sample: Option<Sample>| {
        let mut reader = LogReader::open(input).map_err(|source| ConvertError::Input {
            path: path.clone(),
            source,
        })?;
        reader.skip_scene_chunks(!o.scene);
        let out_err = |source| ConvertError::Output {
            path: "the estimate".into(),
            source,
        };
        let mut log = LogWriter::new(Counting(0), &o.writer).map_err(out_err)?;
        log.set_data_encoding(o.encoding);
        let len = reader.file_len();
        let rep = copy(
            &mut reader,
            &mut log,
            o,
            range,
            &path,
            || convert_metadata(input, len, o),
            sample,
        )?;
        let bytes = log.finish().map_err(out_err)?.0;
        let consumed = reader.chunk_totals().compressed_bytes;
        Ok::<_, ConvertError>((rep, bytes, consumed, len))
    };
    // the first part at the full range: output bytes per second of log time
    let (rep, bytes, consumed, len) = run(
        (0, u64::MAX),
        Some(Sample {
            input_bytes: sample_bytes,
        }),
    )?;
    let secs = |ns: u64| ns as f64 * 1e-9;
    let sampled_s = secs(rep.last_log_time);
    if !rep.sampled {
        let end = sampled_s;
        let kept_s = (secs(to).min(end) - secs(from)).max(0.0);
        let bytes = if (from, to) == (0, u64::MAX) {
            bytes
        } else {
            run((from, to), None)?.1
        };
        return Ok(SizeEstimate {
            bytes,
            exact: true,
            sampled_s,
            kept_s,
        });
    }
    // the output's bytes per compressed input byte of the sample, times the
    // input's chunks that hold kept channels in the kept range
    let ratio = bytes as f64 / consumed.max(1) as f64;
    let (kept_in, kept_s) = match kept_input(input, o, (from, to)) {
        Some(k) => k,
        None => {
            let end = planned_end(input, o.stage).unwrap_or(sampled_s);
            let kept_s = (secs(to).min(end) - secs(from)).max(0.0);
            (len as f64 * kept_s / end.max(1e-9), kept_s)
        }
    };
    let total = ratio * kept_in;
    Ok(SizeEstimate {
        bytes: total as u64,
        exact: false,
        sampled_s,
        kept_s,
    })
}

/// The walk: every kept metadata record and message, in file order; with a
/// `sample`, only the first part of the input.
fn copy<W: std::io::Write + Send + 'static>(
    reader: &mut LogReader,
    log: &mut LogWriter<W>,
    o: &ConvertOptions,
    (from, to): (u64, u64),
    path: &str,
    convert_meta: impl Fn() -> BTreeMap<String, String>,
    sample: Option<Sample>,
) -> Result<ConvertReport, ConvertError> {
    let out_err = |source| ConvertError::Output {
        path: "the output".into(),
        source,
    };
    let mut rep = ConvertReport::default();
    // by input channel id: the output channel, or None when dropped
    let mut channels: BTreeMap<u16, Option<(Channel, Encoding)>> = BTreeMap::new();
    // by input channel id, for `every`: in-range messages seen, and the
    // grains deleted in the grain frames left out since the last kept one
    let mut seen: BTreeMap<u16, u64> = BTreeMap::new();
    let mut gone: BTreeMap<u16, Vec<serde_json::Value>> = BTreeMap::new();
    // for the plotted values' stride: the run's steps per scene frame and
    // the stride an earlier conversion thinned the input by
    let (mut scene_every, mut input_every) = (None, 1u64);
    loop {
        if let Some(s) = sample {
            if reader.chunk_totals().compressed_bytes >= s.input_bytes {
                rep.sampled = true;
                break;
            }
        }
        let Some(item) = reader.next_item().map_err(|source| ConvertError::Input {
            path: path.to_string(),
            source,
        })?
        else {
            break;
        };
        match item {
            Item::Metadata(mut m) => {
                if m.name == META_RUN {
                    scene_every = run_scene_every(&m.map);
                } else if m.name == META_CONVERT {
                    input_every = m.map.get("every").and_then(|e| e.parse().ok()).unwrap_or(1);
                }
                if keep_metadata(&m.name, &mut m.map, o.stage, o.encoding) {
                    let run = m.name == META_RUN;
                    log.write_metadata(&m.name, m.map).map_err(out_err)?;
                    rep.metadata += 1;
                    if run {
                        log.write_metadata(META_CONVERT, convert_meta())
                            .map_err(out_err)?;
                        rep.metadata += 1;
                    }
                }
            }
            Item::Message(msg) => {
                rep.messages_in += 1;
                rep.last_log_time = rep.last_log_time.max(msg.log_time);
                let c = msg.channel;
                let scene = c.kind == TopicKind::Scene;
                let bed_scene = scene && c.topic.ends_with("/scene/bed");
                let in_range = (from..=to).contains(&msg.log_time);
                if !(in_range || bed_scene && msg.log_time <= to) {
                    continue;
                }
                let out = match channels.get(&c.id) {
                    Some(&out) => out,
                    None => {
                        let keep = (o.scene || !scene)
                            && o.stage.is_none_or(|s| c.stage == Some(s))
                            && o.topics.as_ref().is_none_or(|t| t.contains(&c.topic));
                        let out = if keep {
                            Some(open_channel(log, c, path)?)
                        } else {
                            None
                        };
                        channels.insert(c.id, out);
                        out
                    }
                };
                let Some((ch, enc)) = out else {
                    continue;
                };
                let grains = scene
                    && c.stage
                        .is_some_and(|s| c.topic == s.scene_particles_topic());
                let plots = scene && c.stage.is_some_and(|s| c.topic == s.scene_plots_topic());
                if o.every > 1 && (grains || plots || c.schema_name == SCHEMA_STATE) {
                    let stride = if plots {
                        plots_stride(o.every, input_every, scene_every)
                    } else {
                        o.every
                    };
                    let k = seen.entry(c.id).or_default();
                    *k += 1;
                    if (*k - 1) % stride != 0 {
                        if grains {
                            gone.entry(c.id).or_default().extend(deletions(msg.data));
                        }
                        continue;
                    }
                }
                let log_time = msg.log_time.max(from);
                if scene {
                    // the bed scene's note names the data encoding and the stages;
                    // a kept grain frame deletes the grains gone in the frames left out
                    let rewritten = if bed_scene {
                        renote_bed_scene(msg.data, o.encoding.name(), o.stage.is_some(), o.every)
                    } else {
                        gone.remove(&c.id)
                            .filter(|g| !g.is_empty())
                            .and_then(|g| with_deletions(msg.data, g))
                    };
                    let data = rewritten.as_deref().unwrap_or(msg.data);
                    log.write_encoded_at(ch, log_time, |b| b.extend_from_slice(data))
                        .map_err(out_err)?;
                } else if let Err(what) =
                    transcode(log, ch, &c.schema_name, enc, log_time, msg.data).map_err(out_err)?
                {
                    return Err(ConvertError::Decode(format!(
                        "{path}: message on {} at log time {} ns does not decode as {} {}: {what}",
                        c.topic, msg.log_time, c.message_encoding, c.schema_name
                    )));
                }
                *rep.topics.entry(c.topic.clone()).or_default() += 1;
            }
        }
    }
    Ok(rep)
}

/// The deletions of a grain frame (none when it has none or is not JSON).
fn deletions(data: &[u8]) -> Vec<serde_json::Value> {
    if data.starts_with(b"{\"deletions\":[]") {
        return Vec::new();
    }
    let Ok(mut v) = serde_json::from_slice::<serde_json::Value>(data) else {
        return Vec::new();
    };
    match v.get_mut("deletions").map(serde_json::Value::take) {
        Some(serde_json::Value::Array(d)) => d,
        _ => Vec::new(),
    }
}

/// A grain frame with the deletions `gone` added (those of grains it does
/// not draw again), each stamped with the frame's time; `None` when the
/// frame is not a scene update.
fn with_deletions(data: &[u8], gone: Vec<serde_json::Value>) -> Option<Vec<u8>> {
    let mut v: serde_json::Value = serde_json::from_slice(data).ok()?;
    let drawn: std::collections::BTreeSet<String> = v
        .get("entities")?
        .as_array()?
        .iter()
        .filter_map(|e| Some(e.get("id")?.as_str()?.to_string()))
        .collect();
    let stamp = v
        .get("entities")?
        .as_array()?
        .first()
        .and_then(|e| e.get("timestamp").cloned());
    let dels = v.get_mut("deletions")?.as_array_mut()?;
    let mut have: std::collections::BTreeSet<String> = dels
        .iter()
        .filter_map(|d| Some(d.get("id")?.as_str()?.to_string()))
        .collect();
    for mut d in gone {
        let Some(id) = d.get("id").and_then(|i| i.as_str()).map(str::to_string) else {
            continue;
        };
        if drawn.contains(&id) || !have.insert(id) {
            continue;
        }
        if let (Some(t), Some(obj)) = (&stamp, d.as_object_mut()) {
            obj.insert("timestamp".into(), t.clone());
        }
        dels.push(d);
    }
    serde_json::to_vec(&v).ok()
}

/// Register the output channel of an input channel: the same topic and
/// schema; the input's encoding is returned for decoding.
fn open_channel<W: std::io::Write + Send + 'static>(
    log: &mut LogWriter<W>,
    c: &super::reader::ChannelInfo,
    path: &str,
) -> Result<(Channel, Encoding), ConvertError> {
    let unsupported = || ConvertError::Unsupported {
        path: path.to_string(),
        topic: c.topic.clone(),
        schema: c.schema_name.clone(),
        encoding: c.message_encoding.clone(),
    };
    let schema = schemas::ALL
        .iter()
        .map(|(n, _)| *n)
        .find(|n| *n == c.schema_name)
        .ok_or_else(unsupported)?;
    let enc = Encoding::from_name(&c.message_encoding).ok_or_else(unsupported)?;
    if (schema == SCHEMA_SCENE) != (enc == Encoding::Json && c.kind == TopicKind::Scene) {
        return Err(unsupported());
    }
    let ch = log
        .add_channel(&c.topic, schema)
        .map_err(|source| ConvertError::Output {
            path: "the output".into(),
            source,
        })?;
    Ok((ch, enc))
}

#[cfg(test)]
mod tests {

    #[test]
    fn the_plotted_values_keep_the_kept_states_density() {
        // frames every 5 steps: --every 25 keeps every 5th (25 steps apart)
        assert_eq!(super::plots_stride(25, 1, Some(5)), 5);
        assert_eq!(super::plots_stride(3, 1, Some(5)), 1);
        assert_eq!(super::plots_stride(10, 1, Some(1)), 10);
        // a log thinned by 25 has its values 25 steps apart: a second
        // --every 2 keeps every 2nd
        assert_eq!(super::plots_stride(2, 25, Some(5)), 2);
        // thinned by 2, values still 5 apart (states 2): --every 5 keeps every 2nd
        assert_eq!(super::plots_stride(5, 2, Some(5)), 2);
        // without the run's record, with the frames
        assert_eq!(super::plots_stride(7, 1, None), 7);
        let run = BTreeMap::from([(
            "config".to_string(),
            r#"{"log":{"scene_every":5}}"#.to_string(),
        )]);
        assert_eq!(super::run_scene_every(&run), Some(5));
        assert_eq!(super::run_scene_every(&BTreeMap::new()), None);
    }
    use super::*;

    fn opts(every: u64, from: Option<f64>) -> ConvertOptions {
        ConvertOptions {
            encoding: Encoding::Json,
            stage: None,
            from,
            to: None,
            topics: None,
            scene: true,
            every,
            force: false,
            writer: WriterOptions {
                library: "test".into(),
                chunk_size: 4096,
                chunk_span: u64::MAX,
                compression_level: 1,
            },
        }
    }

    #[test]
    fn above_the_bound_the_advice_brings_the_output_under_it() {
        let est = |bytes: u64, kept_s: f64| SizeEstimate {
            bytes,
            exact: false,
            sampled_s: 2.0,
            kept_s,
        };
        assert_eq!(est(SIZE_BOUND, 100.0).advice(&opts(1, None)), None);
        // 8.6 GB over 100 s: every 10th (0.86 GB) or the first 10.5 s
        let a = est(8_600_000_000, 100.0)
            .advice(&opts(1, None))
            .expect("advice");
        assert!(a.contains("`--every 10`") && a.contains("0.86 GB"), "{a}");
        assert!(a.contains("`--to 10.5`"), "{a}");
        // already thinned by 2, from 20 s: the strides multiply, --to counts from 20 s
        let a = est(4_300_000_000, 80.0)
            .advice(&opts(2, Some(20.0)))
            .expect("advice");
        assert!(
            a.contains("`--every 10`") && a.contains("`--to 36.7`"),
            "{a}"
        );
    }

    #[test]
    fn a_grain_frame_gets_the_deletions_of_the_frames_left_out() {
        let frame = br#"{"deletions":[{"timestamp":{"sec":1,"nsec":0},"type":0,"id":"grain/1"}],"entities":[{"timestamp":{"sec":2,"nsec":5},"id":"grain/4"}]}"#;
        assert_eq!(deletions(frame).len(), 1);
        assert!(deletions(br#"{"deletions":[],"entities":[]}"#).is_empty());
        let gone = vec![
            serde_json::json!({"timestamp":{"sec":1,"nsec":9},"type":0,"id":"grain/1"}),
            serde_json::json!({"timestamp":{"sec":1,"nsec":9},"type":0,"id":"grain/4"}),
            serde_json::json!({"timestamp":{"sec":1,"nsec":9},"type":0,"id":"grain/7"}),
        ];
        let v: serde_json::Value =
            serde_json::from_slice(&with_deletions(frame, gone).unwrap()).unwrap();
        let ids: Vec<&str> = v["deletions"]
            .as_array()
            .unwrap()
            .iter()
            .map(|d| d["id"].as_str().unwrap())
            .collect();
        // grain/1 once, grain/4 drawn again (kept), grain/7 added at the frame's time
        assert_eq!(ids, ["grain/1", "grain/7"]);
        assert_eq!(v["deletions"][1]["timestamp"]["nsec"], 5);
    }
}
