//! Where a configuration file is: its path, which every error about it names, and its folder,
//! which every relative path written in it is resolved against (never the current directory,
//! so a configuration copied elsewhere with the files it names keeps working).

use std::path::{Path, PathBuf};

use crate::toml_file::{ConfigError, QUOTE_CHARS, quote_prefix};

/// The longest path a configuration may give, bytes: Linux's `PATH_MAX`. A longer value is
/// refused by its key, with a short prefix of it, never echoed whole.
pub const MAX_PATH_BYTES: usize = 4096;

/// The longest text value (an address, a URI, a topic level, a log filter) a configuration
/// may give, bytes.
pub const MAX_TEXT_BYTES: usize = 1024;

/// A configuration file's place.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Origin {
    /// The file, as given (errors name it so).
    file: PathBuf,
    /// Its folder: empty for a bare file name, which then is in the current directory.
    folder: PathBuf,
}

impl Origin {
    /// The place of the configuration file `file`.
    pub fn of(file: &Path) -> Self {
        Self {
            file: file.to_owned(),
            folder: file.parent().map(Path::to_path_buf).unwrap_or_default(),
        }
    }

    /// The file.
    pub fn file(&self) -> &Path {
        &self.file
    }

    /// A path as written in the file, resolved against the file's folder (an absolute path
    /// stays as it is).
    pub fn resolve(&self, written: &Path) -> PathBuf {
        self.folder.join(written)
    }

    /// The path `field` gives, resolved ([`Origin::resolve`]); refused when longer than
    /// [`MAX_PATH_BYTES`] or holding a NUL.
    pub fn path(&self, field: &str, written: &Path) -> Result<PathBuf, ConfigError> {
        let text = written.as_os_str().as_encoded_bytes();
        if text.len() > MAX_PATH_BYTES || text.contains(&0) {
            return Err(self.invalid(format!(
                "{field}: `{}` is not a usable path (at most {MAX_PATH_BYTES} bytes, no NUL)",
                quote_prefix(&written.to_string_lossy(), QUOTE_CHARS)
            )));
        }
        Ok(self.resolve(written))
    }

    /// A text value of `field`, refused when longer than `max_bytes`; `None`: it may be as
    /// long as [`MAX_TEXT_BYTES`].
    pub fn text<'a>(
        &self,
        field: &str,
        value: &'a str,
        max_bytes: Option<usize>,
    ) -> Result<&'a str, ConfigError> {
        let max = max_bytes.unwrap_or(MAX_TEXT_BYTES);
        if value.len() > max {
            return Err(self.invalid(format!(
                "{field}: `{}` is longer than {max} bytes",
                quote_prefix(value, QUOTE_CHARS)
            )));
        }
        Ok(value)
    }

    /// For `map_err`: a file that `field` names and that cannot be read, said with this
    /// file and the key ([`ConfigError::named_by`]).
    pub fn named(&self, field: &str) -> impl FnOnce(ConfigError) -> ConfigError + '_ {
        let field = field.to_owned();
        move |err| err.named_by(&self.file, &field)
    }

    /// The error for a value of this file that cannot be used; `message` names the field.
    pub fn invalid(&self, message: impl Into<String>) -> ConfigError {
        ConfigError::Invalid {
            path: self.file.clone(),
            message: message.into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_paths_resolve_against_the_files_folder() {
        let origin = Origin::of(Path::new("/etc/treadgauge/treadgauge.toml"));
        assert_eq!(
            origin.resolve(Path::new("recipe.toml")),
            Path::new("/etc/treadgauge/recipe.toml")
        );
        assert_eq!(
            origin.resolve(Path::new("../data/demo")),
            Path::new("/etc/treadgauge/../data/demo")
        );
        assert_eq!(
            origin.resolve(Path::new("/var/lib/treadgauge/treadgauge.db")),
            Path::new("/var/lib/treadgauge/treadgauge.db")
        );
        // A bare file name is in the current directory, and so is what it names.
        let here = Origin::of(Path::new("demo.toml"));
        assert_eq!(
            here.resolve(Path::new("recipe.toml")),
            Path::new("recipe.toml")
        );
    }
}
