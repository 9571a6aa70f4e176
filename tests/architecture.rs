//! The structure stays true: reads every file under `src/`, builds the graph of `crate::` imports
//! between the rooms of every folder (the files and subfolders directly under `src/`, under
//! `src/daemon/`, under `src/measure/stages/`, …) and fails on a cycle among the rooms of any
//! folder, on a forbidden edge from the table below, on an exception that allows nothing any
//! more, on too many files at the `src/` root, on a `main.rs` that grew, on a module file
//! without a `//!` doc and on a function over the length limit. Every violation is reported at
//! once, with file and line.
//!
//! An import joins the two rooms below the deepest folder that holds both ends:
//! `measure::stages::top` naming `crate::measure::pipeline::X` is `stages → pipeline` in
//! `measure`. A folder's own file (`mod.rs`, `lib.rs`) is the folder's face, not a room: it may
//! use its rooms and they what it declares (a re-export through it is followed to the room that
//! defines the name). An inline `mod` belongs to its file's room. With `--nocapture` the test
//! prints every folder's graph and the number of floors the top-level modules stand on (the
//! longest import chain).
//!
//! The reading is lexical, not a compiler's: comments and string literals are dropped, `use`
//! trees are expanded, `super::`/`self::` are resolved against the file's (and inline `mod`'s)
//! place, names bound by `use … [as …]`, `extern crate … [as …]` and `mod` are followed, a
//! `crate::a::b::Name` is also followed through the `use` bindings of module `a::b` (so a
//! re-export cannot launder a path), and any other path into `crate`, the standard library or a
//! `[dependencies]` crate of `Cargo.toml` is counted wherever it appears, `::std::…` included.
//! A glob import that the reading cannot follow (of the crate root, or at the crate root) is
//! itself a violation. Code under `#[cfg(test)] mod … { }` is left out: tests may use fixtures
//! the product must not.
//!
//! Known limits of a lexical reading: macros' expansions, `#[path]` attributes, `include!` and
//! globs of modules other than the crate root (their module path is still counted) are not
//! followed.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Where a rule applies: these modules (a module path prefix, `plc::map` is one file), or every
/// module but these (the crate root, `lib.rs`, included).
#[derive(Clone, Copy)]
enum Scope {
    Only(&'static [&'static str]),
    AllBut(&'static [&'static str]),
}

/// What a rule forbids naming: paths starting with one of these, or any path outside this crate
/// (the standard library and every dependency).
#[derive(Clone, Copy)]
enum Names {
    These(&'static [&'static str]),
    AnyOtherCrate,
}

/// One forbidden edge: modules in `from` must not name a path in `names`, except paths starting
/// with one of `unless`.
struct Rule {
    from: Scope,
    names: Names,
    unless: &'static [&'static str],
    why: &'static str,
}

/// The pure modules: no configuration, no I/O, no clock, no async, no CLI.
const PURE: &[&str] = &[
    "measure",
    "measurand",
    "verdict",
    "track",
    "inspect",
    "capability",
    // The line state but `line::shared` (the lock and the clock its milliseconds count from).
    "line::journal",
    "line::queue",
    "line::result",
    "line::state",
    "line::status",
    "plc::map",
    "plc::encode",
    "plc::registers",
];

/// All the pure modules may name outside the crate. An allow-list, so that a new dependency
/// (or a part of `std`) is I/O until someone shows here that it is not.
const PURE_MAY_NAME: &[&str] = &[
    // std's values, collections, traits and arithmetic: no file, socket, process, environment,
    // thread or clock among them.
    "std::array",
    "std::borrow",
    "std::cmp",
    "std::collections",
    "std::convert",
    "std::error",
    "std::f32",
    "std::f64",
    "std::fmt",
    "std::hash",
    "std::iter",
    "std::marker",
    "std::mem",
    "std::num",
    "std::ops",
    "std::slice",
    // Sharing immutable data between the worker and its caller; no lock, no atomics.
    "std::sync::Arc",
    // Points, planes, rotations and the least-squares fits.
    "nalgebra",
    // Derives only: the callers serialise results and parse recipes, not these modules.
    "serde",
    // The quality flags' type (`measure::Flags`).
    "bitflags",
    // RANSAC's sampling, from a generator the caller seeds, so results repeat. (`rand_distr`
    // is not used by a pure module today; `synth` and `eval` use it.)
    "rand",
    // The k-d tree behind the outlier filter and ICP's nearest neighbours.
    "kiddo",
    // Two-lane f64 vectors for the outlier filter's fast path (plain arithmetic, no I/O).
    "wide",
    // Typed errors (`derive(Error)`).
    "thiserror",
];

/// The forbidden edges. Paths are written from the crate (`crate::x`) or an external crate.
const FORBIDDEN: &[Rule] = &[
    Rule {
        from: Scope::Only(&["measure"]),
        names: Names::These(&["crate"]),
        unless: &["crate::frame", "crate::measurand", "crate::measure"],
        why: "measure imports only frame, the measurands' declaration and its own files",
    },
    Rule {
        from: Scope::Only(PURE),
        names: Names::AnyOtherCrate,
        unless: PURE_MAY_NAME,
        why: "pure modules name only PURE_MAY_NAME: no I/O, clock, async or CLI",
    },
    Rule {
        from: Scope::Only(&["camera"]),
        names: Names::These(&["crate::plc", "crate::line"]),
        unless: &[],
        why: "camera reports its own state; the daemon maps it to the line's",
    },
    Rule {
        from: Scope::Only(&["line"]),
        // `line::shared` is not pure (a lock, a clock), but no more than that: no transport,
        // no file, no socket, no runtime.
        names: Names::These(&[
            "crate::plc",
            "crate::opcua",
            "crate::store",
            "crate::plant",
            "crate::daemon",
            "crate::config",
            "tokio",
            "std::fs",
            "std::io",
            "std::net",
        ]),
        unless: &[],
        why: "the line state is transport-neutral; its views import it, never the other way",
    },
    Rule {
        from: Scope::Only(&["store", "plant"]),
        names: Names::These(&["crate::plc"]),
        unless: &[],
        why: "store and plant read the line state, never the PLC's registers",
    },
    Rule {
        from: Scope::AllBut(&["cli"]),
        names: Names::These(&["clap", "anyhow"]),
        unless: &[],
        why: "clap and anyhow live in cli only",
    },
    Rule {
        from: Scope::AllBut(&["cli"]),
        names: Names::These(&["crate::cli"]),
        unless: &[],
        why: "the command line is the outermost layer; nothing calls into it",
    },
    Rule {
        from: Scope::AllBut(&["cli", "daemon"]),
        names: Names::These(&["crate::daemon"]),
        unless: &[],
        why: "only the command line starts the daemon",
    },
    Rule {
        from: Scope::AllBut(&["cli", "daemon", "config"]),
        names: Names::These(&["crate::config"]),
        unless: &[],
        why: "config is the composition root; nothing below it imports it",
    },
    Rule {
        from: Scope::Only(&["store"]),
        names: Names::These(&[
            "crate::plc",
            "crate::plant",
            "crate::camera",
            "crate::render",
        ]),
        unless: &[],
        why: "the store keeps results and events; the PLC, the plant's links and the pictures \
              read them, and it names none of them nor a device",
    },
    Rule {
        from: Scope::Only(&["plant"]),
        names: Names::These(&["crate"]),
        unless: &[
            "crate::plant",
            "crate::store",
            "crate::verdict",
            "crate::capability",
            "crate::render",
            "crate::line",
            "crate::measurand",
            // Leaf helpers: bounded reads of its TLS and password files, throttled warnings.
            "crate::toml_file",
            "crate::throttled_log",
        ],
        why: "plant shows and forwards what the line published (store, line state, verdicts, \
              capability, pictures); it measures nothing and drives no device",
    },
    Rule {
        from: Scope::Only(&["opcua"]),
        names: Names::These(&["crate"]),
        unless: &[
            "crate::opcua",
            "crate::line",
            "crate::measurand",
            "crate::verdict",
            // Leaf helper: the gate's refused and failed accepts, logged once a minute.
            "crate::throttled_log",
        ],
        why: "OPC UA is a view of the line state as Modbus is: it reads the line and writes line \
              commands, never the PLC's registers, the store or a device",
    },
    Rule {
        from: Scope::Only(&["render"]),
        names: Names::These(&["crate"]),
        unless: &[
            "crate::render",
            "crate::frame",
            "crate::measure",
            "crate::verdict",
            "crate::capability",
            "crate::calib",
            "crate::recording",
        ],
        why: "render draws what it is handed (frames, measurements, verdicts, calibration and \
              capability figures) into PNGs; it reads no store and serves or drives nothing",
    },
    Rule {
        from: Scope::Only(&["eval"]),
        names: Names::These(&["crate::plc", "crate::plant", "crate::store"]),
        unless: &[],
        why: "eval's experiments run on recordings and synthetic scenes, never on the line's \
              results or links",
    },
    Rule {
        from: Scope::Only(&["capability"]),
        names: Names::These(&["crate"]),
        unless: &["crate::capability", "crate::measurand", "crate::verdict"],
        why: "capability is arithmetic on values the caller read, against the recipes' limits: \
              no experiment (synth), no picture (render draws it), no store",
    },
    Rule {
        from: Scope::Only(&["synth"]),
        names: Names::These(&["crate::render"]),
        unless: &[],
        why: "synth makes recordings; looking at them (the preview) is the command line's",
    },
];

