//! The daemon's configuration: the schema of `treadgauge run --config FILE`, its defaults and
//! its checks, and the composition root that resolves it into what each part needs (frame
//! source, recipe, taught belt, camera model). Nothing below the daemon and the command line
//! imports it.

use std::path::{Path, PathBuf};

use crate::camera::replay::Pace;
pub use crate::toml_file::{ConfigError, load_toml};

/// Reads a recipe file and checks its values.
pub fn load_recipe(path: &Path) -> Result<crate::verdict::Recipe, ConfigError> {
    let recipe: crate::verdict::Recipe = load_toml(path)?;
    recipe.validate().map_err(|err| ConfigError::Invalid {
        path: path.to_owned(),
        message: err.to_string(),
    })?;
    Ok(recipe)
}

/// The daemon's configuration file (`treadgauge run --config FILE`).
#[derive(Debug, Clone, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DaemonConfig {
    /// Frames from a recording (exactly one of `replay` and `camera`).
    #[serde(default)]
    pub replay: Option<ReplayConfig>,
    /// Frames from the live camera through OpenNI2 (exactly one of `replay` and `camera`).
    #[serde(default)]
    pub camera: Option<CameraConfig>,
    /// Acquisition → measurement channel.
    #[serde(default)]
    pub pipeline: PipelineConfig,
    /// The measuring pipeline.
    #[serde(default)]
    pub measure: crate::measure::MeasureConfig,
    /// The recipe file, relative to this file.
    pub recipe: PathBuf,
    /// A taught belt (`treadgauge teach-belt`), relative to this file: measurement uses its
    /// plane, and the drift watch compares the belt against it.
    #[serde(default)]
    pub belt_reference: Option<PathBuf>,
    /// A calibration file (`treadgauge calibrate`), relative to this file: its depth camera's
    /// intrinsics and distortion replace the camera's own for deprojection.
    #[serde(default)]
    pub calibration: Option<PathBuf>,
    /// Limits of the drift watch.
    #[serde(default)]
    pub drift: crate::belt::DriftConfig,
    /// Piece tracking.
    #[serde(default)]
    pub tracker: crate::track::TrackerConfig,
    /// The Modbus TCP server.
    #[serde(default)]
    pub plc: PlcConfig,
    /// Logging.
    #[serde(default)]
    pub log: LogConfig,
    /// The service's own limits: watchdog, drain at the end, per-frame budget.
    #[serde(default)]
    pub service: ServiceConfig,
    /// The result store; without this section results live in memory only and a restart
    /// loses the unacknowledged ones (the daemon warns at start).
    #[serde(default)]
    pub store: Option<StoreConfig>,
    /// The read-only status page, `/metrics` and `/api/results`; off without this section.
    #[serde(default)]
    pub http: Option<HttpConfig>,
    /// Evidence of failed pieces (report picture and top-face cloud); off without the section.
    #[serde(default)]
    pub evidence: Option<EvidenceConfig>,
    /// Results to the plant's MQTT broker (needs `[store]`: results wait there while the
    /// broker is away); off without this section.
    #[serde(default)]
    pub mqtt: Option<MqttConfig>,
}

/// `[mqtt]`: the plant's MQTT broker, results on `treadgauge/<line>/<station>/result`.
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

