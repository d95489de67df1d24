//! The log of a graded run (LOG-FORMAT.md, graded sediment; MODEL.md
//! §18d): the `bedload.grains` record, the classes in `State` and the
//! events, `bedload.end`'s counters; and none of it with one class.

use std::collections::BTreeMap;

use bedload::config::Config;
use bedload::log::metadata::{EndRecord, GrainsRecord, MetaRecord};
use bedload::plan::Plan;
use mcap::MessageStream;
use serde_json::Value;
use tempfile::TempDir;

use super::common::{record_ok, record_to_bytes, run_in, short_config};
use super::pin::{decode_data, physics_digest};

/// The graded preset, short.
fn graded(spt: f64, mpt: f64, extra: &[&str]) -> Config {
    let mut sets = vec![format!("spt.duration={spt}"), format!("mpt.duration={mpt}")];
    sets.extend(extra.iter().map(|s| s.to_string()));
    Config::build("graded", None, &sets).expect("graded config")
}

/// The metadata records of a log by name.
fn metadata(bytes: &[u8]) -> BTreeMap<String, BTreeMap<String, String>> {
    let summary = mcap::Summary::read(bytes).unwrap().expect("summary");
    summary
        .metadata_indexes
        .iter()
        .map(|idx| {
            let m = mcap::read::metadata(bytes, idx).expect("metadata");
            (m.name, m.metadata)
        })
        .collect()
}

/// Every data message decoded, by topic, in log order.
fn messages(bytes: &[u8]) -> BTreeMap<String, Vec<Value>> {
    let mut out: BTreeMap<String, Vec<Value>> = BTreeMap::new();
    for m in MessageStream::new(bytes).expect("mcap") {
        let m = m.expect("message");
        let v = if m.channel.topic.contains("/scene/") {
            serde_json::from_slice(&m.data).unwrap()
        } else {
            decode_data(&m.channel.message_encoding, &m.data)
        };
        out.entry(m.channel.topic.clone()).or_default().push(v);
    }
    out
}

