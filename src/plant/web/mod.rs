//! The read-only status page, `/metrics` and `/api/results` (issue 14, point 5): an axum
//! server on the daemon's tokio runtime. It reads the line state (live state), the result
//! store (or, without one, the pieces it saw on the daemon's broadcast) and the daemon's frame
//! latencies; it writes nothing anywhere (GET and HEAD only; any other method is 405).
//!
//! Routes: `/` (HTML, refreshes itself), `/api/status` (JSON), `/api/results?limit=N` (JSON
//! array of [`ResultRecord`], newest first), `/metrics` (Prometheus / OpenMetrics text),
//! `/last.png` (the last piece's report picture), `/chart/<dimension>.png` (I-MR chart).
//! SQLite reads and PNG encoding run on the page's one background thread, never on the
//! runtime's threads.
//!
//! It knows nothing of the daemon or the configuration: the daemon hands it a
//! [`WebSettings`] and a [`WebState`] and spawns [`WebServer::serve`].

mod background;
mod cache;
mod feed;
mod listener;
mod live;
mod metrics;
mod page;
mod picture;
mod profile_picture;
mod results;
mod routes;
mod shared;

use std::collections::VecDeque;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use tokio::sync::broadcast;
use tokio_util::sync::CancellationToken;

use crate::line::SharedLine;
use crate::store::ResultRecord;

pub use listener::HttpLimits;
pub use live::{LiveState, ShiftSummary};
pub use metrics::Metrics;
pub use picture::LastPicture;

/// Most records `/api/results` returns at once (and the in-memory ring keeps).
pub const MAX_LIMIT: usize = 1000;
/// Records `/api/results` returns without `limit`, and the page's table shows.
pub const DEFAULT_LIMIT: usize = 50;

/// What the status page is told by the configuration (`[http]`).
#[derive(Debug, Clone)]
pub struct WebSettings {
    /// The address to listen on (`127.0.0.1:8080`; port 0 picks one).
    pub bind: String,
    /// The shift the pass rate and Cpk are computed over: the pieces of the last this long.
    pub shift: Duration,
    /// The page reloads itself this often (0: never).
    pub refresh_s: u32,
    /// The result store to read; `None`: the pieces seen since the start, in memory.
    pub store: Option<PathBuf>,
    /// The master in force, for the page's "master and its age".
    pub master: Option<MasterInfo>,
    /// What a peer may hold and ask of the server.
    pub limits: HttpLimits,
}

/// The taught master the daemon applies.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MasterInfo {
    /// Its file, as configured.
    pub file: String,
    /// When it was taught, UTC RFC 3339 (`None`: the file does not say).
    pub taught_utc: Option<String>,
}

/// One published piece as the status page needs it.
#[derive(Debug, Clone)]
pub struct PieceSeen {
    /// The history's record.
    pub record: Arc<ResultRecord>,
    /// From the last frame the piece was seen in to its verdict in the registers, ms.
    pub verdict_latency_ms: f64,
}

/// What the daemon lends the server: all read-only views of state the daemon owns.
pub struct WebState<P> {
    /// The line state (camera, PLC link, measuring, recipe, counters).
    pub line: SharedLine,
    /// Every published piece, subscribed before the worker starts.
    pub pieces: broadcast::Receiver<P>,
    /// How to read a broadcast piece.
    pub piece_view: fn(&P) -> PieceSeen,
    /// Acquisition-to-measured times of recent frames, µs, newest last.
    pub frame_latencies_us: Arc<Mutex<VecDeque<u32>>>,
    /// Frames measured so far: one latency is pushed per frame measured.
    pub frames_measured: Arc<dyn Fn() -> u64 + Send + Sync>,
    /// The last piece's report picture, where the daemon can render one.
    pub picture: Option<Arc<dyn LastPicture>>,
    /// Gauges other links set (the MQTT backlog).
    pub metrics: Metrics,
}

/// A bind failure: the address and why.
#[derive(Debug, thiserror::Error)]
#[error("http.bind {addr}: {cause}")]
pub struct BindError {
    /// The address.
    pub addr: String,
    pub cause: std::io::Error,
}

/// The server, bound and not yet serving.
pub struct WebServer {
    listener: tokio::net::TcpListener,
    addr: SocketAddr,
    settings: WebSettings,
}

impl WebServer {
    /// Binds `settings.bind`; a failure names the address.
    pub async fn bind(settings: WebSettings) -> Result<Self, BindError> {
        let failed = |cause| BindError {
            addr: settings.bind.clone(),
            cause,
        };
        let listener = tokio::net::TcpListener::bind(&settings.bind)
            .await
            .map_err(failed)?;
        let addr = listener.local_addr().map_err(failed)?;
        Ok(Self {
            listener,
            addr,
            settings,
        })
    }

    /// Where it listens (the port picked, for port 0).
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Serves as [`Self::serve`] does, on a thread of its own with a single-threaded runtime,
    /// so that whatever the page is asked its tasks never queue in front of the Modbus
    /// server's on the daemon's runtime: the kernel shares the cores between the two. The
    /// future resolves when the page has stopped. If the thread or its runtime cannot be had,
    /// that is logged and the daemon goes on without its page.
    pub fn serve_apart<P: Clone + Send + 'static>(
        self,
        state: WebState<P>,
        shutdown: CancellationToken,
    ) -> impl std::future::Future<Output = ()> + Send + 'static {
        let (stopped, has_stopped) = tokio::sync::oneshot::channel::<()>();
        let (addr, settings) = (self.addr, self.settings);
        let listener = self.listener.into_std();
        let spawned = std::thread::Builder::new()
            .name("status-page".to_owned())
            .spawn(move || {
                let runtime = tokio::runtime::Builder::new_current_thread()
                    .enable_all()
                    .build();
                let served = runtime.and_then(|runtime| {
                    runtime.block_on(async move {
                        let listener = tokio::net::TcpListener::from_std(listener?)?;
                        let server = Self {
                            listener,
                            addr,
                            settings,
                        };
                        server.serve(state, shutdown).await;
                        Ok(())
                    })
                });
                if let Err(err) = served {
                    tracing::error!(%addr, error = %err, "the status page could not start");
                }
                drop(stopped);
            });
        if let Err(err) = &spawned {
            tracing::error!(%addr, error = %err, "the status page could not start a thread");
        }
        async move {
            if spawned.is_ok() {
                let _ = has_stopped.await;
            }
        }
    }

    /// Serves until `shutdown` is cancelled, within the settings' [`HttpLimits`]; follows the
    /// broadcast meanwhile. A failed accept is logged (once per interval) and serving goes on
    /// after a back-off.
    pub async fn serve<P: Clone + Send + 'static>(
        self,
        state: WebState<P>,
        shutdown: CancellationToken,
    ) {
        let shared = Arc::new(shared::Shared::new(&self.settings, &state));
        let feed = tokio::spawn(feed::follow(
            shared.clone(),
            state.pieces,
            state.piece_view,
            shutdown.clone(),
        ));
        let router = routes::router(shared);
        listener::serve(
            self.listener,
            router,
            self.settings.limits,
            shutdown.clone(),
        )
        .await;
        let _ = feed.await;
    }
}
