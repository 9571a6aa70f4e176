//! Tests of the result store: round trip, restart, acknowledgements, schema versions,
//! damaged files, durability settings, pruning; with the line state where the restart has to
//! look the same to the PLC.

use std::path::{Path, PathBuf};

use super::*;
use crate::line::{Command, Control, Line, LineCommands, LineSettings, PieceReport};
use crate::measurand::{Measurand, PerMeasurand};
use crate::verdict::{MeasurandSpec, MeasurandVerdict, Recipe};

const DEPTH: usize = 4;

fn report(pass: bool, length_um: i32) -> PieceReport {
    let dim = |v: i32| MeasurandVerdict {
        value_um: Some(v),
        deviation_um: Some(v - 150_000),
        deviation_cpct: Some(((v - 150_000) / 15) as i16),
        grade: if pass { 1 } else { 4 },
        pass,
        too_small: false,
        too_large: !pass,
    };
    PieceReport {
        pass,
        valid: true,
        measurands: PerMeasurand::from_array([
            dim(length_um),
            dim(37_000),
            MeasurandVerdict {
                value_um: None,
                deviation_um: None,
                deviation_cpct: None,
                grade: 0,
                pass: false,
                too_small: false,
                too_large: false,
            },
        ]),
        overall_grade: 0,
        quality: 917,
        quality_flags: 0b10_0101,
        recipe_id: 3,
        // Above i64::MAX: the bit pattern must survive.
        timestamp_us: 0xF102_0304_0506_0708,
        frame_id: 70_001,
        latency_ms: 12,
    }
}

fn recipe() -> Recipe {
    let mut recipe = Recipe::nominal(150.0, 37.0, 26.0);
    recipe.id = 3;
    recipe.name = "tread 150".into();
    recipe.specs[Measurand::Width].grade = 2;
    recipe.specs[Measurand::Thickness].lower_mm = Some(-1.25);
    recipe.specs[Measurand::Thickness].upper_mm = Some(0.75);
    recipe
}

fn stored(published: Published, buffered: bool) -> StoredResult {
    StoredResult {
        published,
        recipe: Some(recipe()),
        buffered,
        frames_used: 9,
        spread_mm: PerMeasurand::from_array([Some(0.125), None, Some(0.03)]),
        provenance: Provenance {
            master: Some("master.toml (taught 2026-12-01T08:00:00Z)".into()),
            calibration: None,
        },
        evidence: Evidence {
            report: None,
            cloud: Some("evidence/000001.ply".into()),
        },
    }
}

fn settings() -> LineSettings {
    LineSettings {
        fifo_depth: DEPTH,
        read_only: false,
        plc_heartbeat_timeout_ms: 2000,
        buffered: true,
        replay: false,
        version: [0, 4, 0],
    }
}

fn db(dir: &tempfile::TempDir) -> PathBuf {
    dir.path().join("treadgauge.db")
}

fn open(path: &Path) -> (ResultStore, Restored) {
    ResultStore::open(path, "0.4.0", DEPTH).expect("store opens")
}

/// A line resumed from the store, as the daemon starts.
fn resumed(restored: &Restored) -> Line {
    let mut line = Line::new(settings(), Some(recipe()), 0);
    line.restore(restored.line.clone());
    line
}

/// The daemon's publishing: number, commit, show, record the events.
fn publish(map: &mut Line, store: &mut ResultStore, report: PieceReport) -> Published {
    let published = map.prepare(report);
    store
        .commit_result(&stored(published, map.buffered()))
        .expect("commit");
    map.show(published);
    store.record(&map.take_events()).expect("events");
    published
}

/// The server's request: apply, then record before answering.
fn plc_asks(map: &mut Line, store: &mut ResultStore, commands: LineCommands) {
    map.apply(commands, 0);
    store.record(&map.take_events()).expect("events");
}

/// The PLC acknowledges `seq`.
fn ack(seq: u16) -> LineCommands {
    LineCommands {
        acknowledge: Some(seq),
        ..LineCommands::default()
    }
}

