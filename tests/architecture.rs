//! The structure stays true: reads every file under `src/`, builds the graph of `crate::` imports
//! between top-level modules (a file or folder directly under `src/`) and fails on a cycle among
//! them, on a forbidden edge from the table below, on too many files at the `src/` root and on
//! a function over the length limit. Every violation is reported at once, with file and line.
//!
//! The reading is lexical, not a compiler's: comments and string literals are dropped, `use`
//! trees are expanded, `super::` is resolved against the file's (and inline `mod`'s) place, and
//! any other `crate::…`, `std::…`, `tokio::…` path is counted wherever it appears. Code under
//! `#[cfg(test)] mod … { }` is left out: tests may use fixtures the product must not.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Where a rule applies: these modules (a module path prefix, `plc::map` is one file), or every
/// module but these.
#[derive(Clone, Copy)]
enum Scope {
    Only(&'static [&'static str]),
    AllBut(&'static [&'static str]),
}

/// One forbidden edge: modules in `from` must not name a path starting with any of `to`, except
/// paths starting with one of `unless`.
struct Rule {
    from: Scope,
    to: &'static [&'static str],
    unless: &'static [&'static str],
    why: &'static str,
}

/// The pure modules: no configuration, no I/O, no async, no CLI.
const PURE: &[&str] = &["measure", "verdict", "track", "inspect", "plc::map"];

/// The forbidden edges. Paths are written from the crate (`crate::x`) or an external crate.
const FORBIDDEN: &[Rule] = &[
    Rule {
        from: Scope::Only(&["measure"]),
        to: &["crate"],
        unless: &["crate::frame", "crate::measure"],
        why: "measure imports only frame and its own files",
    },
    Rule {
        from: Scope::Only(PURE),
        to: &["std::fs", "std::net", "tokio", "clap", "anyhow"],
        unless: &[],
        why: "pure modules do no I/O and no async",
    },
    Rule {
        from: Scope::Only(&["camera"]),
        to: &["crate::plc"],
        unless: &[],
        why: "camera reports its own state; the PLC maps it to codes",
    },
    Rule {
        from: Scope::AllBut(&["cli"]),
        to: &["clap", "anyhow"],
        unless: &[],
        why: "clap and anyhow live in cli only",
    },
    Rule {
        from: Scope::AllBut(&["cli", "daemon", "config"]),
        to: &["crate::config"],
        unless: &[],
        why: "config is the composition root; nothing below it imports it",
    },
];

/// At most this many files directly under `src/`.
const MAX_ROOT_FILES: usize = 9;
/// No function in `src/` longer than this, from its `fn` line to its closing brace.
const MAX_FUNCTION_LINES: usize = 150;
/// Path roots worth recording besides `crate`: the ones the rules name.
const EXTERNAL_ROOTS: &[&str] = &["std", "tokio", "clap", "anyhow"];

/// One path a file names, resolved from the crate root (`crate::frame::Intrinsics`) or from an
/// external crate (`std::fs::read`).
#[derive(Debug, Clone)]
struct Reference {
    file: String,
    line: usize,
    /// The module the reference is written in, e.g. `["plc", "map"]`.
    module: Vec<String>,
    path: Vec<String>,
}

