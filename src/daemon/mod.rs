//! The service: wires the tasks, the channels and shutdown. An acquisition thread drains a
//! [`FrameSource`] (a replayed recording or the live camera) into the bounded [`queue`]; a measurement thread
//! measures each frame, follows pieces with the tracker and publishes one result per piece into
//! the PLC register map; tokio tasks serve Modbus TCP, advance the heartbeat and ping the systemd
//! watchdog while frames are being measured. Shutdown is a call, so tests can trigger it.

pub mod queue;

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use tokio::sync::{broadcast, watch};

use crate::camera::live::{ColorSettings, LiveSettings, LiveSource, OpenNiConnector};
use crate::camera::openni::{OpenNi, VideoMode};
use crate::camera::replay::ReplaySource;
use crate::camera::{FrameSource, Next};
use crate::config::{LoadedConfig, Source};
use crate::frame::DepthFrame;
use crate::measure::Measurer;
use crate::plc::map::{CameraState, MapSettings, PieceReport, PlcMap, Published, error_code};
use crate::plc::server::{ServerSettings, SharedMap};
use crate::track::{Piece, Tracker};
use crate::verdict::{DimensionVerdict, Recipe, judge_piece};
use queue::{FrameQueue, Pop};

/// A frame on its way to the worker.
struct Acquired {
    /// The depth image, with a frame number and timestamp that keep increasing across loops.
    depth: DepthFrame,
    /// When it was acquired, for latency.
    at: Instant,
    /// UTC µs of acquisition.
    utc_us: u64,
}

/// A result as it was published, for logs and tests.
#[derive(Debug, Clone)]
pub struct PublishedPiece {
    /// What the PLC sees.
    pub published: Published,
    /// Fused length, width, thickness, mm (None: invalid).
    pub dimensions: Option<[f64; 3]>,
    /// Whole-in-view frames fused.
    pub samples: usize,
    /// From the acquisition of the last frame the piece was seen in to publication, ms: how
    /// long after a piece leaves the view its verdict is in the registers.
    pub after_last_frame_ms: f64,
}

