//! Logging for `treadgauge run`: `tracing` to stderr as text or JSON, or to the journal, at the
//! configured level unless `RUST_LOG` says otherwise.

use crate::config::{LogConfig, LogFormat};

fn filter_for(log: &LogConfig) -> tracing_subscriber::EnvFilter {
    tracing_subscriber::EnvFilter::try_from_default_env()
        .or_else(|_| tracing_subscriber::EnvFilter::try_new(&log.level))
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"))
}

/// Installs the global subscriber `log` describes; falls back to stderr when the journal is
/// not reachable.
pub fn init(log: &LogConfig) {
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter_for(log))
        .with_writer(std::io::stderr);
    match log.format {
        LogFormat::Json => builder.json().init(),
        LogFormat::Text => builder.init(),
        LogFormat::Journald => {
            use tracing_subscriber::layer::SubscriberExt as _;
            use tracing_subscriber::util::SubscriberInitExt as _;
            match tracing_journald::layer() {
                Ok(journald) => tracing_subscriber::registry()
                    .with(filter_for(log))
                    .with(journald)
                    .init(),
                Err(err) => {
                    builder.init();
                    tracing::warn!(error = %err, "journald is not reachable; logging to stderr");
                }
            }
        }
    }
}
