//! What the MQTT link needs to know, resolved from the configuration: the broker's address
//! (`mqtt://HOST:PORT`, `mqtts://` for TLS), the topics' `line` and `station`, the client id,
//! the TLS client configuration built from PEM files, and the credentials read from a file.
//! Every failure names the key or the file, and a password is never shown.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use rustls::pki_types::pem::PemObject;
use rustls::pki_types::{CertificateDer, PrivateKeyDer};

use crate::toml_file::{
    InputKind, PARSER_LINE_CHARS, QUOTE_CHARS, quote_prefix, read_bounded, read_bounded_text,
    redact_secrets, shown,
};

/// Port of `mqtt://` when the address gives none.
pub const DEFAULT_PORT: u16 = 1883;
/// Port of `mqtts://` when the address gives none.
pub const DEFAULT_TLS_PORT: u16 = 8883;

/// A setting of `[mqtt]` that cannot be used; the message names the key or the file.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct MqttSettingsError(pub String);

/// Where the broker listens.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Broker {
    /// Host name or IP address (without brackets for IPv6).
    pub host: String,
    pub port: u16,
    /// `mqtts://`: TLS.
    pub tls: bool,
}

impl Broker {
    /// Parses `mqtt://HOST[:PORT]` or `mqtts://HOST[:PORT]` (IPv6 as `[ADDR]`).
    pub fn parse(text: &str) -> Result<Self, MqttSettingsError> {
        // The address as written may hold credentials (`mqtt://user:password@host`): they are
        // redacted, and a long address is cut, before it is quoted.
        let bad = |why: &str| {
            MqttSettingsError(format!(
                "mqtt.broker `{}`: {why}",
                quote_prefix(&redact_secrets(text), QUOTE_CHARS)
            ))
        };
        let (tls, rest) = if let Some(rest) = text.strip_prefix("mqtts://") {
            (true, rest)
        } else if let Some(rest) = text.strip_prefix("mqtt://") {
            (false, rest)
        } else {
            return Err(bad("expected mqtt://HOST:PORT or mqtts://HOST:PORT"));
        };
        let rest = rest.strip_suffix('/').unwrap_or(rest);
        if rest.contains('@') {
            return Err(bad(
                "no user or password in the address: give mqtt.username and mqtt.password_file",
            ));
        }
        let (host, port) = if let Some(v6) = rest.strip_prefix('[') {
            let (host, after) = v6.split_once(']').ok_or_else(|| bad("unclosed `[`"))?;
            (host, after.strip_prefix(':'))
        } else {
            match rest.rsplit_once(':') {
                Some((host, port)) => (host, Some(port)),
                None => (rest, None),
            }
        };
        if host.is_empty() || host.contains(['/', '@', '?', '#', ' ']) {
            return Err(bad("no host, or a host with a path, user or query in it"));
        }
        let port = match port {
            None => {
                if tls {
                    DEFAULT_TLS_PORT
                } else {
                    DEFAULT_PORT
                }
            }
            Some(port) => port
                .parse::<u16>()
                .ok()
                .filter(|p| *p != 0)
                .ok_or_else(|| bad("the port must be 1…65535"))?,
        };
        Ok(Self {
            host: host.to_owned(),
            port,
            tls,
        })
    }
}

impl std::fmt::Display for Broker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let scheme = if self.tls { "mqtts" } else { "mqtt" };
        if self.host.contains(':') {
            write!(f, "{scheme}://[{}]:{}", self.host, self.port)
        } else {
            write!(f, "{scheme}://{}:{}", self.host, self.port)
        }
    }
}

/// A password: shown as `***` by `Debug`, so no log or error message carries it.
#[derive(Clone, PartialEq, Eq)]
pub struct Secret(String);

impl Secret {
    /// The password itself, for the CONNECT packet only.
    pub fn expose(&self) -> &str {
        &self.0
    }
}

impl std::fmt::Debug for Secret {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("***")
    }
}

/// User name and password for the broker.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Credentials {
    pub username: String,
    pub password: Secret,
}

impl Credentials {
    /// `username` with the password read from `password_file`: its first line, without the
    /// line end (so `echo secret > file` works). A missing or unreadable file, or an empty
    /// password, is an error naming the file, never showing its content.
    pub fn from_file(username: &str, password_file: &Path) -> Result<Self, MqttSettingsError> {
        let text = read_bounded_text(password_file, InputKind::Password).map_err(|err| {
            MqttSettingsError(format!(
                "mqtt.password_file {}: {err}",
                shown(password_file)
            ))
        })?;
        let password = text.lines().next().unwrap_or("").to_owned();
        if password.is_empty() {
            return Err(MqttSettingsError(format!(
                "mqtt.password_file {}: the file holds no password (its first line is empty)",
                shown(password_file)
            )));
        }
        Ok(Self {
            username: username.to_owned(),
            password: Secret(password),
        })
    }
}