/// The PLC sets the control state.
fn control(measure_enabled: bool, buffered: bool) -> LineCommands {
    LineCommands {
        control: Some(Control {
            measure_enabled,
            buffered,
        }),
        ..LineCommands::default()
    }
}

/// What the PLC is shown that a restart must not change: the recipe and its outcome, the
/// acknowledge echo, the waiting count and the result shown (the registers' IR 4–7 and
/// 103–139).
type PlcView = (u16, u16, u16, u16, usize, Option<Published>);

fn plc_view(map: &Line) -> PlcView {
    let s = map.status(0);
    (
        s.active_recipe_id,
        s.recipe_status as u16,
        s.recipe_ack_seq,
        s.last_ack_seq,
        s.results_waiting,
        map.shown().copied(),
    )
}

#[test]
fn a_result_round_trips_with_every_field() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (mut store, restored) = open(&db(&dir));
    assert_eq!(restored.line, LineRestore::default(), "a fresh store");
    assert!(restored.warnings.is_empty());
    let result = stored(
        Published {
            seq: 41,
            piece_no: 7,
            piece_tag: 0xDEAD_BEEF,
            report: report(false, 156_000),
        },
        true,
    );
    let id = store.commit_result(&result).expect("commit");
    let without_recipe = StoredResult {
        recipe: None,
        buffered: false,
        spread_mm: PerMeasurand::from_array([None; 3]),
        ..result.clone()
    };
    let last = store.commit_result(&without_recipe).expect("commit");
    assert_eq!(
        store.results_after(0, 10).expect("read"),
        vec![result, without_recipe]
    );
    assert_eq!(store.results_after(id, 10).expect("read").len(), 1);
    assert_eq!(store.results_after(last, 10).expect("read"), vec![]);
    let boot: String = store
        .conn
        .query_row("SELECT boot_id FROM results", [], |r| r.get(0))
        .expect("boot id");
    assert_eq!(boot, store.boot().id);
}

#[test]
fn a_restart_shows_the_plc_the_same_fifo_and_numbers_on() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (before, first_boot) = {
        let (mut store, restored) = open(&db(&dir));
        let mut map = resumed(&restored);
        for k in 0..4 {
            publish(&mut map, &mut store, report(k % 2 == 0, 150_000 + k));
        }
        plc_asks(&mut map, &mut store, ack(1));
        (plc_view(&map), store.boot().id.clone())
        // Dropped without any shutdown: what is on disk is what a kill -9 leaves.
    };
    let (mut store, restored) = open(&db(&dir));
    assert_ne!(restored.boot.id, first_boot, "a new boot id per start");
    let seqs: Vec<u16> = restored.line.waiting.iter().map(|p| p.seq).collect();
    assert_eq!(seqs, [2, 3, 4], "unacknowledged, in order");
    let mut map = resumed(&restored);
    assert_eq!(plc_view(&map), before, "the PLC reads what it read before");
    let next = publish(&mut map, &mut store, report(true, 150_010));
    assert_eq!((next.seq, next.piece_no), (5, 5), "numbering continues");
    // The PLC works through the FIFO: the restored ones first, then the new one.
    for seq in 2..=5 {
        assert_eq!(map.shown().map(|p| p.seq), Some(seq));
        plc_asks(&mut map, &mut store, ack(seq));
    }
    assert_eq!(map.buffered_count(), 0);
    let (_, restored) = open(&db(&dir));
    assert!(restored.line.waiting.is_empty());
    assert_eq!(restored.line.last_ack_seq, 5);
}

#[test]
fn the_sequence_continues_across_its_wrap() {
    let dir = tempfile::tempdir().expect("tempdir");
    {
        let (mut store, _) = open(&db(&dir));
        let published = Published {
            seq: u16::MAX,
            piece_no: 65_535,
            piece_tag: 0,
            report: report(true, 150_000),
        };
        store
            .commit_result(&stored(published, true))
            .expect("commit");
    }
    let (_, restored) = open(&db(&dir));
    let map = resumed(&restored);
    let next = map.prepare(report(true, 150_000));
    assert_eq!((next.seq, next.piece_no), (1, 65_536), "0 is skipped");
}

