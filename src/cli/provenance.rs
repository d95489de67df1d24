//! What `summary.json` records of each input beyond its results: where
//! the file is (absolute path and modification time; its size is `file_bytes`), the manifest row
//! it comes from, and whether its run ended early (a complete file of a
//! stopped, failed or repaired run: results partial, said on stderr).

use std::collections::BTreeMap;

use crate::analysis::{summary::Summary, LogResult};
use crate::log::ended::early_end_of;
use std::path::PathBuf;

/// One log to analyse: its group (its case with `--by case`, else `None`:
/// all pooled together) and, for a log of a manifest, the manifest and row
/// it comes from.
#[derive(Debug, Clone)]
pub struct Input {
    /// The file.
    pub path: PathBuf,
    /// Its group.
    pub group: Option<String>,
    /// The manifest and its row, for a log of a manifest.
    pub manifest: Option<(PathBuf, crate::sweep::resolve::ManifestLog)>,
}

/// Fill in the provenance of `s.logs` (one per `logs`, from `inputs`),
/// and mark the logs of runs that ended early partial, with a warning.
pub fn complete_summary(s: &mut Summary, logs: &[LogResult], inputs: &[&Input]) {
    for ((ls, l), input) in s.logs.iter_mut().zip(logs).zip(inputs) {
        ls.absolute_path = l.path.canonicalize().ok().map(|p| p.display().to_string());
        ls.modified_unix_s = std::fs::metadata(&l.path)
            .and_then(|m| m.modified())
            .ok()
            .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
            .map(|d| d.as_secs_f64());
        ls.manifest = input.manifest.as_ref().map(|(m, row)| {
            serde_json::json!({
                "path": m.display().to_string(),
                "absolute_path": m.canonicalize().ok().map(|p| p.display().to_string()),
                "row": row.row,
                "task": row.task,
                "case": row.case,
                "seed": row.seed,
                "log_column": row.written,
                "resolved_against": "the manifest's folder",
            })
        });
        if l.truncation.is_some() {
            continue; // a cut file: its truncation says where
        }
        let last: BTreeMap<&'static str, u64> = l
            .stages
            .iter()
            .map(|r| (r.stage.name(), (r.t_last.max(0.0) * 1e9).round() as u64))
            .collect();
        if let Some(e) = early_end_of(&l.path, &last) {
            eprintln!(
                "warning: {}: a complete file of a run that ended early: {}; its results are partial",
                l.path.display(),
                e.describe()
            );
            ls.partial = true;
            ls.run_ended_early = Some(e);
            s.partial = true;
        }
    }
}