#[test]
fn a_graded_log_carries_its_classes_bed_row_and_counters() {
    let cfg = graded(5.0, 3.0, &[]);
    let (summary, bytes) = record_to_bytes(&cfg);
    let meta = metadata(&bytes);
    // bedload.grains: the class table, the row, the sizes
    let g = GrainsRecord::from_map(&meta["bedload.grains"]).unwrap();
    assert_eq!(GrainsRecord::from_map(&g.to_map()).unwrap(), g);
    let classes = g.classes.clone().unwrap();
    let bed = g.bed.clone().unwrap();
    assert_eq!(g.diameters(), vec![0.002, 0.008]);
    let sizing = &meta["bedload.sizing"];
    assert_eq!(sizing["n_bed"], bed.len().to_string());
    assert_eq!(sizing["length"], g.sizes.length.unwrap().to_string());
    let stage = &meta["bedload.stage.mpt"];
    assert_eq!(stage["n_bed"], bed.len().to_string());
    let length: f64 = g.sphere_diameters().unwrap().iter().sum();
    assert!((length - g.sizes.length.unwrap()).abs() < 1e-12);
    for (i, c) in classes.iter().enumerate() {
        let n = bed.iter().filter(|&&k| usize::from(k) == i).count();
        assert_eq!(c.n_bed as usize, n, "class {i}");
        let f = n as f64 * c.diameter / g.sizes.length.unwrap();
        assert!((c.realised_fraction - f).abs() < 1e-12);
        assert_eq!(c.bed_fraction, 0.5);
    }
    assert_eq!(g.sizes.d_m, Some(0.005));
    assert_eq!(g.sizes.hiding.as_deref(), Some("egiazaroff"));
    assert_eq!(g.sizes.sand_fraction, Some(0.0), "no class below 2 mm");
    // the sphere order is the plan's bed row for the sizing's target length
    let plan = cfg.run_plan();
    let sed = plan.sediment.as_ref().unwrap();
    let counts: Vec<u32> = classes.iter().map(|c| c.n_bed).collect();
    let row = bedload::physics::grain::BedRow::drawn(&sed.diameters(), &counts, cfg.seed);
    assert_eq!(row.order(), &bed[..]);

    let msgs = messages(&bytes);
    // State: class per grain in id order, overlaps; a grain keeps its class
    let mut class_of: BTreeMap<u64, u64> = BTreeMap::new();
    let mut overlaps = 0;
    let mut blocked_by_class = [0u64; 2];
    let mut seen = [0usize; 2];
    for s in &msgs["/mpt/state"] {
        let ids = s["id"].as_array().unwrap();
        let cl = s["class"].as_array().expect("class in a graded State");
        assert_eq!(ids.len(), cl.len());
        for (id, c) in ids.iter().zip(cl) {
            let (id, c) = (id.as_u64().unwrap(), c.as_u64().unwrap());
            assert!(c < 2);
            seen[c as usize] += 1;
            assert_eq!(
                *class_of.entry(id).or_insert(c),
                c,
                "grain {id} changed class"
            );
        }
        overlaps += s["overlaps"].as_u64().expect("overlaps");
        // the candidates not made, by class, sum to the step's counts
        for (key, total) in [("blocked_class", "blocked"), ("capped_class", "capped")] {
            let by: Vec<u64> = s[key]
                .as_array()
                .unwrap_or_else(|| panic!("{key} in a graded exchange State"))
                .iter()
                .map(|x| x.as_u64().unwrap())
                .collect();
            assert_eq!(by.len(), 2, "{key}");
            assert_eq!(by.iter().sum::<u64>(), s[total].as_u64().unwrap(), "{key}");
            blocked_by_class[0] += by[0] * u64::from(key == "blocked_class");
            blocked_by_class[1] += by[1] * u64::from(key == "blocked_class");
        }
    }
    assert!(
        blocked_by_class.iter().sum::<u64>() > 0,
        "some candidates blocked: {blocked_by_class:?}"
    );
    assert!(
        seen[0] > 0 && seen[1] > 0,
        "both classes in motion: {seen:?}"
    );
    for s in &msgs["/spt/state"] {
        assert!(s.get("class").is_none() && s.get("overlaps").is_none());
    }
    // the events name the classes; a contact names its sphere
    let mut hidden = 0;
    for b in &msgs["/mpt/bed"] {
        let id = b["id"].as_u64().unwrap();
        assert_eq!(b["class"].as_u64(), class_of.get(&id).copied(), "{b}");
        assert!((b["sphere"].as_u64().unwrap() as usize) < bed.len());
        hidden += u64::from(b["hidden"].as_bool().unwrap());
    }
    for p in &msgs["/mpt/pickup"] {
        let id = p["id"].as_u64().unwrap();
        assert_eq!(p["class"].as_u64(), class_of.get(&id).copied(), "{p}");
    }
    for c in &msgs["/mpt/collision"] {
        for (who, key) in [("i", "class_i"), ("j", "class_j")] {
            let id = c[who].as_u64().unwrap();
            assert_eq!(c[key].as_u64(), class_of.get(&id).copied(), "{c}");
        }
    }
    for t in ["/spt/bed", "/spt/pickup"] {
        assert!(msgs[t].iter().all(|m| m.get("class").is_none()), "{t}");
    }
    // bedload.end: what `record` counted (and prints), and the messages agree
    let end = EndRecord::from_map(&meta["bedload.end"]).unwrap();
    let counted = summary.mpt.unwrap().graded.unwrap();
    assert_eq!(end.run.rebound_hidden_arc, Some(counted.rebound_hidden_arc));
    assert_eq!(end.run.rebound_hidden_arc, Some(hidden));
    assert_eq!(end.run.overlap_pairs, Some(counted.overlap_pairs));
    assert_eq!(end.run.overlap_pairs, Some(overlaps));
    assert_eq!(
        end.run.contacts_inside_envelope.unwrap().0,
        counted.contacts_inside_envelope[..2].to_vec()
    );
    // the viewer: the bed row at its own diameters, the grains by class,
    // the per-class counts of each frame
    let scene = &msgs["/mpt/scene/bed"][0]["entities"][0];
    let spheres = scene["spheres"].as_array().unwrap();
    assert_eq!(spheres.len(), bed.len());
    for (s, d) in spheres.iter().zip(g.sphere_diameters().unwrap()) {
        assert_eq!(s["size"]["x"].as_f64().unwrap() as f32, d as f32);
    }
    let last = spheres.last().unwrap();
    let x_last = last["pose"]["position"]["x"].as_f64().unwrap();
    let d_last = last["size"]["x"].as_f64().unwrap();
    let d_first = spheres[0]["size"]["x"].as_f64().unwrap();
    assert!((x_last + 0.5 * (d_last + d_first) - g.sizes.length.unwrap()).abs() < 1e-6);
    let frames = &msgs["/mpt/scene/classes"];
    let states = &msgs["/mpt/state"];
    let every = u64::from(cfg.log.scene_every);
    let framed: Vec<&Value> = states
        .iter()
        .filter(|s| s["step"].as_u64().unwrap() % every == 0)
        .collect();
    assert_eq!(frames.len(), framed.len());
    for (f, s) in frames.iter().zip(framed) {
        let kv: BTreeMap<&str, &str> = f["entities"][0]["metadata"]
            .as_array()
            .unwrap()
            .iter()
            .map(|kv| (kv["key"].as_str().unwrap(), kv["value"].as_str().unwrap()))
            .collect();
        let cl = s["class"].as_array().unwrap();
        let u = s["u"].as_array().unwrap();
        for (i, d) in [0.002f64, 0.008].iter().enumerate() {
            let n = cl.iter().filter(|c| c.as_u64() == Some(i as u64)).count();
            assert_eq!(kv[format!("N_{i}").as_str()], n.to_string());
            let sum_u: f64 = cl
                .iter()
                .zip(u)
                .filter(|(c, _)| c.as_u64() == Some(i as u64))
                .map(|(_, u)| u.as_f64().unwrap())
                .sum();
            let q = bedload::formulas::transport_rate(*d, sum_u, g.sizes.length.unwrap());
            let logged: f64 = kv[format!("q_{i}").as_str()].parse().unwrap();
            assert!(
                (logged - q).abs() <= 1e-12 * q.abs().max(1e-12),
                "{logged} {q}"
            );
        }
    }
}

