//! Where a configuration file is: its path, which every error about it names, and its folder,
//! which every relative path written in it is resolved against (never the current directory,
//! so a configuration copied elsewhere with the files it names keeps working).

use std::path::{Path, PathBuf};

use crate::toml_file::ConfigError;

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
