//! The service `treadgauge run`: wires the tasks, the channels and shutdown. The acquisition
//! thread (`acquisition.rs`) drains a [`FrameSource`](crate::camera::FrameSource) (a replayed
//! recording or the live camera) into the bounded [`queue`]; the measurement thread
//! (`worker.rs`) runs each frame through the [`Inspector`] and publishes one result per piece
//! into the PLC register map; tokio tasks serve Modbus TCP, advance the heartbeat and ping the
//! systemd watchdog while frames are being measured. Shutdown is a call, so tests can trigger
//! it.

mod acquisition;
pub mod queue;
mod worker;

use std::collections::VecDeque;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use tokio::sync::{broadcast, watch};

use crate::config::{LoadedConfig, PlcConfig, Source};
use crate::inspect::{DriftWatch, Inspector};
use crate::measure::Measurer;
use crate::plc::map::{MapSettings, PlcMap, Published};
use crate::plc::server::{ServerSettings, SharedMap};
use acquisition::Acquired;
use queue::FrameQueue;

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
    #[error("plc.bind {addr}: {cause}")]
    Bind {
        /// The address.
        addr: String,
        cause: std::io::Error,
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
    #[error("cannot start the {what} thread: {cause}")]
    Thread {
        /// Which.
        what: &'static str,
        cause: std::io::Error,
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
        let (factory, intrinsics) = acquisition::source_factory(loaded, options)?;
        let measurer = Measurer::new(&intrinsics, config.measure.clone())?;
        let shared = plc_map(loaded);
        let (listener, modbus_addr) = bind_modbus(&config.plc).await?;
        let (results, _) = broadcast::channel(4096);
        let stop = Arc::new(AtomicBool::new(false));
        let (stop_requested, _) = watch::channel(false);
        let queue = Arc::new(FrameQueue::new(config.pipeline.channel_capacity));
        let measured = Arc::new(AtomicU64::new(0));
        let (tasks, server_stop) = spawn_tasks(&config.plc, listener, &shared, &measured, &stop);
        let acquisition = acquisition::spawn(factory, queue.clone(), stop.clone(), shared.clone())?;
        let frame_latency_us: Arc<Mutex<VecDeque<u32>>> = Default::default();
        let drift = loaded
            .belt
            .as_ref()
            .and_then(|reference| DriftWatch::new(reference, config.drift));
        let inspector = Inspector::new(measurer, config.tracker, drift);
        let links = worker::Links {
            shared: shared.clone(),
            results: results.clone(),
            measured: measured.clone(),
            frame_latency_us: frame_latency_us.clone(),
        };
        let worker = worker::spawn(
            inspector,
            links,
            queue.clone(),
            options.max_pieces,
            stop_requested.clone(),
        )?;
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

/// The register map, with the recipe of the configuration in force.
fn plc_map(loaded: &LoadedConfig) -> SharedMap {
    let config = &loaded.config;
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
    SharedMap {
        map: Arc::new(Mutex::new(PlcMap::new(
            settings,
            Some(loaded.recipe.clone()),
            0,
        ))),
        epoch,
    }
}

/// Binds `plc.bind`; returns the listener and the address it got (port 0 picks one).
async fn bind_modbus(
    plc: &PlcConfig,
) -> Result<(tokio::net::TcpListener, SocketAddr), DaemonError> {
    let listener = tokio::net::TcpListener::bind(&plc.bind)
        .await
        .map_err(|source| DaemonError::Bind {
            addr: plc.bind.clone(),
            cause: source,
        })?;
    let modbus_addr = listener.local_addr().map_err(|source| DaemonError::Bind {
        addr: plc.bind.clone(),
        cause: source,
    })?;
    Ok((listener, modbus_addr))
}

/// The tokio tasks: the Modbus server (stopped through the returned sender), the heartbeat and
/// the systemd watchdog.
fn spawn_tasks(
    plc: &PlcConfig,
    listener: tokio::net::TcpListener,
    shared: &SharedMap,
    measured: &Arc<AtomicU64>,
    stop: &Arc<AtomicBool>,
) -> (
    Vec<tokio::task::JoinHandle<()>>,
    tokio::sync::oneshot::Sender<()>,
) {
    let (server_stop, server_stopped) = tokio::sync::oneshot::channel::<()>();
    let server_settings = ServerSettings {
        unit_ids: plc.unit_ids.clone(),
        max_connections: plc.max_connections,
        idle_timeout: Duration::from_secs(plc.idle_timeout_s.max(1)),
    };
    let tasks = vec![
        tokio::spawn(crate::plc::server::serve(
            listener,
            shared.clone(),
            server_settings,
            async {
                let _ = server_stopped.await;
            },
        )),
        tokio::spawn(heartbeat(shared.clone(), stop.clone())),
        tokio::spawn(watchdog(measured.clone(), stop.clone())),
    ];
    (tasks, server_stop)
}

/// Advances the map's heartbeat every 100 ms.
async fn heartbeat(shared: SharedMap, stop: Arc<AtomicBool>) {
    let mut tick = tokio::time::interval(Duration::from_millis(100));
    while !stop.load(Ordering::SeqCst) {
        tick.tick().await;
        let now = shared.now_ms();
        shared.with(|m| m.tick(now));
    }
}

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
