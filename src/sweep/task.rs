//! One grid entry: reuse its log if it is complete and of the entry's
//! config, else record it (again), and describe it as a manifest row.

use std::io::BufWriter;
use std::path::Path;
use std::time::Instant;

use super::manifest::{Row, Status};
use super::Entry;
use crate::config::Config;
use crate::log::complete::{check, Completeness, Problem};
use crate::log::metadata::{EndRecord, MetaRecord, SizingRecord};
use crate::log::run::check_run;
use crate::log::topics::{seconds, Stage, META_END, META_RUN, META_SIZING};
use crate::log::writer::LogWriter;
use crate::output::{Output, OutputError};
use crate::physics::system::System;
use crate::record::{record, RecordError, RecordHooks, RunSummary, StageCounts};

/// What is at an entry's log path.
#[derive(Debug)]
pub enum LogCheck {
    /// No file.
    Missing,
    /// A complete log of the entry's config: its row, rebuilt from the
    /// log's metadata (`wall_s` empty).
    Complete(Box<Row>),
    /// A log to redo: cut, interrupted or failed (why).
    Unfinished(String),
    /// A complete log of another config (why): replaced only with `--force`.
    Other(String),
}

/// Look at the log of `entry` (its footer, summary and metadata only).
pub fn inspect(entry: &Entry) -> LogCheck {
    let path = &entry.log;
    if !path.exists() {
        return LogCheck::Missing;
    }
    // the one reading of "complete" (as info, analyse and the merge)
    let md = match check(path) {
        Ok(Completeness::Complete(f)) => f.metadata,
        Ok(Completeness::Incomplete {
            problem: Problem::NotMcap,
            why,
            ..
        }) => return LogCheck::Other(format!("it is not a bedload log: {why}")),
        Ok(Completeness::Incomplete {
            problem: Problem::Cut,
            why,
            ..
        }) => return LogCheck::Unfinished(format!("it was cut before it was finished: {why}")),
        Ok(Completeness::Incomplete { why, .. }) => {
            return LogCheck::Unfinished(format!("it is not a complete log: {why}"))
        }
        Err(e) => return LogCheck::Unfinished(format!("it cannot be read ({e})")),
    };
    let Some(run) = md.get(META_RUN) else {
        return LogCheck::Other("it has no bedload.run metadata: not a bedload log".into());
    };
    let same = check_run(Some(run))
        .and_then(|r| r.typed_config::<Config>())
        .is_ok_and(|c| c == entry.config);
    if !same {
        return LogCheck::Other(
            "it holds a run of another config (its bedload.run differs from this entry's)".into(),
        );
    }
    if let Some(why) = crate::log::verify::damage(path) {
        // damaged inside: never reused, never `ok`
        return LogCheck::Unfinished(format!("it is damaged: {why}"));
    }
    let end = match md.get(META_END).map(EndRecord::from_map).transpose() {
        Ok(e) => e.unwrap_or_default(),
        Err(e) => return LogCheck::Unfinished(format!("its bedload.end cannot be read ({e})")),
    };
    let sizing = match md.get(META_SIZING).map(SizingRecord::from_map).transpose() {
        Ok(z) => z.unwrap_or_default(),
        Err(e) => return LogCheck::Unfinished(format!("its bedload.sizing cannot be read ({e})")),
    };
    if end.completed() {
        LogCheck::Complete(Box::new(row_from_metadata(entry, &sizing, &end)))
    } else {
        LogCheck::Unfinished(match end.run.error {
            Some(e) => format!("its run failed ({e})"),
            None => "its run was stopped early (bedload.end completed = false)".into(),
        })
    }
}

/// A row with the entry's identity and the given status, no results.
fn bare_row(entry: &Entry, status: Status, wall_s: Option<f64>, note: String) -> Row {
    Row {
        task: entry.index,
        case: entry.case.clone(),
        seed: entry.seed,
        log: entry.log.display().to_string(),
        status,
        wall_s,
        q_b: None,
        mean_u_spt: None,
        n_particles: None,
        length: None,
        n_bed: None,
        implied_q_b: None,
        spt_bed_contacts: None,
        spt_stops: None,
        mpt_bed_contacts: None,
        mpt_stops: None,
        mpt_collisions: None,
        mpt_multi_steps: None,
        overrides: entry.overrides_field(),
        note,
    }
}

