//! The live backend: a camera behind a [`Connector`], as a [`FrameSource`]. It publishes the
//! camera's [`super::SourceState`]; on a read error, or when no frame has come for
//! the stall time, it closes the camera, waits with capped exponential backoff, reopens it and
//! carries on, without the daemon restarting. Frame numbers and timestamps keep increasing
//! across reconnections, as the tracker needs; the device's own values are kept in the log.

use std::path::PathBuf;
use std::time::{Duration, Instant};
use tokio_util::sync::CancellationToken;

use super::openni::{DepthStream, Device, OpenNi, OpenNiError, VideoMode};
use super::replay::sleep_unless;
use super::uvc::{UvcColor, host_us};
use super::{FrameSource, LossReason, Next, SourceState, SourceStatus};
use crate::frame::{ColorFrame, DepthFrame};

/// Why a camera could not be opened or read.
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    /// From OpenNI2.
    #[error(transparent)]
    OpenNi(#[from] OpenNiError),
    /// The camera went away (or a test's camera did).
    #[error("camera lost: {0}")]
    Lost(String),
}

/// A frame as a camera delivers it, with the device's own number and timestamp.
#[derive(Debug)]
pub struct Captured {
    /// The depth image; `index` and `timestamp_us` are the device's.
    pub depth: DepthFrame,
    /// The colour frame paired with it, if any.
    pub color: Option<ColorFrame>,
}

/// An open camera.
pub trait DepthReader {
    /// Waits up to `timeout` for the next frame; `Ok(None)` when none came in that time.
    fn read(&mut self, timeout: Duration) -> Result<Option<Captured>, CameraError>;
}

/// Opens a camera; called again after every loss.
pub trait Connector {
    /// Opens the camera and starts its streams.
    fn connect(&mut self) -> Result<Box<dyn DepthReader>, CameraError>;
    /// What it opens, for logs.
    fn describe(&self) -> String;
    /// True when the camera is a file that ends (a read timeout after frames is then its end,
    /// not a stall).
    fn finite(&self) -> bool {
        false
    }
}

/// Timing of the live backend.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiveSettings {
    /// One wait for a frame (the source checks for shutdown between waits).
    pub read_timeout: Duration,
    /// No frame for this long counts as a stalled camera: close and reopen it.
    pub stall_after: Duration,
    /// First wait before reopening.
    pub backoff_min: Duration,
    /// Longest wait before reopening.
    pub backoff_max: Duration,
}

impl Default for LiveSettings {
    fn default() -> Self {
        Self {
            read_timeout: Duration::from_millis(200),
            stall_after: Duration::from_secs(2),
            backoff_min: Duration::from_millis(250),
            backoff_max: Duration::from_secs(5),
        }
    }
}

/// A live camera as a frame source.
pub struct LiveSource {
    /// Opens the camera.
    connector: Box<dyn Connector>,
    /// The open camera, if any.
    reader: Option<Box<dyn DepthReader>>,
    /// Timing.
    settings: LiveSettings,
    status: SourceStatus,
    /// When to try opening next.
    retry_at: Instant,
    /// The wait after the next failure.
    backoff: Duration,
    /// When the camera was opened or last gave a frame, for stall detection.
    last_frame: Instant,
    /// Frames given out; the next frame's number.
    sequence: u64,
    /// Added to the device's timestamps so that they continue across reconnections.
    time_offset: Option<i128>,
    /// The last timestamp given out, µs.
    last_timestamp_us: u64,
    /// How many times the camera was reopened after a loss.
    pub reconnects: u64,
}

impl LiveSource {
    /// A source that opens its camera on the first call.
    pub fn new(connector: Box<dyn Connector>, settings: LiveSettings) -> Self {
        let now = Instant::now();
        Self {
            connector,
            reader: None,
            settings,
            status: SourceStatus {
                state: SourceState::Starting,
            },
            retry_at: now,
            backoff: settings.backoff_min,
            last_frame: now,
            sequence: 0,
            time_offset: None,
            last_timestamp_us: 0,
            reconnects: 0,
        }
    }

