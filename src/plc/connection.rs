//! One Modbus connection as the server sees it below tokio-modbus: the stream that lets only
//! checked frames through ([`super::request_guard`]) and answers the rest itself, an idle
//! timeout that counts complete requests (not bytes, so a byte every few seconds does not keep a
//! connection), and the table of open connections behind the connection cap, which makes room
//! for a newcomer by closing, first, the oldest connection that has never sent a request (a
//! Modbus client asks at once; one that has not within [`UNPROVEN_GRACE`] is no PLC at work,
//! e.g. the burst of stale connections the kernel's listen backlog holds when the daemon
//! resumes after a stop), else the one that has gone longest without a request. Every line it
//! logs about a peer goes through [`PeerLog`].

use std::future::Future as _;
use std::io;
use std::net::SocketAddr;
use std::pin::Pin;
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll};
use std::time::Duration;

use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::TcpStream;
use tokio::time::{Instant, Sleep};
use tokio_util::sync::{CancellationToken, WaitForCancellationFutureOwned};

use super::peer_log::{PeerEvent, PeerLog};
use super::request_guard::{self, Decision, MAX_FRAME_LEN, Refusal};

/// How long the log stays quiet about one peer and event after a line.
const LOG_WINDOW: Duration = Duration::from_secs(60);
/// Peers and events the log limiter tracks one by one.
const LOG_PEERS: usize = 1024;
/// The longest a connection without a request is kept from a newcomer at the cap.
const MAX_EVICTION_GRACE: Duration = Duration::from_secs(5);
/// A connection that has sent no complete request this long after it was accepted gives its
/// place to a newcomer at the cap before any connection that has. Long enough for a client's
/// first request to arrive (one round trip after its connect; a queued connection's request
/// is already waiting when it is accepted), short enough that a PLC reconnecting after a burst
/// of silent connections filled the cap is served within a second.
pub(crate) const UNPROVEN_GRACE: Duration = Duration::from_millis(500);

/// One open connection in the table.
#[derive(Debug)]
struct Slot {
    id: u64,
    peer: SocketAddr,
    /// Its last complete request, or when it connected.
    active_at: Instant,
    /// Whether it has sent a complete request.
    proven: bool,
    /// Cancelled to close it.
    evict: CancellationToken,
}

/// What the server shares between its connections: the cap's table, the log limiter and the
/// settings every stream needs.
#[derive(Debug)]
pub struct Connections {
    slots: Mutex<Vec<Slot>>,
    next_id: Mutex<u64>,
    log: Mutex<PeerLog>,
    max: usize,
    idle: Duration,
    unit_ids: Vec<u8>,
}

impl Connections {
    /// At most `max` connections, each closed after `idle` without a complete request; only
    /// `unit_ids` answered (empty: any).
    pub fn new(max: usize, idle: Duration, unit_ids: Vec<u8>) -> Arc<Self> {
        Arc::new(Self {
            slots: Mutex::new(Vec::new()),
            next_id: Mutex::new(0),
            log: Mutex::new(PeerLog::new(LOG_WINDOW, LOG_PEERS)),
            max: max.max(1),
            idle,
            unit_ids,
        })
    }

    /// A connection idle for this long may be closed for a newcomer at the cap.
    fn eviction_grace(&self) -> Duration {
        (self.idle / 4).min(MAX_EVICTION_GRACE)
    }

    /// Whether a line about `peer` may be logged now; `Some(n)`: yes, `n` were held back.
    fn admit_log(&self, peer: SocketAddr, event: PeerEvent) -> Option<u64> {
        lock(&self.log).admit(peer.ip(), event, std::time::Instant::now())
    }

