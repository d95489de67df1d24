//! `--merge`: the task manifests of a sweep joined into `manifest.csv`,
//! checked against the plan. Every entry 0…N−1 must have exactly one task
//! manifest with one row of its case, seed and overrides, and a row `ok`
//! must have a complete log of the entry's config. Task manifests of no
//! entry (a plan that shrank, a stray name) are left out and named.

use std::path::{Path, PathBuf};

use anyhow::Context;

use super::manifest::{self, Row, Status};
use super::task::{inspect, LogCheck};
use super::{task_manifest, Entry};

/// What a merge found.
#[derive(Debug, Default)]
pub struct MergeReport {
    /// Rows of the entries whose task ended (ok or not), in grid order:
    /// what `manifest.csv` holds.
    pub rows: Vec<Row>,
    /// Entries without a usable task manifest, and why.
    pub missing: Vec<(usize, String)>,
    /// Entries whose task ended without a complete log, and why.
    pub failed: Vec<(usize, String)>,
    /// Task manifests of no entry of the plan, and why they were left out.
    pub stale: Vec<(PathBuf, String)>,
}

impl MergeReport {
    /// Every entry has a complete log.
    pub fn complete(&self) -> bool {
        self.missing.is_empty() && self.failed.is_empty()
    }

    /// The entries to run again, as a Slurm `--array` list (`2,5-7,17`).
    pub fn to_rerun(&self) -> String {
        let mut ks: Vec<usize> = self
            .missing
            .iter()
            .chain(&self.failed)
            .map(|(k, _)| *k)
            .collect();
        ks.sort_unstable();
        ks.dedup();
        array_list(&ks)
    }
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

/// Check the one task manifest of `entry`: its row, or why it is missing.
fn entry_row(entry: &Entry, path: &Path) -> Result<Row, String> {
    if !path.exists() {
        return Err(format!("no {}", path.display()));
    }
    let rows = manifest::read(path).map_err(|e| e.to_string())?;
    let [row] = &rows[..] else {
        return Err(format!(
            "{} has {} rows, expected one",
            path.display(),
            rows.len()
        ));
    };
    let want = entry.overrides_field();
    if row.task != entry.index
        || row.case != entry.case
        || row.seed != entry.seed
        || row.overrides != want
    {
        return Err(format!(
            "{} is of another plan: entry {} {} seed {} [{}], the plan's is {} seed {} [{}]",
            path.display(),
            row.task,
            row.case,
            row.seed,
            row.overrides,
            entry.case,
            entry.seed,
            want
        ));
    }
    Ok(row.clone())
}

/// Merge the task manifests in `out` for `entries` (the plan's grid) and
/// write `manifest.csv` there.
pub fn merge(entries: &[Entry], out: &Path) -> anyhow::Result<MergeReport> {
    let mut report = MergeReport::default();
    for entry in entries {
        let path = task_manifest(out, entry.index);
        let row = match entry_row(entry, &path) {
            Ok(row) => row,
            Err(why) => {
                report.missing.push((entry.index, why));
                continue;
            }
        };
        match row.status {
            Status::Ok => match inspect(entry) {
                LogCheck::Complete(_) => {}
                LogCheck::Missing => report.failed.push((
                    entry.index,
                    format!("its log {} is missing", entry.log.display()),
                )),
                LogCheck::Unfinished(why) | LogCheck::Other(why) => report.failed.push((
                    entry.index,
                    format!("its log {}: {why}", entry.log.display()),
                )),
            },
            s => report
                .failed
                .push((entry.index, format!("{}: {}", s.as_str(), row.note))),
        }
        report.rows.push(row);
    }
    for dirent in
        std::fs::read_dir(out).with_context(|| format!("cannot read {}", out.display()))?
    {
        let path = dirent?.path();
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
    let path = out.join("manifest.csv");
    manifest::write(&path, &report.rows)?;
    Ok(report)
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