/// A named exception to the rules: `module` may name paths starting with `path`.
struct Exception {
    module: &'static str,
    path: &'static str,
    why: &'static str,
}

/// Every exception must still be needed: one that allows nothing is a violation, so that it
/// goes once its cause has gone.
const EXCEPTIONS: &[Exception] = &[Exception {
    module: "measure::pipeline",
    path: "std::time::Instant",
    why: "the per-stage stopwatch: the times are reported beside the measurement (and left \
              out by `--no-timings`), never read by a stage, so the result does not depend on \
              the clock",
}];

/// At most this many files directly under `src/`.
const MAX_ROOT_FILES: usize = 9;
/// No function in `src/` longer than this, from its `fn` line to its closing brace.
const MAX_FUNCTION_LINES: usize = 150;
/// `src/main.rs` stays a hand-over to the library: fewer lines than this.
const MAIN_LINES_UNDER: usize = 40;
/// The crates every Rust file may name without a `Cargo.toml` entry.
const STANDARD_CRATES: &[&str] = &["std", "core", "alloc"];

/// Names a file binds, file-wide: `use a::b as c` binds `c`, `mod m` binds `m`; each name to
/// every crate-rooted path it was bound to (a name bound twice in two inline modules is
/// followed both ways).
type Bindings = BTreeMap<String, BTreeSet<Vec<String>>>;

/// One path a file names, resolved from the crate root (`crate::frame::Intrinsics`) or from an
/// external crate (`std::fs::read`).
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
struct Reference {
    file: String,
    line: usize,
    /// The module the reference is written in, e.g. `["plc", "map"]`; empty at the crate root.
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

/// Keywords that may stand right before an absolute path (`as ::std::…`, `-> ::std::…` is a
/// `>`); after any other name a `::` continues a path.
const KEYWORDS: &[&str] = &[
    "as", "async", "await", "box", "break", "const", "continue", "dyn", "else", "enum", "extern",
    "fn", "for", "if", "impl", "in", "let", "loop", "match", "mod", "move", "mut", "pub", "ref",
    "return", "static", "struct", "trait", "type", "unsafe", "use", "where", "while", "yield",
];

/// A `::` at `tokens[i]` that starts an absolute path (`::std::fs::read`): one that follows
/// neither a name, the `>` of generics (`->` and `=>` do not count) nor `)`.
fn starts_absolute_path(tokens: &[(Token, usize)], i: usize) -> bool {
    if !is_path_sep(tokens.get(i)) || ident(tokens.get(i + 1)).is_none() {
        return false;
    }
    let Some(before) = i.checked_sub(1) else {
        return true;
    };
    match &tokens[before].0 {
        Token::Ident(name) => KEYWORDS.contains(&name.as_str()),
        Token::Other(')') => false,
        Token::Other('>') => {
            let arrow = before.checked_sub(1).map(|k| tokens.get(k));
            arrow.is_some_and(|t| is(t, '-') || is(t, '='))
        }
        _ => true,
    }
}

/// The path `name::name::…` starting at `tokens[i]` and the index past it.
fn path_at(tokens: &[(Token, usize)], i: usize) -> (Vec<String>, usize) {
    let mut written: Vec<String> = ident(tokens.get(i))
        .map(str::to_owned)
        .into_iter()
        .collect();
    let mut j = i + 1;
    while is_path_sep(tokens.get(j)) {
        match ident(tokens.get(j + 1)) {
            Some(name) => written.push(name.to_owned()),
            None => break,
        }
        j += 2;
    }
    (written, j)
}

/// Where a path is written (file and line) and what it is resolved against: the module it is
/// written in, the names its file binds and the crates outside this one.
struct Site<'a> {
    file: &'a str,
    line: usize,
    here: &'a [String],
    bindings: &'a Bindings,
    roots: &'a BTreeSet<String>,
}

impl Site<'_> {
    /// A path as written, resolved: `super`/`self` against the module, `crate` kept, a bound
    /// name replaced by what it is bound to, an external crate kept; nothing for anything else
    /// (a local name). `absolute` for a path after a leading `::`, which names a crate only.
    fn resolve(&self, written: &[String], absolute: bool) -> Vec<Vec<String>> {
        let Some(first) = written.first() else {
            return Vec::new();
        };
        if absolute {
            return self
                .roots
                .contains(first)
                .then(|| written.to_vec())
                .into_iter()
                .collect();
        }
        if first == "crate" {
            return vec![written.to_vec()];
        }
        if first == "super" || first == "self" {
            let mut base = self.here.to_vec();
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
            return vec![path];
        }
        let mut paths: Vec<Vec<String>> = self
            .bindings
            .get(first)
            .into_iter()
            .flatten()
            .map(|bound| bound.iter().chain(&written[1..]).cloned().collect())
            .collect();
        if self.roots.contains(first) {
            paths.push(written.to_vec());
        }
        paths
    }
}

/// One leaf of a `use` tree.
#[derive(Debug)]
struct UseItem {
    /// The path as written, a trailing `self` dropped.
    path: Vec<String>,
    /// `path::*`.
    glob: bool,
    /// The name the item binds: its `as` name, else its last segment; none for `as _`, a glob.
    binds: Option<String>,
}