/// What can stop the daemon from starting.
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    /// The Modbus address could not be bound.
    #[error("plc.bind {addr}: {source}")]
    Bind {
        /// The address.
        addr: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The measuring configuration is unusable.
    #[error(transparent)]
    Measure(#[from] crate::measure::MeasureConfigError),
    /// The recording cannot be opened.
    #[error(transparent)]
    Recording(#[from] crate::recording::RecordingError),
    /// The camera backend cannot start (the OpenNI2 library is missing, or the probe failed).
    #[error(transparent)]
    Camera(#[from] crate::camera::openni::OpenNiError),
    /// A calibration made for another image size than the camera's.
    #[error("{0}")]
    Calibration(String),
    /// A thread could not be started.
    #[error("cannot start the {what} thread: {source}")]
    Thread {
        /// Which.
        what: &'static str,
        /// The OS error.
        source: std::io::Error,
    },
}

/// Options of one run beyond the configuration file.
#[derive(Debug, Clone, Copy, Default)]
pub struct RunOptions {
    /// Stop after publishing this many pieces.
    pub max_pieces: Option<u64>,
    /// Do not start the replay again at its end.
    pub no_loop: bool,
}

/// A running daemon.
pub struct Daemon {
    /// Where Modbus is served.
    modbus_addr: SocketAddr,
    /// The register map.
    shared: SharedMap,
    /// Published results, for subscribers.
    results: broadcast::Sender<PublishedPiece>,
    /// Asks every task to stop.
    stop: Arc<AtomicBool>,
    /// Set when a stop is asked for (by `shutdown` or by `max_pieces`).
    stop_requested: watch::Sender<bool>,
    /// The frame channel, closed at shutdown.
    queue: Arc<FrameQueue<Acquired>>,
    /// Frames measured, for the watchdog.
    measured: Arc<AtomicU64>,
    /// Acquisition to measurement done, µs, of recent frames.
    frame_latency_us: Arc<Mutex<std::collections::VecDeque<u32>>>,
    /// Threads to join.
    acquisition: Option<std::thread::JoinHandle<()>>,
    /// The measurement thread.
    worker: Option<std::thread::JoinHandle<u64>>,
    /// Tokio tasks to end after the worker.
    tasks: Vec<tokio::task::JoinHandle<()>>,
    /// Tells the Modbus server to stop.
    server_stop: Option<tokio::sync::oneshot::Sender<()>>,
}

impl Daemon {
    /// Binds the Modbus port and starts every task. Call inside a tokio runtime.
    pub async fn start(loaded: &LoadedConfig, options: RunOptions) -> Result<Self, DaemonError> {
        let config = &loaded.config;
        let (factory, intrinsics) = source_factory(loaded, options)?;
        let measurer = Measurer::new(&intrinsics, config.measure.clone())?;
        let is_replay = matches!(loaded.source, Source::Replay(_));
        let epoch = Instant::now();
        let settings = MapSettings {
            fifo_depth: config.plc.fifo_depth,
            holding_read_only: config.plc.holding_read_only,
            plc_heartbeat_timeout_ms: config.plc.plc_heartbeat_timeout_ms,
            word_order: config.plc.word_order,
            buffered: config.plc.buffered,
            replay: is_replay,
            version: version(),
        };
        let shared = SharedMap {
            map: Arc::new(Mutex::new(PlcMap::new(
                settings,
                Some(loaded.recipe.clone()),
                0,
            ))),
            epoch,
        };
        let listener = tokio::net::TcpListener::bind(&config.plc.bind)
            .await
            .map_err(|source| DaemonError::Bind {
                addr: config.plc.bind.clone(),
                source,
            })?;
        let modbus_addr = listener.local_addr().map_err(|source| DaemonError::Bind {
            addr: config.plc.bind.clone(),
            source,
        })?;
        let (results, _) = broadcast::channel(4096);
        let stop = Arc::new(AtomicBool::new(false));
        let (stop_requested, _) = watch::channel(false);
        let queue = Arc::new(FrameQueue::new(config.pipeline.channel_capacity));
        let measured = Arc::new(AtomicU64::new(0));

        let (server_stop, server_stopped) = tokio::sync::oneshot::channel::<()>();
        let server_settings = ServerSettings {
            unit_ids: config.plc.unit_ids.clone(),
            max_connections: config.plc.max_connections,
            idle_timeout: Duration::from_secs(config.plc.idle_timeout_s.max(1)),
        };
        let mut tasks = vec![tokio::spawn(crate::plc::server::serve(
            listener,
            shared.clone(),
            server_settings,
            async {
                let _ = server_stopped.await;
            },
        ))];
        let heartbeat_map = shared.clone();
        let heartbeat_stop = stop.clone();
        tasks.push(tokio::spawn(async move {
            let mut tick = tokio::time::interval(Duration::from_millis(100));
            while !heartbeat_stop.load(Ordering::SeqCst) {
                tick.tick().await;
                let now = heartbeat_map.now_ms();
                heartbeat_map.with(|m| m.tick(now));
            }
        }));
        tasks.push(tokio::spawn(watchdog(measured.clone(), stop.clone())));

        let acquisition = {
            let (queue, stop, shared) = (queue.clone(), stop.clone(), shared.clone());
            std::thread::Builder::new()
                .name("acquisition".into())
                .spawn(move || {
                    let mut source = factory();
                    acquire(source.as_mut(), &queue, &stop, &shared);
                })
                .map_err(|source| DaemonError::Thread {
                    what: "acquisition",
                    source,
                })?
        };
        let frame_latency_us: Arc<Mutex<std::collections::VecDeque<u32>>> = Default::default();
        let belt = loaded.belt.as_ref().and_then(|reference| {
            let points = reference.points();
            let stride = (points.len() / 3000).max(1);
            Some(DriftWatch {
                reference: points.into_iter().step_by(stride).collect(),
                plane: crate::measure::plane::Plane::from_coefficients(reference.plane)?,
                limits: config.drift,
            })
        });
        let worker = {
            let frame_latency_us = frame_latency_us.clone();
            let (queue, shared, results, measured) = (
                queue.clone(),
                shared.clone(),
                results.clone(),
                measured.clone(),
            );
            let tracker = Tracker::new(config.tracker);
            let stop_requested = stop_requested.clone();
            let max = options.max_pieces;
            std::thread::Builder::new()
                .name("measure".into())
                .spawn(move || {
                    let mut worker = Worker {
                        drift: belt,
                        measurer,
                        tracker,
                        shared,
                        results,
                        measured,
                        captured: Default::default(),
                        published: 0,
                        frame_latency_us: frame_latency_us.clone(),
                    };
                    worker.run(&queue, max, &stop_requested)
                })
                .map_err(|source| DaemonError::Thread {
                    what: "measure",
                    source,
                })?
        };
        tracing::info!(modbus = %modbus_addr, source = %describe(&loaded.source), recipe = loaded.recipe.id, "treadgauge running");
        Ok(Self {
            modbus_addr,
            shared,
            results,
            stop,
            stop_requested,
            queue,
            measured,
            frame_latency_us,
            acquisition: Some(acquisition),
            worker: Some(worker),
            tasks,
            server_stop: Some(server_stop),
        })
    }

    /// Where Modbus TCP is served.
    pub fn modbus_addr(&self) -> SocketAddr {
        self.modbus_addr
    }

    /// The register map.
    pub fn map(&self) -> &SharedMap {
        &self.shared
    }

    /// Results as they are published.
    pub fn subscribe(&self) -> broadcast::Receiver<PublishedPiece> {
        self.results.subscribe()
    }

    /// Acquisition-to-measured times of the most recent frames (up to 10 000), µs.
    pub fn frame_latencies_us(&self) -> Vec<u32> {
        self.frame_latency_us
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .iter()
            .copied()
            .collect()
    }

    /// Frames measured so far.
    pub fn frames_measured(&self) -> u64 {
        self.measured.load(Ordering::SeqCst)
    }

    /// Resolves when a stop has been asked for (for example after `max_pieces`).
    pub fn stop_requested(&self) -> watch::Receiver<bool> {
        self.stop_requested.subscribe()
    }

    /// Stops acquisition, lets the worker finish the frames in the channel and the piece in
    /// flight, then stops the server. Returns the number of pieces published.
    pub async fn shutdown(mut self) -> u64 {
        self.stop.store(true, Ordering::SeqCst);
        let acquisition = self.acquisition.take();
        let queue = self.queue.clone();
        let worker = self.worker.take();
        let published = tokio::task::spawn_blocking(move || {
            if let Some(a) = acquisition {
                let _ = a.join();
            }
            queue.close();
            worker.and_then(|w| w.join().ok()).unwrap_or(0)
        })
        .await
        .unwrap_or(0);
        if let Some(tx) = self.server_stop.take() {
            let _ = tx.send(());
        }
        for task in self.tasks.drain(..) {
            task.abort();
            let _ = task.await;
        }
        tracing::info!(pieces = published, "treadgauge stopped");
        published
    }
}

fn version() -> [u16; 3] {
    let mut parts = env!("CARGO_PKG_VERSION")
        .split('.')
        .map(|p| p.parse::<u16>().unwrap_or(0));
    [
        parts.next().unwrap_or(0),
        parts.next().unwrap_or(0),
        parts.next().unwrap_or(0),
    ]
}

/// Pings the systemd watchdog while frames are being measured; a stalled pipeline stops the
/// pings and systemd restarts the service.
async fn watchdog(measured: Arc<AtomicU64>, stop: Arc<AtomicBool>) {
    let mut usec = 0;
    if !sd_notify::watchdog_enabled(false, &mut usec) || usec == 0 {
        return;
    }
    let mut tick = tokio::time::interval(Duration::from_micros(usec / 2));
    let mut last = measured.load(Ordering::SeqCst);
    while !stop.load(Ordering::SeqCst) {
        tick.tick().await;
        let now = measured.load(Ordering::SeqCst);
        if now != last {
            let _ = sd_notify::notify(false, &[sd_notify::NotifyState::Watchdog]);
            last = now;
        } else {
            tracing::warn!("no frame measured since the last watchdog ping");
        }
    }
}

fn utc_us() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64)
}

/// A source built inside the acquisition thread (camera handles stay on the thread that made
/// them).
type SourceFactory = Box<dyn FnOnce() -> Box<dyn FrameSource> + Send>;

fn describe(source: &Source) -> String {
    match source {
        Source::Replay(replay) => format!("replay of {}", replay.recording.display()),
        Source::Camera(camera) => format!(
            "OpenNI2 `{}` via {}",
            if camera.uri.is_empty() {
                "any device"
            } else {
                &camera.uri
            },
            camera.library.display()
        ),
    }
}

/// The frame source for the configuration and the camera model to measure with. For a camera,
/// the library is loaded here, so a missing one stops the start with the error that says how
/// to install it; with `device_mode` the device is opened once to learn its mode.
fn source_factory(
    loaded: &LoadedConfig,
    options: RunOptions,
) -> Result<(SourceFactory, crate::frame::Intrinsics), DaemonError> {
    match &loaded.source {
        Source::Replay(replay) => {
            let (dir, pace) = (replay.recording.clone(), replay.pace);
            let repeat = replay.repeat && !options.no_loop;
            let factory: SourceFactory =
                Box::new(move || Box::new(ReplaySource::new(&dir, pace, repeat)));
            Ok((factory, loaded.intrinsics))
        }
        Source::Camera(camera) => {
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
                    window_us: camera.color_window_ms * 1000,
                }),
            };
            let mut intrinsics = loaded.intrinsics;
            if camera.device_mode {
                // The device's own mode decides the image size; probe it once.
                let probed = connector.probe_mode().map_err(|err| {
                    DaemonError::Calibration(format!("[camera] probing `{}`: {err}", camera.uri))
                })?;
                if (probed.width, probed.height) != (intrinsics.width, intrinsics.height) {
                    if loaded.config.calibration.is_some() {
                        return Err(DaemonError::Calibration(format!(
                            "the calibration is for {}x{}, but `{}` delivers {}x{}",
                            intrinsics.width,
                            intrinsics.height,
                            camera.uri,
                            probed.width,
                            probed.height
                        )));
                    }
                    intrinsics = crate::frame::Intrinsics::from_horizontal_fov(
                        probed.width,
                        probed.height,
                        camera.hfov_deg,
                    );
                }
            }
            let settings = LiveSettings {
                stall_after: Duration::from_millis(camera.stall_ms),
                backoff_max: Duration::from_millis(camera.reconnect_max_ms),
                ..LiveSettings::default()
            };
            let factory: SourceFactory =
                Box::new(move || Box::new(LiveSource::new(Box::new(connector), settings)));
            Ok((factory, intrinsics))
        }
    }
}

