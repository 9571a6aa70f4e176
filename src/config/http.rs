//! `[http]`: the read-only status page (`/`), `/api/status`, `/api/results` and `/metrics`; as
//! written, and resolved into the page's [`WebSettings`].

use std::path::PathBuf;

use super::origin::Origin;
use crate::plant::web::{HttpLimits, MasterInfo, WebSettings};
use crate::toml_file::{ConfigError, QUOTE_CHARS, quote_prefix};

/// `[http]` as written.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HttpConfig {
    /// Address and port to listen on; port 0 picks a free one (the log names it).
    #[serde(default = "default_http_bind")]
    pub bind: String,
    /// The shift the page's pass rate and Cpk cover: the pieces of the last this many hours.
    #[serde(default = "default_shift_hours")]
    pub shift_hours: f64,
    /// The page reloads itself this often, s (0: never).
    #[serde(default = "default_refresh_s")]
    pub refresh_s: u32,
    /// Connections open at once, all peers together; over it a connection is closed at once.
    #[serde(default = "default_max_connections")]
    pub max_connections: usize,
    /// Connections open at once from one IP address.
    #[serde(default = "default_max_connections_per_peer")]
    pub max_connections_per_peer: usize,
    /// A connection that moves no byte this long is closed, s.
    #[serde(default = "default_idle_timeout_s")]
    pub idle_timeout_s: u64,
    /// Requests per second the whole page serves (bursts of twice this); over it, 429.
    #[serde(default = "default_requests_per_s")]
    pub requests_per_s: u32,
}

/// Default of `http.bind`: this machine only; bind `0.0.0.0:8080` to serve the plant network.
pub fn default_http_bind() -> String {
    "127.0.0.1:8080".to_owned()
}
/// Default of `http.shift_hours`: one eight-hour shift.
pub fn default_shift_hours() -> f64 {
    8.0
}
/// Default of `http.refresh_s`.
pub fn default_refresh_s() -> u32 {
    5
}
fn default_max_connections() -> usize {
    HttpLimits::default().max_connections
}
fn default_max_connections_per_peer() -> usize {
    HttpLimits::default().max_connections_per_peer
}
fn default_idle_timeout_s() -> u64 {
    HttpLimits::default().idle_timeout.as_secs()
}
fn default_requests_per_s() -> u32 {
    HttpLimits::default().requests_per_s
}

/// What the page shows beside `[http]`, from the other sections, resolved.
pub struct PageFacts {
    /// The result store's file (`[store]`).
    pub store: Option<PathBuf>,
    /// The master in force (`[measure] master`).
    pub master: Option<MasterInfo>,
}

/// `[http]` checked, with the facts of the other sections it shows.
pub fn resolve_http(
    http: &HttpConfig,
    facts: PageFacts,
    origin: &Origin,
) -> Result<WebSettings, ConfigError> {
    if http.bind.parse::<std::net::SocketAddr>().is_err() {
        return Err(origin.invalid(format!(
            "http.bind: `{}` is not an address:port",
            quote_prefix(&http.bind, QUOTE_CHARS)
        )));
    }
    if !(http.shift_hours > 0.0 && http.shift_hours <= 24.0 * 31.0) {
        return Err(
            origin.invalid("http.shift_hours: must be more than 0 and at most 744 (31 days)")
        );
    }
    if http.refresh_s > 3600 {
        return Err(origin.invalid("http.refresh_s: must be 0…3600"));
    }
    if !(1..=1024).contains(&http.max_connections) {
        return Err(origin.invalid("http.max_connections: must be 1…1024"));
    }
    if !(1..=http.max_connections).contains(&http.max_connections_per_peer) {
        return Err(origin.invalid("http.max_connections_per_peer: must be 1…http.max_connections"));
    }
    if !(1..=3600).contains(&http.idle_timeout_s) {
        return Err(origin.invalid("http.idle_timeout_s: must be 1…3600"));
    }
    if !(1..=100_000).contains(&http.requests_per_s) {
        return Err(origin.invalid("http.requests_per_s: must be 1…100000"));
    }
    Ok(WebSettings {
        bind: http.bind.clone(),
        shift: std::time::Duration::from_secs_f64(http.shift_hours * 3600.0),
        refresh_s: http.refresh_s,
        store: facts.store,
        master: facts.master,
        limits: HttpLimits {
            max_connections: http.max_connections,
            max_connections_per_peer: http.max_connections_per_peer,
            idle_timeout: std::time::Duration::from_secs(http.idle_timeout_s),
            requests_per_s: http.requests_per_s,
            ..HttpLimits::default()
        },
    })
}

/// `plc.bind` and `http.bind` cannot both be bound: the same port (not 0, which picks a free
/// one) on the same address, or on an address and the wildcard that covers it (`0.0.0.0`
/// covers every IPv4 address; `[::]` covers IPv6 and, dual-stack, IPv4 too). `run` would
/// fail on the second bind; `check-config` says so first.
pub fn check_distinct_binds(plc: &str, http: &str, origin: &Origin) -> Result<(), ConfigError> {
    let (Ok(plc_addr), Ok(http_addr)) = (
        plc.parse::<std::net::SocketAddr>(),
        http.parse::<std::net::SocketAddr>(),
    ) else {
        return Ok(());
    };
    if binds_overlap(plc_addr, http_addr) {
        return Err(origin.invalid(format!(
            "http.bind: {http_addr} takes the port of plc.bind {plc_addr}; give the status \
             page a port of its own"
        )));
    }
    Ok(())
}

/// Whether binding both `a` and `b` (without `SO_REUSEPORT`) fails.
pub(super) fn binds_overlap(a: std::net::SocketAddr, b: std::net::SocketAddr) -> bool {
    let covers = |wide: std::net::SocketAddr, other: std::net::SocketAddr| {
        wide.ip().is_unspecified() && (wide.is_ipv6() || other.is_ipv4())
    };
    a.port() == b.port() && a.port() != 0 && (a.ip() == b.ip() || covers(a, b) || covers(b, a))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn binds_overlap_on_one_port_of_one_address_or_its_wildcard() {
        let overlap = |a: &str, b: &str| {
            binds_overlap(a.parse().expect("address"), b.parse().expect("address"))
        };
        assert!(overlap("127.0.0.1:5020", "127.0.0.1:5020"));
        assert!(overlap("0.0.0.0:8080", "127.0.0.1:8080"));
        assert!(overlap("127.0.0.1:8080", "0.0.0.0:8080"));
        assert!(overlap("[::]:8080", "10.0.0.1:8080"));
        assert!(overlap("[::1]:8080", "[::]:8080"));
        assert!(!overlap("127.0.0.1:5020", "127.0.0.1:8080"));
        assert!(!overlap("127.0.0.1:0", "127.0.0.1:0"));
        assert!(!overlap("127.0.0.1:8080", "10.0.0.1:8080"));
        assert!(!overlap("0.0.0.0:8080", "[::1]:8080"));
    }
}
