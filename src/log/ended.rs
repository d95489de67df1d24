//! A complete *file* is not always a complete *run*. A file is complete
//! when it ends with its summary and footer ([`super::complete`]); its run
//! is complete when `bedload.end` says `completed = true`. A run stopped by
//! a signal or a time limit, one that failed, and a log rebuilt by
//! `bedload repair` are complete files of runs that ended early: this
//! module says where they ended (the stage, the simulated time reached and
//! the configured one) for `info` and `analyse`.

use std::collections::BTreeMap;
use std::path::Path;

use super::complete::{check, Completeness, MetadataByName};
use super::metadata::{EndRecord, MetaRecord, StageRecord};
use super::topics::{seconds, Stage, META_END};

/// Where and why a run ended before its configured end.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EarlyEnd {
    /// The stage it ended in (`spt`, `mpt`), if known.
    pub stage: Option<&'static str>,
    /// Simulated time reached in that stage, s.
    pub reached_s: Option<f64>,
    /// That stage's configured duration, s.
    pub configured_s: Option<f64>,
    /// Why: stopped, failed (and the error), or repaired from which file.
    pub why: String,
}

impl EarlyEnd {
    /// One line: `stopped at t = 10 s of 100 s in the MPT stage (why)`.
    pub fn describe(&self) -> String {
        let at = match (self.reached_s, self.configured_s) {
            (Some(r), Some(c)) => format!("stopped at t = {} s of {} s", seconds(r), seconds(c)),
            (Some(r), None) => format!("stopped at t = {} s", seconds(r)),
            _ => "stopped".to_string(),
        };
        let stage = self
            .stage
            .map(|s| format!(" in the {} stage", s.to_uppercase()))
            .unwrap_or_default();
        format!("{at}{stage} ({})", self.why)
    }
}

/// How the run of a log ended, from its `bedload.end` and stage records:
/// `None` for a complete run (or a log without `bedload.end`, which older
/// recorders did not write), else where it ended. `last_data` gives the
/// last data `log_time` of each stage, ns, for a record that does not say
/// (a repaired log's added `bedload.end`).
pub fn early_end(
    metadata: &MetadataByName,
    last_data: &BTreeMap<&'static str, u64>,
) -> Option<EarlyEnd> {
    let end = EndRecord::from_map(metadata.get(META_END)?).ok()?;
    if end.completed() {
        return None;
    }
    let why = if let Some(from) = &end.run.repaired_from {
        let cut = end
            .run
            .input_end
            .as_deref()
            .map(|e| format!("; the input {e}"))
            .unwrap_or_default();
        format!("a repaired log, rebuilt from {from}{cut}")
    } else if let Some(e) = &end.run.error {
        format!("the run failed: {e}")
    } else {
        "the run was stopped early: bedload.end says completed = false".to_string()
    };
    let configured = |s: Stage| {
        metadata
            .get(&s.metadata_name())
            .and_then(|m| StageRecord::from_map(m).ok())
            .and_then(|r| r.duration)
            .or_else(|| configured_duration(metadata, s))
    };
    // the first stage the record says did not complete
    let stopped = Stage::ALL.iter().copied().find(|s| {
        end.stages
            .get(s)
            .is_some_and(|e| e.completed == Some(false))
    });
    let (stage, reached) = match stopped {
        Some(s) => (Some(s), end.stages.get(&s).and_then(|e| e.t_end)),
        None => {
            // no stage record: the last stage with data, and its last time
            let s = Stage::ALL
                .iter()
                .copied()
                .rev()
                .find(|s| last_data.contains_key(s.name()));
            (
                s,
                s.and_then(|s| last_data.get(s.name()))
                    .map(|ns| *ns as f64 * 1e-9),
            )
        }
    };
    // a stage run to its end, and the next one never started
    let (stage, reached) = match (stage, reached) {
        (Some(s), Some(r)) if configured(s).is_some_and(|c| r >= c - 1e-9) => {
            let next = Stage::ALL
                .iter()
                .copied()
                .find(|n| *n > s && configured(*n).is_some_and(|c| c > 0.0));
            match next {
                Some(n) => (Some(n), Some(0.0)),
                None => (Some(s), Some(r)),
            }
        }
        other => other,
    };
    Some(EarlyEnd {
        stage: stage.map(Stage::name),
        reached_s: reached,
        configured_s: stage.and_then(configured),
        why,
    })
}

/// A stage's duration in the run's config (`bedload.run`'s `config`).
fn configured_duration(metadata: &MetadataByName, s: Stage) -> Option<f64> {
    let run = metadata.get(super::topics::META_RUN)?;
    let cfg: serde_json::Value = serde_json::from_str(run.get("config")?).ok()?;
    cfg.get(s.name())?.get("duration")?.as_f64()
}

/// [`early_end`] of the file at `path`, read from its summary (cheap: no
/// chunk is decompressed); `None` also when the file is not a complete
/// one (its cut is reported elsewhere) or cannot be read.
pub fn early_end_of(path: &Path, last_data: &BTreeMap<&'static str, u64>) -> Option<EarlyEnd> {
    match check(path).ok()? {
        Completeness::Complete(f) => early_end(&f.metadata, last_data),
        Completeness::Incomplete { .. } => None,
    }
}

/// Whether the file at `path` holds a complete run: a complete file whose
/// `bedload.end` (if any) says the run completed. What `--force` keeps
/// when a rerun over it ends early.
pub fn holds_complete_run(path: &Path) -> bool {
    match check(path) {
        Ok(Completeness::Complete(f)) => early_end(&f.metadata, &BTreeMap::new()).is_none(),
        _ => false,
    }
}
