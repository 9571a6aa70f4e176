//! The service `treadgauge run`: wires the tasks, the channels and shutdown. The acquisition
//! thread (`acquisition.rs`) drains a [`FrameSource`](crate::camera::FrameSource) (a replayed
//! recording or the live camera) into the bounded [`queue`]; the measurement thread
//! (`worker.rs`) runs each frame through the [`Inspector`] and publishes one result per piece
//! into the line state ([`crate::line`]); tokio tasks serve it as Modbus TCP (`crate::plc`),
//! advance the heartbeat, ping the systemd watchdog while every task is alive (`health.rs`)
//! and tell systemd the line's state in one line (`notify_status.rs`). Both threads are
//! supervised (`supervise.rs`): a panic sets the error code and asks for a stop with a
//! failure. Each published piece's evidence ([`view`]: its frame, measured again for the
//! report picture and the cloud) goes to the status page and to the evidence writer
//! (`evidence.rs`).
//!
//! One [`CancellationToken`] ends everything; its child stops acquisition first. A stop
//! ([`Daemon::stop`]) stops acquisition, lets the worker finish the channel and publish the
//! pieces in flight, serves Modbus for up to `service.drain_s` while results wait to be
//! acknowledged, then cancels the server, heartbeat and watchdog.

mod acquisition;
mod camera_status;
mod descriptors;
mod evidence;
mod health;
mod journal;
mod kept;
mod notify_status;
mod profiled;
mod prune;
pub mod queue;
mod supervise;
pub mod view;
mod worker;

use std::collections::VecDeque;
use std::net::SocketAddr;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use tokio::sync::{broadcast, watch};
use tokio_util::sync::CancellationToken;

use crate::config::{DaemonConfig, PlcConfig, ServiceConfig, Source};
use crate::inspect::{DriftWatch, Inspector};
use crate::line::{Line, LineJournal, LineSettings, Published, SharedLine};
use crate::measurand::PerMeasurand;
use crate::measure::Measurer;
use crate::plc::server::ServerSettings;
use health::{Health, Judge};
use queue::{Acquired, FrameQueue};
use supervise::{Stopper, Supervision};
use view::{DetailMeasurer, PieceView};

pub use supervise::StopReason;

/// Longest wait for the acquisition thread at a stop (its source blocks a second at most).
const ACQUISITION_GRACE: Duration = Duration::from_secs(5);
/// Longest wait for the Modbus server and the timers after the final cancel.
const TASKS_GRACE: Duration = Duration::from_secs(2);

