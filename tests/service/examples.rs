//! Every shell example of the README and of `docs/` runs as it is shown,
//! against the real binary.
//!
//! The convention, in the Markdown: an HTML comment right before a fenced
//! block says what it is.
//!
//! - `<!-- example: NAME -->` before a `sh` block: run by this test. The
//!   blocks of one NAME in one file are one script, run in their order, so
//!   that a later block may use what an earlier one set.
//! - `<!-- example: NAME needs: postgres -->`: the same, run on a database
//!   of its own by the `postgres` test binary ([`postgres`]), whose harness
//!   reports it ignored when no server answers (see `common::pg`).
//! - `<!-- output: NAME -->` before a `text` block: what the preceding block
//!   of NAME prints on stdout, compared line for line (job ids, which are
//!   drawn at random, are compared as `<uuid>`).
//! - `<!-- not run: REASON -->` before a `sh` block: shown, not run, and the
//!   reason says why (a command that starts the service itself, say).
//!
//! Each script runs under `bash -euo pipefail` in an empty directory of its
//! own in which `examples/` and `target/release/bpu-ssp` are the
//! repository's (so that it runs as it does from the repository's
//! directory), with `BASE` naming a service started for it, `TMPDIR` a
//! scratch directory for `mktemp`, and the variables it declares with a
//! default (`${SERVICE:-127.0.0.1:8081}`) set to free ports. It must
//! succeed within two minutes and leave that directory as it found it.

use std::collections::BTreeMap;
use std::io::Read;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::common::binary::{self, free_port, BIN};
use crate::common::pg::TestDatabase;

/// The files whose every `sh` block must be marked one way or the other.
const MARKED_FILES: &[&str] = &[
    "README.md",
    "docs/api.md",
    "docs/operations.md",
    "docs/development.md",
    "docs/accuracy.md",
];

/// What a script may take to run.
const SCRIPT_TIMEOUT: Duration = Duration::from_secs(120);

/// Printed between the blocks of one script, to split its output.
const BLOCK_END: &str = "--- end of an example block ---";

/// One fenced block and the comment before it.
#[derive(Debug)]
struct Block {
    line: usize,
    marker: Option<String>,
    lang: String,
    text: String,
}

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The Markdown files read: the README and every file in `docs/`.
fn documents() -> Vec<String> {
    let mut files = vec!["README.md".to_string()];
    let mut docs: Vec<String> = std::fs::read_dir(root().join("docs"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".md"))
        .map(|n| format!("docs/{n}"))
        .collect();
    docs.sort();
    files.extend(docs);
    files
}

/// The fenced blocks of `file`, each with the HTML comment on the line
/// before its fence (blank lines between are allowed).
fn blocks(file: &str) -> Vec<Block> {
    let text = std::fs::read_to_string(root().join(file)).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < lines.len() {
        let Some(lang) = lines[i].strip_prefix("```") else {
            i += 1;
            continue;
        };
        let start = i;
        let mut body = Vec::new();
        i += 1;
        while i < lines.len() && !lines[i].starts_with("```") {
            body.push(lines[i]);
            i += 1;
        }
        let marker = lines[..start]
            .iter()
            .rev()
            .find(|l| !l.trim().is_empty())
            .and_then(|l| l.trim().strip_prefix("<!--"))
            .and_then(|l| l.strip_suffix("-->"))
            .map(|l| l.trim().to_string());
        out.push(Block {
            line: start + 1,
            marker,
            lang: lang.trim().to_string(),
            text: body.join("\n") + "\n",
        });
        i += 1;
    }
    out
}

/// A script: the blocks of one example name in one file, and what the
/// document says each prints.
#[derive(Debug, Default)]
struct Example {
    needs_postgres: bool,
    blocks: Vec<(usize, String, Option<String>)>,
}

