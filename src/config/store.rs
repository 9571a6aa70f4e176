//! `[store]`: the SQLite file that keeps results, acknowledgements and the PLC's control state
//! across restarts, and how long it keeps them; as written and resolved.

use std::path::{Path, PathBuf};
use std::time::Duration;

use super::origin::Origin;
use crate::toml_file::{ConfigError, shown};

/// `[store]` as written.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StoreConfig {
    /// The database file, relative to this file; its directory must exist.
    #[serde(default = "default_store_path")]
    pub path: PathBuf,
    /// Results older than this many days are pruned (in small batches, off the worker); the
    /// unacknowledged ones the PLC still waits for never are.
    #[serde(default = "default_keep_days")]
    pub keep_days: Option<f64>,
    /// Only the newest this many results are kept (no cap when absent).
    #[serde(default)]
    pub keep_rows: Option<u64>,
    /// Results kept in memory, in order, while the file cannot be written (a full disk), to be
    /// written once it can; past this the oldest are dropped and counted (default 4096).
    #[serde(default)]
    pub spill_results: Option<usize>,
}

/// The most `store.spill_results` may ask for (about 1 KiB each: 1 GiB).
const MAX_SPILL_RESULTS: usize = 1_000_000;

/// Default of `store.keep_days`: a year of history, enough for a yearly audit.
pub fn default_keep_days() -> Option<f64> {
    Some(365.0)
}

/// Default of `store.path`: in the service's `StateDirectory`.
pub fn default_store_path() -> PathBuf {
    PathBuf::from("/var/lib/treadgauge/treadgauge.db")
}

/// `[store]` resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct StoreSettings {
    /// The database file (its directory exists).
    pub path: PathBuf,
    /// Results older than this are pruned; `None`: no age limit.
    pub max_age: Option<Duration>,
    /// Only the newest this many results are kept; `None`: no cap.
    pub max_rows: Option<u64>,
    /// Results kept in memory while the file cannot be written.
    pub spill_results: usize,
}

/// `[store]` checked, its file resolved against the configuration's folder.
pub fn resolve_store(store: &StoreConfig, origin: &Origin) -> Result<StoreSettings, ConfigError> {
    if store
        .keep_days
        .is_some_and(|d| !(d.is_finite() && d > 0.0 && d <= 36_500.0))
    {
        return Err(origin.invalid("store.keep_days: must be more than 0 and at most 36500 days"));
    }
    if store.keep_rows == Some(0) {
        return Err(origin.invalid("store.keep_rows: must be at least 1"));
    }
    if store
        .spill_results
        .is_some_and(|n| !(1..=MAX_SPILL_RESULTS).contains(&n))
    {
        return Err(origin.invalid(format!(
            "store.spill_results: must be 1 to {MAX_SPILL_RESULTS}"
        )));
    }
    let path = check_store_path(&origin.path("store.path", &store.path)?)
        .map_err(|m| origin.invalid(m))?;
    Ok(StoreSettings {
        path,
        max_age: store
            .keep_days
            .map(|days| Duration::from_secs_f64(days * 86_400.0)),
        max_rows: store.keep_rows,
        spill_results: store.spill_results.unwrap_or(crate::store::SPILL_ROWS),
    })
}

/// `store.path`: a regular file (or none yet) in a directory that exists and can be written
/// (SQLite makes the file, its `-wal` and `-shm` there). A device such as `/dev/null`, a FIFO
/// or a directory is refused by name, as `run` would fail on it.
fn check_store_path(path: &Path) -> Result<PathBuf, String> {
    let written = shown(path);
    match std::fs::metadata(path) {
        Ok(metadata) if metadata.is_dir() => {
            return Err(format!("store.path: {written} is a directory"));
        }
        Ok(metadata) if !metadata.is_file() => {
            return Err(format!(
                "store.path: {written} is not a regular file (a device, FIFO or socket)"
            ));
        }
        Ok(_) => {
            // The policy for a store that cannot be written: refused at start (here, for `run`
            // and `check-config` alike), since without writing its boot and high-water mark
            // the daemon cannot promise never to reuse a seq; one that fails while running
            // keeps the verdicts flowing (docs/operations.md). Opening for writing changes
            // nothing in the file.
            if let Err(err) = std::fs::OpenOptions::new().write(true).open(path) {
                return Err(format!(
                    "store.path: {written} cannot be written ({err}); the daemon writes its \
                     store from the start (check the file's owner, mode and mount)"
                ));
            }
        }
        Err(_) => {}
    }
    let directory = match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir,
        _ => Path::new("."),
    };
    if !directory.is_dir() {
        return Err(format!(
            "store.path: the directory {} does not exist (create it, or let systemd's \
             StateDirectory do it)",
            shown(directory)
        ));
    }
    writable_directory(directory).map_err(|err| {
        format!(
            "store.path: the directory {} cannot be written ({err}); the store's file and \
             its journal are made there",
            shown(directory)
        )
    })?;
    Ok(path.to_owned())
}

/// Whether files can be made in `dir`, tried as SQLite and the evidence writer will: by
/// making a file in it (and removing it). Permission bits alone do not say it (a read-only
/// mount, an ACL, another user), and `access(2)` would need `libc`.
pub(super) fn writable_directory(dir: &Path) -> std::io::Result<()> {
    let probe = dir.join(format!(".treadgauge-check-{}", std::process::id()));
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)?;
    std::fs::remove_file(&probe)
}
