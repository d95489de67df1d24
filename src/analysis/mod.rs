//! The analyser: replays recorded logs (`LOG-FORMAT.md`) into the statistics
//! of MODEL.md §11, per stage, per log and pooled over logs.
//!
//! It depends only on the log format (`log::messages`, `log::topics`,
//! `log::reader`), never on the simulator. Replay streams the file and
//! accumulates per-bin sums in memory; the results that grow with the log
//! (one record per saltation, the bins of every window) go to compact
//! fixed-size records in `spill` stores (memory, then an anonymous
//! temporary file), and the long tables are written from them in batches,
//! so the memory does not grow with the log's length. In memory stay only
//! per-bin sums, 48 bytes of scalars per window, and a few snapshots and
//! trajectory points for the figures.
//!
//! 1. [`replay::analyse_log`]: one file → [`LogResult`] (streaming).
//! 2. [`pool::pool`]: several logs → pooled stage results.
//! 3. [`summary`], [`tables`], [`figures`]: the outputs.

mod accumulate;
pub mod classes;
mod decode;
mod events;
pub mod exchange;
pub mod figures;
pub mod flow;
pub mod graded;
pub mod lift;
pub mod pool;
mod replay;
mod saltation;
mod spill;
mod spread;
pub mod summary;
pub(crate) mod table;
pub mod tables;

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde::Serialize;

use crate::config::Config;
use crate::log::metadata::RunRecord;
use crate::log::metadata::{MetaError, SizingRecord, StageRecord};
use crate::log::reader::{ReadError, Truncation};
use crate::log::run::RunRecordError;
use crate::log::topics::Stage;

pub use accumulate::{Bins, Profile, Windows};
pub use events::{BedStats, CollisionStats};
pub use replay::{analyse_log, read_grains, Snapshot, StageResult, Trajectory};
pub use saltation::Saltations;

/// Where heights are measured from (all in units of d).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum HeightOrigin {
    /// Above the bed-sphere centres (a grain resting on a crest is at 1.0).
    Centres,
    /// Above the crests (`y/d − 0.5`).
    Crest,
    /// Above the log-law zero level `y0 = d/2 − zero_level·d`
    /// (`y/d − 0.5 + zero_level`).
    ZeroLevel,
}

impl HeightOrigin {
    /// The origin's height above the bed-sphere centres, in d.
    pub fn offset(self, zero_level: f64) -> f64 {
        match self {
            HeightOrigin::Centres => 0.0,
            HeightOrigin::Crest => 0.5,
            HeightOrigin::ZeroLevel => crate::formulas::zero_level(1.0, zero_level),
        }
    }
    /// `centres`, `crest`, `zero-level`.
    pub fn name(self) -> &'static str {
        match self {
            HeightOrigin::Centres => "centres",
            HeightOrigin::Crest => "crest",
            HeightOrigin::ZeroLevel => "zero-level",
        }
    }
    /// Axis label of a height with this origin.
    pub fn axis_label(self) -> &'static str {
        match self {
            HeightOrigin::Centres => "y/d (above bed-sphere centres)",
            HeightOrigin::Crest => "y/d (above crests)",
            HeightOrigin::ZeroLevel => "y/d (above log-law zero level)",
        }
    }
}

/// Validated analysis options (every one is echoed in `summary.json` and
/// in the figures). The defaults are [`Options::default`]'s alone; the
/// command line takes them from there.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Options {
    /// Bin width, in d.
    pub bin_width: f64,
    /// Height range, in d.
    pub range: (f64, f64),
    /// Spin-up dropped at the start of each stage, s.
    pub skip: f64,
    /// Averaging window `T_a`, s.
    pub window: f64,
    /// Reference height of the normalised profile, in d.
    pub ref_height: f64,
    /// Origin of heights.
    pub height_origin: HeightOrigin,
    /// Stages analysed.
    pub stages: Vec<&'static str>,
    /// Time of the first Fig. 8 snapshot, s from the start of the MPT stage.
    pub snapshot_at: f64,
    /// Interval between Fig. 8 snapshots, s.
    pub snapshot_every: f64,
    /// Grains drawn in Fig. 9.
    pub trajectory_grains: usize,
    /// Time span of Fig. 9, s from `snapshot_at`.
    pub trajectory_span: f64,
    /// `--by class`: analyse only the grains of this size class of a graded
    /// log (MODEL.md §18d), as a log of one class of diameter `d_i`; the
    /// MPT stage only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub class: Option<u8>,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            bin_width: 0.25,
            range: (0.0, 12.0),
            skip: 0.0,
            window: 1.0,
            ref_height: 4.1,
            height_origin: HeightOrigin::Centres,
            stages: vec!["spt", "mpt"],
            snapshot_at: 1.0,
            snapshot_every: 0.01,
            trajectory_grains: 3,
            trajectory_span: 1.0,
            class: None,
        }
    }
}