/// The acquisition loop: frames from `source` into the bounded channel, dropping the oldest
/// when the worker falls behind (unless the source is lossless), camera state and frame rate
/// into the PLC map.
fn acquire(
    source: &mut dyn FrameSource,
    queue: &FrameQueue<Acquired>,
    stop: &AtomicBool,
    shared: &SharedMap,
) {
    tracing::info!(source = %source.describe(), "acquisition started");
    let mut fps_window: std::collections::VecDeque<Instant> = Default::default();
    let mut last_status = None;
    loop {
        if stop.load(Ordering::SeqCst) {
            return;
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
                shared.with(|m| m.set_camera(CameraState::Ok, fps_x10, error_code::NONE));
                last_status = None;
                let item = Acquired {
                    depth: *depth,
                    at: now,
                    utc_us: utc_us(),
                };
                if source.lossless() {
                    if !queue.push_wait(item) {
                        return;
                    }
                } else if queue.push_drop_oldest(item) {
                    tracing::warn!(
                        dropped = queue.dropped(),
                        "measurement falls behind: dropped the oldest frame"
                    );
                }
                shared.with(|m| m.set_frames_dropped(queue.dropped()));
            }
            Next::Idle => {
                let status = source.status();
                if last_status != Some(status) && status.state != CameraState::Ok {
                    fps_window.clear();
                    shared.with(|m| m.set_camera(status.state, 0, status.error_code));
                    last_status = Some(status);
                }
            }
            Next::End => {
                let status = source.status();
                shared.with(|m| m.set_camera(status.state, 0, status.error_code));
                queue.close();
                return;
            }
        }
    }
}

