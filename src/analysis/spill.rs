//! Append-only record stores that keep memory flat in the length of a log.
//!
//! The per-saltation rows and the per-window × bin counts grow with the
//! length of a log (≈ 190,000 saltations and 3,600 × 48 window bins for one
//! hour of the paper's case). They are written, as fixed-size little-endian
//! records, to a [`Spill`]: the first [`SPILL_BUFFER`] bytes stay in memory
//! (a short log never touches the disk), the rest goes to an anonymous
//! temporary file (in `std::env::temp_dir()`, unlinked as soon as it is
//! opened, so the OS deletes it when it is closed). The
//! outputs read the records back in order, in blocks of [`SPILL_BUFFER`]
//! bytes, so the memory used is fixed whatever the log's length.
//!
//! A write error (a full temporary directory) is kept and reported by
//! [`Spill::check`] when the replay finishes; no record is silently lost.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom, Write};
use std::sync::{Arc, Mutex};

/// Bytes kept in memory before a store starts writing to its file, and the
/// size of the blocks read back.
pub const SPILL_BUFFER: usize = 64 << 10;

#[derive(Debug, Default)]
struct Inner {
    /// Bytes not yet written to the file (all of them for a small store).
    buf: Vec<u8>,
    file: Option<File>,
    /// Bytes in the file.
    file_len: u64,
    error: Option<String>,
}

/// An append-only store of bytes, shared cheaply (clones share the records).
#[derive(Debug, Clone, Default)]
pub struct Spill {
    inner: Arc<Mutex<Inner>>,
    /// Records (not bytes) appended.
    len: u64,
}

impl PartialEq for Spill {
    fn eq(&self, o: &Spill) -> bool {
        Arc::ptr_eq(&self.inner, &o.inner) && self.len == o.len
    }
}

impl Spill {
    /// An empty store.
    pub fn new() -> Spill {
        Spill::default()
    }

    /// Records appended.
    #[cfg(test)]
    pub fn len(&self) -> u64 {
        self.len
    }

    /// Appends one record.
    pub fn push(&mut self, record: &[u8]) {
        self.len += 1;
        let mut g = self.inner.lock().expect("spill lock");
        let s = &mut *g;
        s.buf.extend_from_slice(record);
        if s.buf.len() >= SPILL_BUFFER && s.error.is_none() {
            let r = (|| -> std::io::Result<()> {
                if s.file.is_none() {
                    s.file = Some(anonymous_file()?);
                }
                let f = s.file.as_mut().expect("file just created");
                f.seek(SeekFrom::End(0))?;
                f.write_all(&s.buf)?;
                Ok(())
            })();
            match r {
                Ok(()) => {
                    s.file_len += s.buf.len() as u64;
                    s.buf.clear();
                }
                Err(e) => {
                    s.error = Some(format!(
                        "cannot write a temporary file for the analysis: {e}"
                    ));
                    s.buf = Vec::new();
                }
            }
        }
    }

    /// The first write error, if any.
    pub fn check(&self) -> Result<(), String> {
        match &self.inner.lock().expect("spill lock").error {
            Some(e) => Err(e.clone()),
            None => Ok(()),
        }
    }

    /// Calls `f` on every block of whole records of `size` bytes, in order.
    pub fn for_each_block(
        &self,
        size: usize,
        mut f: impl FnMut(&[u8]) -> Result<(), String>,
    ) -> Result<(), String> {
        self.check()?;
        let mut g = self.inner.lock().expect("spill lock");
        let s = &mut *g;
        let per = (SPILL_BUFFER / size).max(1) * size;
        if let Some(file) = s.file.as_mut() {
            file.seek(SeekFrom::Start(0))
                .map_err(|e| format!("cannot read the analysis's temporary file: {e}"))?;
            let mut block = vec![0u8; per];
            let mut left = s.file_len;
            while left > 0 {
                let n = (per as u64).min(left) as usize;
                file.read_exact(&mut block[..n])
                    .map_err(|e| format!("cannot read the analysis's temporary file: {e}"))?;
                f(&block[..n])?;
                left -= n as u64;
            }
        }
        for b in s.buf.chunks(per) {
            f(b)?;
        }
        Ok(())
    }
}

/// A new temporary file in `std::env::temp_dir()`, opened read-write and
/// removed from the directory at once (on Unix it lives until closed; where
/// removing an open file fails, it is left in the temporary directory).
fn anonymous_file() -> std::io::Result<File> {
    use std::sync::atomic::{AtomicU64, Ordering};
    static SERIAL: AtomicU64 = AtomicU64::new(0);
    let dir = std::env::temp_dir();
    for _ in 0..100 {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.subsec_nanos())
            .unwrap_or(0);
        let name = format!(
            ".bedload-analyse-{}-{}-{nanos}.tmp",
            std::process::id(),
            SERIAL.fetch_add(1, Ordering::Relaxed)
        );
        let path = dir.join(name);
        match std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create_new(true)
            .open(&path)
        {
            Ok(f) => {
                let _ = std::fs::remove_file(&path);
                return Ok(f);
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e),
        }
    }
    Err(std::io::Error::other("no free temporary file name"))
}

/// Reads little-endian fields from a record.
pub struct Rec<'a> {
    b: &'a [u8],
    p: usize,
}

impl<'a> Rec<'a> {
    /// A reader at the start of `b`.
    pub fn new(b: &'a [u8]) -> Rec<'a> {
        Rec { b, p: 0 }
    }
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut a = [0u8; N];
        a.copy_from_slice(&self.b[self.p..self.p + N]);
        self.p += N;
        a
    }
    /// An f64.
    pub fn f64(&mut self) -> f64 {
        f64::from_le_bytes(self.take())
    }
    /// A u64.
    pub fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take())
    }
    /// A u32.
    pub fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    /// A byte.
    pub fn u8(&mut self) -> u8 {
        self.take::<1>()[0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn records_come_back_in_order_from_memory_and_file() {
        for n in [0u64, 3, 100_000] {
            let mut s = Spill::new();
            for k in 0..n {
                s.push(&k.to_le_bytes());
            }
            assert_eq!(s.len(), n);
            let mut next = 0u64;
            s.for_each_block(8, |b| {
                for r in b.chunks(8) {
                    assert_eq!(Rec::new(r).u64(), next);
                    next += 1;
                }
                Ok(())
            })
            .unwrap();
            assert_eq!(next, n);
            // Twice: reading does not consume.
            let mut again = 0;
            s.clone()
                .for_each_block(8, |b| {
                    again += b.len() / 8;
                    Ok(())
                })
                .unwrap();
            assert_eq!(again as u64, n);
        }
    }
}
