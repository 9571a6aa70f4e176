//! A store written by an earlier treadgauge opens with this one and keeps every row and the
//! FIFO (issue 25: behaviour unchanged across the line-state refactor). The file
//! `tests/data/store-before-line-state.db` was written by main at 5109e53 (before `src/line/`)
//! replaying the bundled demo with no PLC: 88 results, the newest 32 unacknowledged. What the
//! file holds is read here with plain SQL, so the test does not trust the store to read itself.

use std::path::Path;

use treadgauge::store::ResultStore;

const FIXTURE: &str = "tests/data/store-before-line-state.db";
const FIFO_DEPTH: usize = 32;

/// `(seq, piece_no, time_us)` of every row in id order, the seqs still waiting, and the
/// resume row's last seq and piece number, straight from the file.
struct InTheFile {
    rows: Vec<(u16, u32, i64)>,
    waiting: Vec<u16>,
    last_seq: Option<u16>,
    last_piece_no: u32,
}

fn read_with_sql(path: &Path) -> InTheFile {
    let conn = rusqlite::Connection::open(path).expect("the fixture opens");
    let rows = conn
        .prepare("SELECT seq, piece_no, time_us FROM results ORDER BY id")
        .and_then(|mut stmt| {
            stmt.query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)))?
                .collect::<rusqlite::Result<Vec<_>>>()
        })
        .expect("rows");
    let waiting = conn
        .prepare("SELECT seq FROM results WHERE disposition IS NULL ORDER BY id")
        .and_then(|mut stmt| {
            stmt.query_map([], |r| r.get(0))?
                .collect::<rusqlite::Result<Vec<_>>>()
        })
        .expect("waiting");
    let (last_seq, last_piece_no) = conn
        .query_row("SELECT last_seq, last_piece_no FROM resume", [], |r| {
            Ok((r.get(0)?, r.get(1)?))
        })
        .expect("resume row");
    InTheFile {
        rows,
        waiting,
        last_seq,
        last_piece_no,
    }
}

#[test]
fn a_store_written_before_the_line_state_opens_with_every_row_and_its_fifo() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("treadgauge.db");
    std::fs::copy(Path::new(env!("CARGO_MANIFEST_DIR")).join(FIXTURE), &path).expect("copy");
    let before = read_with_sql(&path);
    assert_eq!(
        before.rows.len(),
        88,
        "the fixture is the one described above"
    );
    assert_eq!(before.waiting.len(), FIFO_DEPTH);

    let (store, restored) = ResultStore::open(&path, "test", FIFO_DEPTH).expect("it opens");
    assert!(restored.warnings.is_empty(), "{:?}", restored.warnings);
    let fifo: Vec<u16> = restored.line.waiting.iter().map(|p| p.seq).collect();
    assert_eq!(fifo, before.waiting, "the FIFO comes back in order");
    assert_eq!(restored.line.last_seq, before.last_seq);
    assert_eq!(restored.line.last_piece_no, before.last_piece_no);
    let newest = before.rows.last().map(|&(seq, ..)| seq);
    assert_eq!(restored.line.newest.as_ref().map(|p| p.seq), newest);

    let read: Vec<(u16, u32)> = store
        .results_after(0, 10_000)
        .expect("rows read back")
        .iter()
        .map(|r| (r.published.seq, r.published.piece_no))
        .collect();
    let expected: Vec<(u16, u32)> = before.rows.iter().map(|&(s, p, _)| (s, p)).collect();
    assert_eq!(read, expected, "every row, in order");
    drop(store);

    // Opening recorded a run and nothing else: the rows are the file's own.
    let after = read_with_sql(&path);
    assert_eq!(after.rows, before.rows);
    assert_eq!(after.waiting, before.waiting);
}

/// The start ids (run, then every row's) straight from the file, under the column name `column`
/// in table `runs_table`.
fn start_ids(path: &Path, runs_table: &str, column: &str) -> (Vec<String>, Vec<String>) {
    let conn = rusqlite::Connection::open(path).expect("the file opens");
    let ids = |sql: &str| {
        conn.prepare(sql)
            .and_then(|mut stmt| {
                stmt.query_map([], |r| r.get(0))?
                    .collect::<rusqlite::Result<Vec<String>>>()
            })
            .expect(sql)
    };
    (
        ids(&format!("SELECT {column} FROM {runs_table} ORDER BY id")),
        ids(&format!("SELECT {column} FROM results ORDER BY id")),
    )
}

/// Issue 30 item 11: a store written while the start's id was `boot_id` (table `boots`) opens,
/// is migrated to `run_id` (table `runs`), and every run and row keeps its id; the history
/// reads them under the new name, and no `boot_id` column is left.
#[test]
fn a_store_from_before_the_run_id_rename_migrates_and_keeps_its_ids() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("treadgauge.db");
    std::fs::copy(Path::new(env!("CARGO_MANIFEST_DIR")).join(FIXTURE), &path).expect("copy");
    let (old_runs, old_rows) = start_ids(&path, "boots", "boot_id");
    assert!(!old_runs.is_empty() && old_rows.len() == 88);

    let (store, restored) = ResultStore::open(&path, "test", FIFO_DEPTH).expect("it opens");
    let new_run = store.run().id.clone();
    assert_eq!(restored.run.id, new_run);
    drop(store);

    let (runs, rows) = start_ids(&path, "runs", "run_id");
    let mut expected_runs = old_runs.clone();
    expected_runs.push(new_run.clone());
    assert_eq!(
        runs, expected_runs,
        "the old runs keep their ids, this one is added"
    );
    assert_eq!(
        rows, old_rows,
        "every row keeps the id of the run that made it"
    );
    let conn = rusqlite::Connection::open(&path).expect("the file opens");
    let left: i64 = conn
        .query_row(
            "SELECT count(*) FROM sqlite_master WHERE sql LIKE '%boot_id%' OR name LIKE '%boot%'",
            [],
            |r| r.get(0),
        )
        .expect("schema");
    assert_eq!(left, 0, "no table, column or index is named for a boot");

    let reader = treadgauge::store::StoreReader::open(&path).expect("reader");
    let history = reader
        .history(&treadgauge::store::HistoryFilter::default())
        .expect("history");
    let mut read: Vec<(i64, String)> = history.into_iter().map(|r| (r.id, r.run_id)).collect();
    read.sort();
    let read: Vec<String> = read.into_iter().map(|(_, id)| id).collect();
    assert_eq!(
        read, old_rows,
        "the history names each row's run by its old id"
    );
    assert!(!read.contains(&new_run));
}
