//! `[plc]`: the Modbus TCP server. Nothing in it is a path or a file, so it is its own resolved
//! type once [`check_plc`] has checked it.

use super::origin::Origin;
use crate::toml_file::{ConfigError, QUOTE_CHARS, quote_prefix};

/// `[plc]`.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlcConfig {
    /// Address and port to serve Modbus TCP on (502 needs CAP_NET_BIND_SERVICE).
    #[serde(default = "default_bind")]
    pub bind: String,
    /// Results kept for the PLC in buffered mode.
    #[serde(default = "default_fifo_depth")]
    pub fifo_depth: usize,
    /// Unit ids answered; empty answers any, others get exception 0x0B.
    #[serde(default)]
    pub unit_ids: Vec<u8>,
    /// Refuse writes to holding registers (recipes come only from the config file).
    #[serde(default)]
    pub holding_read_only: bool,
    /// Power-on handshake mode (HR 2 b0): buffered with acknowledge (true) or latest result.
    #[serde(default = "default_true")]
    pub buffered: bool,
    /// After this long without a change of HR 1, status b7 is set, ms.
    #[serde(default = "default_plc_heartbeat_timeout_ms")]
    pub plc_heartbeat_timeout_ms: u64,
    /// Word order of 32/64-bit values.
    #[serde(default)]
    pub word_order: crate::plc::encode::WordOrder,
    /// Simultaneous connections at most.
    #[serde(default = "default_max_connections")]
    pub max_connections: usize,
    /// A connection silent this long is closed, s.
    #[serde(default = "default_idle_timeout_s")]
    pub idle_timeout_s: u64,
}

impl Default for PlcConfig {
    fn default() -> Self {
        Self {
            bind: default_bind(),
            fifo_depth: default_fifo_depth(),
            unit_ids: Vec::new(),
            holding_read_only: false,
            buffered: true,
            plc_heartbeat_timeout_ms: default_plc_heartbeat_timeout_ms(),
            word_order: Default::default(),
            max_connections: default_max_connections(),
            idle_timeout_s: default_idle_timeout_s(),
        }
    }
}

fn default_true() -> bool {
    true
}
fn default_bind() -> String {
    "127.0.0.1:5020".to_owned()
}
fn default_fifo_depth() -> usize {
    32
}
fn default_plc_heartbeat_timeout_ms() -> u64 {
    2000
}
fn default_max_connections() -> usize {
    16
}
fn default_idle_timeout_s() -> u64 {
    60
}

/// `[plc]`'s ranges and its address.
pub fn check_plc(plc: &PlcConfig, origin: &Origin) -> Result<PlcConfig, ConfigError> {
    if plc.fifo_depth == 0 || plc.fifo_depth > 1000 {
        return Err(origin.invalid("plc.fifo_depth: must be 1…1000"));
    }
    if plc.bind.parse::<std::net::SocketAddr>().is_err() {
        return Err(origin.invalid(format!(
            "plc.bind: `{}` is not an address:port",
            quote_prefix(&plc.bind, QUOTE_CHARS)
        )));
    }
    if plc.max_connections == 0 {
        return Err(origin.invalid("plc.max_connections: must be at least 1"));
    }
    Ok(plc.clone())
}
