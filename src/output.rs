//! Output files written whole or not at all, by one writer at a time: the
//! one place for the temporary-file, `--force` and rename-into-place logic
//! of every file bedload writes (a recording, `convert`, `repair`, a sweep
//! manifest).
//!
//! [`Output::create`] opens `TARGET.partial` beside the target and takes an
//! exclusive advisory lock on it (`flock`); a second writer of the same
//! target is refused while the first holds it, with a message naming the
//! other process (its pid and command line, from `/proc/locks`, when it runs
//! on this host). [`Output::commit`] syncs the file and renames it over the
//! target. A writer that fails removes its partial file, unless it asked to
//! keep it ([`Output::keep_on_failure`]: a recording whose data is worth
//! repairing); a writer killed outright leaves it, unlocked, under the
//! partial name, never at the target as if finished. [`partial_state`]
//! says whether a partial file is being written or was left behind.

use std::fs::{File, OpenOptions};
use std::path::{Path, PathBuf};

mod guard;
pub use guard::same_file_as;

/// The suffix of a file being written: `run.mcap` is written as
/// `run.mcap.partial`.
pub const PARTIAL_SUFFIX: &str = ".partial";

/// Whether a command reading `inputs` may write `target`: refused if it
/// is one of them (the same file, also through a symlink or a hard link:
/// `--force` never replaces an input), if it is a directory, or if it
/// exists and `force` is not given. The one check, and message, of every
/// writer; it touches nothing, so a command can make it before it reads.
pub fn check_target(target: &Path, force: bool, inputs: &[&Path]) -> Result<(), OutputError> {
    guard::not_an_input(target, inputs)?;
    if target.is_dir() {
        return Err(OutputError::IsDirectory(target.display().to_string()));
    }
    if !force && target.exists() {
        return Err(OutputError::Exists(target.display().to_string()));
    }
    Ok(())
}

/// The partial file of `target`.
pub fn partial_path(target: &Path) -> PathBuf {
    let mut p = target.as_os_str().to_owned();
    p.push(PARTIAL_SUFFIX);
    PathBuf::from(p)
}

/// Why an output cannot be written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// The target is a directory: no file can be renamed over it.
    #[error("output {0} is a directory: name a file with -o (e.g. {0}/run.mcap); --force does not replace a directory")]
    IsDirectory(String),
    /// The target, or the partial file it would be written through, is an
    /// input of the same command.
    #[error("output {output} is the input {input} (the same file): writing it would destroy the input; choose another path with -o (--force never replaces an input)")]
    IsInput {
        /// The target as given.
        output: String,
        /// The input it is.
        input: String,
    },
    /// The target exists and replacing it was not allowed.
    #[error("output {0} exists: pass --force to overwrite it, or choose another path with -o")]
    Exists(String),
    /// Another process is writing the same target.
    #[error("{target} is being written by another process ({holder}) into {partial}; wait for it to finish, or stop it")]
    Busy {
        /// The target.
        target: String,
        /// Its partial file.
        partial: String,
        /// Who holds it.
        holder: String,
    },
    /// A killed writer's partial file is there, and replacing it (its data
    /// may be repaired) was not allowed.
    #[error("{0} was left by a writer that was killed before it finished: recover it with `bedload repair {0} -o FIXED.mcap`, or pass --force to write over it")]
    LeftPartial(String),
    /// The partial file cannot be created.
    #[error("cannot write output {target} (into {partial}): {source}")]
    Create {
        /// The target.
        target: String,
        /// Its partial file.
        partial: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// An OS error on a named file.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The OS error (printed once, here).
        source: std::io::Error,
    },
}

fn io_error(path: &Path) -> impl Fn(std::io::Error) -> OutputError + '_ {
    move |source| OutputError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// An output being written: its partial file, locked; or, for a target
/// that exists and is not a regular file (`/dev/null`, a FIFO), the target
/// itself, written in place.
#[derive(Debug)]
pub struct Output {
    target: PathBuf,
    partial: PathBuf,
    file: Option<File>,
    force: bool,
    keep: bool,
    direct: bool,
}

