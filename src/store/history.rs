//! The results history as people and tools ask for it: records filtered by time, recipe and
//! verdict (the indexes of schema v2 serve each: `results_time`, `results_recipe_time`,
//! `results_failed_time`), newest N or all in time order; and the two writes the history needs
//! besides commits: linking a row to its evidence files; and the losses the store recorded
//! (table `losses`, [`LossRecord`]). Pruning is [`super::retain`]'s.

use rusqlite::{Connection, params_from_iter, types::Value};

use super::{ResultRecord, ResultStore, StoreError, StoreReader, rows};
use crate::store::Evidence;

/// Which results to read. Times are µs since the Unix epoch (the frame's UTC time).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct HistoryFilter {
    /// From this time on (inclusive).
    pub since_us: Option<i64>,
    /// Before this time (exclusive).
    pub until_us: Option<i64>,
    /// Judged against this recipe id only.
    pub recipe_id: Option<u16>,
    /// Failed pieces only (`pass` false).
    pub failed_only: bool,
    /// The newest this many of those only.
    pub limit: Option<usize>,
}

impl HistoryFilter {
    /// The `WHERE` clause and its values.
    fn clause(&self) -> (String, Vec<Value>) {
        let mut terms = Vec::new();
        let mut values = Vec::new();
        if let Some(since) = self.since_us {
            terms.push("time_us >= ?");
            values.push(Value::Integer(since));
        }
        if let Some(until) = self.until_us {
            terms.push("time_us < ?");
            values.push(Value::Integer(until));
        }
        if let Some(recipe) = self.recipe_id {
            terms.push("recipe_id = ?");
            values.push(Value::Integer(recipe.into()));
        }
        if self.failed_only {
            // Written as the partial index's own condition, so SQLite can use it.
            terms.push("pass = 0");
        }
        let clause = if terms.is_empty() {
            String::new()
        } else {
            format!("WHERE {}", terms.join(" AND "))
        };
        (clause, values)
    }

    /// The query: matching rows in time order (the newest `limit` of them with a limit).
    fn sql(&self) -> (String, Vec<Value>) {
        let (clause, mut values) = self.clause();
        let sql = match self.limit {
            Some(limit) => {
                values.push(Value::Integer(limit.min(i64::MAX as usize) as i64));
                format!(
                    "SELECT * FROM (SELECT * FROM results {clause}
                                    ORDER BY time_us DESC, id DESC LIMIT ?)
                     ORDER BY time_us, id"
                )
            }
            None => format!("SELECT * FROM results {clause} ORDER BY time_us, id"),
        };
        (sql, values)
    }
}

/// Calls `each` with every record `filter` selects, in time order, without holding them all.
fn for_each<E>(
    conn: &Connection,
    filter: &HistoryFilter,
    mut each: impl FnMut(ResultRecord) -> Result<(), E>,
) -> rusqlite::Result<Result<(), E>> {
    let (sql, values) = filter.sql();
    let mut stmt = conn.prepare(&sql)?;
    let index = rows::ColumnIndex::of(&stmt);
    let mut rows = stmt.query(params_from_iter(values))?;
    while let Some(row) = rows.next()? {
        if let Err(err) = each(super::reader::record(row, Some(&index))?) {
            return Ok(Err(err));
        }
    }
    Ok(Ok(()))
}

/// What [`StoreReader::for_each_record`] can end with.
#[derive(Debug, thiserror::Error)]
pub enum HistoryError<E> {
    /// Reading the store failed.
    #[error(transparent)]
    Store(#[from] StoreError),
    /// The caller's function failed (writing the output, say).
    #[error(transparent)]
    Each(E),
}

impl StoreReader {
    /// The records `filter` selects, in time order (oldest first).
    pub fn history(&self, filter: &HistoryFilter) -> Result<Vec<ResultRecord>, StoreError> {
        let mut out = Vec::new();
        self.for_each_record(filter, |record| {
            out.push(record);
            Ok::<(), std::convert::Infallible>(())
        })
        .map_err(|err| match err {
            HistoryError::Store(err) => err,
            HistoryError::Each(never) => match never {},
        })?;
        Ok(out)
    }

    /// Calls `each` with the records `filter` selects, in time order, one at a time (for
    /// outputs of any length); stops at the first error of `each`.
    pub fn for_each_record<E>(
        &self,
        filter: &HistoryFilter,
        each: impl FnMut(ResultRecord) -> Result<(), E>,
    ) -> Result<(), HistoryError<E>> {
        for_each(self.conn(), filter, each)
            .map_err(|cause| StoreError::Sqlite {
                path: self.path().to_owned(),
                cause,
            })?
            .map_err(HistoryError::Each)
    }

    /// The most stations a profiled result `filter` selects has (0: none is profiled), for
    /// outputs whose columns are fixed before the first row (the CSV's one per station).
    pub fn profile_stations(&self, filter: &HistoryFilter) -> Result<usize, StoreError> {
        let (sql, values) = filter.sql();
        self.conn()
            .query_row(
                &format!(
                    "SELECT coalesce(max(json_array_length(profile, '$.stations')), 0)
                     FROM ({sql})"
                ),
                params_from_iter(values),
                |row| row.get::<_, i64>(0),
            )
            .map(|n| n.max(0) as usize)
            .map_err(|cause| StoreError::Sqlite {
                path: self.path().to_owned(),
                cause,
            })
    }

