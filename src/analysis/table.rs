//! The table machinery: named, typed columns filled row by row
//! ([`Table`], [`row!`]) and written as CSV and Parquet, whole ([`write`])
//! or in batches as they are produced ([`Streamed`]). What the tables hold
//! is [`super::tables`]'s and the other analysers'.

use std::fs::File;
use std::path::Path;

use polars::prelude::*;

use crate::analysis::AnalysisError;
use crate::output::Output;

/// The type of a column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Kind {
    F64,
    U64,
    Str,
    Bool,
}

/// One cell of a row being pushed.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Cell<'a> {
    F(f64),
    U(u64),
    S(&'a str),
    B(bool),
}

impl From<f64> for Cell<'_> {
    fn from(x: f64) -> Self {
        Cell::F(x)
    }
}
impl From<u64> for Cell<'_> {
    fn from(x: u64) -> Self {
        Cell::U(x)
    }
}
impl<'a> From<&'a str> for Cell<'a> {
    fn from(x: &'a str) -> Self {
        Cell::S(x)
    }
}
impl From<bool> for Cell<'_> {
    fn from(x: bool) -> Self {
        Cell::B(x)
    }
}

impl Cell<'_> {
    fn kind(&self) -> Kind {
        match self {
            Cell::F(_) => Kind::F64,
            Cell::U(_) => Kind::U64,
            Cell::S(_) => Kind::Str,
            Cell::B(_) => Kind::Bool,
        }
    }
}

/// A row by column names: `row![stage = s, count = n, ...]`, in the
/// table's column order; [`Table::push`] checks names and types.
macro_rules! row {
    ($($name:ident = $v:expr),* $(,)?) => {
        &[$((stringify!($name), $crate::analysis::table::Cell::from($v))),*]
    };
}
pub(crate) use row;

enum Col {
    F(Vec<Option<f64>>),
    U(Vec<u64>),
    /// Strings, run-length encoded (`stage` and `log` repeat for thousands
    /// of rows): (value, rows).
    S(Vec<(String, usize)>),
    B(Vec<bool>),
}

impl Col {
    fn empty(k: Kind) -> Col {
        match k {
            Kind::F64 => Col::F(Vec::new()),
            Kind::U64 => Col::U(Vec::new()),
            Kind::Str => Col::S(Vec::new()),
            Kind::Bool => Col::B(Vec::new()),
        }
    }
    fn kind(&self) -> Kind {
        match self {
            Col::F(_) => Kind::F64,
            Col::U(_) => Kind::U64,
            Col::S(_) => Kind::Str,
            Col::B(_) => Kind::Bool,
        }
    }
    fn push(&mut self, c: Cell<'_>) {
        match (self, c) {
            (Col::F(v), Cell::F(x)) => v.push(x.is_finite().then_some(x)),
            (Col::U(v), Cell::U(x)) => v.push(x),
            (Col::S(v), Cell::S(x)) => match v.last_mut() {
                Some((last, n)) if last == x => *n += 1,
                _ => v.push((x.to_string(), 1)),
            },
            (Col::B(v), Cell::B(x)) => v.push(x),
            _ => unreachable!("cell kinds are checked by Table::push"),
        }
    }
    fn len(&self) -> usize {
        match self {
            Col::F(v) => v.len(),
            Col::U(v) => v.len(),
            Col::S(v) => v.iter().map(|r| r.1).sum(),
            Col::B(v) => v.len(),
        }
    }
}