/// `[mqtt]` resolved against the configuration's directory `base`: the broker parsed, the
/// password read, the TLS files loaded; every error names the key or the file.
fn mqtt_settings(
    mqtt: &MqttConfig,
    base: &Path,
    has_store: bool,
) -> Result<crate::plant::mqtt::MqttSettings, String> {
    use crate::plant::mqtt::{Broker, Credentials, TlsFiles, check_topic_level, tls_config};
    let error = |e: crate::plant::mqtt::MqttSettingsError| e.0;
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
    let credentials = match (&mqtt.username, &mqtt.password_file) {
        (Some(user), Some(file)) => {
            Some(Credentials::from_file(user, &base.join(file)).map_err(error)?)
        }
        (None, None) => None,
        _ => return Err("mqtt.username and mqtt.password_file: give both or neither".into()),
    };
    let client = match (&mqtt.client_cert_file, &mqtt.client_key_file) {
        (Some(cert), Some(key)) => Some((base.join(cert), base.join(key))),
        (None, None) => None,
        _ => {
            return Err(
                "mqtt.client_cert_file and mqtt.client_key_file: give both or neither".into(),
            );
        }
    };
    let tls = match (&mqtt.ca_file, broker.tls) {
        (Some(ca), true) => Some(
            tls_config(&TlsFiles {
                ca: base.join(ca),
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
    Ok(crate::plant::mqtt::MqttSettings {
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
    })
}

/// `[store]`: the SQLite file that keeps results, acknowledgements and the PLC's control
/// state across restarts.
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
}

/// Default of `store.keep_days`: a year of history, enough for a yearly audit.
pub fn default_keep_days() -> Option<f64> {
    Some(365.0)
}

/// `[evidence]`: for every failed piece and every n-th passed one, the measurement report PNG
/// and the top-face PLY of the frame its verdict rests on, linked from its history row.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvidenceConfig {
    /// The directory, relative to this file; created (with its parents) if missing.
    #[serde(default = "default_evidence_dir")]
    pub dir: PathBuf,
    /// The directory's size cap, MB (10⁶ bytes): the oldest files go first.
    #[serde(default = "default_evidence_max_mb")]
    pub max_mb: u64,
    /// Keep every n-th passed piece too, as a reference (0: failed pieces only).
    #[serde(default = "default_every_nth_pass")]
    pub every_nth_pass: u64,
}

/// Default of `evidence.dir`: beside the store, in the service's `StateDirectory`.
pub fn default_evidence_dir() -> PathBuf {
    PathBuf::from("/var/lib/treadgauge/evidence")
}
/// Default of `evidence.max_mb`: 1 GB, some 2000 pieces at 640×480.
pub fn default_evidence_max_mb() -> u64 {
    1000
}
/// Default of `evidence.every_nth_pass`: one passed piece in a hundred.
pub fn default_every_nth_pass() -> u64 {
    100
}

/// Default of `store.path`: in the service's `StateDirectory`.
pub fn default_store_path() -> PathBuf {
    PathBuf::from("/var/lib/treadgauge/treadgauge.db")
}

/// `[service]`: how the daemon judges its own health and how it ends.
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

/// `[replay]`.
#[derive(Debug, Clone, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReplayConfig {
    /// The recording directory, relative to the configuration file.
    pub recording: PathBuf,
    /// `recorded`: frames at their recorded timestamps; `fast`: as fast as the worker takes them.
    #[serde(default)]
    pub pace: Pace,
    /// Start again at the end (timestamps keep increasing).
    #[serde(default = "default_true", rename = "loop")]
    pub repeat: bool,
}

/// `[camera]`: the live OpenNI2 camera.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// The OpenNI2 library: Debian's `libOpenNI2.so.0` by default; for an Astra Pro, the
    /// `libOpenNI2.so` of Orbbec's OpenNI2 SDK.
    #[serde(default = "crate::camera::live::default_library")]
    pub library: PathBuf,
    /// The library's struct layout: `debian` or `orbbec`.
    #[serde(default)]
    pub abi: crate::camera::openni::Abi,
    /// Device URI (see `treadgauge devices`); empty for the first device, `Dummy` for
    /// OpenNI2's synthetic device, or an `.oni` file.
    #[serde(default)]
    pub uri: String,
    /// Depth mode: `640x480` or `1280x1024`.
    #[serde(default = "default_camera_mode")]
    pub mode: crate::camera::Mode,
    /// Frames per second of the mode.
    #[serde(default = "default_camera_fps")]
    pub fps: u32,
    /// Millimetres per depth count: 1.0, or 0.1 for 100 µm.
    #[serde(default = "default_camera_unit_mm")]
    pub unit_mm: f64,
    /// Keep the device's own video mode instead of setting `mode`, `fps` and `unit_mm` (for
    /// `Dummy` and `.oni` files, whose modes are fixed).
    #[serde(default)]
    pub device_mode: bool,
    /// Horizontal field of view for the pinhole model when no `calibration` is configured.
    #[serde(default = "default_camera_hfov_deg")]
    pub hfov_deg: f64,
    /// Depth-to-colour registration where the device supports it.
    #[serde(default = "default_true")]
    pub registration: bool,
    /// No frame for this long counts as a stall: the camera is closed and reopened.
    #[serde(default = "default_camera_stall_ms")]
    pub stall_ms: u64,
    /// Longest wait between attempts to reopen a lost camera (the first is 250 ms, doubling).
    #[serde(default = "default_camera_reconnect_max_ms")]
    pub reconnect_max_ms: u64,
    /// For an `.oni` file: start again at its end.
    #[serde(default)]
    pub file_loop: bool,
    /// The Astra Pro's UVC colour camera (V4L2 node, such as `/dev/video2`); none by default.
    #[serde(default)]
    pub color_device: Option<PathBuf>,
    /// Largest time between a depth frame and the colour frame paired with it, ms.
    #[serde(default = "default_camera_color_window_ms")]
    pub color_window_ms: u64,
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            library: crate::camera::live::default_library(),
            abi: crate::camera::openni::Abi::default(),
            uri: String::new(),
            mode: default_camera_mode(),
            fps: default_camera_fps(),
            unit_mm: default_camera_unit_mm(),
            device_mode: false,
            hfov_deg: default_camera_hfov_deg(),
            registration: true,
            stall_ms: default_camera_stall_ms(),
            reconnect_max_ms: default_camera_reconnect_max_ms(),
            file_loop: false,
            color_device: None,
            color_window_ms: default_camera_color_window_ms(),
        }
    }
}