/// The drift watch's reference and limits.
struct DriftWatch {
    /// The taught belt cloud, downsampled.
    reference: Vec<nalgebra::Vector3<f64>>,
    /// The taught belt plane.
    plane: crate::measure::plane::Plane,
    /// When to raise the alarm.
    limits: crate::belt::DriftConfig,
}

/// The measurement thread's state.
struct Worker {
    /// The drift watch, with a taught belt.
    drift: Option<DriftWatch>,
    /// The pipeline.
    measurer: Measurer,
    /// Piece tracking; each piece carries the recipe in force when it appeared.
    tracker: Tracker<Option<Recipe>>,
    /// The register map.
    shared: SharedMap,
    /// Published results.
    results: broadcast::Sender<PublishedPiece>,
    /// Frames measured.
    measured: Arc<AtomicU64>,
    /// Acquisition times of recent frames, for latency and UTC stamps.
    captured: std::collections::VecDeque<(u64, Instant, u64)>,
    /// Pieces published.
    published: u64,
    /// Acquisition to measurement done, µs, of recent frames.
    frame_latency_us: Arc<Mutex<std::collections::VecDeque<u32>>>,
}

impl Worker {
    fn run(
        &mut self,
        queue: &FrameQueue<Acquired>,
        max: Option<u64>,
        stop_requested: &watch::Sender<bool>,
    ) -> u64 {
        loop {
            match queue.pop_timeout(Duration::from_millis(200)) {
                Pop::Item(frame) => self.frame(frame),
                Pop::Timeout => continue,
                Pop::Closed => break,
            }
            if max.is_some_and(|max| self.published >= max) {
                let _ = stop_requested.send(true);
            }
        }
        for piece in self.tracker.flush() {
            self.publish(piece);
        }
        self.published
    }

