//! The result store behind the line state: results are committed here before the PLC can
//! see them, and every change the line journals (acknowledgements, drops, control) is queued
//! here while the line's lock is held, so the store's order is the line's order, and written
//! after the lock is released: one transaction for everything queued (a group commit), under
//! the store's own lock, so a PLC's read never waits for an fsync. The store is blocking (an
//! fsync per write), so it is only called from the worker thread, the line's callers after
//! the lock and `spawn_blocking`, never held across an `.await`.
//!
//! Failures are logged here once per episode (not once per piece), and told to the PLC
//! through the line's diagnostic flags ([`StoreJournal::show_health`]).

use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

use crate::line::{Line, LineEvent, LineJournal};
use crate::store::{
    Evidence, Pruned, ResultStore, Retention, SinkCursor, Sinks, StoredResult, WriteReport,
};

/// The events queued under the line's lock, not yet written.
#[derive(Debug, Default)]
struct Queue {
    events: Vec<LineEvent>,
    /// The ticket of the newest batch queued.
    last_ticket: u64,
}

/// What the log and the PLC have been told.
#[derive(Debug, Default)]
struct Told {
    /// The store is failing to write (results wait in the spill).
    failing: AtomicBool,
    /// The spill is full and dropping.
    overflowing: AtomicBool,
    /// The high-water mark cannot be written.
    mark_failing: AtomicBool,
    /// Results were lost since the PLC was last told.
    lost_untold: AtomicBool,
    /// Results in the spill after the last write.
    spilled: AtomicUsize,
}

/// The store, shared by the worker (commits) and the line (events).
#[derive(Debug, Clone)]
pub struct StoreJournal {
    store: Arc<Mutex<ResultStore>>,
    queue: Arc<Mutex<Queue>>,
    /// Every ticket up to this one is written (or failed and spilled).
    written: Arc<AtomicU64>,
    told: Arc<Told>,
    /// The spill's capacity, for the log.
    spill_rows: usize,
}

impl StoreJournal {
    /// Wraps an opened store whose spill holds `spill_rows` results.
    pub fn new(store: ResultStore, spill_rows: usize) -> Self {
        Self {
            store: Arc::new(Mutex::new(store)),
            queue: Arc::default(),
            written: Arc::default(),
            told: Arc::default(),
            spill_rows,
        }
    }

    /// Makes a prepared result durable (with the events queued before it, in one
    /// transaction) and returns its row id. A failure (disk full, I/O error) is logged, the
    /// result waits in the spill (written, with this id, when the store can write again),
    /// and it still goes to the PLC: a verdict the line waits for matters more than its
    /// survival of a restart. The high-water mark is written before this returns either way.
    pub fn commit(&self, row: &StoredResult) -> i64 {
        let mut store = self.store.lock().unwrap_or_else(PoisonError::into_inner);
        let (events, ticket) = self.take_queued();
        let report = store.write(events, Some(row));
        self.written.fetch_max(ticket, Ordering::SeqCst);
        self.told_of(&store, &report);
        report.id
    }

    /// Tries again to write what waits in the spill (the daemon's timer); does nothing when
    /// nothing waits.
    pub fn retry(&self) {
        if self.told.spilled.load(Ordering::SeqCst) == 0 {
            return;
        }
        let mut store = self.store.lock().unwrap_or_else(PoisonError::into_inner);
        let (events, ticket) = self.take_queued();
        let report = store.write(events, None);
        self.written.fetch_max(ticket, Ordering::SeqCst);
        self.told_of(&store, &report);
    }

    /// Puts the store's state into the line's diagnostic flags: writing or not, and a loss
    /// (latched there until the PLC clears latched errors).
    pub fn show_health(&self, line: &mut Line) {
        line.set_store_failing(self.told.spilled.load(Ordering::SeqCst) > 0);
        if self.told.lost_untold.swap(false, Ordering::SeqCst) {
            line.raise_store_loss();
        }
    }

    /// The queued events and the ticket of the newest among them.
    fn take_queued(&self) -> (Vec<LineEvent>, u64) {
        let mut queue = self.queue.lock().unwrap_or_else(PoisonError::into_inner);
        (std::mem::take(&mut queue.events), queue.last_ticket)
    }