/// Expands the `use` tree starting at `tokens[i]` (after `use`) into its leaves; returns them
/// and the index past the tree.
fn use_tree(tokens: &[(Token, usize)], mut i: usize, prefix: &[String]) -> (Vec<UseItem>, usize) {
    let mut path = prefix.to_vec();
    let mut alias: Option<Option<String>> = None;
    let mut glob = false;
    let mut out = Vec::new();
    loop {
        if is_path_sep(tokens.get(i)) {
            i += 1;
        } else if ident(tokens.get(i)) == Some("as") {
            alias = Some(
                ident(tokens.get(i + 1))
                    .filter(|name| *name != "_")
                    .map(str::to_owned),
            );
            i += 2;
        } else if let Some(name) = ident(tokens.get(i)) {
            path.push(name.to_owned());
            i += 1;
        } else if is(tokens.get(i), '*') {
            glob = true;
            i += 1;
        } else if is(tokens.get(i), '{') {
            i += 1;
            while i < tokens.len() && !is(tokens.get(i), '}') {
                let (inner, next) = use_tree(tokens, i, &path);
                out.extend(inner);
                i = next.max(i + 1);
                if is(tokens.get(i), ',') {
                    i += 1;
                }
            }
            return (out, i + 1);
        } else {
            if path.len() > 1 && path.last().is_some_and(|last| last == "self") {
                path.pop();
            }
            let binds = match alias {
                Some(name) => name,
                None if glob => None,
                None => path.last().cloned(),
            };
            out.push(UseItem { path, glob, binds });
            return (out, i);
        }
    }
}

/// What one file says: the paths it names, the names it binds and the glob imports the
/// reading cannot follow (as violations).
#[derive(Default)]
struct Scan {
    references: Vec<Reference>,
    bindings: Bindings,
    globs: Vec<String>,
}

impl Scan {
    fn name(&mut self, site: &Site, path: Vec<String>) {
        self.references.push(Reference {
            file: site.file.to_owned(),
            line: site.line,
            module: site.here.to_vec(),
            path,
        });
    }

    /// Reads the path at `tokens[i]` (after a leading `::` if `absolute`); returns the index past it.
    fn read_path(
        &mut self,
        site: &Site,
        tokens: &[(Token, usize)],
        i: usize,
        absolute: bool,
    ) -> usize {
        let (written, next) = path_at(tokens, i);
        for path in site.resolve(&written, absolute) {
            self.name(site, path);
        }
        next
    }

    /// Reads `extern crate name [as alias];` from `tokens[i]` (at `extern`); returns the index
    /// past it.
    fn read_extern_crate(&mut self, site: &Site, tokens: &[(Token, usize)], i: usize) -> usize {
        let (written, mut next) = path_at(tokens, i + 2);
        let mut binds = written.first().cloned();
        if ident(tokens.get(next)) == Some("as") {
            binds = ident(tokens.get(next + 1))
                .filter(|n| *n != "_")
                .map(str::to_owned);
            next += 2;
        }
        for path in site.resolve(&written, false) {
            if let Some(name) = &binds {
                self.bind(name, path.clone());
            }
            self.name(site, path);
        }
        next
    }

    /// Reads the `use` item at `tokens[i]` (at `use`); returns the index past it.
    fn read_use(&mut self, site: &Site, tokens: &[(Token, usize)], i: usize) -> usize {
        let (file, line) = (site.file, site.line);
        let (items, next) = use_tree(tokens, i + 1, &[]);
        for item in items {
            let paths = site.resolve(&item.path, false);
            if item.glob && site.here.is_empty() {
                self.globs.push(format!(
                    "{file}:{line}: glob import at the crate root (its names would reach \
                     every module as `crate::…` unseen; name them)"
                ));
            } else if item.glob && paths.iter().any(|p| p == &["crate"]) {
                self.globs.push(format!(
                    "{file}:{line}: {} → glob import of the crate root (it hides which \
                     modules are named; name them)",
                    module_name(site.here)
                ));
            }
            for path in paths {
                if let Some(name) = &item.binds {
                    self.bind(name, path.clone());
                }
                self.name(site, path);
            }
        }
        next
    }

    fn bind(&mut self, name: &str, path: Vec<String>) {
        self.bindings
            .entry(name.to_owned())
            .or_default()
            .insert(path);
    }
}

/// Reads one file with the names `known` to be bound in it (from an earlier reading).
fn scan(
    file: &str,
    module: &[String],
    tokens: &[(Token, usize)],
    known: &Bindings,
    roots: &BTreeSet<String>,
) -> Scan {
    let mut scan = Scan::default();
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
        let site = Site {
            file,
            line: tokens[i].1,
            here: &here,
            bindings: known,
            roots,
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
            Token::Ident(word) if word == "mod" => {
                if let Some(name) = ident(tokens.get(i + 1)) {
                    let child = ["crate"].iter().map(|s| (*s).to_owned());
                    scan.bind(
                        name,
                        child
                            .chain(here.iter().cloned())
                            .chain([name.to_owned()])
                            .collect(),
                    );
                    if is(tokens.get(i + 2), '{') {
                        inline.push((name.to_owned(), depth));
                    }
                }
            }
            Token::Ident(word) if word == "extern" && ident(tokens.get(i + 1)) == Some("crate") => {
                i = scan.read_extern_crate(&site, tokens, i);
                continue;
            }
            Token::Ident(word) if word == "use" => {
                i = scan.read_use(&site, tokens, i);
                continue;
            }
            Token::Punct("::") if starts_absolute_path(tokens, i) => {
                i = scan.read_path(&site, tokens, i + 1, true);
                continue;
            }
            Token::Ident(name)
                if is_path_sep(tokens.get(i + 1))
                    && !is_path_sep(tokens.get(i.wrapping_sub(1)))
                    && !KEYWORDS.contains(&name.as_str()) =>
            {
                i = scan.read_path(&site, tokens, i, false);
                continue;
            }
            _ => {}
        }
        i += 1;
    }
    scan
}

/// Reads a file until the names it binds stop changing (`use std as s; use s::fs as f;` takes
/// three readings).
fn scan_file(
    file: &str,
    module: &[String],
    tokens: &[(Token, usize)],
    roots: &BTreeSet<String>,
) -> Scan {
    let mut known = Bindings::new();
    for _ in 0..8 {
        let read = scan(file, module, tokens, &known, roots);
        if read.bindings == known {
            return read;
        }
        known = read.bindings;
    }
    scan(file, module, tokens, &known, roots)
}

/// Every reference also followed through the bindings of the modules it passes:
/// `crate::frame::Mode`, where `frame` says `pub use crate::camera::Mode`, also names
/// `crate::camera::Mode`.
fn through_reexports(
    references: Vec<Reference>,
    bindings: &BTreeMap<Vec<String>, Bindings>,
) -> Vec<Reference> {
    let mut all: BTreeSet<Reference> = BTreeSet::new();
    let mut pending = references;
    while let Some(reference) = pending.pop() {
        // A binding that names itself deeper (`use self::a::b as a`) would grow without end.
        if reference.path.len() > 32 || !all.insert(reference.clone()) {
            continue;
        }
        let path = &reference.path;
        if path.first().map(String::as_str) != Some("crate") {
            continue;
        }
        for at in 1..path.len() {
            let Some(bound) = bindings.get(&path[1..at]).and_then(|b| b.get(&path[at])) else {
                continue;
            };
            for target in bound {
                if target[..] != path[..=at] {
                    let mut followed = reference.clone();
                    followed.path = target.iter().chain(&path[at + 1..]).cloned().collect();
                    pending.push(followed);
                }
            }
        }
    }
    all.into_iter().collect()
}

fn module_name(module: &[String]) -> String {
    if module.is_empty() {
        "(crate root)".to_owned()
    } else {
        module.join("::")
    }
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
        Scope::AllBut(modules) => !within(modules),
    }
}