impl Output {
    /// Start writing `target`: refused if it exists and `force` is not
    /// given, or if another process is writing it.
    pub fn create(target: &Path, force: bool) -> Result<Output, OutputError> {
        Output::create_at(target, partial_path(target), force)
    }

    /// [`Output::create`] for a command that reads `inputs`: refused if
    /// `target` is one of them (the same file, also through a symlink or a
    /// hard link), before anything is touched. If the usual partial file
    /// is an input (`repair run.mcap.partial -o run.mcap`), the output is
    /// written through another name beside it (`guard::other_partial`).
    pub fn create_from(
        target: &Path,
        force: bool,
        inputs: &[&Path],
    ) -> Result<Output, OutputError> {
        check_target(target, force, inputs)?;
        let partial = guard::partial_not_an_input(target, inputs)?;
        Output::create_at(target, partial, force)
    }

    fn create_at(target: &Path, partial: PathBuf, force: bool) -> Result<Output, OutputError> {
        if target.is_dir() {
            return Err(OutputError::IsDirectory(target.display().to_string()));
        }
        if !force && target.exists() {
            return Err(OutputError::Exists(target.display().to_string()));
        }
        if std::fs::metadata(target).is_ok_and(|m| !m.is_file() && !m.is_dir()) {
            // a device or a FIFO: nothing to rename over, written as it is
            let file = OpenOptions::new()
                .write(true)
                .open(target)
                .map_err(|source| OutputError::Create {
                    target: target.display().to_string(),
                    partial: target.display().to_string(),
                    source,
                })?;
            return Ok(Output {
                target: target.to_path_buf(),
                partial: target.to_path_buf(),
                file: Some(file),
                force,
                keep: true,
                direct: true,
            });
        }
        let io = io_error(&partial);
        let file = loop {
            let f = OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&partial)
                .map_err(|source| OutputError::Create {
                    target: target.display().to_string(),
                    partial: partial.display().to_string(),
                    source,
                })?;
            if !lock(&f).map_err(&io)? {
                return Err(OutputError::Busy {
                    target: target.display().to_string(),
                    partial: partial.display().to_string(),
                    holder: holder(&f),
                });
            }
            // the path may have been renamed or removed by the writer that
            // held it between our open and our lock: then lock the new file
            if same_file(&f, &partial) {
                break f;
            }
        };
        if !force && file.metadata().map_err(&io)?.len() > 0 {
            return Err(OutputError::LeftPartial(partial.display().to_string()));
        }
        file.set_len(0).map_err(&io)?;
        drop(io);
        Ok(Output {
            target: target.to_path_buf(),
            partial,
            file: Some(file),
            force,
            keep: false,
            direct: false,
        })
    }

    /// Leave the partial file in place if this output is dropped without
    /// [`Output::commit`] (a recording that failed mid-way: its data may be
    /// repaired).
    pub fn keep_on_failure(&mut self) {
        self.keep = true;
    }

    /// The target path.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// The partial file's path.
    pub fn partial(&self) -> &Path {
        &self.partial
    }

    /// A handle to write the partial file through (the lock stays with this
    /// output until it is committed or dropped).
    pub fn writer(&self) -> Result<File, OutputError> {
        self.file
            .as_ref()
            .expect("open until commit")
            .try_clone()
            .map_err(io_error(&self.partial))
    }

    /// The file is finished: sync it and rename it over the target (unless
    /// the target appeared meanwhile and `force` was not given).
    pub fn commit(self) -> Result<(), OutputError> {
        let target = self.target.clone();
        self.commit_to(&target).map(|_| ())
    }

    /// The file is finished but its run ended early (a signal, a time
    /// limit, a failure). `--force` replaces a complete file only with a
    /// complete one: if `keep_target` (the target holds a complete run),
    /// the target stays as it was and this file is renamed to
    /// [`stopped_path`] beside it (replacing an earlier one there); else it
    /// is committed as usual. Returns where the file now is.
    pub fn commit_ended_early(self, keep_target: bool) -> Result<PathBuf, OutputError> {
        let dest = if keep_target && !self.direct && self.target.is_file() {
            stopped_path(&self.target)
        } else {
            self.target.clone()
        };
        self.commit_to(&dest)
    }

    fn commit_to(mut self, dest: &Path) -> Result<PathBuf, OutputError> {
        let file = self.file.take().expect("open until commit");
        if self.direct {
            return Ok(self.target.clone());
        }
        let io = io_error(&self.partial);
        let done = (|| {
            file.sync_all().map_err(&io)?;
            if !self.force && dest == self.target && self.target.exists() {
                return Err(OutputError::Exists(self.target.display().to_string()));
            }
            std::fs::rename(&self.partial, dest).map_err(io_error(dest))
        })();
        if done.is_err() {
            let _ = std::fs::remove_file(&self.partial);
        }
        // the lock goes with the file, after the rename
        drop(file);
        done.map(|()| dest.to_path_buf())
    }
}

