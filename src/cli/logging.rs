//! Logging for `treadgauge run`: `tracing` to stderr as text or JSON, or to the journal, at the
//! configured level unless `RUST_LOG` says otherwise. `log.format = "auto"` (the default) picks
//! the journal when stderr is the journal's own stream (`JOURNAL_STREAM`, set by systemd), and
//! text is coloured only on a terminal, so neither the journal nor a file nor a pipe stores
//! escape codes.

use std::io::IsTerminal as _;
use std::os::fd::AsFd as _;
use std::os::unix::fs::MetadataExt as _;

use crate::config::{LogConfig, LogFormat};

/// What the log writes, once the configuration and the environment are known.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Chosen {
    /// Lines on stderr: `ansi` colours them, `time` prefixes a time stamp (journald stamps
    /// its entries itself).
    Text {
        /// Colour escape codes.
        ansi: bool,
        /// A time stamp at the start of each line.
        time: bool,
    },
    /// One JSON object per line on stderr.
    Json,
    /// Native journal entries.
    Journald,
}

/// What stderr is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Stderr {
    /// A terminal.
    pub terminal: bool,
    /// The journal's stream: `JOURNAL_STREAM` names its device and inode.
    pub journal_stream: bool,
    /// `NO_COLOR` is set to something (no-color.org).
    pub no_color: bool,
}

impl Stderr {
    /// This process's stderr and environment.
    pub fn probe() -> Self {
        let stderr = std::io::stderr();
        let id = stderr
            .as_fd()
            .try_clone_to_owned()
            .ok()
            .and_then(|fd| std::fs::File::from(fd).metadata().ok())
            .map(|meta| (meta.dev(), meta.ino()));
        let journal_stream = match (std::env::var("JOURNAL_STREAM"), id) {
            (Ok(value), Some((dev, ino))) => journal_stream_is(&value, dev, ino),
            _ => false,
        };
        Self {
            terminal: stderr.is_terminal(),
            journal_stream,
            no_color: std::env::var_os("NO_COLOR").is_some_and(|v| !v.is_empty()),
        }
    }
}

/// Whether `JOURNAL_STREAM`'s value (`DEVICE:INODE`, both decimal) names the file `dev`,
/// `ino`. systemd sets it for a unit's stdout/stderr; a child whose stderr was redirected
/// elsewhere inherits the variable but not the stream, hence the comparison (systemd.exec(5)).
pub fn journal_stream_is(value: &str, dev: u64, ino: u64) -> bool {
    let Some((device, inode)) = value.split_once(':') else {
        return false;
    };
    device.parse::<u64>() == Ok(dev) && inode.parse::<u64>() == Ok(ino)
}

/// The log a configured `format` gives on this `stderr`.
pub fn choose(format: LogFormat, stderr: Stderr) -> Chosen {
    let text = Chosen::Text {
        ansi: stderr.terminal && !stderr.no_color,
        time: !stderr.journal_stream,
    };
    match format {
        LogFormat::Auto if stderr.journal_stream => Chosen::Journald,
        LogFormat::Auto | LogFormat::Text => text,
        LogFormat::Json => Chosen::Json,
        LogFormat::Journald => Chosen::Journald,
    }
}

fn filter_for(log: &LogConfig) -> tracing_subscriber::EnvFilter {
    tracing_subscriber::EnvFilter::try_from_default_env()
        .or_else(|_| tracing_subscriber::EnvFilter::try_new(&log.level))
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"))
}

/// Installs the global subscriber `log` describes; falls back to plain stderr lines when the
/// journal is not reachable.
pub fn init(log: &LogConfig) {
    let stderr = Stderr::probe();
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter_for(log))
        .with_writer(std::io::stderr);
    let plain = |builder: tracing_subscriber::fmt::SubscriberBuilder<_, _, _, _>, time: bool| {
        let builder = builder.with_ansi(stderr.terminal && !stderr.no_color);
        if time {
            builder.init();
        } else {
            builder.without_time().init();
        }
    };
    match choose(log.format, stderr) {
        Chosen::Json => builder.with_ansi(false).json().init(),
        Chosen::Text { time, .. } => plain(builder, time),
        Chosen::Journald => {
            use tracing_subscriber::layer::SubscriberExt as _;
            use tracing_subscriber::util::SubscriberInitExt as _;
            match tracing_journald::layer() {
                Ok(journald) => tracing_subscriber::registry()
                    .with(filter_for(log))
                    .with(journald)
                    .init(),
                Err(err) => {
                    plain(builder, !stderr.journal_stream);
                    tracing::warn!(error = %err, "journald is not reachable; logging to stderr");
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SERVICE: Stderr = Stderr {
        terminal: false,
        journal_stream: true,
        no_color: false,
    };
    const PIPE: Stderr = Stderr {
        terminal: false,
        journal_stream: false,
        no_color: false,
    };
    const TERMINAL: Stderr = Stderr {
        terminal: true,
        journal_stream: false,
        no_color: false,
    };

    #[test]
    fn journal_stream_must_name_stderrs_device_and_inode() {
        assert!(journal_stream_is("64769:1234567", 64769, 1_234_567));
        assert!(!journal_stream_is("64769:1234567", 64769, 1_234_568));
        assert!(!journal_stream_is("64770:1234567", 64769, 1_234_567));
        for bad in [
            "",
            "64769",
            "64769:",
            ":1234567",
            "x:y",
            "64769:1234567:1",
            " 64769:1234567",
        ] {
            assert!(!journal_stream_is(bad, 64769, 1_234_567), "{bad:?}");
        }
    }

    #[test]
    fn auto_is_the_journal_under_systemd_and_text_elsewhere() {
        assert_eq!(choose(LogFormat::Auto, SERVICE), Chosen::Journald);
        assert_eq!(
            choose(LogFormat::Auto, PIPE),
            Chosen::Text {
                ansi: false,
                time: true
            }
        );
        assert_eq!(
            choose(LogFormat::Auto, TERMINAL),
            Chosen::Text {
                ansi: true,
                time: true
            }
        );
    }

    #[test]
    fn a_configured_format_wins_over_the_environment() {
        assert_eq!(
            choose(LogFormat::Text, SERVICE),
            Chosen::Text {
                ansi: false,
                time: false
            }
        );
        assert_eq!(choose(LogFormat::Json, SERVICE), Chosen::Json);
        assert_eq!(choose(LogFormat::Journald, PIPE), Chosen::Journald);
    }

    #[test]
    fn colour_only_on_a_terminal_without_no_color() {
        let no_color = Stderr {
            no_color: true,
            ..TERMINAL
        };
        assert_eq!(
            choose(LogFormat::Text, no_color),
            Chosen::Text {
                ansi: false,
                time: true
            }
        );
        assert_eq!(
            choose(LogFormat::Text, PIPE),
            Chosen::Text {
                ansi: false,
                time: true
            }
        );
    }
}
