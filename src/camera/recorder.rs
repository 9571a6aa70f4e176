//! Recording from a camera: drives a [`Connector`] into a [`RecordingWriter`] until a frame
//! count or a duration is reached, with timestamps counted from the first frame and the
//! manifest's pinhole model taken from the first frame's size and the depth sensor's facts
//! written into its `[extra.sensor]`, so that the recording measures like the live camera.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use super::live::Connector;
use crate::camera::live::CameraError;
use crate::frame::Intrinsics;
use crate::measure::deproject::{DisparityModel, ProjectorSide};
use crate::recording::{
    DepthModel, DeviceInfo, Manifest, PngCompression, RecordingError, RecordingWriter,
    WriterOptions,
};

/// A live camera waits this long for a frame before the recording is given up.
const STALL_LIMIT: Duration = Duration::from_secs(5);
/// One wait for a frame.
const READ_TIMEOUT: Duration = Duration::from_millis(500);

/// What to record and where.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordPlan {
    /// The recording directory to write.
    pub out: PathBuf,
    /// The device model the manifest names.
    pub model: String,
    /// Horizontal field of view for the manifest's pinhole model, degrees.
    pub hfov_deg: f64,
    /// Stop after this many frames.
    pub frames: Option<u64>,
    /// Stop after this many seconds.
    pub seconds: Option<f64>,
    /// Replace an existing recording in `out`.
    pub overwrite: bool,
    /// The depth sensor's facts for the manifest's `[extra.sensor]`.
    pub sensor: SensorFacts,
}

/// What the recording says about the depth sensor that made it: the disparity model
/// `measure` snaps depth with, and where the facts came from.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorFacts {
    /// Baseline, sub-pixel steps and projector side.
    pub model: DisparityModel,
    /// Where they came from (`record` writes `config FILE` or `astra default`).
    pub source: String,
}

impl SensorFacts {
    /// The manifest's `[extra]` table holding them as `[extra.sensor]`, with the keys `synth`
    /// writes and `measure` reads (`baseline_mm`, `subpixel_steps`, `projector_side`) and
    /// `source`.
    pub fn extra(&self) -> toml::Table {
        let mut sensor = toml::Table::new();
        sensor.insert("baseline_mm".into(), self.model.baseline_mm.into());
        sensor.insert(
            "subpixel_steps".into(),
            i64::from(self.model.subpixel_steps).into(),
        );
        let side = match self.model.projector {
            ProjectorSide::Right => "right",
            ProjectorSide::Left => "left",
        };
        sensor.insert("projector_side".into(), side.into());
        sensor.insert("source".into(), self.source.clone().into());
        let mut extra = toml::Table::new();
        extra.insert("sensor".into(), sensor.into());
        extra
    }
}

/// What stops a recording.
#[derive(Debug, thiserror::Error)]
pub enum RecorderError {
    /// The camera could not be opened.
    #[error("{camera}")]
    Connect {
        /// What was opened.
        camera: String,
        /// Why it failed.
        #[source]
        source: CameraError,
    },
    /// Reading a frame failed.
    #[error(transparent)]
    Camera(#[from] CameraError),
    /// Writing the recording failed.
    #[error(transparent)]
    Recording(#[from] RecordingError),
    /// A live camera stopped sending frames.
    #[error("{camera}: no frame for 5 s")]
    Stalled { camera: String },
    /// The camera ended (or the limits were reached) before the first frame.
    #[error("{camera}: no frames arrived")]
    NoFrames { camera: String },
}

/// A finished recording.
#[derive(Debug, Clone, PartialEq)]
pub struct Recorded {
    /// Frames written.
    pub frames: u64,
    /// The recording directory.
    pub dir: PathBuf,
}

fn create_writer(
    plan: &RecordPlan,
    width: u32,
    height: u32,
    unit_mm: f64,
) -> Result<RecordingWriter, RecordingError> {
    let intrinsics = Intrinsics::from_horizontal_fov(width, height, plan.hfov_deg);
    let mut manifest = Manifest::new(
        DeviceInfo {
            model: plan.model.clone(),
            serial: String::new(),
            created: jiff::Timestamp::now()
                .strftime("%Y-%m-%dT%H:%M:%SZ")
                .to_string()
                .parse()
                .ok(),
        },
        DepthModel::from_intrinsics(&intrinsics, unit_mm),
    );
    manifest.extra = plan.sensor.extra();
    RecordingWriter::create(
        &plan.out,
        &manifest,
        &[],
        WriterOptions {
            overwrite: plan.overwrite,
            compression: PngCompression::Balanced,
        },
    )
}

/// Records from `connector` as `plan` says. A file camera ends at its first read timeout; a
/// live one that sends nothing for 5 s is an error.
pub fn record(connector: &mut dyn Connector, plan: &RecordPlan) -> Result<Recorded, RecorderError> {
    let finite = connector.finite();
    let mut reader = connector
        .connect()
        .map_err(|source| RecorderError::Connect {
            camera: connector.describe(),
            source,
        })?;
    let limit = plan.frames.unwrap_or(u64::MAX);
    let deadline = plan
        .seconds
        .map(|s| Instant::now() + Duration::from_secs_f64(s.max(0.0)));
    let mut writer: Option<RecordingWriter> = None;
    let mut first_timestamp = None;
    let mut stalled_since: Option<Instant> = None;
    while writer.as_ref().map_or(0, RecordingWriter::frame_count) < limit
        && deadline.is_none_or(|d| Instant::now() < d)
    {
        let Some(captured) = reader.read(READ_TIMEOUT)? else {
            if finite {
                break; // the end of an .oni file is a timeout
            }
            let since = *stalled_since.get_or_insert_with(Instant::now);
            if since.elapsed() > STALL_LIMIT {
                return Err(RecorderError::Stalled {
                    camera: connector.describe(),
                });
            }
            continue;
        };
        stalled_since = None;
        let t0 = *first_timestamp.get_or_insert(captured.depth.timestamp_us());
        let (index, timestamp_us) = (captured.depth.index(), captured.depth.timestamp_us());
        let depth = captured
            .depth
            .with_time(index, timestamp_us.saturating_sub(t0));
        let w = match writer.as_mut() {
            Some(w) => w,
            None => writer.insert(create_writer(
                plan,
                depth.width(),
                depth.height(),
                depth.unit_mm(),
            )?),
        };
        w.write_frame(&depth, None, &[])?;
    }
    let Some(writer) = writer else {
        return Err(RecorderError::NoFrames {
            camera: connector.describe(),
        });
    };
    let frames = writer.frame_count();
    let dir = writer.finish()?;
    Ok(Recorded { frames, dir })
}
