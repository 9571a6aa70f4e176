//! The forwarder: one tokio task that reads results from the store (read-only, its own
//! connection) in id order and publishes them at QoS 1, and moves the `mqtt` delivery cursor
//! only over results the broker has acknowledged (PUBACK), every older one acknowledged too.
//!
//! Each connection gets a fresh rumqttc client and event loop, with a clean session; the event
//! loop runs in its own task, so no connect or read is ever cut short by a wake-up. rumqttc's own
//! re-publication of unacknowledged packets is not relied on (with a clean session it drops
//! them at the next CONNACK anyway): after a reconnection the forwarder publishes again from
//! the cursor, so a result is sent a second time only when it was in flight when the
//! connection broke, and a duplicate reaches subscribers only if the broker had taken it but
//! its PUBACK was lost. The worker is never waited for: reads use the reader's own
//! connection, and the cursor is written through the store's mutex in a blocking task, at
//! most once a second and at the end, never across an `.await`.
//!
//! Past `[mqtt] max_backlog_rows` retention drops the oldest undelivered results; it never
//! drops one the forwarder has read to send: before each read the forwarder claims every row
//! above its cursor, after it the rows it read ([`ResultStore::claim_for_sink`], under the
//! store's mutex, so a drop is either committed before the read, which then does not see the
//! row, or held back), and it lets them go when a connection ends. So a dropped result is
//! never sent, and the count in `losses` is exact.

