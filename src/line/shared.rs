//! The line state shared between the daemon's tasks and its transports ([`SharedLine`]): one
//! lock, so that every caller (a Modbus request, a publish, a status read) sees one consistent
//! snapshot, the clock the line's milliseconds count from, and the [`LineJournal`] that gets
//! every batch of events while the lock is still held.

use std::sync::{Arc, Mutex};
use std::time::Instant;

use super::journal::LineEvent;
use super::state::Line;

/// Where the line's journal goes (the result store): given every batch of [`LineEvent`]s while
/// the line's lock is still held, so it sees them in the line's order and before the PLC gets
/// the answer to the request that caused them. It blocks for as long as a durable write takes.
pub trait LineJournal: Send + Sync + std::fmt::Debug {
    /// Records the changes, oldest first; failures are the journal's to report.
    fn record(&self, events: &[LineEvent]);
}

/// The line shared between the transports and the daemon's tasks, with the clock its times
/// count from.
#[derive(Debug, Clone)]
pub struct SharedLine {
    /// The line state.
    pub line: Arc<Mutex<Line>>,
    /// Time zero of the line's milliseconds.
    pub epoch: Instant,
    /// Receives the line's changes after every call that made some (`None`: nothing is kept).
    pub journal: Option<Arc<dyn LineJournal>>,
}

impl SharedLine {
    /// Milliseconds since the epoch.
    pub fn now_ms(&self) -> u64 {
        self.epoch.elapsed().as_millis() as u64
    }

    /// Runs `f` on the locked line. A poisoned lock (a panic while holding it) is taken over:
    /// the line's state is plain data, always consistent between calls.
    pub fn with<T>(&self, f: impl FnOnce(&mut Line) -> T) -> T {
        let mut guard = self
            .line
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        let result = f(&mut guard);
        if let Some(journal) = &self.journal {
            let events = guard.take_events();
            if !events.is_empty() {
                journal.record(&events);
            }
        }
        result
    }
}
