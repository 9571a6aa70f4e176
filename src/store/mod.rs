//! The embedded result store (SQLite, one file): every published result with the recipe it was
//! judged against and the boot that made it, acknowledgements, and the PLC-written control
//! state, so that a restart resumes the handshake where it stood (issue 13) and the results
//! history can be read from the same file (issue 14).
//!
//! Durability: WAL journal, `synchronous = FULL`, so a call that returned `Ok` survives a
//! kill -9 or a power cut. Opening checks the file (`PRAGMA quick_check`); a file that is not a
//! database or is damaged is moved aside to `FILE.corrupt-<UTC time>` (with its `-wal`/`-shm`)
//! and reported as a [`StoreWarning`], and a fresh store is started; it is never overwritten.
//! A schema newer than this build knows is refused by name. The store is blocking: call it
//! from the worker thread or `spawn_blocking`, not from an async task that must stay quick.

mod history;
mod reader;
mod record;
mod rows;
mod schema;
mod sink;

use std::hash::{BuildHasher, Hasher};
use std::path::{Path, PathBuf};
use std::time::Duration;

use rusqlite::{Connection, ErrorCode, OptionalExtension, params};

use crate::line::{ControlState, LineEvent, LineRestore, Published};

pub use history::{HistoryError, HistoryFilter, Pruned};
pub use reader::StoreReader;
pub use record::{Grades, ResultRecord, ValuesMm};
pub use rows::{Evidence, Provenance, StoredResult, spread_mm};
pub use schema::CURRENT as SCHEMA_VERSION;

/// Values of the `disposition` column: why a result no longer waits (NULL: it still does).
mod disposition {
    /// The PLC acknowledged it.
    pub const ACKNOWLEDGED: &str = "acknowledged";
    /// The FIFO overflowed and it was dropped unread.
    pub const DROPPED: &str = "dropped";
    /// The handshake mode changed and the FIFO was cleared.
    pub const CLEARED: &str = "cleared";
    /// Published in latest mode: nothing waits for an acknowledge.
    pub const UNBUFFERED: &str = "unbuffered";
}

/// What went wrong with the store; every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// SQLite failed on the file.
    #[error("store {path}: {cause}")]
    Sqlite {
        /// The store file.
        path: PathBuf,
        /// SQLite's error.
        #[source]
        cause: rusqlite::Error,
    },
    /// The directory the file is to be in does not exist.
    #[error(
        "store {path}: its directory does not exist (create it, or let systemd's \
         StateDirectory do it)"
    )]
    NoDirectory {
        /// The store file.
        path: PathBuf,
    },
    /// The file to read does not exist (readers never create one).
    #[error("store {path}: no such file")]
    Missing {
        /// The store file.
        path: PathBuf,
    },
    /// The file is a database but not a treadgauge store (it has no schema version).
    #[error("store {path} is not a treadgauge result store (no schema version)")]
    NotAStore {
        /// The file.
        path: PathBuf,
    },
    /// The file has an older schema than this build reads (readers do not migrate).
    #[error(
        "store {path} has schema version {found}, this treadgauge reads version {known}: \
         start the daemon on it once (it migrates the file), then read it again"
    )]
    TooOld {
        /// The store file.
        path: PathBuf,
        /// Its schema version.
        found: u32,
        /// The version this build reads.
        known: u32,
    },
    /// The file was written by a newer treadgauge.
    #[error(
        "store {path} has schema version {found}, this treadgauge knows up to {known}: \
         use a newer treadgauge or another [store] path"
    )]
    TooNew {
        /// The store file.
        path: PathBuf,
        /// Its schema version.
        found: u32,
        /// The newest this build knows.
        known: u32,
    },
    /// A damaged file could not be moved aside (so it is left alone, and no store is open).
    #[error("store {path} is damaged ({problem}) and could not be moved to {to}: {cause}")]
    MoveAside {
        /// The store file.
        path: PathBuf,
        /// What was wrong with it.
        problem: String,
        /// Where it was to go.
        to: PathBuf,
        /// Why the rename failed.
        #[source]
        cause: std::io::Error,
    },
}

/// Something the caller should log at start; the store works on.
#[derive(Debug, Clone, PartialEq)]
pub enum StoreWarning {
    /// The file was damaged: it now lies at `moved_to` and a fresh store was started.
    MovedAside {
        /// The store file.
        path: PathBuf,
        /// Where the damaged file is now.
        moved_to: PathBuf,
        /// What was wrong with it.
        problem: String,
    },
    /// The saved PLC recipe could not be read back; the configuration's is in force.
    UnreadableRecipe {
        /// The store file.
        path: PathBuf,
        /// Why.
        problem: String,
    },
}