#[test]
fn an_acknowledge_is_recorded_with_its_time() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (mut store, restored) = open(&db(&dir));
    let mut map = resumed(&restored);
    publish(&mut map, &mut store, report(true, 150_000));
    publish(&mut map, &mut store, report(true, 150_001));
    let before = now_us();
    plc_asks(&mut map, &mut store, ack(1));
    plc_asks(&mut map, &mut store, ack(1)); // repeated: nothing more
    let rows: Vec<(u16, Option<i64>, Option<String>)> = store
        .conn
        .prepare("SELECT seq, acknowledged_us, disposition FROM results ORDER BY id")
        .and_then(|mut s| {
            s.query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)))?
                .collect()
        })
        .expect("rows");
    assert_eq!(rows[0].0, 1);
    assert!(rows[0].1.is_some_and(|t| t >= before));
    assert_eq!(rows[0].2.as_deref(), Some(disposition::ACKNOWLEDGED));
    assert_eq!((rows[1].1, rows[1].2.as_deref()), (None, None));
}

#[test]
fn the_control_state_and_a_plc_recipe_come_back() {
    let dir = tempfile::tempdir().expect("tempdir");
    {
        let (mut store, restored) = open(&db(&dir));
        let mut map = resumed(&restored);
        publish(&mut map, &mut store, report(true, 150_000));
        // Recipe 7 from the PLC (applied at once: no piece in flight), then measuring off.
        let spec = |nominal_mm, grade| MeasurandSpec {
            nominal_mm,
            grade,
            lower_mm: None,
            upper_mm: None,
        };
        let plc_recipe = Recipe {
            id: 7,
            name: String::new(),
            specs: PerMeasurand::from_array([spec(160.0, 1), spec(40.0, 2), spec(26.0, 3)]),
        };
        let submit = LineCommands {
            recipe: Some((1, plc_recipe)),
            ..LineCommands::default()
        };
        plc_asks(&mut map, &mut store, submit);
        plc_asks(&mut map, &mut store, control(false, true));
        let clear = LineCommands {
            command: Some((1, Some(Command::ClearCounters))),
            ..LineCommands::default()
        };
        plc_asks(&mut map, &mut store, clear);
    }
    let (_, restored) = open(&db(&dir));
    let control = restored.line.control.clone().expect("saved");
    assert!(control.buffered && !control.measure_enabled);
    assert_eq!(control.plc_recipe.as_ref().map(|r| r.id), Some(7));
    assert_eq!(restored.line.last_piece_no, 0, "counters were cleared");
    let map = resumed(&restored);
    assert!(!map.measure_enabled());
    let active = map.active_recipe().expect("recipe");
    assert_eq!(
        (active.id, active.specs[Measurand::Length].nominal_mm),
        (7, 160.0)
    );
    assert_eq!(map.status(0).active_recipe_id, 7);
    assert_eq!(map.prepare(report(true, 150_000)).piece_no, 1);
}

#[test]
fn latest_mode_results_are_not_restored_as_waiting() {
    let dir = tempfile::tempdir().expect("tempdir");
    {
        let (mut store, restored) = open(&db(&dir));
        let mut map = resumed(&restored);
        publish(&mut map, &mut store, report(true, 150_000));
        plc_asks(&mut map, &mut store, control(true, false)); // latest mode: the FIFO is cleared
        publish(&mut map, &mut store, report(true, 150_001));
        plc_asks(&mut map, &mut store, control(true, true)); // buffered again, empty FIFO
    }
    let (_, restored) = open(&db(&dir));
    assert!(restored.line.waiting.is_empty());
    assert_eq!(restored.line.newest.map(|p| p.seq), Some(2));
    let map = resumed(&restored);
    let shown = map.shown().map(|p| p.seq);
    assert_eq!(
        (map.buffered_count(), shown),
        (0, Some(2)),
        "the last data stays visible"
    );
}

