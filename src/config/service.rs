//! `[service]`: how the daemon judges its own health and how it ends; its own resolved type
//! once [`check_service`] has checked it.

use super::origin::Origin;
use crate::toml_file::ConfigError;

/// `[service]`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServiceConfig {
    /// The worker counts as stuck when frames wait and it has taken none for this long, s; the
    /// systemd watchdog pings then stop (so keep it below the unit's `WatchdogSec`).
    #[serde(default = "default_stuck_after_s")]
    pub stuck_after_s: f64,
    /// At the end (recording finished, `--max-pieces`, SIGTERM, SIGHUP, a failure) Modbus is
    /// served this long at most so the PLC can acknowledge the last results, s; it ends early
    /// when nothing is left unacknowledged.
    #[serde(default = "default_drain_s")]
    pub drain_s: f64,
    /// A frame whose measuring takes longer than this is refused (counted as a dropped frame,
    /// IR 17) instead of feeding the tracker, ms.
    #[serde(default = "default_frame_budget_ms")]
    pub frame_budget_ms: u64,
}

impl Default for ServiceConfig {
    fn default() -> Self {
        Self {
            stuck_after_s: default_stuck_after_s(),
            drain_s: default_drain_s(),
            frame_budget_ms: default_frame_budget_ms(),
        }
    }
}

/// Default of `service.stuck_after_s`: half of the unit's `WatchdogSec=10s`.
pub fn default_stuck_after_s() -> f64 {
    5.0
}
/// Default of `service.drain_s`: long enough for a PLC polling every 100 ms to take a few
/// results.
pub fn default_drain_s() -> f64 {
    3.0
}
/// Default of `service.frame_budget_ms`: many times a normal frame's measuring.
pub fn default_frame_budget_ms() -> u64 {
    2000
}

/// `[service]`'s ranges.
pub fn check_service(
    service: &ServiceConfig,
    origin: &Origin,
) -> Result<ServiceConfig, ConfigError> {
    if !(0.1..=3600.0).contains(&service.stuck_after_s) {
        return Err(origin.invalid("service.stuck_after_s: must be 0.1…3600"));
    }
    if !(0.0..=600.0).contains(&service.drain_s) {
        return Err(origin.invalid("service.drain_s: must be 0…600"));
    }
    if !(1..=600_000).contains(&service.frame_budget_ms) {
        return Err(origin.invalid("service.frame_budget_ms: must be 1…600000"));
    }
    Ok(*service)
}