    fn frame(&mut self, frame: Acquired) {
        if !self.shared.with(|m| m.measure_enabled()) {
            return;
        }
        let m = self.measurer.measure(&frame.depth);
        self.measured.fetch_add(1, Ordering::SeqCst);
        {
            let mut latencies = self
                .frame_latency_us
                .lock()
                .unwrap_or_else(|p| p.into_inner());
            latencies.push_back(frame.at.elapsed().as_micros().min(u128::from(u32::MAX)) as u32);
            if latencies.len() > 10_000 {
                latencies.pop_front();
            }
        }
        self.captured
            .push_back((frame.depth.index, frame.at, frame.utc_us));
        while self.captured.len() > 512 {
            self.captured.pop_front();
        }
        self.watch_drift(&frame.depth);
        let shared = self.shared.clone();
        let pieces = self
            .tracker
            .push(frame.depth.index, frame.depth.timestamp_us, &m, || {
                shared.with(|map| map.piece_boundary(true))
            });
        for piece in pieces {
            self.publish(piece);
        }
        if !self.tracker.busy() {
            self.shared.with(|map| {
                map.piece_boundary(false);
            });
        }
    }

    /// Every few frames, aligns the belt this frame shows to the taught one and raises the
    /// alarm when it has tilted or moved beyond the limits.
    fn watch_drift(&mut self, depth: &DepthFrame) {
        let Some(watch) = &self.drift else { return };
        let count = self.measured.load(Ordering::SeqCst);
        if !count.is_multiple_of(watch.limits.every_frames.max(1)) {
            return;
        }
        let Some((_, points)) = self.measurer.belt_sample(depth) else {
            return;
        };
        let stride = (points.len() / 3000).max(1);
        let current: Vec<nalgebra::Vector3<f64>> = points.into_iter().step_by(stride).collect();
        let reading =
            crate::belt::check_drift(&current, &watch.reference, &watch.plane, &watch.limits);
        tracing::debug!(
            frame = depth.index,
            angle_deg = reading.angle_deg,
            shift_mm = reading.shift_mm,
            "drift check"
        );
        if reading.out_of_spec {
            let first = self.shared.with(|m| {
                let first = m.drift_frame().is_none();
                m.raise_drift(depth.index);
                first
            });
            if first {
                tracing::warn!(
                    frame = depth.index,
                    angle_deg = reading.angle_deg,
                    shift_mm = reading.shift_mm,
                    rmse_mm = reading.rmse_mm,
                    "the belt moved against its taught reference: device out of spec until re-taught"
                );
            }
        }
    }