#[test]
fn a_store_from_a_newer_treadgauge_is_refused_by_name() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = db(&dir);
    let conn = Connection::open(&path).expect("sqlite");
    conn.pragma_update(None, "user_version", SCHEMA_VERSION + 3)
        .expect("version");
    drop(conn);
    let err = ResultStore::open(&path, "0.4.0", DEPTH).expect_err("refused");
    let message = err.to_string();
    assert!(matches!(err, StoreError::TooNew { found, .. } if found == SCHEMA_VERSION + 3));
    assert!(message.contains(&path.display().to_string()), "{message}");
    assert!(
        message.contains(&format!(
            "has schema version {}, this treadgauge knows up to {SCHEMA_VERSION}",
            SCHEMA_VERSION + 3
        )),
        "{message}"
    );
}

#[test]
fn a_version_1_store_is_migrated_and_keeps_its_results() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = db(&dir);
    let mut conn = Connection::open(&path).expect("sqlite");
    schema::migrate(&mut conn, 1).expect("v1");
    // A row as version 1 wrote it: no frames_used, no spreads, no provenance, no evidence.
    let mut columns = rows::columns(
        &stored(
            Published {
                seq: 9,
                piece_no: 9,
                piece_tag: 0,
                report: report(true, 150_000),
            },
            true,
        ),
        "old-boot",
        1,
    );
    let later = [
        "frames_used",
        "master",
        "calibration",
        "evidence_report",
        "evidence_cloud",
    ];
    columns.retain(|(name, _)| !later.contains(&name.as_str()) && !name.ends_with("_spread_mm"));
    conn.execute(
        &rows::insert_sql(&columns),
        rusqlite::params_from_iter(columns.iter().map(|(_, v)| v)),
    )
    .expect("v1 row");
    conn.execute("UPDATE resume SET last_seq = 9, last_piece_no = 9", [])
        .expect("resume");
    drop(conn);
    let (store, restored) = open(&path);
    assert_eq!(
        schema::version(&store.conn).expect("version"),
        SCHEMA_VERSION
    );
    assert_eq!(restored.line.waiting.len(), 1);
    assert_eq!(restored.line.last_seq, Some(9));
    let old = &store.results_after(0, 1).expect("read")[0];
    assert_eq!(
        (old.frames_used, old.spread_mm),
        (0, PerMeasurand::from_array([None; 3]))
    );
    assert_eq!(
        (&old.provenance, &old.evidence),
        (&Provenance::default(), &Evidence::default())
    );
    let indexes: i64 = store
        .conn
        .query_row(
            "SELECT count(*) FROM sqlite_master WHERE type = 'index' AND name = 'results_time'",
            [],
            |r| r.get(0),
        )
        .expect("indexes");
    assert_eq!(indexes, 1);
}

/// Opens a damaged file: it must be moved aside intact, reported, and a fresh store started.
fn assert_moved_aside(path: &Path) {
    let damaged = std::fs::read(path).expect("damaged file");
    let (mut store, restored) = open(path);
    let [StoreWarning::MovedAside { moved_to, .. }] = restored.warnings.as_slice() else {
        panic!(
            "expected one moved-aside warning, got {:?}",
            restored.warnings
        );
    };
    let name = moved_to.file_name().and_then(|n| n.to_str()).expect("name");
    assert!(name.starts_with("treadgauge.db.corrupt-2"), "{name}");
    assert_eq!(
        std::fs::read(moved_to).expect("kept"),
        damaged,
        "not overwritten"
    );
    assert!(restored.warnings[0].to_string().contains("moved to"));
    assert_eq!(restored.line, LineRestore::default());
    let published = Line::new(settings(), None, 0).prepare(report(true, 1));
    store
        .commit_result(&stored(published, true))
        .expect("the fresh store works");
}

#[test]
fn a_file_of_random_bytes_is_moved_aside() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = db(&dir);
    let noise: Vec<u8> = (0..10_000u32)
        .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
        .collect();
    std::fs::write(&path, noise).expect("noise");
    assert_moved_aside(&path);
}

