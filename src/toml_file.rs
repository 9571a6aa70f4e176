//! Reading input files boundedly and TOML files strictly. Every file a configuration names
//! (the configuration itself, recipe, calibration, belt reference, master, the MQTT password
//! and PEM files) is read through [`read_bounded`]: a regular file (no directory, device, FIFO
//! or socket) of at most its [`InputKind`]'s cap, read through `Read::take(cap + 1)` so a file
//! that grows between the look and the read is still bounded. TOML is parsed with unknown keys
//! as errors, and every error is one line: `FILE:LINE:COLUMN: message`. Also the rules for how
//! an input error quotes a value: a short prefix, never the whole value ([`quote_prefix`], so a
//! 10 MB field cannot become a 10 MB log line), and never a secret ([`redact_secrets`]: the
//! credentials of a URL, the values of secret-looking keys such as `password` or `token`). A
//! leaf: every module that reads a TOML file (configuration, recipe, calibration, belt
//! reference) or another input file (recordings, point clouds, PEM files) uses it, and it uses
//! none of them.

use std::borrow::Cow;
use std::io::Read as _;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;

/// A configuration, recipe or calibration file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read: missing, unreadable, not a regular file, or larger than its
    /// kind may be.
    #[error("{}: {cause}", shown(path))]
    Io { path: PathBuf, cause: ReadError },
    /// A file a configuration names (with the key `field`) could not be read.
    #[error("{}: {field}: {}: {cause}", shown(config), shown(path))]
    Named {
        /// The configuration file.
        config: PathBuf,
        /// The key that names the file, e.g. `recipe` or `measure.master`.
        field: String,
        /// The file named, resolved.
        path: PathBuf,
        cause: ReadError,
    },
    /// The file is not valid TOML for its schema.
    #[error("{}{}: {message}", shown(path), at.map(|(line, column)| format!(":{line}:{column}")).unwrap_or_default())]
    Syntax {
        path: PathBuf,
        /// Line and column (1-based) the parser points at, when it points anywhere.
        at: Option<(usize, usize)>,
        /// The parser's message, on one line, secrets redacted.
        message: String,
    },
    /// A value is outside what it may be.
    #[error("{}: {message}", shown(path))]
    Invalid {
        path: PathBuf,
        /// Which field and why.
        message: String,
    },
}

impl ConfigError {
    /// This error, when it is a file that could not be read, said as the file the key `field`
    /// of the configuration `config` names: both the configuration and the key are in the
    /// message. Other errors (the file's own content) already name their file and line.
    pub fn named_by(self, config: &Path, field: &str) -> Self {
        match self {
            ConfigError::Io { path, cause } => ConfigError::Named {
                config: config.to_owned(),
                field: field.to_owned(),
                path,
                cause,
            },
            other => other,
        }
    }
}

/// What kind of input a file is: each kind has its own size cap, many times what a real file
/// of the kind holds, so that a wrong path (`/dev/zero`, a disk image, a log) is refused
/// before it is read instead of filling the memory.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputKind {
    /// A configuration file (the shipped example is 9 kB).
    Config,
    /// A recipe file (under 1 kB).
    Recipe,
    /// A calibration file (`treadgauge calibrate`; a few kB).
    Calibration,
    /// A taught belt (`treadgauge teach-belt`; up to 10 000 points of the belt, under 1 MB).
    BeltReference,
    /// A taught master (`treadgauge teach-master`; under 2 kB).
    Master,
    /// A TOML file of no particular kind.
    Toml,
    /// A PEM file: CA certificates, a client certificate chain or its key (a system CA bundle
    /// is some 200 kB).
    Pem,
    /// A password file (one line).
    Password,
    /// A recording's manifest (`manifest.toml`; a few kB).
    Manifest,
    /// A recording's frame index (`frames.csv`, streamed row by row: about 100 bytes a frame,
    /// so a day at 30 fps is some 300 MB).
    FrameIndex,
    /// A piece's evidence file the status page serves (`…_report.png`, `…_top.ply`; a top
    /// face of 640 × 480 points is some 20 MB as PLY).
    Evidence,
}

impl InputKind {
    /// The largest file of this kind that is read, bytes.
    pub const fn cap(self) -> u64 {
        const KIB: u64 = 1024;
        const MIB: u64 = 1024 * KIB;
        match self {
            InputKind::Config
            | InputKind::Recipe
            | InputKind::Calibration
            | InputKind::Master
            | InputKind::Manifest => MIB,
            InputKind::BeltReference | InputKind::Toml => 16 * MIB,
            InputKind::Pem => 4 * MIB,
            InputKind::Password => 4 * KIB,
            InputKind::Evidence => 64 * MIB,
            InputKind::FrameIndex => 4 * 1024 * MIB,
        }
    }