#[derive(Debug, Clone, PartialEq)]
enum Token {
    Ident(String),
    Punct(&'static str),
    Other(char),
}

/// `source` without comments and literals, as tokens with their 1-based line.
fn tokenize(source: &str) -> Vec<(Token, usize)> {
    let chars: Vec<char> = source.chars().collect();
    let mut tokens = Vec::new();
    let (mut i, mut line) = (0, 1);
    let at = |i: usize| chars.get(i).copied().unwrap_or('\0');
    while i < chars.len() {
        let c = chars[i];
        let start_line = line;
        if c == '\n' {
            line += 1;
            i += 1;
        } else if c.is_whitespace() {
            i += 1;
        } else if c == '/' && at(i + 1) == '/' {
            while i < chars.len() && chars[i] != '\n' {
                i += 1;
            }
        } else if c == '/' && at(i + 1) == '*' {
            let mut depth = 0;
            while i < chars.len() {
                if chars[i] == '/' && at(i + 1) == '*' {
                    depth += 1;
                    i += 2;
                } else if chars[i] == '*' && at(i + 1) == '/' {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    line += usize::from(chars[i] == '\n');
                    i += 1;
                }
            }
        } else if let Some(end) = raw_string_end(&chars, i) {
            line += chars[i..end].iter().filter(|c| **c == '\n').count();
            i = end;
        } else if c == '"' || (c == 'b' && at(i + 1) == '"') {
            i += if c == 'b' { 2 } else { 1 };
            while i < chars.len() && chars[i] != '"' {
                line += usize::from(chars[i] == '\n');
                i += if chars[i] == '\\' { 2 } else { 1 };
            }
            i += 1;
        } else if c == '\'' && (at(i + 1) == '\\' || at(i + 2) == '\'') {
            // A character literal; a lifetime (`'a`) has no closing quote.
            i += 1;
            while i < chars.len() && chars[i] != '\'' {
                i += if chars[i] == '\\' { 2 } else { 1 };
            }
            i += 1;
        } else if c.is_alphabetic() || c == '_' {
            let start = if c == 'r' && at(i + 1) == '#' {
                i + 2
            } else {
                i
            };
            i = start;
            while i < chars.len() && (chars[i].is_alphanumeric() || chars[i] == '_') {
                i += 1;
            }
            tokens.push((Token::Ident(chars[start..i].iter().collect()), start_line));
        } else if c.is_ascii_digit() {
            while i < chars.len()
                && (chars[i].is_alphanumeric()
                    || chars[i] == '_'
                    || (chars[i] == '.' && at(i + 1).is_ascii_digit()))
            {
                i += 1;
            }
        } else if c == ':' && at(i + 1) == ':' {
            tokens.push((Token::Punct("::"), start_line));
            i += 2;
        } else {
            tokens.push((Token::Other(c), start_line));
            i += 1;
        }
    }
    tokens
}

/// The end of a raw (byte) string literal starting at `i`, if one does.
fn raw_string_end(chars: &[char], i: usize) -> Option<usize> {
    let mut j = i;
    if chars.get(j) == Some(&'b') {
        j += 1;
    }
    if chars.get(j) != Some(&'r') {
        return None;
    }
    j += 1;
    let hashes = chars[j..].iter().take_while(|c| **c == '#').count();
    j += hashes;
    if chars.get(j) != Some(&'"') {
        return None;
    }
    j += 1;
    while j < chars.len() {
        if chars[j] == '"'
            && chars[j + 1..]
                .iter()
                .take(hashes)
                .filter(|c| **c == '#')
                .count()
                == hashes
        {
            return Some(j + 1 + hashes);
        }
        j += 1;
    }
    Some(chars.len())
}

fn ident(token: Option<&(Token, usize)>) -> Option<&str> {
    match token {
        Some((Token::Ident(name), _)) => Some(name),
        _ => None,
    }
}

fn is(token: Option<&(Token, usize)>, c: char) -> bool {
    matches!(token, Some((Token::Other(found), _)) if *found == c)
}

fn is_path_sep(token: Option<&(Token, usize)>) -> bool {
    matches!(token, Some((Token::Punct("::"), _)))
}

/// The module a file under `src/` defines: `src/plc/map.rs` → `["plc", "map"]`.
fn module_of(relative: &Path) -> Vec<String> {
    let mut parts: Vec<String> = relative
        .iter()
        .map(|p| p.to_string_lossy().trim_end_matches(".rs").to_owned())
        .collect();
    if parts.last().is_some_and(|p| p == "mod" || p == "lib") {
        parts.pop();
    }
    parts
}

/// A path as written, resolved: `super`/`self` against `module`, `crate` kept, an external
/// root kept; `None` for anything else (a local or child-module path).
fn resolve(written: &[String], module: &[String]) -> Option<Vec<String>> {
    let first = written.first()?;
    if first == "crate" {
        return Some(written.to_vec());
    }
    if first == "super" || first == "self" {
        let mut base = module.to_vec();
        let mut rest = written;
        while let Some(head) = rest.first() {
            match head.as_str() {
                "super" => {
                    base.pop();
                }
                "self" => {}
                _ => break,
            }
            rest = &rest[1..];
        }
        let mut path = vec!["crate".to_owned()];
        path.extend(base);
        path.extend(rest.iter().cloned());
        return Some(path);
    }
    EXTERNAL_ROOTS
        .contains(&first.as_str())
        .then(|| written.to_vec())
}

/// Expands the `use` tree starting at `tokens[i]` (after `use`) into its full paths; returns
/// them and the index past the tree.
fn use_tree(
    tokens: &[(Token, usize)],
    mut i: usize,
    prefix: &[String],
) -> (Vec<Vec<String>>, usize) {
    let mut path = prefix.to_vec();
    let mut out = Vec::new();
    loop {
        if is_path_sep(tokens.get(i)) {
            i += 1;
        } else if let Some(name) = ident(tokens.get(i)) {
            if name == "as" {
                i += 2;
                continue;
            }
            path.push(name.to_owned());
            i += 1;
        } else if is(tokens.get(i), '*') {
            i += 1;
        } else if is(tokens.get(i), '{') {
            i += 1;
            while i < tokens.len() && !is(tokens.get(i), '}') {
                let (inner, next) = use_tree(tokens, i, &path);
                out.extend(inner);
                i = next;
                if is(tokens.get(i), ',') {
                    i += 1;
                }
            }
            return (out, i + 1);
        } else {
            out.push(path);
            return (out, i);
        }
    }
}

/// Every path the file names that [`resolve`] keeps, with where it is written.
fn references(file: &str, module: &[String], tokens: &[(Token, usize)]) -> Vec<Reference> {
    let mut found = Vec::new();
    // Inline `mod name {` blocks: their name and the brace depth they close at.
    let mut inline: Vec<(String, usize)> = Vec::new();
    let mut depth = 0;
    let mut i = 0;
    while i < tokens.len() {
        let here: Vec<String> = module
            .iter()
            .cloned()
            .chain(inline.iter().map(|(name, _)| name.clone()))
            .collect();
        let line = tokens[i].1;
        let mut push = |path: Vec<String>| {
            found.push(Reference {
                file: file.to_owned(),
                line,
                module: here.clone(),
                path,
            })
        };
        match &tokens[i].0 {
            Token::Other('{') => depth += 1,
            Token::Other('}') => {
                depth -= 1;
                if inline.last().is_some_and(|(_, at)| *at == depth) {
                    inline.pop();
                }
            }
            Token::Other('#') if is_cfg_test(tokens, i) => {
                if let Some(end) = cfg_test_module_end(tokens, i) {
                    i = end;
                    continue;
                }
            }
            Token::Ident(word) if word == "mod" && is(tokens.get(i + 2), '{') => {
                if let Some(name) = ident(tokens.get(i + 1)) {
                    inline.push((name.to_owned(), depth));
                }
            }
            Token::Ident(word) if word == "use" => {
                let (paths, next) = use_tree(tokens, i + 1, &[]);
                for written in paths {
                    if let Some(path) = resolve(&written, &here) {
                        push(path);
                    }
                }
                i = next;
                continue;
            }
            Token::Ident(first) if is_path_sep(tokens.get(i + 1)) => {
                let starts_path = !is_path_sep(tokens.get(i.wrapping_sub(1)));
                let mut written = vec![first.clone()];
                let mut j = i + 1;
                while is_path_sep(tokens.get(j)) {
                    match ident(tokens.get(j + 1)) {
                        Some(name) => written.push(name.to_owned()),
                        None => break,
                    }
                    j += 2;
                }
                if starts_path && let Some(path) = resolve(&written, &here) {
                    push(path);
                }
                i = j;
                continue;
            }
            _ => {}
        }
        i += 1;
    }
    found
}

/// `#[cfg(test)]` at `tokens[i]`.
fn is_cfg_test(tokens: &[(Token, usize)], i: usize) -> bool {
    is(tokens.get(i + 1), '[')
        && ident(tokens.get(i + 2)) == Some("cfg")
        && is(tokens.get(i + 3), '(')
        && ident(tokens.get(i + 4)) == Some("test")
        && is(tokens.get(i + 5), ')')
}

/// The index past a `#[cfg(test)] mod name { … }` block starting at `tokens[i]`.
fn cfg_test_module_end(tokens: &[(Token, usize)], i: usize) -> Option<usize> {
    let mut j = i + 7;
    if ident(tokens.get(j)) == Some("pub") {
        j += 1;
    }
    if ident(tokens.get(j)) != Some("mod") || !is(tokens.get(j + 2), '{') {
        return None;
    }
    let mut depth = 0;
    for (k, (token, _)) in tokens.iter().enumerate().skip(j + 2) {
        match token {
            Token::Other('{') => depth += 1,
            Token::Other('}') => {
                depth -= 1;
                if depth == 0 {
                    return Some(k + 1);
                }
            }
            _ => {}
        }
    }
    Some(tokens.len())
}

/// Functions longer than [`MAX_FUNCTION_LINES`]: (name, first line, length in lines).
fn long_functions(tokens: &[(Token, usize)]) -> Vec<(String, usize, usize)> {
    let mut long = Vec::new();
    for (i, (token, line)) in tokens.iter().enumerate() {
        if *token != Token::Ident("fn".to_owned()) {
            continue;
        }
        let Some(name) = ident(tokens.get(i + 1)) else {
            continue;
        };
        // The body is the first `{` outside brackets; a `;` there means a declaration.
        let mut nesting = 0i32;
        let mut body = None;
        for (j, (token, _)) in tokens.iter().enumerate().skip(i + 2) {
            match token {
                Token::Other('(' | '[') => nesting += 1,
                Token::Other(')' | ']') => nesting -= 1,
                Token::Other(';') if nesting == 0 => break,
                Token::Other('{') if nesting == 0 => {
                    body = Some(j);
                    break;
                }
                _ => {}
            }
        }
        let Some(open) = body else { continue };
        let mut depth = 0;
        for (token, end_line) in &tokens[open..] {
            match token {
                Token::Other('{') => depth += 1,
                Token::Other('}') => {
                    depth -= 1;
                    if depth == 0 {
                        let length = end_line - line + 1;
                        if length > MAX_FUNCTION_LINES {
                            long.push((name.to_owned(), *line, length));
                        }
                        break;
                    }
                }
                _ => {}
            }
        }
    }
    long
}

fn scope_matches(scope: Scope, module: &[String]) -> bool {
    let within = |prefixes: &[&str]| {
        prefixes.iter().any(|prefix| {
            let prefix: Vec<&str> = prefix.split("::").collect();
            module.len() >= prefix.len() && module.iter().zip(&prefix).all(|(a, b)| a == b)
        })
    };
    match scope {
        Scope::Only(modules) => within(modules),
        Scope::AllBut(modules) => !module.is_empty() && !within(modules),
    }
}

fn path_starts_with(path: &[String], prefix: &str) -> bool {
    let prefix: Vec<&str> = prefix.split("::").collect();
    path.len() >= prefix.len() && path.iter().zip(&prefix).all(|(a, b)| a == b)
}

/// The top-level module a crate path points into, if any (`crate::x::…` → `x`).
fn target_module(path: &[String]) -> Option<&str> {
    (path.first().map(String::as_str) == Some("crate"))
        .then(|| path.get(1).map(String::as_str))
        .flatten()
}

/// One cycle through `start` in `graph` (top-level module → modules it imports), if any.
fn cycle_through(graph: &BTreeMap<String, BTreeSet<String>>, start: &str) -> Option<Vec<String>> {
    fn walk(
        graph: &BTreeMap<String, BTreeSet<String>>,
        start: &str,
        path: &mut Vec<String>,
        seen: &mut BTreeSet<String>,
    ) -> bool {
        let Some(current) = path.last().cloned() else {
            return false;
        };
        for next in graph.get(&current).into_iter().flatten() {
            if next == start {
                return true;
            }
            if seen.insert(next.clone()) {
                path.push(next.clone());
                if walk(graph, start, path, seen) {
                    return true;
                }
                path.pop();
            }
        }
        false
    }
    let mut path = vec![start.to_owned()];
    walk(graph, start, &mut path, &mut BTreeSet::new()).then_some(path)
}

/// Every violation in the given sources (`src/`-relative path, text), one line each.
fn check(sources: &[(PathBuf, String)]) -> Vec<String> {
    let mut violations = Vec::new();
    let root_files: Vec<_> = sources
        .iter()
        .filter(|(path, _)| path.components().count() == 1)
        .collect();
    if root_files.len() > MAX_ROOT_FILES {
        violations.push(format!(
            "src/: {} files at the root, at most {MAX_ROOT_FILES}",
            root_files.len()
        ));
    }
    let mut edges: BTreeMap<(String, String), Reference> = BTreeMap::new();
    for (relative, text) in sources {
        let file = format!("src/{}", relative.display());
        let module = module_of(relative);
        let tokens = tokenize(text);
        for (name, line, length) in long_functions(&tokens) {
            violations.push(format!(
                "{file}:{line}: fn {name} is {length} lines, at most {MAX_FUNCTION_LINES}"
            ));
        }
        for reference in references(&file, &module, &tokens) {
            for rule in FORBIDDEN {
                if scope_matches(rule.from, &reference.module)
                    && rule
                        .to
                        .iter()
                        .any(|to| path_starts_with(&reference.path, to))
                    && !rule
                        .unless
                        .iter()
                        .any(|ok| path_starts_with(&reference.path, ok))
                {
                    violations.push(format!(
                        "{}:{}: {} → {} ({})",
                        reference.file,
                        reference.line,
                        reference.module.join("::"),
                        reference.path.join("::"),
                        rule.why
                    ));
                }
            }
            if let (Some(from), Some(to)) =
                (reference.module.first(), target_module(&reference.path))
                && from != to
            {
                edges
                    .entry((from.clone(), to.to_owned()))
                    .or_insert(reference);
            }
        }
    }
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (from, to) in edges.keys() {
        graph.entry(from.clone()).or_default().insert(to.clone());
    }
    // The graph itself, for `--nocapture` readers.
    for (from, to) in &graph {
        let to: Vec<&str> = to.iter().map(String::as_str).collect();
        println!("{from} → {}", to.join(", "));
    }
    let mut reported: BTreeSet<BTreeSet<String>> = BTreeSet::new();
    for start in graph.keys() {
        let Some(cycle) = cycle_through(&graph, start) else {
            continue;
        };
        if !reported.insert(cycle.iter().cloned().collect()) {
            continue;
        }
        let mut message = format!("cycle: {} → {}", cycle.join(" → "), cycle[0]);
        for (k, from) in cycle.iter().enumerate() {
            let to = &cycle[(k + 1) % cycle.len()];
            if let Some(r) = edges.get(&(from.clone(), to.clone())) {
                let _ = write!(
                    message,
                    "\n    {}:{}: {from} → {}",
                    r.file,
                    r.line,
                    r.path.join("::")
                );
            }
        }
        violations.push(message);
    }
    violations
}

/// Every `.rs` file under `dir`, relative to `root`, sorted.
fn rust_files(root: &Path, dir: &Path, out: &mut Vec<(PathBuf, String)>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .expect("src/ is readable")
        .map(|entry| entry.expect("a directory entry").path())
        .collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            rust_files(root, &path, out);
        } else if path.extension().is_some_and(|ext| ext == "rs") {
            let text = std::fs::read_to_string(&path).expect("a readable source file");
            let relative = path.strip_prefix(root).expect("under src/").to_owned();
            out.push((relative, text));
        }
    }
}

