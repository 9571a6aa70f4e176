//! Results to the plant's MQTT broker, store-and-forward (issue 14, point 4).
//!
//! Every result the store holds goes out as JSON (the history's object plus `line` and
//! `station`) on `treadgauge/<line>/<station>/result` at QoS 1, in id order (so in seq order
//! within a start); `treadgauge/<line>/<station>/status` is retained: `online` at each
//! connection, `offline` at a clean stop and as the broker's last will. The store is the
//! queue: the `mqtt` row of `sink_cursors` holds the newest result the broker acknowledged
//! (with all before it), results made while the broker is away wait in the store and go out
//! in order when it is back. A sink new to a store starts at its newest row (the history
//! already there is not sent). What can arrive twice, and how a consumer drops it: see
//! [`forward`]'s doc and `docs/operations.md` ("Results to the plant").
//!
//! Retention never prunes a result above the cursor, except, with `[mqtt] max_backlog_rows`,
//! the oldest past that many: they are counted in the store's `losses` (`mqtt_backlog`) and
//! in [`MqttLink::dropped`] (`src/store/retain.rs`).
//!
//! [`spawn`] starts the forwarder task; [`MqttLink`] shows its state (connected, backlog,
//! dropped) to the status page and `/metrics`; [`MqttForwarder::stop`] ends it cleanly.

mod forward;
mod message;
mod settings;

use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;

use tokio::sync::broadcast;
use tokio_util::sync::CancellationToken;

use crate::store::{ResultStore, StoreError, StoreReader};
use forward::{Forwarder, LinkState};

pub use forward::SINK;
pub use message::{Status, result_payload};
pub use settings::{
    Broker, Credentials, DEFAULT_PORT, DEFAULT_TLS_PORT, MqttSettings, MqttSettingsError, Secret,
    TlsFiles, check_topic_level, tls_config,
};

/// Longest wait at a stop beyond the drain time: the `offline` status and the DISCONNECT.
const STOP_GRACE: Duration = Duration::from_secs(3);

/// A read-only view of the link, cheap to clone: for the status page and `/metrics`.
#[derive(Debug, Clone)]
pub struct MqttLink {
    state: Arc<LinkState>,
    broker: String,
}

impl MqttLink {
    /// Connected to the broker now (CONNACK received, connection not lost since).
    pub fn connected(&self) -> bool {
        self.state.connected.load(Ordering::SeqCst)
    }

    /// Results in the store not yet acknowledged by the broker (as of the forwarder's last
    /// look at the store: at every result published and every second).
    pub fn backlog(&self) -> u64 {
        self.state.backlog.load(Ordering::SeqCst)
    }

    /// The row id of the newest result delivered with every older one.
    pub fn delivered_id(&self) -> i64 {
        self.state.delivered.load(Ordering::SeqCst)
    }

    /// The broker, as `mqtt://HOST:PORT` (no credentials).
    pub fn broker(&self) -> &str {
        &self.broker
    }

    /// Results pruned before the broker acknowledged them (the backlog past
    /// `[mqtt] max_backlog_rows`), in all the store's history (its `losses` table).
    pub fn dropped(&self) -> u64 {
        self.state.dropped.load(Ordering::SeqCst)
    }

    /// The pruner dropped `rows` undelivered results (and recorded them in `losses`).
    pub fn count_dropped(&self, rows: u64) {
        self.state.dropped.fetch_add(rows, Ordering::SeqCst);
    }
}

/// The running forwarder; dropping it asks the task to stop (without waiting).
#[derive(Debug)]
pub struct MqttForwarder {
    link: MqttLink,
    stop: CancellationToken,
    task: Option<tokio::task::JoinHandle<()>>,
    drain: Duration,
}

impl MqttForwarder {
    /// The link's state.
    pub fn link(&self) -> MqttLink {
        self.link.clone()
    }

    /// Delivers what waits for up to the drain time, publishes the `offline` status,
    /// disconnects, and stores the cursor; returns when the task has ended (bounded).
    pub async fn stop(mut self) {
        self.stop.cancel();
        if let Some(task) = self.task.take() {
            let abort = task.abort_handle();
            if tokio::time::timeout(self.drain + STOP_GRACE, task)
                .await
                .is_err()
            {
                tracing::warn!(broker = %self.link.broker, "MQTT: the link did not end in time");
                abort.abort();
            }
        }
    }
}

impl Drop for MqttForwarder {
    fn drop(&mut self) {
        self.stop.cancel();
    }
}

/// Starts the forwarder on the current tokio runtime: takes (or makes) the `mqtt` cursor in
/// `store`, opens a reader on the same file, and forwards every result committed after the
/// cursor. `wake` is any broadcast sent after each commit (the daemon's published pieces): it
/// only wakes the task, which also looks at the store every second.
pub fn spawn<T: Clone + Send + 'static>(
    settings: MqttSettings,
    store: Arc<Mutex<ResultStore>>,
    wake: broadcast::Receiver<T>,
) -> Result<MqttForwarder, StoreError> {
    let (delivered, path, run_id) = {
        let mut writer = store.lock().unwrap_or_else(PoisonError::into_inner);
        let delivered = writer.start_sink_cursor(SINK)?;
        (delivered, writer.path().to_owned(), writer.run().id.clone())
    };
    let reader = StoreReader::open(&path)?;
    let backlog = reader.count_after(delivered)?;
    let state = Arc::new(LinkState::default());
    state.backlog.store(backlog, Ordering::SeqCst);
    state
        .dropped
        .store(reader.backlog_dropped(SINK)?, Ordering::SeqCst);
    state.delivered.store(delivered, Ordering::SeqCst);
    let stop = CancellationToken::new();
    let drain = settings.drain;
    let link = MqttLink {
        state: state.clone(),
        broker: settings.broker.to_string(),
    };
    tracing::info!(
        broker = %settings.broker,
        topic = %settings.result_topic(),
        delivered_id = delivered,
        backlog,
        "MQTT: forwarding results from the store"
    );
    let forwarder = Forwarder {
        settings: Arc::new(settings),
        run_id,
        store,
        reader: Arc::new(Mutex::new(reader)),
        state,
        wake,
        stop: stop.clone(),
        delivered,
        saved: delivered,
        saved_at: tokio::time::Instant::now(),
        down_reported: false,
        wake_closed: false,
        deadline: None,
    };
    Ok(MqttForwarder {
        link,
        stop,
        task: Some(tokio::spawn(forwarder.run())),
        drain,
    })
}
