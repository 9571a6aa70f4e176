//! The embedded result store (SQLite, one file): every published result with the recipe it was
//! judged against and the run (daemon start) that made it, acknowledgements, and the PLC-written
//! control state, so that a restart resumes the handshake where it stood (issue 13) and the results
//! history can be read from the same file (issue 14).
//!
//! Durability: WAL journal, `synchronous = FULL`, so a call that returned `Ok` survives a
//! kill -9 or a power cut. Opening checks the file (`PRAGMA quick_check`); a file that is not a
//! database or is damaged is moved aside to `FILE.corrupt-<UTC time>` (with its `-wal`/`-shm`)
//! and reported as a [`StoreWarning`], and a fresh store is started; it is never overwritten.
//! A schema newer than this build knows is refused by name. The store is blocking: call it
//! from the worker thread or `spawn_blocking`, not from an async task that must stay quick.
//!
//! Integrity beyond SQLite's (issue 26): the high-water mark of row ids and seqs is also kept
//! in a side file (`FILE.seq`, [`mark`]) written after every result, so a store that comes
//! back behind it (a `-wal` lost, the file truncated, emptied or damaged) is reported with
//! what is missing ([`StoreWarning::ResultsLost`], a row in `losses`) and numbering goes on
//! above the mark. The mark also holds the newest row that left the PLC's FIFO and the last
//! acknowledge (written after every event that takes a row out of it), so rows that survive
//! such a loss are not shown to the PLC again once it took them, and the acknowledge it is
//! shown back is its last. A `-wal` deleted while the store runs is noticed after the next write (its
//! path no longer names the file the connection writes) and its frames are checkpointed into
//! the file before that write returns. Writes that fail are kept in a bounded [`spill`] and
//! made by the next write that succeeds, in order, with their own row ids and seqs.

mod history;
mod mark;
mod profile;
mod reader;
mod record;
mod retain;
mod rows;
mod schema;
mod sink;
mod spill;

use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};
use std::time::Duration;

use rusqlite::{Connection, ErrorCode, OptionalExtension, params};

use crate::line::{ControlState, LineEvent, LineRestore, Published};

pub use history::{HistoryError, HistoryFilter, LossRecord};
pub use profile::{ProfileRecord, StationRecord};
pub use reader::StoreReader;
pub use record::{Grades, ResultRecord, ValuesMm};
pub use retain::{
    ActiveSink, Held, Pruned, SinkCursor, SinkDrop, SinkHold, Sinks, backlog_cause, held,
};
pub use rows::{Evidence, Provenance, StoredResult, spread_mm};
pub use schema::CURRENT as SCHEMA_VERSION;
pub use spill::{DEFAULT_ROWS as SPILL_ROWS, Lost};

