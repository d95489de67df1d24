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
    let rep = copy(&mut reader, &mut log, o, (from, to), &path, || {
        convert_metadata(input, len, o)
    })?;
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

/// The walk: every kept metadata record and message, in file order.
fn copy<W: std::io::Write + Send + 'static>(
    reader: &mut LogReader,
    log: &mut LogWriter<W>,
    o: &ConvertOptions,
    (from, to): (u64, u64),
    path: &str,
    convert_meta: impl Fn() -> BTreeMap<String, String>,
) -> Result<ConvertReport, ConvertError> {
    let out_err = |source| ConvertError::Output {
        path: "the output".into(),
        source,
    };
    let mut rep = ConvertReport::default();
    // by input channel id: the output channel, or None when dropped
    let mut channels: BTreeMap<u16, Option<(Channel, Encoding)>> = BTreeMap::new();
    while let Some(item) = reader.next_item().map_err(|source| ConvertError::Input {
        path: path.to_string(),
        source,
    })? {
        match item {
            Item::Metadata(mut m) => {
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
                let log_time = msg.log_time.max(from);
                if scene {
                    // the bed scene's note names the data encoding and the stages
                    let renoted = bed_scene
                        .then(|| renote_bed_scene(msg.data, o.encoding.name(), o.stage.is_some()))
                        .flatten();
                    let data = renoted.as_deref().unwrap_or(msg.data);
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