fn default_camera_color_window_ms() -> u64 {
    20
}

fn default_camera_mode() -> crate::camera::Mode {
    crate::camera::Mode::Vga
}
fn default_camera_fps() -> u32 {
    30
}
fn default_camera_unit_mm() -> f64 {
    1.0
}
fn default_camera_hfov_deg() -> f64 {
    crate::camera::ASTRA_HFOV_DEG
}
fn default_camera_stall_ms() -> u64 {
    2000
}
fn default_camera_reconnect_max_ms() -> u64 {
    5000
}

/// Where frames come from, resolved.
#[derive(Debug, Clone)]
pub enum Source {
    /// A recording; its path resolved against the configuration file's directory.
    Replay(ReplayConfig),
    /// The live camera.
    Camera(CameraConfig),
}

/// `[pipeline]`.
#[derive(Debug, Clone, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PipelineConfig {
    /// Frames waiting for the worker at most; when full the oldest is dropped and counted.
    #[serde(default = "default_channel_capacity")]
    pub channel_capacity: usize,
}

impl Default for PipelineConfig {
    fn default() -> Self {
        Self {
            channel_capacity: default_channel_capacity(),
        }
    }
}

/// `[plc]`.
#[derive(Debug, Clone, serde::Deserialize)]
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
    pub word_order: crate::plc::map::WordOrder,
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

/// `[log]`.
#[derive(Debug, Clone, serde::Deserialize)]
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

