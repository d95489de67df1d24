//! The sweep manifest (`manifest.csv`, `manifest-task-K.csv`): one row per
//! log, written and read here only, as CSV through serde and the `csv`
//! crate (RFC 4180 quoting: commas, quotes and newlines in a field read
//! back as written). `bedload analyse` reads it by column name, so columns
//! may be added at the end.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::output::Output;

/// How a grid entry ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase", from = "String")]
pub enum Status {
    /// The log is complete.
    Ok,
    /// Stopped by a signal; the log is finished up to `t_end_s` (column `note`).
    Interrupted,
    /// The run failed (`note` says why).
    Error,
}

impl From<String> for Status {
    /// `ok`, `interrupted`, else an error (older manifests wrote `error: …`).
    fn from(s: String) -> Status {
        match s.trim() {
            "ok" => Status::Ok,
            "interrupted" => Status::Interrupted,
            _ => Status::Error,
        }
    }
}

impl Status {
    /// The word written in the `status` column.
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Interrupted => "interrupted",
            Status::Error => "error",
        }
    }
}

/// One row: a grid entry, where its log is, how it ended, the sizing and
/// the event counts (empty when the run did not get that far).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// Grid entry (0-based, case-major).
    pub task: usize,
    /// Case name.
    pub case: String,
    /// Seed.
    pub seed: u64,
    /// The log, as the sweep wrote it (`OUT/CASE-seedS.mcap`).
    pub log: String,
    /// How it ended.
    pub status: Status,
    /// Wall time of the run, s (a reused log keeps its earlier task row's,
    /// else it is empty).
    #[serde(default)]
    pub wall_s: Option<f64>,
    /// Sizing `q_B`, m²/s.
    #[serde(default)]
    pub q_b: Option<f64>,
    /// Mean SPT velocity, m/s.
    #[serde(default)]
    pub mean_u_spt: Option<f64>,
    /// Grains in MPT.
    #[serde(default)]
    pub n_particles: Option<u64>,
    /// Control-volume length, m.
    #[serde(default)]
    pub length: Option<f64>,
    /// Bed spheres.
    #[serde(default)]
    pub n_bed: Option<u64>,
    /// `q_B` implied by the sizing, m²/s.
    #[serde(default)]
    pub implied_q_b: Option<f64>,
    /// SPT bed contacts.
    #[serde(default)]
    pub spt_bed_contacts: Option<u64>,
    /// SPT stops.
    #[serde(default)]
    pub spt_stops: Option<u64>,
    /// MPT bed contacts.
    #[serde(default)]
    pub mpt_bed_contacts: Option<u64>,
    /// MPT stops.
    #[serde(default)]
    pub mpt_stops: Option<u64>,
    /// MPT particle collisions.
    #[serde(default)]
    pub mpt_collisions: Option<u64>,
    /// MPT steps with a grain in more than one event.
    #[serde(default)]
    pub mpt_multi_steps: Option<u64>,
    /// The case's overrides, joined by `;`.
    #[serde(default)]
    pub overrides: String,
    /// Why a run failed, where an interrupted one stopped, or that a log
    /// was reused.
    #[serde(default)]
    pub note: String,
}