impl std::fmt::Display for StoreWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::MovedAside {
                path,
                moved_to,
                problem,
            } => write!(
                f,
                "store {} was damaged ({problem}): moved to {} and a fresh store started; \
                 results not yet acknowledged before are not restored",
                path.display(),
                moved_to.display()
            ),
            Self::UnreadableRecipe { path, problem } => write!(
                f,
                "store {}: the saved PLC recipe is unreadable ({problem}); the configuration's \
                 recipe is in force",
                path.display()
            ),
        }
    }
}

/// This start of the daemon, as recorded in the `boots` table.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Boot {
    /// A 128-bit id in UUID form (time and a random part), unique per start.
    pub id: String,
    /// When the store was opened, RFC 3339 UTC.
    pub started_at: String,
    /// The software version given to [`ResultStore::open`].
    pub software_version: String,
}

/// What [`ResultStore::open`] found: the state to resume and what to log.
#[derive(Debug, Clone)]
pub struct Restored {
    /// For [`crate::line::Line::restore`].
    pub line: LineRestore,
    /// This start.
    pub boot: Boot,
    /// To log as warnings (a damaged file moved aside, …).
    pub warnings: Vec<StoreWarning>,
}

/// How much history to keep ([`ResultStore::prune`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Retention {
    /// Rows whose frame time is older than this go (none if `None`).
    pub max_age: Option<Duration>,
    /// Only the newest this many rows stay (no cap if `None`).
    pub max_rows: Option<u64>,
    /// At most this many rows per call, so the lock on the file is held only briefly.
    pub batch: usize,
    /// The newest this many waiting (unacknowledged) rows are never pruned: pass the FIFO
    /// depth, so a restart can still restore them.
    pub keep_waiting: usize,
}

/// The open store.
#[derive(Debug)]
pub struct ResultStore {
    conn: Connection,
    path: PathBuf,
    boot: Boot,
}