/// A result as it was published, for logs and tests.
#[derive(Debug, Clone)]
pub struct PublishedPiece {
    /// What the PLC sees.
    pub published: Published,
    /// Each measurand's fused value, mm (None: invalid).
    pub dimensions: Option<PerMeasurand<f64>>,
    /// Whole-in-view frames fused.
    pub samples: usize,
    /// From the acquisition of the last frame the piece was seen in to publication, ms: how
    /// long after a piece leaves the view its verdict is in the registers.
    pub after_last_frame_ms: f64,
    /// From the acquisition of the frame after which the tracker let the piece go (the frame
    /// that completed it) to its verdict shown in the registers, ms: the daemon's own delay;
    /// `None` for a piece published at the source's end.
    pub after_completing_frame_ms: Option<f64>,
    /// The history's record of it (its `id` is 0 when no store is configured).
    pub record: Arc<crate::store::ResultRecord>,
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
    /// The result store cannot be opened (a newer schema, a directory that is missing).
    #[error(transparent)]
    Store(#[from] crate::store::StoreError),
    /// The status page's address (`http.bind`) could not be bound.
    #[error(transparent)]
    Http(#[from] crate::plant::web::BindError),
    /// The OPC UA server could not be bound or set up.
    #[error(transparent)]
    OpcUa(#[from] crate::opcua::OpcUaError),
    /// The connection caps do not fit under the process's open-file limit.
    #[error(transparent)]
    Descriptors(#[from] descriptors::BudgetError),
    /// The evidence directory cannot be made or read, or its writer cannot start.
    #[error("evidence.dir {dir}: {cause}")]
    Evidence {
        /// The directory.
        dir: std::path::PathBuf,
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
    /// A fault to inject, for the tests of supervision and the watchdog only (the hidden
    /// `run --inject-fault`); `None` in service.
    pub inject_fault: Option<InjectedFault>,
}

/// A fault the tests inject into the worker to see the daemon's supervision at work.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InjectedFault {
    /// The worker panics when it takes the frame after this many (`worker-panic-after=N`).
    WorkerPanicAfter(u64),
    /// The worker blocks for good at the frame after this many (`worker-stall-after=N`).
    WorkerStallAfter(u64),
    /// The source delivers no frame for [`SOURCE_GAP`] after this many (`source-gap-after=N`),
    /// as a camera or a recording that goes away and comes back.
    SourceGapAfter(u64),
}

/// How long the injected source outage lasts.
pub const SOURCE_GAP: Duration = Duration::from_secs(3);

impl std::str::FromStr for InjectedFault {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let (kind, count) = text.split_once('=').ok_or_else(|| {
            format!("`{text}`: expected worker-panic-after=N, worker-stall-after=N or source-gap-after=N")
        })?;
        let count: u64 = count
            .parse()
            .map_err(|_| format!("`{text}`: N must be a whole number"))?;
        match kind {
            "worker-panic-after" => Ok(Self::WorkerPanicAfter(count)),
            "worker-stall-after" => Ok(Self::WorkerStallAfter(count)),
            "source-gap-after" => Ok(Self::SourceGapAfter(count)),
            _ => Err(format!(
                "`{text}`: expected worker-panic-after=N, worker-stall-after=N or source-gap-after=N"
            )),
        }
    }
}

/// How a stopped daemon ended.
#[derive(Debug, Clone)]
pub struct StopOutcome {
    /// Pieces published.
    pub pieces: u64,
    /// Why it stopped by itself (`None`: asked from outside, by a signal or a call).
    pub reason: Option<StopReason>,
    /// Results still unacknowledged when the drain ended (buffered mode).
    pub unacknowledged: usize,
}

impl StopOutcome {
    /// The failure that stopped the daemon, for a non-zero exit.
    pub fn failure(&self) -> Option<String> {
        match &self.reason {
            Some(StopReason::Failed { task, message }) => {
                Some(format!("the {task} task failed: {message}"))
            }
            _ => None,
        }
    }
}

/// A running daemon.
pub struct Daemon {
    /// Where Modbus is served.
    modbus_addr: SocketAddr,
    /// Where the status page is served (`None`: no `[http]`).
    http_addr: Option<SocketAddr>,
    /// Where OPC UA is served (`None`: no `[opcua]`).
    opcua_addr: Option<SocketAddr>,
    shared: SharedLine,
    /// Published results, for subscribers.
    results: broadcast::Sender<PublishedPiece>,
    /// Ends every task; cancelled last.
    shutdown: CancellationToken,
    /// A child of `shutdown`: stops acquisition first.
    acquisition_stop: CancellationToken,
    /// Why the daemon stops by itself, and where a failure is recorded.
    supervision: Supervision,
    /// The frame channel.
    queue: Arc<FrameQueue<Acquired>>,
    /// Acquisition to measurement done, µs, of recent frames.
    frame_latency_us: Arc<Mutex<VecDeque<u32>>>,
    /// The threads, joined at the stop.
    acquisition: Option<std::thread::JoinHandle<Option<()>>>,
    /// The measurement thread; yields the pieces published.
    worker: Option<std::thread::JoinHandle<Option<u64>>>,
    /// Server, heartbeat, watchdog: they end with `shutdown`.
    tasks: Vec<tokio::task::JoinHandle<()>>,
    /// Drain and grace times.
    service: ServiceConfig,
    /// Results to the plant's MQTT broker, where `[mqtt]` is configured.
    mqtt: Option<crate::plant::mqtt::MqttForwarder>,
    /// The last published piece's view.
    last_view: evidence::LastView,
    /// The evidence writer, with `[evidence]`; ends after the worker.
    evidence_writer: Option<std::thread::JoinHandle<()>>,
}

impl Daemon {
    /// Binds the Modbus port and starts every task. Call inside a tokio runtime.
    pub async fn start(config: &DaemonConfig, options: RunOptions) -> Result<Self, DaemonError> {
        let (factory, intrinsics) = acquisition::source_factory(config, options)?;
        let measurer = Measurer::new(&intrinsics, config.measure.settings.clone())?;
        let detail = DetailMeasurer::new(&intrinsics, config.measure.settings.clone())?;
        descriptor_budget(config)?;
        let (shared, journal) = line_state(config)?;
        let (listener, modbus_addr) = bind_modbus(&config.plc).await?;
        let web = match &config.web {
            Some(settings) => Some(crate::plant::web::WebServer::bind(settings.clone()).await?),
            None => None,
        };
        let opcua = match &config.opcua {
            Some(settings) => Some(crate::opcua::OpcUaServer::bind(settings.clone()).await?),
            None => None,
        };
        let shutdown = CancellationToken::new();
        let supervision = Supervision {
            stopper: Stopper(Arc::new(watch::channel(None).0)),
            health: Arc::new(Health::default()),
            shared: shared.clone(),
        };
        let queue = Arc::new(FrameQueue::new(config.pipeline.channel_capacity));
        let judge = Judge::new(
            supervision.health.clone(),
            queue.clone(),
            Duration::from_secs_f64(config.service.stuck_after_s),
        );
        let tasks = spawn_tasks(&config.plc, listener, &shared, judge, &shutdown);
        let mut daemon = Self {
            modbus_addr,
            http_addr: web.as_ref().map(|web| web.addr()),
            opcua_addr: opcua.as_ref().map(|server| server.addr()),
            shared,
            results: broadcast::channel(4096).0,
            acquisition_stop: shutdown.child_token(),
            shutdown,
            supervision,
            queue,
            frame_latency_us: worker::latency_window(),
            acquisition: None,
            worker: None,
            tasks,
            service: config.service,
            mqtt: None,
            last_view: Default::default(),
            evidence_writer: None,
        };
        if let (Some(settings), Some(journal)) = (&config.mqtt, &journal) {
            let wake = daemon.results.subscribe();
            daemon.mqtt = Some(crate::plant::mqtt::spawn(
                settings.clone(),
                journal.store(),
                wake,
            )?);
        }
        if let Some(web) = web {
            daemon.spawn_web(web);
        }
        if let Some(server) = opcua {
            let pieces = daemon.results.subscribe();
            let tasks = server.spawn(
                daemon.shared.clone(),
                pieces,
                |piece: &PublishedPiece| piece.published,
                daemon.shutdown.clone(),
            );
            match tasks {
                Ok(tasks) => daemon.tasks.extend(tasks),
                Err(err) => {
                    daemon.shutdown.cancel();
                    return Err(err.into());
                }
            }
        }
        if let Err(err) =
            daemon.start_threads(config, (measurer, detail), factory, options, journal)
        {
            daemon.acquisition_stop.cancel();
            daemon.queue.close();
            daemon.shutdown.cancel();
            return Err(err);
        }
        if let Some(master) = &config.measure.master {
            tracing::info!(master = %master.written.display(), "applying the master's correction (teach-master)");
        }
        let provenance = worker::provenance(config);
        tracing::info!(master = ?provenance.master, calibration = ?provenance.calibration, "measuring with");
        let http = daemon.http_addr.map(|addr| addr.to_string());
        let opcua = daemon.opcua_addr.map(|addr| addr.to_string());
        tracing::info!(modbus = %modbus_addr, http, opcua, source = %describe(&config.source), recipe = config.recipe.id, "treadgauge running");
        Ok(daemon)
    }

    /// Starts the acquisition and measurement threads.
    fn start_threads(
        &mut self,
        config: &DaemonConfig,
        (measurer, detail): (Measurer, DetailMeasurer),
        factory: acquisition::SourceFactory,
        options: RunOptions,
        journal: Option<journal::StoreJournal>,
    ) -> Result<(), DaemonError> {
        let gap_after = match options.inject_fault {
            Some(InjectedFault::SourceGapAfter(n)) => Some(n),
            _ => None,
        };
        self.acquisition = Some(acquisition::spawn(
            factory,
            self.queue.clone(),
            self.acquisition_stop.clone(),
            self.supervision.clone(),
            gap_after,
        )?);
        let drift = config
            .measure
            .belt
            .as_ref()
            .and_then(|reference| DriftWatch::new(reference, config.drift));
        let inspector = Inspector::new(measurer, config.tracker, drift);
        let run_id: Arc<str> = match &journal {
            Some(journal) => journal.start_id().into(),
            None => crate::store::Run::new(env!("CARGO_PKG_VERSION")).id.into(),
        };
        let views = self.start_evidence(config, detail, journal.as_ref())?;
        if let (Some(journal), Some(retention)) = (
            &journal,
            config
                .store
                .as_ref()
                .and_then(|store| prune::retention(store, config.plc.fifo_depth)),
        ) {
            let pruner = prune::Pruner {
                journal: journal.clone(),
                retention,
                sinks: prune::sinks(config.mqtt.as_ref()),
                mqtt: self.mqtt.as_ref().map(|mqtt| mqtt.link()),
                shutdown: self.shutdown.clone(),
            };
            self.tasks.push(tokio::spawn(pruner.run()));
        }
        if let Some(journal) = &journal {
            let retrier = retry_spill(journal.clone(), self.shared.clone(), self.shutdown.clone());
            self.tasks.push(tokio::spawn(retrier));
        }
        let links = worker::Links {
            shared: self.shared.clone(),
            results: self.results.clone(),
            health: self.supervision.health.clone(),
            frame_latency_us: self.frame_latency_us.clone(),
            journal,
            run_id,
            provenance: worker::provenance(config),
            views,
        };
        let settings = worker::WorkerSettings {
            max_pieces: options.max_pieces,
            frame_budget: Duration::from_millis(config.service.frame_budget_ms),
            inject_fault: options.inject_fault,
            lost_frames: config.tracker.lost_frames,
        };
        self.worker = Some(worker::spawn(
            inspector,
            links,
            self.queue.clone(),
            settings,
            self.supervision.clone(),
        )?);
        Ok(())
    }

    /// The last piece's view, and with `[evidence]` the writer that keeps failed ones.
    fn start_evidence(
        &mut self,
        config: &DaemonConfig,
        measurer: DetailMeasurer,
        journal: Option<&journal::StoreJournal>,
    ) -> Result<evidence::Views, DaemonError> {
        let writer = match &config.evidence {
            Some(evidence) => Some(evidence::start(evidence, journal.cloned()).map_err(
                |cause| DaemonError::Evidence {
                    dir: evidence.dir.clone(),
                    cause,
                },
            )?),
            None => None,
        };
        let queue = writer.map(|writer| {
            self.evidence_writer = Some(writer.thread);
            writer.queue
        });
        Ok(evidence::Views {
            last: self.last_view.clone(),
            measurer,
            evidence: queue,
        })
    }

    /// The last published piece with the frame, measurement and verdict it rests on (`None`
    /// before the first, or when that frame was no longer kept). Its
    /// [`PieceView::report_png`] renders the report picture in memory.
    pub fn last_piece_view(&self) -> Option<Arc<PieceView>> {
        self.last_view
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clone()
    }

    /// Where Modbus TCP is served.
    pub fn modbus_addr(&self) -> SocketAddr {
        self.modbus_addr
    }

    /// Where the status page is served (`None` without `[http]`).
    pub fn http_addr(&self) -> Option<SocketAddr> {
        self.http_addr
    }

    /// Where OPC UA is served, with `[opcua]`.
    pub fn opcua_addr(&self) -> Option<SocketAddr> {
        self.opcua_addr
    }

    /// Serves the status page until the final cancel; it subscribes before the worker starts.
    fn spawn_web(&mut self, web: crate::plant::web::WebServer) {
        let health = self.supervision.health.clone();
        let last = self.last_view.clone();
        let picture = move || {
            let view = last.lock().unwrap_or_else(|p| p.into_inner()).clone()?;
            view.report_png().ok()
        };
        let state = crate::plant::web::WebState {
            line: self.shared.clone(),
            pieces: self.results.subscribe(),
            piece_view: |piece: &PublishedPiece| crate::plant::web::PieceSeen {
                record: piece.record.clone(),
                verdict_latency_ms: piece.after_last_frame_ms,
            },
            frame_latencies_us: self.frame_latency_us.clone(),
            frames_measured: Arc::new(move || health.measured.load(Ordering::SeqCst)),
            picture: Some(Arc::new(picture)),
            metrics: Default::default(),
        };
        if let Some(mqtt) = &self.mqtt {
            state.metrics.watch_mqtt(mqtt.link());
        }
        let serving = web.serve_apart(state, self.shutdown.clone());
        self.tasks.push(tokio::spawn(serving));
    }

    /// The line state.
    pub fn line(&self) -> &SharedLine {
        &self.shared
    }

    /// The MQTT link's state (connected, backlog), where `[mqtt]` is configured.
    pub fn mqtt(&self) -> Option<crate::plant::mqtt::MqttLink> {
        self.mqtt.as_ref().map(|m| m.link())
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
        self.supervision.health.measured.load(Ordering::SeqCst)
    }

    /// Frames the worker took off the channel so far (measured, skipped or refused).
    pub fn frames_taken(&self) -> u64 {
        self.supervision.health.taken.load(Ordering::SeqCst)
    }

    /// Holds `Some` once the daemon asks to be stopped by itself: `--max-pieces` reached, the
    /// source finished, or a task failed. The caller then calls [`Daemon::stop`].
    pub fn stop_reason(&self) -> watch::Receiver<Option<StopReason>> {
        self.supervision.stopper.0.subscribe()
    }

    /// Stops the daemon (see the module doc) and returns the number of pieces published.
    pub async fn shutdown(self) -> u64 {
        self.stop().await.pieces
    }

    /// Stops acquisition, lets the worker finish the frames in the channel and the pieces in
    /// flight (waiting for a stuck one only so long, which then counts as a failure), serves
    /// Modbus while results wait for the PLC's acknowledgement (up to `service.drain_s`), then
    /// ends every task.
    pub async fn stop(mut self) -> StopOutcome {
        self.acquisition_stop.cancel();
        let threads = (self.acquisition.take(), self.worker.take());
        let queue = self.queue.clone();
        let supervision = self.supervision.clone();
        let worker_grace = Duration::from_millis(self.service.frame_budget_ms)
            + Duration::from_secs_f64(self.service.stuck_after_s);
        let pieces = tokio::task::spawn_blocking(move || {
            join_threads(threads, &queue, worker_grace, &supervision)
        })
        .await
        .unwrap_or(0);
        if let Some(writer) = self.evidence_writer.take() {
            // The worker has ended, so the writer's queue is closed: it ends once written.
            let _ = tokio::task::spawn_blocking(move || {
                if join_within(&writer, ACQUISITION_GRACE) {
                    let _ = writer.join();
                }
            })
            .await;
        }
        // The MQTT link delivers what waits (bounded) while Modbus drains.
        let mqtt = self.mqtt.take();
        let (unacknowledged, ()) = tokio::join!(self.drain(), async {
            if let Some(mqtt) = mqtt {
                mqtt.stop().await;
            }
        });
        self.shutdown.cancel();
        for task in self.tasks.drain(..) {
            let abort = task.abort_handle();
            if tokio::time::timeout(TASKS_GRACE, task).await.is_err() {
                abort.abort();
            }
        }
        let reason = self.supervision.stopper.reason();
        tracing::info!(pieces, unacknowledged, "treadgauge stopped");
        StopOutcome {
            pieces,
            reason,
            unacknowledged,
        }
    }

    /// Serves on while results wait for acknowledgement, `service.drain_s` at most; returns how
    /// many still wait. After a failure it serves the whole drain time, so that the PLC reads
    /// the error code before the connection drops.
    async fn drain(&self) -> usize {
        let deadline = Instant::now() + Duration::from_secs_f64(self.service.drain_s);
        let waiting = || self.shared.with(|m| m.buffered_count());
        if matches!(
            self.supervision.stopper.reason(),
            Some(StopReason::Failed { .. })
        ) {
            tokio::time::sleep_until(deadline.into()).await;
        }
        if waiting() > 0 {
            tracing::info!(
                waiting = waiting(),
                drain_s = self.service.drain_s,
                "serving on until the PLC acknowledges the results left"
            );
        }
        while waiting() > 0 && Instant::now() < deadline {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        let left = waiting();
        if left > 0 {
            tracing::warn!(left, "drain time over: results left unacknowledged");
        }
        left
    }
}

/// The acquisition and measurement threads (the latter yields the pieces published).
type Threads = (
    Option<std::thread::JoinHandle<Option<()>>>,
    Option<std::thread::JoinHandle<Option<u64>>>,
);

/// Joins acquisition (bounded), closes the channel, joins the worker within `worker_grace`;
/// a worker that does not end in time is recorded as failed. Returns the pieces published.
fn join_threads(
    (acquisition, worker): Threads,
    queue: &FrameQueue<Acquired>,
    worker_grace: Duration,
    supervision: &Supervision,
) -> u64 {
    if let Some(acquisition) = acquisition
        && join_within(&acquisition, ACQUISITION_GRACE)
    {
        let _ = acquisition.join();
    }
    queue.close();
    let Some(worker) = worker else { return 0 };
    if !join_within(&worker, worker_grace) {
        let message = format!(
            "did not finish within {} s at the stop",
            worker_grace.as_secs()
        );
        supervise::fail(supervision, "measure", message);
        return 0;
    }
    worker.join().ok().flatten().unwrap_or(0)
}

/// Waits up to `grace` for a thread to finish; true when it has.
fn join_within<T>(thread: &std::thread::JoinHandle<T>, grace: Duration) -> bool {
    let deadline = Instant::now() + grace;
    while !thread.is_finished() {
        if Instant::now() >= deadline {
            return false;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    true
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

/// The line state, with the recipe of the configuration in force, resumed from the result
/// store where one is configured: the unacknowledged results shown again with their seqs, the
/// numbering continued, the PLC's control state back.
fn line_state(
    config: &DaemonConfig,
) -> Result<(SharedLine, Option<journal::StoreJournal>), DaemonError> {
    let is_replay = matches!(config.source, Source::Replay(_));
    let epoch = Instant::now();
    let settings = LineSettings {
        fifo_depth: config.plc.fifo_depth,
        read_only: config.plc.holding_read_only,
        plc_heartbeat_timeout_ms: config.plc.plc_heartbeat_timeout_ms,
        buffered: config.plc.buffered,
        replay: is_replay,
        version: version(),
    };
    let mut line = Line::new(settings, Some(config.recipe.clone()), 0);
    let journal = match &config.store {
        Some(settings) => {
            let path = &settings.path;
            let (store, restored) = crate::store::ResultStore::open_with_spill(
                path,
                env!("CARGO_PKG_VERSION"),
                config.plc.fifo_depth,
                settings.spill_results,
            )?;
            for warning in &restored.warnings {
                tracing::error!("{warning}");
                if matches!(
                    warning,
                    crate::store::StoreWarning::ResultsLost { .. }
                        | crate::store::StoreWarning::MovedAside { .. }
                ) {
                    line.raise_store_loss();
                }
            }
            let waiting = restored.line.waiting.len();
            line.restore(restored.line);
            tracing::info!(
                store = %path.display(),
                waiting,
                next_seq = line.prepare(Default::default()).seq,
                "result store opened: unacknowledged results restored"
            );
            Some(journal::StoreJournal::new(store, settings.spill_results))
        }
        None => {
            tracing::warn!(
                "no [store] in the configuration: results live in memory only, a restart \
                 loses the unacknowledged ones"
            );
            None
        }
    };
    let shared = SharedLine {
        line: Arc::new(Mutex::new(line)),
        epoch,
        journal: journal.clone().map(|j| Arc::new(j) as Arc<dyn LineJournal>),
    };
    Ok((shared, journal))
}

/// The connection caps checked against the process's descriptor limit (raised if it can be).
fn descriptor_budget(config: &DaemonConfig) -> Result<(), DaemonError> {
    let http = config
        .web
        .as_ref()
        .map_or(0, |web| web.limits.max_connections);
    let budget = descriptors::ensure(config.plc.max_connections, http)?;
    if let (Some(from), Some(to)) = (budget.raised_from, budget.limit) {
        tracing::info!(
            from,
            to,
            needed = budget.needed,
            "raised the open-file limit"
        );
    }
    Ok(())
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

/// The tokio tasks, all ended by `shutdown`: the Modbus server, the heartbeat and the
/// systemd watchdog.
fn spawn_tasks(
    plc: &PlcConfig,
    listener: tokio::net::TcpListener,
    shared: &SharedLine,
    judge: Judge,
    shutdown: &CancellationToken,
) -> Vec<tokio::task::JoinHandle<()>> {
    let server_settings = ServerSettings {
        unit_ids: plc.unit_ids.clone(),
        max_connections: plc.max_connections,
        idle_timeout: Duration::from_secs(plc.idle_timeout_s.max(1)),
        word_order: plc.word_order,
    };
    vec![
        tokio::spawn(crate::plc::server::serve(
            listener,
            shared.clone(),
            server_settings,
            shutdown.clone().cancelled_owned(),
        )),
        tokio::spawn(heartbeat(shared.clone(), shutdown.clone())),
        tokio::spawn(health::watchdog(judge, shutdown.clone())),
        tokio::spawn(notify_status::report(shared.clone(), shutdown.clone())),
    ]
}

/// Every second: writes what waits in the store's spill (a store that could not write may
/// write again while no piece comes to try it), and puts the store's state into the PLC's
/// diagnostic flags.
async fn retry_spill(
    journal: journal::StoreJournal,
    shared: SharedLine,
    shutdown: CancellationToken,
) {
    let mut tick = tokio::time::interval(Duration::from_secs(1));
    loop {
        tokio::select! {
            _ = shutdown.cancelled() => return,
            _ = tick.tick() => {}
        }
        let retried = journal.clone();
        let _ = tokio::task::spawn_blocking(move || retried.retry()).await;
        shared.with(|m| journal.show_health(m));
    }
}

/// Advances the line's heartbeat every 100 ms.
async fn heartbeat(shared: SharedLine, shutdown: CancellationToken) {
    let mut tick = tokio::time::interval(Duration::from_millis(100));
    loop {
        tokio::select! {
            _ = shutdown.cancelled() => return,
            _ = tick.tick() => {}
        }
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