    /// Takes `stream` from `peer` into the table. At the cap it closes the oldest connection
    /// that has sent no request within [`UNPROVEN_GRACE`], else the longest-idle one if it
    /// has been idle for the eviction grace; None: refused (and logged).
    pub fn admit(self: &Arc<Self>, stream: TcpStream, peer: SocketAddr) -> Option<GuardedStream> {
        let now = Instant::now();
        let evict = CancellationToken::new();
        let id = {
            let mut next = lock(&self.next_id);
            *next += 1;
            *next
        };
        let evicted = {
            let mut slots = lock(&self.slots);
            let evicted = if slots.len() >= self.max {
                let oldest = |silent_only: bool, grace: Duration| {
                    slots
                        .iter()
                        .enumerate()
                        .filter(|(_, s)| !(silent_only && s.proven))
                        .min_by_key(|(_, s)| s.active_at)
                        .map(|(k, s)| (k, now.saturating_duration_since(s.active_at)))
                        .filter(|(_, idle)| *idle >= grace)
                };
                // The oldest connection that never asked first, then the longest idle of all:
                // a PLC that polls is never closed for a flood of silent connections.
                match oldest(true, UNPROVEN_GRACE).or_else(|| oldest(false, self.eviction_grace()))
                {
                    Some((k, idle)) => Some((slots.swap_remove(k), idle)),
                    None => {
                        drop(slots);
                        if let Some(held_back) = self.admit_log(peer, PeerEvent::Refused) {
                            tracing::warn!(%peer, max = self.max, held_back,
                                "Modbus connection refused: too many connections");
                        }
                        return None;
                    }
                }
            } else {
                None
            };
            slots.push(Slot {
                id,
                peer,
                active_at: now,
                proven: false,
                evict: evict.clone(),
            });
            evicted
        };
        if let Some((slot, idle)) = evicted {
            slot.evict.cancel();
            if let Some(held_back) = self.admit_log(slot.peer, PeerEvent::Evicted) {
                tracing::warn!(peer = %slot.peer, newcomer = %peer, idle_ms = idle.as_millis() as u64,
                    held_back, "Modbus connection closed to admit another: the cap was reached");
            }
        }
        let _ = stream.set_nodelay(true);
        tracing::debug!(%peer, "Modbus client connected");
        Some(GuardedStream {
            inner: stream,
            peer,
            id,
            connections: self.clone(),
            deadline: Box::pin(tokio::time::sleep(self.idle)),
            evicted: Box::pin(evict.cancelled_owned()),
            inbox: Vec::with_capacity(MAX_FRAME_LEN),
            passing: 0,
            reply: Vec::new(),
            close_reason: None,
            malformed: 0,
        })
    }

    /// Marks connection `id` active now, and as one that has sent a request.
    fn touch(&self, id: u64) {
        if let Some(slot) = lock(&self.slots).iter_mut().find(|s| s.id == id) {
            slot.active_at = Instant::now();
            slot.proven = true;
        }
    }

    /// Takes connection `id` out of the table (a no-op once it was evicted).
    fn remove(&self, id: u64) {
        lock(&self.slots).retain(|s| s.id != id);
    }

    /// Open connections.
    pub fn open(&self) -> usize {
        lock(&self.slots).len()
    }
}

