//! Rate limits for the Modbus server's log: at most one line per peer address and kind of
//! event in a window, with the number of lines held back since. A client that reconnects in a
//! loop, or sends malformed frames, so costs a line a minute, not one per connection or frame.
//! The table is bounded: addresses beyond its capacity share one entry per event.

use std::collections::HashMap;
use std::net::{IpAddr, Ipv6Addr};
use std::time::{Duration, Instant};

/// What a log line reports about a peer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PeerEvent {
    /// A connection refused at the cap.
    Refused,
    /// A connection closed to make room for a new one.
    Evicted,
    /// A connection closed by the server (idle timeout, broken framing) or by an error.
    Closed,
    /// A malformed request answered with an exception.
    Malformed,
}

/// When a line for a peer and event was last written, and how many were held back since.
#[derive(Debug, Clone, Copy)]
struct Entry {
    logged_at: Instant,
    held_back: u64,
}

/// The rate limiter.
#[derive(Debug)]
pub struct PeerLog {
    window: Duration,
    capacity: usize,
    entries: HashMap<(IpAddr, PeerEvent), Entry>,
}

/// The address standing for every peer once the table is full.
const OTHERS: IpAddr = IpAddr::V6(Ipv6Addr::UNSPECIFIED);

impl PeerLog {
    /// One line per peer and event per `window`, for at most `capacity` peers and events.
    pub fn new(window: Duration, capacity: usize) -> Self {
        Self {
            window,
            capacity: capacity.max(1),
            entries: HashMap::new(),
        }
    }

    /// Whether to write a line for `event` from `peer` at `now`: `Some(n)` says write it, `n`
    /// lines for this peer and event were held back since the last one; `None` says hold it.
    pub fn admit(&mut self, peer: IpAddr, event: PeerEvent, now: Instant) -> Option<u64> {
        let mut key = (peer, event);
        if !self.entries.contains_key(&key) && self.entries.len() >= self.capacity {
            let window = self.window;
            self.entries
                .retain(|_, e| now.saturating_duration_since(e.logged_at) < window);
            if self.entries.len() >= self.capacity {
                key = (OTHERS, event);
            }
        }
        match self.entries.get_mut(&key) {
            Some(entry) if now.saturating_duration_since(entry.logged_at) < self.window => {
                entry.held_back += 1;
                None
            }
            Some(entry) => {
                let held_back = entry.held_back;
                *entry = Entry {
                    logged_at: now,
                    held_back: 0,
                };
                Some(held_back)
            }
            None => {
                self.entries.insert(
                    key,
                    Entry {
                        logged_at: now,
                        held_back: 0,
                    },
                );
                Some(0)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_line_per_peer_and_event_per_window() {
        let mut log = PeerLog::new(Duration::from_secs(60), 16);
        let t0 = Instant::now();
        let a: IpAddr = "10.0.0.1".parse().expect("ip");
        let b: IpAddr = "10.0.0.2".parse().expect("ip");
        assert_eq!(log.admit(a, PeerEvent::Refused, t0), Some(0));
        for k in 1..100 {
            let at = t0 + Duration::from_millis(k * 10);
            assert_eq!(log.admit(a, PeerEvent::Refused, at), None);
        }
        assert_eq!(
            log.admit(a, PeerEvent::Closed, t0),
            Some(0),
            "another event"
        );
        assert_eq!(
            log.admit(b, PeerEvent::Refused, t0),
            Some(0),
            "another peer"
        );
        let later = t0 + Duration::from_secs(61);
        assert_eq!(log.admit(a, PeerEvent::Refused, later), Some(99));
        assert_eq!(log.admit(a, PeerEvent::Refused, later), None);
    }

    #[test]
    fn many_peers_share_one_entry_beyond_capacity() {
        let mut log = PeerLog::new(Duration::from_secs(60), 4);
        let t0 = Instant::now();
        let lines = (0..1000u32)
            .filter(|k| {
                let ip = IpAddr::from(k.to_be_bytes());
                log.admit(ip, PeerEvent::Malformed, t0).is_some()
            })
            .count();
        assert_eq!(lines, 5, "four peers of their own, then one shared line");
        assert!(log.entries.len() <= 5);
        let later = t0 + Duration::from_secs(61);
        assert_eq!(
            log.admit(IpAddr::from([9, 9, 9, 9]), PeerEvent::Malformed, later),
            Some(0)
        );
    }
}
