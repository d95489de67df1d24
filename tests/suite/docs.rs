//! The documented commands and links. Every `sh` block of README.md and of
//! docs/*.md runs as printed, with the debug build first on `PATH` as
//! `bedload`: a page's blocks in order, each with `bash -e -o pipefail`,
//! in one scratch directory per page; a block must exit 0, or the code of
//! its fence line (`sh exit=3`). A `toml file=NAME` block is written to
//! `NAME` before the blocks after it run. A block that cannot run here is
//! marked `sh no-test (why)` and skipped; any other word after `sh`, and a
//! `bash`, `shell`, `zsh` or `console` block, fails the test, so nothing
//! is skipped unseen. Every relative link and `#anchor` of those pages
//! must resolve inside the repository, anchors by GitHub's heading slugs.

use std::collections::HashMap;
use std::path::{Component, Path, PathBuf};
use std::process::Command;

use super::common::{bin, repo_file};

/// A fenced code block: its info string, its text, the line of its fence.
struct Block {
    info: String,
    body: String,
    line: usize,
}

/// What a block is for.
#[derive(Debug, PartialEq)]
enum Kind {
    /// Run it; it must exit with this code.
    Run(i32),
    /// Marked not to run, with the reason.
    Skip(String),
    /// Write it to this file of the scratch directory.
    File(String),
    /// Not a command (output, TOML, a layout…).
    Other,
}

/// The fenced blocks of a Markdown text (fences of three backticks at the
/// start of a line).
fn fenced_blocks(text: &str) -> Vec<Block> {
    let mut blocks = Vec::new();
    let mut open: Option<Block> = None;
    for (i, line) in text.lines().enumerate() {
        let fence = line.strip_prefix("```");
        match (&mut open, fence) {
            (None, Some(info)) => {
                open = Some(Block {
                    info: info.trim().to_string(),
                    body: String::new(),
                    line: i + 1,
                })
            }
            (Some(_), Some(rest)) if rest.trim().is_empty() => {
                blocks.push(open.take().expect("an open block"));
            }
            (Some(b), _) => {
                b.body.push_str(line);
                b.body.push('\n');
            }
            (None, None) => {}
        }
    }
    assert!(open.is_none(), "a fenced block is never closed");
    blocks
}

/// Reads a fence's info string.
fn kind(info: &str) -> Result<Kind, String> {
    let (lang, rest) = info.split_once(' ').unwrap_or((info, ""));
    let rest = rest.trim();
    match lang {
        "sh" if rest.is_empty() => Ok(Kind::Run(0)),
        "sh" => {
            if let Some(code) = rest.strip_prefix("exit=") {
                return code
                    .parse()
                    .map(Kind::Run)
                    .map_err(|_| format!("`{info}`: exit=N wants a whole number"));
            }
            let why = rest
                .strip_prefix("no-test")
                .map(str::trim)
                .and_then(|w| w.strip_prefix('('))
                .and_then(|w| w.strip_suffix(')'))
                .filter(|w| !w.trim().is_empty());
            match why {
                Some(why) => Ok(Kind::Skip(why.to_string())),
                None => Err(format!(
                    "`{info}`: after `sh` only `exit=N` or `no-test (why)`"
                )),
            }
        }
        "bash" | "shell" | "zsh" | "console" => Err(format!(
            "`{info}`: write shell examples as `sh` (run) or `sh no-test (why)`"
        )),
        "toml" => match rest.strip_prefix("file=") {
            Some(name) if !name.is_empty() && !name.contains('/') => {
                Ok(Kind::File(name.to_string()))
            }
            Some(_) => Err(format!("`{info}`: file= wants a plain file name")),
            None => Ok(Kind::Other),
        },
        _ => Ok(Kind::Other),
    }
}

