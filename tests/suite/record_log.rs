//! End to end: record short runs, read every channel back with the `mcap`
//! crate, decode every message, validate it against its schema, and check
//! the structure LOG-FORMAT.md promises.

use std::collections::BTreeMap;

use bedload::log::messages::{BedCollision, ParticleCollision, Pickup, State};
use bedload::log::schemas;
use mcap::{MessageStream, Summary};
use serde_json::Value;

use super::common::{record_to_bytes, scene_channel_ids, short_config};

fn validator(schema: &[u8]) -> jsonschema::Validator {
    let schema: Value = serde_json::from_slice(schema).expect("schema is JSON");
    jsonschema::validator_for(&schema).expect("schema compiles")
}

#[test]
fn every_channel_reads_back_validates_and_keeps_its_order() {
    let cfg = short_config(4.0, 4.0, 3);
    let (summary, bytes) = record_to_bytes(&cfg);
    let dt = cfg.time.dt;

    // summary, schemas, channels
    let s = Summary::read(&bytes).unwrap().expect("summary section");
    let stats = s.stats.as_ref().expect("statistics");
    assert!(!s.chunk_indexes.is_empty());
    let mut topics: Vec<String> = s.channels.values().map(|c| c.topic.clone()).collect();
    topics.sort();
    let want = [
        "/mpt/bed",
        "/mpt/collision",
        "/mpt/pickup",
        "/mpt/scene/bed",
        "/mpt/scene/collisions",
        "/mpt/scene/contacts",
        "/mpt/scene/distributions",
        "/mpt/scene/particles",
        "/mpt/scene/plots",
        "/mpt/state",
        "/spt/bed",
        "/spt/pickup",
        "/spt/scene/bed",
        "/spt/scene/contacts",
        "/spt/scene/particles",
        "/spt/scene/plots",
        "/spt/state",
    ];
    assert_eq!(topics, want);
    for c in s.channels.values() {
        let schema = c
            .schema
            .as_ref()
            .unwrap_or_else(|| panic!("{} has no schema", c.topic));
        assert_eq!(schema.encoding, "jsonschema");
        assert_eq!(
            schemas::by_name(&schema.name).unwrap(),
            &schema.data[..],
            "{}",
            schema.name
        );
        let scene = c.topic.contains("/scene/");
        assert_eq!(c.message_encoding, if scene { "json" } else { "msgpack" });
        assert_eq!(schema.name.starts_with("foxglove."), scene);
    }

    // metadata records
    let meta: BTreeMap<String, BTreeMap<String, String>> = s
        .metadata_indexes
        .iter()
        .map(|i| {
            let m = mcap::read::metadata(&bytes, i).unwrap();
            (m.name, m.metadata)
        })
        .collect();
    let run = &meta["bedload.run"];
    assert_eq!(run["format"], "1");
    assert_eq!(run["seed"], "3");
    assert!(run["software"].starts_with("bedload "));
    let config: Value = serde_json::from_str(&run["config"]).unwrap();
    assert_eq!(config["particle"]["diameter"], 0.004);
    let sizing = &meta["bedload.sizing"];
    for k in [
        "q_b",
        "mean_u_spt",
        "n_particles",
        "length",
        "n_bed",
        "tau_star",
        "implied_q_b",
    ] {
        assert!(
            sizing[k].parse::<f64>().is_ok(),
            "sizing {k} = {}",
            sizing[k]
        );
    }
    let n_mpt: usize = sizing["n_particles"].parse().unwrap();
    for stage in ["spt", "mpt"] {
        let m = &meta[&format!("bedload.stage.{stage}")];
        for k in ["n_particles", "length", "n_bed", "dt", "duration"] {
            assert!(m[k].parse::<f64>().is_ok(), "{stage} {k}");
        }
        assert_eq!(m["dt"].parse::<f64>().unwrap(), dt);
    }
    assert_eq!(meta["bedload.end"]["completed"], "true");

    // every message, in file order
    let validators: BTreeMap<&str, jsonschema::Validator> = schemas::ALL
        .iter()
        .map(|(n, b)| (*n, validator(b)))
        .collect();
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    let mut last_event_time: BTreeMap<&str, u64> = BTreeMap::new();
    let mut last_state_step: BTreeMap<&str, u64> = BTreeMap::new();
    let mut collisions = 0u64;
    for m in MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let topic = m.channel.topic.clone();
        *counts.entry(topic.clone()).or_default() += 1;
        assert_eq!(m.log_time, m.publish_time);
        let schema_name = &m.channel.schema.as_ref().unwrap().name;
        let value: Value = if m.channel.message_encoding == "json" {
            serde_json::from_slice(&m.data).unwrap()
        } else {
            rmp_serde::from_slice(&m.data).unwrap()
        };
        let v = &validators[schema_name.as_str()];
        if let Err(e) = v.validate(&value) {
            panic!("{topic} message does not validate against {schema_name}: {e}");
        }
        let stage = if topic.starts_with("/spt") {
            "spt"
        } else {
            "mpt"
        };
        let ev_time = |t: f64, step: u64| {
            assert_eq!(m.log_time, (t * 1e9).round() as u64);
            // the event lies inside its step and after the previous step's state
            assert!(t >= (step as f64 - 1.0) * dt - 1e-12 && t <= step as f64 * dt + 1e-12);
            assert_eq!(
                last_state_step.get(stage).copied(),
                Some(step - 1),
                "{topic}: an event of step {step} comes after the state of step {} and before its own",
                step - 1
            );
        };
        match topic
            .split_once(&format!("/{stage}/"))
            .map(|(_, rest)| rest)
            .unwrap()
        {
            "state" => {
                let s: State = rmp_serde::from_slice(&m.data).unwrap();
                assert_eq!(m.log_time, (s.t * 1e9).round() as u64);
                let expect_step = last_state_step.get(stage).map_or(0, |k| k + 1);
                assert_eq!(s.step, expect_step, "{topic}: steps in order, none missing");
                let n = s.id.len();
                assert!(s.id.windows(2).all(|w| w[0] < w[1]), "ids ordered");
                for arr in [&s.x, &s.xu, &s.y, &s.u, &s.v] {
                    assert_eq!(arr.len(), n);
                }
                assert_eq!(n, if stage == "spt" { 1 } else { n_mpt });
                assert!(s.y.iter().all(|&y| y >= 0.002), "centres above the crests");
                last_state_step.insert(stage, s.step);
            }
            "bed" => {
                let e: BedCollision = rmp_serde::from_slice(&m.data).unwrap();
                ev_time(e.t, e.step);
                assert!(e.xi.is_some_and(|xi| (0.0..1.0).contains(&xi)));
                let prev = last_event_time.insert(stage, m.log_time).unwrap_or(0);
                assert!(m.log_time >= prev, "events in time order");
            }
            "pickup" => {
                let e: Pickup = rmp_serde::from_slice(&m.data).unwrap();
                if e.step > 0 {
                    ev_time(e.t, e.step);
                }
                let prev = last_event_time.insert(stage, m.log_time).unwrap_or(0);
                assert!(m.log_time >= prev, "events in time order");
            }
            "collision" => {
                let e: ParticleCollision = rmp_serde::from_slice(&m.data).unwrap();
                ev_time(e.t, e.step);
                assert!(e.i < e.j);
                assert!((e.ui_in + e.uj_in - e.ui_out - e.uj_out).abs() < 1e-12);
                assert!((e.vi_in + e.vj_in - e.vi_out - e.vj_out).abs() < 1e-12);
                assert!((e.t - ((e.step - 1) as f64 + e.r_c) * dt).abs() < 1e-12);
                let dx = e.xi - e.xj;
                let l: f64 = sizing["length"].parse().unwrap();
                let dx = dx - l * (dx / l).round();
                let dist = (dx * dx + (e.yi - e.yj).powi(2)).sqrt();
                assert!(
                    (dist - 0.004).abs() < 1e-9,
                    "centres one diameter apart at contact: {dist}"
                );
                collisions += 1;
                let prev = last_event_time.insert(stage, m.log_time).unwrap_or(0);
                assert!(m.log_time >= prev, "events in time order");
            }
            _ => {}
        }
    }

    // counts agree with the statistics record and the run summary
    for c in s.channels.values() {
        assert_eq!(
            stats.channel_message_counts[&c.id], counts[&c.topic],
            "{}",
            c.topic
        );
    }
    let mpt = summary.mpt.unwrap();
    assert_eq!(counts["/spt/state"], summary.spt.totals.steps + 1);
    assert_eq!(counts["/mpt/state"], mpt.totals.steps + 1);
    assert_eq!(counts["/spt/bed"], summary.spt.totals.bed_contacts);
    assert_eq!(counts["/mpt/bed"], mpt.totals.bed_contacts);
    assert_eq!(
        counts["/spt/pickup"],
        summary.spt.stops + 1,
        "the SPT start is a pick-up"
    );
    assert_eq!(counts["/mpt/pickup"], mpt.stops);
    assert_eq!(counts["/mpt/collision"], collisions);
    assert!(collisions > 0, "4 s of MPT at the paper's N has collisions");
    assert_eq!(counts["/spt/scene/bed"], 1);
    assert_eq!(counts["/mpt/scene/particles"], mpt.totals.steps / 5 + 1);
    // the plotted values: one per frame, per bed contact, per collision
    for st in ["spt", "mpt"] {
        let n = |t: &str| counts[&format!("/{st}/{t}")];
        assert_eq!(n("scene/plots"), n("scene/particles"), "{st}");
        assert_eq!(n("scene/contacts"), n("bed"), "{st}");
    }
    assert_eq!(counts["/mpt/scene/collisions"], collisions);
}

