//! MODEL.md §15 end to end, on the recorded log alone: an exchange run's
//! grains leave at their stops and join at entrainments, ids are never
//! reused, `N` follows the exchange step by step, the candidates match
//! `λ·T` within their Poisson spread, `bedload.end` counts what the
//! messages show, and the same seed gives the same log.

use std::collections::BTreeMap;

use bedload::config::{Config, CouplingMode, ExchangeMode};
use mcap::MessageStream;
use serde_json::Value;

use super::common::{record_to_bytes, short_config};
use super::pin::{decode_data, physics_digest};

/// The paper case with exchange, SPT 10 s, MPT `mpt` s.
fn exchange_config(mpt: f64, coupled: bool) -> Config {
    let mut c = short_config(10.0, mpt, 4);
    c.bed.exchange = ExchangeMode::Rate;
    if coupled {
        c.flow.coupling = CouplingMode::TwoWay;
    }
    c
}

/// Every MPT data message, decoded, in file order: (topic, value).
fn mpt_messages(bytes: &[u8]) -> Vec<(String, Value)> {
    MessageStream::new(bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic.starts_with("/mpt/") && !m.channel.topic.contains("/scene/"))
        .map(|m| {
            (
                m.channel.topic.clone(),
                decode_data(&m.channel.message_encoding, &m.data),
            )
        })
        .collect()
}

fn metadata(bytes: &[u8], name: &str) -> BTreeMap<String, String> {
    let s = mcap::Summary::read(bytes).unwrap().unwrap();
    let idx = s
        .metadata_indexes
        .iter()
        .find(|i| i.name == name)
        .unwrap_or_else(|| panic!("no {name}"));
    mcap::read::metadata(bytes, idx).unwrap().metadata
}

fn num(m: &BTreeMap<String, String>, k: &str) -> f64 {
    m[k].parse().unwrap_or_else(|_| panic!("{k} = {}", m[k]))
}

#[test]
fn an_exchange_log_follows_the_grains_the_bed_sets() {
    let cfg = exchange_config(20.0, false);
    let (summary, bytes) = record_to_bytes(&cfg);
    assert!(summary.completed());
    let stage = metadata(&bytes, "bedload.stage.mpt");
    assert_eq!(stage["exchange"], "rate");
    // the summary counts every pick-up the log holds, entrainments included
    let pickups = mpt_messages(&bytes)
        .iter()
        .filter(|(t, _)| t == "/mpt/pickup")
        .count() as u64;
    assert!(pickups > 0);
    assert_eq!(summary.mpt.as_ref().unwrap().pickups, pickups);
    let lambda = num(&stage, "lambda");
    // MODEL §15: 14.12 /s at n_b = 47, 14.42 /s at n_b = 48
    assert!(
        (lambda - 14.12).abs() < 0.01 || (lambda - 14.42).abs() < 0.01,
        "{lambda}"
    );

    let (mut entrained, mut deposited, mut blocked, mut capped) = (0u64, 0u64, 0u64, 0u64);
    let mut prev: Option<Vec<u64>> = None;
    let mut max_id = 0u64;
    let (mut joined, mut left): (Vec<u64>, Vec<u64>) = (Vec::new(), Vec::new());
    let mut steps = 0u64;
    let mut n_seen = Vec::new();
    for (topic, v) in mpt_messages(&bytes) {
        match topic.as_str() {
            "/mpt/pickup" => {
                // every MPT pick-up is an entrainment, with a new id
                assert_eq!(v["cause"], "entrainment", "{v}");
                let id = v["id"].as_u64().unwrap();
                assert!(id > max_id, "id {id} reused (max {max_id})");
                joined.push(id);
                entrained += 1;
            }
            "/mpt/bed" if v["stopped"] == Value::Bool(true) => {
                left.push(v["id"].as_u64().unwrap());
                deposited += 1;
            }
            "/mpt/state" => {
                let ids: Vec<u64> = v["id"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_u64().unwrap())
                    .collect();
                assert!(ids.windows(2).all(|w| w[0] < w[1]), "ids ordered");
                blocked += v["blocked"].as_u64().expect("blocked");
                capped += v["capped"].as_u64().expect("capped");
                if let Some(p) = &prev {
                    // N_k = N_{k−1} − deposited + entrained, exactly those grains
                    let mut want: Vec<u64> =
                        p.iter().copied().filter(|i| !left.contains(i)).collect();
                    want.extend(&joined);
                    assert_eq!(ids, want, "step {}", v["step"]);
                    steps += 1;
                }
                max_id = max_id.max(ids.iter().copied().max().unwrap_or(0));
                n_seen.push(ids.len());
                joined.clear();
                left.clear();
                prev = Some(ids);
            }
            _ => {}
        }
    }
    assert_eq!(steps, 10_000);
    // N changed (from the sizing's 7)
    let (lo, hi) = (*n_seen.iter().min().unwrap(), *n_seen.iter().max().unwrap());
    assert!(hi > 7 && lo < hi, "N between {lo} and {hi}");
    // the candidates (made, blocked, capped) are Poisson with mean λ·T
    let mean = lambda * 20.0;
    let k = (entrained + blocked + capped) as f64;
    assert!(
        (k - mean).abs() < 4.0 * mean.sqrt(),
        "{k} candidates, λT = {mean:.1} ± {:.1}",
        mean.sqrt()
    );
    assert!(blocked > 0, "some candidates land on covered bed");
    // bedload.end counts what the messages show
    let end = metadata(&bytes, "bedload.end");
    assert_eq!(num(&end, "exchange_entrained") as u64, entrained);
    assert_eq!(num(&end, "exchange_deposited") as u64, deposited);
    assert_eq!(num(&end, "exchange_blocked") as u64, blocked);
    assert_eq!(num(&end, "exchange_cap_hits") as u64, capped);
    let x = summary.mpt.unwrap().exchange.unwrap();
    assert_eq!(
        (x.totals.entrained, x.totals.deposited),
        (entrained, deposited)
    );
    // the same seed and config: the same physics
    let (_, again) = record_to_bytes(&cfg);
    assert_eq!(physics_digest(&bytes), physics_digest(&again));
}

#[test]
fn a_coupled_exchange_run_drives_entrainment_by_the_column() {
    let cfg = exchange_config(6.0, true);
    let (summary, bytes) = record_to_bytes(&cfg);
    let stage = metadata(&bytes, "bedload.stage.mpt");
    // at the start θ_f is the clear column's, ρu*²: θ = 0.2143
    let theta0 = num(&stage, "theta_f");
    assert!((theta0 - 0.2143).abs() < 2e-3, "{theta0}");
    let x = summary.mpt.unwrap().exchange.unwrap();
    // the grains take up stress: the mean θ_f falls below the clear value
    assert!(x.mean_theta_f < theta0, "{} vs {theta0}", x.mean_theta_f);
    assert!(x.totals.entrained > 0 && x.totals.deposited > 0);
}

#[test]
fn a_cap_below_the_initial_n_is_refused_naming_the_field() {
    let mut cfg = exchange_config(1.0, false);
    cfg.exchange.max_particles = Some(3);
    cfg.sizing.n_particles = Some(7);
    let e = cfg.validate().unwrap_err().to_string();
    assert!(e.contains("exchange.max_particles"), "{e}");
    for (field, bad) in [("exchange.f0", -1.0), ("exchange.m", f64::INFINITY)] {
        let mut c = exchange_config(1.0, false);
        match field {
            "exchange.f0" => c.exchange.f0 = bad,
            _ => c.exchange.m = bad,
        }
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains(field), "{e}");
    }
}