impl ResultStore {
    /// Opens (or creates) the store at `path`, migrates it forward, records this boot and
    /// returns what to resume: the newest `fifo_depth` waiting results in order, the last seq
    /// and piece number used, the last acknowledged seq and the saved control state. A missing
    /// parent directory is an error naming the path (the store does not create directories:
    /// systemd's `StateDirectory` does).
    pub fn open(
        path: &Path,
        software_version: &str,
        fifo_depth: usize,
    ) -> Result<(Self, Restored), StoreError> {
        let mut warnings = Vec::new();
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty())
            && !dir.is_dir()
        {
            return Err(StoreError::NoDirectory {
                path: path.to_owned(),
            });
        }
        let mut conn = match check(path)? {
            Ok(conn) => conn,
            Err(problem) => {
                let moved_to = move_aside(path, &problem)?;
                warnings.push(StoreWarning::MovedAside {
                    path: path.to_owned(),
                    moved_to,
                    problem,
                });
                connect(path)?
            }
        };
        let sqlite = |cause| StoreError::Sqlite {
            path: path.to_owned(),
            cause,
        };
        let found = schema::version(&conn).map_err(sqlite)?;
        if found > schema::CURRENT {
            return Err(StoreError::TooNew {
                path: path.to_owned(),
                found,
                known: schema::CURRENT,
            });
        }
        schema::migrate(&mut conn, schema::CURRENT).map_err(sqlite)?;
        let boot = new_boot(software_version);
        conn.execute(
            "INSERT INTO boots (boot_id, started_us, started_at, software_version)
             VALUES (?1, ?2, ?3, ?4)",
            params![boot.id, now_us(), boot.started_at, boot.software_version],
        )
        .map_err(sqlite)?;
        let store = Self {
            conn,
            path: path.to_owned(),
            boot: boot.clone(),
        };
        let line = store.resume_state(fifo_depth, &mut warnings)?;
        Ok((
            store,
            Restored {
                line,
                boot,
                warnings,
            },
        ))
    }

    /// The store file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// This start.
    pub fn boot(&self) -> &Boot {
        &self.boot
    }

    fn sqlite(&self, cause: rusqlite::Error) -> StoreError {
        StoreError::Sqlite {
            path: self.path.clone(),
            cause,
        }
    }

    /// Makes `result` durable: one row, with the last seq and piece number used, in one
    /// transaction. When this returns `Ok` the result survives a crash; call it before
    /// [`crate::line::Line::show`]. Returns the row id (the history's key: unlike seq,
    /// it never wraps and is never reused).
    pub fn commit_result(&mut self, result: &StoredResult) -> Result<i64, StoreError> {
        let columns = rows::columns(result, &self.boot.id, now_us());
        let sql = rows::insert_sql(&columns);
        let p = &result.published;
        let conn = &mut self.conn;
        let written = (|| {
            let tx = conn.transaction()?;
            tx.execute(
                &sql,
                rusqlite::params_from_iter(columns.iter().map(|(_, v)| v)),
            )?;
            let id = tx.last_insert_rowid();
            tx.execute(
                "UPDATE resume SET last_seq = ?1, last_piece_no = ?2 WHERE id = 1",
                params![p.seq, p.piece_no],
            )?;
            tx.commit()?;
            Ok(id)
        })();
        written.map_err(|e| self.sqlite(e))
    }

    /// Records that the PLC acknowledged `seq` (the newest waiting result with that seq; seqs
    /// wrap, waiting ones are unique). A stale seq changes nothing.
    pub fn acknowledge(&mut self, seq: u16) -> Result<(), StoreError> {
        self.record(&[LineEvent::Acknowledged { seq }])
    }

    /// Saves the PLC's control state.
    pub fn save_control(&mut self, control: &ControlState) -> Result<(), StoreError> {
        self.record(&[LineEvent::Control(control.clone())])
    }

    /// Records the line's events ([`crate::line::Line::take_events`]) in order, in one
    /// transaction: durable when it returns.
    pub fn record(&mut self, events: &[LineEvent]) -> Result<(), StoreError> {
        if events.is_empty() {
            return Ok(());
        }
        let now = now_us();
        let conn = &mut self.conn;
        let written = (|| {
            let tx = conn.transaction()?;
            for event in events {
                apply_event(&tx, event, now)?;
            }
            tx.commit()
        })();
        written.map_err(|e| self.sqlite(e))
    }

    /// Deletes at most `retention.batch` of the oldest rows that are beyond the age or the row
    /// cap, sparing the newest `keep_waiting` waiting ones. Returns how many went; call it
    /// again (off the worker, between pieces) until it returns less than the batch.
    pub fn prune(&mut self, retention: &Retention) -> Result<usize, StoreError> {
        self.prune_batch(retention).map(|pruned| pruned.rows)
    }

    /// The ids of the rows one [`Self::prune`] batch deletes, oldest first.
    fn prunable(&self, retention: &Retention) -> Result<Vec<i64>, StoreError> {
        let cutoff_us = retention.max_age.map_or(i64::MIN, |age| {
            now_us().saturating_sub(age.as_micros().min(i64::MAX as u128) as i64)
        });
        let max_rows = retention
            .max_rows
            .map_or(i64::MAX, |n| n.min(i64::MAX as u64) as i64);
        let sql = "
            SELECT id FROM results
            WHERE (time_us < ?1
                   OR id <= coalesce((SELECT id FROM results ORDER BY id DESC
                                      LIMIT 1 OFFSET ?2), -1))
              AND id NOT IN (SELECT id FROM results WHERE disposition IS NULL
                             ORDER BY id DESC LIMIT ?3)
            ORDER BY id LIMIT ?4";
        let read = || -> rusqlite::Result<Vec<i64>> {
            let mut stmt = self.conn.prepare(sql)?;
            stmt.query_map(
                params![
                    cutoff_us,
                    max_rows,
                    retention.keep_waiting.min(i64::MAX as usize) as i64,
                    retention.batch.min(i64::MAX as usize) as i64
                ],
                |row| row.get(0),
            )?
            .collect()
        };
        read().map_err(|e| self.sqlite(e))
    }

    /// The stored results in commit order, from row id `after` on (exclusive), at most
    /// `limit`: a plain reader for tests and the coming history.
    pub fn results_after(&self, after: i64, limit: usize) -> Result<Vec<StoredResult>, StoreError> {
        let read = || -> rusqlite::Result<Vec<StoredResult>> {
            let mut stmt = self
                .conn
                .prepare("SELECT * FROM results WHERE id > ?1 ORDER BY id LIMIT ?2")?;
            stmt.query_map(
                params![after, limit.min(i64::MAX as usize) as i64],
                rows::stored,
            )?
            .collect()
        };
        read().map_err(|e| self.sqlite(e))
    }

    /// What [`Self::open`] restores.
    fn resume_state(
        &self,
        fifo_depth: usize,
        warnings: &mut Vec<StoreWarning>,
    ) -> Result<LineRestore, StoreError> {
        let read = || -> rusqlite::Result<_> {
            let mut stmt = self.conn.prepare(
                "SELECT * FROM (SELECT * FROM results WHERE disposition IS NULL
                                ORDER BY id DESC LIMIT ?1) ORDER BY id",
            )?;
            let waiting = stmt
                .query_map([fifo_depth.max(1) as i64], rows::published)?
                .collect::<rusqlite::Result<Vec<Published>>>()?;
            let newest = self
                .conn
                .query_row(
                    "SELECT * FROM results ORDER BY id DESC LIMIT 1",
                    [],
                    rows::published,
                )
                .optional()?;
            let resume = self.conn.query_row(
                "SELECT last_seq, last_piece_no, last_ack_seq, measure_enabled, buffered,
                        plc_recipe FROM resume WHERE id = 1",
                [],
                |row| {
                    Ok((
                        row.get::<_, Option<u16>>(0)?,
                        row.get::<_, u32>(1)?,
                        row.get::<_, u16>(2)?,
                        row.get::<_, Option<bool>>(3)?,
                        row.get::<_, Option<bool>>(4)?,
                        row.get::<_, Option<String>>(5)?,
                    ))
                },
            )?;
            Ok((waiting, newest, resume))
        };
        let (waiting, newest, (last_seq, last_piece_no, last_ack_seq, measure, buffered, recipe)) =
            read().map_err(|e| self.sqlite(e))?;
        let plc_recipe = recipe.and_then(|json| {
            serde_json::from_str(&json)
                .map_err(|e| {
                    warnings.push(StoreWarning::UnreadableRecipe {
                        path: self.path.clone(),
                        problem: e.to_string(),
                    })
                })
                .ok()
        });
        let control = measure
            .zip(buffered)
            .map(|(measure_enabled, buffered)| ControlState {
                measure_enabled,
                buffered,
                plc_recipe,
            });
        Ok(LineRestore {
            waiting,
            newest,
            last_seq,
            last_piece_no,
            last_ack_seq,
            control,
        })
    }
}

