//! The line state shared between the daemon's tasks and its transports ([`SharedLine`]): one
//! lock, so that every caller (a Modbus request, a publish, a status read) sees one consistent
//! snapshot, the clock the line's milliseconds count from, and the [`LineJournal`] that is
//! handed every batch of events while the lock is still held (so in the line's order) and
//! writes them after it is released (so no caller waits on the lock for a disk).

use std::sync::{Arc, Mutex};
use std::time::Instant;

use super::journal::LineEvent;
use super::state::Line;

/// Where the line's journal goes (the result store). Every batch of [`LineEvent`]s is queued
/// while the line's lock is still held, so the journal has them in the line's order; the
/// caller then waits, without the lock, until they are durable, before the PLC gets the answer
/// to the request that caused them. Meanwhile other callers (a PLC's reads) take the lock.
pub trait LineJournal: Send + Sync + std::fmt::Debug {
    /// Queues the changes, oldest first, behind those queued before: quick, no I/O (it runs
    /// under the line's lock). Returns the ticket to [`Self::wait`] for.
    fn enqueue(&self, events: Vec<LineEvent>) -> u64;

    /// Returns once the changes queued with `ticket`, and all before them, are written (or
    /// their write failed: failures are the journal's to report). Blocks for as long as a
    /// durable write takes; one write may take the batches of several callers.
    fn wait(&self, ticket: u64);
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

    /// Runs `f` on the locked line, then (the lock released) waits until the events it made
    /// are durable. A poisoned lock (a panic while holding it) is taken over: the line's state
    /// is plain data, always consistent between calls.
    pub fn with<T>(&self, f: impl FnOnce(&mut Line) -> T) -> T {
        let (result, ticket) = {
            let mut guard = self
                .line
                .lock()
                .unwrap_or_else(|poisoned| poisoned.into_inner());
            let result = f(&mut guard);
            let ticket = self.journal.as_ref().and_then(|journal| {
                let events = guard.take_events();
                (!events.is_empty()).then(|| journal.enqueue(events))
            });
            (result, ticket)
        };
        if let (Some(journal), Some(ticket)) = (&self.journal, ticket) {
            journal.wait(ticket);
        }
        result
    }
}
