//! The paper log's physics, pinned: a sha256 over every data message of the
//! default `paper` recording, decoded (whatever the channel's encoding) and
//! written back canonically with its topic and log time, plus the sizing
//! metadata. Encoding, chunking and viewer channels may change (other issues
//! ask for that); the decoded values at their log times may not.

use std::collections::BTreeMap;

use bedload::config::Config;
use mcap::MessageStream;
use serde_json::Value;
use sha2::{Digest, Sha256};

use super::common::record_to_bytes;

/// sha256 of the paper run's decoded data messages and sizing, recorded
/// with the build of 2026-12-15 (format 1, msgpack data channels).
const PAPER_PHYSICS_SHA256: &str =
    "083a1d28879da78a47e9e3c4d50b2fccf812d2e547bb13a8919f8f88be1224e9";

/// Decode one data message to a JSON value by its channel's encoding.
pub fn decode_data(encoding: &str, data: &[u8]) -> Value {
    match encoding {
        "msgpack" => rmp_serde::from_slice(data).expect("msgpack message"),
        "json" => serde_json::from_slice(data).expect("json message"),
        other => panic!("unexpected data encoding {other}"),
    }
}

/// The canonical digest of a log's data messages and sizing metadata.
pub fn physics_digest(bytes: &[u8]) -> String {
    let mut per_topic: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for m in MessageStream::new(bytes).expect("mcap") {
        let m = m.expect("message");
        if m.channel.topic.contains("/scene/") {
            continue;
        }
        let v = decode_data(&m.channel.message_encoding, &m.data);
        per_topic
            .entry(m.channel.topic.clone())
            .or_default()
            .push(format!(
                "{}\t{}",
                m.log_time,
                serde_json::to_string(&v).unwrap()
            ));
    }
    for t in [
        "/spt/state",
        "/spt/bed",
        "/mpt/state",
        "/mpt/bed",
        "/mpt/collision",
    ] {
        assert!(
            per_topic.get(t).is_some_and(|l| !l.is_empty()),
            "no {t} messages"
        );
    }
    let mut h = Sha256::new();
    for (topic, lines) in &per_topic {
        for l in lines {
            h.update(topic.as_bytes());
            h.update(b"\t");
            h.update(l.as_bytes());
            h.update(b"\n");
        }
    }
    let summary = mcap::Summary::read(bytes).unwrap().expect("summary");
    for idx in &summary.metadata_indexes {
        if idx.name == "bedload.sizing" {
            let md = mcap::read::metadata(bytes, idx).expect("sizing metadata");
            for (k, v) in &md.metadata {
                h.update(format!("sizing\t{k}\t{v}\n").as_bytes());
            }
        }
    }
    h.finalize()
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect::<String>()
}

#[test]
fn paper_log_physics_is_pinned() {
    let cfg = Config::paper();
    let (_, bytes) = record_to_bytes(&cfg);
    let got = physics_digest(&bytes);
    assert_eq!(
        got, PAPER_PHYSICS_SHA256,
        "the paper run's decoded data messages changed"
    );
}