#[test]
fn a_truncated_store_is_moved_aside() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = db(&dir);
    {
        let (mut store, restored) = open(&path);
        let mut map = resumed(&restored);
        for k in 0..100 {
            publish(&mut map, &mut store, report(true, 150_000 + k));
        }
    }
    // Closing the last connection checkpointed the WAL into the file.
    let bytes = std::fs::read(&path).expect("db");
    assert!(bytes.len() > 8192, "several pages: {}", bytes.len());
    std::fs::write(&path, &bytes[..bytes.len() / 2]).expect("truncate");
    assert_moved_aside(&path);
}

#[test]
fn a_missing_directory_is_an_error_naming_the_path() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("absent").join("treadgauge.db");
    let err = ResultStore::open(&path, "0.4.0", DEPTH).expect_err("no directory");
    assert!(matches!(err, StoreError::NoDirectory { .. }));
    assert!(err.to_string().contains(&path.display().to_string()));
}

#[test]
fn results_are_written_with_wal_and_full_sync() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (store, _) = open(&db(&dir));
    let mode: String = store
        .conn
        .query_row("PRAGMA journal_mode", [], |r| r.get(0))
        .expect("journal mode");
    let sync: i64 = store
        .conn
        .query_row("PRAGMA synchronous", [], |r| r.get(0))
        .expect("synchronous");
    assert_eq!((mode.as_str(), sync), ("wal", 2), "WAL and FULL (2)");
}

#[test]
fn pruning_goes_oldest_first_in_batches_and_spares_waiting_results() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (mut store, restored) = open(&db(&dir));
    let mut map = resumed(&restored);
    for k in 0..10 {
        publish(&mut map, &mut store, report(true, 150_000 + k));
    }
    // The FIFO (depth 4) dropped 1–6 unread; the PLC acknowledges 7 and 8.
    plc_asks(&mut map, &mut store, ack(7));
    plc_asks(&mut map, &mut store, ack(8));
    let seqs = |store: &ResultStore| -> Vec<u16> {
        store
            .results_after(0, 100)
            .expect("read")
            .iter()
            .map(|r| r.published.seq)
            .collect()
    };
    let retention = Retention {
        max_age: None,
        max_rows: Some(1),
        batch: 3,
        keep_waiting: 2,
    };
    assert_eq!(store.prune(&retention).expect("prune"), 3);
    assert_eq!(seqs(&store), [4, 5, 6, 7, 8, 9, 10]);
    assert_eq!(store.prune(&retention).expect("prune"), 3);
    assert_eq!(store.prune(&retention).expect("prune"), 2);
    assert_eq!(store.prune(&retention).expect("prune"), 0, "9 and 10 wait");
    assert_eq!(seqs(&store), [9, 10]);
    // Restoring after a prune still numbers on.
    drop(store);
    let (_, restored) = open(&db(&dir));
    assert_eq!(restored.line.last_seq, Some(10));
}

#[test]
fn pruning_by_age_takes_rows_older_than_the_limit() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (mut store, _) = open(&db(&dir));
    let hour_us = 3_600_000_000;
    for (seq, age_us) in [(1u16, 3 * hour_us), (2, 2 * hour_us), (3, 0)] {
        let mut piece = report(true, 150_000);
        piece.timestamp_us = (now_us() - age_us) as u64;
        let published = Published {
            seq,
            piece_no: u32::from(seq),
            piece_tag: 0,
            report: piece,
        };
        store
            .commit_result(&stored(published, false))
            .expect("commit");
    }
    let by_age = Retention {
        max_age: Some(Duration::from_secs(3600)),
        max_rows: None,
        batch: 100,
        keep_waiting: 0,
    };
    assert_eq!(store.prune(&by_age).expect("prune"), 2);
    let left: Vec<u16> = store
        .results_after(0, 10)
        .expect("read")
        .iter()
        .map(|r| r.published.seq)
        .collect();
    assert_eq!(left, [3]);
}

