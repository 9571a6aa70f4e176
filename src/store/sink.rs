//! Delivery cursors of the outward sinks (`sink_cursors`, schema v3): per sink (`mqtt`, …) the
//! id of the newest result it has delivered, every older one delivered too. Results go out in
//! id order, so this one number is a sink's whole store-and-forward state: what lies above it
//! is the sink's backlog.

use rusqlite::{OptionalExtension, params};

use super::{ResultStore, StoreError, StoreReader, now_us};

impl ResultStore {
    /// The cursor of `sink`, made on its first use: a sink new to this store starts at the
    /// newest result already stored (0 in an empty store), so that turning it on does not send
    /// the whole history; what comes after is delivered. Durable when it returns.
    pub fn start_sink_cursor(&mut self, sink: &str) -> Result<i64, StoreError> {
        let conn = &mut self.conn;
        let started = (|| {
            let tx = conn.transaction()?;
            let existing: Option<i64> = tx
                .query_row(
                    "SELECT delivered_id FROM sink_cursors WHERE sink = ?1",
                    [sink],
                    |row| row.get(0),
                )
                .optional()?;
            let delivered = match existing {
                Some(id) => id,
                None => {
                    let newest: i64 =
                        tx.query_row("SELECT coalesce(max(id), 0) FROM results", [], |row| {
                            row.get(0)
                        })?;
                    tx.execute(
                        "INSERT INTO sink_cursors (sink, delivered_id, updated_us)
                         VALUES (?1, ?2, ?3)",
                        params![sink, newest, now_us()],
                    )?;
                    newest
                }
            };
            tx.commit()?;
            Ok(delivered)
        })();
        started.map_err(|e| self.sqlite(e))
    }

    /// Moves the cursor of `sink` to `delivered_id` (never back: a smaller id changes
    /// nothing). Durable when it returns.
    pub fn advance_sink_cursor(&mut self, sink: &str, delivered_id: i64) -> Result<(), StoreError> {
        self.conn
            .execute(
                "INSERT INTO sink_cursors (sink, delivered_id, updated_us) VALUES (?1, ?2, ?3)
                 ON CONFLICT (sink) DO UPDATE SET delivered_id = excluded.delivered_id,
                                                  updated_us = excluded.updated_us
                 WHERE excluded.delivered_id > sink_cursors.delivered_id",
                params![sink, delivered_id, now_us()],
            )
            .map(drop)
            .map_err(|e| self.sqlite(e))
    }
}

impl StoreReader {
    /// The cursor of `sink`; `None` when it has never been started.
    pub fn sink_cursor(&self, sink: &str) -> Result<Option<i64>, StoreError> {
        self.conn()
            .query_row(
                "SELECT delivered_id FROM sink_cursors WHERE sink = ?1",
                [sink],
                |row| row.get(0),
            )
            .optional()
            .map_err(|cause| self.sqlite(cause))
    }

    /// How many stored results lie after row `id`: a sink's backlog when `id` is its cursor.
    pub fn count_after(&self, id: i64) -> Result<u64, StoreError> {
        self.conn()
            .query_row("SELECT count(*) FROM results WHERE id > ?1", [id], |row| {
                row.get::<_, i64>(0)
            })
            .map(|n| n.max(0) as u64)
            .map_err(|cause| self.sqlite(cause))
    }

    fn sqlite(&self, cause: rusqlite::Error) -> StoreError {
        StoreError::Sqlite {
            path: self.path().to_owned(),
            cause,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::line::{PieceReport, Published};
    use crate::measurand::PerMeasurand;
    use crate::store::StoredResult;
    use crate::verdict::MeasurandVerdict;

    fn stored() -> StoredResult {
        let dim = MeasurandVerdict {
            value_um: Some(150_000),
            deviation_um: Some(0),
            deviation_cpct: Some(0),
            grade: 1,
            pass: true,
            too_small: false,
            too_large: false,
        };
        StoredResult {
            published: Published {
                seq: 1,
                piece_no: 1,
                piece_tag: 0,
                report: PieceReport {
                    pass: true,
                    valid: true,
                    measurands: PerMeasurand::from_array([dim, dim, dim]),
                    overall_grade: 1,
                    quality: 1000,
                    quality_flags: 0,
                    recipe_id: 1,
                    timestamp_us: 1_765_785_600_000_000,
                    frame_id: 1,
                    latency_ms: 5,
                    profile: None,
                },
            },
            recipe: None,
            buffered: true,
            frames_used: 3,
            spread_mm: PerMeasurand::from_array([None, None, None]),
            provenance: Default::default(),
            evidence: Default::default(),
        }
    }

    #[test]
    fn a_new_sink_starts_at_the_newest_row_and_only_moves_forward() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("t.db");
        let (mut store, _) = ResultStore::open(&path, "test", 8).expect("open");
        let first = store.commit_result(&stored()).expect("commit");
        let second = store.commit_result(&stored()).expect("commit");
        assert_eq!(store.start_sink_cursor("mqtt").expect("start"), second);
        let third = store.commit_result(&stored()).expect("commit");
        // A second start keeps the cursor where it was.
        assert_eq!(store.start_sink_cursor("mqtt").expect("start"), second);
        let reader = StoreReader::open(&path).expect("reader");
        assert_eq!(reader.count_after(second).expect("count"), 1);
        store.advance_sink_cursor("mqtt", third).expect("advance");
        store.advance_sink_cursor("mqtt", first).expect("back");
        assert_eq!(reader.sink_cursor("mqtt").expect("cursor"), Some(third));
        assert_eq!(reader.sink_cursor("other").expect("cursor"), None);
        assert_eq!(reader.count_after(third).expect("count"), 0);
    }
}
