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
        let (result, durable) = self.with_deferred(f);
        if let Some(durable) = durable {
            durable.wait();
        }
        result
    }

    /// As [`Self::with`], but the wait for the events' write is handed to the caller (`None`:
    /// `f` made none), to run where blocking is allowed, before the answer goes out: the
    /// Modbus server waits on tokio's blocking pool, so its workers go on serving reads.
    pub fn with_deferred<T>(&self, f: impl FnOnce(&mut Line) -> T) -> (T, Option<Durable>) {
        let mut guard = self
            .line
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        let result = f(&mut guard);
        let durable = self.journal.as_ref().and_then(|journal| {
            let events = guard.take_events();
            (!events.is_empty()).then(|| Durable {
                ticket: journal.enqueue(events),
                journal: journal.clone(),
            })
        });
        (result, durable)
    }
}

/// Events queued in the journal, to wait for ([`SharedLine::with_deferred`]).
#[derive(Debug)]
#[must_use = "the events are durable only once waited for"]
pub struct Durable {
    journal: Arc<dyn LineJournal>,
    ticket: u64,
}

impl Durable {
    /// Blocks until the events are written (or their write failed and was reported).
    pub fn wait(self) {
        self.journal.wait(self.ticket);
    }
}

#[cfg(test)]
mod tests {
    use std::sync::mpsc;
    use std::time::Duration;

    use super::*;
    use crate::line::{Control, LineCommands, LineRestore, LineSettings};

    /// A journal whose writes take until the test lets them go.
    #[derive(Debug)]
    struct HeldJournal {
        queued: Mutex<Vec<LineEvent>>,
        release: Mutex<mpsc::Receiver<()>>,
    }

    impl LineJournal for HeldJournal {
        fn enqueue(&self, events: Vec<LineEvent>) -> u64 {
            let mut queued = self.queued.lock().expect("lock");
            queued.extend(events);
            queued.len() as u64
        }

        fn wait(&self, _ticket: u64) {
            let _ = self.release.lock().expect("lock").recv();
        }
    }

    #[test]
    fn a_read_goes_on_while_a_write_waits_for_its_events_to_be_durable() {
        let (release, held) = mpsc::channel();
        let journal = Arc::new(HeldJournal {
            queued: Mutex::default(),
            release: Mutex::new(held),
        });
        let mut line = Line::new(
            LineSettings {
                fifo_depth: 4,
                read_only: false,
                plc_heartbeat_timeout_ms: 2000,
                buffered: true,
                replay: false,
                version: [0, 1, 0],
            },
            None,
            0,
        );
        line.restore(LineRestore::default());
        let shared = SharedLine {
            line: Arc::new(Mutex::new(line)),
            epoch: Instant::now(),
            journal: Some(journal.clone()),
        };
        let writer = {
            let shared = shared.clone();
            std::thread::spawn(move || {
                let latest = LineCommands {
                    control: Some(Control {
                        measure_enabled: true,
                        buffered: false,
                    }),
                    ..LineCommands::default()
                };
                shared.with(|m| m.apply(latest, 0));
            })
        };
        while journal.queued.lock().expect("lock").is_empty() {
            std::thread::yield_now();
        }
        // The write's events are queued and it waits for them; a read takes the lock now.
        let (read, done) = mpsc::channel();
        let reader = shared.clone();
        std::thread::spawn(move || {
            let _ = read.send(reader.with(|m| m.status(0).buffered));
        });
        let seen = done
            .recv_timeout(Duration::from_secs(30))
            .expect("the read is not held behind the write's durable write");
        assert!(!seen, "it sees the write's change");
        assert!(!writer.is_finished(), "the write still waits");
        release.send(()).expect("release");
        writer.join().expect("writer");
        assert_eq!(
            *journal.queued.lock().expect("lock"),
            vec![
                LineEvent::FifoCleared,
                LineEvent::Control(crate::line::ControlState {
                    measure_enabled: true,
                    buffered: false,
                    plc_recipe: None,
                })
            ]
        );
    }
}