    /// The kind in words, for messages.
    pub const fn noun(self) -> &'static str {
        match self {
            InputKind::Config => "configuration file",
            InputKind::Recipe => "recipe",
            InputKind::Calibration => "calibration file",
            InputKind::BeltReference => "belt reference",
            InputKind::Master => "master file",
            InputKind::Toml => "TOML file",
            InputKind::Pem => "PEM file",
            InputKind::Password => "password file",
            InputKind::Manifest => "recording manifest",
            InputKind::Evidence => "evidence file",
            InputKind::FrameIndex => "frame index",
        }
    }
}

/// Why a file was not read (the message never holds what is in it).
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// Opening or reading failed.
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// A directory, device, FIFO or socket.
    #[error("{what}, not a regular file ({} expected)", kind.noun())]
    NotAFile {
        /// What it is, e.g. `a directory`.
        what: &'static str,
        kind: InputKind,
    },
    /// Larger than its kind may be.
    #[error("{}, more than a {} may have ({})", size_words(*size), kind.noun(), size_words(kind.cap()))]
    TooLarge {
        /// Its size, or what was read of it when it grew.
        size: u64,
        kind: InputKind,
    },
}

impl ReadError {
    /// The underlying I/O error's kind, if the failure was one.
    pub fn io_kind(&self) -> Option<std::io::ErrorKind> {
        match self {
            ReadError::Io(err) => Some(err.kind()),
            _ => None,
        }
    }
}

/// `bytes` for a message: `4096 bytes`, `1.0 MiB`.
fn size_words(bytes: u64) -> String {
    const MIB: u64 = 1024 * 1024;
    if bytes < 64 * 1024 {
        format!("{bytes} bytes")
    } else if bytes < 1024 * MIB {
        format!("{:.1} MiB", bytes as f64 / MIB as f64)
    } else {
        format!("{:.1} GiB", bytes as f64 / (1024 * MIB) as f64)
    }
}

/// What a file that is not a regular file is, in words.
fn file_type_words(file_type: std::fs::FileType) -> &'static str {
    use std::os::unix::fs::FileTypeExt as _;
    if file_type.is_dir() {
        "a directory"
    } else if file_type.is_char_device() {
        "a character device"
    } else if file_type.is_block_device() {
        "a block device"
    } else if file_type.is_fifo() {
        "a FIFO"
    } else if file_type.is_socket() {
        "a socket"
    } else {
        "not a file"
    }
}

/// `path` opened for reading, when it is a regular file of at most `kind`'s cap, with its
/// length. Its metadata is looked at before it is opened (so a device or FIFO named by mistake
/// is not even opened), and the open itself cannot block or take a terminal: it is made with
/// `O_NONBLOCK | O_NOCTTY`, so a FIFO swapped in after that look (nobody writing: a plain open
/// would wait for a writer for ever) or a device is opened at once, and the open descriptor's
/// own metadata (`fstat`, not the path's, which may have been replaced again) decides. The
/// flag is harmless on the regular file that passes: reads of regular files never block.
pub fn open_regular(path: &Path, kind: InputKind) -> Result<(std::fs::File, u64), ReadError> {
    check_regular(std::fs::metadata(path)?, kind)?;
    open_checked(path, kind)
}

/// The open and the check of the open descriptor, after the look at the path: what a swap
/// between the two meets.
fn open_checked(path: &Path, kind: InputKind) -> Result<(std::fs::File, u64), ReadError> {
    use std::os::unix::fs::OpenOptionsExt as _;
    let flags = rustix::fs::OFlags::NONBLOCK | rustix::fs::OFlags::NOCTTY;
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(flags.bits() as i32)
        .open(path)?;
    let len = check_regular(file.metadata()?, kind)?;
    Ok((file, len))
}

/// The length of a regular file within `kind`'s cap; anything else refused.
fn check_regular(metadata: std::fs::Metadata, kind: InputKind) -> Result<u64, ReadError> {
    if !metadata.file_type().is_file() {
        return Err(ReadError::NotAFile {
            what: file_type_words(metadata.file_type()),
            kind,
        });
    }
    if metadata.len() > kind.cap() {
        return Err(ReadError::TooLarge {
            size: metadata.len(),
            kind,
        });
    }
    Ok(metadata.len())
}

