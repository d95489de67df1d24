//! Sweeps: a plan of cases (lists of `--set` overrides) × seeds, one log per
//! grid entry, and a manifest of the logs and their key results. An entry
//! runs on its own (one Slurm array task, `task`) or with the others on
//! the local cores ([`run_local`]); either way a log that is already
//! complete and of the entry's config is reused, a cut or failed one is
//! redone. [`merge()`] joins the task manifests, checked against the plan.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use serde::Deserialize;

use crate::config::{Config, ConfigError};

pub mod manifest;
mod merge;
pub mod resolve;
mod task;
mod unique;

pub use manifest::{ManifestError, Row, Status};
pub use merge::{merge, MergeReport};
pub use task::{run_entry, EntryOutcome};

/// Why a sweep cannot start or merge, naming the file and the field.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// A file or directory cannot be read.
    #[error("cannot read {what} {path}: {source}")]
    Read {
        /// What it is (`sweep plan`, `config`, ...).
        what: &'static str,
        /// The path.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The plan is wrong (the field and what was expected).
    #[error("sweep plan{path}: {what}")]
    Plan {
        /// ` PATH`, or empty.
        path: String,
        /// What is wrong.
        what: String,
    },
    /// A case's config does not build.
    #[error("sweep plan cases[{index}] ({name}): {source}")]
    Case {
        /// Index of the case.
        index: usize,
        /// Its name.
        name: String,
        /// Why.
        source: ConfigError,
    },
    /// A manifest cannot be read or written.
    #[error(transparent)]
    Manifest(#[from] ManifestError),
}

fn read_error<'a>(
    what: &'static str,
    path: &'a Path,
) -> impl Fn(std::io::Error) -> SweepError + 'a {
    move |source| SweepError::Read {
        what,
        path: path.display().to_string(),
        source,
    }
}

/// A sweep plan.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Plan {
    /// Preset every case starts from.
    #[serde(default = "default_preset")]
    pub preset: String,
    /// Optional TOML config merged over the preset (relative to the plan).
    pub config: Option<PathBuf>,
    /// Seeds; every case runs once per seed.
    pub seeds: Vec<u64>,
    /// The cases.
    pub cases: Vec<Case>,
}

fn default_preset() -> String {
    "paper".into()
}

/// One case of a sweep.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Case {
    /// Name, used in file names: letters, digits, `-`, `_`, `.`.
    pub name: String,
    /// `key=value` overrides, as for `--set`.
    #[serde(default)]
    pub overrides: Vec<String>,
}

/// One grid entry: a case with a seed, its config resolved.
#[derive(Debug, Clone)]
pub struct Entry {
    /// Index in the grid (case-major), the array task id.
    pub index: usize,
    /// Case name.
    pub case: String,
    /// Seed.
    pub seed: u64,
    /// The case's overrides.
    pub overrides: Vec<String>,
    /// The resolved config.
    pub config: Config,
    /// Where its log goes: `OUT/CASE-seedS.mcap`.
    pub log: PathBuf,
}

impl Entry {
    /// The overrides as the manifest writes them.
    pub fn overrides_field(&self) -> String {
        self.overrides.join(";")
    }
}

/// Read and check a plan.
pub fn load_plan(path: &Path) -> Result<Plan, SweepError> {
    let text = std::fs::read_to_string(path).map_err(read_error("sweep plan", path))?;
    let bad = |with_path: bool, what: String| SweepError::Plan {
        path: if with_path {
            format!(" {}", path.display())
        } else {
            String::new()
        },
        what,
    };
    let plan: Plan = toml::from_str(&text).map_err(|e| bad(true, e.to_string()))?;
    if plan.seeds.is_empty() {
        return Err(bad(
            true,
            "`seeds` is empty: expected at least one seed".into(),
        ));
    }
    unique::seeds_once(&plan).map_err(|what| bad(true, what))?;
    if plan.cases.is_empty() {
        return Err(bad(true, "no [[cases]]: expected at least one".into()));
    }
    for (k, c) in plan.cases.iter().enumerate() {
        let ok = !c.name.is_empty()
            && c.name
                .chars()
                .all(|ch| ch.is_ascii_alphanumeric() || "-_.".contains(ch));
        if !ok {
            return Err(bad(
                false,
                format!(
                    "cases[{k}].name = {:?}: expected letters, digits, '-', '_' or '.'",
                    c.name
                ),
            ));
        }
        if plan.cases[..k].iter().any(|o| o.name == c.name) {
            return Err(bad(
                false,
                format!("cases[{k}].name = {:?} is used twice", c.name),
            ));
        }
    }
    Ok(plan)
}

/// Every grid entry, case-major, with validated configs.
pub fn entries(plan: &Plan, plan_path: &Path, out: &Path) -> Result<Vec<Entry>, SweepError> {
    let file = match &plan.config {
        Some(p) => {
            let p = plan_path.parent().unwrap_or(Path::new(".")).join(p);
            let text = std::fs::read_to_string(&p).map_err(read_error("config", &p))?;
            Some((p.display().to_string(), text))
        }
        None => None,
    };
    let mut entries = Vec::new();
    for (k, case) in plan.cases.iter().enumerate() {
        for &seed in &plan.seeds {
            let mut overrides = case.overrides.clone();
            overrides.push(format!("seed={seed}"));
            let config = Config::build(
                &plan.preset,
                file.as_ref().map(|(p, t)| (p.as_str(), t.as_str())),
                &overrides,
            )
            .map_err(|source| SweepError::Case {
                index: k,
                name: case.name.clone(),
                source,
            })?;
            entries.push(Entry {
                index: entries.len(),
                case: case.name.clone(),
                seed,
                overrides: case.overrides.clone(),
                config,
                log: out.join(format!("{}-seed{seed}.mcap", case.name)),
            });
        }
    }
    unique::entries_once(&entries).map_err(|what| SweepError::Plan {
        path: format!(" {}", plan_path.display()),
        what,
    })?;
    Ok(entries)
}

/// The task manifest of entry `k` in `out`.
pub fn task_manifest(out: &Path, k: usize) -> PathBuf {
    out.join(format!("manifest-task-{k}.csv"))
}

/// The running marker of entry `k`'s task in `out`: written once the task
/// holds its log, removed when its task manifest is written.
pub fn running_marker(out: &Path, k: usize) -> PathBuf {
    out.join(format!("manifest-task-{k}.running"))
}

/// Run `entries` on `jobs` threads, each finished entry reported to
/// `done`; entries not started when `stop` asks to stop are left out. The rows of
/// the entries that ran, in grid order.
pub fn run_local(
    entries: &[Entry],
    jobs: usize,
    force: bool,
    stop: &(dyn Fn() -> Option<&'static str> + Sync),
    done: &(dyn Fn(&Entry, &EntryOutcome) + Sync),
) -> Vec<Row> {
    let next = AtomicUsize::new(0);
    let rows: Mutex<Vec<Option<Row>>> = Mutex::new(vec![None; entries.len()]);
    std::thread::scope(|s| {
        for _ in 0..jobs.clamp(1, entries.len().max(1)) {
            s.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::SeqCst);
                if k >= entries.len() || stop().is_some() {
                    break;
                }
                let outcome = run_entry(&entries[k], force, stop, None, None);
                done(&entries[k], &outcome);
                rows.lock().expect("no worker panics")[k] = Some(outcome.row);
            });
        }
    });
    rows.into_inner()
        .expect("no worker panics")
        .into_iter()
        .flatten()
        .collect()
}