/// One event's change, inside the caller's transaction.
fn apply_event(tx: &rusqlite::Transaction, event: &LineEvent, now: i64) -> rusqlite::Result<()> {
    let newest_waiting =
        "id = (SELECT max(id) FROM results WHERE seq = ?1 AND disposition IS NULL)";
    match event {
        LineEvent::Acknowledged { seq } => {
            tx.execute(
                &format!(
                    "UPDATE results SET acknowledged_us = ?2, disposition = '{}'
                     WHERE {newest_waiting}",
                    disposition::ACKNOWLEDGED
                ),
                params![seq, now],
            )?;
            tx.execute("UPDATE resume SET last_ack_seq = ?1 WHERE id = 1", [seq])?;
        }
        LineEvent::Dropped { seq } => {
            tx.execute(
                &format!(
                    "UPDATE results SET disposition = '{}' WHERE {newest_waiting}",
                    disposition::DROPPED
                ),
                [seq],
            )?;
        }
        LineEvent::FifoCleared => {
            tx.execute(
                &format!(
                    "UPDATE results SET disposition = '{}' WHERE disposition IS NULL",
                    disposition::CLEARED
                ),
                [],
            )?;
        }
        LineEvent::CountersCleared => {
            tx.execute("UPDATE resume SET last_piece_no = 0 WHERE id = 1", [])?;
        }
        LineEvent::Control(control) => {
            let recipe = control
                .plc_recipe
                .as_ref()
                .map(serde_json::to_string)
                .transpose()
                .map_err(|e| rusqlite::Error::ToSqlConversionFailure(Box::new(e)))?;
            tx.execute(
                "UPDATE resume SET measure_enabled = ?1, buffered = ?2, plc_recipe = ?3
                 WHERE id = 1",
                params![control.measure_enabled, control.buffered, recipe],
            )?;
        }
    }
    Ok(())
}

