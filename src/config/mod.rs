//! The configuration file (`treadgauge run --config FILE`, and `--config` of `measure`,
//! `gauge-study`, `teach-master`, `teach-belt`, `check-config`, `record`): its schema, section
//! by section, and the resolution of each section into what the daemon and the commands use.
//! The composition root: nothing below the daemon and the command line imports it.
//!
//! One file per section, each with the section as written (a serde type: its keys, their
//! defaults, nothing else) and its resolver (checks, paths resolved, files loaded), which
//! returns the section resolved: [`source`] (`[replay]`, `[camera]`), [`measure`] (`[measure]`
//! with `belt_reference` and `calibration`), [`recipe`], [`plc`], [`pipeline`], [`service`],
//! [`tracker`], [`store`], [`evidence`], [`http`], [`mqtt`], [`opcua`], [`log`]. A section that holds no
//! path and nothing to load (`[plc]`, `[pipeline]`, `[service]`, `[tracker]`, `[drift]`,
//! `[log]`) is its own resolved type once checked. This file reads the file
//! ([`WrittenConfig::read`], strict TOML with file, line and column in errors) and resolves it
//! section by section into the daemon's [`DaemonConfig`]; `measure` and the other commands
//! resolve the sections they need through the same resolvers ([`WrittenConfig::measuring`]).
//! Every error is one line naming the file and the key (or the file a key names).
//!
//! Paths: every relative path in a configuration file (`recipe`, `belt_reference`,
//! `calibration`, `replay.recording`, `measure.master`, `store.path`, `evidence.dir`, the
//! `[mqtt]` files, `camera.color_device`, a `camera.library` with a folder) is resolved
//! against the folder of the file itself, never against the current directory: the file and
//! what it names can be moved together, and `run --config config/demo.toml` works from any
//! directory. Paths given on the command line are relative to the current directory.
//! `camera.library` as a bare file name is the dynamic loader's to find, and `camera.uri` is
//! OpenNI2's, passed on as written.

pub mod belt;
pub mod evidence;
pub mod http;
pub mod log;
pub mod measure;
pub mod mqtt;
pub mod opcua;
pub mod origin;
pub mod pipeline;
pub mod plc;
pub mod recipe;
pub mod service;
pub mod source;
pub mod store;
pub mod tracker;

use std::path::{Path, PathBuf};

pub use crate::toml_file::{ConfigError, InputKind, ReadError, load_toml};
pub use evidence::{EvidenceConfig, EvidenceSettings};
pub use http::HttpConfig;
pub use log::{LogConfig, LogFormat};
pub use measure::{
    MasterChoice, MasterInUse, MeasureKeys, MeasureOverrides, MeasureSection, Measuring,
};
pub use mqtt::MqttConfig;
pub use opcua::OpcUaConfig;
pub use origin::Origin;
pub use pipeline::PipelineConfig;
pub use plc::PlcConfig;
pub use recipe::load_recipe;
pub use service::ServiceConfig;
pub use source::{Camera, CameraConfig, Replay, ReplayConfig, Source};
pub use store::{StoreConfig, StoreSettings, default_keep_days, default_store_path};

use crate::belt::DriftConfig;
use crate::frame::Intrinsics;
use crate::track::TrackerConfig;
use crate::verdict::Recipe;

/// A configuration file as written: every section's keys, as parsed.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConfigFile {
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
    pub measure: MeasureSection,
    /// The recipe file, relative to this file (the daemon needs one).
    #[serde(default)]
    pub recipe: Option<PathBuf>,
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
    pub drift: DriftConfig,
    /// Piece tracking.
    #[serde(default)]
    pub tracker: TrackerConfig,
    /// Where the belt's travel comes from, for pieces longer than the view.
    #[serde(default)]
    pub belt: belt::BeltSection,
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
    /// The OPC UA server beside Modbus; off without this section.
    #[serde(default)]
    pub opcua: Option<OpcUaConfig>,
}

/// A configuration file read: its keys, and where it is (for its errors and its paths).
#[derive(Debug, Clone)]
pub struct WrittenConfig {
    /// The file's place.
    pub origin: Origin,
    /// Its keys, as written.
    pub keys: ConfigFile,
}

impl WrittenConfig {
    /// Reads and parses a configuration file; every section is checked against its schema
    /// (an unknown key is an error naming file, line and column), none is resolved yet.
    pub fn read(path: &Path) -> Result<Self, ConfigError> {
        Ok(Self {
            origin: Origin::of(path),
            keys: crate::toml_file::load_toml_as(path, InputKind::Config)?,
        })
    }

