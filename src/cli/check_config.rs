//! `treadgauge check-config`: loads a configuration with everything it names (recipe,
//! recording or camera library) and says what it would run, without running.

use std::path::PathBuf;

use crate::config::Source;

/// Options of `treadgauge check-config`.
#[derive(Debug, Clone, clap::Args)]
pub struct CheckConfigArgs {
    /// The configuration file.
    pub config: PathBuf,
}

/// Checks the configuration and prints one line about it.
pub fn run(args: &CheckConfigArgs) -> anyhow::Result<()> {
    let loaded = crate::config::load_daemon_config(&args.config)?;
    crate::measure::Measurer::new(&loaded.intrinsics, loaded.config.measure.clone())?;
    let source = match &loaded.source {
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
    println!(
        "{}: ok ({source}, recipe {} \"{}\", Modbus on {})",
        args.config.display(),
        loaded.recipe.id,
        loaded.recipe.name,
        loaded.config.plc.bind
    );
    Ok(())
}
