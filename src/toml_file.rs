//! Reading TOML files strictly: unknown keys are errors, and every error names the file and,
//! from the TOML parser, the line, column and the expected value. A leaf: every module that
//! reads a TOML file (configuration, recipe, calibration, belt reference) uses it, and it uses
//! none of them.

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
        message: err.to_string().trim_end().to_owned(),
    })
}
