//! `[evidence]`: for every failed piece and every n-th passed one, the measurement report PNG
//! and the top-face PLY of the frame its verdict rests on; as written and resolved.

use std::path::{Path, PathBuf};

use super::origin::Origin;
use crate::toml_file::{ConfigError, shown};

/// `[evidence]` as written.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvidenceConfig {
    /// The directory, relative to this file; created (with its parents) if missing.
    #[serde(default = "default_evidence_dir")]
    pub dir: PathBuf,
    /// The directory's size cap, MB (10⁶ bytes): the oldest files go first.
    #[serde(default = "default_evidence_max_mb")]
    pub max_mb: u64,
    /// Keep every n-th passed piece too, as a reference (0: failed pieces only).
    #[serde(default = "default_every_nth_pass")]
    pub every_nth_pass: u64,
}

/// Default of `evidence.dir`: beside the store, in the service's `StateDirectory`.
pub fn default_evidence_dir() -> PathBuf {
    PathBuf::from("/var/lib/treadgauge/evidence")
}
/// Default of `evidence.max_mb`: 1 GB, some 2000 pieces at 640×480.
pub fn default_evidence_max_mb() -> u64 {
    1000
}
/// Default of `evidence.every_nth_pass`: one passed piece in a hundred.
pub fn default_every_nth_pass() -> u64 {
    100
}

/// `[evidence]` resolved.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EvidenceSettings {
    /// The directory (not a file; the daemon creates it).
    pub dir: PathBuf,
    /// The directory's size cap, MB, at least 1.
    pub max_mb: u64,
    /// Keep every n-th passed piece too (0: failed pieces only).
    pub every_nth_pass: u64,
}

/// `[evidence]` checked, its directory resolved against the configuration's folder.
pub fn resolve_evidence(
    evidence: &EvidenceConfig,
    origin: &Origin,
) -> Result<EvidenceSettings, ConfigError> {
    let dir = origin.path("evidence.dir", &evidence.dir)?;
    check_evidence_dir(&dir).map_err(|message| origin.invalid(message))?;
    if evidence.max_mb == 0 {
        return Err(origin.invalid("evidence.max_mb: must be at least 1"));
    }
    Ok(EvidenceSettings {
        dir,
        max_mb: evidence.max_mb,
        every_nth_pass: evidence.every_nth_pass,
    })
}

/// `evidence.dir`: a directory that can be written, or one the daemon can make (with its
/// parents): then the nearest folder that exists is a directory that can be written.
fn check_evidence_dir(dir: &Path) -> Result<(), String> {
    let existing = dir
        .ancestors()
        .find(|folder| folder.as_os_str().is_empty() || folder.exists())
        .map(|folder| {
            if folder.as_os_str().is_empty() {
                Path::new(".")
            } else {
                folder
            }
        })
        .unwrap_or(Path::new("."));
    if !existing.is_dir() {
        return Err(if existing == dir {
            format!("evidence.dir: {} is not a directory", shown(dir))
        } else {
            format!(
                "evidence.dir: {} cannot be made: {} is not a directory",
                shown(dir),
                shown(existing)
            )
        });
    }
    super::store::writable_directory(existing).map_err(|err| {
        format!(
            "evidence.dir: {} cannot be written ({err})",
            shown(existing)
        )
    })
}
