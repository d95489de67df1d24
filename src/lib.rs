//! `bedload`: the multiple-particle-tracing model of the bed-load layer
//! (Gotoh, Tsujimoto & Nakagawa), recorded into MCAP logs and analysed from them.
//!
//! A run is described by a [`Config`] (a preset, a TOML file, `key=value`
//! overrides; SI units). [`record()`] runs its single-particle stage, sizes
//! the control volume and runs the multiple-particle stage, writing every
//! step and every event into a [`LogWriter`]. A recorded log is read by
//! [`LogReader`] (message by message, in file order) and analysed by
//! [`analyse_log`] (existence probability, velocity profile, collision and
//! saltation statistics for the [`Options`] given), as often as one likes.
//!
//! The floors, from the bottom: [`formulas`] (the closed-form equations of
//! MODEL.md), [`physics`] (the model: grains, forces, bed, collisions,
//! stages; no I/O), [`config`] (the data) and [`plan`] (the physics built
//! from it), [`log`] (the MCAP format, knowing only its message types),
//! [`record`](mod@record) (the physics into a log), [`analysis`] (a log into tables and
//! figures, knowing only the log format) and [`sweep`] (many runs and their
//! manifest). The command line is the `bedload` binary's, not the
//! library's.
//!
//! Record a short run and read it back:
//!
//! ```
//! use bedload::log::reader::Item;
//! use bedload::{analyse_log, record, Config, LogReader, LogWriter, Options, Stage};
//!
//! // The paper's physics with 5 s of SPT and 1 s of MPT.
//! let cfg = Config::build("paper", None, &["spt.duration=5".into(), "mpt.duration=1".into()])?;
//! let dir = tempfile::tempdir()?;
//! let path = dir.path().join("run.mcap");
//! let log = LogWriter::new(std::fs::File::create(&path)?, &cfg.log.writer_options())?;
//! let (summary, _file) = record(&cfg, "paper", log, &mut ())?;
//! assert!(summary.completed());
//! let sizing = summary.sizing.expect("the SPT stage sized the MPT stage");
//!
//! // Every message of the log, in file order: one state per MPT step among them.
//! let mut reader = LogReader::open(&path)?;
//! let mut states = 0;
//! while let Some(item) = reader.next_item()? {
//!     if let Item::Message(m) = item {
//!         states += usize::from(m.channel.topic == "/mpt/state");
//!     }
//! }
//! let steps = (1.0 / cfg.time.dt).round() as usize;
//! assert_eq!(states, steps + 1); // step 0 and every step after it
//!
//! // The analysis of the same file: the MPT stage's existence probability
//! // (per unit height in d) and the samples above the range add up to 1.
//! let result = analyse_log(&path, 0, &Options::default(), false)?;
//! let mpt = result.stage(Stage::Mpt).expect("an MPT stage");
//! let bins = &mpt.profile.bins;
//! let inside: f64 = (0..bins.n).map(|i| mpt.profile.p(i) * bins.width).sum();
//! assert!((inside + mpt.profile.outside_fraction() - 1.0).abs() < 1e-9);
//! assert_eq!(sizing.n_particles as usize, mpt.max_particles);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#[cfg(feature = "analysis")]
pub mod analysis;
pub mod config;
pub mod formulas;
pub mod layouts;
pub mod limits;
pub mod log;
pub mod output;
pub mod physics;
pub mod plan;
pub mod record;
pub mod stage;
pub mod sweep;

/// The software name and version written into the header and metadata.
pub fn software() -> String {
    format!("bedload {}", env!("CARGO_PKG_VERSION"))
}

#[cfg(feature = "analysis")]
pub use analysis::{analyse_log, LogResult, Options};
pub use config::Config;
pub use log::reader::LogReader;
pub use log::topics::Stage;
pub use log::writer::LogWriter;
pub use record::{record, RecordHooks, RunSummary};
