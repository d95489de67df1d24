//! `--merge`: the task manifests of a sweep joined into `manifest.csv`,
//! checked against the plan. Every entry 0…N−1 must have exactly one task
//! manifest with one row of its case, seed and overrides, and a row `ok`
//! must have a complete log of the entry's config (the one reading of
//! "complete", [`crate::log::complete`]). A row the merge finds failed is
//! written as `error`, never `ok`. An entry without a task manifest is
//! named as running (its task's marker, and its log's partial file locked),
//! dead, or not started; an entry whose plan row changed (other overrides,
//! a log of another config) is named as changed, with the command that
//! records it again. Task manifests of no entry (a plan that shrank, a
//! stray name) are left out and named.

use std::path::{Path, PathBuf};

use super::manifest::{Row, Status};
use super::task::{inspect, LogCheck};
use super::{running_marker, task_manifest, Entry, SweepError};
use crate::output::{describe_partial, partial_state, PartialState};

/// What a merge found.
#[derive(Debug, Default)]
pub struct MergeReport {
    /// Rows of the entries whose task ended (ok or not), in grid order:
    /// what `manifest.csv` holds (a row found failed says `error`).
    pub rows: Vec<Row>,
    /// Entries without a usable task manifest, and why (running, dead, not
    /// started).
    pub missing: Vec<(usize, String)>,
    /// Entries whose task ended without a complete log, and why.
    pub failed: Vec<(usize, String)>,
    /// Entries whose plan row changed since their task ran (they record
    /// again only with `--force`), and why.
    pub changed: Vec<(usize, String)>,
    /// Remarks on complete entries (a later run of one that died, its
    /// partial file left beside the complete log).
    pub notes: Vec<(usize, String)>,
    /// Task manifests of no entry of the plan, and why they were left out.
    pub stale: Vec<(PathBuf, String)>,
}

impl MergeReport {
    /// Every entry has a complete log.
    pub fn complete(&self) -> bool {
        self.missing.is_empty() && self.failed.is_empty() && self.changed.is_empty()
    }

    /// The entries to run again, as a Slurm `--array` list (`2,5-7,17`).
    pub fn to_rerun(&self) -> String {
        list(self.missing.iter().chain(&self.failed))
    }

    /// The changed entries, to run again with `--force`.
    pub fn to_force(&self) -> String {
        list(self.changed.iter())
    }
}

fn list<'a>(it: impl Iterator<Item = &'a (usize, String)>) -> String {
    let mut ks: Vec<usize> = it.map(|(k, _)| *k).collect();
    ks.sort_unstable();
    ks.dedup();
    array_list(&ks)
}

/// Sorted, distinct indexes as a Slurm array list: runs of three or more
/// as `a-b`.
pub fn array_list(ks: &[usize]) -> String {
    let mut parts = Vec::new();
    let mut i = 0;
    while i < ks.len() {
        let mut j = i;
        while j + 1 < ks.len() && ks[j + 1] == ks[j] + 1 {
            j += 1;
        }
        match j - i {
            0 => parts.push(ks[i].to_string()),
            1 => parts.push(format!("{},{}", ks[i], ks[j])),
            _ => parts.push(format!("{}-{}", ks[i], ks[j])),
        }
        i = j + 1;
    }
    parts.join(",")
}

/// Why an entry has no usable row.
enum NoRow {
    /// No task manifest, or an unreadable one.
    Missing(String),
    /// A row of this entry's task, case and seed under other overrides.
    Changed(String),
}