/// A table being built row by row, with named, typed columns.
pub(crate) struct Table {
    name: &'static str,
    cols: Vec<(&'static str, Col)>,
}

impl Table {
    pub(crate) fn new(name: &'static str, spec: &[(&'static str, Kind)]) -> Table {
        Table {
            name,
            cols: spec.iter().map(|&(n, k)| (n, Col::empty(k))).collect(),
        }
    }

    /// Appends one row, its cells named in column order (see [`row!`]). A
    /// missing, extra, misnamed or mistyped cell is an error naming the
    /// table and the column, and nothing of the row is kept.
    pub(crate) fn push(&mut self, row: &[(&str, Cell<'_>)]) -> Result<(), AnalysisError> {
        let bad = |what: String| AnalysisError::Output {
            path: format!("{}.csv", self.name),
            what: format!("internal table error: {what}"),
        };
        if row.len() != self.cols.len() {
            return Err(bad(format!(
                "a row of {} cells for {} columns",
                row.len(),
                self.cols.len()
            )));
        }
        for ((name, cell), (col, c)) in row.iter().zip(&self.cols) {
            if name != col || cell.kind() != c.kind() {
                return Err(bad(format!(
                    "cell `{name}` ({:?}) where column `{col}` ({:?}) is",
                    cell.kind(),
                    c.kind()
                )));
            }
        }
        for ((_, cell), (_, c)) in row.iter().zip(&mut self.cols) {
            c.push(*cell);
        }
        Ok(())
    }

    /// Rows so far.
    pub(crate) fn rows(&self) -> usize {
        self.cols.first().map_or(0, |c| c.1.len())
    }

    /// The rows so far as a table of their own; `self` is left empty.
    fn take(&mut self) -> Table {
        let cols = self
            .cols
            .iter_mut()
            .map(|(n, c)| {
                let empty = Col::empty(c.kind());
                (*n, std::mem::replace(c, empty))
            })
            .collect();
        Table {
            name: self.name,
            cols,
        }
    }

    pub(crate) fn frame(self) -> PolarsResult<DataFrame> {
        let cols = self
            .cols
            .into_iter()
            .map(|(n, c)| match c {
                Col::F(v) => Column::new(n.into(), v),
                Col::U(v) => Column::new(n.into(), v),
                Col::S(v) => {
                    let rows: Vec<&str> = v
                        .iter()
                        .flat_map(|(s, k)| std::iter::repeat_n(s.as_str(), *k))
                        .collect();
                    Column::new(n.into(), rows)
                }
                Col::B(v) => Column::new(n.into(), v),
            })
            .collect();
        DataFrame::new_infer_height(cols)
    }
}

/// Writes a table as `NAME.csv` and `NAME.parquet` in `dir`, each through
/// an [`Output`]: a file appears whole or not at all.
pub(crate) fn write(dir: &Path, t: Table) -> Result<DataFrame, AnalysisError> {
    let name = t.name;
    let out_err = |path: &Path, e: String| AnalysisError::Output {
        path: path.display().to_string(),
        what: e,
    };
    let mut df = t.frame().map_err(|e| out_err(dir, e.to_string()))?;
    let csv = dir.join(format!("{name}.csv"));
    let err = |e: &dyn std::fmt::Display| out_err(&csv, e.to_string());
    let out = Output::create(&csv, true).map_err(|e| err(&e))?;
    let mut f = out.writer().map_err(|e| err(&e))?;
    CsvWriter::new(&mut f)
        .finish(&mut df)
        .map_err(|e| err(&e))?;
    drop(f);
    out.commit().map_err(|e| err(&e))?;
    let pq = dir.join(format!("{name}.parquet"));
    let err = |e: &dyn std::fmt::Display| out_err(&pq, e.to_string());
    let out = Output::create(&pq, true).map_err(|e| err(&e))?;
    let f = out.writer().map_err(|e| err(&e))?;
    ParquetWriter::new(f).finish(&mut df).map_err(|e| err(&e))?;
    out.commit().map_err(|e| err(&e))?;
    Ok(df)
}

/// Rows per batch of a streamed table.
pub(crate) const BATCH_ROWS: usize = 8192;

/// A table written as it is produced: batches of [`BATCH_ROWS`] rows go to
/// the CSV file and, as row groups, to the Parquet file, so a table of any
/// length is written in the memory of one batch. The files are the same as
/// [`write`]'s (one header; the Parquet file has several row groups).
pub(crate) struct Streamed {
    dir: std::path::PathBuf,
    pub(crate) table: Table,
    writers: Option<(
        polars::io::csv::write::BatchedWriter<File>,
        polars::io::parquet::write::BatchedWriter<File>,
    )>,
    /// The two files being written (CSV, Parquet), renamed into place by
    /// [`Streamed::finish`].
    outputs: Option<(Output, Output)>,
}

impl Streamed {
    pub(crate) fn new(dir: &Path, table: Table) -> Streamed {
        Streamed {
            dir: dir.to_path_buf(),
            table,
            writers: None,
            outputs: None,
        }
    }

    fn err(&self, ext: &str, e: impl std::fmt::Display) -> AnalysisError {
        AnalysisError::Output {
            path: self
                .dir
                .join(format!("{}.{ext}", self.table.name))
                .display()
                .to_string(),
            what: e.to_string(),
        }
    }

    /// Writes the rows so far if there are a batch of them.
    pub(crate) fn maybe_flush(&mut self) -> Result<(), AnalysisError> {
        if self.table.rows() >= BATCH_ROWS {
            self.flush()?;
        }
        Ok(())
    }

    fn flush(&mut self) -> Result<(), AnalysisError> {
        let df = self.table.take().frame().map_err(|e| self.err("csv", e))?;
        if self.writers.is_none() {
            let name = self.table.name;
            let csv = self.dir.join(format!("{name}.csv"));
            let oc = Output::create(&csv, true).map_err(|e| self.err("csv", e))?;
            let f = oc.writer().map_err(|e| self.err("csv", e))?;
            let c = CsvWriter::new(f)
                .batched(df.schema())
                .map_err(|e| self.err("csv", e))?;
            let pq = self.dir.join(format!("{name}.parquet"));
            let op = Output::create(&pq, true).map_err(|e| self.err("parquet", e))?;
            let f = op.writer().map_err(|e| self.err("parquet", e))?;
            let p = ParquetWriter::new(f)
                .batched(df.schema())
                .map_err(|e| self.err("parquet", e))?;
            self.writers = Some((c, p));
            self.outputs = Some((oc, op));
        }
        let res = {
            let (c, p) = self.writers.as_mut().expect("writers just created");
            c.write_batch(&df)
                .map_err(|e| ("csv", e))
                .and_then(|_| p.write_batch(&df).map_err(|e| ("parquet", e)))
        };
        res.map_err(|(ext, e)| self.err(ext, e))
    }

    pub(crate) fn finish(mut self) -> Result<(), AnalysisError> {
        if self.writers.is_none() {
            // No batch yet: the whole (small or empty) table at once.
            let t = self.table.take();
            return write(&self.dir, t).map(|_| ());
        }
        if self.table.rows() > 0 {
            self.flush()?;
        }
        let (mut c, p) = self.writers.take().expect("writers exist");
        c.finish().map_err(|e| self.err("csv", e))?;
        p.finish().map_err(|e| self.err("parquet", e))?;
        drop((c, p));
        let (oc, op) = self.outputs.take().expect("outputs exist with the writers");
        oc.commit().map_err(|e| self.err("csv", e))?;
        op.commit().map_err(|e| self.err("parquet", e))?;
        Ok(())
    }
}