use std::collections::{BTreeSet, HashMap, VecDeque};
use std::sync::atomic::{AtomicBool, AtomicI64, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;

use rumqttc::{
    AsyncClient, ConnectReturnCode, ConnectionError, Event, EventLoop, LastWill, MqttOptions,
    Outgoing, Packet, QoS, TlsConfiguration, Transport,
};
use tokio::sync::{broadcast, mpsc};
use tokio::time::{Instant, sleep_until};
use tokio_util::sync::CancellationToken;

use super::message::{Status, result_payload};
use super::settings::MqttSettings;
use crate::store::{ResultRecord, ResultStore, StoreReader};

/// The `sink_cursors` row of this link.
pub const SINK: &str = "mqtt";
/// Results published and not yet acknowledged, at most: what a lost connection can leave in
/// doubt.
const WINDOW: usize = 16;
/// Results read from the store at once.
const READ_BATCH: usize = 64;
/// rumqttc's request channel: room for a full window, the status and the DISCONNECT.
const REQUESTS: usize = WINDOW + 8;
/// The store is read this often even without a wake-up (a lagged broadcast).
const POLL_EVERY: Duration = Duration::from_secs(1);
/// The cursor is written at most this often (and at the end).
const SAVE_EVERY: Duration = Duration::from_secs(1);
/// First and longest wait between connection attempts (doubling).
const RETRY_FIRST: Duration = Duration::from_millis(250);
const RETRY_MAX: Duration = Duration::from_secs(5);
/// Longest wait for the `offline` status's PUBACK and the DISCONNECT at the end.
const GOODBYE: Duration = Duration::from_secs(1);

/// What the link shows to the status page and `/metrics`.
#[derive(Debug, Default)]
pub(super) struct LinkState {
    pub connected: AtomicBool,
    pub backlog: AtomicU64,
    pub delivered: AtomicI64,
    /// Results pruned before the broker took them (past `[mqtt] max_backlog_rows`), in all the
    /// store's history: from its `losses` at the start, counted up by the pruner since.
    pub dropped: AtomicU64,
}

/// Why a connection ended.
enum Ended {
    /// The stop is done (delivered, or its time is over).
    Finished,
    /// The broker could not be reached or the connection broke.
    Lost { why: String, was_connected: bool },
}

/// What a PUBLISH handed to rumqttc was.
#[derive(Debug, Clone, Copy)]
enum Sent {
    Result(i64),
    Status,
}

/// One connection's bookkeeping.
struct Session {
    client: AsyncClient,
    events: mpsc::Receiver<Result<Event, ConnectionError>>,
    /// The event loop's task, aborted with the session.
    driver: tokio::task::JoinHandle<()>,
    connected: bool,
    /// Read from the store, not yet published.
    to_send: VecDeque<ResultRecord>,
    /// The newest id read.
    last_read: i64,
    /// The last read found nothing more, and nothing has woken the forwarder since.
    drained: bool,
    /// Handed to rumqttc, packet id not yet known (rumqttc assigns ids in request order).
    awaiting_pkid: VecDeque<Sent>,
    by_pkid: HashMap<u16, Sent>,
    /// Results published and not yet acknowledged.
    unacked: BTreeSet<i64>,
    highest_sent: i64,
    status_acked: bool,
    disconnected: bool,
}

impl Drop for Session {
    fn drop(&mut self) {
        self.driver.abort();
    }
}

/// The forwarder task's state.
pub(super) struct Forwarder<T> {
    pub settings: Arc<MqttSettings>,
    pub run_id: String,
    pub store: Arc<Mutex<ResultStore>>,
    pub reader: Arc<Mutex<StoreReader>>,
    pub state: Arc<LinkState>,
    pub wake: broadcast::Receiver<T>,
    pub stop: CancellationToken,
    /// The newest result acknowledged with every older one.
    pub delivered: i64,
    /// What the store's cursor holds.
    pub saved: i64,
    pub saved_at: Instant,
    /// A failure to connect was logged and no connection has been made since.
    pub down_reported: bool,
    /// The broadcast ended: the store is polled only.
    pub wake_closed: bool,
    /// Set at the stop: deliver until then, then say `offline`.
    pub deadline: Option<Instant>,
}

impl<T: Clone + Send + 'static> Forwarder<T> {
    /// Connects, forwards, reconnects, until the stop is done.
    pub async fn run(mut self) {
        let mut retry = RETRY_FIRST;
        loop {
            match self.connection().await {
                Ended::Finished => break,
                Ended::Lost { why, was_connected } => {
                    if was_connected {
                        retry = RETRY_FIRST;
                    }
                    // What the lost session had read is not in hand any more.
                    self.claim(self.delivered).await;
                    self.went_down(&why, was_connected);
                    if !self.wait_retry(retry).await {
                        break;
                    }
                    retry = (retry * 2).min(RETRY_MAX);
                }
            }
        }
        self.save(true).await;
        self.claim(self.delivered).await;
        self.state.connected.store(false, Ordering::SeqCst);
    }

    /// Tells retention that the rows up to `through` are in hand ([`ResultStore::claim_for_sink`]).
    async fn claim(&self, through: i64) {
        let store = self.store.clone();
        let claimed = tokio::task::spawn_blocking(move || {
            let mut store = store.lock().unwrap_or_else(PoisonError::into_inner);
            store.claim_for_sink(SINK, through);
        })
        .await;
        if let Err(err) = claimed {
            tracing::error!("MQTT: the store could not be told what is in hand: {err}");
        }
    }

    fn options(&self) -> MqttOptions {
        let s = &self.settings;
        let mut options = MqttOptions::new(&s.client_id, &s.broker.host, s.broker.port);
        options
            .set_keep_alive(s.keep_alive)
            .set_clean_session(true)
            .set_max_packet_size(1 << 20, 1 << 20)
            .set_last_will(LastWill::new(
                s.status_topic(),
                Status::now(false, &self.run_id).payload(),
                QoS::AtLeastOnce,
                true,
            ));
        if let Some(credentials) = &s.credentials {
            options.set_credentials(&credentials.username, credentials.password.expose());
        }
        if let Some(tls) = &s.tls {
            options.set_transport(Transport::tls_with_config(TlsConfiguration::Rustls(
                tls.clone(),
            )));
        }
        options
    }

    /// One connection: from the attempt to its loss or the end of the stop.
    async fn connection(&mut self) -> Ended {
        let (client, event_loop) = AsyncClient::new(self.options(), REQUESTS);
        let (events_tx, events) = mpsc::channel(64);
        let mut s = Session {
            client,
            events,
            driver: tokio::spawn(drive(event_loop, events_tx)),
            connected: false,
            to_send: VecDeque::new(),
            last_read: self.delivered,
            drained: false,
            awaiting_pkid: VecDeque::new(),
            by_pkid: HashMap::new(),
            unacked: BTreeSet::new(),
            highest_sent: self.delivered,
            status_acked: false,
            disconnected: false,
        };
        let mut tick = tokio::time::interval(POLL_EVERY);
        loop {
            if s.connected {
                self.fill(&mut s).await;
            }
            if let Some(deadline) = self.deadline {
                let all_out = s.to_send.is_empty() && s.drained && s.unacked.is_empty();
                if s.connected && (all_out || Instant::now() >= deadline) {
                    self.goodbye(&mut s).await;
                    return Ended::Finished;
                }
            }
            let deadline = self.deadline;
            tokio::select! {
                event = s.events.recv() => match event {
                    Some(Ok(event)) => self.on_event(&mut s, event),
                    Some(Err(err)) => return Ended::Lost {
                        why: describe(&err),
                        was_connected: s.connected,
                    },
                    None => return Ended::Lost {
                        why: "the MQTT event loop ended".into(),
                        was_connected: s.connected,
                    },
                },
                woken = self.wake.recv(), if !self.wake_closed => {
                    self.wake_closed = matches!(woken, Err(broadcast::error::RecvError::Closed));
                    s.drained = false;
                }
                _ = tick.tick() => {
                    s.drained = false;
                    self.save(false).await;
                }
                _ = self.stop.cancelled(), if deadline.is_none() => {
                    self.deadline = Some(Instant::now() + self.settings.drain);
                    s.drained = false;
                }
                // The stop's time is over: without a connection that is the end; with one,
                // the loop's top says goodbye.
                _ = sleep_until(deadline.unwrap_or_else(Instant::now)), if deadline.is_some() => {
                    if !s.connected {
                        return Ended::Finished;
                    }
                }
            }
        }
    }

    /// Reads what waits and publishes it, up to the window.
    async fn fill(&mut self, s: &mut Session) {
        while s.unacked.len() < WINDOW {
            if s.to_send.is_empty() {
                if s.drained {
                    return;
                }
                let Some(batch) = self.read(s.last_read).await else {
                    s.drained = true;
                    return;
                };
                s.drained = batch.len() < READ_BATCH;
                if let Some(last) = batch.last() {
                    s.last_read = last.id;
                }
                s.to_send.extend(batch);
            }
            let Some(record) = s.to_send.pop_front() else {
                return;
            };
            let settings = &self.settings;
            let payload = result_payload(&settings.line, &settings.station, &record);
            let topic = settings.result_topic();
            if s.client
                .try_publish(topic, QoS::AtLeastOnce, false, payload)
                .is_err()
            {
                // The request channel is full: go on after the next event.
                s.to_send.push_front(record);
                return;
            }
            s.awaiting_pkid.push_back(Sent::Result(record.id));
            s.unacked.insert(record.id);
            s.highest_sent = s.highest_sent.max(record.id);
        }
    }

    fn on_event(&mut self, s: &mut Session, event: Event) {
        match event {
            Event::Incoming(Packet::ConnAck(_)) => {
                s.connected = true;
                self.came_up();
                let status = Status::now(true, &self.run_id).payload();
                let topic = self.settings.status_topic();
                if s.client
                    .try_publish(topic, QoS::AtLeastOnce, true, status)
                    .is_ok()
                {
                    s.awaiting_pkid.push_back(Sent::Status);
                }
            }
            Event::Outgoing(Outgoing::Publish(pkid)) => {
                if let Some(sent) = s.awaiting_pkid.pop_front() {
                    s.by_pkid.insert(pkid, sent);
                }
            }
            Event::Outgoing(Outgoing::Disconnect) => s.disconnected = true,
            Event::Incoming(Packet::PubAck(ack)) => match s.by_pkid.remove(&ack.pkid) {
                Some(Sent::Result(id)) => {
                    s.unacked.remove(&id);
                    let delivered = s.unacked.first().map_or(s.highest_sent, |first| first - 1);
                    if delivered > self.delivered {
                        self.delivered = delivered;
                        self.state.delivered.store(delivered, Ordering::SeqCst);
                    }
                    let _ =
                        self.state
                            .backlog
                            .fetch_update(Ordering::SeqCst, Ordering::SeqCst, |n| {
                                Some(n.saturating_sub(1))
                            });
                }
                Some(Sent::Status) => s.status_acked = true,
                None => {}
            },
            _ => {}
        }
    }

    /// The end of a stop while connected: the cursor, the retained `offline` status (waiting a
    /// moment for its PUBACK), and a clean DISCONNECT, so the broker does not send the will.
    async fn goodbye(&mut self, s: &mut Session) {
        self.save(true).await;
        let until = Instant::now() + GOODBYE;
        let offline = Status::now(false, &self.run_id).payload();
        if s.client
            .try_publish(
                self.settings.status_topic(),
                QoS::AtLeastOnce,
                true,
                offline,
            )
            .is_ok()
        {
            s.status_acked = false;
            s.awaiting_pkid.push_back(Sent::Status);
            self.events_until(s, until, |s| s.status_acked).await;
        }
        if s.client.try_disconnect().is_ok() {
            self.events_until(s, until, |s| s.disconnected).await;
        }
        self.save(true).await;
        let unacked = s.unacked.len() + s.to_send.len();
        let broker = &self.settings.broker;
        if unacked > 0 || !s.drained {
            tracing::warn!(%broker, delivered_id = self.delivered, "MQTT: stop time over with results not yet acknowledged: they go out at the next start");
        } else {
            tracing::info!(%broker, delivered_id = self.delivered, "MQTT: every result delivered; status offline, disconnected");
        }
        self.state.connected.store(false, Ordering::SeqCst);
    }

    /// Handles events until `done` holds, the connection ends or `until` passes.
    async fn events_until(&mut self, s: &mut Session, until: Instant, done: fn(&Session) -> bool) {
        while !done(s) {
            tokio::select! {
                event = s.events.recv() => match event {
                    Some(Ok(event)) => self.on_event(s, event),
                    _ => return,
                },
                _ = sleep_until(until) => return,
            }
        }
    }

    /// Waits `retry` before the next attempt, keeping the backlog current; false when the
    /// stop's time is over (the broker stayed away).
    async fn wait_retry(&mut self, retry: Duration) -> bool {
        let until = Instant::now() + retry;
        loop {
            let deadline = self.deadline;
            if deadline.is_some_and(|d| d <= Instant::now()) {
                return false;
            }
            tokio::select! {
                _ = sleep_until(until) => return true,
                woken = self.wake.recv(), if !self.wake_closed => {
                    self.wake_closed = matches!(woken, Err(broadcast::error::RecvError::Closed));
                    self.refresh_backlog().await;
                }
                _ = self.stop.cancelled(), if deadline.is_none() => {
                    self.deadline = Some(Instant::now() + self.settings.drain);
                }
                _ = sleep_until(deadline.unwrap_or_else(Instant::now)), if deadline.is_some() => {
                    return false;
                }
            }
        }
    }

    /// Up to a batch of records after `after`, and the backlog updated; `None` (logged) when
    /// the store cannot be read.
    async fn read(&mut self, after: i64) -> Option<Vec<ResultRecord>> {
        let reader = self.reader.clone();
        let store = self.store.clone();
        let delivered = self.delivered;
        let read = tokio::task::spawn_blocking(move || {
            let claim = |through| {
                let mut store = store.lock().unwrap_or_else(PoisonError::into_inner);
                store.claim_for_sink(SINK, through);
            };
            // Everything above the cursor while the read runs: a drop committed before this
            // line is not seen by the read, and none can be committed during it.
            claim(i64::MAX);
            let read = {
                let reader = reader.lock().unwrap_or_else(PoisonError::into_inner);
                reader
                    .records_after(after, READ_BATCH)
                    .and_then(|records| Ok((records, reader.count_after(delivered)?)))
            };
            // Then what is in hand: every row read before (up to `after`) and this batch.
            let through = match &read {
                Ok((records, _)) => records.last().map_or(after, |r| r.id.max(after)),
                Err(_) => after,
            };
            claim(through);
            read
        })
        .await;
        match read {
            Ok(Ok((records, backlog))) => {
                self.state.backlog.store(backlog, Ordering::SeqCst);
                Some(records)
            }
            Ok(Err(err)) => {
                tracing::error!("MQTT: cannot read the results to send: {err}");
                None
            }
            Err(err) => {
                tracing::error!("MQTT: the store read failed: {err}");
                None
            }
        }
    }

    async fn refresh_backlog(&mut self) {
        let reader = self.reader.clone();
        let delivered = self.delivered;
        let counted = tokio::task::spawn_blocking(move || {
            let reader = reader.lock().unwrap_or_else(PoisonError::into_inner);
            reader.count_after(delivered)
        })
        .await;
        if let Ok(Ok(backlog)) = counted {
            self.state.backlog.store(backlog, Ordering::SeqCst);
        }
    }

    /// Writes the cursor when it moved (at most every [`SAVE_EVERY`] unless `force`).
    async fn save(&mut self, force: bool) {
        if self.delivered <= self.saved || (!force && self.saved_at.elapsed() < SAVE_EVERY) {
            return;
        }
        let store = self.store.clone();
        let delivered = self.delivered;
        let written = tokio::task::spawn_blocking(move || {
            let mut store = store.lock().unwrap_or_else(PoisonError::into_inner);
            store.advance_sink_cursor(SINK, delivered)
        })
        .await;
        self.saved_at = Instant::now();
        match written {
            Ok(Ok(())) => self.saved = delivered,
            Ok(Err(err)) => tracing::error!("MQTT: delivery cursor not stored: {err}"),
            Err(err) => tracing::error!("MQTT: delivery cursor not stored: {err}"),
        }
    }

    fn came_up(&mut self) {
        self.state.connected.store(true, Ordering::SeqCst);
        self.down_reported = false;
        let s = &self.settings;
        tracing::info!(
            broker = %s.broker,
            topic = %s.result_topic(),
            backlog = self.state.backlog.load(Ordering::SeqCst),
            delivered_id = self.delivered,
            "MQTT: connected to the broker"
        );
    }

    /// Logs a connection change once: the loss of a connection, or the first failed attempt.
    fn went_down(&mut self, why: &str, was_connected: bool) {
        self.state.connected.store(false, Ordering::SeqCst);
        let broker = &self.settings.broker;
        if was_connected {
            tracing::warn!(%broker, "MQTT: connection to the broker lost ({why}); results wait in the store and go out in order when it is back");
            self.down_reported = true;
        } else if !self.down_reported {
            tracing::warn!(%broker, "MQTT: cannot connect to the broker ({why}); retrying, results wait in the store");
            self.down_reported = true;
        } else {
            tracing::debug!(%broker, "MQTT: still cannot connect ({why})");
        }
    }
}

/// A connection error in words; a refusal of the credentials says which settings to check
/// (mosquitto answers a wrong password with "not authorized", not "bad user name or password").
fn describe(err: &ConnectionError) -> String {
    match err {
        ConnectionError::ConnectionRefused(
            ConnectReturnCode::BadUserNamePassword | ConnectReturnCode::NotAuthorized,
        ) => format!("{err}: check mqtt.username and mqtt.password_file"),
        _ => err.to_string(),
    }
}

/// Runs rumqttc's event loop, handing every event on until the first error.
async fn drive(mut event_loop: EventLoop, events: mpsc::Sender<Result<Event, ConnectionError>>) {
    loop {
        let event = event_loop.poll().await;
        let failed = event.is_err();
        if events.send(event).await.is_err() || failed {
            return;
        }
    }
}
