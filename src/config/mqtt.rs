//! `[mqtt]`: results to the plant's MQTT broker on `treadgauge/<line>/<station>/result`; as
//! written, and resolved into the link's [`MqttSettings`]: the broker parsed, the password
//! read, the TLS files loaded, every file relative to the configuration's folder.

use std::path::PathBuf;

use super::origin::{MAX_TEXT_BYTES, Origin};
use crate::plant::mqtt::{
    Broker, Credentials, MqttSettings, MqttSettingsError, TlsFiles, check_topic_level, tls_config,
};
use crate::toml_file::ConfigError;

/// `[mqtt]` as written.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MqttConfig {
    /// `mqtt://HOST:PORT`, or `mqtts://HOST:PORT` for TLS (ports 1883 and 8883 if left out).
    pub broker: String,
    /// The production line: the topics' second level.
    pub line: String,
    /// This gauge on the line: the topics' third level.
    pub station: String,
    /// The client id (unique per broker); `treadgauge-<line>-<station>` by default.
    #[serde(default)]
    pub client_id: Option<String>,
    /// MQTT keep-alive, s: a broker silent for 1.5 times this counts as lost.
    #[serde(default = "default_mqtt_keep_alive_s")]
    pub keep_alive_s: u64,
    /// At a stop, how long to go on delivering results that wait, s.
    #[serde(default = "default_mqtt_drain_s")]
    pub drain_s: f64,
    /// User name for the broker (with `password_file`).
    #[serde(default)]
    pub username: Option<String>,
    /// A file whose first line is the password, relative to this file (never logged).
    #[serde(default)]
    pub password_file: Option<PathBuf>,
    /// `mqtts://`: the CA certificate(s), PEM, the broker's certificate must chain to.
    #[serde(default)]
    pub ca_file: Option<PathBuf>,
    /// `mqtts://`: a client certificate chain, PEM, for brokers that ask for one.
    #[serde(default)]
    pub client_cert_file: Option<PathBuf>,
    /// `mqtts://`: the client certificate's private key, PEM.
    #[serde(default)]
    pub client_key_file: Option<PathBuf>,
    /// The most undelivered results retention spares while the broker is away; past this the
    /// oldest that `[store] keep_days` / `keep_rows` prune go, logged and counted (default: no
    /// cap, nothing undelivered is pruned).
    #[serde(default)]
    pub max_backlog_rows: Option<u64>,
}

/// Default of `mqtt.keep_alive_s`.
pub fn default_mqtt_keep_alive_s() -> u64 {
    30
}

/// Default of `mqtt.drain_s`: a few round trips to a plant broker for what the last pieces
/// left.
pub fn default_mqtt_drain_s() -> f64 {
    2.0
}

/// `[mqtt]` resolved; `has_store`: a `[store]` is configured, which the link needs (results
/// wait there while the broker is away). Every error names the key or the file.
pub fn resolve_mqtt(
    mqtt: &MqttConfig,
    has_store: bool,
    origin: &Origin,
) -> Result<MqttSettings, ConfigError> {
    for (field, value) in [
        ("mqtt.broker", Some(&mqtt.broker)),
        ("mqtt.line", Some(&mqtt.line)),
        ("mqtt.station", Some(&mqtt.station)),
        ("mqtt.client_id", mqtt.client_id.as_ref()),
        ("mqtt.username", mqtt.username.as_ref()),
    ] {
        if let Some(value) = value {
            // The address may hold credentials: its length is said, not its text.
            if field == "mqtt.broker" && value.len() > MAX_TEXT_BYTES {
                return Err(origin.invalid(format!(
                    "mqtt.broker: {} bytes, longer than {MAX_TEXT_BYTES}",
                    value.len()
                )));
            }
            origin.text(field, value, None)?;
        }
    }
    let files = MqttFiles {
        password: optional_path(origin, "mqtt.password_file", &mqtt.password_file)?,
        ca: optional_path(origin, "mqtt.ca_file", &mqtt.ca_file)?,
        client_cert: optional_path(origin, "mqtt.client_cert_file", &mqtt.client_cert_file)?,
        client_key: optional_path(origin, "mqtt.client_key_file", &mqtt.client_key_file)?,
    };
    mqtt_settings(mqtt, &files, has_store).map_err(|message| origin.invalid(message))
}

/// The `[mqtt]` files, resolved against the configuration's folder.
struct MqttFiles {
    password: Option<PathBuf>,
    ca: Option<PathBuf>,
    client_cert: Option<PathBuf>,
    client_key: Option<PathBuf>,
}

fn optional_path(
    origin: &Origin,
    field: &str,
    written: &Option<PathBuf>,
) -> Result<Option<PathBuf>, ConfigError> {
    written
        .as_deref()
        .map(|path| origin.path(field, path))
        .transpose()
}

fn mqtt_settings(
    mqtt: &MqttConfig,
    files: &MqttFiles,
    has_store: bool,
) -> Result<MqttSettings, String> {
    let error = |e: MqttSettingsError| e.0;
    if !has_store {
        return Err(
            "[mqtt] needs a [store] section: results wait in the store while the \
                    broker is away and go out from there (store-and-forward)"
                .into(),
        );
    }
    let broker = Broker::parse(&mqtt.broker).map_err(error)?;
    check_topic_level("line", &mqtt.line).map_err(error)?;
    check_topic_level("station", &mqtt.station).map_err(error)?;
    if !(1..=3600).contains(&mqtt.keep_alive_s) {
        return Err("mqtt.keep_alive_s: must be 1…3600".into());
    }
    if !(0.0..=600.0).contains(&mqtt.drain_s) {
        return Err("mqtt.drain_s: must be 0…600".into());
    }
    if mqtt.max_backlog_rows == Some(0) {
        return Err("mqtt.max_backlog_rows: must be at least 1 (leave it out for no cap)".into());
    }
    let credentials = match (&mqtt.username, &files.password) {
        (Some(user), Some(file)) => Some(Credentials::from_file(user, file).map_err(error)?),
        (None, None) => None,
        _ => return Err("mqtt.username and mqtt.password_file: give both or neither".into()),
    };
    let client = match (&files.client_cert, &files.client_key) {
        (Some(cert), Some(key)) => Some((cert.clone(), key.clone())),
        (None, None) => None,
        _ => {
            return Err(
                "mqtt.client_cert_file and mqtt.client_key_file: give both or neither".into(),
            );
        }
    };
    let tls = match (&files.ca, broker.tls) {
        (Some(ca), true) => Some(
            tls_config(&TlsFiles {
                ca: ca.clone(),
                client,
            })
            .map_err(error)?,
        ),
        (None, true) => {
            return Err(format!(
                "mqtt.ca_file: {broker} is TLS and needs the CA certificate (PEM) its \
                 certificate chains to"
            ));
        }
        (None, false) if client.is_none() => None,
        _ => {
            return Err(format!(
                "mqtt.ca_file / client_cert_file: {broker} is plain MQTT; use mqtts:// for TLS"
            ));
        }
    };
    Ok(MqttSettings {
        client_id: mqtt
            .client_id
            .clone()
            .unwrap_or_else(|| format!("treadgauge-{}-{}", mqtt.line, mqtt.station)),
        broker,
        line: mqtt.line.clone(),
        station: mqtt.station.clone(),
        keep_alive: std::time::Duration::from_secs(mqtt.keep_alive_s),
        tls,
        credentials,
        drain: std::time::Duration::from_secs_f64(mqtt.drain_s),
        max_backlog_rows: mqtt.max_backlog_rows,
    })
}