/// The PEM files of a TLS connection.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TlsFiles {
    /// The CA certificate(s) the broker's certificate must chain to.
    pub ca: PathBuf,
    /// The client's certificate chain and key, for brokers that ask for one.
    pub client: Option<(PathBuf, PathBuf)>,
}

/// A TLS client configuration (rustls with the ring provider) from PEM files; each failure
/// names the file.
pub fn tls_config(files: &TlsFiles) -> Result<Arc<rustls::ClientConfig>, MqttSettingsError> {
    let failed = |key: &str, path: &Path, why: String| {
        MqttSettingsError(format!(
            "mqtt.{key} {}: {}",
            shown(path),
            quote_prefix(&why, PARSER_LINE_CHARS)
        ))
    };
    // Each file read boundedly (a regular file of at most a PEM file's cap), then parsed.
    let read = |key: &str, path: &Path| {
        read_bounded(path, InputKind::Pem).map_err(|err| failed(key, path, err.to_string()))
    };
    let certificates = |key: &str, path: &Path| -> Result<Vec<CertificateDer<'static>>, _> {
        let pem = read(key, path)?;
        let certs = CertificateDer::pem_slice_iter(&pem)
            .collect::<Result<Vec<_>, _>>()
            .map_err(|err| failed(key, path, err.to_string()))?;
        if certs.is_empty() {
            return Err(failed(key, path, "no PEM certificate in it".into()));
        }
        Ok(certs)
    };
    let mut roots = rustls::RootCertStore::empty();
    for cert in certificates("ca_file", &files.ca)? {
        roots
            .add(cert)
            .map_err(|err| failed("ca_file", &files.ca, err.to_string()))?;
    }
    // ring, not aws-lc-rs: it builds with a C compiler alone (no cmake); rustls deprecates it
    // only for lacking post-quantum key exchange, which plant brokers do not offer yet.
    #[allow(deprecated)]
    let provider = Arc::new(rustls::crypto::ring::default_provider());
    let builder = rustls::ClientConfig::builder_with_provider(provider)
        .with_safe_default_protocol_versions()
        .map_err(|err| MqttSettingsError(format!("mqtt TLS: {err}")))?
        .with_root_certificates(roots);
    let config = match &files.client {
        None => builder.with_no_client_auth(),
        Some((cert, key)) => {
            let chain = certificates("client_cert_file", cert)?;
            let key_der = PrivateKeyDer::from_pem_slice(&read("client_key_file", key)?)
                .map_err(|err| failed("client_key_file", key, err.to_string()))?;
            builder
                .with_client_auth_cert(chain, key_der)
                .map_err(|err| failed("client_key_file", key, err.to_string()))?
        }
    };
    Ok(Arc::new(config))
}

/// Checks a topic level (`line`, `station`): not empty, no `/`, `+`, `#` or NUL.
pub fn check_topic_level(key: &str, value: &str) -> Result<(), MqttSettingsError> {
    if value.is_empty() || value.contains(['/', '+', '#', '\0']) {
        return Err(MqttSettingsError(format!(
            "mqtt.{key} `{}`: must be a non-empty topic level without `/`, `+`, `#`",
            quote_prefix(value, QUOTE_CHARS)
        )));
    }
    Ok(())
}

/// The MQTT link's settings.
#[derive(Debug, Clone)]
pub struct MqttSettings {
    pub broker: Broker,
    /// The production line, the topics' second level.
    pub line: String,
    /// This gauge on the line, the topics' third level.
    pub station: String,
    /// The client id given to the broker (unique per broker).
    pub client_id: String,
    /// MQTT keep-alive: a silent broker is given up after 1.5 times this.
    pub keep_alive: Duration,
    /// The TLS configuration; `Some` exactly for `mqtts://`.
    pub tls: Option<Arc<rustls::ClientConfig>>,
    pub credentials: Option<Credentials>,
    /// At a stop, how long to go on delivering what waits before the `offline` status.
    pub drain: Duration,
    /// The most undelivered results retention spares (`[mqtt] max_backlog_rows`); `None`:
    /// every one.
    pub max_backlog_rows: Option<u64>,
}

