//! `[log]`: the log's format and level; its own resolved type once [`check_log`] has checked
//! that the level is a filter the log can use (`RUST_LOG`, when set, overrides it).

use super::origin::Origin;
use crate::toml_file::{ConfigError, QUOTE_CHARS, quote_prefix};

/// `[log]`.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LogConfig {
    /// `auto` (the default): `journald` under systemd, `text` elsewhere; `text` for people,
    /// `json` for collectors, `journald` for the systemd journal.
    #[serde(default)]
    pub format: LogFormat,
    /// A tracing filter, e.g. `info` or `treadgauge=debug`.
    #[serde(default = "default_log_level")]
    pub level: String,
}

impl Default for LogConfig {
    fn default() -> Self {
        Self {
            format: LogFormat::default(),
            level: default_log_level(),
        }
    }
}

fn default_log_level() -> String {
    "info".to_owned()
}

/// Log line format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LogFormat {
    /// `Journald` when stderr is the journal's stream (systemd sets `JOURNAL_STREAM` to its
    /// device and inode), `Text` otherwise: the service logs natively without a setting, and a
    /// shell or a pipe gets lines.
    #[default]
    Auto,
    /// Human-readable lines, coloured only on a terminal.
    Text,
    /// One JSON object per line.
    Json,
    /// Native journald entries (fields kept), for the systemd service.
    Journald,
}

/// `[log]` checked: `level` is a `tracing` filter (`info`, `treadgauge=debug,warn`), so a
/// wrong one is refused by `check-config` and `run` alike instead of being replaced by `info`
/// unseen.
pub fn check_log(log: &LogConfig, origin: &Origin) -> Result<LogConfig, ConfigError> {
    origin.text("log.level", &log.level, None)?;
    if let Err(err) = tracing_subscriber::EnvFilter::builder().parse(&log.level) {
        return Err(origin.invalid(format!(
            "log.level: `{}` is not a log filter such as `info` or `treadgauge=debug` ({})",
            quote_prefix(&log.level, QUOTE_CHARS),
            quote_prefix(&err.to_string(), QUOTE_CHARS)
        )));
    }
    Ok(log.clone())
}
