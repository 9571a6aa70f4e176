//! Reading TOML files strictly: unknown keys are errors, and every error names the file and,
//! from the TOML parser, the line, column and the expected value.

use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;

/// A configuration, recipe or calibration file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file is not valid TOML for its schema.
    #[error("{}: {message}", path.display())]
    Syntax {
        /// The file.
        path: PathBuf,
        /// The parser's message, with line and column.
        message: String,
    },
    /// A value is outside what it may be.
    #[error("{}: {message}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// Which field and why.
        message: String,
    },
}

/// Reads and parses a TOML file into `T`.
pub fn load_toml<T: DeserializeOwned>(path: &Path) -> Result<T, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
        path: path.to_owned(),
        source,
    })?;
    toml::from_str(&text).map_err(|err| ConfigError::Syntax {
        path: path.to_owned(),
        message: err.to_string().trim_end().to_owned(),
    })
}

/// Reads a recipe file and checks its values.
pub fn load_recipe(path: &Path) -> Result<crate::verdict::Recipe, ConfigError> {
    let recipe: crate::verdict::Recipe = load_toml(path)?;
    recipe.validate().map_err(|err| ConfigError::Invalid {
        path: path.to_owned(),
        message: err.to_string(),
    })?;
    Ok(recipe)
}