    fn lose(&mut self, reason: LossReason, why: &str) {
        self.reader = None;
        self.status = SourceStatus {
            state: SourceState::Lost { reason },
        };
        self.retry_at = Instant::now() + self.backoff;
        tracing::warn!(camera = %self.connector.describe(), reason = why, retry_in_ms = self.backoff.as_millis() as u64, "camera lost; reopening");
        self.backoff = (self.backoff * 2).min(self.settings.backoff_max);
        self.time_offset = None;
    }

    /// With no camera open: waits out the backoff, or tries to open it.
    fn reopen(&mut self, stop: &CancellationToken) -> Next {
        let now = Instant::now();
        if now < self.retry_at {
            sleep_unless(stop, (self.retry_at - now).min(self.settings.read_timeout));
            return Next::Idle;
        }
        match self.connector.connect() {
            Ok(reader) => {
                tracing::info!(camera = %self.connector.describe(), "camera open");
                if self.sequence > 0 {
                    self.reconnects += 1;
                }
                self.reader = Some(reader);
                self.last_frame = Instant::now();
            }
            Err(err) => {
                let why = err.to_string();
                self.lose(LossReason::Failed, &why);
            }
        }
        Next::Idle
    }

    /// A frame came: renumbered and restamped so both keep increasing across reconnections.
    fn deliver(&mut self, mut captured: Captured) -> Next {
        let device = (captured.depth.index(), captured.depth.timestamp_us());
        let offset = *self.time_offset.get_or_insert_with(|| {
            // Continue one nominal frame after the last timestamp given out.
            i128::from(self.last_timestamp_us) + 33_333 - i128::from(device.1)
        });
        let timestamp = (i128::from(device.1) + offset).max(0) as u64;
        captured.depth = captured
            .depth
            .with_time(self.sequence, timestamp.max(self.last_timestamp_us + 1));
        self.sequence += 1;
        self.last_timestamp_us = captured.depth.timestamp_us();
        self.last_frame = Instant::now();
        self.backoff = self.settings.backoff_min;
        self.status = SourceStatus {
            state: SourceState::Streaming,
        };
        tracing::trace!(
            device_index = device.0,
            device_timestamp_us = device.1,
            "frame"
        );
        Next::Frame(Box::new(captured.depth), captured.color.map(Box::new))
    }

    /// A wait brought no frame: the end of a file, a stall, or a gap too short to matter.
    fn no_frame(&mut self) -> Next {
        if self.connector.finite() && self.sequence > 0 {
            tracing::info!(camera = %self.connector.describe(), "end of the file");
            self.reader = None;
            self.status = SourceStatus {
                state: SourceState::Ended,
            };
            return Next::End;
        }
        if self.last_frame.elapsed() >= self.settings.stall_after {
            let why = format!("no frame for {} ms", self.settings.stall_after.as_millis());
            self.lose(LossReason::Stalled, &why);
        } else if self.status.state == SourceState::Streaming {
            // A short gap is not yet a stall; keep reporting streaming.
        } else {
            self.status = SourceStatus {
                state: SourceState::WaitingForFrames,
            };
        }
        Next::Idle
    }
}

impl FrameSource for LiveSource {
    fn next(&mut self, stop: &CancellationToken) -> Next {
        let Some(reader) = self.reader.as_mut() else {
            return self.reopen(stop);
        };
        match reader.read(self.settings.read_timeout) {
            Ok(Some(captured)) => self.deliver(captured),
            Ok(None) => self.no_frame(),
            Err(err) => {
                let why = err.to_string();
                self.lose(LossReason::Failed, &why);
                Next::Idle
            }
        }
    }

    fn status(&self) -> SourceStatus {
        self.status
    }

    fn describe(&self) -> String {
        self.connector.describe()
    }
}

