//! The history's retention (`[store] keep_days`, `keep_rows`): a timer task that prunes the
//! oldest results in small batches on the blocking pool, taking the store's lock for one batch
//! at a time so the worker's commits slip in between; the results the PLC still waits for are
//! never pruned. The evidence files of pruned rows are deleted with them.

use std::time::Duration;

use tokio_util::sync::CancellationToken;

use crate::config::StoreSettings;
use crate::store::Retention;

use super::journal::StoreJournal;

/// Rows per batch: a few milliseconds of the store's lock.
const BATCH: usize = 500;
/// Pause between batches, so the worker's commits come first.
const BETWEEN_BATCHES: Duration = Duration::from_millis(50);
/// How often to look for rows to prune.
const EVERY: Duration = Duration::from_secs(600);

/// The retention `[store]` asks for, sparing `fifo_depth` waiting results; `None`: keep all.
pub(super) fn retention(store: &StoreSettings, fifo_depth: usize) -> Option<Retention> {
    (store.max_age.is_some() || store.max_rows.is_some()).then_some(Retention {
        max_age: store.max_age,
        max_rows: store.max_rows,
        batch: BATCH,
        keep_waiting: fifo_depth,
    })
}

/// Prunes at start and every [`EVERY`] until `shutdown`.
pub(super) async fn prune(
    journal: StoreJournal,
    retention: Retention,
    shutdown: CancellationToken,
) {
    let mut tick = tokio::time::interval(EVERY);
    loop {
        tokio::select! {
            _ = shutdown.cancelled() => return,
            _ = tick.tick() => {}
        }
        let mut total = 0;
        loop {
            let journal = journal.clone();
            let batch = tokio::task::spawn_blocking(move || {
                let pruned = journal.prune_batch(&retention)?;
                for file in &pruned.evidence {
                    let _ = std::fs::remove_file(file);
                }
                Ok::<_, crate::store::StoreError>(pruned.rows)
            })
            .await;
            match batch {
                Ok(Ok(rows)) => {
                    total += rows;
                    if rows < retention.batch {
                        break;
                    }
                }
                Ok(Err(err)) => {
                    tracing::warn!("history not pruned: {err}");
                    break;
                }
                Err(_) => break,
            }
            tokio::select! {
                _ = shutdown.cancelled() => return,
                _ = tokio::time::sleep(BETWEEN_BATCHES) => {}
            }
        }
        if total > 0 {
            tracing::info!(
                rows = total,
                "history pruned ([store] keep_days, keep_rows)"
            );
        }
    }
}
