//! The store's schema and its forward migrations. The version lives in `PRAGMA user_version`;
//! each step of [`MIGRATIONS`] takes the file from version `n` to `n + 1` inside one
//! transaction, so a start interrupted mid-way leaves the previous version intact.

use rusqlite::Connection;

/// Version 1: results with the PLC's fields and the recipe (NULL when the piece was judged
/// against none), boots, the resume state.
const V1: &str = "
CREATE TABLE boots (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    boot_id TEXT NOT NULL UNIQUE,
    started_us INTEGER NOT NULL,
    started_at TEXT NOT NULL,
    software_version TEXT NOT NULL
);
CREATE TABLE results (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    boot_id TEXT NOT NULL,
    committed_us INTEGER NOT NULL,
    seq INTEGER NOT NULL,
    piece_no INTEGER NOT NULL,
    piece_tag INTEGER NOT NULL,
    time_us INTEGER NOT NULL,
    frame_id INTEGER NOT NULL,
    latency_ms INTEGER NOT NULL,
    pass INTEGER NOT NULL,
    valid INTEGER NOT NULL,
    verdict_bits INTEGER NOT NULL,
    overall_grade INTEGER NOT NULL,
    quality INTEGER NOT NULL,
    quality_flags INTEGER NOT NULL,
    recipe_id INTEGER NOT NULL,
    length_um INTEGER, length_dev_um INTEGER, length_dev_cpct INTEGER,
    length_grade INTEGER NOT NULL, length_pass INTEGER NOT NULL,
    length_too_small INTEGER NOT NULL, length_too_large INTEGER NOT NULL,
    width_um INTEGER, width_dev_um INTEGER, width_dev_cpct INTEGER,
    width_grade INTEGER NOT NULL, width_pass INTEGER NOT NULL,
    width_too_small INTEGER NOT NULL, width_too_large INTEGER NOT NULL,
    thickness_um INTEGER, thickness_dev_um INTEGER, thickness_dev_cpct INTEGER,
    thickness_grade INTEGER NOT NULL, thickness_pass INTEGER NOT NULL,
    thickness_too_small INTEGER NOT NULL, thickness_too_large INTEGER NOT NULL,
    recipe_name TEXT,
    length_nominal_mm REAL, length_required_grade INTEGER,
    length_lower_mm REAL, length_upper_mm REAL,
    width_nominal_mm REAL, width_required_grade INTEGER,
    width_lower_mm REAL, width_upper_mm REAL,
    thickness_nominal_mm REAL, thickness_required_grade INTEGER,
    thickness_lower_mm REAL, thickness_upper_mm REAL,
    acknowledged_us INTEGER,
    disposition TEXT
);
CREATE INDEX results_waiting ON results (id) WHERE disposition IS NULL;
CREATE TABLE resume (
    id INTEGER PRIMARY KEY CHECK (id = 1),
    last_seq INTEGER,
    last_piece_no INTEGER NOT NULL,
    last_ack_seq INTEGER NOT NULL,
    measure_enabled INTEGER,
    buffered INTEGER,
    plc_recipe TEXT
);
INSERT INTO resume (id, last_seq, last_piece_no, last_ack_seq) VALUES (1, NULL, 0, 0);
";

/// Version 2: what the history needs (issue 14): frames used and the per-dimension spread,
/// and indexes for queries by time, by recipe, for failed pieces and by boot.
const V2: &str = "
ALTER TABLE results ADD COLUMN frames_used INTEGER;
ALTER TABLE results ADD COLUMN length_spread_mm REAL;
ALTER TABLE results ADD COLUMN width_spread_mm REAL;
ALTER TABLE results ADD COLUMN thickness_spread_mm REAL;
CREATE INDEX results_time ON results (time_us);
CREATE INDEX results_recipe_time ON results (recipe_id, time_us);
CREATE INDEX results_failed_time ON results (time_us) WHERE pass = 0;
CREATE INDEX results_boot ON results (boot_id);
";