    fn publish(&mut self, piece: Piece<Option<Recipe>>) {
        let (at, utc) = self
            .captured
            .iter()
            .find(|(id, _, _)| *id == piece.frame_id)
            .map_or((Instant::now(), utc_us()), |(_, at, utc)| (*at, *utc));
        let dims = piece.fused;
        let verdict = piece.context.as_ref().map(|r| {
            judge_piece(
                r,
                dims.map(|d| d[0]),
                dims.map(|d| d[1]),
                dims.map(|d| d[2]),
            )
        });
        let dim = |v: Option<&DimensionVerdict>| v.copied().unwrap_or_default();
        let report = PieceReport {
            pass: verdict.is_some_and(|v| v.pass),
            valid: dims.is_some(),
            length: dim(verdict.as_ref().map(|v| &v.length)),
            width: dim(verdict.as_ref().map(|v| &v.width)),
            thickness: dim(verdict.as_ref().map(|v| &v.thickness)),
            overall_grade: verdict.map_or(0, |v| u16::from(v.overall_grade)),
            quality: piece.quality,
            quality_flags: piece.flags,
            recipe_id: piece.context.as_ref().map_or(0, |r| r.id),
            timestamp_us: utc,
            frame_id: piece.frame_id as u32,
            latency_ms: at.elapsed().as_millis().min(u128::from(u16::MAX)) as u16,
        };
        let busy = self.tracker.busy();
        let (published, overflowed) = self.shared.with(|map| {
            let dropped_before = map.results_dropped();
            let p = map.publish(report);
            if !busy {
                map.piece_done();
            }
            (p, map.results_dropped() != dropped_before)
        });
        if overflowed {
            tracing::warn!(
                piece = published.piece_no,
                "results FIFO full: the oldest unacknowledged result was dropped (status b6)"
            );
        }
        self.published += 1;
        match dims {
            Some([l, w, t]) => tracing::info!(
                piece = published.piece_no,
                seq = published.seq,
                "piece {}: {l:.2} × {w:.2} × {t:.2} mm {} (grades {}/{}/{}, quality {}, {} frames)",
                published.piece_no,
                if report.pass { "PASS" } else { "FAIL" },
                report.length.grade,
                report.width.grade,
                report.thickness.grade,
                report.quality,
                piece.samples.len()
            ),
            None => tracing::warn!(
                piece = published.piece_no,
                seq = published.seq,
                "piece {}: not measured whole (partly out of view) FAIL",
                published.piece_no
            ),
        }
        let after_last_frame_ms = self
            .captured
            .iter()
            .find(|(id, _, _)| *id == piece.last_frame)
            .map_or(0.0, |(_, at, _)| at.elapsed().as_secs_f64() * 1e3);
        let _ = self.results.send(PublishedPiece {
            published,
            dimensions: dims,
            samples: piece.samples.len(),
            after_last_frame_ms,
        });
    }
}
