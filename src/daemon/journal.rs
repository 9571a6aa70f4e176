//! The result store behind the line state: results are committed here before the PLC can
//! see them, and every change the line journals (acknowledgements, drops, control) is
//! recorded while the line's lock is still held, so the store's order is the line's order. The
//! store is blocking (an fsync per call), so it is only called from the worker thread and from
//! the line's lock holders, never held across an `.await`.

use std::sync::{Arc, Mutex, PoisonError};

use crate::line::{LineEvent, LineJournal};
use crate::store::{Evidence, Pruned, ResultStore, Retention, StoredResult};

/// The store, shared by the worker (commits) and the line (events).
#[derive(Debug, Clone)]
pub struct StoreJournal {
    store: Arc<Mutex<ResultStore>>,
}

impl StoreJournal {
    /// Wraps an opened store.
    pub fn new(store: ResultStore) -> Self {
        Self {
            store: Arc::new(Mutex::new(store)),
        }
    }

    /// Makes a prepared result durable and returns its row id. A failure (disk full, I/O
    /// error) is logged and the result still goes to the PLC: a verdict the line waits for
    /// matters more than its survival of a restart.
    pub fn commit(&self, row: &StoredResult) -> Option<i64> {
        let mut store = self.store.lock().unwrap_or_else(PoisonError::into_inner);
        store
            .commit_result(row)
            .inspect_err(|err| {
                tracing::error!(seq = row.published.seq, "result not stored: {err}");
            })
            .ok()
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

    /// One batch of pruning, the lock held for it only (the pruner, between the worker's
    /// commits).
    pub fn prune_batch(&self, retention: &Retention) -> Result<Pruned, crate::store::StoreError> {
        let mut store = self.store.lock().unwrap_or_else(PoisonError::into_inner);
        store.prune_batch(retention)
    }

    /// This start's boot id, as the store recorded it.
    pub fn boot_id(&self) -> String {
        let store = self.store.lock().unwrap_or_else(PoisonError::into_inner);
        store.boot().id.clone()
    }
}

impl LineJournal for StoreJournal {
    fn record(&self, events: &[LineEvent]) {
        let mut store = self.store.lock().unwrap_or_else(PoisonError::into_inner);
        if let Err(err) = store.record(events) {
            tracing::error!(events = events.len(), "line changes not stored: {err}");
        }
    }
}