/// The whole of `path`, a regular file of at most `kind`'s cap, opened by [`open_regular`]
/// (never blocking on a FIFO, never reading a device) and read through `take(cap + 1)`, so a
/// file that grows meanwhile is refused, not read to the end.
pub fn read_bounded(path: &Path, kind: InputKind) -> Result<Vec<u8>, ReadError> {
    let (file, len) = open_regular(path, kind)?;
    read_to_cap(file, len, kind)
}

/// At most cap + 1 bytes of `file` (one more than allowed says it grew, without reading the
/// rest).
fn read_to_cap(file: std::fs::File, len: u64, kind: InputKind) -> Result<Vec<u8>, ReadError> {
    let cap = kind.cap();
    let mut bytes = Vec::with_capacity(usize::try_from(len).unwrap_or(0));
    file.take(cap + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > cap {
        return Err(ReadError::TooLarge {
            size: bytes.len() as u64,
            kind,
        });
    }
    Ok(bytes)
}

/// [`read_bounded`] as UTF-8 text.
pub fn read_bounded_text(path: &Path, kind: InputKind) -> Result<String, ReadError> {
    String::from_utf8(read_bounded(path, kind)?).map_err(|err| {
        ReadError::Io(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!(
                "not UTF-8 text (invalid byte at offset {})",
                err.utf8_error().valid_up_to()
            ),
        ))
    })
}

/// Reads and parses a TOML file of no particular kind into `T` (cap: [`InputKind::Toml`]).
pub fn load_toml<T: DeserializeOwned>(path: &Path) -> Result<T, ConfigError> {
    load_toml_as(path, InputKind::Toml)
}

/// Reads a TOML file of `kind` (refused beyond its cap) and parses it into `T`; a parse error
/// is one line with line and column, secrets redacted.
pub fn load_toml_as<T: DeserializeOwned>(path: &Path, kind: InputKind) -> Result<T, ConfigError> {
    let text = read_bounded_text(path, kind).map_err(|cause| ConfigError::Io {
        path: path.to_owned(),
        cause,
    })?;
    parse_toml(path, &text)
}

/// Parses `text`, the content of `path`, into `T`.
pub fn parse_toml<T: DeserializeOwned>(path: &Path, text: &str) -> Result<T, ConfigError> {
    toml::from_str(text).map_err(|err| {
        let (at, message) = one_line_toml_error(text, err.message(), err.span());
        ConfigError::Syntax {
            path: path.to_owned(),
            at,
            message,
        }
    })
}

/// How many characters of a bad value an error message quotes.
pub const QUOTE_CHARS: usize = 64;

/// How many characters of one line of a parser's message (which quotes the source line) an
/// error keeps.
pub const PARSER_LINE_CHARS: usize = 160;

/// How many characters of a path an error message shows.
pub const PATH_CHARS: usize = 240;

/// `value` as an error message quotes it: whole when it has at most `max_chars` characters,
/// else its first `max_chars` characters (cut on a character boundary) and `…` with the
/// value's length in bytes.
pub fn quote_prefix(value: &str, max_chars: usize) -> Cow<'_, str> {
    match value.char_indices().nth(max_chars) {
        None => Cow::Borrowed(value),
        Some((cut, _)) => Cow::Owned(format!("{}… ({} bytes)", &value[..cut], value.len())),
    }
}

/// A path as an error message shows it: its first [`PATH_CHARS`] characters.
pub fn shown(path: &Path) -> String {
    quote_prefix(&path.display().to_string(), PATH_CHARS).into_owned()
}

/// A parser's multi-line message (position, the quoted source line, a caret, what was
/// expected) with every line cut to [`PARSER_LINE_CHARS`] and the trailing newline dropped.
pub fn parser_message(message: &str) -> String {
    message
        .trim_end()
        .lines()
        .map(|line| quote_prefix(line, PARSER_LINE_CHARS))
        .collect::<Vec<_>>()
        .join("\n")
}

/// How many characters of a TOML parser's message an error keeps.
pub const TOML_MESSAGE_CHARS: usize = 320;