    /// How many results the store holds.
    pub fn count(&self) -> Result<u64, StoreError> {
        self.conn()
            .query_row("SELECT count(*) FROM results", [], |row| {
                row.get::<_, i64>(0)
            })
            .map(|n| n.max(0) as u64)
            .map_err(|cause| StoreError::Sqlite {
                path: self.path().to_owned(),
                cause,
            })
    }
}

/// A row of `losses`: results the store numbered (and maybe showed) but does not hold, or
/// held but pruned before a sink delivered them. Its JSON (`history --losses --json`) is a
/// contract like [`ResultRecord`]'s: fields are added, never renamed.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct LossRecord {
    /// The row of `losses`.
    pub id: i64,
    /// The run that recorded it.
    pub run_id: String,
    /// When it was recorded (or last extended), RFC 3339 UTC with µs.
    pub recorded: String,
    /// The same, µs since the Unix epoch.
    pub recorded_us: i64,
    /// `behind_mark` (the file was behind its high-water mark at start), `spill_overflow` (the
    /// spill of a failing store was full), `<sink>_backlog` (pruned past the sink's backlog
    /// cap before it delivered them: `mqtt_backlog`).
    pub cause: String,
    /// How many results.
    pub rows: u64,
    /// Their row ids, first and last.
    pub first_row_id: i64,
    pub last_row_id: i64,
    /// Their seqs, first and last.
    pub first_seq: u16,
    pub last_seq: u16,
    /// Line events lost with them (acknowledgements, control writes; `spill_overflow` only).
    pub events: u64,
}

/// Which losses to read: recorded from `since_us` (inclusive) to `until_us` (exclusive), the
/// newest `limit`, in the order they were recorded.
fn losses(
    conn: &Connection,
    since_us: Option<i64>,
    until_us: Option<i64>,
    limit: Option<usize>,
) -> rusqlite::Result<Vec<LossRecord>> {
    let limit = limit.map_or(-1, |n| n.min(i64::MAX as usize) as i64);
    let mut stmt = conn.prepare(
        "SELECT * FROM (SELECT id, run_id, recorded_us, cause, rows, first_row_id, last_row_id,
                               first_seq, last_seq, events
                        FROM losses WHERE recorded_us >= ?1 AND recorded_us < ?2
                        ORDER BY id DESC LIMIT ?3)
         ORDER BY id",
    )?;
    let rows = stmt.query_map(
        rusqlite::params![
            since_us.unwrap_or(i64::MIN),
            until_us.unwrap_or(i64::MAX),
            limit
        ],
        |row| {
            let recorded_us: i64 = row.get(2)?;
            Ok(LossRecord {
                id: row.get(0)?,
                run_id: row.get(1)?,
                recorded: super::record::rfc3339_us(recorded_us.max(0) as u64),
                recorded_us,
                cause: row.get(3)?,
                rows: row.get::<_, i64>(4)?.max(0) as u64,
                first_row_id: row.get(5)?,
                last_row_id: row.get(6)?,
                first_seq: row.get(7)?,
                last_seq: row.get(8)?,
                events: row.get::<_, i64>(9)?.max(0) as u64,
            })
        },
    )?;
    rows.collect()
}

impl StoreReader {
    /// The losses recorded from `since_us` to `until_us` (µs, either open), the newest
    /// `limit` of them, oldest first.
    pub fn losses(
        &self,
        since_us: Option<i64>,
        until_us: Option<i64>,
        limit: Option<usize>,
    ) -> Result<Vec<LossRecord>, StoreError> {
        losses(self.conn(), since_us, until_us, limit).map_err(|cause| StoreError::Sqlite {
            path: self.path().to_owned(),
            cause,
        })
    }
}

impl ResultStore {
    /// Links row `id` to its evidence files (or unlinks it, with [`Evidence::default`]).
    pub fn set_evidence(&mut self, id: i64, evidence: &Evidence) -> Result<(), StoreError> {
        self.conn
            .execute(
                "UPDATE results SET evidence_report = ?1, evidence_cloud = ?2 WHERE id = ?3",
                rusqlite::params![evidence.report, evidence.cloud, id],
            )
            .map(drop)
            .map_err(|e| self.sqlite(e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_filter_uses_its_index() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("h.db");
        drop(ResultStore::open(&path, "test", 4).expect("open"));
        let reader = StoreReader::open(&path).expect("reader");
        let plan = |filter: HistoryFilter| {
            let (sql, values) = filter.sql();
            let mut stmt = reader
                .conn()
                .prepare(&format!("EXPLAIN QUERY PLAN {sql}"))
                .expect("plan");
            let rows = stmt
                .query_map(params_from_iter(values), |row| row.get::<_, String>(3))
                .expect("query");
            rows.collect::<rusqlite::Result<Vec<_>>>()
                .expect("rows")
                .join("; ")
        };
        let since = plan(HistoryFilter {
            since_us: Some(1),
            ..Default::default()
        });
        assert!(since.contains("results_time"), "{since}");
        let recipe = plan(HistoryFilter {
            recipe_id: Some(2),
            since_us: Some(1),
            ..Default::default()
        });
        assert!(recipe.contains("results_recipe_time"), "{recipe}");
        let failed = plan(HistoryFilter {
            failed_only: true,
            limit: Some(10),
            ..Default::default()
        });
        assert!(failed.contains("results_failed_time"), "{failed}");
    }
}