use mark::{Found, Mark, Watermark};
use spill::{Pending, Spill};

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
    /// The side file with the high-water mark cannot be opened or made.
    #[error("store {path}: its high-water mark {mark} cannot be opened or made: {cause}")]
    Mark {
        /// The store file.
        path: PathBuf,
        /// The side file.
        mark: PathBuf,
        /// Why.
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
    /// The store holds fewer results than its high-water mark says were numbered: they are
    /// lost (or, when the file was moved aside, only in the moved file). Numbering goes on
    /// above the mark, and the loss is a row of `losses`.
    ResultsLost {
        /// The store file.
        path: PathBuf,
        /// How many results.
        rows: u64,
        /// Their row ids, first and last.
        row_ids: (i64, i64),
        /// Their seqs, first and last.
        seqs: (u16, u16),
    },
    /// The side file with the high-water mark was unreadable; it was written again from the
    /// store (a loss before this start could not be told).
    MarkDamaged {
        /// The side file.
        mark: PathBuf,
        /// What was wrong.
        problem: String,
    },
    /// The store's `-shm` (SQLite's WAL index, mapped into memory) could not be written: the
    /// store runs with the index in its own memory, and nothing beside the daemon can read
    /// the file until it is restarted with a writable `-shm`.
    ShmUnwritable {
        /// The `-shm` file.
        shm: PathBuf,
        /// Why.
        cause: String,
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
            Self::ResultsLost {
                path,
                rows,
                row_ids,
                seqs,
            } => write!(
                f,
                "store {}: {rows} result(s) numbered before are not in it (rows {}–{}, seq \
                 {}–{}): lost with its journal or its file; result_seq and row ids go on above \
                 them, never reused (recorded in table losses)",
                path.display(),
                row_ids.0,
                row_ids.1,
                seqs.0,
                seqs.1
            ),
            Self::MarkDamaged { mark, problem } => write!(
                f,
                "store high-water mark {} was unreadable ({problem}): written again from the \
                 store",
                mark.display()
            ),
            Self::ShmUnwritable { shm, cause } => write!(
                f,
                "store index {} cannot be written ({cause}): results are stored without it, \
                 but until the daemon restarts with it writable nothing else can read the \
                 store (history, stats, the page's history, MQTT)",
                shm.display()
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

/// This start of the daemon (one run), as recorded in the `runs` table: the daemon's start, not
/// the machine's boot (journald's `_BOOT_ID`), hence not called a boot.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Run {
    /// This start's id, a UUID v7 (stores written before hold an older UUID-shaped form).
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
    pub run: Run,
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
    run: Run,
    /// The side file with the high-water mark.
    mark: Mark,
    /// The highest row id given to a result, written or still in the spill.
    last_id: i64,
    /// The writes not made yet.
    spill: Spill,
    /// The `-wal` file the connection writes (device, inode), as its path named it when the
    /// connection was opened.
    wal: Option<(u64, u64)>,
    /// Per sink, the newest row it has read to send ([`Self::claim_for_sink`]).
    claims: std::collections::HashMap<String, i64>,
    /// The `-shm` could not be written at the start: the connection keeps the WAL index in
    /// its own memory (exclusive locking), so reopening it must too.
    without_shm: bool,
    /// Tests: every write fails, as on a full disk.
    #[cfg(test)]
    fail_writes: bool,
}

/// What one write ([`ResultStore::write`]) did, for the caller to log and show.
#[derive(Debug, Default)]
pub struct WriteReport {
    /// The row id given to the result (0 when none was given).
    pub id: i64,
    /// The write failed and what it was asked is kept in the spill: why.
    pub error: Option<StoreError>,
    /// Results in the spill after this write.
    pub spilled: usize,
    /// Results this write dropped from the full spill (the oldest).
    pub dropped: u64,
    /// Results this write made durable, the one asked included.
    pub rows_written: usize,
    /// What the spill had dropped, recorded in `losses` by this write.
    pub lost_recorded: Option<Lost>,
    /// The `-wal` had been deleted: its frames were checkpointed into the file and the
    /// connection opened again (or what went wrong doing it).
    pub wal_recovered: Option<Result<(), String>>,
    /// The high-water mark could not be written.
    pub mark_error: Option<std::io::Error>,
}

impl ResultStore {
    /// Opens (or creates) the store at `path`, migrates it forward, records this run and
    /// returns what to resume: the newest `fifo_depth` waiting results in order, the last seq
    /// and piece number used, the last acknowledged seq and the saved control state. A missing
    /// parent directory is an error naming the path (the store does not create directories:
    /// systemd's `StateDirectory` does). Its spill holds [`SPILL_ROWS`] results.
    pub fn open(
        path: &Path,
        software_version: &str,
        fifo_depth: usize,
    ) -> Result<(Self, Restored), StoreError> {
        Self::open_with_spill(path, software_version, fifo_depth, SPILL_ROWS)
    }

    /// [`Self::open`] with a spill of `spill_rows` results: as many as are kept in memory
    /// while the file cannot be written.
    pub fn open_with_spill(
        path: &Path,
        software_version: &str,
        fifo_depth: usize,
        spill_rows: usize,
    ) -> Result<(Self, Restored), StoreError> {
        let mut warnings = Vec::new();
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty())
            && !dir.is_dir()
        {
            return Err(StoreError::NoDirectory {
                path: path.to_owned(),
            });
        }
        let (mark, found) = Mark::open(path).map_err(|cause| StoreError::Mark {
            path: path.to_owned(),
            mark: Mark::path_for(path),
            cause,
        })?;
        let marked = match found {
            Found::Mark(mark) => Some(mark),
            Found::Nothing => None,
            Found::Damaged(problem) => {
                warnings.push(StoreWarning::MarkDamaged {
                    mark: mark.path().to_owned(),
                    problem,
                });
                None
            }
        };
        let numbered = marked.map_or(0, |m| m.last_row_id);
        // SQLite maps `-shm` into memory, and a write to a mapped page of a file that cannot
        // be written is a SIGBUS, not an error (issue 26). Restarted after one, the store
        // runs without it rather than refusing to start.
        let shm = with_suffix(path, "-shm");
        let without_shm = match unwritable(&shm) {
            Some(cause) => {
                warnings.push(StoreWarning::ShmUnwritable {
                    shm,
                    cause: cause.to_string(),
                });
                true
            }
            None => false,
        };
        // SQLite takes a file of 0 bytes for a new database: with results numbered, it is
        // one emptied, and set aside as damaged rather than silently started afresh.
        let emptied = numbered > 0 && std::fs::metadata(path).is_ok_and(|m| m.len() == 0);
        let checked = if emptied {
            Err(format!(
                "the file is empty (0 bytes) while {numbered} result(s) were numbered with it"
            ))
        } else {
            check(path, without_shm)?
        };
        let mut conn = match checked {
            Ok(conn) => conn,
            Err(problem) => {
                let moved_to = move_aside(path, &problem)?;
                warnings.push(StoreWarning::MovedAside {
                    path: path.to_owned(),
                    moved_to,
                    problem,
                });
                connect(path, without_shm)?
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
        let run = new_run(software_version);
        conn.execute(
            "INSERT INTO runs (run_id, started_us, started_at, software_version)
             VALUES (?1, ?2, ?3, ?4)",
            params![run.id, now_us(), run.started_at, run.software_version],
        )
        .map_err(sqlite)?;
        let mut store = Self {
            conn,
            path: path.to_owned(),
            run: run.clone(),
            mark,
            last_id: 0,
            spill: Spill::new(spill_rows),
            wal: None,
            claims: std::collections::HashMap::new(),
            without_shm,
            #[cfg(test)]
            fail_writes: false,
        };
        let lost = store.reconcile(marked, &mut warnings)?;
        store.wal = wal_id(path);
        let mut line = store.resume_state(fifo_depth, &mut warnings)?;
        if lost {
            // The newest row left is older than results the PLC may have taken since: shown
            // again in latest mode, its seq would look new.
            line.newest = None;
        }
        Ok((
            store,
            Restored {
                line,
                run,
                warnings,
            },
        ))
    }

    /// The store file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// This start.
    pub fn run(&self) -> &Run {
        &self.run
    }

    fn sqlite(&self, cause: rusqlite::Error) -> StoreError {
        StoreError::Sqlite {
            path: self.path.clone(),
            cause,
        }
    }

    /// Compares the store with its high-water mark: when the mark is ahead (results numbered
    /// that the file no longer holds), records the loss, moves the numbering (resume row,
    /// `sqlite_sequence`) up to the mark and warns. Then writes the mark up to the store (a
    /// store older than its side file, or one never marked). True when results were lost.
    fn reconcile(
        &mut self,
        marked: Option<Watermark>,
        warnings: &mut Vec<StoreWarning>,
    ) -> Result<bool, StoreError> {
        let read = |conn: &Connection| -> rusqlite::Result<Watermark> {
            let last_row_id = conn
                .query_row(
                    "SELECT seq FROM sqlite_sequence WHERE name = 'results'",
                    [],
                    |r| r.get(0),
                )
                .optional()?
                .unwrap_or(0);
            let (retired_row_id, acked_row_id) = conn.query_row(
                &format!(
                    "SELECT coalesce(max(CASE WHEN disposition IN ('{}', '{}', '{}') THEN id END), 0),
                            coalesce(max(CASE WHEN disposition = '{}' THEN id END), 0)
                     FROM results",
                    disposition::ACKNOWLEDGED,
                    disposition::DROPPED,
                    disposition::CLEARED,
                    disposition::ACKNOWLEDGED
                ),
                [],
                |r| Ok((r.get(0)?, r.get(1)?)),
            )?;
            conn.query_row(
                "SELECT last_seq, last_piece_no, last_ack_seq FROM resume WHERE id = 1",
                [],
                |r| {
                    Ok(Watermark {
                        last_row_id,
                        last_seq: r.get(0)?,
                        last_piece_no: r.get(1)?,
                        retired_row_id,
                        acked_row_id,
                        acked_seq: r.get(2)?,
                    })
                },
            )
        };
        let stored = read(&self.conn).map_err(|e| self.sqlite(e))?;
        let mut now = stored;
        if let Some(mark) = marked {
            // What left the FIFO: the newer of the file's record and the mark's (the mark is
            // written after the file, so it is ahead when the file lost its last writes).
            now.retired_row_id = now.retired_row_id.max(mark.retired_row_id);
            if mark.acked_row_id > now.acked_row_id {
                now.acked_row_id = mark.acked_row_id;
                now.acked_seq = mark.acked_seq;
            }
        }
        let mut lost = false;
        if let Some(mark) = marked
            && mark.last_row_id > stored.last_row_id
        {
            let rows = (mark.last_row_id - stored.last_row_id) as u64;
            let last_seq = mark.last_seq.unwrap_or(0);
            let loss = Lost {
                rows,
                row_ids: (stored.last_row_id + 1, mark.last_row_id),
                seqs: (seq_back(last_seq, rows - 1), last_seq),
            };
            let run_id = self.run.id.clone();
            let written = (|| -> rusqlite::Result<()> {
                let tx = self.conn.transaction()?;
                tx.execute(
                    "UPDATE resume SET last_seq = ?1, last_piece_no = ?2 WHERE id = 1",
                    params![mark.last_seq, mark.last_piece_no],
                )?;
                let bumped = tx.execute(
                    "UPDATE sqlite_sequence SET seq = ?1 WHERE name = 'results'",
                    [mark.last_row_id],
                )?;
                if bumped == 0 {
                    tx.execute(
                        "INSERT INTO sqlite_sequence (name, seq) VALUES ('results', ?1)",
                        [mark.last_row_id],
                    )?;
                }
                record_loss(&tx, &run_id, "behind_mark", &loss, 0)?;
                tx.commit()
            })();
            written.map_err(|e| self.sqlite(e))?;
            warnings.push(StoreWarning::ResultsLost {
                path: self.path.clone(),
                rows,
                row_ids: loss.row_ids,
                seqs: loss.seqs,
            });
            now.last_row_id = mark.last_row_id;
            now.last_seq = mark.last_seq;
            now.last_piece_no = mark.last_piece_no;
            lost = true;
        }
        self.last_id = now.last_row_id;
        if marked != Some(now) {
            self.mark.write(now).map_err(|cause| StoreError::Mark {
                path: self.path.clone(),
                mark: self.mark.path().to_owned(),
                cause,
            })?;
        }
        Ok(lost)
    }

    /// Makes `result` durable: one row, with the last seq and piece number used, in one
    /// transaction. When this returns `Ok` the result survives a crash; call it before
    /// [`crate::line::Line::show`]. Returns the row id (the history's key: unlike seq,
    /// it never wraps and is never reused). On `Err` the result is kept in the spill and
    /// written by the next write that succeeds.
    pub fn commit_result(&mut self, result: &StoredResult) -> Result<i64, StoreError> {
        let report = self.write(Vec::new(), Some(result));
        report.error.map_or(Ok(report.id), Err)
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
    /// transaction: durable when it returns `Ok` (on `Err` they wait in the spill).
    pub fn record(&mut self, events: &[LineEvent]) -> Result<(), StoreError> {
        if events.is_empty() {
            return Ok(());
        }
        self.write(events.to_vec(), None).error.map_or(Ok(()), Err)
    }

    /// One durable write: what waits in the spill, then `events` in order, then `result`
    /// (given the next row id), in one transaction; then the high-water mark, when a result
    /// was given. What cannot be written stays in the spill, in order, for the next write.
    /// After a write that succeeded, a `-wal` deleted under the store is checkpointed before
    /// this returns, so what the caller shows next is in the file.
    pub fn write(&mut self, events: Vec<LineEvent>, result: Option<&StoredResult>) -> WriteReport {
        let now = now_us();
        let mut report = WriteReport::default();
        // Before the events are written: they name rows by seq, as waiting ones.
        let left = self.fifo_left(&events);
        let mut mark = None;
        if let Some((retired, acked)) = left {
            let mut next = self.mark.last().unwrap_or_default();
            next.retired_row_id = next.retired_row_id.max(retired);
            if let Some((row, seq)) = acked
                && row >= next.acked_row_id
            {
                next.acked_row_id = row;
                next.acked_seq = seq;
            }
            mark = Some(next);
        }
        if !events.is_empty() {
            report.dropped += self.spill.push(Pending::Events { events, at_us: now });
        }
        if let Some(result) = result {
            self.last_id += 1;
            report.id = self.last_id;
            report.dropped += self.spill.push(Pending::Row {
                id: self.last_id,
                result: Box::new(result.clone()),
                committed_us: now,
            });
            mark = Some(Watermark {
                last_row_id: self.last_id,
                last_seq: Some(result.published.seq),
                last_piece_no: result.published.piece_no,
                ..mark.or(self.mark.last()).unwrap_or_default()
            });
        }
        match self.flush() {
            Ok((rows, lost)) => {
                report.rows_written = rows;
                report.lost_recorded = lost;
                report.wal_recovered = self.check_wal();
            }
            Err(err) => report.error = Some(err),
        }
        report.spilled = self.spill.rows();
        if let Some(mark) = mark
            && let Err(err) = self.mark.write(mark)
        {
            report.mark_error = Some(err);
        }
        report
    }

    /// What `events` take out of the PLC's FIFO: the newest row among them (acknowledged,
    /// dropped or cleared) and the acknowledged row with its seq; `None` when they take none.
    fn fifo_left(&self, events: &[LineEvent]) -> Option<(i64, Option<(i64, u16)>)> {
        let mut retired = None;
        let mut acked = None;
        for event in events {
            let row = match event {
                LineEvent::Acknowledged { seq } => {
                    let row = self.waiting_row(*seq);
                    acked = row.map(|row| (row, *seq)).or(acked);
                    row
                }
                LineEvent::Dropped { seq } => self.waiting_row(*seq),
                LineEvent::FifoCleared => Some(self.last_id),
                LineEvent::CountersCleared | LineEvent::Control(_) => None,
            };
            retired = retired.max(row);
        }
        retired.map(|row| (row, acked))
    }

    /// The row an event naming `seq` is about: the newest waiting one with that seq, among
    /// those still in the spill, else in the file (`None` if none, or it cannot be read: the
    /// mark then keeps what it held, and a restart may show that row again).
    fn waiting_row(&self, seq: u16) -> Option<i64> {
        let spilled = self.spill.iter().rev().find_map(|pending| match pending {
            Pending::Row { id, result, .. } if result.buffered && result.published.seq == seq => {
                Some(*id)
            }
            _ => None,
        });
        spilled.or_else(|| {
            self.conn
                .query_row(
                    "SELECT max(id) FROM results WHERE seq = ?1 AND disposition IS NULL",
                    [seq],
                    |r| r.get::<_, Option<i64>>(0),
                )
                .ok()
                .flatten()
        })
    }

    /// Tries again to write what waits in the spill (a timer's retry).
    pub fn retry(&mut self) -> WriteReport {
        self.write(Vec::new(), None)
    }

    /// Results waiting in the spill.
    pub fn spilled(&self) -> usize {
        self.spill.rows()
    }

    /// Writes the spill in one transaction, with a row of `losses` for what it dropped;
    /// returns the results written and the loss recorded. On failure the spill stays.
    fn flush(&mut self) -> Result<(usize, Option<Lost>), StoreError> {
        if self.spill.is_clear() {
            return Ok((0, None));
        }
        #[cfg(test)]
        if self.fail_writes {
            let full = rusqlite::ffi::Error::new(rusqlite::ffi::SQLITE_FULL);
            return Err(self.sqlite(rusqlite::Error::SqliteFailure(
                full,
                Some("injected: database or disk is full".into()),
            )));
        }
        let run_id = self.run.id.clone();
        let spill = &self.spill;
        let conn = &mut self.conn;
        let written = (|| -> rusqlite::Result<usize> {
            let tx = conn.transaction()?;
            let mut rows = 0;
            for pending in spill.iter() {
                match pending {
                    Pending::Row {
                        id,
                        result,
                        committed_us,
                    } => {
                        insert_row(&tx, *id, result, &run_id, *committed_us)?;
                        rows += 1;
                    }
                    Pending::Events { events, at_us } => {
                        for event in events {
                            apply_event(&tx, event, *at_us)?;
                        }
                    }
                }
            }
            if let Some(lost) = &spill.lost {
                record_loss(&tx, &run_id, "spill_overflow", lost, spill.events_lost)?;
            }
            tx.commit()?;
            Ok(rows)
        })();
        match written {
            Ok(rows) => {
                let lost = self.spill.lost;
                self.spill.clear();
                Ok((rows, lost))
            }
            Err(err) => Err(self.sqlite(err)),
        }
    }

    /// After a write: when the `-wal` path no longer names the file the connection writes
    /// (deleted, or replaced), the connection still holds the unlinked one, so its frames are
    /// checkpointed into the file, and the connection is opened again on a new `-wal`.
    fn check_wal(&mut self) -> Option<Result<(), String>> {
        let now = wal_id(&self.path);
        if self.wal.is_none() {
            self.wal = now;
        }
        if now == self.wal {
            return None;
        }
        let checkpoint = self
            .conn
            .query_row("PRAGMA wal_checkpoint(TRUNCATE)", [], |r| {
                Ok((
                    r.get::<_, i64>(0)?,
                    r.get::<_, i64>(1)?,
                    r.get::<_, i64>(2)?,
                ))
            });
        let checkpointed = match checkpoint {
            Ok((0, _, _)) => Ok(()),
            Ok((busy, log, done)) => Err(format!(
                "checkpoint blocked (busy {busy}, {done} of {log} frames copied)"
            )),
            Err(err) => Err(format!("checkpoint failed: {err}")),
        };
        // The new connection first: while it is open, closing the old one cannot take the
        // file's lock to delete the new `-wal` by its path.
        match connect(&self.path, self.without_shm) {
            Ok(conn) => drop(std::mem::replace(&mut self.conn, conn)),
            Err(err) => return Some(Err(format!("reopening failed: {err}"))),
        }
        self.wal = wal_id(&self.path);
        Some(checkpointed)
    }

    /// Tests: makes every write fail (or work again).
    #[cfg(test)]
    pub(crate) fn fail_writes(&mut self, fail: bool) {
        self.fail_writes = fail;
    }

    /// Deletes at most `retention.batch` of the oldest rows that are beyond the age or the row
    /// cap, sparing the newest `keep_waiting` waiting ones and every row a sink has not
    /// delivered (above any cursor in `sink_cursors`; [`Self::prune_batch_for`] names the
    /// sinks and their caps). Returns how many went; call it again (off the worker, between
    /// pieces) until it returns less than the batch.
    pub fn prune(&mut self, retention: &Retention) -> Result<usize, StoreError> {
        self.prune_batch(retention).map(|pruned| pruned.rows)
    }

    /// The rows (id, seq) one [`Self::prune`] batch deletes, oldest first, none above `floor`
    /// (the newest row the sinks let go; `None`: no limit) and none in the ranges `in_hand`
    /// (`after < id <= through`: rows a sink holds to send).
    fn prunable(
        &self,
        retention: &Retention,
        floor: Option<i64>,
        in_hand: &[(i64, i64)],
    ) -> Result<Vec<(i64, u16)>, StoreError> {
        let cutoff_us = retention.max_age.map_or(i64::MIN, |age| {
            now_us().saturating_sub(age.as_micros().min(i64::MAX as u128) as i64)
        });
        let max_rows = retention
            .max_rows
            .map_or(i64::MAX, |n| n.min(i64::MAX as u64) as i64);
        // Integers only, formatted from i64s: nothing from outside reaches the SQL text.
        let spared: String = in_hand
            .iter()
            .map(|(after, through)| format!(" AND NOT (id > {after} AND id <= {through})"))
            .collect();
        let sql = format!(
            "
            SELECT id, seq FROM results
            WHERE (time_us < ?1
                   OR id <= coalesce((SELECT id FROM results ORDER BY id DESC
                                      LIMIT 1 OFFSET ?2), -1))
              AND id <= ?5{spared}
              AND id NOT IN (SELECT id FROM results WHERE disposition IS NULL
                             ORDER BY id DESC LIMIT ?3)
            ORDER BY id LIMIT ?4"
        );
        let read = || -> rusqlite::Result<Vec<(i64, u16)>> {
            let mut stmt = self.conn.prepare(&sql)?;
            stmt.query_map(
                params![
                    cutoff_us,
                    max_rows,
                    retention.keep_waiting.min(i64::MAX as usize) as i64,
                    retention.batch.min(i64::MAX as usize) as i64,
                    floor.unwrap_or(i64::MAX)
                ],
                |row| Ok((row.get(0)?, row.get(1)?)),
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
        // Rows up to the newest that left the FIFO are not waiting, whatever the file says
        // (it may have lost the acknowledges): the PLC took them, or they were dropped.
        let fifo = self.mark.last().unwrap_or_default();
        let read = || -> rusqlite::Result<_> {
            let mut stmt = self.conn.prepare(
                "SELECT * FROM (SELECT * FROM results WHERE disposition IS NULL AND id > ?2
                                ORDER BY id DESC LIMIT ?1) ORDER BY id",
            )?;
            let waiting = stmt
                .query_map(
                    params![fifo_depth.max(1) as i64, fifo.retired_row_id],
                    rows::published,
                )?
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
            last_ack_seq: if fifo.acked_row_id > 0 {
                fifo.acked_seq
            } else {
                last_ack_seq
            },
            control,
        })
    }
}

/// Inserts `result` as row `id` and moves the resume row's numbering to it.
fn insert_row(
    tx: &rusqlite::Transaction,
    id: i64,
    result: &StoredResult,
    run_id: &str,
    committed_us: i64,
) -> rusqlite::Result<()> {
    let mut columns = rows::columns(result, run_id, committed_us);
    columns.insert(0, ("id".into(), rusqlite::types::Value::Integer(id)));
    let sql = rows::insert_sql(&columns);
    tx.execute(
        &sql,
        rusqlite::params_from_iter(columns.iter().map(|(_, v)| v)),
    )?;
    let p = &result.published;
    tx.execute(
        "UPDATE resume SET last_seq = ?1, last_piece_no = ?2 WHERE id = 1",
        params![p.seq, p.piece_no],
    )?;
    Ok(())
}

/// A row of `losses`: results numbered (and shown) that the store does not hold.
fn record_loss(
    tx: &rusqlite::Transaction,
    run_id: &str,
    cause: &str,
    lost: &Lost,
    events_lost: u64,
) -> rusqlite::Result<()> {
    tx.execute(
        "INSERT INTO losses (run_id, recorded_us, cause, rows, first_row_id, last_row_id,
                             first_seq, last_seq, events)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9)",
        params![
            run_id,
            now_us(),
            cause,
            lost.rows.min(i64::MAX as u64) as i64,
            lost.row_ids.0,
            lost.row_ids.1,
            lost.seqs.0,
            lost.seqs.1,
            events_lost.min(i64::MAX as u64) as i64
        ],
    )?;
    Ok(())
}

/// The seq `n` before `seq` (seqs run 1…65535 and skip 0).
fn seq_back(seq: u16, n: u64) -> u16 {
    let back = (i64::from(seq.max(1)) - 1 - (n % 65_535) as i64).rem_euclid(65_535);
    (back + 1) as u16
}

/// The `-wal` file's device and inode (`None`: there is none).
fn wal_id(path: &Path) -> Option<(u64, u64)> {
    let wal = PathBuf::from(format!("{}-wal", path.display()));
    std::fs::metadata(wal).ok().map(|m| (m.dev(), m.ino()))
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

/// Opens the file with the durability settings (WAL, `synchronous = FULL`); `without_shm`:
/// in exclusive locking mode, set before the WAL is first read, so SQLite keeps the WAL index
/// in this connection's memory and never maps `-shm` (no other connection, in this process or
/// another, can then read the file until the daemon stops).
fn connect(path: &Path, without_shm: bool) -> Result<Connection, StoreError> {
    let sqlite = |cause| StoreError::Sqlite {
        path: path.to_owned(),
        cause,
    };
    let conn = Connection::open(path).map_err(sqlite)?;
    conn.busy_timeout(Duration::from_secs(5)).map_err(sqlite)?;
    if without_shm {
        conn.query_row("PRAGMA locking_mode = EXCLUSIVE", [], |row| {
            row.get::<_, String>(0)
        })
        .map_err(sqlite)?;
    }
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
fn check(path: &Path, without_shm: bool) -> Result<Result<Connection, String>, StoreError> {
    let damaged = |e: &rusqlite::Error| {
        matches!(
            e.sqlite_error_code(),
            Some(ErrorCode::NotADatabase | ErrorCode::DatabaseCorrupt)
        )
    };
    let conn = match connect(path, without_shm) {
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

/// `path` with `suffix` appended to its name (`FILE-shm`).
fn with_suffix(path: &Path, suffix: &str) -> PathBuf {
    let mut name = path.as_os_str().to_owned();
    name.push(suffix);
    PathBuf::from(name)
}

/// Why the existing file at `path` cannot be opened for writing (`None`: it can, or there is
/// none, and SQLite makes it). Opening for writing changes nothing in it.
fn unwritable(path: &Path) -> Option<std::io::Error> {
    match std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(path)
    {
        Err(err) if err.kind() != std::io::ErrorKind::NotFound => Some(err),
        _ => None,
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

impl Run {
    /// A new run id for a start without a store (the store makes its own at open).
    pub fn new(software_version: &str) -> Self {
        new_run(software_version)
    }
}

/// A new run: a UUID v7 (48 bits of Unix milliseconds, then random bits from the OS), so ids
/// sort by start time and never repeat across restarts or machines. Stores written before keep
/// their ids (8-4-4-4-12 hex with µs in the high half, not a valid version): they are read as
/// text and never parsed.
fn new_run(software_version: &str) -> Run {
    let now = jiff::Timestamp::now();
    let id = uuid::Uuid::now_v7().hyphenated().to_string();
    Run {
        id,
        started_at: now.to_string(),
        software_version: software_version.to_owned(),
    }
}

#[cfg(test)]
mod tests;