/// Version 3: the rest of issue 14's history and the plant link. Per result, the master and
/// the calibration in force (a short description each: file and when it was made) and the
/// evidence kept for it (report picture, top-face cloud; NULL when none was kept). Per outward
/// sink (`mqtt`, …), the id of the newest result it has delivered: results go out in id order,
/// so one cursor per sink is the whole store-and-forward state.
const V3: &str = "
ALTER TABLE results ADD COLUMN master TEXT;
ALTER TABLE results ADD COLUMN calibration TEXT;
ALTER TABLE results ADD COLUMN evidence_report TEXT;
ALTER TABLE results ADD COLUMN evidence_cloud TEXT;
CREATE TABLE sink_cursors (
    sink TEXT PRIMARY KEY,
    delivered_id INTEGER NOT NULL,
    updated_us INTEGER NOT NULL
);
";

/// Version 4: what the store knows it lost (issue 26). One row per loss found: results
/// numbered, and maybe shown to the PLC, that the file does not hold: `behind_mark` when at
/// start the file was behind its high-water mark (a lost `-wal`, a truncated, emptied or
/// damaged file), `spill_overflow` when more results waited for a store that could not write
/// than the spill holds (the oldest went; `events` counts the line events that went too).
const V4: &str = "
CREATE TABLE losses (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    boot_id TEXT NOT NULL,
    recorded_us INTEGER NOT NULL,
    cause TEXT NOT NULL,
    rows INTEGER NOT NULL,
    first_row_id INTEGER NOT NULL,
    last_row_id INTEGER NOT NULL,
    first_seq INTEGER NOT NULL,
    last_seq INTEGER NOT NULL,
    events INTEGER NOT NULL
);
";

/// Version 5: the daemon's start is a run, not a boot (issue 30 item 11): `boots` becomes
/// `runs` and every `boot_id` column `run_id`, so the name cannot be taken for journald's
/// `_BOOT_ID` (the machine's boot). A rename in place: the ids, the rows and the unique
/// constraint stay as they were; the index by start is renamed with its column.
const V5: &str = "
ALTER TABLE boots RENAME TO runs;
ALTER TABLE runs RENAME COLUMN boot_id TO run_id;
ALTER TABLE results RENAME COLUMN boot_id TO run_id;
ALTER TABLE losses RENAME COLUMN boot_id TO run_id;
DROP INDEX results_boot;
CREATE INDEX results_run ON results (run_id);
";

/// Version 6: a profiled tread's cross-section (issue 28): one JSON column, NULL for a slab.
/// JSON rather than columns because the number of stations is the recipe's (up to 12), and
/// the history, MQTT and `stats` read the object whole; the PLC-facing words come back from
/// it exactly ([`super::record::ProfileRecord`]).
const V6: &str = "
ALTER TABLE results ADD COLUMN profile TEXT;
";

/// Step `n` takes the schema from version `n` to `n + 1`.
const MIGRATIONS: &[&str] = &[V1, V2, V3, V4, V5, V6];

/// The schema version this build writes and reads.
pub const CURRENT: u32 = MIGRATIONS.len() as u32;

/// The schema version the file has (0: empty).
pub fn version(conn: &Connection) -> rusqlite::Result<u32> {
    conn.query_row("PRAGMA user_version", [], |row| row.get(0))
}

/// Migrates forward from the file's version to `target`, one transaction per step.
pub fn migrate(conn: &mut Connection, target: u32) -> rusqlite::Result<()> {
    let from = version(conn)?;
    for (step, sql) in MIGRATIONS
        .iter()
        .enumerate()
        .take(target as usize)
        .skip(from as usize)
    {
        let tx = conn.transaction()?;
        tx.execute_batch(sql)?;
        tx.pragma_update(None, "user_version", step as u32 + 1)?;
        tx.commit()?;
    }
    Ok(())
}