/// Every example of every document, by `file: name`.
fn examples() -> BTreeMap<String, Example> {
    let mut out: BTreeMap<String, Example> = BTreeMap::new();
    for file in documents() {
        let mut last: Option<String> = None;
        for block in blocks(&file) {
            let Some(marker) = &block.marker else { continue };
            if let Some(rest) = marker.strip_prefix("example:") {
                assert_eq!(
                    block.lang, "sh",
                    "{file}:{}: an example is a sh block",
                    block.line
                );
                let (name, needs) = match rest.split_once("needs:") {
                    Some((n, needs)) => (n.trim(), needs.trim()),
                    None => (rest.trim(), ""),
                };
                assert!(
                    matches!(needs, "" | "postgres"),
                    "{file}:{}: needs {needs}?",
                    block.line
                );
                let key = format!("{file}: {name}");
                let example = out.entry(key.clone()).or_default();
                example.needs_postgres |= needs == "postgres";
                example.blocks.push((block.line, block.text.clone(), None));
                last = Some(key);
            } else if let Some(name) = marker.strip_prefix("output:") {
                let key = format!("{file}: {}", name.trim());
                assert_eq!(
                    block.lang, "text",
                    "{file}:{}: an output is a text block",
                    block.line
                );
                assert_eq!(
                    last.as_deref(),
                    Some(key.as_str()),
                    "{file}:{}: an output follows a block of its example",
                    block.line
                );
                let shown = &mut out.get_mut(&key).unwrap().blocks.last_mut().unwrap().2;
                assert!(shown.is_none(), "{file}:{}: one output a block", block.line);
                *shown = Some(block.text.clone());
            }
        }
    }
    out
}

#[test]
fn every_shell_block_of_the_readme_and_the_manual_is_run_or_says_why_not() {
    let mut unmarked = Vec::new();
    for file in MARKED_FILES {
        for block in blocks(file) {
            if block.lang != "sh" {
                continue;
            }
            let marked = block.marker.as_deref().is_some_and(|m| {
                m.starts_with("example:")
                    || m.strip_prefix("not run:")
                        .is_some_and(|why| !why.trim().is_empty())
            });
            if !marked {
                unmarked.push(format!("{file}:{}", block.line));
            }
        }
    }
    assert!(
        unmarked.is_empty(),
        "sh blocks neither run nor saying why not: {unmarked:?}"
    );
    // The convention is read as intended: the walkthrough is one of them.
    assert!(examples().contains_key("README.md: walkthrough"));
}

/// `text` with every UUID replaced by `<uuid>`.
fn mask_uuids(text: &str) -> String {
    let shape = [8, 4, 4, 4, 12];
    let bytes = text.as_bytes();
    let mut out = String::new();
    let mut i = 0;
    'scan: while i < bytes.len() {
        let mut j = i;
        for (k, n) in shape.iter().enumerate() {
            let hex = bytes[j..]
                .iter()
                .take(*n)
                .filter(|b| b.is_ascii_hexdigit())
                .count();
            if hex != *n || (k < 4 && bytes.get(j + n) != Some(&b'-')) {
                out.push(bytes[i] as char);
                i += 1;
                continue 'scan;
            }
            j += n + usize::from(k < 4);
        }
        out.push_str("<uuid>");
        i = j;
    }
    out
}

#[test]
fn uuids_are_masked_and_nothing_else() {
    assert_eq!(
        mask_uuids("location: /v1/jobs/85eccb54-1468-4af2-a644-94e03622b0e2\n"),
        "location: /v1/jobs/<uuid>\n"
    );
    assert_eq!(mask_uuids("85eccb54-1468-4af2-a644"), "85eccb54-1468-4af2-a644");
}

/// The variables a script declares with a port default,
/// `NAME=${NAME:-127.0.0.1:PORT}`, but `BASE`.
fn port_variables(script: &str) -> Vec<String> {
    let mut out = Vec::new();
    for piece in script.split("${").skip(1) {
        if let Some((name, rest)) = piece.split_once(":-") {
            if name != "BASE"
                && name.chars().all(|c| c.is_ascii_uppercase() || c == '_')
                && rest.starts_with("127.0.0.1:")
                && !out.contains(&name.to_string())
            {
                out.push(name.to_string());
            }
        }
    }
    out
}

