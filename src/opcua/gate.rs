//! The OPC UA port's gate: async-opcua accepts every connection it is offered and counts none
//! (it caps sessions, not sockets), so an outsider holding thousands of idle connections took
//! every descriptor and starved Modbus (benches/opcua_connections.py). The public port is ours:
//! at most [`MAX_CONNECTIONS`] at once, [`MAX_PER_PEER`] from one address, each piped to the
//! server on a loopback port of its own; one over is closed at once, and refused and failed
//! accepts are logged once a minute with their counts.

use std::collections::HashMap;
use std::net::{IpAddr, SocketAddr};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use tokio::net::{TcpListener, TcpStream};
use tokio_util::sync::CancellationToken;

use crate::throttled_log::ThrottledLog;

/// OPC UA connections open at once: the MES and a few controllers, with room to reconnect.
/// Each costs two descriptors (the client's and the pipe to the server).
pub const MAX_CONNECTIONS: usize = 32;

/// From one address at once.
pub const MAX_PER_PEER: usize = 8;

/// How long a failed accept (descriptors exhausted) waits before the next try.
const ACCEPT_BACKOFF: Duration = Duration::from_millis(100);

/// Open connections, by peer address.
#[derive(Debug, Default)]
struct Open {
    total: usize,
    by_peer: HashMap<IpAddr, usize>,
}

impl Open {
    /// Counts a new connection from `peer`, unless a cap is reached.
    fn admit(&mut self, peer: IpAddr) -> bool {
        let from_peer = self.by_peer.entry(peer).or_default();
        if self.total >= MAX_CONNECTIONS || *from_peer >= MAX_PER_PEER {
            return false;
        }
        *from_peer += 1;
        self.total += 1;
        true
    }

    fn release(&mut self, peer: IpAddr) {
        self.total = self.total.saturating_sub(1);
        if let Some(n) = self.by_peer.get_mut(&peer) {
            *n -= 1;
            if *n == 0 {
                self.by_peer.remove(&peer);
            }
        }
    }
}

/// Accepts on `public` until `shutdown`, piping each admitted connection to `server`.
pub async fn serve(public: TcpListener, server: SocketAddr, shutdown: CancellationToken) {
    let open = Arc::new(Mutex::new(Open::default()));
    let mut refused = ThrottledLog::new(
        "OPC UA: connection refused, the connection cap is reached",
        Duration::from_secs(60),
    );
    let mut failed = ThrottledLog::new("OPC UA: accept failed", Duration::from_secs(60));
    loop {
        let accepted = tokio::select! {
            () = shutdown.cancelled() => break,
            accepted = public.accept() => accepted,
        };
        let (client, peer) = match accepted {
            Ok(accepted) => accepted,
            Err(err) => {
                failed.count(Some(&err));
                tokio::time::sleep(ACCEPT_BACKOFF).await;
                continue;
            }
        };
        let admitted = open
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .admit(peer.ip());
        if !admitted {
            refused.count(Some(&peer));
            drop(client);
            continue;
        }
        let open = open.clone();
        let shutdown = shutdown.clone();
        tokio::spawn(async move {
            pipe(client, server, shutdown).await;
            open.lock()
                .unwrap_or_else(|p| p.into_inner())
                .release(peer.ip());
        });
    }
    refused.flush();
    failed.flush();
}

async fn pipe(mut client: TcpStream, server: SocketAddr, shutdown: CancellationToken) {
    let Ok(mut upstream) = TcpStream::connect(server).await else {
        return;
    };
    let _ = client.set_nodelay(true);
    let _ = upstream.set_nodelay(true);
    tokio::select! {
        () = shutdown.cancelled() => {}
        _ = tokio::io::copy_bidirectional(&mut client, &mut upstream) => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_caps_count_per_peer_and_in_total_and_free_on_release() {
        let mut open = Open::default();
        let a: IpAddr = "10.0.0.1".parse().expect("ip");
        for _ in 0..MAX_PER_PEER {
            assert!(open.admit(a));
        }
        assert!(!open.admit(a), "one peer holds at most MAX_PER_PEER");
        open.release(a);
        assert!(open.admit(a));
        let mut admitted = MAX_PER_PEER;
        for host in 2..=255u8 {
            let peer: IpAddr = format!("10.0.0.{host}").parse().expect("ip");
            if open.admit(peer) {
                admitted += 1;
            }
        }
        assert_eq!(admitted, MAX_CONNECTIONS);
        for _ in 0..MAX_PER_PEER {
            open.release(a);
        }
        assert!(!open.by_peer.contains_key(&a));
        assert_eq!(open.total, MAX_CONNECTIONS - MAX_PER_PEER);
    }
}