impl MqttSettings {
    /// `treadgauge/<line>/<station>/result`.
    pub fn result_topic(&self) -> String {
        format!("treadgauge/{}/{}/result", self.line, self.station)
    }

    /// `treadgauge/<line>/<station>/status` (retained).
    pub fn status_topic(&self) -> String {
        format!("treadgauge/{}/{}/status", self.line, self.station)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn broker_addresses_parse_with_their_default_ports() {
        let b = Broker::parse("mqtt://plant-broker:1884").expect("parse");
        assert_eq!(
            (b.host.as_str(), b.port, b.tls),
            ("plant-broker", 1884, false)
        );
        assert_eq!(Broker::parse("mqtts://h").expect("parse").port, 8883);
        assert_eq!(Broker::parse("mqtt://h/").expect("parse").port, 1883);
        let v6 = Broker::parse("mqtt://[::1]:1999").expect("parse");
        assert_eq!((v6.host.as_str(), v6.port), ("::1", 1999));
        assert_eq!(v6.to_string(), "mqtt://[::1]:1999");
        for bad in [
            "tcp://h:1",
            "mqtt://:1",
            "mqtt://h:0",
            "mqtt://h:x",
            "mqtt://u@h:1",
        ] {
            let err = Broker::parse(bad).expect_err(bad);
            assert!(err.0.contains("mqtt.broker"), "{err}");
        }
    }

    #[test]
    fn credentials_in_a_broker_address_are_refused_and_never_shown() {
        for address in [
            "mqtt://gauge:hunter2@plant:1883",
            "mqtts://gauge:hunter2@[::1]:8883/",
            "mqtt://hunter2@plant",
            "tcp://gauge:hunter2@plant:1883",
            "mqtt://gauge:hunter2@plant:x",
        ] {
            let err = Broker::parse(address).expect_err(address);
            assert!(!err.0.contains("hunter2"), "{err}");
            assert!(err.0.starts_with("mqtt.broker `"), "{err}");
        }
        let err = Broker::parse("mqtt://gauge:hunter2@plant:1883").expect_err("credentials");
        assert!(
            err.0.contains("mqtt://gauge:***@plant:1883") && err.0.contains("mqtt.password_file"),
            "{err}"
        );
        let long = format!("mqtt://{}", "h".repeat(200_000));
        assert!(
            Broker::parse(&format!("{long}:x"))
                .expect_err("long")
                .0
                .len()
                < 300
        );
    }

    #[test]
    fn a_password_file_is_read_and_never_shown() {
        let dir = tempfile::tempdir().expect("tempdir");
        let file = dir.path().join("pw");
        std::fs::write(&file, "s3cret\n").expect("write");
        let creds = Credentials::from_file("gauge", &file).expect("read");
        assert_eq!(creds.password.expose(), "s3cret");
        assert!(!format!("{creds:?}").contains("s3cret"));
        let missing =
            Credentials::from_file("gauge", &dir.path().join("none")).expect_err("missing file");
        assert!(missing.0.contains("mqtt.password_file") && missing.0.contains("none"));
        std::fs::write(&file, "\n").expect("write");
        assert!(Credentials::from_file("gauge", &file).is_err());
        let refused = |path: &Path| {
            Credentials::from_file("gauge", path)
                .expect_err("refused")
                .0
        };
        assert!(refused(dir.path()).contains("a directory, not a regular file"));
        assert!(refused(Path::new("/dev/zero")).contains("a character device"));
        std::fs::write(&file, format!("{}\n", "s3cret".repeat(1000))).expect("write");
        let too_long = refused(&file);
        assert!(
            too_long.contains("more than a password file may have"),
            "{too_long}"
        );
        assert!(!too_long.contains("s3cret"), "{too_long}");
    }

    #[test]
    fn a_ca_file_without_a_certificate_is_named() {
        let dir = tempfile::tempdir().expect("tempdir");
        let ca = dir.path().join("ca.pem");
        std::fs::write(&ca, "not a certificate\n").expect("write");
        let err = tls_config(&TlsFiles {
            ca: ca.clone(),
            client: None,
        })
        .expect_err("no certificate");
        assert!(
            err.0.contains("mqtt.ca_file") && err.0.contains("ca.pem"),
            "{err}"
        );
    }

    #[test]
    fn topic_levels_refuse_wildcards_and_separators() {
        assert!(check_topic_level("line", "L1").is_ok());
        for bad in ["", "a/b", "+", "#"] {
            assert!(check_topic_level("line", bad).is_err(), "{bad}");
        }
    }
}