/// Where a run that ended early is kept when its target holds a complete
/// run ([`Output::commit_ended_early`]): `run.mcap` → `run.stopped.mcap`
/// (`run` → `run.stopped`).
pub fn stopped_path(target: &Path) -> PathBuf {
    let stem = target.file_stem().unwrap_or_default().to_string_lossy();
    let name = match target.extension() {
        Some(e) => format!("{stem}.stopped.{}", e.to_string_lossy()),
        None => format!("{stem}.stopped"),
    };
    target.with_file_name(name)
}

/// One line on the file [`Output::commit_ended_early`] left beside
/// `target`, if there is one.
pub fn describe_stopped(target: &Path) -> Option<String> {
    let p = stopped_path(target);
    p.is_file().then(|| {
        format!(
            "{} holds a later run of this output that ended early; {} was kept, as --force replaces a complete run only with a complete one (`bedload info {}` says where it stopped; delete it, or rerun to the end)",
            p.display(),
            target.display(),
            p.display()
        )
    })
}

impl Drop for Output {
    fn drop(&mut self) {
        if let Some(f) = self.file.take() {
            if !self.keep {
                let _ = std::fs::remove_file(&self.partial);
            }
            drop(f);
        }
    }
}

/// Write `bytes` to `target` through an [`Output`] (replacing it).
pub fn write_whole(target: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    use std::io::Write;
    let out = Output::create(target, true)?;
    let mut f = out.writer()?;
    f.write_all(bytes).map_err(io_error(out.partial()))?;
    drop(f);
    out.commit()
}

/// What is known of a partial file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PartialState {
    /// No partial file.
    None,
    /// A process is writing it (who, if known).
    Writing(String),
    /// Left by a writer that is gone (killed): nobody holds it.
    Left,
}

/// The state of the partial file of `target`.
pub fn partial_state(target: &Path) -> PartialState {
    let partial = partial_path(target);
    let Ok(f) = File::open(&partial) else {
        return PartialState::None;
    };
    match lock(&f) {
        // we got the lock: nobody writes it (closing the file releases it)
        Ok(true) => PartialState::Left,
        Ok(false) => PartialState::Writing(holder(&f)),
        Err(_) => PartialState::Left,
    }
}

/// One line on the partial file of `target`, if there is one: who writes
/// it, or that a killed writer left it (and how to recover it).
pub fn describe_partial(target: &Path) -> Option<String> {
    let p = partial_path(target);
    match partial_state(target) {
        PartialState::None => None,
        PartialState::Writing(who) => Some(format!(
            "{} is being written by {who}",
            p.display()
        )),
        PartialState::Left => Some(format!(
            "{} was left by a writer that was killed before it finished (no process holds it); `bedload repair {} -o FIXED.mcap` recovers its complete chunks",
            p.display(),
            p.display()
        )),
    }
}

#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn lock(f: &File) -> std::io::Result<bool> {
    use std::os::unix::io::AsRawFd;
    // SAFETY: flock on a file descriptor we own; released when it closes.
    let r = unsafe { libc::flock(f.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
    if r == 0 {
        return Ok(true);
    }
    let e = std::io::Error::last_os_error();
    if e.raw_os_error() == Some(libc::EWOULDBLOCK) {
        Ok(false)
    } else {
        Err(e)
    }
}

/// Without `flock` (not Linux/glibc) there is no lock: every writer gets
/// the file (the rename into place still holds).
#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn lock(_: &File) -> std::io::Result<bool> {
    Ok(true)
}

