//! The status page's own accept loop, bounded so that nothing a peer on the plant network does
//! to the HTTP port can take what the PLC path needs (issue 26): a cap on connections in all and
//! per peer, a deadline for a request's headers, an idle timeout and a lifetime for every
//! connection, a request rate per connection and for the whole server, and accept errors that
//! back off and are logged once per interval. axum's own `serve` has none of these, so the
//! router is driven connection by connection through hyper.
//!
//! A connection over a cap is accepted and closed at once: leaving it in the kernel's queue
//! would hold no descriptor of ours, but it would also hold the queue against the page's own
//! users for as long as the flood lasts.

use std::collections::HashMap;
use std::convert::Infallible;
use std::io;
use std::net::{IpAddr, SocketAddr};
use std::num::NonZeroU32;
use std::pin::Pin;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll};
use std::time::{Duration, Instant};

use axum::Router;
use axum::http::{Request, Response, StatusCode};
use governor::{DefaultDirectRateLimiter, Quota, RateLimiter};
use hyper::body::Incoming;
use hyper_util::rt::{TokioIo, TokioTimer};
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio_util::sync::CancellationToken;
use tower::ServiceExt;

use crate::throttled_log::ThrottledLog;

/// How far the status page may go. The defaults keep the page usable from a few browsers and
/// a Prometheus scraper while bounding what a flood can hold: 64 connections of at most a
/// 16 KiB header buffer each, and so a few MiB of memory and 64 descriptors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HttpLimits {
    /// Connections open at once, all peers together.
    pub max_connections: usize,
    /// Connections open at once from one IP address.
    pub max_connections_per_peer: usize,
    /// A request's headers must be complete this long after the connection opened.
    pub header_timeout: Duration,
    /// A connection with no byte read or written this long is closed.
    pub idle_timeout: Duration,
    /// A connection is closed this long after it opened, busy or not.
    pub max_lifetime: Duration,
    /// Requests per second on one connection (a burst of twice this is allowed).
    pub requests_per_s_per_connection: u32,
    /// Requests per second for the whole server (a burst of twice this is allowed).
    pub requests_per_s: u32,
}

impl Default for HttpLimits {
    fn default() -> Self {
        Self {
            max_connections: 64,
            max_connections_per_peer: 8,
            header_timeout: Duration::from_secs(5),
            idle_timeout: Duration::from_secs(15),
            max_lifetime: Duration::from_secs(120),
            requests_per_s_per_connection: 20,
            requests_per_s: 200,
        }
    }
}

/// Header bytes hyper buffers per connection (its minimum is 8 KiB); a longer request head is
/// answered 431.
const MAX_HEADER_BUFFER: usize = 16 * 1024;
/// Longest pause after a failed accept (descriptors exhausted, say); the first is 10 ms.
const MAX_ACCEPT_BACKOFF: Duration = Duration::from_secs(1);
/// A kind of trouble (refused peers, failed accepts) is logged at most once per interval,
/// with the count since the last line.
const LOG_EVERY: Duration = Duration::from_secs(10);

/// Serves `router` on `listener` within `limits` until `shutdown` is cancelled; then every
/// open connection is asked to finish its request and close.
pub async fn serve(
    listener: TcpListener,
    router: Router,
    limits: HttpLimits,
    shutdown: CancellationToken,
) {
    let admission = Arc::new(Admission::new(limits));
    let server_rate = Arc::new(rate_limiter(limits.requests_per_s));
    let mut refused =
        ThrottledLog::new("status page: refused connections over its caps", LOG_EVERY);
    let mut failed = ThrottledLog::new("status page: accept failed", LOG_EVERY);
    let mut backoff = Duration::ZERO;
    loop {
        let accepted = tokio::select! {
            () = shutdown.cancelled() => break,
            accepted = listener.accept() => accepted,
        };
        match accepted {
            Ok((stream, peer)) => {
                backoff = Duration::ZERO;
                let Some(ticket) = admission.admit(peer.ip()) else {
                    refused.count(None);
                    drop(stream);
                    continue;
                };
                let connection = Connection {
                    router: router.clone(),
                    limits,
                    server_rate: server_rate.clone(),
                    ticket,
                };
                tokio::spawn(connection.serve(stream, peer, shutdown.clone()));
            }
            Err(err) => {
                failed.count(Some(&err as &dyn std::fmt::Display));
                // EMFILE and its kin persist until something closes: wait rather than spin,
                // so that the PLC's listener gets the descriptor first.
                backoff = (backoff * 2).clamp(Duration::from_millis(10), MAX_ACCEPT_BACKOFF);
                tokio::select! {
                    () = shutdown.cancelled() => break,
                    () = tokio::time::sleep(backoff) => {}
                }
            }
        }
    }
}