/// Opens an OpenNI2 device: a camera, `Dummy`, or an `.oni` file.
pub struct OpenNiConnector {
    /// The loaded library (kept, so reconnecting does not reinitialise OpenNI2).
    pub openni: OpenNi,
    /// The device URI; empty for any device.
    pub uri: String,
    /// The depth mode to set, or the device's default.
    pub mode: Option<VideoMode>,
    /// Turn depth-to-colour registration on where supported.
    pub registration: bool,
    /// Mirror the image (off for measuring).
    pub mirror: bool,
    /// For `.oni` files: play as fast as read (one frame per wait) and loop or not.
    pub file_repeat: bool,
    /// The UVC colour camera to pair with depth, if any.
    pub color: Option<ColorSettings>,
}

/// A UVC colour camera beside the depth camera.
#[derive(Debug, Clone, PartialEq)]
pub struct ColorSettings {
    /// The V4L2 device node, such as `/dev/video2`.
    pub device: PathBuf,
    /// Requested width of the MJPEG stream.
    pub width: u32,
    /// Requested height.
    pub height: u32,
    /// Largest |t_colour − t_depth| paired, µs.
    pub window_us: u64,
}

impl OpenNiConnector {
    /// Whether the URI names a recording for OpenNI2's file driver.
    pub fn is_file(&self) -> bool {
        self.uri.to_ascii_lowercase().ends_with(".oni")
    }

    /// Opens the device once and reports the depth mode it would stream: `mode` when set,
    /// else the first mode the device lists (without starting a stream).
    pub fn probe_mode(&self) -> Result<VideoMode, CameraError> {
        if let Some(mode) = self.mode {
            return Ok(mode);
        }
        let device = self.openni.open(&self.uri)?;
        device
            .depth_modes()
            .first()
            .copied()
            .ok_or(CameraError::OpenNi(OpenNiError::NoDepthSensor))
    }
}

/// An open OpenNI2 device and its depth stream (dropped stream first), with the colour camera.
struct OpenNiReader {
    stream: DepthStream,
    _device: Device,
    color: Option<UvcColor>,
}

impl DepthReader for OpenNiReader {
    fn read(&mut self, timeout: Duration) -> Result<Option<Captured>, CameraError> {
        let Some(raw) = self.stream.read(timeout)? else {
            return Ok(None);
        };
        let depth = DepthFrame::new(
            raw.width,
            raw.height,
            raw.unit_mm,
            raw.data,
            raw.frame_index.max(0) as u64,
            raw.timestamp_us,
        )
        .map_err(|err| OpenNiError::BadFrame(err.to_string()))?;
        Ok(Some(Captured {
            depth,
            color: self.color.as_ref().and_then(|c| c.pair(host_us())),
        }))
    }
}

impl Connector for OpenNiConnector {
    fn connect(&mut self) -> Result<Box<dyn DepthReader>, CameraError> {
        let device = self.openni.open(&self.uri)?;
        if self.is_file() {
            // Speed −1: every wait returns the next frame; without repeat the end is a timeout.
            device.set_playback(-1.0, self.file_repeat)?;
        } else if self.registration && !device.set_registration(true)? {
            tracing::info!(uri = %self.uri, "the device has no depth-to-colour registration");
        }
        let stream = device.start_depth(self.mode, self.mirror)?;
        // Depth alone is always usable: a colour camera that does not open is logged, not fatal.
        let color = self.color.as_ref().and_then(|c| {
            UvcColor::start(&c.device, c.width, c.height, c.window_us)
                .inspect_err(|err| tracing::warn!(error = %err, "measuring without colour"))
                .ok()
        });
        Ok(Box::new(OpenNiReader {
            stream,
            _device: device,
            color,
        }))
    }

    fn finite(&self) -> bool {
        self.is_file() && !self.file_repeat
    }

    fn describe(&self) -> String {
        format!(
            "OpenNI2 device `{}` via {}",
            if self.uri.is_empty() {
                "any"
            } else {
                &self.uri
            },
            self.openni.library()
        )
    }
}