#[test]
fn same_seed_same_bytes_other_seed_other_bytes() {
    let a = record_to_bytes(&short_config(2.0, 2.0, 11)).1;
    let b = record_to_bytes(&short_config(2.0, 2.0, 11)).1;
    let c = record_to_bytes(&short_config(2.0, 2.0, 12)).1;
    assert!(
        a == b,
        "same seed and config must give a byte-identical log"
    );
    assert!(a != c, "another seed must give another log");
}

#[test]
fn scene_channels_can_be_turned_off() {
    let mut cfg = short_config(1.0, 1.0, 1);
    cfg.log.scene = false;
    let (_, bytes) = record_to_bytes(&cfg);
    let s = Summary::read(&bytes).unwrap().unwrap();
    assert!(s.channels.values().all(|c| !c.topic.contains("scene")));
}

/// The writer holds viewer frames back into chunks of their own, so that a
/// data reader can skip them: no chunk mixes scene and data messages, and
/// every scene message is in a chunk of scene messages only.
#[test]
fn viewer_frames_have_chunks_of_their_own() {
    let cfg = short_config(8.0, 8.0, 5);
    let (_, bytes) = record_to_bytes(&cfg);
    let s = Summary::read(&bytes).unwrap().unwrap();
    let scene_ids = scene_channel_ids(&s);
    let (mut scene_chunks, mut data_chunks) = (0, 0);
    for ci in &s.chunk_indexes {
        let ids: Vec<u16> = ci.message_index_offsets.keys().copied().collect();
        let scene = ids.iter().filter(|id| scene_ids.contains(id)).count();
        assert!(
            scene == 0 || scene == ids.len(),
            "chunk at {} mixes scene and data channels: {ids:?}",
            ci.chunk_start_offset
        );
        if scene > 0 {
            scene_chunks += 1;
        } else if !ids.is_empty() {
            data_chunks += 1;
        }
    }
    assert!(
        scene_chunks >= 2 && data_chunks >= 2,
        "{scene_chunks} scene, {data_chunks} data chunks"
    );
}