/// Runs the blocks of `page` (relative to the repository) as a user would.
fn run_page(page: &str) {
    let text = std::fs::read_to_string(repo_file(page)).unwrap();
    let scratch = tempfile::tempdir().unwrap();
    let bin_dir = tempfile::tempdir().unwrap();
    std::os::unix::fs::symlink(bin(), bin_dir.path().join("bedload")).unwrap();
    let path = format!(
        "{}:{}",
        bin_dir.path().display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let mut ran = 0;
    for b in fenced_blocks(&text) {
        let at = format!("{page}:{}", b.line);
        match kind(&b.info).unwrap_or_else(|e| panic!("{at}: {e}")) {
            Kind::Other | Kind::Skip(_) => {}
            Kind::File(name) => std::fs::write(scratch.path().join(name), &b.body).unwrap(),
            Kind::Run(want) => {
                let started = std::time::Instant::now();
                let out = Command::new("timeout")
                    .args(["600", "bash", "-e", "-o", "pipefail", "-c", &b.body])
                    .current_dir(scratch.path())
                    .env("PATH", &path)
                    .output()
                    .expect("run bash");
                let tail = |bytes: &[u8]| {
                    let s = String::from_utf8_lossy(bytes);
                    let lines: Vec<&str> = s.lines().collect();
                    lines[lines.len().saturating_sub(30)..].join("\n")
                };
                assert_eq!(
                    out.status.code(),
                    Some(want),
                    "{at}: the block\n{}exited with {:?}, not {want}\nstdout (end):\n{}\nstderr (end):\n{}",
                    b.body,
                    out.status.code(),
                    tail(&out.stdout),
                    tail(&out.stderr)
                );
                eprintln!("{at}: ran in {:.1} s", started.elapsed().as_secs_f64());
                ran += 1;
            }
        }
    }
    eprintln!("{page}: {ran} blocks ran");
}

/// The pages whose examples and links are checked: README.md and every
/// Markdown file of docs/.
fn pages() -> Vec<String> {
    let mut pages = vec!["README.md".to_string()];
    let mut docs: Vec<String> = std::fs::read_dir(repo_file("docs"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".md"))
        .map(|n| format!("docs/{n}"))
        .collect();
    docs.sort();
    pages.extend(docs);
    pages
}

macro_rules! page_tests {
    ($($name:ident => $page:literal,)*) => {
        $(
            #[test]
            fn $name() {
                run_page($page);
            }
        )*

        #[test]
        fn every_page_has_its_examples_test() {
            let tested: Vec<String> = vec![$($page.to_string()),*];
            assert_eq!(
                pages(),
                tested,
                "every page of README.md and docs/ needs its line in page_tests! (tests/suite/docs.rs)"
            );
        }
    };
}

page_tests! {
    readme_examples_run => "README.md",
    guide_index_examples_run => "docs/README.md",
    analysing_examples_run => "docs/analysing.md",
    choices_examples_run => "docs/choices.md",
    config_reference_examples_run => "docs/config.md",
    development_examples_run => "docs/development.md",
    log_examples_run => "docs/log.md",
    performance_examples_run => "docs/performance.md",
    recording_examples_run => "docs/recording.md",
    robustness_examples_run => "docs/robustness.md",
    sweeps_examples_run => "docs/sweeps.md",
    validation_examples_run => "docs/validation.md",
    viewers_examples_run => "docs/viewers.md",
}

/// GitHub's anchor of a heading: lower case, spaces to hyphens, everything
/// but letters, digits, `_` and `-` dropped.
fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '_' || c == '-' => Some(c),
            _ => None,
        })
        .collect()
}

/// The lines of a Markdown text outside fenced blocks, with their numbers.
fn prose_lines(text: &str) -> Vec<(usize, &str)> {
    let mut inside = false;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.starts_with("```") {
            inside = !inside;
            continue;
        }
        if !inside {
            out.push((i + 1, line));
        }
    }
    out
}

/// The anchors of a Markdown file's headings, duplicates numbered as
/// GitHub numbers them (`-1`, `-2`, …).
fn anchors(text: &str) -> Vec<String> {
    let mut seen: HashMap<String, usize> = HashMap::new();
    let mut out = Vec::new();
    for (_, line) in prose_lines(text) {
        let hashes = line.len() - line.trim_start_matches('#').len();
        if hashes == 0 || hashes > 6 || !line[hashes..].starts_with(' ') {
            continue;
        }
        let s = slug(&line[hashes..]);
        let n = seen.entry(s.clone()).or_insert(0);
        out.push(if *n == 0 {
            s.clone()
        } else {
            format!("{s}-{n}")
        });
        *n += 1;
    }
    out
}

/// A line without its inline code spans.
fn without_code(line: &str) -> String {
    let mut out = String::new();
    for (i, part) in line.split('`').enumerate() {
        if i % 2 == 0 {
            out.push_str(part);
        }
    }
    out
}

/// Link targets `[text](target)` and `![alt](target)` of a page, with
/// their line numbers.
fn links(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for (n, line) in prose_lines(text) {
        let line = without_code(line);
        let mut rest = line.as_str();
        while let Some(at) = rest.find("](") {
            let after = &rest[at + 2..];
            let end = after.find(')').unwrap_or(after.len());
            out.push((n, after[..end].trim().to_string()));
            rest = &after[end..];
        }
    }
    out
}

/// `base/rel` without `.` and `..`, or `None` if it leaves the repository.
fn resolve(root: &Path, base: &Path, rel: &str) -> Option<PathBuf> {
    let joined = base.join(rel);
    let mut parts: Vec<Component> = Vec::new();
    for c in joined.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                parts.pop()?;
            }
            c => parts.push(c),
        }
    }
    Some(root.join(parts.iter().collect::<PathBuf>()))
}