fn default_true() -> bool {
    true
}
fn default_channel_capacity() -> usize {
    4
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
fn default_log_level() -> String {
    "info".to_owned()
}

/// `[service]`'s ranges.
fn check_service(service: &ServiceConfig) -> Result<(), String> {
    if !(0.1..=3600.0).contains(&service.stuck_after_s) {
        return Err("service.stuck_after_s: must be 0.1…3600".into());
    }
    if !(0.0..=600.0).contains(&service.drain_s) {
        return Err("service.drain_s: must be 0…600".into());
    }
    if !(1..=600_000).contains(&service.frame_budget_ms) {
        return Err("service.frame_budget_ms: must be 1…600000".into());
    }
    Ok(())
}

/// A validated daemon configuration with its paths resolved.
#[derive(Debug, Clone)]
pub struct LoadedConfig {
    /// The file it came from.
    pub path: PathBuf,
    /// The settings.
    pub config: DaemonConfig,
    /// The recipe, read and checked.
    pub recipe: crate::verdict::Recipe,
    /// Where frames come from.
    pub source: Source,
    /// The taught belt, when configured.
    pub belt: Option<crate::belt::BeltReference>,
    /// The depth camera model to deproject with: the calibration file's when configured (its
    /// image size checked against the frames), else the recording's.
    pub intrinsics: crate::frame::Intrinsics,
    /// The result store's file, resolved; `None` without a `[store]` section.
    pub store: Option<PathBuf>,
    /// The MQTT link's settings, resolved; `None` without an `[mqtt]` section.
    pub mqtt: Option<crate::plant::mqtt::MqttSettings>,
    /// The evidence directory, resolved; `None` without an `[evidence]` section.
    pub evidence_dir: Option<PathBuf>,
}

impl LoadedConfig {
    /// The recording to replay; `None` with `[camera]`.
    pub fn recording(&self) -> Option<&Path> {
        match &self.source {
            Source::Replay(replay) => Some(&replay.recording),
            Source::Camera(_) => None,
        }
    }
}

/// Reads, checks and resolves a daemon configuration.
pub fn load_daemon_config(path: &Path) -> Result<LoadedConfig, ConfigError> {
    let config: DaemonConfig = load_toml(path)?;
    let invalid = |message: String| ConfigError::Invalid {
        path: path.to_owned(),
        message,
    };
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let source = match (&config.replay, &config.camera) {
        (Some(replay), None) => {
            let recording = base.join(&replay.recording);
            if !recording.join(crate::recording::MANIFEST_FILE).is_file() {
                return Err(invalid(format!(
                    "replay.recording: {} is not a recording (no session.toml)",
                    recording.display()
                )));
            }
            Source::Replay(ReplayConfig {
                recording,
                ..replay.clone()
            })
        }
        (None, Some(camera)) => {
            if camera.unit_mm != 1.0 && camera.unit_mm != 0.1 {
                return Err(invalid("camera.unit_mm: must be 1.0 or 0.1".into()));
            }
            if camera.stall_ms < 100 || camera.reconnect_max_ms < 250 {
                return Err(invalid(
                    "camera.stall_ms must be ≥ 100 and camera.reconnect_max_ms ≥ 250".into(),
                ));
            }
            if !(1.0..179.0).contains(&camera.hfov_deg) {
                return Err(invalid("camera.hfov_deg: must be between 1 and 179".into()));
            }
            Source::Camera(camera.clone())
        }
        (Some(_), Some(_)) => {
            return Err(invalid("give either [replay] or [camera], not both".into()));
        }
        (None, None) => {
            return Err(invalid(
                "no frame source: add a [replay] section (or [camera])".into(),
            ));
        }
    };
    if config.pipeline.channel_capacity == 0 {
        return Err(invalid(
            "pipeline.channel_capacity: must be at least 1".into(),
        ));
    }
    if config.plc.fifo_depth == 0 || config.plc.fifo_depth > 1000 {
        return Err(invalid("plc.fifo_depth: must be 1…1000".into()));
    }
    if config.plc.bind.parse::<std::net::SocketAddr>().is_err() {
        return Err(invalid(format!(
            "plc.bind: `{}` is not an address:port",
            crate::toml_file::quote_prefix(&config.plc.bind, crate::toml_file::QUOTE_CHARS)
        )));
    }
    if config.plc.max_connections == 0 {
        return Err(invalid("plc.max_connections: must be at least 1".into()));
    }
    if config.tracker.gate_mm.is_nan()
        || config.tracker.gate_mm <= 0.0
        || config.tracker.lost_frames == 0
    {
        return Err(invalid(
            "tracker.gate_mm must be > 0 and tracker.lost_frames ≥ 1".into(),
        ));
    }
    check_service(&config.service).map_err(invalid)?;
    config
        .http
        .as_ref()
        .map(check_http)
        .transpose()
        .map_err(invalid)?;
    let evidence_dir = config
        .evidence
        .as_ref()
        .map(|evidence| check_evidence(evidence, &base))
        .transpose()
        .map_err(invalid)?;
    if let Some(store) = &config.store {
        check_retention(store).map_err(invalid)?;
    }
    let store = config
        .store
        .as_ref()
        .map(|store| check_store_path(&base.join(&store.path)))
        .transpose()
        .map_err(invalid)?;
    let mqtt = config
        .mqtt
        .as_ref()
        .map(|mqtt| mqtt_settings(mqtt, &base, store.is_some()))
        .transpose()
        .map_err(invalid)?;
    let recipe = load_recipe(&base.join(&config.recipe))?;
    let belt = config
        .belt_reference
        .as_ref()
        .map(|p| crate::belt::BeltReference::load(&base.join(p)))
        .transpose()?;
    let recorded = match &source {
        Source::Replay(replay) => crate::recording::Recording::open(&replay.recording)
            .map_err(|err| invalid(format!("replay.recording: {err}")))?
            .intrinsics(),
        Source::Camera(camera) => camera.mode.intrinsics(camera.hfov_deg),
    };
    let intrinsics = match &config.calibration {
        Some(file) => {
            let file = base.join(file);
            crate::calib::file::CalibrationFile::load(&file)?.depth_intrinsics(&file, &recorded)?
        }
        None => recorded,
    };
    let mut config = config;
    if let Some(reference) = &belt {
        config.measure.belt_plane = Some(reference.plane);
    }
    if let Some(master) = config.measure.master_file.clone() {
        let path = base.join(&master);
        let model = crate::calib::master_file::load_for(
            &path,
            config.measure.disparity.as_ref(),
            intrinsics.width,
            intrinsics.height,
        )
        .map_err(|err| invalid(format!("measure.master: {err}")))?;
        config.measure.master = Some(model);
    }
    // The measurer's own checks, here so that their message names this file like the others.
    config
        .measure
        .check(&intrinsics)
        .map_err(|err| invalid(err.to_string()))?;
    Ok(LoadedConfig {
        path: path.to_owned(),
        config,
        recipe,
        source,
        belt,
        intrinsics,
        store,
        mqtt,
        evidence_dir,
    })
}

/// `[store]`'s retention: a positive age, a positive row count.
fn check_retention(store: &StoreConfig) -> Result<(), String> {
    if store
        .keep_days
        .is_some_and(|d| !(d.is_finite() && d > 0.0 && d <= 36_500.0))
    {
        return Err("store.keep_days: must be more than 0 and at most 36500 days".into());
    }
    if store.keep_rows == Some(0) {
        return Err("store.keep_rows: must be at least 1".into());
    }
    Ok(())
}

/// `[evidence]`: not a file, a cap of at least 1 MB; the directory resolved (the daemon
/// creates it).
fn check_evidence(evidence: &EvidenceConfig, base: &Path) -> Result<PathBuf, String> {
    let dir = base.join(&evidence.dir);
    if dir.exists() && !dir.is_dir() {
        return Err(format!(
            "evidence.dir: {} is not a directory",
            dir.display()
        ));
    }
    if evidence.max_mb == 0 {
        return Err("evidence.max_mb: must be at least 1".into());
    }
    Ok(dir)
}

/// `store.path`: a file (or none yet) in a directory that exists.
fn check_store_path(path: &Path) -> Result<PathBuf, String> {
    if path.is_dir() {
        return Err(format!("store.path: {} is a directory", path.display()));
    }
    let directory = match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir,
        _ => Path::new("."),
    };
    if !directory.is_dir() {
        return Err(format!(
            "store.path: the directory {} does not exist (create it, or let systemd's \
             StateDirectory do it)",
            directory.display()
        ));
    }
    Ok(path.to_owned())
}