impl Options {
    /// Checks the options (ranges, finiteness) and builds the height bins
    /// from them: the one check, made by `analyse_log` before it opens a log.
    pub fn validate(&self) -> Result<accumulate::Bins, AnalysisError> {
        let bad = |s: String| Err(AnalysisError::Options(s));
        for (name, v) in [
            ("--skip", self.skip),
            ("--window", self.window),
            ("--ref-height", self.ref_height),
            ("--snapshot-at", self.snapshot_at),
            ("--snapshot-every", self.snapshot_every),
            ("--trajectory-span", self.trajectory_span),
        ] {
            if !v.is_finite() {
                return bad(format!("{name} must be a finite number, got {v}"));
            }
        }
        if self.skip < 0.0 {
            return bad(format!("--skip must be ≥ 0 s, got {}", self.skip));
        }
        if self.window <= 0.0 {
            return bad(format!("--window must be > 0 s, got {}", self.window));
        }
        if self.snapshot_every <= 0.0 || self.trajectory_span <= 0.0 {
            return bad("--snapshot-every and --trajectory-span must be > 0 s".into());
        }
        if self.stages.is_empty() {
            return bad("no stage selected".into());
        }
        if self.class.is_some() && self.stages != [Stage::Mpt.name()] {
            return bad(
                "--by class analyses the MPT stage only (the SPT stage's grain has no class): use --stage mpt or leave --stage out".into(),
            );
        }
        accumulate::Bins::new(self.range.0, self.range.1, self.bin_width)
            .map_err(AnalysisError::Options)
    }

    /// The selected stages.
    pub fn stage_list(&self) -> Vec<Stage> {
        self.stages
            .iter()
            .filter_map(|s| Stage::from_name(s))
            .collect()
    }

    /// One line for figure captions.
    pub fn caption(&self, zero_levels: &str) -> String {
        format!(
            "bins {} d over {}:{} d, origin {}{}, skip {} s, window {} s, ref {} d",
            self.bin_width,
            self.range.0,
            self.range.1,
            self.height_origin.name(),
            zero_levels,
            self.skip,
            self.window,
            self.ref_height
        )
    }
}

/// The few config values the analyser relies on (from `bedload.run`'s config).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RunParams {
    /// Grain diameter, m.
    pub d: f64,
    /// Time step, s.
    pub dt: f64,
    /// Depth of the log-law zero level below the crests, in d.
    pub zero_level: f64,
    /// Shear velocity, m/s.
    pub u_star: f64,
}

impl RunParams {
    /// The parameters of the logged config.
    pub fn from_config(c: &Config) -> Result<RunParams, AnalysisError> {
        let p = RunParams {
            d: c.particle.diameter,
            dt: c.time.dt,
            zero_level: c.flow.zero_level,
            u_star: c.flow.shear_velocity,
        };
        let positive = |v: f64| v > 0.0 && v.is_finite();
        if !(positive(p.d) && positive(p.dt) && positive(p.u_star) && p.zero_level.is_finite()) {
            return Err(AnalysisError::Config(format!(
                "particle.diameter ({}), time.dt ({}) and flow.shear_velocity ({}) must be positive and flow.zero_level ({}) finite",
                p.d, p.dt, p.u_star, p.zero_level
            )));
        }
        Ok(p)
    }
}

/// Errors of the analysis.
#[derive(Debug, thiserror::Error)]
pub enum AnalysisError {
    /// The file could not be read.
    #[error(transparent)]
    Read(#[from] ReadError),
    /// `bedload.run` is missing or wrong.
    #[error(transparent)]
    Run(#[from] RunRecordError),
    /// The config lacks a value the analyser needs.
    #[error("bad config in bedload.run: {0}")]
    Config(String),
    /// A message does not decode.
    #[error("cannot decode {topic} message at log_time {log_time} ns: {what}")]
    Decode {
        /// Topic.
        topic: String,
        /// log_time, ns.
        log_time: u64,
        /// The decoder's complaint.
        what: String,
    },
    /// A metadata record's value does not parse.
    #[error(transparent)]
    Meta(#[from] MetaError),
    /// `bedload.grains` cannot be used.
    #[error("bad bedload.grains record: {0}")]
    Grains(String),
    /// Bad options.
    #[error("bad option: {0}")]
    Options(String),
    /// A data message arrived before `bedload.run`.
    #[error("{0} message before the bedload.run metadata; cannot analyse without the config")]
    MessageBeforeRun(String),
    /// Writing the outputs failed.
    #[error("cannot write {path}: {what}")]
    Output {
        /// The file.
        path: String,
        /// What failed.
        what: String,
    },
}

/// The result of one log.
#[derive(Debug, Clone)]
pub struct LogResult {
    /// The file.
    pub path: PathBuf,
    /// A short unique label (the file name) for tables and figures.
    pub label: String,
    /// File size, bytes.
    pub file_len: u64,
    /// Header `library`.
    pub library: Option<String>,
    /// `bedload.run`.
    pub run: RunRecord,
    /// The parameters read from the config.
    pub params: RunParams,
    /// The parameters of MODEL.md §12–§14 (absent in older logs).
    pub flow_params: Option<flow::FlowParams>,
    /// `bedload.sizing`, if present.
    pub sizing: Option<SizingRecord>,
    /// `bedload.grains` (MODEL.md §18d; logs of more than one class).
    pub grains: Option<crate::log::metadata::GrainsRecord>,
    /// `bedload.stage.*` records.
    pub stage_meta: BTreeMap<&'static str, StageRecord>,
    /// Where the file is cut, if it is.
    pub truncation: Option<Truncation>,
    /// Per stage (only stages selected and present).
    pub stages: Vec<StageResult>,
    /// Warnings (also printed by the CLI).
    pub warnings: Vec<String>,
}

impl LogResult {
    /// The result of a stage, if analysed.
    pub fn stage(&self, s: Stage) -> Option<&StageResult> {
        self.stages.iter().find(|r| r.stage == s)
    }
    /// `q_B` of the sizing, m²/s, if recorded.
    pub fn sizing_q_b(&self) -> Option<f64> {
        self.sizing.as_ref()?.q_b
    }
}