#[test]
fn the_source_tree_keeps_its_architecture() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut sources = Vec::new();
    rust_files(&src, &src, &mut sources);
    assert!(sources.len() > 20, "found the sources");
    let violations = check(&sources);
    assert!(
        violations.is_empty(),
        "{} architecture violations:\n{}",
        violations.len(),
        violations.join("\n")
    );
}

fn made_up(files: &[(&str, &str)]) -> Vec<(PathBuf, String)> {
    files
        .iter()
        .map(|(path, text)| (PathBuf::from(path), (*text).to_owned()))
        .collect()
}

#[test]
fn the_checker_names_a_made_up_cycle_with_its_lines() {
    let violations = check(&made_up(&[
        ("lib.rs", "pub mod a;\npub mod b;\n"),
        (
            "a/mod.rs",
            "//! use crate::c;\nuse crate::{frame, b::Thing};\n",
        ),
        (
            "b.rs",
            "fn f() {\n    let s = \"crate::c::x\";\n    super::a::g();\n}\n",
        ),
        ("frame.rs", "pub struct Frame;\n"),
    ]));
    assert_eq!(violations.len(), 1, "{violations:?}");
    assert_eq!(
        violations[0],
        "cycle: a → b → a\n    src/a/mod.rs:2: a → crate::b::Thing\n    src/b.rs:3: b → crate::a::g"
    );
}

