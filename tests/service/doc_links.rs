//! The README's and the manual's links as a reader follows them: each
//! relative link (`[text](target)` and `<img src>`) outside code blocks
//! names a file of the repository, and a `#fragment` a heading of the page
//! it points into, by the anchor GitHub makes of it (lower case,
//! punctuation but `-` and `_` dropped, spaces as `-`, `-1`, `-2` for the
//! repeats). A renamed heading or a moved file then fails here rather
//! than in a reader's browser.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Component, Path, PathBuf};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The Markdown pages a reader starts from: the README and `docs/`.
fn pages() -> Vec<PathBuf> {
    let mut out = vec![PathBuf::from("README.md")];
    let mut dirs = vec![PathBuf::from("docs")];
    while let Some(dir) = dirs.pop() {
        for entry in std::fs::read_dir(root().join(&dir)).expect("docs/ is readable") {
            let name = PathBuf::from(entry.expect("an entry").file_name());
            let path = dir.join(&name);
            if root().join(&path).is_dir() {
                dirs.push(path);
            } else if name.extension().is_some_and(|e| e == "md") {
                out.push(path);
            }
        }
    }
    out.sort();
    out
}

/// The lines of `text` outside fenced code blocks, with their numbers.
fn prose(text: &str) -> impl Iterator<Item = (usize, &str)> {
    let mut fenced = false;
    text.lines().enumerate().filter_map(move |(i, line)| {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            return None;
        }
        (!fenced).then_some((i + 1, line))
    })
}

/// GitHub's anchor of a heading's text.
fn anchor(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter(|c| c.is_alphanumeric() || matches!(c, '-' | '_' | ' '))
        .map(|c| if c == ' ' { '-' } else { c })
        .collect()
}

/// The anchors of the page `text`'s headings.
fn anchors(text: &str) -> BTreeSet<String> {
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    prose(text)
        .filter_map(|(_, line)| {
            let hashes = line.chars().take_while(|c| *c == '#').count();
            let heading = line[hashes..].strip_prefix(' ').filter(|_| hashes > 0)?;
            let a = anchor(heading);
            let n = seen.entry(a.clone()).or_default();
            *n += 1;
            Some(if *n == 1 { a } else { format!("{a}-{}", *n - 1) })
        })
        .collect()
}

/// The link targets of `line`: `](target)` and `src="target"`.
fn targets(line: &str) -> Vec<&str> {
    let mut out = Vec::new();
    for (open, close) in [("](", ')'), ("src=\"", '"')] {
        let mut rest = line;
        while let Some(at) = rest.find(open) {
            rest = &rest[at + open.len()..];
            let end = rest.find(close).unwrap_or(rest.len());
            let target = &rest[..end];
            if !target.is_empty() && !target.contains(char::is_whitespace) {
                out.push(target);
            }
            rest = &rest[end..];
        }
    }
    out
}

/// `path` with its `.` and `..` resolved, without touching the disk.
fn normal(path: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in path.components() {
        match c {
            Component::ParentDir => {
                out.pop();
            }
            Component::CurDir => {}
            other => out.push(other),
        }
    }
    out
}

#[test]
fn every_relative_link_of_the_readme_and_the_manual_reaches_a_file_and_a_heading() {
    let mut broken = Vec::new();
    let mut checked = 0;
    for page in pages() {
        let text = std::fs::read_to_string(root().join(&page)).expect("a readable page");
        for (number, line) in prose(&text) {
            for target in targets(line) {
                if target.contains("://") || target.starts_with("mailto:") {
                    continue;
                }
                checked += 1;
                let (path, fragment) = target.split_once('#').unwrap_or((target, ""));
                let file = if path.is_empty() {
                    page.clone()
                } else {
                    normal(&page.parent().expect("a page's folder").join(path))
                };
                let at = format!("{}:{number}: {target}", page.display());
                let Ok(linked) = std::fs::read_to_string(root().join(&file)).or_else(|e| {
                    // A folder or a binary file is there when it can be
                    // listed.
                    root().join(&file).exists().then(String::new).ok_or(e)
                }) else {
                    broken.push(format!("{at}: no file {}", file.display()));
                    continue;
                };
                let markdown = file.extension().is_some_and(|e| e == "md");
                if !fragment.is_empty() && markdown && !anchors(&linked).contains(fragment) {
                    broken.push(format!("{at}: no heading with the anchor #{fragment}"));
                }
            }
        }
    }
    assert!(broken.is_empty(), "broken links:\n{}", broken.join("\n"));
    // The pages link to one another and to the code by the hundred: a
    // parser that found none would pass everything.
    assert!(checked > 100, "only {checked} relative links found");
}

#[test]
fn the_link_check_reads_anchors_as_github_makes_them() {
    let page = "# bpu-ssp\n\n## The `load` method (`sensorless::load::from_load`)\n\n```text\n# not a heading\n```\n\n### Set-up\n### Set-up\n";
    let a = anchors(page);
    let expected = [
        "bpu-ssp",
        "the-load-method-sensorlessloadfrom_load",
        "set-up",
        "set-up-1",
    ];
    assert_eq!(a, expected.iter().map(|s| s.to_string()).collect());
    assert_eq!(
        targets("see [a](docs/api.md#what-to-send) and <img src=\"x.svg\" alt=\"\"> and [b](https://e.com)"),
        ["docs/api.md#what-to-send", "https://e.com", "x.svg"]
    );
}
