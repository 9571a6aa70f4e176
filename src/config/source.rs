//! `[replay]` and `[camera]`: where frames come from (exactly one of them), as written and
//! resolved, and the camera model the source delivers before any calibration.

use std::path::{Path, PathBuf};
use std::time::Duration;

use super::origin::Origin;
use crate::camera::replay::Pace;
use crate::frame::Intrinsics;
use crate::toml_file::{ConfigError, shown};

/// `[replay]` as written.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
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

fn default_true() -> bool {
    true
}

/// `[camera]` as written: the live OpenNI2 camera.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// The OpenNI2 library: Debian's `libOpenNI2.so.0` by default; for an Astra Pro, the
    /// `libOpenNI2.so` of Orbbec's OpenNI2 SDK. A bare file name is looked up by the dynamic
    /// loader; a path with a folder is relative to the configuration file.
    #[serde(default = "crate::camera::live::default_library")]
    pub library: PathBuf,
    /// The library's struct layout: `debian` or `orbbec`.
    #[serde(default)]
    pub abi: crate::camera::openni::Abi,
    /// Device URI (see `treadgauge devices`); empty for the first device, `Dummy` for
    /// OpenNI2's synthetic device, or an `.oni` file (OpenNI2's URI, passed on as written).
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
#[derive(Debug, Clone, PartialEq)]
pub enum Source {
    /// A recording.
    Replay(Replay),
    /// The live camera.
    Camera(Camera),
}

/// `[replay]` resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct Replay {
    /// The recording directory (it holds a `session.toml`).
    pub recording: PathBuf,
    /// How fast to replay.
    pub pace: Pace,
    /// Start again at the end.
    pub repeat: bool,
}

/// `[camera]` resolved: its values checked, its paths resolved, its times as durations.
#[derive(Debug, Clone, PartialEq)]
pub struct Camera {
    /// The OpenNI2 library: a loader name, or a path.
    pub library: PathBuf,
    /// The library's struct layout.
    pub abi: crate::camera::openni::Abi,
    /// The device URI (empty: the first device).
    pub uri: String,
    /// The depth mode to set.
    pub mode: crate::camera::Mode,
    /// Frames per second to set.
    pub fps: u32,
    /// Millimetres per depth count to set.
    pub unit_mm: f64,
    /// Keep the device's own mode instead.
    pub device_mode: bool,
    /// The pinhole model's horizontal field of view without a calibration, degrees.
    pub hfov_deg: f64,
    /// Depth-to-colour registration.
    pub registration: bool,
    /// No frame for this long is a stall.
    pub stall_after: Duration,
    /// Longest wait between attempts to reopen the camera.
    pub reconnect_max: Duration,
    /// For an `.oni` file: start again at its end.
    pub file_loop: bool,
    /// The UVC colour camera's device node.
    pub color_device: Option<PathBuf>,
    /// Largest time between a depth frame and its colour frame.
    pub color_window: Duration,
}

impl Source {
    /// The recording to replay; `None` for the camera.
    pub fn recording(&self) -> Option<&Path> {
        match self {
            Source::Replay(replay) => Some(&replay.recording),
            Source::Camera(_) => None,
        }
    }

    /// The camera model the source delivers, before any calibration: the recording's, or the
    /// pinhole model of the camera's mode and field of view.
    pub fn camera_model(&self, origin: &Origin) -> Result<Intrinsics, ConfigError> {
        match self {
            Source::Replay(replay) => Ok(crate::recording::Recording::open(&replay.recording)
                .map_err(|err| origin.invalid(format!("replay.recording: {err}")))?
                .intrinsics()),
            Source::Camera(camera) => Ok(camera.mode.intrinsics(camera.hfov_deg)),
        }
    }
}