/// A TOML parser's error as one line: the 1-based line and column of `span` in `text`, and
/// the message with its lines joined by `; `, cut to [`TOML_MESSAGE_CHARS`], and with
/// secrets redacted: URL credentials always, and when the line the parser points at sets a
/// secret-looking key, every part of the message its value holds (the source line itself is
/// never quoted).
pub fn one_line_toml_error(
    text: &str,
    message: &str,
    span: Option<std::ops::Range<usize>>,
) -> (Option<(usize, usize)>, String) {
    let joined = message
        .lines()
        .map(str::trim)
        .filter(|line| !line.is_empty())
        .collect::<Vec<_>>()
        .join("; ");
    let position = span.map(|span| line_and_column(text, span.start));
    let secret_value = position.and_then(|(line, _)| {
        let source = text.split('\n').nth(line - 1)?;
        secret_assignment(source)
    });
    let redacted = match &secret_value {
        Some((key, value)) => redact_value(&joined, key, value),
        None => joined,
    };
    let redacted = redact_secrets(&redacted);
    (
        position,
        quote_prefix(&redacted, TOML_MESSAGE_CHARS).into_owned(),
    )
}

/// The 1-based line and column (in characters) of byte `index` of `text`.
fn line_and_column(text: &str, index: usize) -> (usize, usize) {
    let mut index = index.min(text.len());
    while !text.is_char_boundary(index) {
        index -= 1;
    }
    let before = &text[..index];
    let line_start = before.rfind('\n').map_or(0, |nl| nl + 1);
    let line = before.matches('\n').count() + 1;
    (line, before[line_start..].chars().count() + 1)
}

/// The key and the value text of the first secret-looking key a TOML line sets
/// (`password = "…"`, `mqtt.token = …`, `{ secret = … }`), if any.
fn secret_assignment(line: &str) -> Option<(String, String)> {
    let mut rest = line;
    let mut offset = 0;
    while let Some(eq) = rest.find('=') {
        let before = &line[..offset + eq];
        // The key is the token before `=`: bare, quoted or dotted.
        let key = before
            .trim_end()
            .rsplit(|c: char| c.is_whitespace() || c == '{' || c == ',')
            .next()
            .unwrap_or("")
            .trim_matches(['"', '\'']);
        if is_secret_key(key) {
            let value = line[offset + eq + 1..].trim();
            return Some((key.to_owned(), value.to_owned()));
        }
        offset += eq + 1;
        rest = &line[offset..];
    }
    None
}

/// Whether a key names a secret: one of its words (split at `.`, `_` and `-`) is `password`,
/// `passwd`, `pwd`, `pass`, `passphrase`, `secret`, `token`, `key`, `apikey`, `credential(s)`,
/// `auth` or `psk`, or it contains `password`, `passwd`, `secret` or `token`; unless its last
/// word is `file`, `path` or `dir`, which say the value is a path (`client_key_file`,
/// `password_file`): paths are shown, they are how an operator finds the file.
pub fn is_secret_key(key: &str) -> bool {
    const WORDS: &[&str] = &[
        "password",
        "passwd",
        "pwd",
        "pass",
        "passphrase",
        "secret",
        "token",
        "key",
        "apikey",
        "credential",
        "credentials",
        "auth",
        "psk",
    ];
    const PARTS: &[&str] = &["password", "passwd", "secret", "token"];
    let key = key.to_ascii_lowercase();
    let words: Vec<&str> = key
        .split(['.', '_', '-'])
        .filter(|w| !w.is_empty())
        .collect();
    if words
        .last()
        .is_some_and(|last| ["file", "path", "dir"].contains(last))
    {
        return false;
    }
    words.iter().any(|word| WORDS.contains(word)) || PARTS.iter().any(|part| key.contains(part))
}

/// `message` with every part the secret `value` holds replaced by `***`: each quoted part
/// (in backticks or double quotes) found in the value, other than the key's own name, and
/// the value itself, with and without its quotes.
fn redact_value(message: &str, key: &str, value: &str) -> String {
    let bare = value.trim_matches(['"', '\'']);
    let mut out = String::with_capacity(message.len());
    let mut rest = message;
    while let Some(open) = rest.find(['`', '"']) {
        let quote = &rest[open..=open];
        let Some(len) = rest[open + 1..].find(quote) else {
            break;
        };
        let inner = &rest[open + 1..open + 1 + len];
        out.push_str(&rest[..=open]);
        if !inner.is_empty() && inner != key && value.contains(inner) {
            out.push_str("***");
        } else {
            out.push_str(inner);
        }
        out.push_str(quote);
        rest = &rest[open + len + 2..];
    }
    out.push_str(rest);
    for whole in [value, bare] {
        if whole.chars().count() >= 3 {
            out = out.replace(whole, "***");
        }
    }
    out
}

