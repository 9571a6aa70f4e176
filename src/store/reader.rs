//! Reading a store without writing to it, for tools beside the daemon (`history`, `stats`)
//! and for the daemon's own outward links, so they never wait on the worker's connection; and a
//! row read back as the history's record.
//! WAL lets such readers run while the daemon commits; a reader sees whole transactions only.

use std::path::{Path, PathBuf};

use rusqlite::{Connection, OpenFlags, Row, params};

use super::{ResultStore, StoreError, rows, schema};
use crate::store::ResultRecord;

/// A store opened read-only.
#[derive(Debug)]
pub struct StoreReader {
    conn: Connection,
    path: PathBuf,
}

impl StoreReader {
    /// Opens the store at `path` read-only. A missing file, a file that is not a treadgauge
    /// store (no schema version), an older schema (the daemon migrates it at its next start)
    /// and a newer one are errors naming the file; nothing is created, migrated or moved.
    pub fn open(path: &Path) -> Result<Self, StoreError> {
        let sqlite = |cause| StoreError::Sqlite {
            path: path.to_owned(),
            cause,
        };
        if !path.is_file() {
            return Err(StoreError::Missing {
                path: path.to_owned(),
            });
        }
        let conn = Connection::open_with_flags(
            path,
            OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX,
        )
        .map_err(sqlite)?;
        conn.busy_timeout(std::time::Duration::from_secs(5))
            .map_err(sqlite)?;
        let found = schema::version(&conn).map_err(sqlite)?;
        if found == 0 {
            return Err(StoreError::NotAStore {
                path: path.to_owned(),
            });
        }
        if found < schema::CURRENT {
            return Err(StoreError::TooOld {
                path: path.to_owned(),
                found,
                known: schema::CURRENT,
            });
        }
        if found > schema::CURRENT {
            return Err(StoreError::TooNew {
                path: path.to_owned(),
                found,
                known: schema::CURRENT,
            });
        }
        Ok(Self {
            conn,
            path: path.to_owned(),
        })
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The records in id order after row `after` (exclusive), at most `limit`.
    pub fn records_after(&self, after: i64, limit: usize) -> Result<Vec<ResultRecord>, StoreError> {
        records_after(&self.conn, after, limit).map_err(|cause| StoreError::Sqlite {
            path: self.path.clone(),
            cause,
        })
    }

    /// The connection, for the store's query modules.
    pub(super) fn conn(&self) -> &Connection {
        &self.conn
    }
}

impl ResultStore {
    /// The records in id order after row `after` (exclusive), at most `limit`.
    pub fn records_after(&self, after: i64, limit: usize) -> Result<Vec<ResultRecord>, StoreError> {
        records_after(&self.conn, after, limit).map_err(|e| self.sqlite(e))
    }
}

fn records_after(
    conn: &Connection,
    after: i64,
    limit: usize,
) -> rusqlite::Result<Vec<ResultRecord>> {
    let mut stmt = conn.prepare("SELECT * FROM results WHERE id > ?1 ORDER BY id LIMIT ?2")?;
    stmt.query_map(params![after, limit.min(i64::MAX as usize) as i64], |row| {
        record(row, None)
    })?
    .collect()
}

/// The history's record of a row (selected with `SELECT *`), its columns found through `index`
/// where one was built ([`rows::record_parts`]).
pub(super) fn record(
    row: &Row,
    index: Option<&rows::ColumnIndex>,
) -> rusqlite::Result<ResultRecord> {
    let (id, run_id, stored) = rows::record_parts(row, index)?;
    Ok(ResultRecord::of(id, &run_id, &stored))
}