/// `[replay]` or `[camera]` resolved: exactly one given, its values checked.
pub fn resolve_source(
    replay: Option<&ReplayConfig>,
    camera: Option<&CameraConfig>,
    origin: &Origin,
) -> Result<Source, ConfigError> {
    match (replay, camera) {
        (Some(replay), None) => resolve_replay(replay, origin).map(Source::Replay),
        (None, Some(camera)) => resolve_camera(camera, origin).map(Source::Camera),
        (Some(_), Some(_)) => Err(origin.invalid("give either [replay] or [camera], not both")),
        (None, None) => {
            Err(origin.invalid("no frame source: add a [replay] section (or [camera])"))
        }
    }
}

fn resolve_replay(replay: &ReplayConfig, origin: &Origin) -> Result<Replay, ConfigError> {
    let recording = origin.path("replay.recording", &replay.recording)?;
    if !recording.join(crate::recording::MANIFEST_FILE).is_file() {
        return Err(origin.invalid(format!(
            "replay.recording: {} is not a recording (no session.toml)",
            shown(&recording)
        )));
    }
    Ok(Replay {
        recording,
        pace: replay.pace,
        repeat: replay.repeat,
    })
}

fn resolve_camera(camera: &CameraConfig, origin: &Origin) -> Result<Camera, ConfigError> {
    if camera.unit_mm != 1.0 && camera.unit_mm != 0.1 {
        return Err(origin.invalid("camera.unit_mm: must be 1.0 or 0.1"));
    }
    if camera.stall_ms < 100 || camera.reconnect_max_ms < 250 {
        return Err(
            origin.invalid("camera.stall_ms must be ≥ 100 and camera.reconnect_max_ms ≥ 250")
        );
    }
    if !(1.0..179.0).contains(&camera.hfov_deg) {
        return Err(origin.invalid("camera.hfov_deg: must be between 1 and 179"));
    }
    let library = library_path(&camera.library, origin)?;
    origin.text(
        "camera.uri",
        &camera.uri,
        Some(super::origin::MAX_PATH_BYTES),
    )?;
    let color_device = camera
        .color_device
        .as_deref()
        .map(|device| origin.path("camera.color_device", device))
        .transpose()?;
    Ok(Camera {
        library,
        abi: camera.abi,
        uri: camera.uri.clone(),
        mode: camera.mode,
        fps: camera.fps,
        unit_mm: camera.unit_mm,
        device_mode: camera.device_mode,
        hfov_deg: camera.hfov_deg,
        registration: camera.registration,
        stall_after: Duration::from_millis(camera.stall_ms),
        reconnect_max: Duration::from_millis(camera.reconnect_max_ms),
        file_loop: camera.file_loop,
        color_device,
        color_window: Duration::from_millis(camera.color_window_ms),
    })
}

/// `camera.library`: a bare file name stays a name for the dynamic loader to look up (as
/// `libOpenNI2.so.0` is); a path with a folder is a file, relative to the configuration file,
/// and when it exists it must be a regular file (the loader would block on a FIFO). A missing
/// library is the loader's to say, with its hint on what to install.
fn library_path(written: &Path, origin: &Origin) -> Result<PathBuf, ConfigError> {
    let path = origin.path("camera.library", written)?;
    let bare_name = written
        .parent()
        .is_none_or(|folder| folder.as_os_str().is_empty());
    if bare_name {
        return Ok(written.to_owned());
    }
    match std::fs::metadata(&path) {
        Ok(metadata) if !metadata.is_file() => Err(origin.invalid(format!(
            "camera.library: {} is not a regular file",
            shown(&path)
        ))),
        _ => Ok(path),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_library_name_stays_for_the_loader_and_a_library_path_follows_the_file() {
        let origin = Origin::of(Path::new("/etc/treadgauge/treadgauge.toml"));
        let resolved = |written: &str| library_path(Path::new(written), &origin).expect("a path");
        assert_eq!(resolved("libOpenNI2.so.0"), Path::new("libOpenNI2.so.0"));
        assert_eq!(
            resolved("orbbec/libOpenNI2.so"),
            Path::new("/etc/treadgauge/orbbec/libOpenNI2.so")
        );
        assert_eq!(
            resolved("/opt/orbbec/libOpenNI2.so"),
            Path::new("/opt/orbbec/libOpenNI2.so")
        );
    }
}
