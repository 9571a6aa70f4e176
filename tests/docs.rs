//! The documents stay true to the tree: every path `docs/architecture.md` names exists, every
//! folder under `src/` is named there, the README stays a front page (at most 250 lines), and
//! every relative link in the README, the changelog and `docs/*.md` points at a file that
//! exists (and, for a `#fragment` into a Markdown file, at one of its headings).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// The README is the front page; the rest lives in `docs/`.
const README_MAX_LINES: usize = 250;
/// Where a backticked span in the architecture document is taken for a repository path.
const PATH_PREFIXES: &[&str] = &[
    "src/",
    "tests/",
    "benches/",
    "config/",
    "docs/",
    "examples/",
];

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The lines of `text` outside fenced code blocks, with their 1-based numbers.
fn prose_lines(text: &str) -> Vec<(usize, &str)> {
    let mut fenced = false;
    let mut lines = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if !fenced {
            lines.push((i + 1, line));
        }
    }
    lines
}

/// Every repository path `text` names: a backticked span that is one of `PATH_PREFIXES` and
/// then only path characters, and in fenced blocks (the layout pictures) every such word.
fn named_paths(text: &str) -> Vec<(usize, String)> {
    let is_path = |word: &str| {
        PATH_PREFIXES.iter().any(|p| word.starts_with(p))
            && word
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "_./-".contains(c))
    };
    let mut paths = Vec::new();
    let mut fenced = false;
    for (i, line) in text.lines().enumerate() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            continue;
        }
        // Odd pieces are inside backticks.
        for (n, span) in line.split('`').enumerate() {
            if n % 2 == 1 && is_path(span) {
                paths.push((i + 1, span.to_owned()));
            }
        }
        if fenced {
            let words = line.split(|c: char| c.is_whitespace() || "`(),;:".contains(c));
            for word in words.filter(|word| is_path(word)) {
                if !paths.contains(&(i + 1, word.to_owned())) {
                    paths.push((i + 1, word.to_owned()));
                }
            }
        }
    }
    paths
}

/// The named paths of `doc` (a document's text) that do not exist under `root`.
fn missing_paths(doc: &str, root: &Path) -> Vec<String> {
    named_paths(doc)
        .into_iter()
        .filter(|(_, path)| !root.join(path).exists())
        .map(|(line, path)| format!("line {line}: `{path}` does not exist"))
        .collect()
}

/// Every folder under `root/src`, as `src/a/b`.
fn src_folders(root: &Path) -> Vec<String> {
    fn walk(dir: &Path, root: &Path, out: &mut Vec<String>) {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
            .map(|entry| entry.expect("a directory entry").path())
            .collect();
        entries.sort();
        for path in entries.into_iter().filter(|p| p.is_dir()) {
            let rel = path.strip_prefix(root).expect("under the root");
            out.push(rel.to_string_lossy().replace('\\', "/"));
            walk(&path, root, out);
        }
    }
    let mut out = Vec::new();
    walk(&root.join("src"), root, &mut out);
    out
}

/// The folders of `folders` that `doc` does not name as `` `src/a/b/` `` or `` `src/a/b` ``.
fn unnamed_folders(doc: &str, folders: &[String]) -> Vec<String> {
    let named: BTreeSet<String> = named_paths(doc)
        .into_iter()
        .map(|(_, path)| path.trim_end_matches('/').to_owned())
        .collect();
    folders
        .iter()
        .filter(|folder| !named.contains(folder.as_str()))
        .map(|folder| format!("`{folder}/` is not named"))
        .collect()
}

/// GitHub's anchor for a heading: lower case, letters, digits, `-` and `_` kept, spaces to `-`,
/// everything else dropped.
fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .collect()
}

/// The anchors of a Markdown text's headings (a repeated heading gets `-1`, `-2`, … as on
/// GitHub).
fn anchors(text: &str) -> BTreeSet<String> {
    let mut seen = BTreeSet::new();
    for (_, line) in prose_lines(text) {
        let Some(title) = line.strip_prefix('#') else {
            continue;
        };
        let title = title.trim_start_matches('#');
        if !title.starts_with(' ') {
            continue;
        }
        let base = slug(title);
        let mut anchor = base.clone();
        let mut n = 0;
        while seen.contains(&anchor) {
            n += 1;
            anchor = format!("{base}-{n}");
        }
        seen.insert(anchor);
    }
    seen
}

/// The targets of the inline links and images in `text`'s prose (`[text](target)`), with
/// their line numbers; inline code is left out.
fn link_targets(text: &str) -> Vec<(usize, String)> {
    let mut targets = Vec::new();
    for (number, line) in prose_lines(text) {
        // Inline code cannot hold a link: blank it out.
        let prose: String = line
            .split('`')
            .enumerate()
            .map(|(i, piece)| {
                if i % 2 == 0 {
                    piece.to_owned()
                } else {
                    " ".repeat(piece.len())
                }
            })
            .collect::<Vec<_>>()
            .join(" ");
        let mut rest = prose.as_str();
        while let Some(at) = rest.find("](") {
            let after = &rest[at + 2..];
            let Some(end) = after.find(')') else { break };
            let target = after[..end].split_whitespace().next().unwrap_or("");
            targets.push((number, target.to_owned()));
            rest = &after[end..];
        }
    }
    targets
}