/// Where `[camera] library` points by default: Debian's OpenNI2.
pub fn default_library() -> PathBuf {
    PathBuf::from(openni2_sys::DEBIAN_LIBRARY)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::{Arc, Mutex};

    /// A camera that gives `frames` frames, then fails; its first `refuse` opens fail.
    struct Flaky {
        frames: u64,
        refuse: Arc<Mutex<u32>>,
        opened: Arc<Mutex<u32>>,
    }

    struct FlakyReader {
        left: u64,
        index: u64,
    }

    impl DepthReader for FlakyReader {
        fn read(&mut self, _timeout: Duration) -> Result<Option<Captured>, CameraError> {
            if self.left == 0 {
                return Err(CameraError::Lost("unplugged".into()));
            }
            self.left -= 1;
            self.index += 1;
            let depth = DepthFrame::new(2, 1, 1.0, vec![700, 701], self.index, self.index * 33_333)
                .expect("a 2×1 frame of two pixels");
            Ok(Some(Captured { depth, color: None }))
        }
    }

    impl Connector for Flaky {
        fn connect(&mut self) -> Result<Box<dyn DepthReader>, CameraError> {
            let mut refuse = self.refuse.lock().unwrap_or_else(|e| e.into_inner());
            if *refuse > 0 {
                *refuse -= 1;
                return Err(CameraError::Lost("not plugged in".into()));
            }
            *self.opened.lock().unwrap_or_else(|e| e.into_inner()) += 1;
            Ok(Box::new(FlakyReader {
                left: self.frames,
                index: 0,
            }))
        }

        fn describe(&self) -> String {
            "flaky test camera".into()
        }
    }

    struct Stalling;

    struct Silent;

    impl DepthReader for Silent {
        fn read(&mut self, timeout: Duration) -> Result<Option<Captured>, CameraError> {
            std::thread::sleep(timeout);
            Ok(None)
        }
    }

    impl Connector for Stalling {
        fn connect(&mut self) -> Result<Box<dyn DepthReader>, CameraError> {
            Ok(Box::new(Silent))
        }

        fn describe(&self) -> String {
            "silent test camera".into()
        }
    }

    fn fast() -> LiveSettings {
        LiveSettings {
            read_timeout: Duration::from_millis(5),
            stall_after: Duration::from_millis(40),
            backoff_min: Duration::from_millis(5),
            backoff_max: Duration::from_millis(20),
        }
    }

    #[test]
    fn a_lost_camera_is_reopened_and_numbering_goes_on() {
        let opened = Arc::new(Mutex::new(0));
        let connector = Flaky {
            frames: 3,
            refuse: Arc::new(Mutex::new(2)),
            opened: opened.clone(),
        };
        let mut source = LiveSource::new(Box::new(connector), fast());
        let stop = CancellationToken::new();
        let (mut frames, mut states) = (Vec::new(), Vec::new());
        while frames.len() < 9 {
            match source.next(&stop) {
                Next::Frame(depth, _) => frames.push((depth.index(), depth.timestamp_us())),
                Next::Idle | Next::End => {}
            }
            let state = source.status().state;
            if states.last() != Some(&state) {
                states.push(state);
            }
        }
        assert_eq!(
            frames.iter().map(|f| f.0).collect::<Vec<_>>(),
            (0..9).collect::<Vec<_>>()
        );
        assert!(
            frames.windows(2).all(|w| w[1].1 > w[0].1),
            "timestamps increase: {frames:?}"
        );
        let lost = SourceState::Lost {
            reason: LossReason::Failed,
        };
        assert_eq!(
            states,
            [
                lost,
                SourceState::Streaming,
                lost,
                SourceState::Streaming,
                lost,
                SourceState::Streaming
            ]
        );
        assert_eq!(*opened.lock().unwrap_or_else(|e| e.into_inner()), 3);
        assert_eq!(source.reconnects, 2);
    }

    #[test]
    fn a_camera_that_stops_sending_is_reopened() {
        let mut source = LiveSource::new(Box::new(Stalling), fast());
        let stop = CancellationToken::new();
        let started = Instant::now();
        let mut saw_no_frames = false;
        while started.elapsed() < Duration::from_millis(500) && !saw_no_frames {
            source.next(&stop);
            saw_no_frames = source.status()
                == SourceStatus {
                    state: SourceState::Lost {
                        reason: LossReason::Stalled,
                    },
                };
        }
        assert!(saw_no_frames, "the stall was reported");
    }
}
