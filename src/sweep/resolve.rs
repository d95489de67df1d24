//! A manifest means its own files: the `log` of a row is found relative to
//! the manifest's folder, never the current directory, and must be the log
//! the row describes (its seed and sizing).

use std::path::{Path, PathBuf};

use super::manifest::{read, ManifestError, Row, Status};
use crate::log::complete::{check, Completeness};
use crate::log::metadata::{MetaRecord, SizingRecord};
use crate::log::topics::{META_RUN, META_SIZING};

/// A log of a manifest row `ok`, as found.
#[derive(Debug, Clone, PartialEq)]
pub struct ManifestLog {
    /// The file, resolved against the manifest's folder.
    pub path: PathBuf,
    /// The row's `log` column, as written.
    pub written: String,
    /// The row's line in the manifest (1 = the first row after the header).
    pub row: usize,
    /// The row's task, case and seed.
    pub task: usize,
    /// The row's case.
    pub case: String,
    /// The row's seed.
    pub seed: u64,
}

/// The file a row's `log` names: an absolute path as it is; a relative one
/// against the manifest's folder (`base`), or, as `bedload sweep --out DIR`
/// writes `DIR/NAME.mcap` beside its manifest, its file name there.
fn locate(base: &Path, written: &Path) -> Option<PathBuf> {
    if written.is_absolute() {
        return written.is_file().then(|| written.to_path_buf());
    }
    let joined = base.join(written);
    if joined.is_file() {
        return Some(joined);
    }
    written
        .file_name()
        .map(|n| base.join(n))
        .filter(|b| b.is_file())
}

/// Why the complete log at `path` is not the one `row` describes (its seed,
/// or the sizing the row recorded); `None` if it is, or if it is not a
/// complete file (the analysis reports that).
fn not_the_rows(path: &Path, row: &Row) -> Option<String> {
    let Ok(Completeness::Complete(f)) = check(path) else {
        return None;
    };
    let mut differs = Vec::new();
    let seed = f.metadata.get(META_RUN).and_then(|m| m.get("seed"));
    if let Some(s) = seed {
        if s.trim() != row.seed.to_string() {
            differs.push(format!("seed {s}, the row's {}", row.seed));
        }
    }
    if let Some(z) = f
        .metadata
        .get(META_SIZING)
        .and_then(|m| SizingRecord::from_map(m).ok())
    {
        let n = z.n_particles.map(u64::from);
        if let (Some(a), Some(b)) = (n, row.n_particles) {
            if a != b {
                differs.push(format!("N = {a}, the row's {b}"));
            }
        }
        if let (Some(a), Some(b)) = (z.q_b, row.q_b) {
            if a != b {
                differs.push(format!("q_B = {a} m²/s, the row's {b}"));
            }
        }
    }
    (!differs.is_empty()).then(|| differs.join(", "))
}

/// The logs of the rows `ok` of the manifest at `manifest`, in order, each
/// found relative to the manifest's folder and checked to be the row's.
pub fn ok_rows(manifest: &Path) -> Result<Vec<ManifestLog>, ManifestError> {
    let rows = read(manifest)?;
    let base = manifest.parent().unwrap_or(Path::new(""));
    let bad = |what: String| ManifestError::Csv {
        path: manifest.display().to_string(),
        what,
    };
    let mut logs = Vec::new();
    for (k, row) in rows.iter().enumerate() {
        if row.status != Status::Ok {
            continue;
        }
        let written = PathBuf::from(row.log.trim());
        let Some(path) = locate(base, &written) else {
            let beside = written.file_name().map(|n| base.join(n));
            return Err(bad(format!(
                "row {} (task {}): log {} not found relative to the manifest's folder: neither {} nor {} is a file",
                k + 1,
                row.task,
                written.display(),
                base.join(&written).display(),
                beside.unwrap_or_default().display()
            )));
        };
        if let Some(why) = not_the_rows(&path, row) {
            return Err(bad(format!(
                "row {} (task {}, case {}, seed {}) names {}, found as {}, but that is not this row's log: it holds {why}",
                k + 1,
                row.task,
                row.case,
                row.seed,
                written.display(),
                path.display()
            )));
        }
        logs.push(ManifestLog {
            path,
            written: row.log.clone(),
            row: k + 1,
            task: row.task,
            case: row.case.clone(),
            seed: row.seed,
        });
    }
    if logs.is_empty() {
        return Err(bad("no row with status ok".into()));
    }
    Ok(logs)
}

/// The rows of the manifest at `manifest` that are not `ok`, one line each
/// (row, task, case, seed, status and note): logs an analysis of the
/// manifest leaves out, so its results are partial.
pub fn not_ok_rows(manifest: &Path) -> Vec<String> {
    let Ok(rows) = read(manifest) else {
        return Vec::new();
    };
    rows.iter()
        .enumerate()
        .filter(|(_, r)| r.status != Status::Ok)
        .map(|(k, r)| {
            format!(
                "row {} of {} (task {}, case {}, seed {}) is {}: {}",
                k + 1,
                manifest.display(),
                r.task,
                r.case,
                r.seed,
                r.status.as_str(),
                r.note
            )
        })
        .collect()
}

/// The logs of a `bedload sweep` manifest with their case: the `log`
/// column of the rows whose `status` is `ok`, found relative to the
/// manifest's folder (never the current directory) and checked to be the
/// rows' logs ([`ok_rows`]), so a manifest means its own
/// files from any directory.
pub fn ok_logs(manifest: &Path) -> Result<Vec<(PathBuf, String)>, ManifestError> {
    Ok(ok_rows(manifest)?
        .into_iter()
        .map(|l| (l.path, l.case))
        .collect())
}
