//! Sweeps: a plan of cases (lists of `--set` overrides) × seeds, one log per
//! grid entry, and a manifest of the logs and their key results. An entry
//! runs on its own (one Slurm array task, [`task`]) or with the others on
//! the local cores ([`run_local`]); either way a log that is already
//! complete and of the entry's config is reused, a cut or failed one is
//! redone. [`merge`] joins the task manifests, checked against the plan.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use anyhow::{bail, Context};
use serde::Deserialize;

use crate::config::Config;

pub mod manifest;
pub mod merge;
pub mod task;

pub use manifest::{Row, Status};
pub use merge::{merge, MergeReport};
pub use task::{run_entry, EntryOutcome};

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
pub fn load_plan(path: &Path) -> anyhow::Result<Plan> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read sweep plan {}", path.display()))?;
    let plan: Plan =
        toml::from_str(&text).with_context(|| format!("sweep plan {}", path.display()))?;
    if plan.seeds.is_empty() {
        bail!(
            "sweep plan {}: `seeds` is empty: expected at least one seed",
            path.display()
        );
    }
    if plan.cases.is_empty() {
        bail!(
            "sweep plan {}: no [[cases]]: expected at least one",
            path.display()
        );
    }
    for (k, c) in plan.cases.iter().enumerate() {
        let ok = !c.name.is_empty()
            && c.name
                .chars()
                .all(|ch| ch.is_ascii_alphanumeric() || "-_.".contains(ch));
        if !ok {
            bail!(
                "sweep plan: cases[{k}].name = {:?}: expected letters, digits, '-', '_' or '.'",
                c.name
            );
        }
        if plan.cases[..k].iter().any(|o| o.name == c.name) {
            bail!("sweep plan: cases[{k}].name = {:?} is used twice", c.name);
        }
    }
    Ok(plan)
}

/// Every grid entry, case-major, with validated configs.
pub fn entries(plan: &Plan, plan_path: &Path, out: &Path) -> anyhow::Result<Vec<Entry>> {
    let file = match &plan.config {
        Some(p) => {
            let p = plan_path.parent().unwrap_or(Path::new(".")).join(p);
            let text = std::fs::read_to_string(&p)
                .with_context(|| format!("cannot read config {}", p.display()))?;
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
            .with_context(|| format!("sweep plan cases[{k}] ({})", case.name))?;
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
    Ok(entries)
}

/// The task manifest of entry `k` in `out`.
pub fn task_manifest(out: &Path, k: usize) -> PathBuf {
    out.join(format!("manifest-task-{k}.csv"))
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
                let outcome = run_entry(&entries[k], force, stop, None);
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