/// Locks a mutex whose data stays consistent between calls, taking a poisoned one over.
fn lock<T>(mutex: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    mutex
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// A connection's stream as tokio-modbus reads it: checked frames only, one at a time; the
/// rest answered or refused here. Fails with an error once idle too long or evicted.
pub struct GuardedStream {
    inner: TcpStream,
    peer: SocketAddr,
    id: u64,
    connections: Arc<Connections>,
    /// When the silence since the last complete request runs out.
    deadline: Pin<Box<Sleep>>,
    /// Resolves when the connection is closed for a newcomer.
    evicted: Pin<Box<WaitForCancellationFutureOwned>>,
    /// Bytes read and not yet handed on or dropped.
    inbox: Vec<u8>,
    /// Bytes of a checked frame at the front of `inbox` still to hand to tokio-modbus.
    passing: usize,
    /// An exception answer still to write.
    reply: Vec<u8>,
    /// Why the server ends this connection, for the log.
    close_reason: Option<String>,
    /// Malformed requests answered on this connection.
    malformed: u64,
}

impl GuardedStream {
    /// Ready with an error once the connection is evicted or idle too long; Pending otherwise
    /// (with the waker registered on both).
    fn poll_timers(&mut self, cx: &mut Context<'_>) -> Poll<io::Error> {
        if self.evicted.as_mut().poll(cx).is_ready() {
            return Poll::Ready(self.fail(
                io::ErrorKind::ConnectionAborted,
                "closed to admit another connection at the cap".into(),
            ));
        }
        if self.deadline.as_mut().poll(cx).is_ready() {
            let idle = self.connections.idle.as_secs_f64();
            return Poll::Ready(self.fail(
                io::ErrorKind::TimedOut,
                format!("idle timeout: no complete request for {idle} s"),
            ));
        }
        Poll::Pending
    }

    /// Records why the connection ends and returns the error that ends it.
    fn fail(&mut self, kind: io::ErrorKind, reason: String) -> io::Error {
        let error = io::Error::new(kind, reason.clone());
        self.close_reason.get_or_insert(reason);
        error
    }

    /// A complete request came in: the idle timeout starts again.
    fn request_done(&mut self) {
        let next = Instant::now() + self.connections.idle;
        self.deadline.as_mut().reset(next);
        self.connections.touch(self.id);
    }

    /// Logs (rate-limited per peer) a malformed request answered with an exception.
    fn note_refusal(&mut self, refusal: Refusal) {
        let Refusal::Malformed(function) = refusal else {
            tracing::debug!(peer = %self.peer, ?refusal, "Modbus request answered with an exception");
            return;
        };
        self.malformed += 1;
        if let Some(held_back) = self.connections.admit_log(self.peer, PeerEvent::Malformed) {
            tracing::warn!(peer = %self.peer, function = format!("0x{function:02X}"), held_back,
                "Modbus request malformed (length, quantity or byte count); answered with exception 03");
        }
    }

    /// Writes what is left of an exception answer: Ready(Ok) once written.
    fn poll_reply(&mut self, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        while !self.reply.is_empty() {
            match Pin::new(&mut self.inner).poll_write(cx, &self.reply) {
                Poll::Ready(Ok(0)) => {
                    return Poll::Ready(Err(
                        self.fail(io::ErrorKind::WriteZero, "peer stopped reading".into())
                    ));
                }
                Poll::Ready(Ok(n)) => drop(self.reply.drain(..n)),
                Poll::Ready(Err(e)) => {
                    return Poll::Ready(Err(self.fail(e.kind(), e.to_string())));
                }
                Poll::Pending => return self.poll_timers(cx).map(Err),
            }
        }
        Poll::Ready(Ok(()))
    }

    /// Reads more bytes into the inbox: Ready(Ok(false)) at the end of the stream.
    fn poll_fill(&mut self, cx: &mut Context<'_>) -> Poll<io::Result<bool>> {
        let mut chunk = [0u8; MAX_FRAME_LEN];
        let mut chunk = ReadBuf::new(&mut chunk);
        match Pin::new(&mut self.inner).poll_read(cx, &mut chunk) {
            Poll::Ready(Ok(())) if chunk.filled().is_empty() => Poll::Ready(Ok(false)),
            Poll::Ready(Ok(())) => {
                self.inbox.extend_from_slice(chunk.filled());
                Poll::Ready(Ok(true))
            }
            Poll::Ready(Err(e)) => Poll::Ready(Err(self.fail(e.kind(), e.to_string()))),
            Poll::Pending => self.poll_timers(cx).map(Err),
        }
    }
}

impl Drop for GuardedStream {
    fn drop(&mut self) {
        self.connections.remove(self.id);
        let Some(reason) = self.close_reason.take() else {
            tracing::debug!(peer = %self.peer, "Modbus client disconnected");
            return;
        };
        if let Some(held_back) = self.connections.admit_log(self.peer, PeerEvent::Closed) {
            tracing::info!(peer = %self.peer, reason, malformed = self.malformed, held_back,
                "Modbus connection closed");
        }
    }
}

impl AsyncRead for GuardedStream {
    fn poll_read(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        let this = &mut *self;
        loop {
            if let Err(e) = std::task::ready!(this.poll_reply(cx)) {
                return Poll::Ready(Err(e));
            }
            if this.passing > 0 {
                // One checked frame per read: tokio-modbus answers it before it reads again,
                // so answers written here never overtake its own.
                let n = this.passing.min(buf.remaining());
                buf.put_slice(&this.inbox[..n]);
                this.inbox.drain(..n);
                this.passing -= n;
                return Poll::Ready(Ok(()));
            }
            match request_guard::inspect(&this.inbox, &this.connections.unit_ids) {
                Decision::Valid(len) => {
                    this.request_done();
                    this.passing = len;
                }
                Decision::Reply {
                    len,
                    reply,
                    refusal,
                } => {
                    this.request_done();
                    this.note_refusal(refusal);
                    this.inbox.drain(..len);
                    this.reply.extend_from_slice(&reply);
                }
                Decision::Close(reason) => {
                    let error = this.fail(io::ErrorKind::InvalidData, reason.to_string());
                    return Poll::Ready(Err(error));
                }
                Decision::Incomplete => match std::task::ready!(this.poll_fill(cx)) {
                    Ok(true) => {}
                    // The end of the stream; a partial frame left in the inbox is dropped.
                    Ok(false) => return Poll::Ready(Ok(())),
                    Err(e) => return Poll::Ready(Err(e)),
                },
            }
        }
    }
}

impl AsyncWrite for GuardedStream {
    fn poll_write(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<io::Result<usize>> {
        let this = &mut *self;
        match Pin::new(&mut this.inner).poll_write(cx, buf) {
            // A peer that stops reading its answers is idle too.
            Poll::Pending => this.poll_timers(cx).map(Err),
            ready => ready,
        }
    }
    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.inner).poll_flush(cx)
    }
    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.inner).poll_shutdown(cx)
    }
}
