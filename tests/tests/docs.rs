//! The documentation names only what exists: every file and scenario that README.md and
//! docs/*.md name is in the tree, every page they link to is there, every `launcher`
//! subcommand and flag they show is one the launcher takes, the scenario catalogue lists
//! every shipped scenario, and no text speaks of the project's issues or notes.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// README.md and every page of docs/, with their text.
fn pages() -> Vec<(PathBuf, String)> {
    let root = e2e::workspace();
    let mut out = vec![root.join("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root.join("docs"))
        .expect("docs/")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .collect();
    docs.sort();
    out.extend(docs);
    out.into_iter()
        .map(|p| {
            let text = std::fs::read_to_string(&p).expect("a page");
            (p, text)
        })
        .collect()
}

/// The words of `text` that look like paths in the tree: they start with one of its
/// top-level directories and hold no placeholder (`<run-id>`, `*`, `...`).
fn paths_in(text: &str) -> BTreeSet<String> {
    const TOPS: [&str; 11] = [
        "scenarios/",
        "services/",
        "launcher/",
        "tests/",
        "python/",
        "foxglove/",
        "ipc-types/",
        "docs/",
        ".ci/",
        "LICENSE",
        "README.md",
    ];
    let mut out = BTreeSet::new();
    for word in text.split(|c: char| {
        c.is_whitespace() || matches!(c, '`' | '(' | ')' | '[' | ']' | ',' | ';' | '"' | '\'')
    }) {
        let word = word.trim_end_matches(['.', ':']);
        let Some(start) = TOPS.iter().filter_map(|t| word.find(t)).min() else {
            continue;
        };
        // A path at the start of the word, or after `./` (not inside a URL or another path).
        if start != 0 && !word[..start].ends_with("./") {
            continue;
        }
        let path = &word[start..];
        let path = path.split('#').next().unwrap_or(path);
        if path.contains(['<', '*', '{', '|', '=']) || path.contains("...") || path.contains('…')
        {
            continue;
        }
        out.insert(path.trim_end_matches('/').to_string());
    }
    out
}

#[test]
fn every_file_and_scenario_the_docs_name_exists() {
    let root = e2e::workspace();
    // A topic's name looks like a path (`launcher/events`): it is one of the table's.
    let topics: BTreeSet<String> = ipc_types::Topic::ALL.iter().map(|t| t.path()).collect();
    let mut missing = Vec::new();
    for (page, text) in pages() {
        for p in paths_in(&text) {
            if !topics.contains(&p) && !root.join(&p).exists() {
                missing.push(format!("{}: {p}", page.display()));
            }
        }
    }
    assert!(
        missing.is_empty(),
        "named but not in the tree:\n{}",
        missing.join("\n")
    );
}

#[test]
fn every_page_a_page_links_to_exists() {
    let mut missing = Vec::new();
    for (page, text) in pages() {
        let dir = page.parent().expect("a directory");
        for link in text.split("](").skip(1) {
            let target = link.split(')').next().unwrap_or("");
            let file = target.split('#').next().unwrap_or("");
            if file.is_empty() || file.contains("://") {
                continue;
            }
            if !dir.join(file).exists() {
                missing.push(format!("{}: {target}", page.display()));
            }
        }
    }
    assert!(
        missing.is_empty(),
        "links to nothing:\n{}",
        missing.join("\n")
    );
}

/// The `launcher <subcommand> [...] --flag` lines of the docs' code, each flag checked
/// against that subcommand's `--help`.
#[test]
fn every_launcher_command_and_flag_the_docs_show_is_real() {
    let help = |args: &[&str]| {
        let out = std::process::Command::new(e2e::bin("launcher"))
            .args(args)
            .output()
            .expect("launcher --help");
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    let top = help(&["--help"]);
    let mut wrong = Vec::new();
    let mut checked = 0;
    for (page, text) in pages() {
        let mut fenced = false;
        for line in text.lines() {
            if line.starts_with("```") {
                fenced = !fenced;
                continue;
            }
            let Some(at) = line.find("launcher ") else {
                continue;
            };
            // Only a command: in a code block, `./target/release/launcher` or an installed
            // `launcher`; in the prose, a code span's `launcher <subcommand>`.
            let before = &line[..at];
            let command = if fenced {
                before.trim().is_empty()
                    || before.ends_with("release/")
                    || before.ends_with("&& ")
                    || before.ends_with("bin/")
            } else {
                before.ends_with('`') || before.ends_with("release/")
            };
            if !command {
                continue;
            }
            let rest = &line[at + "launcher ".len()..];
            let rest = rest.split('`').next().unwrap_or(rest);
            let rest = rest.split('#').next().unwrap_or(rest);
            let mut words = rest.split_whitespace();
            let Some(sub) = words.next() else { continue };
            if !sub.chars().all(|c| c.is_ascii_lowercase() || c == '-') {
                continue;
            }
            checked += 1;
            if !top.contains(&format!("  {sub} ")) {
                wrong.push(format!(
                    "{}: launcher {sub}: no such command",
                    page.display()
                ));
                continue;
            }
            let sub_help = help(&[sub, "--help"]);
            for w in words {
                let flag = w
                    .trim_start_matches('[')
                    .split(['=', ']', '.'])
                    .next()
                    .unwrap_or("");
                if flag.starts_with("--") && flag.len() > 2 && !sub_help.contains(flag) {
                    wrong.push(format!(
                        "{}: launcher {sub}: no flag {flag}",
                        page.display()
                    ));
                }
            }
        }
    }
    assert!(
        checked >= 20,
        "only {checked} launcher commands found in the docs"
    );
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

#[test]
fn the_catalogue_lists_every_shipped_scenario() {
    let root = e2e::workspace();
    let catalogue = std::fs::read_to_string(root.join("docs/scenarios.md")).expect("scenarios");
    let mut files = Vec::new();
    let mut dirs = vec![root.join("scenarios")];
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(&d).expect("scenarios/").flatten() {
            let p = e.path();
            if p.is_dir() && p.file_name().is_some_and(|n| n != "common") {
                dirs.push(p);
            } else if p.extension().is_some_and(|x| x == "toml") {
                files.push(p);
            }
        }
    }
    assert!(files.len() >= 50, "{} scenario files", files.len());
    let rel = |p: &Path| {
        p.strip_prefix(&root)
            .expect("in the tree")
            .to_string_lossy()
            .into_owned()
    };
    let missing: Vec<String> = files
        .iter()
        .map(|p| rel(p))
        .filter(|r| !catalogue.contains(&format!("| `{r}` |")))
        .collect();
    assert!(missing.is_empty(), "not in the catalogue: {missing:?}");
}

#[test]
fn no_text_speaks_of_the_project_s_issues_or_notes() {
    for (page, text) in pages() {
        for (k, line) in text.lines().enumerate() {
            let l = line.to_lowercase();
            for word in ["issue", "the notes", "notes'"] {
                assert!(!l.contains(word), "{}:{}: {line}", page.display(), k + 1);
            }
        }
    }
}

/// The tests of the helper that finds the paths, by hand.
#[test]
fn paths_are_found_where_a_reader_sees_them() {
    let found = paths_in(
        "fly `scenarios/paper-a.toml` (see [x](docs/faults.md#ladder)), ./target/release/launcher \
         start scenarios/faults/link-cut.toml; logs/<run-id>.mcap and scenarios/guidance-*.toml \
         and https://example.org/services/x are not checked.",
    );
    let want: BTreeSet<String> = [
        "docs/faults.md",
        "scenarios/faults/link-cut.toml",
        "scenarios/paper-a.toml",
    ]
    .into_iter()
    .map(String::from)
    .collect();
    assert_eq!(found, want);
}

/// The README's sample summary is of the flight the suite pins: its digest is paper-a's
/// pinned one (a digest fixes every figure of the flight beside it).
#[test]
fn the_readme_s_sample_summary_is_the_pinned_flight() {
    let readme = std::fs::read_to_string(e2e::workspace().join("README.md")).expect("README");
    let pinned = e2e::pinned_digest("paper-a");
    assert!(
        readme.contains(&format!("digest {pinned}")),
        "the README's sample is not paper-a's pinned flight ({pinned})"
    );
}