/// With `skip_scene_chunks`, the reader yields exactly the non-scene
/// messages, in the same order, on a whole log and on one cut in the middle
/// of a chunk, and reports the same cut. It skips scene chunks only in the
/// whole (complete) log, whose message indexes the CRC-protected chunk
/// index vouches for; in the cut one it reads every chunk.
#[test]
fn skipping_scene_chunks_yields_the_same_data() {
    use bedload::log::reader::{Item, LogReader};
    use bedload::log::topics::TopicKind;
    let cfg = short_config(8.0, 8.0, 5);
    let (_, bytes) = record_to_bytes(&cfg);
    let dir = tempfile::tempdir().unwrap();
    let s = Summary::read(&bytes).unwrap().unwrap();
    let mid = s.chunk_indexes[s.chunk_indexes.len() / 2].chunk_start_offset as usize + 100;
    for (name, len) in [("whole", bytes.len()), ("cut", mid)] {
        let path = dir.path().join(format!("{name}.mcap"));
        std::fs::write(&path, &bytes[..len]).unwrap();
        let read = |skip: bool| {
            let mut r = LogReader::open(&path).unwrap();
            r.skip_scene_chunks(skip);
            let mut items = Vec::new();
            while let Some(item) = r.next_item().unwrap() {
                match item {
                    Item::Metadata(m) => items.push((m.name, 0, Vec::new())),
                    Item::Message(m) if m.channel.kind != TopicKind::Scene => {
                        items.push((m.channel.topic.clone(), m.log_time, m.data.to_vec()))
                    }
                    Item::Message(_) => {}
                }
            }
            (
                items,
                r.truncation().cloned(),
                r.chunk_totals().skipped_scene_chunks,
            )
        };
        let (all, cut_all, none_skipped) = read(false);
        let (data, cut_data, skipped) = read(true);
        assert_eq!(none_skipped, 0);
        if name == "whole" {
            assert!(skipped > 0, "{name}: no scene chunk skipped");
        } else {
            assert_eq!(skipped, 0, "{name}: chunks skipped on unchecked indexes");
        }
        assert!(all.len() > 1000, "{name}: {} items", all.len());
        assert!(all == data, "{name}: skipping changed the data");
        assert_eq!(cut_all, cut_data, "{name}");
        assert_eq!(cut_all.is_some(), name == "cut");
    }
}