#[test]
fn a_one_class_log_carries_none_of_it() {
    let (_, bytes) = record_to_bytes(&short_config(4.0, 2.0, 3));
    let meta = metadata(&bytes);
    assert!(!meta.contains_key("bedload.grains"));
    let end = &meta["bedload.end"];
    for k in [
        "rebound_hidden_arc",
        "contacts_inside_envelope",
        "overlap_pairs",
    ] {
        assert!(!end.contains_key(k), "{k}");
    }
    let msgs = messages(&bytes);
    assert!(!msgs.contains_key("/mpt/scene/classes"));
    for (topic, list) in &msgs {
        for m in list {
            for k in [
                "class",
                "overlaps",
                "sphere",
                "hidden",
                "class_i",
                "class_j",
                "blocked_class",
                "capped_class",
            ] {
                assert!(m.get(k).is_none(), "{topic}: {k}");
            }
        }
    }
}

#[test]
fn convert_keeps_the_classes_json_to_msgpack_and_back() {
    let dir = TempDir::new().unwrap();
    record_ok(
        dir.path(),
        &[
            "--preset",
            "graded",
            "--set",
            "spt.duration=4",
            "--set",
            "mpt.duration=2",
            "-o",
            "g.mcap",
        ],
    );
    for (from, to, enc) in [
        ("g.mcap", "j.mcap", "json"),
        ("j.mcap", "m.mcap", "msgpack"),
    ] {
        let out = run_in(dir.path(), &["convert", from, "--encoding", enc, "-o", to]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let read = |n: &str| std::fs::read(dir.path().join(n)).unwrap();
    let (a, j, m) = (read("g.mcap"), read("j.mcap"), read("m.mcap"));
    assert_eq!(physics_digest(&a), physics_digest(&j));
    assert_eq!(physics_digest(&a), physics_digest(&m));
    let (ma, mj) = (metadata(&a), metadata(&j));
    assert_eq!(ma["bedload.grains"], mj["bedload.grains"]);
    assert!(messages(&j)["/mpt/state"][3]["class"].is_array());
    // the bed scene is written again for the output's encoding, the row kept
    let bed = |b: &[u8]| messages(b)["/mpt/scene/bed"][0]["entities"][0]["spheres"].clone();
    assert_eq!(bed(&a), bed(&j));
    // info shows the class table
    let out = run_in(dir.path(), &["info", "j.mcap"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("grains      d_m = 5.0000 mm"), "{text}");
    assert!(text.contains("    1    8.0000   0.5000"), "{text}");
}
