//! The cell-list broad phase finds exactly the events of all-pairs checking:
//! same seed, same event stream, message for message.

use bedload::physics::params::BroadPhase;
use mcap::MessageStream;

use super::common::{record_to_bytes, short_config};

fn messages(bytes: &[u8]) -> Vec<(String, u64, Vec<u8>)> {
    MessageStream::new(bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (m.channel.topic.clone(), m.log_time, m.data.into_owned())
        })
        .collect()
}

/// Records `cfg` with the cell list and with all pairs and asserts the
/// two give the same summary and messages, with over 50 collisions.
fn assert_cells_are_all_pairs(mut cfg: bedload::config::Config) {
    cfg.log.scene = false;
    cfg.collision.broad_phase = BroadPhase::Cells;
    let (cells_summary, cells) = record_to_bytes(&cfg);
    cfg.collision.broad_phase = BroadPhase::AllPairs;
    let (all_summary, all) = record_to_bytes(&cfg);
    let mpt = cells_summary.mpt.unwrap();
    assert!(
        mpt.totals.collisions > 50,
        "a case with many collisions: {}",
        mpt.totals.collisions
    );
    assert_eq!(cells_summary, all_summary);
    let (a, b) = (messages(&cells), messages(&all));
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert!(x == y, "first difference on {} at {} ns", x.0, x.1);
    }
}

#[test]
fn cells_and_all_pairs_give_the_same_event_stream() {
    let mut cfg = short_config(5.0, 2.0, 5);
    // 150 grains at the paper's density (7 in 47 d)
    cfg.sizing.n_particles = Some(150);
    cfg.sizing.length = Some(1007.0 * cfg.particle.diameter);
    assert_cells_are_all_pairs(cfg);
}

#[test]
fn graded_cells_and_all_pairs_give_the_same_event_stream() {
    // the bimodal bed at about 270 grains per metre: the cells are binned
    // by class, each pair of classes looking as far as its own reach
    let cfg = bedload::config::Config::build(
        "graded",
        None,
        &[
            "spt.duration=2".to_string(),
            "mpt.duration=1.5".to_string(),
            "sizing.length=0.6".to_string(),
            "sizing.n_particles=160".to_string(),
            "seed=11".to_string(),
        ],
    )
    .unwrap();
    assert_cells_are_all_pairs(cfg);
}
