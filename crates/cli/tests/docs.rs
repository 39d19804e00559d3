//! The documents keep to what they quote and to what pbrl is:
//!
//! - a block a page quotes from a generated file, between `<!-- quote FILE -->` and
//!   `<!-- /quote -->`, must stand in FILE line for line, so the two cannot drift apart (remake
//!   the report, then the quote);
//! - every relative link of a page leads to a file or folder of the repository;
//! - no tracked file narrates who worked when: documents and code speak of pbrl, and that
//!   account lives in git log; no page, config or script dates a measurement or points to the
//!   issue tracker.

#![allow(clippy::unwrap_used)] // a test that cannot set up should fail loudly

use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Every Markdown file of the repository outside results/ and target/.
fn markdown() -> Vec<PathBuf> {
    let out = Command::new("git")
        .current_dir(repo())
        .args([
            "ls-files",
            "--cached",
            "--others",
            "--exclude-standard",
            "*.md",
        ])
        .output()
        .unwrap();
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter(|l| !l.starts_with("results/"))
        .map(|l| repo().join(l))
        .collect()
}

/// The tracked lines under `pathspecs` that match the extended regular expression `pattern`,
/// case-insensitively, as `git grep -n` prints them.
fn tracked_lines_matching(pattern: &str, pathspecs: &[&str]) -> String {
    let out = Command::new("git")
        .current_dir(repo())
        .args(["grep", "-n", "-i", "-E", pattern, "--"])
        .args(pathspecs)
        .output()
        .unwrap();
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The quoted blocks of `text`: (file named, lines).
fn quotes(text: &str) -> Vec<(String, Vec<String>)> {
    let mut out = Vec::new();
    let mut lines = text.lines();
    while let Some(l) = lines.next() {
        let Some(file) = l
            .trim()
            .strip_prefix("<!-- quote ")
            .and_then(|r| r.strip_suffix("-->"))
        else {
            continue;
        };
        let block: Vec<String> = lines
            .by_ref()
            .take_while(|l| l.trim() != "<!-- /quote -->")
            .map(str::to_string)
            .collect();
        out.push((file.trim().to_string(), block));
    }
    out
}

#[test]
fn every_quote_of_a_generated_file_stands_in_it() {
    let mut checked = 0;
    for page in markdown() {
        let text = std::fs::read_to_string(&page).unwrap();
        for (file, block) in quotes(&text) {
            let source = std::fs::read_to_string(repo().join(&file)).unwrap_or_else(|e| {
                panic!(
                    "{} quotes {file}, which cannot be read: {e}",
                    page.display()
                )
            });
            let lines: Vec<&str> = source.lines().collect();
            let found = lines
                .windows(block.len().max(1))
                .any(|w| w.iter().zip(&block).all(|(a, b)| a == b));
            assert!(
                !block.is_empty() && found,
                "{} quotes lines that {file} does not hold (remake the report, then copy the \
                 block again):\n{}",
                page.display(),
                block.join("\n")
            );
            checked += 1;
        }
    }
    assert!(
        checked >= 5,
        "only {checked} quotes found: the markers moved?"
    );
}

/// The targets of the Markdown links `[text](target)` and images in `text`, outside code blocks.
fn links(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut in_code = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            in_code = !in_code;
            continue;
        }
        if in_code {
            continue;
        }
        let mut rest = line;
        while let Some(i) = rest.find("](") {
            rest = &rest[i + 2..];
            let Some(end) = rest.find(')') else { break };
            out.push(rest[..end].to_string());
            rest = &rest[end..];
        }
    }
    out
}

#[test]
fn every_relative_link_leads_somewhere() {
    let mut checked = 0;
    let mut broken = Vec::new();
    for page in markdown() {
        let text = std::fs::read_to_string(&page).unwrap();
        for target in links(&text) {
            let path = target.split('#').next().unwrap_or("").trim();
            if path.is_empty() || path.contains("://") || path.starts_with("mailto:") {
                continue;
            }
            checked += 1;
            if !page.parent().unwrap().join(path).exists() {
                broken.push(format!("{}: {target}", page.display()));
            }
        }
    }
    assert!(
        broken.is_empty(),
        "links to nothing:\n{}",
        broken.join("\n")
    );
    assert!(
        checked >= 20,
        "only {checked} relative links found: the parser broke?"
    );
}

#[test]
fn no_file_narrates_who_worked_when() {
    // The words are split so that this file does not match its own pattern.
    let pattern = [
        "sess",
        "ion [0-9]|sess",
        "ions [0-9]|this sess",
        "ion|next sess",
        "ion|last sess",
        "ion",
    ]
    .concat();
    let found = tracked_lines_matching(&pattern, &[".", ":!results"]);
    assert!(
        found.trim().is_empty(),
        "these lines narrate sessions; say what pbrl is and does, and leave the history to git log:\n{found}"
    );
}

/// The project's prose, configs and scripts, not `results/` (nor this file).
const PROSE: [&str; 5] = ["*.md", "*.toml", "*.sh", "*.py", ":!results"];

#[test]
fn no_page_dates_its_measurements() {
    // A measurement names its command, binary and machine kind; the day it was taken, or the
    // sitting, belongs to git log.
    let found = tracked_lines_matching(
        r"\b20[0-9]{2}-[01][0-9]-[0-3][0-9]\b|same sitting|this sitting",
        &PROSE,
    );
    assert!(
        found.trim().is_empty(),
        "these lines date a measurement or a sitting; name the command, binary and CPU instead:\n{found}"
    );
}

#[test]
fn no_page_points_to_an_issue() {
    // The tracker's issues are where work is planned; a page says what pbrl is and does.
    let found = tracked_lines_matching(r"\bissues? ?#?[0-9]|\bthe issue\b|\bissue's\b", &PROSE);
    assert!(
        found.trim().is_empty(),
        "these lines point to the issue tracker; say what holds, or link the page that shows it:\n{found}"
    );
}