/// Check the one task manifest of `entry`: its row, or why there is none.
fn entry_row(entry: &Entry, path: &Path, out: &Path) -> Result<Row, NoRow> {
    if !path.exists() {
        return Err(NoRow::Missing(no_manifest(entry, path, out)));
    }
    let rows = super::manifest::read(path).map_err(|e| NoRow::Missing(e.to_string()))?;
    let [row] = &rows[..] else {
        return Err(NoRow::Missing(format!(
            "{} has {} rows, expected one",
            path.display(),
            rows.len()
        )));
    };
    let want = entry.overrides_field();
    if row.task == entry.index
        && row.case == entry.case
        && row.seed == entry.seed
        && row.overrides != want
    {
        return Err(NoRow::Changed(format!(
            "the plan changed its overrides: {} has [{}], the plan now [{want}]",
            path.display(),
            row.overrides
        )));
    }
    if row.task != entry.index || row.case != entry.case || row.seed != entry.seed {
        return Err(NoRow::Missing(format!(
            "{} is of another plan: entry {} {} seed {} [{}], the plan's is {} seed {} [{}]",
            path.display(),
            row.task,
            row.case,
            row.seed,
            row.overrides,
            entry.case,
            entry.seed,
            want
        )));
    }
    Ok(row.clone())
}

/// The running marker's fields (`job`, `host`, `pid`, `started`).
fn marker_fields(path: &Path) -> Option<Vec<(String, String)>> {
    let text = std::fs::read_to_string(path).ok()?;
    Some(
        text.lines()
            .filter_map(|l| l.split_once('='))
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect(),
    )
}

/// Whether a process `pid` runs on this host.
fn alive_here(pid: &str) -> bool {
    !pid.is_empty() && Path::new("/proc").join(pid).exists()
}

/// What is known of a run of `entry` from its running marker and its log's
/// partial file: running, dead, or nothing (`None`).
fn run_state(entry: &Entry, out: &Path) -> Option<(bool, String)> {
    let marker = running_marker(out, entry.index);
    let fields = marker_fields(&marker);
    let partial = partial_state(&entry.log);
    let get = |k: &str| {
        fields
            .iter()
            .flatten()
            .find(|(f, _)| f == k)
            .map_or("?".to_string(), |(_, v)| v.clone())
    };
    let who = format!(
        "job {} on host {} (pid {})",
        get("job"),
        get("host"),
        get("pid")
    );
    match (&fields, partial) {
        (_, PartialState::Writing(by)) => {
            Some((true, format!("running: its log is being written by {by}")))
        }
        (None, PartialState::None) => None,
        (None, PartialState::Left) => {
            Some((false, describe_partial(&entry.log).unwrap_or_default()))
        }
        (Some(_), p) => {
            let here = get("host") == crate::output::hostname();
            let left = match p {
                PartialState::Left => {
                    format!("; {}", describe_partial(&entry.log).unwrap_or_default())
                }
                _ => String::new(),
            };
            if here && !alive_here(&get("pid")) {
                Some((
                    false,
                    format!(
                        "its run died without finishing: {who} left {} and no longer runs{left}",
                        marker.display()
                    ),
                ))
            } else if here {
                Some((
                    true,
                    format!("running: {who}, started at {} (Unix time)", get("started")),
                ))
            } else {
                Some((
                    true,
                    format!(
                        "started as {who} at {} (Unix time) and not ended, or died there: cannot tell from {}{left}",
                        get("started"),
                        crate::output::hostname()
                    ),
                ))
            }
        }
    }
}

/// Why an entry has no task manifest: running, dead, or never started.
fn no_manifest(entry: &Entry, path: &Path, out: &Path) -> String {
    match run_state(entry, out) {
        Some((_, state)) => format!("no {} yet; {state}", path.display()),
        None => format!(
            "no {} (the task has not run, or was cancelled before it started)",
            path.display()
        ),
    }
}