/// The relative links of the document at `file` (its text `text`) that point at nothing.
fn broken_links(file: &Path, text: &str) -> Vec<String> {
    let dir = file.parent().expect("a file in a folder");
    let mut problems = Vec::new();
    for (line, target) in link_targets(text) {
        if target.contains("://") || target.starts_with("mailto:") {
            continue;
        }
        let (path, fragment) = match target.split_once('#') {
            Some((path, fragment)) => (path, Some(fragment)),
            None => (target.as_str(), None),
        };
        if path.is_empty() {
            if let Some(fragment) = fragment.filter(|f| !anchors(text).contains(*f)) {
                problems.push(format!("{}:{line}: no heading #{fragment}", file.display()));
            }
            continue;
        }
        let resolved = dir.join(path);
        if !resolved.exists() {
            problems.push(format!(
                "{}:{line}: {target} points at nothing",
                file.display()
            ));
            continue;
        }
        let is_markdown = resolved.extension().is_some_and(|e| e == "md");
        if let Some(fragment) = fragment
            && is_markdown
            && !anchors(&read(&resolved)).contains(fragment)
        {
            problems.push(format!(
                "{}:{line}: {target}: no heading #{fragment} in {}",
                file.display(),
                resolved.display()
            ));
        }
    }
    problems
}

/// The README, the changelog and every Markdown file in `docs/`.
fn documents(root: &Path) -> Vec<PathBuf> {
    let mut files = vec![root.join("README.md"), root.join("CHANGELOG.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root.join("docs"))
        .expect("docs/")
        .map(|entry| entry.expect("a directory entry").path())
        .filter(|path| path.extension().is_some_and(|e| e == "md"))
        .collect();
    docs.sort();
    files.extend(docs);
    files
}

#[test]
fn every_path_the_architecture_doc_names_exists() {
    let doc = read(&root().join("docs/architecture.md"));
    let named = named_paths(&doc);
    assert!(
        named.len() > 100,
        "only {} paths found: is the doc still written with backticked paths?",
        named.len()
    );
    let missing = missing_paths(&doc, &root());
    assert!(
        missing.is_empty(),
        "docs/architecture.md:\n{}",
        missing.join("\n")
    );
}

#[test]
fn the_architecture_doc_names_every_folder_under_src() {
    let doc = read(&root().join("docs/architecture.md"));
    let folders = src_folders(&root());
    assert!(
        folders.iter().any(|f| f == "src/measure/stages"),
        "{folders:?}"
    );
    let unnamed = unnamed_folders(&doc, &folders);
    assert!(
        unnamed.is_empty(),
        "docs/architecture.md:\n{}",
        unnamed.join("\n")
    );
}

#[test]
fn the_readme_is_a_front_page() {
    let lines = read(&root().join("README.md")).lines().count();
    assert!(
        lines <= README_MAX_LINES,
        "README.md has {lines} lines (at most {README_MAX_LINES}): move the detail into docs/"
    );
}

#[test]
fn every_relative_link_in_the_readme_and_docs_points_at_a_file() {
    let files = documents(&root());
    assert!(files.len() >= 10, "{files:?}");
    let mut problems = Vec::new();
    let mut links = 0;
    for file in &files {
        let text = read(file);
        links += link_targets(&text).len();
        problems.extend(broken_links(file, &text));
    }
    assert!(links > 30, "only {links} links found");
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn the_checks_name_a_missing_path_an_unnamed_folder_and_a_broken_link() {
    let root = root();
    let doc = "`src/measure/` and `src/no_such_folder/` and `tests/docs.rs`, not `cargo test`, \
               nor src/cli/ bare\n```\nsrc/plc/     `src/nor_this.rs` (src/gone/)\n```\n";
    assert_eq!(
        missing_paths(doc, &root),
        vec![
            "line 1: `src/no_such_folder/` does not exist",
            "line 3: `src/nor_this.rs` does not exist",
            "line 3: `src/gone/` does not exist",
        ]
    );
    let folders = vec!["src/measure".to_owned(), "src/cli".to_owned()];
    assert_eq!(
        unnamed_folders(doc, &folders),
        vec!["`src/cli/` is not named"]
    );

    let file = root.join("docs/example.md");
    let text = "[fine](guide.md) [gone](gone.md) [web](https://example.org/x) `[code](nope.md)`\n\
                [anchor](guide.md#the-live-camera) [bad anchor](guide.md#no-such-heading)\n\
                [here](#a-heading-here)\n# A heading, here\n```\n[fenced](nope.md)\n```\n";
    let problems = broken_links(&file, text);
    assert_eq!(problems.len(), 2, "{problems:?}");
    assert!(
        problems[0].ends_with(":1: gone.md points at nothing"),
        "{problems:?}"
    );
    assert!(
        problems[1].contains("no heading #no-such-heading"),
        "{problems:?}"
    );
}

#[test]
fn anchors_are_made_as_github_makes_them() {
    assert_eq!(slug(" The daemon's tasks"), "the-daemons-tasks");
    assert_eq!(slug("Gauge study (type 1)"), "gauge-study-type-1");
    assert_eq!(
        slug("History, capability and the plant"),
        "history-capability-and-the-plant"
    );
    assert_eq!(slug("`src/` layout"), "src-layout");
    let text = "# Title\n## Speed\n```\n# not a heading\n```\n## Speed\n#nope\n";
    let found = anchors(text);
    let expected: BTreeSet<String> = ["title", "speed", "speed-1"].map(String::from).into();
    assert_eq!(found, expected);
}