fn path_starts_with(path: &[String], prefix: &str) -> bool {
    let prefix: Vec<&str> = prefix.split("::").collect();
    path.len() >= prefix.len() && path.iter().zip(&prefix).all(|(a, b)| a == b)
}

/// `rule` forbids what `reference` names (an [`EXCEPTIONS`] entry may still allow it).
fn forbids(rule: &Rule, reference: &Reference) -> bool {
    let path = &reference.path;
    let named = match rule.names {
        Names::These(prefixes) => prefixes.iter().any(|to| path_starts_with(path, to)),
        Names::AnyOtherCrate => path.first().is_some_and(|root| root != "crate"),
    };
    named
        && scope_matches(rule.from, &reference.module)
        && !rule.unless.iter().any(|ok| path_starts_with(path, ok))
}

/// The [`EXCEPTIONS`] entry allowing what `reference` names, by its index.
fn excepted(reference: &Reference) -> Option<usize> {
    EXCEPTIONS.iter().position(|exception| {
        path_starts_with(&reference.module, exception.module)
            && path_starts_with(&reference.path, exception.path)
    })
}

/// The module a crate path points into: the deepest module of `modules` it passes
/// (`crate::plc::map::CameraState` → `plc::map`), at least its top-level name; none for a path
/// outside the crate.
fn target_module(path: &[String], modules: &BTreeSet<Vec<String>>) -> Option<Vec<String>> {
    if path.first().map(String::as_str) != Some("crate") || path.len() < 2 {
        return None;
    }
    let inside = &path[1..];
    let known = (1..=inside.len())
        .rev()
        .find(|&k| modules.contains(&inside[..k]))
        .unwrap_or(1);
    Some(inside[..known].to_vec())
}

/// An import between two rooms of one folder: the folder (empty for `src/`), the room it is
/// written in and the room it names.
type RoomEdge = (Vec<String>, String, String);

/// The rooms `reference`, written in a file of module `room`, joins: the children of the
/// deepest folder holding both ends (`daemon::health` → `crate::daemon::queue::X` is `health →
/// queue` in `daemon`; `measure::stages::top` → `crate::measure::pipeline::X` is `stages →
/// pipeline` in `measure`). None for a path outside the crate, within one room, or between a
/// folder's own file (`mod.rs`) and what it holds: that file is the folder's face, which its
/// rooms may use and which may use them.
fn room_edge(
    room: &[String],
    reference: &Reference,
    modules: &BTreeSet<Vec<String>>,
) -> Option<RoomEdge> {
    let target = target_module(&reference.path, modules)?;
    let shared = room.iter().zip(&target).take_while(|(a, b)| a == b).count();
    let (from, to) = (room.get(shared)?, target.get(shared)?);
    Some((room[..shared].to_vec(), from.clone(), to.clone()))
}

