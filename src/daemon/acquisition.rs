//! The acquisition side: the frame source the configuration asks for, and the thread that
//! drains it into the bounded [`FrameQueue`], stamping each frame and keeping the camera's
//! state and frame rate in the line state.

use std::sync::Arc;
use std::time::Instant;

use crate::camera::live::{ColorSettings, LiveSettings, LiveSource, OpenNiConnector};
use crate::camera::openni::{OpenNi, VideoMode};
use crate::camera::replay::ReplaySource;
use crate::camera::{FrameSource, Next};
use crate::config::{Camera, DaemonConfig, Source};
use crate::line::{CameraState, ErrorCode, SharedLine};
use tokio_util::sync::CancellationToken;

use super::camera_status::CameraStatus;
use super::queue::{Acquired, FrameQueue, utc_us};
use super::supervise::{StopReason, Supervision};
use super::{DaemonError, RunOptions};

/// A source built inside the acquisition thread (camera handles stay on the thread that made
/// them).
pub(super) type SourceFactory = Box<dyn FnOnce() -> Box<dyn FrameSource> + Send>;

/// Starts the supervised acquisition thread: the source is built there, then drained until
/// `stop` is cancelled or the source ends (which asks the daemon to stop). Either way, or on a
/// panic, the channel is closed so the worker finishes what is in it.
pub(super) fn spawn(
    factory: SourceFactory,
    queue: Arc<FrameQueue<Acquired>>,
    stop: CancellationToken,
    supervision: Supervision,
    gap_after: Option<u64>,
) -> Result<std::thread::JoinHandle<Option<()>>, DaemonError> {
    let shared = supervision.shared.clone();
    let stopper = supervision.stopper.clone();
    super::supervise::spawn("acquisition", supervision, move || {
        let _close = CloseOnDrop(queue.clone());
        let mut source = factory();
        if acquire(source.as_mut(), &queue, &stop, &shared, gap_after) == Ended::Source {
            stopper.request(StopReason::SourceEnded);
        }
    })
}

/// Closes the channel when the acquisition ends, by any way, panics included.
struct CloseOnDrop(Arc<FrameQueue<Acquired>>);

impl Drop for CloseOnDrop {
    fn drop(&mut self) {
        self.0.close();
    }
}

/// How the acquisition loop ended.
#[derive(Debug, PartialEq, Eq)]
enum Ended {
    /// Asked to stop.
    Stopped,
    /// The source finished.
    Source,
}

/// The frame source for the configuration and the camera model to measure with. For a camera,
/// the library is loaded here, so a missing one stops the start with the error that says how
/// to install it; with `device_mode` the device is opened once to learn its mode.
pub(super) fn source_factory(
    config: &DaemonConfig,
    options: RunOptions,
) -> Result<(SourceFactory, crate::frame::Intrinsics), DaemonError> {
    match &config.source {
        Source::Replay(replay) => {
            let (dir, pace) = (replay.recording.clone(), replay.pace);
            let repeat = replay.repeat && !options.no_loop;
            let factory: SourceFactory =
                Box::new(move || Box::new(ReplaySource::new(&dir, pace, repeat)));
            Ok((factory, config.measure.intrinsics))
        }
        Source::Camera(camera) => camera_factory(camera, config, options),
    }
}

/// [`source_factory`] for the live camera.
fn camera_factory(
    camera: &Camera,
    config: &DaemonConfig,
    options: RunOptions,
) -> Result<(SourceFactory, crate::frame::Intrinsics), DaemonError> {
    let openni = OpenNi::load(&camera.library, camera.abi)?;
    let (w, h) = camera.mode.size();
    let mode = VideoMode {
        width: w,
        height: h,
        fps: camera.fps,
        unit_mm: camera.unit_mm,
    };
    let connector = OpenNiConnector {
        openni,
        uri: camera.uri.clone(),
        mode: (!camera.device_mode).then_some(mode),
        registration: camera.registration,
        mirror: false,
        file_repeat: camera.file_loop && !options.no_loop,
        color: camera.color_device.as_ref().map(|device| ColorSettings {
            device: device.clone(),
            width: w,
            height: h,
            window_us: u64::try_from(camera.color_window.as_micros()).unwrap_or(u64::MAX),
        }),
    };
    let mut intrinsics = config.measure.intrinsics;
    if camera.device_mode {
        intrinsics = probed_intrinsics(&connector, camera, config, intrinsics)?;
    }
    let settings = LiveSettings {
        stall_after: camera.stall_after,
        backoff_max: camera.reconnect_max,
        ..LiveSettings::default()
    };
    let factory: SourceFactory =
        Box::new(move || Box::new(LiveSource::new(Box::new(connector), settings)));
    Ok((factory, intrinsics))
}