    /// Logs what a write did that the log has not been told yet, and keeps the PLC's flags.
    fn told_of(&self, store: &ResultStore, report: &WriteReport) {
        let told = &self.told;
        told.spilled.store(report.spilled, Ordering::SeqCst);
        let path = store.path().display();
        match &report.error {
            Some(err) => {
                if !told.failing.swap(true, Ordering::SeqCst) {
                    tracing::error!(
                        spilled = report.spilled,
                        "result store cannot write ({err}): results wait in memory (at most \
                         {}) and are written when it can; verdicts go on (PLC IR 32 b1)",
                        self.spill_rows
                    );
                }
            }
            None => {
                if told.failing.swap(false, Ordering::SeqCst) {
                    tracing::warn!(
                        store = %path,
                        written = report.rows_written,
                        "result store writes again: the results kept in memory are written"
                    );
                }
                told.overflowing.store(false, Ordering::SeqCst);
            }
        }
        if report.dropped > 0 && !told.overflowing.swap(true, Ordering::SeqCst) {
            told.lost_untold.store(true, Ordering::SeqCst);
            tracing::error!(
                "result store still cannot write and {} results wait in memory: the oldest \
                 are dropped from now on, counted, and recorded in table losses once it \
                 writes again (PLC IR 32 b2)",
                self.spill_rows
            );
        }
        if report.dropped > 0 {
            told.lost_untold.store(true, Ordering::SeqCst);
        }
        if let Some(lost) = &report.lost_recorded {
            tracing::error!(
                store = %path,
                rows = lost.rows,
                "{} result(s) (rows {}–{}, seq {}–{}) were dropped from memory while the store \
                 could not write: recorded in table losses",
                lost.rows,
                lost.row_ids.0,
                lost.row_ids.1,
                lost.seqs.0,
                lost.seqs.1
            );
        }
        match &report.wal_recovered {
            Some(Ok(())) => tracing::error!(
                store = %path,
                "the store's -wal file was deleted while running: its frames were checkpointed \
                 into the file and the journal opened again; no result lost"
            ),
            Some(Err(problem)) => tracing::error!(
                store = %path,
                "the store's -wal file was deleted while running and could not be recovered \
                 ({problem}): results since the last checkpoint may be lost at a crash; the \
                 high-water mark keeps seqs from being reused"
            ),
            None => {}
        }
        match &report.mark_error {
            Some(err) => {
                if !told.mark_failing.swap(true, Ordering::SeqCst) {
                    tracing::error!(
                        store = %path,
                        "the store's high-water mark (FILE.seq) cannot be written ({err}): a \
                         store lost now could make seqs be reused after a restart"
                    );
                }
            }
            None => {
                if report.id > 0 && told.mark_failing.swap(false, Ordering::SeqCst) {
                    tracing::warn!(store = %path, "the store's high-water mark is written again");
                }
            }
        }
    }

    /// The store itself, for the outward links that write their delivery cursor through it.
    pub fn store(&self) -> Arc<Mutex<ResultStore>> {
        self.store.clone()
    }

    /// Links row `id` to its evidence files (the evidence writer, after writing them); a
    /// failure is logged, the files stay.
    pub fn set_evidence(&self, id: i64, evidence: &Evidence) {
        let mut store = self.store.lock().unwrap_or_else(PoisonError::into_inner);
        if let Err(err) = store.set_evidence(id, evidence) {
            tracing::warn!(row = id, "evidence not linked: {err}");
        }
    }

    /// One batch of pruning, sparing what `sinks` have not delivered, the lock held for it
    /// only (the pruner, between the worker's commits).
    pub fn prune_batch(
        &self,
        retention: &Retention,
        sinks: &Sinks,
    ) -> Result<Pruned, crate::store::StoreError> {
        let mut store = self.store.lock().unwrap_or_else(PoisonError::into_inner);
        store.prune_batch_for(retention, sinks)
    }

    /// The delivery cursors the store holds.
    pub fn sink_cursors(&self) -> Result<Vec<SinkCursor>, crate::store::StoreError> {
        let store = self.store.lock().unwrap_or_else(PoisonError::into_inner);
        store.sink_cursors()
    }

    /// This start's id as the store recorded it (a UUID v7; the store's column and the
    /// records call it `run_id`): the daemon's start, not the machine's boot that journald's
    /// `_BOOT_ID` names.
    pub fn start_id(&self) -> String {
        let store = self.store.lock().unwrap_or_else(PoisonError::into_inner);
        store.run().id.clone()
    }
}

