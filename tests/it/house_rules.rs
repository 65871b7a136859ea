//! The written house rules (ARCHITECTURE.md, "House rules") that a test can
//! check: comments and names in the code cite equations, sections and
//! documents, never the project's issue numbers, which a reader of the code
//! cannot look up.
//!
//! Algorithm: every text file under the code's directories is read, its
//! comment markers at line starts (`//!`, `///`, `//`, `#`) are dropped and
//! its lines joined, so a reference broken across two comment lines is
//! still one phrase; the word for an issue followed by a number (or
//! joined to one by `_`) is a finding.

use std::path::{Path, PathBuf};

/// Directories of code, configuration and scripts (not docs/, whose
/// benchmark records are filed by issue on purpose).
const TREES: &[&str] = &[
    "src",
    "benches",
    "tests",
    "examples",
    "fuzz/fuzz_targets",
    "scripts",
    "config",
    "systemd",
    "udev",
    "rig",
    "debian",
];

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            files(&p, out);
        } else {
            out.push(p);
        }
    }
}

/// The text with comment markers at line starts dropped, lines joined by
/// one space, lower case.
fn prose(text: &str) -> String {
    let mut out = String::new();
    for line in text.lines() {
        let t = line.trim_start();
        let t = ["//!", "///", "//", "#"]
            .iter()
            .find_map(|m| t.strip_prefix(m))
            .unwrap_or(t);
        out.push_str(t.trim());
        out.push(' ');
    }
    out.to_lowercase()
}

/// Each place in `text` where the word for an issue is followed by a
/// number: "<word> 12", "<word>s 11 and", "<word> #3", "<word>_12".
fn findings(text: &str) -> Vec<String> {
    let word = ["iss", "ue"].concat();
    let mut found = Vec::new();
    for (at, _) in text.match_indices(&word) {
        let rest = &text[at + word.len()..];
        let rest = rest.strip_prefix('s').unwrap_or(rest);
        let rest = rest.trim_start_matches([' ', '_', '#', '(']);
        if rest.starts_with(|c: char| c.is_ascii_digit()) {
            let end = (at + 40).min(text.len());
            let end = (end..=text.len())
                .find(|&i| text.is_char_boundary(i))
                .unwrap_or(end);
            found.push(text[at..end].to_string());
        }
    }
    found
}

#[test]
fn the_finder_sees_a_reference_across_comment_lines() {
    let word = ["Iss", "ue"].concat();
    let split = format!("//! the map ({word}\n//!    12), else");
    assert_eq!(findings(&prose(&split)).len(), 1);
    assert_eq!(findings(&prose(&format!("# {word}s 11 and 12"))).len(), 1);
    assert_eq!(findings(&prose(&format!("fn {word}_12_holds()"))).len(), 1);
    assert!(findings(&prose(&format!("// see the {word} tracker"))).is_empty());
}

#[test]
fn no_code_comment_or_name_cites_an_issue_number() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut all = Vec::new();
    for t in TREES {
        files(&root.join(t), &mut all);
    }
    assert!(all.len() > 200, "only {} files found", all.len());
    let mut bad = Vec::new();
    for f in all {
        let Ok(text) = std::fs::read_to_string(&f) else {
            continue; // not text
        };
        for hit in findings(&prose(&text)) {
            bad.push(format!(
                "{}: {hit:?}",
                f.strip_prefix(root).unwrap_or(&f).display()
            ));
        }
    }
    assert!(
        bad.is_empty(),
        "issue numbers in the code:\n{}",
        bad.join("\n")
    );
}
