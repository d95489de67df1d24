//! An input is never an output: the checks [`super::Output::create_from`]
//! makes before it touches anything.

use std::path::{Path, PathBuf};

use super::{partial_path, OutputError};

/// Whether `a` and `b` name the same existing file (the same device and
/// inode: through a symlink or a hard link too). False if either is absent.
#[cfg(unix)]
pub fn same_file_as(a: &Path, b: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
        _ => false,
    }
}

/// Whether `a` and `b` name the same existing file (their canonical paths).
#[cfg(not(unix))]
pub fn same_file_as(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

/// The input `path` is, if it is one.
fn which_input<'a>(path: &Path, inputs: &[&'a Path]) -> Option<&'a Path> {
    inputs.iter().copied().find(|i| same_file_as(path, i))
}

/// Refused if `target` is one of `inputs`.
pub(super) fn not_an_input(target: &Path, inputs: &[&Path]) -> Result<(), OutputError> {
    match which_input(target, inputs) {
        Some(i) => Err(OutputError::IsInput {
            output: target.display().to_string(),
            input: i.display().to_string(),
        }),
        None => Ok(()),
    }
}

/// The name `target` is written through when its usual partial file is an
/// input: `TARGET.new.partial`.
pub fn other_partial(target: &Path) -> PathBuf {
    let mut p = target.as_os_str().to_owned();
    p.push(".new");
    partial_path(Path::new(&p))
}

/// The partial file to write `target` through: the usual one, or
/// [`other_partial`] when the usual one is an input; refused if both are.
pub(super) fn partial_not_an_input(
    target: &Path,
    inputs: &[&Path],
) -> Result<PathBuf, OutputError> {
    let usual = partial_path(target);
    if which_input(&usual, inputs).is_none() {
        return Ok(usual);
    }
    let other = other_partial(target);
    match which_input(&other, inputs) {
        None => Ok(other),
        Some(i) => Err(OutputError::IsInput {
            output: other.display().to_string(),
            input: i.display().to_string(),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::super::Output;
    use super::*;
    use std::io::Write;

    #[test]
    fn an_input_is_never_written_and_its_partial_name_is_avoided() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("r.mcap.partial");
        std::fs::write(&input, b"the only copy").unwrap();
        let target = dir.path().join("r.mcap");
        // the target's usual partial file is the input: another name is used
        let out = Output::create_from(&target, false, &[&input]).unwrap();
        assert_eq!(out.partial(), other_partial(&target));
        out.writer().unwrap().write_all(b"fixed").unwrap();
        out.commit().unwrap();
        assert_eq!(std::fs::read(&input).unwrap(), b"the only copy");
        assert_eq!(std::fs::read(&target).unwrap(), b"fixed");
        // the target is the input, also through a symlink and a hard link
        let link = dir.path().join("link.mcap");
        std::os::unix::fs::symlink(&input, &link).unwrap();
        let hard = dir.path().join("hard.mcap");
        std::fs::hard_link(&input, &hard).unwrap();
        for t in [&input, &link, &hard] {
            let e = Output::create_from(t, true, &[&input]).unwrap_err();
            assert!(matches!(e, OutputError::IsInput { .. }), "{e}");
            assert!(e.to_string().contains("choose another path"), "{e}");
        }
        assert_eq!(std::fs::read(&input).unwrap(), b"the only copy");
        // a directory is refused up front, with or without force
        let e = Output::create(dir.path(), true).unwrap_err().to_string();
        assert!(e.contains("is a directory"), "{e}");
    }
}