/// One cycle through `start` in `graph` (room → the rooms it imports), if any.
fn cycle_through(graph: &Graph, start: &str) -> Option<Vec<String>> {
    fn walk(
        graph: &Graph,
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

/// The crates a path may start with besides `crate`: the standard ones and the `[dependencies]`
/// of `cargo_toml`, as code spells them (`tokio-modbus` → `tokio_modbus`).
fn external_crates(cargo_toml: &str) -> BTreeSet<String> {
    let manifest: toml::Table = cargo_toml.parse().expect("Cargo.toml is TOML");
    let dependencies = manifest
        .get("dependencies")
        .and_then(toml::Value::as_table)
        .expect("Cargo.toml has [dependencies]");
    STANDARD_CRATES
        .iter()
        .map(|name| (*name).to_owned())
        .chain(dependencies.keys().map(|name| name.replace('-', "_")))
        .collect()
}

/// The file opens with a `//!` (or `/*!`) doc, after any `#![…]` attributes.
fn has_module_doc(text: &str) -> bool {
    text.lines()
        .map(str::trim_start)
        .find(|line| !line.is_empty() && !line.starts_with("#!["))
        .is_some_and(|line| line.starts_with("//!") || line.starts_with("/*!"))
}

/// Violations of the files' shape: too many at the root, a long `main.rs`, a missing doc.
fn layout_violations(sources: &[(PathBuf, String)]) -> Vec<String> {
    let mut violations = Vec::new();
    let root_files = sources
        .iter()
        .filter(|(path, _)| path.components().count() == 1)
        .count();
    if root_files > MAX_ROOT_FILES {
        violations.push(format!(
            "src/: {root_files} files at the root, at most {MAX_ROOT_FILES}"
        ));
    }
    for (relative, text) in sources {
        let file = format!("src/{}", relative.display());
        let lines = text.lines().count();
        if relative == Path::new("main.rs") && lines >= MAIN_LINES_UNDER {
            violations.push(format!(
                "{file}: {lines} lines, fewer than {MAIN_LINES_UNDER} (the binary only hands over to cli::main)"
            ));
        }
        if !has_module_doc(text) {
            violations.push(format!(
                "{file}:1: no `//!` doc saying what the module owns"
            ));
        }
    }
    violations
}

/// Every violation in the given sources (`src/`-relative path, text), one line each; `crates`
/// are the names a path outside this crate may start with.
fn check(sources: &[(PathBuf, String)], crates: &BTreeSet<String>) -> Vec<String> {
    check_counting_exceptions(sources, crates).0
}

/// [`check`], and the indices of the [`EXCEPTIONS`] that allowed something.
fn check_counting_exceptions(
    sources: &[(PathBuf, String)],
    crates: &BTreeSet<String>,
) -> (Vec<String>, BTreeSet<usize>) {
    let mut violations = layout_violations(sources);
    let mut references = Vec::new();
    let mut bindings: BTreeMap<Vec<String>, Bindings> = BTreeMap::new();
    for (relative, text) in sources {
        let file = format!("src/{}", relative.display());
        let module = module_of(relative);
        let tokens = tokenize(text);
        for (name, line, length) in long_functions(&tokens) {
            violations.push(format!(
                "{file}:{line}: fn {name} is {length} lines, at most {MAX_FUNCTION_LINES}"
            ));
        }
        let read = scan_file(&file, &module, &tokens, crates);
        violations.extend(read.globs);
        references.extend(read.references);
        bindings.entry(module).or_default().extend(read.bindings);
    }
    let rooms: BTreeMap<String, Vec<String>> = sources
        .iter()
        .map(|(relative, _)| (format!("src/{}", relative.display()), module_of(relative)))
        .collect();
    let modules: BTreeSet<Vec<String>> = rooms.values().cloned().collect();
    let mut edges: BTreeMap<RoomEdge, Reference> = BTreeMap::new();
    let mut reported = BTreeSet::new();
    let mut used = BTreeSet::new();
    for reference in through_reexports(references, &bindings) {
        let mut forbidden: Vec<&Rule> = FORBIDDEN
            .iter()
            .filter(|rule| forbids(rule, &reference))
            .collect();
        if let (Some(index), false) = (excepted(&reference), forbidden.is_empty()) {
            println!(
                "excepted: {}:{}: {} ({})",
                reference.file,
                reference.line,
                reference.path.join("::"),
                EXCEPTIONS[index].why
            );
            used.insert(index);
            forbidden.clear();
        }
        for rule in forbidden {
            let violation = format!(
                "{}:{}: {} → {} ({})",
                reference.file,
                reference.line,
                module_name(&reference.module),
                reference.path.join("::"),
                rule.why
            );
            if reported.insert(violation.clone()) {
                violations.push(violation);
            }
        }
        // The file's module, not an inline `mod` in it: an inline module is part of its file's
        // room.
        let room = rooms.get(&reference.file).map_or(&[][..], Vec::as_slice);
        if let Some(edge) = room_edge(room, &reference, &modules) {
            edges.entry(edge).or_insert(reference);
        }
    }
    violations.extend(cycles(&edges));
    (violations, used)
}

/// The [`EXCEPTIONS`] not among `used`: each one a violation.
fn unused_exceptions(used: &BTreeSet<usize>) -> Vec<String> {
    EXCEPTIONS
        .iter()
        .enumerate()
        .filter(|(index, _)| !used.contains(index))
        .map(|(_, e)| {
            format!(
                "exception {} → {}: allows nothing any more; remove it",
                e.module, e.path
            )
        })
        .collect()
}

/// The import graph of one folder: room → the rooms it imports.
type Graph = BTreeMap<String, BTreeSet<String>>;

/// The graph of every folder (keyed by its module path, empty for `src/`).
fn folder_graphs(edges: &BTreeMap<RoomEdge, Reference>) -> BTreeMap<Vec<String>, Graph> {
    let mut graphs: BTreeMap<Vec<String>, Graph> = BTreeMap::new();
    for (folder, from, to) in edges.keys() {
        graphs
            .entry(folder.clone())
            .or_default()
            .entry(from.clone())
            .or_default()
            .insert(to.clone());
    }
    graphs
}

/// Every cycle among the rooms of a folder, at every level (the top-level modules, the files
/// and subfolders of `daemon/`, of `plant/web/`, …), each once, with the line of every edge in
/// it. Also prints the graphs and the top level's height, for `--nocapture` readers.
fn cycles(edges: &BTreeMap<RoomEdge, Reference>) -> Vec<String> {
    let graphs = folder_graphs(edges);
    for (folder, graph) in &graphs {
        let place = if folder.is_empty() {
            String::new()
        } else {
            format!("{}: ", folder.join("::"))
        };
        for (from, to) in graph {
            let to: Vec<&str> = to.iter().map(String::as_str).collect();
            println!("{place}{from} → {}", to.join(", "));
        }
    }
    if let Some(top) = graphs.get(&Vec::new()) {
        let rooms: BTreeSet<&String> = top.keys().chain(top.values().flatten()).collect();
        if let Some(chain) = longest_chain(top) {
            println!(
                "floors: {} top-level modules on {} floors, the tallest stack {}",
                rooms.len(),
                chain.len(),
                chain.join(" → ")
            );
        }
    }
    let mut violations = Vec::new();
    for (folder, graph) in &graphs {
        let mut reported: BTreeSet<BTreeSet<String>> = BTreeSet::new();
        for start in graph.keys() {
            let Some(cycle) = cycle_through(graph, start) else {
                continue;
            };
            if !reported.insert(cycle.iter().cloned().collect()) {
                continue;
            }
            let place = if folder.is_empty() {
                "cycle".to_owned()
            } else {
                format!("cycle in {}", folder.join("::"))
            };
            let mut message = format!("{place}: {} → {}", cycle.join(" → "), cycle[0]);
            for (k, from) in cycle.iter().enumerate() {
                let to = &cycle[(k + 1) % cycle.len()];
                if let Some(r) = edges.get(&(folder.clone(), from.clone(), to.clone())) {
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
    }
    violations
}

/// The longest import chain of an acyclic `graph`, importer first: its length is the number
/// of floors the rooms stand on. None if the graph has a cycle.
fn longest_chain(graph: &Graph) -> Option<Vec<String>> {
    fn below(
        graph: &Graph,
        room: &str,
        known: &mut BTreeMap<String, Vec<String>>,
        open: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(chain) = known.get(room) {
            return Some(chain.clone());
        }
        if !open.insert(room.to_owned()) {
            return None;
        }
        let mut tallest = Vec::new();
        for next in graph.get(room).into_iter().flatten() {
            let chain = below(graph, next, known, open)?;
            if chain.len() > tallest.len() {
                tallest = chain;
            }
        }
        open.remove(room);
        tallest.insert(0, room.to_owned());
        known.insert(room.to_owned(), tallest.clone());
        Some(tallest)
    }
    let (mut known, mut open) = (BTreeMap::new(), BTreeSet::new());
    let mut tallest = Vec::new();
    for room in graph.keys() {
        let chain = below(graph, room, &mut known, &mut open)?;
        if chain.len() > tallest.len() {
            tallest = chain;
        }
    }
    Some(tallest)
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

fn crates() -> BTreeSet<String> {
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR")).join("Cargo.toml");
    external_crates(&std::fs::read_to_string(manifest).expect("Cargo.toml is readable"))
}

#[test]
fn the_source_tree_keeps_its_architecture() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut sources = Vec::new();
    rust_files(&src, &src, &mut sources);
    assert!(sources.len() > 20, "found the sources");
    for entry in ["lib.rs", "main.rs"] {
        assert!(
            sources.iter().any(|(path, _)| path == Path::new(entry)),
            "src/{entry} is read"
        );
    }
    let (mut violations, used) = check_counting_exceptions(&sources, &crates());
    violations.extend(unused_exceptions(&used));
    assert!(
        violations.is_empty(),
        "{} architecture violations:\n{}",
        violations.len(),
        violations.join("\n")
    );
}

/// Made-up sources, each opened with a `//!` doc line (so their code starts on line 2).
fn made_up(files: &[(&str, &str)]) -> Vec<(PathBuf, String)> {
    files
        .iter()
        .map(|(path, text)| (PathBuf::from(path), format!("//! Made up.\n{text}")))
        .collect()
}

/// `check` on `sources` gives exactly `expected`, in any order.
fn assert_violations(sources: &[(PathBuf, String)], crates: &BTreeSet<String>, expected: &[&str]) {
    let mut found = check(sources, crates);
    found.sort();
    let mut expected: Vec<String> = expected.iter().map(|s| (*s).to_owned()).collect();
    expected.sort();
    assert_eq!(found, expected);
}

const PURE_WHY: &str = "pure modules name only PURE_MAY_NAME: no I/O, clock, async or CLI";

#[test]
fn the_checker_names_a_made_up_cycle_with_its_lines() {
    let violations = check(
        &made_up(&[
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
        ]),
        &crates(),
    );
    assert_eq!(violations.len(), 1, "{violations:?}");
    assert_eq!(
        violations[0],
        "cycle: a → b → a\n    src/a/mod.rs:3: a → crate::b::Thing\n    src/b.rs:4: b → crate::a::g"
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
    assert_violations(
        &made_up(&files),
        &crates(),
        &[
            "src/: 10 files at the root, at most 9",
            "src/camera/live.rs:2: camera::live → crate::plc::map::CameraState (camera reports its own state; the daemon maps it to the line's)",
            "src/measure/mod.rs:2: measure → std::fs (pure modules name only PURE_MAY_NAME: no I/O, clock, async or CLI)",
            "src/measure/mod.rs:2: measure → std::io (pure modules name only PURE_MAY_NAME: no I/O, clock, async or CLI)",
            "src/measure/mod.rs:3: measure → crate::config::Config (measure imports only frame, the measurands' declaration and its own files)",
            "src/measure/mod.rs:3: measure → crate::config::Config (config is the composition root; nothing below it imports it)",
            "src/plc/map.rs:2: plc::map → clap::ValueEnum (pure modules name only PURE_MAY_NAME: no I/O, clock, async or CLI)",
            "src/plc/map.rs:2: plc::map → clap::ValueEnum (clap and anyhow live in cli only)",
            "src/synth.rs:2: fn long is 152 lines, at most 150",
        ],
    );
}

#[test]
fn the_checker_reports_globs_it_cannot_follow() {
    let glob_of_root =
        "glob import of the crate root (it hides which modules are named; name them)";
    assert_violations(
        &made_up(&[
            (
                "camera/mod.rs",
                "use super::*;\nfn f() -> plc::map::CameraState { todo!() }\n",
            ),
            ("track.rs", "use crate::*;\n"),
            ("verdict.rs", "use crate::{frame, *};\n"),
            ("lib.rs", "pub mod plc;\npub use plc::map::*;\n"),
            // Globs of a module below the root are fine: the module's path is counted.
            ("plc/map.rs", "use super::*;\n"),
            ("measure/mod.rs", "use self::edges::*;\nmod edges;\n"),
        ]),
        &crates(),
        &[
            &format!("src/camera/mod.rs:2: camera → {glob_of_root}"),
            &format!("src/track.rs:2: track → {glob_of_root}"),
            &format!("src/verdict.rs:2: verdict → {glob_of_root}"),
            "src/lib.rs:3: glob import at the crate root (its names would reach every module as `crate::…` unseen; name them)",
        ],
    );
}

#[test]
fn the_checker_reads_paths_after_a_leading_path_separator() {
    assert_violations(
        &made_up(&[
            (
                "measure/mod.rs",
                "fn f() {\n    let _ = ::std::fs::read(\"x\");\n    let v = Vec::<u8>::new();\n}\nfn g() -> ::std::io::Result<()> { Ok(()) }\n",
            ),
            (
                "track.rs",
                "fn h(x: u8) { match x { _ => ::tokio::spawn(j()) } }\n",
            ),
            (
                "verdict.rs",
                "impl ::std::fmt::Display for V {}\nfn k() -> Box<dyn ::std::any::Any> { todo!() }\n",
            ),
        ]),
        &crates(),
        &[
            &format!("src/measure/mod.rs:3: measure → std::fs::read ({PURE_WHY})"),
            &format!("src/measure/mod.rs:6: measure → std::io::Result ({PURE_WHY})"),
            &format!("src/track.rs:2: track → tokio::spawn ({PURE_WHY})"),
            &format!("src/verdict.rs:3: verdict → std::any::Any ({PURE_WHY})"),
        ],
    );
}

#[test]
fn the_checker_reads_the_dependencies_and_allows_the_pure_modules_a_list() {
    let cargo_toml = "[package]\nname = \"x\"\n[dependencies]\nserde-json = \"1\"\nnalgebra = { version = \"0.35\" }\n[dev-dependencies]\ntempfile = \"3\"\n";
    let made_up_crates = external_crates(cargo_toml);
    assert_eq!(
        made_up_crates
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
        ["alloc", "core", "nalgebra", "serde_json", "std"]
    );
    let real = crates();
    assert!(
        real.contains("tokio_modbus")
            && real.contains("openni2_sys")
            && !real.contains("criterion")
    );
    assert_violations(
        &made_up(&[
            (
                "measure/mod.rs",
                "use serde_json::to_string;\nuse nalgebra::Vector3;\nuse std::process::Command;\nuse std::collections::HashMap;\nuse tempfile::tempdir;\nuse std::time::Instant;\nfn f() { core::ptr::null::<u8>(); }\n",
            ),
            // The one named exception.
            ("measure/pipeline.rs", "use std::time::Instant;\n"),
            (
                "inspect.rs",
                "use std::time::Instant;\nuse std::sync::{Arc, Mutex};\n",
            ),
            // Not pure: anything goes.
            (
                "camera/live.rs",
                "use serde_json::Value;\nuse std::process::Command;\n",
            ),
        ]),
        &made_up_crates,
        &[
            &format!("src/measure/mod.rs:2: measure → serde_json::to_string ({PURE_WHY})"),
            &format!("src/measure/mod.rs:4: measure → std::process::Command ({PURE_WHY})"),
            &format!("src/measure/mod.rs:7: measure → std::time::Instant ({PURE_WHY})"),
            &format!("src/measure/mod.rs:8: measure → core::ptr::null ({PURE_WHY})"),
            &format!("src/inspect.rs:2: inspect → std::time::Instant ({PURE_WHY})"),
            &format!("src/inspect.rs:3: inspect → std::sync::Mutex ({PURE_WHY})"),
        ],
    );
}

#[test]
fn the_checker_holds_every_plc_file_but_the_server_pure() {
    assert_violations(
        &made_up(&[
            ("plc/encode.rs", "use std::io::Write;\n"),
            ("plc/registers.rs", "use std::fs;\n"),
            ("plc/map.rs", "use std::net::TcpStream;\n"),
            ("plc/server.rs", "use tokio::net::TcpListener;\n"),
        ]),
        &crates(),
        &[
            &format!("src/plc/encode.rs:2: plc::encode → std::io::Write ({PURE_WHY})"),
            &format!("src/plc/registers.rs:2: plc::registers → std::fs ({PURE_WHY})"),
            &format!("src/plc/map.rs:2: plc::map → std::net::TcpStream ({PURE_WHY})"),
        ],
    );
}

#[test]
fn the_checker_keeps_the_line_state_pure_and_below_its_views() {
    let line_why = "the line state is transport-neutral; its views import it, never the other way";
    let views_why = "store and plant read the line state, never the PLC's registers";
    let store_why = "the store keeps results and events; the PLC, the plant's links and the \
                     pictures read them, and it names none of them nor a device";
    let plant_why = "plant shows and forwards what the line published (store, line state, \
                     verdicts, capability, pictures); it measures nothing and drives no device";
    assert_violations(
        &made_up(&[
            ("line/state.rs", "fn f() { tokio::spawn(g()); }\n"),
            ("line/queue.rs", "use crate::plc::registers::ir;\n"),
            ("line/status.rs", "use crate::store::ResultRecord;\n"),
            // The lock and the clock: not pure, but still below its views.
            (
                "line/shared.rs",
                "use std::sync::Mutex;\nuse std::time::Instant;\nuse crate::daemon::Daemon;\n\
                 use tokio::net::TcpStream;\n",
            ),
            ("line/journal.rs", "use crate::config::StoreConfig;\n"),
            ("store/record.rs", "use crate::plc::encode::verdict_word;\n"),
            ("plant/web/live.rs", "use crate::plc::readout;\n"),
        ]),
        &crates(),
        &[
            &format!("src/line/state.rs:2: line::state → tokio::spawn ({PURE_WHY})"),
            &format!("src/line/state.rs:2: line::state → tokio::spawn ({line_why})"),
            &format!("src/line/queue.rs:2: line::queue → crate::plc::registers::ir ({line_why})"),
            &format!(
                "src/line/status.rs:2: line::status → crate::store::ResultRecord ({line_why})"
            ),
            "src/line/shared.rs:4: line::shared → crate::daemon::Daemon (only the command line starts the daemon)",
            &format!("src/line/shared.rs:4: line::shared → crate::daemon::Daemon ({line_why})"),
            &format!("src/line/shared.rs:5: line::shared → tokio::net::TcpStream ({line_why})"),
            "src/line/journal.rs:2: line::journal → crate::config::StoreConfig (config is the composition root; nothing below it imports it)",
            &format!(
                "src/line/journal.rs:2: line::journal → crate::config::StoreConfig ({line_why})"
            ),
            &format!(
                "src/store/record.rs:2: store::record → crate::plc::encode::verdict_word ({views_why})"
            ),
            &format!(
                "src/plant/web/live.rs:2: plant::web::live → crate::plc::readout ({views_why})"
            ),
            // The rooms' own rules for store and plant see the same two lines.
            &format!(
                "src/store/record.rs:2: store::record → crate::plc::encode::verdict_word ({store_why})"
            ),
            &format!(
                "src/plant/web/live.rs:2: plant::web::live → crate::plc::readout ({plant_why})"
            ),
        ],
    );
}

#[test]
fn the_checker_keeps_cli_and_daemon_outermost_and_reads_lib_rs() {
    assert_violations(
        &made_up(&[
            ("render/mod.rs", "use crate::cli::values;\n"),
            ("camera/live.rs", "fn f() { crate::daemon::start(); }\n"),
            ("config.rs", "use crate::daemon::Daemon;\n"),
            // The command line may name both.
            (
                "cli/run.rs",
                "use crate::daemon::Daemon;\nuse crate::cli::values;\n",
            ),
            (
                "lib.rs",
                "pub mod cli;\npub mod config;\npub use anyhow::Result;\npub use config::Config;\n",
            ),
        ]),
        &crates(),
        &[
            "src/render/mod.rs:2: render → crate::cli::values (the command line is the outermost layer; nothing calls into it)",
            "src/render/mod.rs:2: render → crate::cli::values (render draws what it is handed (frames, measurements, verdicts, calibration and capability figures) into PNGs; it reads no store and serves or drives nothing)",
            "src/camera/live.rs:2: camera::live → crate::daemon::start (only the command line starts the daemon)",
            "src/config.rs:2: config → crate::daemon::Daemon (only the command line starts the daemon)",
            "src/lib.rs:4: (crate root) → anyhow::Result (clap and anyhow live in cli only)",
            "src/lib.rs:5: (crate root) → crate::config::Config (config is the composition root; nothing below it imports it)",
        ],
    );
}

#[test]
fn the_checker_follows_aliases_and_reexports() {
    let camera_why = "camera reports its own state; the daemon maps it to the line's";
    assert_violations(
        &made_up(&[
            (
                "measure/mod.rs",
                "use std as s;\nfn f() { s::fs::read(\"x\"); }\n",
            ),
            (
                "verdict.rs",
                "extern crate clap as c;\n#[derive(c::Parser)]\nstruct A;\n",
            ),
            (
                "camera/live.rs",
                "use crate::plc as p;\nfn f() -> p::map::CameraState { todo!() }\n",
            ),
            (
                "track.rs",
                "use std as s;\nuse s::net as n;\nfn f() { n::TcpStream::connect(\"x\"); }\n",
            ),
            // A re-export does not launder a path.
            ("frame.rs", "pub use crate::plc::map as wire;\n"),
            (
                "camera/mod.rs",
                "fn f() -> crate::frame::wire::CameraState { todo!() }\n",
            ),
        ]),
        &crates(),
        &[
            &format!("src/measure/mod.rs:2: measure → std ({PURE_WHY})"),
            &format!("src/measure/mod.rs:3: measure → std::fs::read ({PURE_WHY})"),
            &format!("src/verdict.rs:2: verdict → clap ({PURE_WHY})"),
            "src/verdict.rs:2: verdict → clap (clap and anyhow live in cli only)",
            &format!("src/verdict.rs:3: verdict → clap::Parser ({PURE_WHY})"),
            "src/verdict.rs:3: verdict → clap::Parser (clap and anyhow live in cli only)",
            &format!("src/camera/live.rs:2: camera::live → crate::plc ({camera_why})"),
            &format!(
                "src/camera/live.rs:3: camera::live → crate::plc::map::CameraState ({camera_why})"
            ),
            &format!("src/track.rs:2: track → std ({PURE_WHY})"),
            &format!("src/track.rs:3: track → std::net ({PURE_WHY})"),
            &format!("src/track.rs:4: track → std::net::TcpStream::connect ({PURE_WHY})"),
            &format!("src/camera/mod.rs:2: camera → crate::plc::map::CameraState ({camera_why})"),
        ],
    );
}

#[test]
fn the_checker_keeps_main_short_and_every_module_documented() {
    let long_main = format!("//! The binary.\nfn main() {{}}\n{}", "//\n".repeat(38));
    let files = [
        ("main.rs", long_main.as_str()),
        ("track.rs", "pub struct T;\n"),
        (
            "inspect.rs",
            "/// An outer doc is not the module's.\npub struct I;\n",
        ),
        (
            "verdict.rs",
            "#![allow(unused)]\n\n//! Documented after its attributes.\n",
        ),
        ("plc/mod.rs", "/*! Documented. */\n"),
    ];
    let sources: Vec<(PathBuf, String)> = files
        .iter()
        .map(|(path, text)| (PathBuf::from(path), (*text).to_owned()))
        .collect();
    assert_violations(
        &sources,
        &crates(),
        &[
            "src/main.rs: 40 lines, fewer than 40 (the binary only hands over to cli::main)",
            "src/track.rs:1: no `//!` doc saying what the module owns",
            "src/inspect.rs:1: no `//!` doc saying what the module owns",
        ],
    );
}

/// Public items — functions, types, traits, constants, statics — that carry no `///` doc.
/// This stands in for rustc's `missing_docs`, which is off because it also demands a doc on
/// every field and variant, where `/// The file.` above `path` says nothing. Items inside a
/// `#[cfg(test)]` module, `pub(crate)`/`pub(super)` items and `pub mod` lines (their file has
/// a `//!`) are exempt.
fn undocumented_public_items(sources: &[(PathBuf, String)]) -> Vec<String> {
    const ITEMS: &[&str] = &[
        "fn ",
        "const fn ",
        "async fn ",
        "unsafe fn ",
        "struct ",
        "enum ",
        "trait ",
        "const ",
        "static ",
        "type ",
        "union ",
    ];
    let mut missing = Vec::new();
    for (relative, text) in sources {
        let lines: Vec<&str> = text.lines().collect();
        let mut in_test_module = false;
        for (i, line) in lines.iter().enumerate() {
            let trimmed = line.trim_start();
            if trimmed.starts_with("#[cfg(test)]") {
                in_test_module = true;
            }
            let Some(rest) = trimmed.strip_prefix("pub ") else {
                continue;
            };
            if in_test_module || !ITEMS.iter().any(|item| rest.starts_with(item)) {
                continue;
            }
            let documented = lines[..i]
                .iter()
                .rev()
                .map(|l| l.trim_start())
                .find(|l| !l.starts_with("#[") && !l.starts_with("#!["))
                .is_some_and(|l| l.starts_with("///") || l.starts_with("#[doc"));
            if !documented {
                missing.push(format!(
                    "src/{}:{}: `{}` has no doc",
                    relative.display(),
                    i + 1,
                    trimmed.trim_end_matches(['{', ' '])
                ));
            }
        }
    }
    missing
}

#[test]
fn every_public_item_is_documented() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut sources = Vec::new();
    rust_files(&src, &src, &mut sources);
    let missing = undocumented_public_items(&sources);
    assert!(
        missing.is_empty(),
        "{} public items without a doc:\n{}",
        missing.len(),
        missing.join("\n")
    );
}

#[test]
fn the_doc_check_names_an_undocumented_item_and_passes_a_documented_one() {
    let sources = made_up(&[(
        "frame.rs",
        "/// Documented.\n#[derive(Debug)]\npub struct Seen;\npub fn bare() {}\npub(crate) fn inner() {}\n\
         #[cfg(test)]\nmod tests {\n    pub fn helper() {}\n}\n",
    )]);
    assert_eq!(
        undocumented_public_items(&sources),
        ["src/frame.rs:5: `pub fn bare() {}` has no doc"]
    );
}

#[test]
fn the_checker_names_cycles_inside_folders_at_every_level() {
    assert_violations(
        &made_up(&[
            ("lib.rs", "pub mod d;\npub mod m;\n"),
            // The folder's own file may use its rooms, and they what it declares.
            (
                "d/mod.rs",
                "mod a;\nmod b;\nmod c;\nuse a::X;\npub struct Shared;\n",
            ),
            ("d/a.rs", "use super::b::Y;\nuse super::Shared;\n"),
            ("d/b.rs", "fn f() -> super::c::Z { todo!() }\n"),
            ("d/c.rs", "use crate::d::a::X;\n"),
            // A subfolder is one room of its folder, and a folder of its own.
            ("m/mod.rs", "mod pipeline;\nmod stages;\n"),
            (
                "m/pipeline.rs",
                "use super::stages::belt::Belt;\npub struct Reject;\n",
            ),
            ("m/stages/mod.rs", "pub mod belt;\npub mod top;\n"),
            (
                "m/stages/belt.rs",
                "use crate::m::pipeline::Reject;\nuse super::top::Top;\n",
            ),
            ("m/stages/top.rs", "use super::belt::Belt;\n"),
        ]),
        &crates(),
        &[
            "cycle in d: a → b → c → a\n    src/d/a.rs:2: a → crate::d::b::Y\n    src/d/b.rs:2: b → crate::d::c::Z\n    src/d/c.rs:2: c → crate::d::a::X",
            "cycle in m: pipeline → stages → pipeline\n    src/m/pipeline.rs:2: pipeline → crate::m::stages::belt::Belt\n    src/m/stages/belt.rs:2: stages → crate::m::pipeline::Reject",
            "cycle in m::stages: belt → top → belt\n    src/m/stages/belt.rs:3: belt → crate::m::stages::top::Top\n    src/m/stages/top.rs:2: top → crate::m::stages::belt::Belt",
        ],
    );
}

#[test]
fn the_checker_passes_a_folder_whose_rooms_stand_in_layers() {
    assert_violations(
        &made_up(&[
            ("lib.rs", "pub mod d;\npub mod m;\n"),
            // A re-export through the folder's face and an inline module are no rooms.
            (
                "d/mod.rs",
                "mod a;\nmod queue;\npub use queue::Acquired;\nmod inner {\n    use super::a::f;\n}\n",
            ),
            (
                "d/a.rs",
                "use crate::d::Acquired;\nuse super::queue::Queue;\n",
            ),
            (
                "d/queue.rs",
                "pub struct Acquired;\nfn f() -> crate::d::Shared { todo!() }\n",
            ),
            ("m/pipeline.rs", "use super::stages::Reject;\n"),
            ("m/stages/mod.rs", "pub struct Reject;\n"),
            (
                "m/stages/belt.rs",
                "use super::Reject;\nuse crate::m::stages::top::Top;\n",
            ),
            ("m/stages/top.rs", "use crate::m::stages::Reject;\n"),
        ]),
        &crates(),
        &[],
    );
}

#[test]
fn the_checker_keeps_store_plant_render_eval_capability_and_synth_in_their_place() {
    assert_violations(
        &made_up(&[
            (
                "store/record.rs",
                "use crate::camera::live::LiveSource;\nuse crate::verdict::Verdict;\n",
            ),
            (
                "plant/web/live.rs",
                "use crate::camera::Mode;\nuse crate::store::ResultRecord;\nuse crate::line::State;\n",
            ),
            (
                "render/view.rs",
                "use crate::store::ResultRecord;\nuse crate::measure::Measurement;\n",
            ),
            (
                "eval/spc.rs",
                "use crate::store::StoreReader;\nuse crate::synth::Scene;\n",
            ),
            (
                "capability/spc.rs",
                "use crate::verdict::Recipe;\nfn f() -> crate::render::spc_plot::ControlLines { todo!() }\nuse std::fs;\n",
            ),
            (
                "synth/mod.rs",
                "fn f() { crate::render::preview::write(); }\n",
            ),
        ]),
        &crates(),
        &[
            "src/store/record.rs:2: store::record → crate::camera::live::LiveSource (the store keeps results and events; the PLC, the plant's links and the pictures read them, and it names none of them nor a device)",
            "src/plant/web/live.rs:2: plant::web::live → crate::camera::Mode (plant shows and forwards what the line published (store, line state, verdicts, capability, pictures); it measures nothing and drives no device)",
            "src/render/view.rs:2: render::view → crate::store::ResultRecord (render draws what it is handed (frames, measurements, verdicts, calibration and capability figures) into PNGs; it reads no store and serves or drives nothing)",
            "src/eval/spc.rs:2: eval::spc → crate::store::StoreReader (eval's experiments run on recordings and synthetic scenes, never on the line's results or links)",
            "src/capability/spc.rs:3: capability::spc → crate::render::spc_plot::ControlLines (capability is arithmetic on values the caller read, against the recipes' limits: no experiment (synth), no picture (render draws it), no store)",
            &format!("src/capability/spc.rs:4: capability::spc → std::fs ({PURE_WHY})"),
            "src/synth/mod.rs:2: synth → crate::render::preview::write (synth makes recordings; looking at them (the preview) is the command line's)",
        ],
    );
}

#[test]
fn the_checker_names_an_exception_that_allows_nothing_any_more() {
    let pipeline = made_up(&[("measure/pipeline.rs", "use std::time::Instant;\n")]);
    let (violations, used) = check_counting_exceptions(&pipeline, &crates());
    assert_eq!(violations, Vec::<String>::new());
    // Every exception but the pipeline's allows nothing here.
    let unused = unused_exceptions(&used);
    assert_eq!(unused.len(), EXCEPTIONS.len() - 1, "{unused:?}");
    assert!(
        !unused.iter().any(|u| u.contains("measure::pipeline")),
        "{unused:?}"
    );
    // Naming `Instant` elsewhere in measure is no use of the pipeline's exception.
    let elsewhere = made_up(&[("measure/mod.rs", "use std::time::Instant;\n")]);
    let (_, used) = check_counting_exceptions(&elsewhere, &crates());
    assert!(
        unused_exceptions(&used)
            .iter()
            .any(|u| u.starts_with("exception measure::pipeline → std::time::Instant")),
    );
}

#[test]
fn the_checker_counts_the_floors_of_a_layered_graph() {
    let graph: Graph = [
        ("cli", &["daemon", "frame"][..]),
        ("daemon", &["frame"][..]),
    ]
    .iter()
    .map(|(from, to)| {
        (
            (*from).to_owned(),
            to.iter().map(|t| (*t).to_owned()).collect(),
        )
    })
    .collect();
    assert_eq!(
        longest_chain(&graph),
        Some(vec![
            "cli".to_owned(),
            "daemon".to_owned(),
            "frame".to_owned()
        ])
    );
    let mut circle = graph.clone();
    circle
        .entry("frame".to_owned())
        .or_default()
        .insert("cli".to_owned());
    assert_eq!(longest_chain(&circle), None);
}