/// The row of a complete log, from its `bedload.sizing` and `bedload.end`.
fn row_from_metadata(entry: &Entry, z: &SizingRecord, end: &EndRecord) -> Row {
    let mut row = bare_row(entry, Status::Ok, None, String::new());
    row.q_b = z.q_b;
    row.mean_u_spt = z.mean_u_spt;
    row.n_particles = z.n_particles.map(u64::from);
    row.length = z.length;
    row.n_bed = z.n_bed.map(u64::from);
    row.implied_q_b = z.implied_q_b;
    let spt = end.stages.get(&Stage::Spt).cloned().unwrap_or_default();
    let mpt = end.stages.get(&Stage::Mpt).cloned().unwrap_or_default();
    row.spt_bed_contacts = spt.bed_contacts;
    row.spt_stops = spt.stops;
    row.mpt_bed_contacts = mpt.bed_contacts;
    row.mpt_stops = mpt.stops;
    row.mpt_collisions = mpt.collisions;
    row.mpt_multi_steps = mpt.multi_steps;
    row
}

/// The row of a recording that returned.
fn row_from_summary(entry: &Entry, s: &RunSummary, wall_s: f64, stopped_by: &str) -> Row {
    let (status, note) = if s.completed() {
        (Status::Ok, String::new())
    } else {
        let (stage, t) = match &s.mpt {
            Some(m) if s.spt.completed => ("mpt", m.t_end),
            _ => ("spt", s.spt.t_end),
        };
        (
            Status::Interrupted,
            format!(
                "stopped by {stopped_by} in the {stage} stage at t = {} s",
                seconds(t)
            ),
        )
    };
    let mut row = bare_row(entry, status, Some(wall_s), note);
    if let Some(z) = s.sizing {
        row.q_b = Some(z.q_b);
        row.mean_u_spt = Some(z.mean_u_spt);
        row.n_particles = Some(z.n_particles as u64);
        row.length = Some(z.length);
        row.n_bed = Some(z.n_bed as u64);
        row.implied_q_b = Some(z.implied_q_b);
    }
    row.spt_bed_contacts = Some(s.spt.totals.bed_contacts);
    row.spt_stops = Some(s.spt.stops);
    if let Some(m) = &s.mpt {
        row.mpt_bed_contacts = Some(m.totals.bed_contacts);
        row.mpt_stops = Some(m.stops);
        row.mpt_collisions = Some(m.totals.collisions);
        row.mpt_multi_steps = Some(m.totals.multi_steps);
    }
    row
}

/// What became of an entry.
#[derive(Debug)]
pub struct EntryOutcome {
    /// Its manifest row.
    pub row: Row,
    /// What was done, for the user: reused, redone and why, or nothing.
    pub action: Option<String>,
    /// The log was complete and of the entry's config, and was kept.
    pub reused: bool,
    /// Nothing was done: another process is recording this entry's log
    /// (the row says who).
    pub busy: bool,
    /// A running marker was written (at the path given to [`run_entry`]).
    pub marked: bool,
    /// A rerun (`--force`) stopped early over a complete run: the complete
    /// log was kept (the row is its) and the rerun's log is here.
    pub kept_earlier: Option<std::path::PathBuf>,
}

/// Write the running marker of a task: its Slurm job, host, pid and start.
fn write_marker(path: &Path) -> Result<(), OutputError> {
    let job = match (
        std::env::var("SLURM_ARRAY_JOB_ID"),
        std::env::var("SLURM_ARRAY_TASK_ID"),
    ) {
        (Ok(j), Ok(t)) => format!("{j}_{t}"),
        _ => std::env::var("SLURM_JOB_ID").unwrap_or_else(|_| "none".into()),
    };
    let since = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let text = format!(
        "job={job}\nhost={}\npid={}\nstarted={since}\n",
        crate::output::hostname(),
        std::process::id()
    );
    crate::output::write_whole(path, text.as_bytes())
}

struct Hooks<'a> {
    stop: &'a (dyn Fn() -> Option<&'static str> + Sync),
    stopped_by: Option<&'static str>,
}

impl RecordHooks for Hooks<'_> {
    fn stage_started(&mut self, _: Stage, _: u64) {}
    fn keep_going(&mut self, _: Stage, _: &System) -> bool {
        self.stopped_by = (self.stop)();
        self.stopped_by.is_none()
    }
    fn stage_finished(&mut self, _: Stage, _: &StageCounts) {}
}

