//! `treadgauge check-config`: loads a configuration with everything it names (recipe,
//! recording or camera library) and says what it would run, without running.

use std::path::{Path, PathBuf};

use crate::config::{DaemonConfig, Source};

/// Options of `treadgauge check-config`.
#[derive(Debug, Clone, clap::Args)]
pub struct CheckConfigArgs {
    /// The configuration file (or give it with --config).
    #[arg(value_name = "FILE")]
    pub file: Option<PathBuf>,
    /// The configuration file, as `run` and `teach-belt` take it.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
}

impl CheckConfigArgs {
    /// The one configuration file given, positionally or with `--config`.
    fn path(&self) -> anyhow::Result<&Path> {
        match (&self.file, &self.config) {
            (Some(path), None) | (None, Some(path)) => Ok(path),
            (Some(_), Some(_)) => {
                anyhow::bail!("give the configuration file once: either FILE or --config FILE")
            }
            (None, None) => anyhow::bail!("no configuration file: give FILE or --config FILE"),
        }
    }
}

/// Checks the configuration and prints one line about it.
pub fn run(args: &CheckConfigArgs) -> anyhow::Result<()> {
    let path = args.path()?;
    let config = DaemonConfig::load(path)?;
    let source = match &config.source {
        Source::Replay(replay) => format!("replay {}", replay.recording.display()),
        Source::Camera(camera) => {
            let openni = crate::camera::openni::OpenNi::load(&camera.library, camera.abi)?;
            format!(
                "camera `{}` via {} ({} devices connected)",
                camera.uri,
                openni.library(),
                openni.devices()?.len()
            )
        }
    };
    let store = config.store.as_ref().map_or_else(
        || "no store: results in memory only".to_owned(),
        |store| format!("store {}", store.path.display()),
    );
    let store = match &config.mqtt {
        Some(mqtt) => format!("{store}, MQTT {} as {}", mqtt.broker, mqtt.result_topic()),
        None => store,
    };
    println!(
        "{}: ok ({source}, recipe {} \"{}\", Modbus on {}, {store})",
        path.display(),
        config.recipe.id,
        config.recipe.name,
        config.plc.bind
    );
    Ok(())
}
