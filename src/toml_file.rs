//! Reading TOML files strictly: unknown keys are errors, and every error names the file and,
//! from the TOML parser, the line, column and the expected value. Also the one rule for how an
//! input error quotes a bad value ([`quote_prefix`]): a short prefix, never the whole value, so
//! a 10 MB field cannot become a 10 MB log line. A leaf: every module that reads a TOML file
//! (configuration, recipe, calibration, belt reference) or another input file (recordings,
//! point clouds) uses it, and it uses none of them.

use std::borrow::Cow;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;

/// A configuration, recipe or calibration file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{}: {cause}", path.display())]
    Io {
        path: PathBuf,
        cause: std::io::Error,
    },
    /// The file is not valid TOML for its schema.
    #[error("{}: {message}", path.display())]
    Syntax {
        path: PathBuf,
        /// The parser's message, with line and column.
        message: String,
    },
    /// A value is outside what it may be.
    #[error("{}: {message}", path.display())]
    Invalid {
        path: PathBuf,
        /// Which field and why.
        message: String,
    },
}

/// Reads and parses a TOML file into `T`.
pub fn load_toml<T: DeserializeOwned>(path: &Path) -> Result<T, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
        path: path.to_owned(),
        cause: source,
    })?;
    toml::from_str(&text).map_err(|err| ConfigError::Syntax {
        path: path.to_owned(),
        message: parser_message(&err.to_string()),
    })
}

/// How many characters of a bad value an error message quotes.
pub const QUOTE_CHARS: usize = 64;

/// How many characters of one line of a parser's message (which quotes the source line) an
/// error keeps.
pub const PARSER_LINE_CHARS: usize = 160;

/// `value` as an error message quotes it: whole when it has at most `max_chars` characters,
/// else its first `max_chars` characters (cut on a character boundary) and `…` with the
/// value's length in bytes.
pub fn quote_prefix(value: &str, max_chars: usize) -> Cow<'_, str> {
    match value.char_indices().nth(max_chars) {
        None => Cow::Borrowed(value),
        Some((cut, _)) => Cow::Owned(format!("{}… ({} bytes)", &value[..cut], value.len())),
    }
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
}