    /// The measuring keys (`[measure]`, `belt_reference`, `calibration`) and this file.
    pub fn measure_keys(&self) -> MeasureKeys<'_> {
        MeasureKeys {
            measure: &self.keys.measure,
            belt_reference: self.keys.belt_reference.as_deref(),
            calibration: self.keys.calibration.as_deref(),
            origin: &self.origin,
        }
    }

    /// What measuring needs, resolved for a source delivering `camera_model`, the command
    /// line's `overrides` over the file: as the daemon measures when they are the defaults.
    pub fn measuring(
        &self,
        camera_model: Intrinsics,
        overrides: &MeasureOverrides,
    ) -> Result<Measuring, ConfigError> {
        measure::resolve_measure(Some(self.measure_keys()), camera_model, overrides)
    }

    /// The recipe the file names, read and checked; `None` when it names none.
    pub fn recipe(&self) -> Result<Option<Recipe>, ConfigError> {
        self.keys
            .recipe
            .as_deref()
            .map(|path| recipe::resolve_recipe(Some(path), &self.origin))
            .transpose()
    }

    /// `[tracker]`, checked.
    pub fn tracker(&self) -> Result<TrackerConfig, ConfigError> {
        tracker::check_tracker(&self.keys.tracker, &self.origin)
    }
}

/// The daemon's configuration, every section resolved: what `run` starts with and what
/// `check-config` checks.
#[derive(Debug, Clone)]
pub struct DaemonConfig {
    /// The file it came from.
    pub path: PathBuf,
    /// Where frames come from.
    pub source: Source,
    /// `[pipeline]`.
    pub pipeline: PipelineConfig,
    /// What measuring needs: settings, camera model, taught belt, calibration, master.
    pub measure: Measuring,
    /// The recipe, read and checked.
    pub recipe: Recipe,
    /// `[drift]`.
    pub drift: DriftConfig,
    /// `[tracker]`.
    pub tracker: TrackerConfig,
    /// `[plc]`.
    pub plc: PlcConfig,
    /// `[log]`.
    pub log: LogConfig,
    /// `[service]`.
    pub service: ServiceConfig,
    /// The result store; `None` without a `[store]` section.
    pub store: Option<StoreSettings>,
    /// The status page's settings; `None` without an `[http]` section.
    pub web: Option<crate::plant::web::WebSettings>,
    /// The evidence of failed pieces; `None` without an `[evidence]` section.
    pub evidence: Option<EvidenceSettings>,
    /// The MQTT link's settings; `None` without an `[mqtt]` section.
    pub mqtt: Option<crate::plant::mqtt::MqttSettings>,
    /// The OPC UA server's settings; `None` without an `[opcua]` section.
    pub opcua: Option<crate::opcua::OpcUaSettings>,
}

impl DaemonConfig {
    /// Reads a configuration file and resolves every section, as `run` needs it.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        Self::resolve(&WrittenConfig::read(path)?)
    }

    /// Resolves every section of a configuration file read.
    pub fn resolve(written: &WrittenConfig) -> Result<Self, ConfigError> {
        let (keys, origin) = (&written.keys, &written.origin);
        let source = source::resolve_source(keys.replay.as_ref(), keys.camera.as_ref(), origin)?;
        let pipeline = pipeline::check_pipeline(&keys.pipeline, origin)?;
        let plc = plc::check_plc(&keys.plc, origin)?;
        let log = log::check_log(&keys.log, origin)?;
        let tracker = written.tracker()?;
        let service = service::check_service(&keys.service, origin)?;
        let evidence = keys
            .evidence
            .as_ref()
            .map(|evidence| evidence::resolve_evidence(evidence, origin))
            .transpose()?;
        let store = keys
            .store
            .as_ref()
            .map(|store| store::resolve_store(store, origin))
            .transpose()?;
        let mqtt = keys
            .mqtt
            .as_ref()
            .map(|mqtt| mqtt::resolve_mqtt(mqtt, store.is_some(), origin))
            .transpose()?;
        let recipe = recipe::resolve_recipe(keys.recipe.as_deref(), origin)?;
        let measure =
            written.measuring(source.camera_model(origin)?, &MeasureOverrides::default())?;
        let web =
            keys.http
                .as_ref()
                .map(|http| {
                    let facts = http::PageFacts {
                        store: store.as_ref().map(|store| store.path.clone()),
                        master: measure.master.as_ref().map(|master| {
                            crate::plant::web::MasterInfo {
                                file: master.written.display().to_string(),
                                taught_utc: Some(master.taught_utc.clone()),
                            }
                        }),
                    };
                    http::resolve_http(http, facts, origin)
                })
                .transpose()?;
        if let Some(web) = &web {
            http::check_distinct_binds(&plc.bind, &web.bind, origin)?;
        }
        let opcua = keys
            .opcua
            .as_ref()
            .map(|opcua| {
                let others = opcua::OtherBinds {
                    plc: &plc.bind,
                    http: web.as_ref().map(|web| web.bind.as_str()),
                };
                let store = store.as_ref().map(|store| store.path.as_path());
                opcua::resolve_opcua(opcua, others, store, origin)
            })
            .transpose()?;
        Ok(Self {
            path: origin.file().to_owned(),
            source,
            pipeline,
            measure,
            recipe,
            drift: keys.drift,
            tracker,
            plc,
            log,
            service,
            store,
            web,
            evidence,
            mqtt,
            opcua,
        })
    }
}