fn rate_limiter(per_s: u32) -> DefaultDirectRateLimiter {
    let rate = NonZeroU32::new(per_s.max(1)).unwrap_or(NonZeroU32::MIN);
    let burst = rate.saturating_mul(NonZeroU32::new(2).unwrap_or(NonZeroU32::MIN));
    RateLimiter::direct(Quota::per_second(rate).allow_burst(burst))
}

/// Counts open connections, in all and per peer.
struct Admission {
    limits: HttpLimits,
    open: Mutex<Open>,
}

#[derive(Default)]
struct Open {
    total: usize,
    per_peer: HashMap<IpAddr, usize>,
}

impl Admission {
    fn new(limits: HttpLimits) -> Self {
        Self {
            limits,
            open: Mutex::default(),
        }
    }

    /// A ticket for one more connection from `peer`, if both caps allow it.
    fn admit(self: &Arc<Self>, peer: IpAddr) -> Option<Ticket> {
        let mut open = self.open.lock().unwrap_or_else(|p| p.into_inner());
        let from_peer = open.per_peer.get(&peer).copied().unwrap_or(0);
        if open.total >= self.limits.max_connections
            || from_peer >= self.limits.max_connections_per_peer
        {
            return None;
        }
        open.total += 1;
        open.per_peer.insert(peer, from_peer + 1);
        Some(Ticket {
            admission: self.clone(),
            peer,
        })
    }

    #[cfg(test)]
    fn open_connections(&self) -> usize {
        self.open.lock().unwrap_or_else(|p| p.into_inner()).total
    }
}

/// One admitted connection; dropping it gives the place back.
struct Ticket {
    admission: Arc<Admission>,
    peer: IpAddr,
}

impl Drop for Ticket {
    fn drop(&mut self) {
        let mut open = self
            .admission
            .open
            .lock()
            .unwrap_or_else(|p| p.into_inner());
        open.total = open.total.saturating_sub(1);
        if let Some(n) = open.per_peer.get_mut(&self.peer) {
            *n -= 1;
            if *n == 0 {
                open.per_peer.remove(&self.peer);
            }
        }
    }
}

/// An admitted connection and what it serves with.
struct Connection {
    router: Router,
    limits: HttpLimits,
    server_rate: Arc<DefaultDirectRateLimiter>,
    ticket: Ticket,
}

impl Connection {
    async fn serve(self, stream: TcpStream, peer: SocketAddr, shutdown: CancellationToken) {
        let opened = Instant::now();
        let activity = Arc::new(Activity::new(opened));
        let io = TokioIo::new(Watched {
            stream,
            activity: activity.clone(),
        });
        let own_rate = Arc::new(rate_limiter(self.limits.requests_per_s_per_connection));
        let (router, server_rate) = (self.router.clone(), self.server_rate.clone());
        let service = hyper::service::service_fn(move |request: Request<Incoming>| {
            let (router, own_rate, server_rate) =
                (router.clone(), own_rate.clone(), server_rate.clone());
            async move {
                if own_rate.check().is_err() || server_rate.check().is_err() {
                    return Ok::<_, Infallible>(too_many_requests());
                }
                router.oneshot(request).await
            }
        });
        let mut builder = hyper::server::conn::http1::Builder::new();
        builder
            .timer(TokioTimer::new())
            .header_read_timeout(self.limits.header_timeout)
            .max_buf_size(MAX_HEADER_BUFFER);
        let connection = builder.serve_connection(io, service);
        tokio::pin!(connection);
        let deadline = tokio::time::sleep(self.limits.max_lifetime);
        tokio::pin!(deadline);
        let mut idle_check = tokio::time::interval(idle_check_every(self.limits.idle_timeout));
        let ended = loop {
            tokio::select! {
                served = connection.as_mut() => break served.err().map(|e| e.to_string()),
                () = &mut deadline => break Some("its lifetime ran out".to_owned()),
                () = shutdown.cancelled() => {
                    connection.as_mut().graceful_shutdown();
                    let _ = tokio::time::timeout(Duration::from_secs(1), connection.as_mut()).await;
                    break None;
                }
                _ = idle_check.tick() => {
                    if activity.idle_for() >= self.limits.idle_timeout {
                        break Some("idle".to_owned());
                    }
                }
            }
        };
        if let Some(why) = ended {
            tracing::debug!(%peer, why, "status page connection closed");
        }
        drop(self.ticket);
    }
}

