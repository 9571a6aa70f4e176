//! Filtered reads of the history for the statistics (`treadgauge stats`): the selection by
//! recipe, by frame time and by count is made in SQL, on the `results_recipe_time` and
//! `results_time` indexes, so that a long history is not read whole to keep its tail.

use rusqlite::params;

use super::{ResultRecord, StoreError, StoreReader, rows};

impl StoreReader {
    /// The records in id (production) order, only those of recipe `recipe_id` if given, only
    /// those whose frame time is at or after `since_us` (µs since the Unix epoch) if given, and
    /// of these only the newest `last` if given.
    pub fn select_records(
        &self,
        recipe_id: Option<u16>,
        since_us: Option<u64>,
        last: Option<usize>,
    ) -> Result<Vec<ResultRecord>, StoreError> {
        // `time_us` holds the u64's bit pattern; frame times are far below i64::MAX.
        let since = since_us.map(|us| i64::try_from(us).unwrap_or(i64::MAX));
        // SQLite reads a negative LIMIT as no limit.
        let limit = last.map_or(-1, |n| i64::try_from(n).unwrap_or(i64::MAX));
        let read = || -> rusqlite::Result<Vec<ResultRecord>> {
            let mut stmt = self.conn().prepare(
                "SELECT * FROM (SELECT * FROM results
                                WHERE (?1 IS NULL OR recipe_id = ?1)
                                  AND (?2 IS NULL OR time_us >= ?2)
                                ORDER BY id DESC LIMIT ?3)
                 ORDER BY id",
            )?;
            stmt.query_map(params![recipe_id, since, limit], rows::record)?
                .collect()
        };
        read().map_err(|cause| StoreError::Sqlite {
            path: self.path().to_owned(),
            cause,
        })
    }
}