/// Check the task manifests in `out` for `entries` (the plan's grid); the
/// report holds the rows `manifest.csv` gets (written by the caller, after
/// printing the report: [`super::manifest::write`]).
pub fn merge(entries: &[Entry], out: &Path) -> Result<MergeReport, SweepError> {
    let mut report = MergeReport::default();
    for entry in entries {
        let path = task_manifest(out, entry.index);
        let mut row = match entry_row(entry, &path, out) {
            Ok(row) => row,
            Err(NoRow::Missing(why)) => {
                // No task manifest, but the entry's log is complete, of its
                // config and undamaged (a local sweep's log, or a task's
                // whose manifest was lost): its row is rebuilt from the
                // log, as a task that reuses it does, so that a merge never
                // drops a complete run from manifest.csv.
                if !path.exists() {
                    if let LogCheck::Complete(row) = inspect(entry) {
                        let mut row = *row;
                        row.note = format!(
                            "no {}: the row is rebuilt from the complete log",
                            path.display()
                        );
                        report.notes.push((entry.index, row.note.clone()));
                        report.rows.push(row);
                        continue;
                    }
                }
                report.missing.push((entry.index, why));
                continue;
            }
            Err(NoRow::Changed(why)) => {
                report.changed.push((entry.index, why));
                continue;
            }
        };
        match row.status {
            Status::Ok => match inspect(entry) {
                LogCheck::Complete(_) => {
                    if let Some(s) = crate::output::describe_stopped(&entry.log) {
                        report.notes.push((entry.index, format!("complete; {s}")));
                    }
                    if let Some((_, state)) = run_state(entry, out) {
                        report
                            .notes
                            .push((entry.index, format!("complete; a later run of it: {state}")));
                    }
                }
                LogCheck::Missing => {
                    let why = format!("its log {} is missing", entry.log.display());
                    fail(&mut report, &mut row, entry.index, why);
                }
                LogCheck::Unfinished(why) => {
                    let why = format!("its log {}: {why}", entry.log.display());
                    fail(&mut report, &mut row, entry.index, why);
                }
                LogCheck::Other(why) => {
                    let why = format!(
                        "its log {}: {why} (the plan's entry changed since it was recorded?)",
                        entry.log.display()
                    );
                    row.status = Status::Error;
                    row.note = why.clone();
                    report.changed.push((entry.index, why));
                }
            },
            s => {
                let why = format!("{}: {}", s.as_str(), row.note);
                if row.note.contains("pass --force") {
                    report.changed.push((entry.index, why));
                } else {
                    report.failed.push((entry.index, why));
                }
            }
        }
        report.rows.push(row);
    }
    let dir = std::fs::read_dir(out).map_err(|source| SweepError::Read {
        what: "sweep directory",
        path: out.display().to_string(),
        source,
    })?;
    for dirent in dir {
        let path = match dirent {
            Ok(d) => d.path(),
            Err(source) => {
                return Err(SweepError::Read {
                    what: "sweep directory",
                    path: out.display().to_string(),
                    source,
                })
            }
        };
        let name = path
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or_default();
        let Some(k) = name
            .strip_prefix("manifest-task-")
            .and_then(|r| r.strip_suffix(".csv"))
        else {
            continue;
        };
        let why = match k.parse::<usize>() {
            Ok(n) if n < entries.len() && name == format!("manifest-task-{n}.csv") => continue,
            Ok(n) if n < entries.len() => {
                format!("not the name of entry {n}'s task manifest (manifest-task-{n}.csv)")
            }
            Ok(n) => format!(
                "entry {n} is not in the plan (it has {} entries, 0 to {})",
                entries.len(),
                entries.len().saturating_sub(1)
            ),
            Err(_) => "not a task number".to_string(),
        };
        report.stale.push((path, why));
    }
    report.stale.sort();
    Ok(report)
}

/// A row `ok` whose log the merge found wanting: reported failed, and
/// written as `error` with the reason.
fn fail(report: &mut MergeReport, row: &mut Row, k: usize, why: String) {
    row.status = Status::Error;
    row.note = why.clone();
    report.failed.push((k, why));
}

#[cfg(test)]
mod tests {
    use super::array_list;

    #[test]
    fn array_lists_join_runs() {
        assert_eq!(array_list(&[]), "");
        assert_eq!(array_list(&[2, 5, 17]), "2,5,17");
        assert_eq!(array_list(&[0, 1, 2, 3, 7, 8, 10]), "0-3,7,8,10");
    }
}