/// Opens the file with the durability settings (WAL, `synchronous = FULL`).
fn connect(path: &Path) -> Result<Connection, StoreError> {
    let sqlite = |cause| StoreError::Sqlite {
        path: path.to_owned(),
        cause,
    };
    let conn = Connection::open(path).map_err(sqlite)?;
    conn.busy_timeout(Duration::from_secs(5)).map_err(sqlite)?;
    let mode: String = conn
        .query_row("PRAGMA journal_mode = WAL", [], |row| row.get(0))
        .map_err(sqlite)?;
    if !mode.eq_ignore_ascii_case("wal") {
        return Err(sqlite(rusqlite::Error::InvalidParameterName(format!(
            "journal_mode stayed {mode}, WAL was asked for"
        ))));
    }
    conn.pragma_update(None, "synchronous", "FULL")
        .map_err(sqlite)?;
    Ok(conn)
}

/// Opens the file and checks it: damage (not a database, a failed quick check) is the inner
/// `Err` with what was wrong; any other failure (permissions, a full disk) is an error.
fn check(path: &Path) -> Result<Result<Connection, String>, StoreError> {
    let damaged = |e: &rusqlite::Error| {
        matches!(
            e.sqlite_error_code(),
            Some(ErrorCode::NotADatabase | ErrorCode::DatabaseCorrupt)
        )
    };
    let conn = match connect(path) {
        Ok(conn) => conn,
        // A file that is not a database fails already at the journal mode.
        Err(StoreError::Sqlite { cause, .. }) if damaged(&cause) => {
            return Ok(Err(cause.to_string()));
        }
        Err(e) => return Err(e),
    };
    let verdict: rusqlite::Result<Vec<String>> = conn
        .prepare("PRAGMA quick_check")
        .and_then(|mut stmt| stmt.query_map([], |row| row.get(0))?.collect());
    match verdict {
        Ok(lines) if lines.len() == 1 && lines[0] == "ok" => Ok(Ok(conn)),
        Ok(lines) => {
            let first: String = lines.join("; ").chars().take(200).collect();
            Ok(Err(format!("quick_check: {first}")))
        }
        Err(e) if damaged(&e) => Ok(Err(e.to_string())),
        Err(cause) => Err(StoreError::Sqlite {
            path: path.to_owned(),
            cause,
        }),
    }
}

/// Moves a damaged store (and its `-wal` and `-shm` files) to `FILE.corrupt-<UTC time>`,
/// never over an earlier one.
fn move_aside(path: &Path, problem: &str) -> Result<PathBuf, StoreError> {
    let stamp = jiff::Timestamp::now()
        .strftime("%Y%m%dT%H%M%SZ")
        .to_string();
    let base = format!("{}.corrupt-{stamp}", path.display());
    let mut to = PathBuf::from(&base);
    let mut n = 1;
    while to.exists() {
        n += 1;
        to = PathBuf::from(format!("{base}-{n}"));
    }
    let failed = |to: &Path, cause| StoreError::MoveAside {
        path: path.to_owned(),
        problem: problem.to_owned(),
        to: to.to_owned(),
        cause,
    };
    std::fs::rename(path, &to).map_err(|e| failed(&to, e))?;
    for suffix in ["-wal", "-shm"] {
        let side = PathBuf::from(format!("{}{suffix}", path.display()));
        if side.exists() {
            let side_to = PathBuf::from(format!("{}{suffix}", to.display()));
            std::fs::rename(&side, &side_to).map_err(|e| failed(&side_to, e))?;
        }
    }
    Ok(to)
}

/// UTC now, µs since the Unix epoch.
fn now_us() -> i64 {
    jiff::Timestamp::now().as_microsecond()
}

impl Boot {
    /// A new boot id for a start without a store (the store makes its own at open).
    pub fn new(software_version: &str) -> Self {
        new_boot(software_version)
    }
}

/// A new boot: time-ordered high half (µs since the epoch), random low half (std's per-process
/// random hasher seed, so no extra dependency), in UUID form.
fn new_boot(software_version: &str) -> Boot {
    let now = jiff::Timestamp::now();
    let mut hasher = std::collections::hash_map::RandomState::new().build_hasher();
    hasher.write_u128(now.as_nanosecond() as u128);
    hasher.write_u32(std::process::id());
    let (high, low) = (now.as_microsecond() as u64, hasher.finish());
    let id = format!(
        "{:08x}-{:04x}-{:04x}-{:04x}-{:012x}",
        high >> 32,
        (high >> 16) & 0xffff,
        high & 0xffff,
        low >> 48,
        low & 0xffff_ffff_ffff
    );
    Boot {
        id,
        started_at: now.to_string(),
        software_version: software_version.to_owned(),
    }
}

#[cfg(test)]
mod tests;