/// With `device_mode`, the device's own mode decides the image size: probe it once. A
/// calibration for another size is an error; without one, the model follows the device.
fn probed_intrinsics(
    connector: &OpenNiConnector,
    camera: &Camera,
    config: &DaemonConfig,
    intrinsics: crate::frame::Intrinsics,
) -> Result<crate::frame::Intrinsics, DaemonError> {
    let probed = connector.probe_mode().map_err(|err| {
        DaemonError::Calibration(format!("[camera] probing `{}`: {err}", camera.uri))
    })?;
    if (probed.width, probed.height) == (intrinsics.width, intrinsics.height) {
        return Ok(intrinsics);
    }
    if config.measure.calibration.is_some() {
        return Err(DaemonError::Calibration(format!(
            "the calibration is for {}x{}, but `{}` delivers {}x{}",
            intrinsics.width, intrinsics.height, camera.uri, probed.width, probed.height
        )));
    }
    Ok(crate::frame::Intrinsics::from_horizontal_fov(
        probed.width,
        probed.height,
        camera.hfov_deg,
    ))
}

/// The acquisition loop: frames from `source` into the bounded channel, dropping the oldest
/// when the worker falls behind (unless the source is lossless), camera state and frame rate
/// into the line state. `gap_after` (an injected fault, tests only): after that many frames the
/// source goes quiet for [`super::SOURCE_GAP`], stalled as a lost camera would be.
fn acquire(
    source: &mut dyn FrameSource,
    queue: &FrameQueue<Acquired>,
    stop: &CancellationToken,
    shared: &SharedLine,
    mut gap_after: Option<u64>,
) -> Ended {
    tracing::info!(source = %source.describe(), "acquisition started");
    let mut fps_window: std::collections::VecDeque<Instant> = Default::default();
    let mut last_status = None;
    loop {
        if stop.is_cancelled() {
            return Ended::Stopped;
        }
        match source.next(stop) {
            Next::Frame(depth, _color) => {
                let now = Instant::now();
                fps_window.push_back(now);
                while fps_window.len() > 30 {
                    fps_window.pop_front();
                }
                let fps_x10 = match (fps_window.front(), fps_window.len()) {
                    (Some(first), n) if n > 1 => ((n - 1) as f64 * 10.0
                        / now.duration_since(*first).as_secs_f64().max(1e-6))
                    .round() as u16,
                    _ => 0,
                };
                shared.with(|m| m.set_camera(CameraState::Ok, fps_x10, ErrorCode::None));
                last_status = None;
                let item = Acquired {
                    depth: *depth,
                    at: now,
                    utc_us: utc_us(),
                };
                if source.lossless() {
                    if !queue.push_wait(item) {
                        return Ended::Stopped;
                    }
                } else if queue.push_drop_oldest(item) {
                    tracing::warn!(
                        dropped = queue.dropped(),
                        "measurement falls behind: dropped the oldest frame"
                    );
                }
                shared.with(|m| m.set_frames_dropped(queue.dropped()));
                gap_after = gap_after.map(|n| n.saturating_sub(1));
                if gap_after == Some(0) {
                    gap_after = None;
                    injected_gap(stop, shared);
                }
            }
            Next::Idle => {
                let status = CameraStatus::from(source.status().state);
                if last_status != Some(status) && status.state != CameraState::Ok {
                    fps_window.clear();
                    shared.with(|m| m.set_camera(status.state, 0, status.error));
                    last_status = Some(status);
                }
            }
            Next::End => {
                let status = CameraStatus::from(source.status().state);
                shared.with(|m| m.set_camera(status.state, 0, status.error));
                return Ended::Source;
            }
        }
    }
}

/// The injected outage: no frame for [`super::SOURCE_GAP`], the camera reported stalled as the
/// live source reports it, unless the daemon is stopped meanwhile.
fn injected_gap(stop: &CancellationToken, shared: &SharedLine) {
    tracing::warn!(
        gap_ms = super::SOURCE_GAP.as_millis() as u64,
        "injected fault: the source delivers no frame for a while"
    );
    shared.with(|m| m.set_camera(CameraState::NoFrames, 0, ErrorCode::NoFrames));
    let until = Instant::now() + super::SOURCE_GAP;
    while Instant::now() < until && !stop.is_cancelled() {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}
