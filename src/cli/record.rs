//! `treadgauge record`: frames from an OpenNI2 device, `Dummy` or an `.oni` file into the
//! recording format, with the depth sensor's facts (from the daemon configuration or the
//! Astra's defaults) in its `[extra.sensor]`; the recording itself is
//! [`crate::camera::recorder`].

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};

use crate::calib::fov::{ASTRA_BASELINE_MM, ASTRA_SUBPIXEL};
use crate::camera::live::{Connector, OpenNiConnector};
use crate::camera::openni::{OpenNi, VideoMode};
use crate::camera::recorder::{RecordPlan, SensorFacts, record};
use crate::cli::devices::LibraryArgs;
use crate::measure::deproject::{DisparityModel, ProjectorSide};

/// Options of `treadgauge record`.
#[derive(Debug, Clone, clap::Args)]
pub struct RecordOptions {
    /// The library.
    #[command(flatten)]
    pub library: LibraryArgs,
    /// Device URI: a listed device, `Dummy`, or an `.oni` file (played through OpenNI2's file
    /// driver); empty for any device.
    #[arg(long, default_value = "")]
    pub device: String,
    /// Stop after this many frames.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..), required_unless_present = "seconds")]
    pub frames: Option<u64>,
    /// Stop after this many seconds.
    #[arg(long, value_parser = crate::cli::values::positive_rate)]
    pub seconds: Option<f64>,
    /// Depth mode `WIDTHxHEIGHT` (the device's modes are listed by `devices`); default: the
    /// device's current mode.
    #[arg(long)]
    pub mode: Option<String>,
    /// Frame rate of the mode.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..), default_value_t = 30)]
    pub fps: u32,
    /// Depth unit: 1 mm or 0.1 mm counts.
    #[arg(long, default_value_t = 1.0)]
    pub unit_mm: f64,
    /// Horizontal field of view for the manifest's pinhole model, degrees (Astra: 58.4); a
    /// calibration file replaces it at measuring time.
    #[arg(long, value_parser = crate::cli::values::field_of_view_deg, default_value_t = crate::camera::ASTRA_HFOV_DEG)]
    pub hfov_deg: f64,
    /// The daemon configuration of this camera: its `[measure.disparity]` (baseline,
    /// sub-pixel steps, projector side) is written into the recording's `[extra.sensor]`, so
    /// that `measure` snaps depth as the daemon does [default: the Orbbec Astra's facts, 75 mm,
    /// 1/8 px, projector right; `[extra.sensor] source` says which was used].
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Replace an existing recording in OUT.
    #[arg(long)]
    pub force: bool,
    /// The recording directory to write.
    pub out: PathBuf,
}

fn parse_mode(text: &str, fps: u32, unit_mm: f64) -> anyhow::Result<VideoMode> {
    let (w, h) = text
        .split_once(['x', 'X'])
        .and_then(|(w, h)| Some((w.parse().ok()?, h.parse().ok()?)))
        .with_context(|| format!("--mode `{text}` is not WIDTHxHEIGHT"))?;
    Ok(VideoMode {
        width: w,
        height: h,
        fps,
        unit_mm,
    })
}

/// The Orbbec Astra's documented facts, `record`'s default: 75 mm baseline, 1/8-pixel
/// disparity steps, projector to the right of the IR camera.
pub fn astra_default_facts() -> SensorFacts {
    SensorFacts {
        model: DisparityModel {
            baseline_mm: ASTRA_BASELINE_MM,
            subpixel_steps: ASTRA_SUBPIXEL,
            projector: ProjectorSide::Right,
        },
        source: "astra default".to_owned(),
    }
}

/// The sensor facts `record` writes: the `[measure.disparity]` of `config` when it has one,
/// else the Astra's defaults (with a note on standard error when `config` lacks them).
pub fn sensor_facts(config: Option<&Path>) -> Result<SensorFacts, crate::config::ConfigError> {
    let Some(path) = config else {
        return Ok(astra_default_facts());
    };
    match crate::config::WrittenConfig::read(path)?
        .keys
        .measure
        .disparity
    {
        Some(model) => Ok(SensorFacts {
            model,
            source: format!("config {}", path.display()),
        }),
        None => {
            eprintln!(
                "treadgauge: {} has no [measure.disparity]; recording the Astra's defaults",
                path.display()
            );
            Ok(astra_default_facts())
        }
    }
}

/// Records frames from a device into a recording and prints what was written.
pub fn run(options: &RecordOptions) -> anyhow::Result<()> {
    if options.unit_mm != 1.0 && options.unit_mm != 0.1 {
        bail!("--unit-mm must be 1 or 0.1");
    }
    let mode = options
        .mode
        .as_deref()
        .map(|m| parse_mode(m, options.fps, options.unit_mm))
        .transpose()?;
    let sensor = sensor_facts(options.config.as_deref())?;
    let openni = OpenNi::load(&options.library.library, options.library.abi.into())?;
    let mut connector = OpenNiConnector {
        openni,
        uri: options.device.clone(),
        mode,
        registration: true,
        mirror: false,
        file_repeat: false,
        color: None,
    };
    let plan = RecordPlan {
        out: options.out.clone(),
        model: if options.device.is_empty() {
            "OpenNI2 device".to_owned()
        } else {
            format!("OpenNI2 {}", options.device)
        },
        hfov_deg: options.hfov_deg,
        frames: options.frames,
        seconds: options.seconds,
        overwrite: options.force,
        sensor,
    };
    let recorded = record(&mut connector, &plan)?;
    println!(
        "wrote {} frames from {} to {}",
        recorded.frames,
        connector.describe(),
        recorded.dir.display()
    );
    Ok(())
}