#[cfg(unix)]
fn same_file(f: &File, path: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (f.metadata(), std::fs::metadata(path)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

#[cfg(not(unix))]
fn same_file(_: &File, path: &Path) -> bool {
    path.exists()
}

/// Who holds the lock on `f`: the pid and command line of a process of
/// this host (from `/proc/locks`), else that it is not on this host.
fn holder(f: &File) -> String {
    #[cfg(target_os = "linux")]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(m), Ok(locks)) = (f.metadata(), std::fs::read_to_string("/proc/locks")) {
            let want = format!(":{}", m.ino());
            for line in locks.lines() {
                // "1: FLOCK  ADVISORY  WRITE 1234 08:01:5678 0 EOF"
                let fields: Vec<&str> = line.split_whitespace().collect();
                if fields.get(1) != Some(&"FLOCK") || fields.len() < 6 {
                    continue;
                }
                if !fields[5].ends_with(&want) {
                    continue;
                }
                let pid = fields[4];
                let cmd = std::fs::read(format!("/proc/{pid}/cmdline"))
                    .map(|c| {
                        String::from_utf8_lossy(&c)
                            .split('\0')
                            .filter(|s| !s.is_empty())
                            .collect::<Vec<_>>()
                            .join(" ")
                    })
                    .unwrap_or_default();
                let host = hostname();
                return if cmd.is_empty() {
                    format!("pid {pid} on {host}")
                } else {
                    format!("pid {pid} on {host}: {cmd}")
                };
            }
        }
    }
    let _ = f;
    "a process on another host, or one this user cannot see".to_string()
}

/// This host's name (for messages and markers).
pub fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_string())
        .ok()
        .filter(|h| !h.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_else(|| "this host".to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    #[test]
    fn one_writer_and_rename_only_when_finished() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("a.mcap");
        let out = Output::create(&target, false).unwrap();
        out.writer().unwrap().write_all(b"abc").unwrap();
        assert!(!target.exists());
        assert_eq!(std::fs::read(partial_path(&target)).unwrap(), b"abc");
        #[cfg(all(target_os = "linux", target_env = "gnu"))]
        {
            let e = Output::create(&target, true).unwrap_err().to_string();
            assert!(
                e.contains("being written by another process (pid ")
                    && e.contains(&std::process::id().to_string()),
                "{e}"
            );
            assert!(matches!(partial_state(&target), PartialState::Writing(_)));
        }
        out.commit().unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"abc");
        assert!(!partial_path(&target).exists());
        assert_eq!(partial_state(&target), PartialState::None);
        // exists: refused without force; a failed writer leaves nothing
        let e = Output::create(&target, false).unwrap_err().to_string();
        assert!(e.contains("exists: pass --force"), "{e}");
        let out = Output::create(&target, true).unwrap();
        out.writer().unwrap().write_all(b"x").unwrap();
        drop(out);
        assert!(!partial_path(&target).exists());
        assert_eq!(std::fs::read(&target).unwrap(), b"abc");
        // kept on failure: left, unlocked, named as left
        let mut out = Output::create(&target, true).unwrap();
        out.keep_on_failure();
        out.writer().unwrap().write_all(b"partial").unwrap();
        drop(out);
        assert_eq!(partial_state(&target), PartialState::Left);
        let d = describe_partial(&target).unwrap();
        assert!(d.contains("killed") && d.contains("a.mcap.partial"), "{d}");
        // a new writer takes the left file over only with force
        let e = Output::create(&dir.path().join("b.mcap"), false).map(|_| ());
        assert!(e.is_ok());
        std::fs::remove_file(&target).unwrap();
        let e = Output::create(&target, false).unwrap_err().to_string();
        assert!(e.contains("left by a writer that was killed"), "{e}");
        let out = Output::create(&target, true).unwrap();
        out.commit().unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"");
        write_whole(&target, b"whole").unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"whole");
    }
}