/// `[http]`: the read-only status page (`/`), `/api/status`, `/api/results` and `/metrics`.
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

/// `[http]`'s ranges.
fn check_http(http: &HttpConfig) -> Result<(), String> {
    if http.bind.parse::<std::net::SocketAddr>().is_err() {
        return Err(format!(
            "http.bind: `{}` is not an address:port",
            crate::toml_file::quote_prefix(&http.bind, crate::toml_file::QUOTE_CHARS)
        ));
    }
    if !(http.shift_hours > 0.0 && http.shift_hours <= 24.0 * 31.0) {
        return Err("http.shift_hours: must be more than 0 and at most 744 (31 days)".into());
    }
    if http.refresh_s > 3600 {
        return Err("http.refresh_s: must be 0…3600".into());
    }
    Ok(())
}

impl LoadedConfig {
    /// The status page's settings; `None` without `[http]`.
    pub fn web_settings(&self) -> Option<crate::plant::web::WebSettings> {
        let http = self.config.http.as_ref()?;
        let master = self.config.measure.master_file.as_ref().map(|file| {
            let base = self.path.parent().unwrap_or(Path::new(""));
            let taught = crate::calib::master_file::MasterFile::load(&base.join(file));
            crate::plant::web::MasterInfo {
                file: file.clone(),
                taught_utc: taught.ok().map(|m| m.taught_utc),
            }
        });
        Some(crate::plant::web::WebSettings {
            bind: http.bind.clone(),
            shift: std::time::Duration::from_secs_f64(http.shift_hours * 3600.0),
            refresh_s: http.refresh_s,
            store: self.store.clone(),
            master,
            word_order: self.config.plc.word_order,
        })
    }
}