#[test]
fn the_checker_reports_forbidden_edges_long_functions_and_root_files() {
    let long_body = "    let x = 1;\n".repeat(MAX_FUNCTION_LINES);
    let long = format!("pub fn long() {{\n{long_body}}}\n");
    let mut files = vec![
        (
            "measure/mod.rs",
            "use std::{fs, io};\nuse super::config::Config;\n",
        ),
        (
            "measure/edges.rs",
            "use super::plane;\nfn f() { crate::frame::x(); }\n",
        ),
        (
            "camera/live.rs",
            "fn s() -> crate::plc::map::CameraState { todo!() }\n",
        ),
        ("plc/map.rs", "#[derive(clap::ValueEnum)]\nenum E {}\n"),
        ("synth.rs", long.as_str()),
        (
            "track.rs",
            "#[cfg(test)]\nmod tests {\n    use std::fs;\n    use crate::config;\n}\n",
        ),
    ];
    let roots = [
        "r1.rs", "r2.rs", "r3.rs", "r4.rs", "r5.rs", "r6.rs", "r7.rs", "r8.rs",
    ];
    files.extend(roots.iter().map(|r| (*r, "")));
    let violations = check(&made_up(&files));
    let expected = [
        "src/: 10 files at the root, at most 9",
        "src/camera/live.rs:1: camera::live → crate::plc::map::CameraState (camera reports its own state; the PLC maps it to codes)",
        "src/measure/mod.rs:1: measure → std::fs (pure modules do no I/O and no async)",
        "src/measure/mod.rs:2: measure → crate::config::Config (measure imports only frame and its own files)",
        "src/measure/mod.rs:2: measure → crate::config::Config (config is the composition root; nothing below it imports it)",
        "src/plc/map.rs:1: plc::map → clap::ValueEnum (pure modules do no I/O and no async)",
        "src/plc/map.rs:1: plc::map → clap::ValueEnum (clap and anyhow live in cli only)",
        "src/synth.rs:1: fn long is 152 lines, at most 150",
    ];
    let mut sorted = violations.clone();
    sorted.sort();
    let mut expected: Vec<String> = expected.iter().map(|s| (*s).to_owned()).collect();
    expected.sort();
    assert_eq!(sorted, expected);
}