/// Reuse or record the log of `entry`. `stop` is asked after every step
/// and names what asked to stop (e.g. `SIGTERM`); `previous` is the entry's
/// row from an earlier task manifest, whose wall time a reused log keeps.
/// With `force` the log is recorded again whatever is there. The log is
/// written as `LOG.partial` and renamed into place when finished; if
/// another process is writing it, nothing is done (`busy`). Once the log
/// is locked, a running marker is written at `marker` if given (the
/// caller removes it when its task manifest is written).
pub fn run_entry(
    entry: &Entry,
    force: bool,
    stop: &(dyn Fn() -> Option<&'static str> + Sync),
    previous: Option<&Row>,
    marker: Option<&Path>,
) -> EntryOutcome {
    let mut action = None;
    let done = |row, action, busy| EntryOutcome {
        row,
        action,
        reused: false,
        busy,
        marked: false,
        kept_earlier: None,
    };
    if !force {
        match inspect(entry) {
            LogCheck::Missing => {}
            LogCheck::Complete(mut row) => {
                row.wall_s = previous
                    .filter(|p| p.status == Status::Ok && p.task == entry.index)
                    .and_then(|p| p.wall_s);
                row.note = "reused: the log was complete and of this config".into();
                let msg = format!(
                    "{}: reused (complete, and of this entry's config)",
                    entry.log.display()
                );
                return EntryOutcome {
                    reused: true,
                    ..done(*row, Some(msg), false)
                };
            }
            LogCheck::Unfinished(why) => {
                action = Some(format!("{}: recorded again: {why}", entry.log.display()));
            }
            LogCheck::Other(why) => {
                let note = format!(
                    "{} exists and was kept: {why}; pass --force to replace it, or choose another --out",
                    entry.log.display()
                );
                return done(bare_row(entry, Status::Error, None, note), None, false);
            }
        }
    }
    let started = Instant::now();
    let mut hooks = Hooks {
        stop,
        stopped_by: None,
    };
    // the sweep decided to record: replace what is there (also a partial
    // file a killed task left), unless another process is writing it now
    let mut out = match Output::create(&entry.log, true) {
        Ok(o) => o,
        Err(e) => {
            let busy = matches!(e, OutputError::Busy { .. });
            return done(
                bare_row(entry, Status::Error, None, e.to_string()),
                action,
                busy,
            );
        }
    };
    out.keep_on_failure();
    let file = match out.writer() {
        Ok(f) => f,
        Err(e) => {
            return done(
                bare_row(entry, Status::Error, None, e.to_string()),
                action,
                false,
            )
        }
    };
    let marked = marker.is_some_and(|m| write_marker(m).is_ok());
    let opts = entry.config.log.writer_options();
    let result = LogWriter::new(BufWriter::with_capacity(1 << 20, file), &opts)
        .map_err(RecordError::Sink)
        .and_then(|log| record(&entry.config, "sweep", log, &mut hooks));
    let wall = (started.elapsed().as_secs_f64() * 1e3).round() / 1e3;
    let partial = out.partial().display().to_string();
    let mut kept_earlier = None;
    let row = match result {
        Ok((s, w)) if s.completed() => {
            drop(w);
            match out.commit() {
                Ok(()) => row_from_summary(entry, &s, wall, ""),
                Err(e) => bare_row(entry, Status::Error, Some(wall), e.to_string()),
            }
        }
        Ok((s, w)) => {
            // stopped: a complete run at the log's path stays there
            drop(w);
            let by = hooks.stopped_by.unwrap_or("a stop request");
            let keep = crate::log::ended::holds_complete_run(&entry.log);
            match out.commit_ended_early(keep) {
                Ok(at) if at != entry.log => {
                    let stopped = row_from_summary(entry, &s, wall, by);
                    let mut row = match inspect(entry) {
                        LogCheck::Complete(row) => *row,
                        _ => bare_row(entry, Status::Error, None, String::new()),
                    };
                    row.note = format!(
                        "the earlier complete log was kept; a rerun of it was {}, its log is {}",
                        stopped.note,
                        at.display()
                    );
                    kept_earlier = Some(at);
                    row
                }
                Ok(_) => row_from_summary(entry, &s, wall, by),
                Err(e) => bare_row(entry, Status::Error, Some(wall), e.to_string()),
            }
        }
        Err(e @ RecordError::Sink(_)) => {
            drop(out);
            let note = format!("{e}; what was written is left in {partial}");
            bare_row(entry, Status::Error, Some(wall), note)
        }
        Err(e) => {
            // a physics error: the file is finished and says why (beside a
            // complete run, which stays)
            let keep = crate::log::ended::holds_complete_run(&entry.log);
            let note = match out.commit_ended_early(keep) {
                Ok(at) if at != entry.log => format!(
                    "{e}; its log is {}, the earlier complete log {} was kept",
                    at.display(),
                    entry.log.display()
                ),
                Ok(_) => e.to_string(),
                Err(c) => format!("{e}; {c}"),
            };
            bare_row(entry, Status::Error, Some(wall), note)
        }
    };
    EntryOutcome {
        marked,
        kept_earlier,
        ..done(row, action, false)
    }
}