/// What `measure`, `gauge-study` and `record` read from a configuration file
/// (`--config FILE`): the `[measure]` section and the top-level `recipe`, `belt_reference`
/// and `calibration` keys. A daemon configuration is such a file (its other sections are
/// checked against their schema and otherwise ignored), and so is a file holding only these.
#[derive(Debug, Clone, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeasureFile {
    /// The measuring pipeline, as the daemon runs it.
    #[serde(default)]
    pub measure: crate::measure::MeasureConfig,
    /// The recipe file, relative to this file.
    #[serde(default)]
    pub recipe: Option<PathBuf>,
    /// A taught belt, relative to this file: its plane replaces the belt search.
    #[serde(default)]
    pub belt_reference: Option<PathBuf>,
    /// A calibration file, relative to this file.
    #[serde(default)]
    pub calibration: Option<PathBuf>,
    /// Piece tracking (the conveyor case of `gauge-study` follows pieces as the daemon does).
    #[serde(default)]
    pub tracker: crate::track::TrackerConfig,
    /// The daemon's other sections: checked against their schema, so that a wrong key in them
    /// is refused as `run` refuses it, and not used for measuring.
    #[serde(default)]
    pub replay: Option<ReplayConfig>,
    /// See `replay`.
    #[serde(default)]
    pub camera: Option<CameraConfig>,
    /// See `replay`.
    #[serde(default)]
    pub pipeline: Option<PipelineConfig>,
    /// See `replay`.
    #[serde(default)]
    pub drift: Option<crate::belt::DriftConfig>,
    /// See `replay`.
    #[serde(default)]
    pub plc: Option<PlcConfig>,
    /// See `replay`.
    #[serde(default)]
    pub log: Option<LogConfig>,
    /// See `replay`.
    #[serde(default)]
    pub service: Option<ServiceConfig>,
    /// See `replay`.
    #[serde(default)]
    pub store: Option<StoreConfig>,
    /// See `replay`.
    #[serde(default)]
    pub mqtt: Option<MqttConfig>,
    /// See `replay`.
    #[serde(default)]
    pub evidence: Option<EvidenceConfig>,
}

/// A [`MeasureFile`] read, with its files loaded and its paths resolved against its directory.
#[derive(Debug, Clone)]
pub struct LoadedMeasureFile {
    /// The file it came from.
    pub path: PathBuf,
    /// `[measure]`, with the taught belt's plane in `belt_plane` when one is configured.
    pub measure: crate::measure::MeasureConfig,
    /// The recipe, read and checked, when the file names one.
    pub recipe: Option<crate::verdict::Recipe>,
    /// The calibration file, resolved (loaded against the recording's image size by the
    /// caller, which alone knows it).
    pub calibration: Option<PathBuf>,
    /// `[tracker]`.
    pub tracker: crate::track::TrackerConfig,
}

impl LoadedMeasureFile {
    /// `[measure]`'s own checks against a camera model, naming this file.
    pub fn check(&self, intrinsics: &crate::frame::Intrinsics) -> Result<(), ConfigError> {
        self.measure
            .check(intrinsics)
            .map_err(|err| ConfigError::Invalid {
                path: self.path.clone(),
                message: err.to_string(),
            })
    }
}

/// Reads the measuring part of a configuration file (a daemon configuration, or one holding
/// only `[measure]` and the keys measuring uses), loading the recipe and taught belt it names;
/// the belt's plane goes into `[measure]` as the daemon puts it there.
pub fn load_measure_config(path: &Path) -> Result<LoadedMeasureFile, ConfigError> {
    let file: MeasureFile = load_toml(path)?;
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let recipe = file
        .recipe
        .as_ref()
        .map(|p| load_recipe(&base.join(p)))
        .transpose()?;
    let mut measure = file.measure;
    if let Some(reference) = &file.belt_reference {
        measure.belt_plane = Some(crate::belt::BeltReference::load(&base.join(reference))?.plane);
    }
    Ok(LoadedMeasureFile {
        path: path.to_owned(),
        measure,
        recipe,
        calibration: file.calibration.as_ref().map(|p| base.join(p)),
        tracker: file.tracker,
    })
}