fn idle_check_every(idle_timeout: Duration) -> Duration {
    (idle_timeout / 4).clamp(Duration::from_millis(10), Duration::from_secs(1))
}

fn too_many_requests() -> Response<axum::body::Body> {
    let mut response = Response::new(axum::body::Body::from("too many requests\n"));
    *response.status_mut() = StatusCode::TOO_MANY_REQUESTS;
    response
        .headers_mut()
        .insert("retry-after", axum::http::HeaderValue::from_static("1"));
    response
}

/// When a connection last moved a byte, as µs since it opened.
struct Activity {
    opened: Instant,
    last_us: AtomicU64,
}

impl Activity {
    fn new(opened: Instant) -> Self {
        Self {
            opened,
            last_us: AtomicU64::new(0),
        }
    }

    fn touch(&self) {
        let us = self.opened.elapsed().as_micros().min(u128::from(u64::MAX)) as u64;
        self.last_us.store(us, Ordering::Relaxed);
    }

    fn idle_for(&self) -> Duration {
        let last = Duration::from_micros(self.last_us.load(Ordering::Relaxed));
        self.opened.elapsed().saturating_sub(last)
    }
}

/// A stream that notes every read and write that moved a byte.
struct Watched {
    stream: TcpStream,
    activity: Arc<Activity>,
}

impl AsyncRead for Watched {
    fn poll_read(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        let before = buf.filled().len();
        let polled = Pin::new(&mut self.stream).poll_read(cx, buf);
        if buf.filled().len() > before {
            self.activity.touch();
        }
        polled
    }
}

impl AsyncWrite for Watched {
    fn poll_write(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<io::Result<usize>> {
        let polled = Pin::new(&mut self.stream).poll_write(cx, buf);
        if matches!(polled, Poll::Ready(Ok(n)) if n > 0) {
            self.activity.touch();
        }
        polled
    }

    // Forwarded so hyper writes a body with `writev` from the buffer it was handed (shared
    // by every answer with the same picture). Without it hyper copies each body into the
    // connection's write buffer, which keeps that size while the connection lives: under a
    // flood, 2-3 MB per 4-8 connections at the peak (heaptrack, issue 26).
    fn poll_write_vectored(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        let polled = Pin::new(&mut self.stream).poll_write_vectored(cx, bufs);
        if matches!(polled, Poll::Ready(Ok(n)) if n > 0) {
            self.activity.touch();
        }
        polled
    }

    fn is_write_vectored(&self) -> bool {
        self.stream.is_write_vectored()
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.stream).poll_flush(cx)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.stream).poll_shutdown(cx)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn admission_caps_total_and_per_peer_and_gives_places_back() {
        let limits = HttpLimits {
            max_connections: 3,
            max_connections_per_peer: 2,
            ..HttpLimits::default()
        };
        let admission = Arc::new(Admission::new(limits));
        let a: IpAddr = [10, 0, 0, 1].into();
        let b: IpAddr = [10, 0, 0, 2].into();
        let a1 = admission.admit(a).expect("first from a");
        let _a2 = admission.admit(a).expect("second from a");
        assert!(
            admission.admit(a).is_none(),
            "a third from a is over the per-peer cap"
        );
        let _b1 = admission.admit(b).expect("first from b");
        assert!(
            admission.admit(b).is_none(),
            "a fourth in all is over the cap"
        );
        drop(a1);
        assert_eq!(admission.open_connections(), 2);
        let _b2 = admission.admit(b).expect("a place came back");
        assert!(admission.admit(a).is_none());
    }

    #[test]
    fn the_rate_limiter_allows_a_burst_of_twice_the_rate_then_refuses() {
        let limiter = rate_limiter(5);
        let allowed = (0..50).filter(|_| limiter.check().is_ok()).count();
        assert!((10..=11).contains(&allowed), "allowed {allowed}");
    }
}