/// Errors reading or writing a manifest, naming the file (and the line).
#[derive(Debug, thiserror::Error)]
pub enum ManifestError {
    /// I/O.
    #[error("{path}: {source}")]
    Io {
        /// The manifest.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file could not be written in place.
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
    /// Bad CSV or a bad field.
    #[error("manifest {path}: {what}")]
    Csv {
        /// The manifest.
        path: String,
        /// What is wrong, and where.
        what: String,
    },
}

fn csv_error(path: &Path, e: &csv::Error) -> ManifestError {
    let at = e
        .position()
        .map(|p| format!("line {}: ", p.line()))
        .unwrap_or_default();
    let what = match e.kind() {
        csv::ErrorKind::Deserialize { err, .. } => match err.field() {
            Some(f) => format!("{at}column {}: {}", f + 1, err.kind()),
            None => format!("{at}{}", err.kind()),
        },
        _ => format!("{at}{e}"),
    };
    ManifestError::Csv {
        path: path.display().to_string(),
        what,
    }
}

/// Write `rows` to `path`: into `path.partial` first, renamed into place
/// when complete ([`crate::output`]), so a killed writer never leaves half
/// a manifest, and a failed one leaves nothing.
pub fn write(path: &Path, rows: &[Row]) -> Result<(), ManifestError> {
    let io = |source| ManifestError::Io {
        path: path.display().to_string(),
        source,
    };
    let out = Output::create(path, true)?;
    let mut w = csv::Writer::from_writer(std::io::BufWriter::new(out.writer()?));
    for r in rows {
        w.serialize(r).map_err(|e| csv_error(path, &e))?;
    }
    if rows.is_empty() {
        // the header alone, so that an empty manifest still names its columns
        w.write_record(HEADER).map_err(|e| csv_error(path, &e))?;
    }
    w.flush().map_err(io)?;
    drop(w);
    Ok(out.commit()?)
}

/// The columns, in order.
pub const HEADER: [&str; 20] = [
    "task",
    "case",
    "seed",
    "log",
    "status",
    "wall_s",
    "q_b",
    "mean_u_spt",
    "n_particles",
    "length",
    "n_bed",
    "implied_q_b",
    "spt_bed_contacts",
    "spt_stops",
    "mpt_bed_contacts",
    "mpt_stops",
    "mpt_collisions",
    "mpt_multi_steps",
    "overrides",
    "note",
];

/// Read every row of the manifest at `path`. Columns are found by name;
/// `task`, `case`, `seed`, `log` and `status` are required.
pub fn read(path: &Path) -> Result<Vec<Row>, ManifestError> {
    let io = |source| ManifestError::Io {
        path: path.display().to_string(),
        source,
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let mut r = csv::ReaderBuilder::new()
        .trim(csv::Trim::Headers)
        .from_reader(std::io::BufReader::new(file));
    let header = r.headers().map_err(|e| csv_error(path, &e))?.clone();
    for need in ["task", "case", "seed", "log", "status"] {
        if !header.iter().any(|h| h == need) {
            return Err(ManifestError::Csv {
                path: path.display().to_string(),
                what: format!(
                    "no `{need}` column in the header (expected {})",
                    HEADER.join(",")
                ),
            });
        }
    }
    r.deserialize()
        .map(|row| row.map_err(|e| csv_error(path, &e)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::resolve::ok_logs;

    fn row(task: usize, case: &str, status: Status, note: &str) -> Row {
        Row {
            task,
            case: case.into(),
            seed: 7,
            log: format!("out dir/{case}-seed7.mcap"),
            status,
            wall_s: Some(1.25),
            q_b: Some(3.0457351417014584e-4),
            mean_u_spt: None,
            n_particles: Some(7),
            length: Some(0.188),
            n_bed: Some(47),
            implied_q_b: None,
            spt_bed_contacts: Some(1509),
            spt_stops: Some(0),
            mpt_bed_contacts: None,
            mpt_stops: None,
            mpt_collisions: None,
            mpt_multi_steps: None,
            overrides: "time.dt=0.001;bed.rebound=geometric".into(),
            note: note.into(),
        }
    }

    #[test]
    fn rows_round_trip_with_awkward_fields() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("manifest.csv");
        let rows = vec![
            row(0, "a,b", Status::Ok, ""),
            row(
                1,
                "quote\"d",
                Status::Error,
                "cannot create x:\nline two, \"quoted\"",
            ),
            row(
                2,
                "ünïcode",
                Status::Interrupted,
                "SIGTERM at mpt t = 1.5 s",
            ),
        ];
        write(&path, &rows).unwrap();
        assert_eq!(read(&path).unwrap(), rows);
        assert!(!dir.path().join("manifest.csv.tmp").exists());
        assert!(!dir.path().join("manifest.csv.partial").exists());
        write(&path, &[]).unwrap();
        assert_eq!(read(&path).unwrap(), []);
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text.trim(), HEADER.join(","));
    }

    #[test]
    fn older_and_partial_manifests_read_by_column_name() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.csv");
        std::fs::write(
            &path,
            "task,case,seed,log,status,wall_s\n0,a,1,a.mcap,error: boom,0.1\n1,a,2,b.mcap,ok,\n",
        )
        .unwrap();
        let rows = read(&path).unwrap();
        assert_eq!(rows[0].status, Status::Error);
        assert_eq!((rows[1].status, rows[1].wall_s), (Status::Ok, None));
        std::fs::write(&path, "task,case,seed,path\n").unwrap();
        let e = read(&path).unwrap_err().to_string();
        assert!(e.contains("no `log` column"), "{e}");
        std::fs::write(&path, "task,case,seed,log,status\nx,a,1,a.mcap,ok\n").unwrap();
        let e = read(&path).unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("column 1"), "{e}");
    }

    #[test]
    fn manifest_rows_ok_only_relative_to_the_manifest() {
        let dir = tempfile::tempdir().unwrap();
        let sub = dir.path().join("sweep");
        std::fs::create_dir(&sub).unwrap();
        std::fs::write(sub.join("a.mcap"), b"x").unwrap();
        std::fs::write(sub.join("b,1.mcap"), b"x").unwrap();
        let m = sub.join("manifest.csv");
        std::fs::write(
            &m,
            "task,case,seed,log,status,wall_s\n\
             0,base,1,elsewhere/a.mcap,error: boom,0.1\n\
             1,base,1,a.mcap,ok,0.1\n\
             2,base,2,\"b,1.mcap\",ok,0.1\n\
             3,base,3,gone.mcap,interrupted,0.1\n",
        )
        .unwrap();
        let logs = ok_logs(&m).unwrap();
        let base = String::from("base");
        assert_eq!(
            logs,
            [
                (sub.join("a.mcap"), base.clone()),
                (sub.join("b,1.mcap"), base)
            ]
        );
        std::fs::write(&m, "task,case,seed,log,status\n0,base,1,nope.mcap,ok\n").unwrap();
        let e = format!("{:#}", ok_logs(&m).unwrap_err());
        assert!(e.contains("nope.mcap") && e.contains("row 1"), "{e}");
        std::fs::write(&m, "task,case,seed,path\n").unwrap();
        let e = format!("{:#}", ok_logs(&m).unwrap_err());
        assert!(e.contains("no `log` column"), "{e}");
    }
}
