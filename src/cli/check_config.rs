//! `treadgauge check-config`: loads a configuration with everything it names (recipe,
//! recording or camera library) and says what it would run, without running. A recipe file
//! given on its own (top-level measurand tables such as `[length]`, no `recipe` key) is
//! checked as a recipe, so `check-config /etc/treadgauge/recipe.toml` does not report the
//! daemon's missing keys.

use std::path::{Path, PathBuf};

use crate::config::{DaemonConfig, Source, load_recipe};
use crate::measurand::Measurand;
use crate::toml_file::{InputKind, load_toml_as};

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

/// Whether the TOML table `file` is a recipe rather than a daemon configuration: it has a
/// measurand's table at the top and no `recipe` key (no daemon configuration has either the
/// one or lacks the other).
fn is_recipe(file: &toml::Table) -> bool {
    !file.contains_key("recipe") && Measurand::ALL.iter().any(|m| file.contains_key(m.name()))
}

/// Checks a recipe file and prints one line about it.
fn check_recipe(path: &Path) -> anyhow::Result<()> {
    let recipe = load_recipe(path)?;
    let specs: Vec<String> = Measurand::ALL
        .iter()
        .map(|&m| {
            let spec = &recipe.specs[m];
            match (spec.lower_mm, spec.upper_mm) {
                (None, None) => format!("{} {} mm grade {}", m.name(), spec.nominal_mm, spec.grade),
                (lower, upper) => format!(
                    "{} {} mm {:+} / {:+} mm",
                    m.name(),
                    spec.nominal_mm,
                    lower.unwrap_or(f64::NEG_INFINITY),
                    upper.unwrap_or(f64::INFINITY)
                ),
            }
        })
        .collect();
    println!(
        "{}: ok (recipe {} \"{}\": {})",
        path.display(),
        recipe.id,
        recipe.name,
        specs.join(", ")
    );
    Ok(())
}

/// Checks the configuration (or the recipe) and prints one line about it.
pub fn run(args: &CheckConfigArgs) -> anyhow::Result<()> {
    let path = args.path()?;
    // A file that does not parse as TOML is left to the daemon's loader, which names it.
    if load_toml_as::<toml::Table>(path, InputKind::Config).is_ok_and(|file| is_recipe(&file)) {
        return check_recipe(path);
    }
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
