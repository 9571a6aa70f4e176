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

    // Opening recorded a boot and nothing else: the rows are the file's own.
    let after = read_with_sql(&path);
    assert_eq!(after.rows, before.rows);
    assert_eq!(after.waiting, before.waiting);
}