impl LineJournal for StoreJournal {
    fn enqueue(&self, events: Vec<LineEvent>) -> u64 {
        let mut queue = self.queue.lock().unwrap_or_else(PoisonError::into_inner);
        queue.events.extend(events);
        queue.last_ticket += 1;
        queue.last_ticket
    }

    fn wait(&self, ticket: u64) {
        if self.written.load(Ordering::SeqCst) >= ticket {
            return;
        }
        let mut store = self.store.lock().unwrap_or_else(PoisonError::into_inner);
        // Whoever held the store before may have written this batch with its own.
        if self.written.load(Ordering::SeqCst) >= ticket {
            return;
        }
        let (events, last) = self.take_queued();
        let report = store.write(events, None);
        self.written.fetch_max(last, Ordering::SeqCst);
        self.told_of(&store, &report);
    }
}

#[cfg(test)]
mod tests {
    use std::time::Instant;

    use super::*;
    use crate::line::{LineCommands, LineSettings, SharedLine};
    use crate::store::{Evidence, Provenance};

    fn row(published: crate::line::Published) -> StoredResult {
        StoredResult {
            published,
            recipe: None,
            buffered: true,
            frames_used: 1,
            spread_mm: crate::measurand::PerMeasurand::from_array([None; 3]),
            provenance: Provenance::default(),
            evidence: Evidence::default(),
        }
    }

    /// A new start's id is a UUID v7; a store written before (ids of the older, UUID-shaped
    /// but unversioned form) opens, and its old rows read back with their ids beside the new
    /// start's.
    #[test]
    fn the_start_id_is_a_uuid_v7_and_a_store_with_old_form_ids_still_loads() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("old.db");
        std::fs::copy(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("tests/data/store-before-line-state.db"),
            &path,
        )
        .expect("copy the old store");
        let (store, _) = ResultStore::open(&path, "test", 32).expect("the old store opens");
        let journal = StoreJournal::new(store, 16);
        let id = journal.start_id();
        let parsed = uuid::Uuid::parse_str(&id).expect("a UUID");
        assert_eq!(parsed.get_version(), Some(uuid::Version::SortRand), "{id}");
        assert_eq!(
            parsed.hyphenated().to_string(),
            id,
            "lower-case, hyphenated"
        );
        let again = ResultStore::open(&dir.path().join("new.db"), "test", 4)
            .expect("store")
            .1
            .run
            .id;
        assert!(again > id, "v7 ids sort by start: {again} after {id}");
        drop(journal);
        let reader = crate::store::StoreReader::open(&path).expect("reader");
        let old = reader
            .history(&crate::store::HistoryFilter::default())
            .expect("the old rows read");
        assert_eq!(old.len(), 88);
        let old_id = &old[0].run_id;
        assert_ne!(old_id, &id);
        let old_uuid = uuid::Uuid::parse_str(old_id).expect("the old form is UUID-shaped");
        assert_ne!(
            old_uuid.get_version(),
            Some(uuid::Version::SortRand),
            "{old_id}"
        );
    }

    #[test]
    fn events_queued_under_the_lock_go_out_with_the_next_commit_in_order() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("t.db");
        let (store, restored) = ResultStore::open(&path, "test", 4).expect("store");
        let journal = StoreJournal::new(store, 16);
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
        line.restore(restored.line);
        let shared = SharedLine {
            line: Arc::new(Mutex::new(line)),
            epoch: Instant::now(),
            journal: Some(Arc::new(journal.clone())),
        };
        let first = shared.with(|m| m.prepare(Default::default()));
        assert_eq!(journal.commit(&row(first)), 1);
        shared.with(|m| m.show(first));
        // The PLC's acknowledge is queued; its writer has not got the store yet.
        let ack = LineCommands {
            acknowledge: Some(first.seq),
            ..LineCommands::default()
        };
        let ((), durable) = shared.with_deferred(|m| m.apply(ack, 0));
        let durable = durable.expect("the acknowledge is an event");
        let second = shared.with(|m| m.prepare(Default::default()));
        assert_eq!(journal.commit(&row(second)), 2);
        // The commit took the queued acknowledge along, before its row, in one transaction.
        let conn = rusqlite::Connection::open(&path).expect("open");
        let dispositions: Vec<Option<String>> = conn
            .prepare("SELECT disposition FROM results ORDER BY id")
            .and_then(|mut s| s.query_map([], |r| r.get(0))?.collect())
            .expect("rows");
        assert_eq!(dispositions, vec![Some("acknowledged".to_owned()), None]);
        durable.wait();
    }
}