#[test]
fn every_relative_link_and_anchor_of_the_readme_and_the_guide_resolves() {
    let root = repo_file("");
    let mut bad = Vec::new();
    let mut checked = 0;
    for page in pages() {
        let text = std::fs::read_to_string(root.join(&page)).unwrap();
        let base = Path::new(&page).parent().unwrap().to_path_buf();
        for (line, target) in links(&text) {
            if target.starts_with("http://")
                || target.starts_with("https://")
                || target.starts_with("mailto:")
            {
                continue;
            }
            checked += 1;
            let (file, anchor) = match target.split_once('#') {
                Some((f, a)) => (f, Some(a)),
                None => (target.as_str(), None),
            };
            let path = if file.is_empty() {
                Some(root.join(&page))
            } else {
                resolve(&root, &base, file)
            };
            let Some(path) = path else {
                bad.push(format!(
                    "{page}:{line}: {target} leaves the repository (a plain clone has nothing there)"
                ));
                continue;
            };
            if !path.exists() {
                bad.push(format!("{page}:{line}: {target}: no such file"));
                continue;
            }
            if let Some(anchor) = anchor {
                let ok = path.extension().is_some_and(|e| e == "md")
                    && anchors(&std::fs::read_to_string(&path).unwrap())
                        .iter()
                        .any(|a| a == anchor);
                if !ok {
                    bad.push(format!(
                        "{page}:{line}: {target}: no heading with the anchor #{anchor}"
                    ));
                }
            }
        }
    }
    assert!(
        bad.is_empty(),
        "links that do not resolve:\n{}",
        bad.join("\n")
    );
    assert!(
        checked > 50,
        "only {checked} links found: is the parser right?"
    );
}

#[test]
fn the_checkers_read_fences_slugs_and_links_as_github_does() {
    assert_eq!(
        slug(" The combined model: coupled flow and turbulence (MODEL.md §12–§13)"),
        "the-combined-model-coupled-flow-and-turbulence-modelmd-1213"
    );
    assert_eq!(slug("What \"complete\" means"), "what-complete-means");
    assert_eq!(slug("`[scaled]`"), "scaled");
    assert_eq!(
        anchors("# A\n## A\n```\n# not a heading\n```\n## a\n#nospace\n"),
        ["a", "a-1", "a-2"]
    );
    assert_eq!(
        links("see [x](a.md#b) and ![i](p.png), `[c](code.md)`\n```\n[d](e)\n```\n"),
        [(1, "a.md#b".to_string()), (1, "p.png".to_string())]
    );
    assert_eq!(kind("sh"), Ok(Kind::Run(0)));
    assert_eq!(kind("sh exit=3"), Ok(Kind::Run(3)));
    assert_eq!(
        kind("sh no-test (needs Slurm)"),
        Ok(Kind::Skip("needs Slurm".into()))
    );
    assert!(kind("sh no-test").is_err());
    assert!(kind("sh skip").is_err());
    assert!(kind("console").is_err());
    assert_eq!(
        kind("toml file=plan.toml"),
        Ok(Kind::File("plan.toml".into()))
    );
    assert_eq!(kind("text"), Ok(Kind::Other));
    let blocks = fenced_blocks("a\n```sh\nx\ny\n```\n```text\nz\n```\n");
    assert_eq!(blocks.len(), 2);
    assert_eq!((blocks[0].info.as_str(), blocks[0].line), ("sh", 2));
    assert_eq!(blocks[0].body, "x\ny\n");
    let root = Path::new("/r");
    assert_eq!(
        resolve(root, Path::new("docs"), "../README.md"),
        Some(PathBuf::from("/r/README.md"))
    );
    assert_eq!(
        resolve(root, Path::new("docs"), "../../shared/MODEL.md"),
        None
    );
}

/// The commands of a shell block: its lines without comments and blanks.
fn commands(body: &str) -> Vec<String> {
    body.lines()
        .map(|l| l.split_once(" #").map_or(l, |(c, _)| c).trim())
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .map(str::to_string)
        .collect()
}

/// The README's set-up is two commands, the recording of the paper's case
/// and the test command, and CI runs exactly that test command, last.
#[test]
fn the_readme_sets_up_in_two_commands_and_ci_runs_its_test_command() {
    let readme = std::fs::read_to_string(repo_file("README.md")).unwrap();
    let start = readme
        .find("\n## Set-up: two commands\n")
        .expect("the README has a section `## Set-up: two commands`");
    let section = &readme[start + 1..];
    let section = &section[..section[1..].find("\n## ").map_or(section.len(), |e| e + 1)];
    let block = fenced_blocks(section)
        .into_iter()
        .find(|b| b.info.starts_with("sh"))
        .expect("the set-up section has a shell block");
    let setup = commands(&block.body);
    assert_eq!(
        setup,
        ["cargo run --release -- record", "bash tests/run.sh"],
        "the README's two set-up commands"
    );
    let ci = std::fs::read_to_string(repo_file(".ci/run")).unwrap();
    let ci = commands(&ci);
    assert_eq!(
        ci.last().map(String::as_str),
        Some(setup[1].as_str()),
        ".ci/run must end with the README's test command"
    );
    assert_eq!(
        ci.iter().filter(|c| c.contains("tests/run.sh")).count(),
        1,
        ".ci/run runs the test command once: {ci:?}"
    );
}
