//! Bedload's rules on top of MCAP, shared by the reader and `repair`: the
//! `bedload.run` record check, and the last simulated time of the data read
//! for each stage (what a cut leaves).

use std::collections::BTreeMap;

use super::metadata::{MetaError, MetaRecord, RunRecord};
use super::topics::{self, Stage, TopicKind};

/// Errors of the `bedload.run` check.
#[derive(Debug, thiserror::Error)]
pub enum RunRecordError {
    /// No `bedload.run` metadata.
    #[error("not a bedload log: no `bedload.run` metadata record{0}")]
    NotBedload(String),
    /// An unknown format version.
    #[error("unknown format version {0}, this build reads format {FORMAT}", FORMAT = topics::FORMAT_VERSION)]
    UnknownFormat(String),
    /// `config` is not JSON.
    #[error("`bedload.run` has a `config` that is not JSON: {0}")]
    BadConfig(String),
    /// `config` is JSON but not a config of this build.
    #[error("`bedload.run`'s config does not read as a config of this build: {0}")]
    ConfigType(String),
    /// A key of the record does not parse.
    #[error(transparent)]
    Meta(#[from] MetaError),
}

/// Checks the map of a `bedload.run` record (or its absence, `None`): its
/// format is this build's and its config is JSON. The record is returned
/// as read; [`RunRecord::config_json`] and [`RunRecord::typed_config`] read
/// its config.
pub fn check_run(meta: Option<&BTreeMap<String, String>>) -> Result<RunRecord, RunRecordError> {
    let m = meta.ok_or_else(|| RunRecordError::NotBedload(String::new()))?;
    let r = RunRecord::from_map(m)?;
    let format = r.format.as_deref().unwrap_or_default();
    if format != topics::FORMAT_VERSION {
        return Err(RunRecordError::UnknownFormat(if format.is_empty() {
            "(none)".to_string()
        } else {
            format.to_string()
        }));
    }
    r.config_value()?;
    Ok(r)
}

impl RunRecord {
    /// `config`, parsed (an error if it is not JSON).
    fn config_value(&self) -> Result<serde_json::Value, RunRecordError> {
        serde_json::from_str(self.config.as_deref().unwrap_or(""))
            .map_err(|e| RunRecordError::BadConfig(e.to_string()))
    }

    /// `config` as JSON (`null` if it is not JSON, which [`check_run`]
    /// refuses).
    pub fn config_json(&self) -> serde_json::Value {
        self.config_value().unwrap_or(serde_json::Value::Null)
    }

    /// The logged config read through its own serde type (the crate's
    /// `Config`), an error naming the field that does not fit.
    pub fn typed_config<T: serde::de::DeserializeOwned>(&self) -> Result<T, RunRecordError> {
        let v = self.config_value()?;
        serde_path_to_error::deserialize(&v).map_err(|e| {
            let path = e.path().to_string();
            RunRecordError::ConfigType(format!("{path}: {}", e.into_inner()))
        })
    }

    /// A text key of the record, empty when absent.
    pub fn text(key: &Option<String>) -> &str {
        key.as_deref().unwrap_or_default()
    }
}

/// The last `log_time` of a data message (not a viewer frame) seen for each
/// stage, ns. Viewer frames live in chunks of their own, which may close
/// later than the data around them, so they do not count: the times are
/// the same whether scene chunks are read or skipped.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StageTimes([Option<u64>; 2]);

impl StageTimes {
    /// Notes a message of a channel of `stage` and `kind` at `log_time`.
    pub fn observe(&mut self, stage: Option<Stage>, kind: TopicKind, log_time: u64) {
        if let (Some(s), false) = (stage, kind == TopicKind::Scene) {
            let e = &mut self.0[s as usize];
            *e = Some(e.map_or(log_time, |t| t.max(log_time)));
        }
    }

    /// The times seen, by stage name.
    pub fn by_name(&self) -> BTreeMap<&'static str, u64> {
        Stage::ALL
            .iter()
            .filter_map(|&s| Some((s.name(), self.0[s as usize]?)))
            .collect()
    }

    /// "spt at t = … s, mpt at t = … s", or "no messages".
    pub fn describe(&self) -> String {
        describe_times(&self.by_name())
    }
}

/// "spt at t = … s, mpt at t = … s" for times in ns, or "no messages".
pub fn describe_times(t: &BTreeMap<&'static str, u64>) -> String {
    if t.is_empty() {
        return "no messages".into();
    }
    t.iter()
        .map(|(s, ns)| format!("{s} at t = {} s", *ns as f64 / 1e9))
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stage_times_ignore_viewer_frames_and_keep_the_latest() {
        let mut t = StageTimes::default();
        assert_eq!(t.describe(), "no messages");
        t.observe(Some(Stage::Spt), TopicKind::State, 2_000_000_000);
        t.observe(Some(Stage::Spt), TopicKind::Bed, 1_000_000_000);
        t.observe(Some(Stage::Mpt), TopicKind::Scene, 9_000_000_000);
        t.observe(None, TopicKind::Other, 7);
        assert_eq!(t.describe(), "spt at t = 2 s");
        t.observe(Some(Stage::Mpt), TopicKind::Collision, 500_000_000);
        assert_eq!(t.describe(), "mpt at t = 0.5 s, spt at t = 2 s");
    }

    #[test]
    fn the_run_check_names_what_is_wrong() {
        assert!(matches!(
            check_run(None),
            Err(RunRecordError::NotBedload(_))
        ));
        let mut m = BTreeMap::from([("format".to_string(), "2".to_string())]);
        assert!(matches!(check_run(Some(&m)), Err(RunRecordError::UnknownFormat(f)) if f == "2"));
        m.insert("format".into(), topics::FORMAT_VERSION.into());
        m.insert("config".into(), "{".into());
        assert!(matches!(
            check_run(Some(&m)),
            Err(RunRecordError::BadConfig(_))
        ));
        m.insert("config".into(), "{\"seed\": 3}".into());
        m.insert("seed".into(), "3".into());
        let r = check_run(Some(&m)).unwrap();
        assert_eq!(
            (RunRecord::text(&r.seed), r.config_json()["seed"].as_u64()),
            ("3", Some(3))
        );
    }
}