/// Runs `script`; returns its stdout, or panics with what it printed.
fn run_script(name: &str, script: &str, env: &[(String, String)]) -> String {
    let work = tempfile::tempdir().unwrap();
    let scratch = tempfile::tempdir().unwrap();
    let dir = work.path();
    std::os::unix::fs::symlink(root().join("examples"), dir.join("examples")).unwrap();
    std::fs::create_dir_all(dir.join("target/release")).unwrap();
    std::os::unix::fs::symlink(BIN, dir.join("target/release/bpu-ssp")).unwrap();
    let before = listing(dir);
    let mut child = Command::new("bash")
        .args(["-euo", "pipefail", "-c", script])
        .current_dir(dir)
        .env("TMPDIR", scratch.path())
        .envs(env.iter().cloned())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        // A group of its own, so that what it left running can be found.
        .process_group(0)
        .spawn()
        .expect("bash");
    let group = format!("-{}", child.id());
    // Read both pipes beside the wait, so that a chatty script cannot block.
    let mut stdout = child.stdout.take().unwrap();
    let mut stderr = child.stderr.take().unwrap();
    let out = std::thread::spawn(move || {
        let mut s = String::new();
        stdout.read_to_string(&mut s).unwrap();
        s
    });
    let err = std::thread::spawn(move || {
        let mut s = String::new();
        stderr.read_to_string(&mut s).unwrap();
        s
    });
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if start.elapsed() > SCRIPT_TIMEOUT {
            kill_group(&group);
            panic!("{name}: still running after {SCRIPT_TIMEOUT:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    // A background process still running (a service the script started and
    // did not stop) would hold the pipes open: stop it, and say so.
    let left_running = signal_group("-0", &group);
    if left_running {
        kill_group(&group);
    }
    let (out, err) = (out.join().unwrap(), err.join().unwrap());
    assert!(
        status.success(),
        "{name}: {status}\nstdout:\n{out}\nstderr:\n{err}"
    );
    assert!(!left_running, "{name} left processes running\nstderr:\n{err}");
    assert_eq!(listing(dir), before, "{name} left files where it ran");
    out
}

/// Sends `signal` to the process group `group` (`-PGID`); whether one of
/// its processes was there to receive it.
fn signal_group(signal: &str, group: &str) -> bool {
    Command::new("kill")
        .args([signal, "--", group])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

fn kill_group(group: &str) {
    signal_group("-KILL", group);
}

/// The entries of `dir`, recursively, not following links.
fn listing(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let entry = entry.unwrap();
        let path = entry.path();
        if entry.file_type().unwrap().is_dir() {
            out.extend(listing(&path));
        }
        out.push(path);
    }
    out.sort();
    out
}

/// Runs one example against a service of its own and compares what it
/// printed with what its document shows.
async fn check(name: &str, example: &Example) -> Result<(), String> {
    let mut env: Vec<(String, String)> = Vec::new();
    let _db = example.needs_postgres.then(|| {
        let db = TestDatabase::create(name);
        env.push(("DATABASE_URL".into(), db.url.clone()));
        db
    });
    let data = tempfile::tempdir().unwrap();
    let server = binary::start(&binary::args([
        "--data-dir".into(),
        data.path().as_os_str().to_owned(),
    ]))
    .await;
    env.push(("BASE".into(), server.base.clone()));
    let mut script = String::new();
    for (_, text, _) in &example.blocks {
        script.push_str(text);
        script.push_str(&format!("echo '{BLOCK_END}'\n"));
    }
    for var in port_variables(&script) {
        env.push((var, format!("127.0.0.1:{}", free_port())));
    }
    let name = name.to_string();
    let out = tokio::task::spawn_blocking(move || {
        let out = run_script(&name, &script, &env);
        (name, out)
    })
    .await
    .unwrap();
    let (name, out) = out;
    let printed: Vec<&str> = out.split(&format!("{BLOCK_END}\n")).collect();
    assert_eq!(printed.len(), example.blocks.len() + 1, "{name}: every block ran");
    for ((line, _, shown), printed) in example.blocks.iter().zip(&printed) {
        if let Some(shown) = shown {
            if mask_uuids(shown) != mask_uuids(printed) {
                return Err(format!(
                    "{name}, the block at line {line}: the document shows\n{shown}it printed\n{printed}"
                ));
            }
        }
    }
    Ok(())
}

/// Runs every example that `needs_postgres` or not, and fails with each
/// one that printed other than its document shows.
async fn run_examples(all: &BTreeMap<String, Example>, needs_postgres: bool) {
    let mut failures = Vec::new();
    for (name, example) in all.iter().filter(|(_, e)| e.needs_postgres == needs_postgres) {
        if let Err(e) = check(name, example).await {
            failures.push(e);
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_example_of_the_readme_and_the_manual_runs_as_shown() {
    let all = examples();
    // The convention is read: these are among them.
    for must in [
        "README.md: walkthrough",
        "docs/api.md: csv",
        "docs/api.md: callbacks",
        "docs/api.md: kinematics",
    ] {
        assert!(all.contains_key(must), "{must} is an example: {:?}", all.keys());
    }
    run_examples(&all, false).await;
}

/// The examples that need PostgreSQL. Run by the `postgres` test binary
/// (`tests/postgres/main.rs`), whose harness reports them ignored when no
/// server answers, which cargo's harness (this binary's) cannot; compiled
/// here, never run.
#[allow(dead_code)]
pub(crate) mod postgres {
    use super::*;

    pub(crate) async fn every_example_that_needs_postgresql_runs_as_shown() {
        let all = examples();
        assert!(
            all.values().any(|e| e.needs_postgres),
            "an example is marked `needs: postgres`: {:?}",
            all.keys()
        );
        run_examples(&all, true).await;
    }
}
