//! The bounded frame channel between acquisition and measurement, and the frame it carries
//! ([`Acquired`]). A camera never waits: when the channel is full the oldest frame is dropped
//! and counted. A fast replay waits instead, so no recorded frame is lost.

use std::collections::VecDeque;
use std::sync::{Condvar, Mutex};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use crate::frame::DepthFrame;

/// A frame on its way to the worker.
pub(super) struct Acquired {
    /// The depth image, with a frame number and timestamp that keep increasing across loops.
    pub depth: DepthFrame,
    /// When it was acquired, for latency.
    pub at: Instant,
    /// UTC µs of acquisition.
    pub utc_us: u64,
}

/// Now, in UTC µs: the stamp of an [`Acquired`] frame.
pub(super) fn utc_us() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64)
}

/// What a pop found.
#[derive(Debug, PartialEq)]
pub enum Pop<T> {
    /// The oldest waiting item.
    Item(T),
    /// Nothing arrived in time.
    Timeout,
    /// Closed and empty: no item will come.
    Closed,
}

struct State<T> {
    items: VecDeque<T>,
    capacity: usize,
    dropped: u64,
    closed: bool,
}

/// A bounded multi-thread queue with drop-oldest and blocking pushes.
pub struct FrameQueue<T> {
    state: Mutex<State<T>>,
    changed: Condvar,
}

impl<T> FrameQueue<T> {
    /// A queue holding at most `capacity` items.
    pub fn new(capacity: usize) -> Self {
        Self {
            state: Mutex::new(State {
                items: VecDeque::with_capacity(capacity),
                capacity: capacity.max(1),
                dropped: 0,
                closed: false,
            }),
            changed: Condvar::new(),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, State<T>> {
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Adds an item, dropping the oldest when full; returns whether one was dropped.
    pub fn push_drop_oldest(&self, item: T) -> bool {
        let mut s = self.lock();
        let dropped = s.items.len() >= s.capacity;
        if dropped {
            s.items.pop_front();
            s.dropped += 1;
        }
        s.items.push_back(item);
        self.changed.notify_all();
        dropped
    }

    /// Adds an item, waiting while the queue is full; false when the queue was closed.
    pub fn push_wait(&self, item: T) -> bool {
        let mut s = self.lock();
        while s.items.len() >= s.capacity && !s.closed {
            s = self.changed.wait(s).unwrap_or_else(|p| p.into_inner());
        }
        if s.closed {
            return false;
        }
        s.items.push_back(item);
        self.changed.notify_all();
        true
    }

    /// Takes the oldest item, waiting up to `timeout`.
    pub fn pop_timeout(&self, timeout: Duration) -> Pop<T> {
        let mut s = self.lock();
        if s.items.is_empty() && !s.closed {
            s = self
                .changed
                .wait_timeout(s, timeout)
                .unwrap_or_else(|p| p.into_inner())
                .0;
        }
        match s.items.pop_front() {
            Some(item) => {
                self.changed.notify_all();
                Pop::Item(item)
            }
            None if s.closed => Pop::Closed,
            None => Pop::Timeout,
        }
    }

    /// No more items will be pushed; waiting pushers give up, poppers drain what is left.
    pub fn close(&self) {
        self.lock().closed = true;
        self.changed.notify_all();
    }

    /// Items dropped so far (refused ones included).
    pub fn dropped(&self) -> u64 {
        self.lock().dropped
    }

    /// Counts an item taken but refused by the consumer as dropped.
    pub fn count_refused(&self) {
        self.lock().dropped += 1;
    }

    /// Items waiting now.
    pub fn len(&self) -> usize {
        self.lock().items.len()
    }

    /// Whether no item waits.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_full_queue_drops_the_oldest_and_counts() {
        let q = FrameQueue::new(2);
        assert!(!q.push_drop_oldest(1));
        assert!(!q.push_drop_oldest(2));
        assert!(q.push_drop_oldest(3));
        assert!(q.push_drop_oldest(4));
        assert_eq!(q.dropped(), 2);
        assert_eq!(q.pop_timeout(Duration::ZERO), Pop::Item(3));
        assert_eq!(q.pop_timeout(Duration::ZERO), Pop::Item(4));
        assert_eq!(q.pop_timeout(Duration::from_millis(5)), Pop::Timeout);
        q.close();
        assert_eq!(q.pop_timeout(Duration::from_millis(5)), Pop::Closed);
    }

    #[test]
    fn blocking_push_waits_for_room_and_loses_nothing() {
        let q = std::sync::Arc::new(FrameQueue::new(1));
        let producer = {
            let q = q.clone();
            std::thread::spawn(move || (0..50).all(|i| q.push_wait(i)))
        };
        let mut got = Vec::new();
        while got.len() < 50 {
            if let Pop::Item(i) = q.pop_timeout(Duration::from_millis(100)) {
                got.push(i);
            }
        }
        assert!(producer.join().expect("producer"));
        assert_eq!(got, (0..50).collect::<Vec<_>>());
        assert_eq!(q.dropped(), 0);
    }
}