/// `text` with the credentials of every URL in it replaced: `mqtt://user:pw@host` becomes
/// `mqtt://user:***@host`, and `mqtt://token@host` becomes `mqtt://***@host`.
pub fn redact_secrets(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(scheme_end) = rest.find("://") {
        let authority_start = scheme_end + 3;
        out.push_str(&rest[..authority_start]);
        rest = &rest[authority_start..];
        // Up to what ends a URL in a message; a `/` does not end it here, since a password
        // with an unescaped `/` must not show its tail (a path with an `@` in it is redacted
        // too far instead: safe).
        let authority_len = rest
            .find(|c: char| c.is_whitespace() || matches!(c, '"' | '\'' | '`' | '<' | '>'))
            .unwrap_or(rest.len());
        let authority = &rest[..authority_len];
        if let Some(at) = authority.rfind('@') {
            match authority[..at].split_once(':') {
                Some((user, _)) => {
                    out.push_str(user);
                    out.push_str(":***");
                }
                None => out.push_str("***"),
            }
            rest = &rest[at..];
        }
    }
    out.push_str(rest);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quotes_cut_on_a_character_boundary() {
        assert_eq!(quote_prefix("short", 64), "short");
        assert_eq!(quote_prefix("ééééé", 5), "ééééé");
        assert_eq!(quote_prefix("ééééé", 2), "éé… (10 bytes)");
        let long = "x".repeat(10_000_000);
        assert!(quote_prefix(&long, QUOTE_CHARS).len() < 100);
        let message = format!("line 1\n{long}\nexpected a number\n");
        let cut = parser_message(&message);
        assert!(
            cut.len() < 300 && cut.ends_with("expected a number"),
            "{cut}"
        );
    }

    #[test]
    fn only_regular_files_within_their_cap_are_read() {
        let dir = tempfile::tempdir().expect("tempdir");
        let file = dir.path().join("recipe.toml");
        std::fs::write(&file, "id = 1\n").expect("write");
        assert_eq!(
            read_bounded(&file, InputKind::Recipe).expect("read"),
            b"id = 1\n"
        );
        let refused =
            |path: &Path, kind| read_bounded(path, kind).expect_err("refused").to_string();
        assert_eq!(
            refused(dir.path(), InputKind::Recipe),
            "a directory, not a regular file (recipe expected)"
        );
        assert_eq!(
            refused(Path::new("/dev/zero"), InputKind::Config),
            "a character device, not a regular file (configuration file expected)"
        );
        // A sparse file: 3 GiB long, nothing read.
        let big = dir.path().join("big");
        std::fs::File::create(&big)
            .and_then(|f| f.set_len(3 << 30))
            .expect("sparse file");
        assert_eq!(
            refused(&big, InputKind::Recipe),
            "3.0 GiB, more than a recipe may have (1.0 MiB)"
        );
        std::fs::File::create(&big)
            .and_then(|f| f.set_len(InputKind::Password.cap() + 1))
            .expect("file");
        assert!(refused(&big, InputKind::Password).contains("4097 bytes, more than a password"));
        let fifo = dir.path().join("fifo");
        let made = std::process::Command::new("mkfifo").arg(&fifo).status();
        if made.is_ok_and(|status| status.success()) {
            assert!(refused(&fifo, InputKind::Pem).starts_with("a FIFO, not a regular file"));
        }
        std::fs::write(&file, [b'a', 0xff, b'b']).expect("write");
        assert!(
            read_bounded_text(&file, InputKind::Recipe)
                .expect_err("not text")
                .to_string()
                .contains("not UTF-8 text (invalid byte at offset 1)")
        );
    }

    /// A FIFO swapped in after the look at the path (here: the open and its check called
    /// directly, as after that look) is opened without blocking and refused by what the open
    /// descriptor is; a plain open would wait for a writer for ever, so the answer must come
    /// within the bound, on a thread the test can give up on.
    #[test]
    fn a_fifo_swapped_in_after_the_look_is_refused_without_blocking() {
        let dir = tempfile::tempdir().expect("tempdir");
        let fifo = dir.path().join("recipe.toml");
        let made = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .expect("mkfifo runs");
        assert!(made.success(), "mkfifo {}", fifo.display());
        let (said, answer) = std::sync::mpsc::channel();
        let path = fifo.clone();
        std::thread::spawn(move || {
            let outcome = open_checked(&path, InputKind::Recipe).map(|(_, len)| len);
            let _ = said.send(outcome.map_err(|err| err.to_string()));
        });
        let bound = std::time::Duration::from_secs(3);
        let outcome = answer.recv_timeout(bound).unwrap_or_else(|_| {
            // Unblock the stuck open so the test binary can end.
            let _ = std::fs::OpenOptions::new().write(true).open(&fifo);
            panic!("opening a FIFO blocked for more than {bound:?}")
        });
        assert_eq!(
            outcome.expect_err("refused"),
            "a FIFO, not a regular file (recipe expected)"
        );
        // The same open reads a regular file as before.
        let file = dir.path().join("plain.toml");
        std::fs::write(&file, "id = 1\n").expect("write");
        let (opened, len) = open_checked(&file, InputKind::Recipe).expect("regular");
        assert_eq!(len, 7);
        assert_eq!(
            read_to_cap(opened, len, InputKind::Recipe).expect("read"),
            b"id = 1\n"
        );
    }

    #[test]
    fn toml_errors_are_one_line_with_line_and_column() {
        #[derive(Debug, serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        #[allow(dead_code)]
        struct Plc {
            fifo_depth: u32,
        }
        let path = Path::new("bad.toml");
        let err = parse_toml::<Plc>(path, "fifo_depth = 3\nfifo = 3\n").expect_err("unknown");
        let said = err.to_string();
        assert!(
            said.starts_with("bad.toml:2:1: unknown field `fifo`"),
            "{said}"
        );
        assert!(!said.contains('\n'), "{said}");
        let err = parse_toml::<Plc>(path, "fifo_depth = [\n").expect_err("syntax");
        assert!(!err.to_string().contains('\n'), "{err}");
        assert!(err.to_string().starts_with("bad.toml:"), "{err}");
    }

    #[test]
    fn secrets_are_not_quoted_in_toml_errors() {
        #[derive(Debug, serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        #[allow(dead_code)]
        struct Mqtt {
            broker: String,
            username: Option<String>,
        }
        let path = Path::new("mqtt.toml");
        for text in [
            "broker = \"mqtt://h\"\npassword = \"hunter2-secret\"\n",
            "broker = \"mqtt://h\"\npassword = \"hunter2-secret\n",
            "broker = \"mqtt://h\"\npassword = hunter2-secret\n",
            "broker = \"mqtt://h\"\napi_token = 'hunter2-secret'\n",
            "broker = \"mqtt://h\"\nauth = { key = \"hunter2-secret\" }\n",
            "broker = \"mqtt://gauge:hunter2-secret@h\" x\n",
            "broker = [\"mqtt://gauge:hunter2-secret@h\"]\n",
            "broker = \"mqtt://h\"\nusername = \"gauge\"\npassword = 12\n",
        ] {
            let said = parse_toml::<Mqtt>(path, text)
                .expect_err("refused")
                .to_string();
            assert!(!said.contains("hunter2"), "{text:?}: {said}");
            assert!(said.starts_with("mqtt.toml:"), "{said}");
        }
        let said = parse_toml::<Mqtt>(path, "broker = \"h\"\npassword = \"x\"\n")
            .expect_err("unknown")
            .to_string();
        assert!(said.contains("unknown field `password`"), "{said}");
    }

    #[test]
    fn secret_looking_keys_and_urls() {
        for key in [
            "password",
            "mqtt.password",
            "Passwd",
            "api_token",
            "apikey",
            "client_key",
            "key",
            "secret_id",
            "mypassword",
            "auth",
        ] {
            assert!(is_secret_key(key), "{key}");
        }
        for key in [
            "password_file",
            "client_key_file",
            "ca_file",
            "keep_alive_s",
            "username",
            "broker",
            "monkey",
            "key_path",
        ] {
            assert!(!is_secret_key(key), "{key}");
        }
        assert_eq!(
            redact_secrets("mqtt.broker `mqtt://gauge:hunter2@plant:1883`: bad"),
            "mqtt.broker `mqtt://gauge:***@plant:1883`: bad"
        );
        assert_eq!(
            redact_secrets("mqtts://t0ken@[::1]:8883/x and http://h/p"),
            "mqtts://***@[::1]:8883/x and http://h/p"
        );
        assert_eq!(
            redact_secrets("mqtt://u:pa/ss@h"),
            "mqtt://u:***@h",
            "a password with a slash is redacted whole"
        );
        assert_eq!(redact_secrets("no url here"), "no url here");
    }
}
