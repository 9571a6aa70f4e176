//! `[log]`: the log's format and level; nothing to resolve (a bad level falls back to `info`
//! when logging starts, and `RUST_LOG` overrides it).

/// `[log]`.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LogConfig {
    /// `text` for people, `json` for collectors, `journald` for the systemd journal.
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
    /// Human-readable lines (journald keeps them as they are).
    #[default]
    Text,
    /// One JSON object per line.
    Json,
    /// Native journald entries (fields kept), for the systemd service.
    Journald,
}