#[test]
fn every_measurand_has_its_columns() {
    let dir = tempfile::tempdir().expect("dir");
    let (store, _) = open(&dir.path().join("results.db"));
    let mut stmt = store
        .conn
        .prepare("SELECT name FROM pragma_table_info('results')")
        .expect("table info");
    let names: Vec<String> = stmt
        .query_map([], |row| row.get(0))
        .expect("query")
        .collect::<Result<_, _>>()
        .expect("names");
    // The row as written: each measurand's group of columns, named after it.
    let published = Published {
        seq: 1,
        piece_no: 1,
        piece_tag: 0,
        report: report(true, 150_000),
    };
    let written = rows::columns(&stored(published, true), "boot", 0);
    let group = |m: Measurand| -> Vec<String> {
        let prefix = format!("{}_", m.name());
        written
            .iter()
            .filter_map(|(name, _)| name.strip_prefix(&prefix).map(str::to_owned))
            .collect()
    };
    let first = group(Measurand::ALL[0]);
    assert!(first.len() >= 12, "{first:?}");
    for m in Measurand::ALL {
        assert_eq!(group(m), first, "{m} has the same group as the others");
        for suffix in &first {
            let column = rows::measurand_column(m, suffix);
            assert!(
                names.contains(&column),
                "no column {column} in the schema: add a migration"
            );
        }
    }
}

#[test]
fn the_spread_is_max_minus_min_per_dimension() {
    let sample = |length_mm, width_mm, thickness_mm| crate::track::Sample {
        frame_id: 0,
        timestamp_us: 0,
        values_mm: PerMeasurand::from_array([length_mm, width_mm, thickness_mm]),
        quality: 0,
        flags: 0,
        yaw_deg: 0.0,
    };
    let samples = [
        sample(150.25, 37.0, 26.0),
        sample(150.0, 37.5, 26.0),
        sample(150.5, 37.25, 26.0),
    ];
    assert_eq!(
        spread_mm(&samples),
        PerMeasurand::from_array([Some(0.5), Some(0.5), Some(0.0)])
    );
    assert_eq!(spread_mm(&[]), PerMeasurand::from_array([None; 3]));
}

#[test]
fn a_reader_reads_records_beside_the_writer_and_refuses_what_is_not_a_store() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("results.db");
    let missing = StoreReader::open(&path).expect_err("missing");
    assert!(missing.to_string().contains("no such file"), "{missing}");
    let (mut store, _) = ResultStore::open(&path, "test", DEPTH).expect("open");
    let published = Published {
        seq: 1,
        piece_no: 1,
        piece_tag: 0,
        report: report(true, 150_000),
    };
    let id = store
        .commit_result(&stored(published, true))
        .expect("commit");
    let reader = StoreReader::open(&path).expect("reader");
    let records = reader.records_after(0, 10).expect("read");
    assert_eq!(records.len(), 1);
    assert_eq!((records[0].id, records[0].seq), (id, 1));
    assert_eq!(records[0].boot_id, store.boot().id);
    assert_eq!(
        records[0].evidence_cloud.as_deref(),
        Some("evidence/000001.ply")
    );
    assert_eq!(store.records_after(0, 10).expect("read"), records);

    let other = dir.path().join("other.db");
    rusqlite::Connection::open(&other)
        .and_then(|c| c.execute_batch("CREATE TABLE t (x INTEGER)"))
        .expect("other db");
    let refused = StoreReader::open(&other).expect_err("not a store");
    assert!(
        refused
            .to_string()
            .contains("not a treadgauge result store"),
        "{refused}"
    );
}

#[test]
fn a_reader_asks_for_a_migration_of_an_older_store() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = db(&dir);
    let mut conn = Connection::open(&path).expect("sqlite");
    schema::migrate(&mut conn, 2).expect("v2");
    drop(conn);
    let err = StoreReader::open(&path).expect_err("older schema");
    assert!(
        err.to_string().contains("start the daemon on it once"),
        "{err}"
    );
}
