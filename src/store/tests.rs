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
        profile: None,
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
    let run: String = store
        .conn
        .query_row("SELECT run_id FROM results", [], |r| r.get(0))
        .expect("run id");
    assert_eq!(run, store.run().id);
}

#[test]
fn a_restart_shows_the_plc_the_same_fifo_and_numbers_on() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (before, first_run) = {
        let (mut store, restored) = open(&db(&dir));
        let mut map = resumed(&restored);
        for k in 0..4 {
            publish(&mut map, &mut store, report(k % 2 == 0, 150_000 + k));
        }
        plc_asks(&mut map, &mut store, ack(1));
        (plc_view(&map), store.run().id.clone())
        // Dropped without any shutdown: what is on disk is what a kill -9 leaves.
    };
    let (mut store, restored) = open(&db(&dir));
    assert_ne!(restored.run.id, first_run, "a new run id per start");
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
            profile: None,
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
        "old-run",
        1,
    );
    let later = [
        "frames_used",
        "master",
        "calibration",
        "evidence_report",
        "evidence_cloud",
        "profile",
    ];
    columns.retain(|(name, _)| !later.contains(&name.as_str()) && !name.ends_with("_spread_mm"));
    // Version 1 named the start's id `boot_id` (`run_id` from version 5).
    for (name, _) in &mut columns {
        if name == "run_id" {
            *name = "boot_id".into();
        }
    }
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
    let restored = assert_moved_aside_with(path, 0);
    assert_eq!(restored.line, LineRestore::default());
}

/// As [`assert_moved_aside`] for a file the high-water mark says had `numbered` results: their
/// loss is reported too, and numbering goes on above them.
fn assert_moved_aside_with(path: &Path, numbered: u64) -> Restored {
    let damaged = std::fs::read(path).expect("damaged file");
    let (mut store, restored) = open(path);
    let (StoreWarning::MovedAside { moved_to, .. }, rest) = restored
        .warnings
        .split_first()
        .map(|(first, rest)| (first.clone(), rest))
        .expect("a warning")
    else {
        panic!(
            "expected a moved-aside warning, got {:?}",
            restored.warnings
        );
    };
    if numbered == 0 {
        assert!(rest.is_empty(), "{rest:?}");
    } else {
        let [StoreWarning::ResultsLost { rows, row_ids, .. }] = rest else {
            panic!("expected the loss reported, got {rest:?}");
        };
        assert_eq!((*rows, *row_ids), (numbered, (1, numbered as i64)));
        assert!(rest[0].to_string().contains("never reused"), "{}", rest[0]);
    }
    let name = moved_to.file_name().and_then(|n| n.to_str()).expect("name");
    assert!(name.starts_with("treadgauge.db.corrupt-2"), "{name}");
    assert_eq!(
        std::fs::read(moved_to).expect("kept"),
        damaged,
        "not overwritten"
    );
    assert!(restored.warnings[0].to_string().contains("moved to"));
    let mut line = Line::new(settings(), None, 0);
    line.restore(restored.line.clone());
    let published = line.prepare(report(true, 1));
    let id = store
        .commit_result(&stored(published, true))
        .expect("the fresh store works");
    assert_eq!(id, numbered as i64 + 1, "row ids go on above the mark");
    assert_eq!(u64::from(published.seq), numbered + 1, "so does result_seq");
    restored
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
    assert_moved_aside_with(&path, 100);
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
    let written = rows::columns(&stored(published, true), "run", 0);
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
    assert_eq!(records[0].run_id, store.run().id);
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

/// The files a kill -9 would leave now: the store, its `-wal` and its mark, copied to `to`
/// while the store is still open (every write so far is fsynced, so this is the disk's state).
fn crash_copy(path: &Path, to: &Path) {
    for suffix in ["", "-wal", ".seq"] {
        let from = PathBuf::from(format!("{}{suffix}", path.display()));
        if from.exists() {
            std::fs::copy(&from, format!("{}{suffix}", to.display())).expect("copy");
        }
    }
}

/// `(id, seq, disposition)` of every row, with plain SQL.
fn rows_in(path: &Path) -> Vec<(i64, u16, Option<String>)> {
    let conn = Connection::open(path).expect("open");
    conn.prepare("SELECT id, seq, disposition FROM results ORDER BY id")
        .and_then(|mut stmt| {
            stmt.query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)))?
                .collect::<rusqlite::Result<Vec<_>>>()
        })
        .expect("rows")
}

/// `(cause, rows, first_row_id, last_row_id, first_seq, last_seq)` of every recorded loss.
fn losses_in(path: &Path) -> Vec<(String, i64, i64, i64, u16, u16)> {
    let conn = Connection::open(path).expect("open");
    conn.prepare(
        "SELECT cause, rows, first_row_id, last_row_id, first_seq, last_seq FROM losses
         ORDER BY id",
    )
    .and_then(|mut stmt| {
        stmt.query_map([], |r| {
            Ok((
                r.get(0)?,
                r.get(1)?,
                r.get(2)?,
                r.get(3)?,
                r.get(4)?,
                r.get(5)?,
            ))
        })?
        .collect::<rusqlite::Result<Vec<_>>>()
    })
    .expect("losses")
}

#[test]
fn a_wal_deleted_while_running_is_checkpointed_before_the_next_result_is_shown() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = db(&dir);
    let (mut store, restored) = open(&path);
    let mut map = resumed(&restored);
    for k in 0..3 {
        publish(&mut map, &mut store, report(true, 150_000 + k));
    }
    let wal = PathBuf::from(format!("{}-wal", path.display()));
    std::fs::remove_file(&wal).expect("the WAL is there to delete");
    let mut reports = Vec::new();
    for k in 0..3 {
        let published = map.prepare(report(true, 150_100 + k));
        reports.push(store.write(Vec::new(), Some(&stored(published, true))));
        map.show(published);
    }
    assert!(
        matches!(reports[0].wal_recovered, Some(Ok(()))),
        "noticed at the first write after: {:?}",
        reports[0].wal_recovered
    );
    assert!(reports[1..].iter().all(|r| r.wal_recovered.is_none()));
    // The disk as a kill -9 now leaves it.
    let crashed = dir.path().join("crashed.db");
    crash_copy(&path, &crashed);
    let seqs: Vec<u16> = rows_in(&crashed).iter().map(|r| r.1).collect();
    assert_eq!(
        seqs,
        vec![1, 2, 3, 4, 5, 6],
        "every result shown is in the file"
    );
    let (_, again) = open(&crashed);
    assert!(again.warnings.is_empty(), "{:?}", again.warnings);
    assert_eq!(again.line.last_seq, Some(6));
}

#[test]
fn a_store_behind_its_mark_reports_the_loss_and_numbers_on_above_it() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = db(&dir);
    let older = dir.path().join("older.db");
    {
        let (mut store, restored) = open(&path);
        let mut map = resumed(&restored);
        for k in 0..3 {
            publish(&mut map, &mut store, report(true, 150_000 + k));
        }
        crash_copy(&path, &older);
        for k in 0..4 {
            publish(&mut map, &mut store, report(true, 150_010 + k));
        }
    }
    // The file as it was before seq 4–7 (a lost -wal), with the newer mark beside it.
    std::fs::copy(&older, &path).expect("older file back");
    std::fs::copy(
        format!("{}-wal", older.display()),
        format!("{}-wal", path.display()),
    )
    .expect("its journal back");
    let (mut store, restored) = open(&path);
    let [
        StoreWarning::ResultsLost {
            rows,
            row_ids,
            seqs,
            ..
        },
    ] = restored.warnings.as_slice()
    else {
        panic!("{:?}", restored.warnings);
    };
    assert_eq!((*rows, *row_ids, *seqs), (4, (4, 7), (4, 7)));
    assert_eq!(restored.line.last_seq, Some(7));
    assert_eq!(restored.line.last_piece_no, 7);
    assert_eq!(
        restored.line.newest, None,
        "an old result is not shown as the newest"
    );
    let mut map = resumed(&restored);
    let next = publish(&mut map, &mut store, report(true, 150_020));
    assert_eq!((next.seq, next.piece_no), (8, 8));
    drop(store);
    let ids: Vec<(i64, u16)> = rows_in(&path).iter().map(|r| (r.0, r.1)).collect();
    assert_eq!(
        ids,
        vec![(1, 1), (2, 2), (3, 3), (8, 8)],
        "row ids never reused"
    );
    assert_eq!(
        losses_in(&path),
        vec![("behind_mark".to_owned(), 4, 4, 7, 4, 7)]
    );
    // Reported once: the next start finds the store level with its mark.
    let (_, third) = open(&path);
    assert!(third.warnings.is_empty(), "{:?}", third.warnings);
}

#[test]
fn a_store_emptied_to_0_bytes_is_set_aside_and_numbering_goes_on() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = db(&dir);
    {
        let (mut store, restored) = open(&path);
        let mut map = resumed(&restored);
        for k in 0..7 {
            publish(&mut map, &mut store, report(true, 150_000 + k));
        }
    }
    std::fs::write(&path, b"").expect("truncate to 0");
    let restored = assert_moved_aside_with(&path, 7);
    assert!(
        restored.warnings[0].to_string().contains("empty (0 bytes)"),
        "{}",
        restored.warnings[0]
    );
    assert_eq!(restored.line.last_seq, Some(7));
}

#[test]
fn a_garbage_store_with_a_mark_is_set_aside_and_numbering_goes_on() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = db(&dir);
    {
        let (mut store, restored) = open(&path);
        let mut map = resumed(&restored);
        for k in 0..5 {
            publish(&mut map, &mut store, report(true, 150_000 + k));
        }
    }
    let noise: Vec<u8> = (0..10_000u32)
        .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
        .collect();
    std::fs::write(&path, noise).expect("noise");
    assert_moved_aside_with(&path, 5);
}

#[test]
fn a_damaged_mark_is_written_again_from_the_store() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = db(&dir);
    {
        let (mut store, restored) = open(&path);
        let mut map = resumed(&restored);
        publish(&mut map, &mut store, report(true, 150_000));
    }
    std::fs::write(format!("{}.seq", path.display()), [0xA5u8; 300]).expect("garbage");
    let (_, restored) = open(&path);
    assert!(
        matches!(
            restored.warnings.as_slice(),
            [StoreWarning::MarkDamaged { .. }]
        ),
        "{:?}",
        restored.warnings
    );
    assert_eq!(restored.line.last_seq, Some(1));
    let (_, again) = open(&path);
    assert!(again.warnings.is_empty(), "rebuilt: {:?}", again.warnings);
}

#[test]
fn results_and_events_that_could_not_be_written_are_written_in_order_once_it_can() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = db(&dir);
    let (mut store, restored) = open(&path);
    let mut map = resumed(&restored);
    publish(&mut map, &mut store, report(true, 150_000));
    plc_asks(&mut map, &mut store, ack(1));
    store.fail_writes(true);
    let mut ids = Vec::new();
    for k in 0..3 {
        let published = map.prepare(report(true, 150_001 + k));
        let report = store.write(Vec::new(), Some(&stored(published, true)));
        assert!(report.error.is_some(), "the write fails");
        assert_eq!(report.spilled, k as usize + 1);
        ids.push(report.id);
        map.show(published);
    }
    assert_eq!(
        ids,
        vec![2, 3, 4],
        "row ids given while the store cannot write"
    );
    map.apply(ack(2), 0);
    assert!(store.record(&map.take_events()).is_err());
    assert_eq!(rows_in(&path).len(), 1, "nothing written meanwhile");
    store.fail_writes(false);
    let report = store.retry();
    assert!(report.error.is_none(), "{:?}", report.error);
    assert_eq!((report.rows_written, report.spilled), (3, 0));
    let published = publish(&mut map, &mut store, report_of(150_009));
    assert_eq!(published.seq, 5);
    drop(store);
    let rows = rows_in(&path);
    let seqs: Vec<(i64, u16)> = rows.iter().map(|r| (r.0, r.1)).collect();
    assert_eq!(
        seqs,
        vec![(1, 1), (2, 2), (3, 3), (4, 4), (5, 5)],
        "in order, none lost"
    );
    assert_eq!(
        rows[1].2.as_deref(),
        Some("acknowledged"),
        "the ack after its row"
    );
    assert_eq!(rows[2].2, None);
    assert!(losses_in(&path).is_empty());
}

fn report_of(length_um: i32) -> PieceReport {
    report(true, length_um)
}

#[test]
fn a_full_spill_drops_the_oldest_and_records_them_as_lost() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = db(&dir);
    let (mut store, restored) =
        ResultStore::open_with_spill(&path, "0.4.0", DEPTH, 2).expect("opens");
    let mut map = resumed(&restored);
    store.fail_writes(true);
    let mut dropped = 0;
    for k in 0..5 {
        let published = map.prepare(report(true, 150_000 + k));
        dropped += store
            .write(Vec::new(), Some(&stored(published, true)))
            .dropped;
        map.show(published);
    }
    assert_eq!((dropped, store.spilled()), (3, 2));
    store.fail_writes(false);
    let report = store.retry();
    let lost = report.lost_recorded.expect("the loss recorded");
    assert_eq!((lost.rows, lost.row_ids, lost.seqs), (3, (1, 3), (1, 3)));
    drop(store);
    let ids: Vec<i64> = rows_in(&path).iter().map(|r| r.0).collect();
    assert_eq!(ids, vec![4, 5]);
    assert_eq!(
        losses_in(&path),
        vec![("spill_overflow".to_owned(), 3, 1, 3, 1, 3)]
    );
}

#[test]
fn results_still_waiting_in_memory_at_a_crash_are_reported_lost_and_never_renumbered() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = db(&dir);
    {
        let (mut store, restored) = open(&path);
        let mut map = resumed(&restored);
        publish(&mut map, &mut store, report(true, 150_000));
        store.fail_writes(true);
        for k in 0..3 {
            let published = map.prepare(report(true, 150_001 + k));
            assert!(store.commit_result(&stored(published, true)).is_err());
            map.show(published);
        }
        // The process dies with three results in memory.
    }
    let (_, restored) = open(&path);
    let [StoreWarning::ResultsLost { rows, seqs, .. }] = restored.warnings.as_slice() else {
        panic!("{:?}", restored.warnings);
    };
    assert_eq!((*rows, *seqs), (3, (2, 4)));
    assert_eq!(restored.line.last_seq, Some(4));
}

/// The seqs a restart puts back in the FIFO, and the acknowledge it shows the PLC.
fn fifo_restored(restored: &Restored) -> (Vec<u16>, u16) {
    (
        restored.line.waiting.iter().map(|p| p.seq).collect(),
        restored.line.last_ack_seq,
    )
}

#[test]
fn rows_the_plc_took_before_a_loss_are_not_shown_to_it_again() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = db(&dir);
    let older = dir.path().join("older.db");
    {
        let (mut store, restored) = open(&path);
        let mut map = resumed(&restored);
        for k in 0..3 {
            publish(&mut map, &mut store, report(true, 150_000 + k));
        }
        // The file as a lost -wal leaves it: seq 1-3 waiting, no acknowledge.
        crash_copy(&path, &older);
        let mut length = 150_010;
        let mut publish_one = |map: &mut Line, store: &mut ResultStore| {
            length += 1;
            publish(map, store, report(true, length));
        };
        publish_one(&mut map, &mut store); // 4
        plc_asks(&mut map, &mut store, ack(1));
        plc_asks(&mut map, &mut store, ack(2));
        publish_one(&mut map, &mut store); // 5
        plc_asks(&mut map, &mut store, ack(3));
        publish_one(&mut map, &mut store); // 6
        plc_asks(&mut map, &mut store, ack(4));
        publish_one(&mut map, &mut store); // 7
        plc_asks(&mut map, &mut store, ack(5));
        assert_eq!(map.status(0).results_waiting, 2, "6 and 7 wait");
    }
    std::fs::copy(&older, &path).expect("older file back");
    std::fs::copy(
        format!("{}-wal", older.display()),
        format!("{}-wal", path.display()),
    )
    .expect("its journal back");
    let (mut store, restored) = open(&path);
    assert!(
        matches!(
            restored.warnings.as_slice(),
            [StoreWarning::ResultsLost { rows: 4, .. }]
        ),
        "{:?}",
        restored.warnings
    );
    // Seq 1-3 survived as waiting, but the PLC took them: not shown again under their old
    // seqs. Seq 6 and 7 are lost (and recorded so); the PLC's last acknowledge is echoed.
    assert_eq!(fifo_restored(&restored), (vec![], 5));
    let mut map = resumed(&restored);
    assert_eq!(map.shown(), None);
    let next = publish(&mut map, &mut store, report(true, 150_020));
    assert_eq!(next.seq, 8);
    assert_eq!(map.shown().map(|p| p.seq), Some(8));
    drop(store);
    let (_, third) = open(&path);
    assert!(third.warnings.is_empty(), "{:?}", third.warnings);
    assert_eq!(
        fifo_restored(&third),
        (vec![8], 5),
        "and not at the next start either"
    );
}

#[test]
fn fifo_events_the_file_could_not_take_are_kept_by_the_mark() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = db(&dir);
    let (acked, cleared) = (dir.path().join("acked.db"), dir.path().join("cleared.db"));
    {
        let (mut store, restored) = open(&path);
        let mut map = resumed(&restored);
        for k in 0..3 {
            publish(&mut map, &mut store, report(true, 150_000 + k));
        }
        store.fail_writes(true);
        map.apply(ack(1), 0);
        assert!(
            store.record(&map.take_events()).is_err(),
            "the disk is full"
        );
        crash_copy(&path, &acked);
        map.apply(control(true, false), 0);
        assert!(store.record(&map.take_events()).is_err());
        crash_copy(&path, &cleared);
    }
    // Killed with the acknowledge only in memory and in the mark.
    let (_, restored) = open(&acked);
    assert!(restored.warnings.is_empty(), "{:?}", restored.warnings);
    assert_eq!(fifo_restored(&restored), (vec![2, 3], 1));
    // The FIFO cleared by a mode change (its control state lost with it): none comes back.
    let (_, restored) = open(&cleared);
    assert_eq!(fifo_restored(&restored), (vec![], 1));
}

#[test]
fn seqs_count_back_across_the_wrap() {
    assert_eq!(seq_back(5, 0), 5);
    assert_eq!(seq_back(5, 4), 1);
    assert_eq!(seq_back(2, 3), 65_534, "1, 65535, 65534: 0 is skipped");
    assert_eq!(seq_back(1, 65_535), 1);
}

/// `n` results 400 days old, seqs 1… (row ids 1…), none waiting for the PLC but those in
/// `waiting`.
fn old_rows(store: &mut ResultStore, n: u16, waiting: &[u16]) {
    let old_us = now_us() - 400 * 86_400_000_000;
    for seq in 1..=n {
        let mut piece = report(true, 150_000);
        piece.timestamp_us = (old_us + i64::from(seq)) as u64;
        let published = Published {
            seq,
            piece_no: u32::from(seq),
            piece_tag: 0,
            report: piece,
        };
        store
            .commit_result(&stored(published, waiting.contains(&seq)))
            .expect("commit");
    }
}

fn ids_left(store: &ResultStore) -> Vec<i64> {
    store
        .records_after(0, 100)
        .expect("read")
        .iter()
        .map(|r| r.id)
        .collect()
}

fn mqtt(max_backlog: Option<u64>) -> Sinks {
    Sinks::Active(vec![ActiveSink {
        sink: "mqtt".into(),
        max_backlog,
    }])
}

/// Everything is beyond the age and the row cap: only what is spared stays.
const PRUNE_ALL: Retention = Retention {
    max_age: Some(Duration::from_secs(86_400)),
    max_rows: Some(1),
    batch: 100,
    keep_waiting: 0,
};

#[test]
fn a_result_a_configured_sink_has_not_delivered_survives_age_and_row_cap_retention() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (mut store, _) = open(&db(&dir));
    assert_eq!(store.start_sink_cursor("mqtt").expect("cursor"), 0);
    old_rows(&mut store, 6, &[]);
    store.advance_sink_cursor("mqtt", 3).expect("delivered 1–3");
    let pruned = store
        .prune_batch_for(&PRUNE_ALL, &mqtt(None))
        .expect("prune");
    assert_eq!((pruned.rows, pruned.dropped.len()), (3, 0));
    assert_eq!(ids_left(&store), [4, 5, 6], "4–6 wait for the broker");
    // By age alone, by the row cap alone, and without naming the sinks: the same.
    for retention in [
        Retention {
            max_rows: None,
            ..PRUNE_ALL
        },
        Retention {
            max_age: None,
            ..PRUNE_ALL
        },
    ] {
        assert_eq!(
            store
                .prune_batch_for(&retention, &mqtt(None))
                .expect("prune")
                .rows,
            0
        );
    }
    assert_eq!(
        store.prune(&PRUNE_ALL).expect("prune"),
        0,
        "every cursor holds"
    );
    assert_eq!(ids_left(&store), [4, 5, 6]);
    assert_eq!(store.sink_cursors().expect("cursors")[0].delivered_id, 3);
    assert!(losses_in(&db(&dir)).is_empty());
    // Once delivered, they go like any.
    store.advance_sink_cursor("mqtt", 6).expect("delivered");
    store
        .prune_batch_for(&PRUNE_ALL, &mqtt(None))
        .expect("prune");
    assert!(ids_left(&store).is_empty(), "all beyond the age");
}

#[test]
fn a_stale_cursor_holds_nothing_but_still_holds_for_a_caller_that_names_no_sinks() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (mut store, _) = open(&db(&dir));
    store.start_sink_cursor("mqtt").expect("cursor at 0");
    old_rows(&mut store, 6, &[]);
    assert_eq!(store.prune(&PRUNE_ALL).expect("prune"), 0);
    let none = Sinks::Active(Vec::new());
    let (held, stale) = held(&store.sink_cursors().expect("cursors"), &none);
    assert!(held.is_empty());
    assert_eq!(stale.len(), 1);
    let pruned = store.prune_batch_for(&PRUNE_ALL, &none).expect("prune");
    assert_eq!((pruned.rows, pruned.dropped.len()), (6, 0));
    assert!(ids_left(&store).is_empty());
    assert_eq!(
        store.sink_cursors().expect("cursors")[0].delivered_id,
        0,
        "a stale cursor is left alone"
    );
    assert!(
        losses_in(&db(&dir)).is_empty(),
        "not configured: no loss of a sink"
    );
}

#[test]
fn past_its_cap_a_sinks_oldest_undelivered_results_go_counted_and_its_cursor_moves() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = db(&dir);
    let (mut store, _) = open(&path);
    store.start_sink_cursor("mqtt").expect("cursor at 0");
    old_rows(&mut store, 10, &[]);
    store.advance_sink_cursor("mqtt", 2).expect("delivered 1–2");
    // 3–10 undelivered, the cap spares the newest 3 (8–10); batches of 4.
    let capped = Retention {
        batch: 4,
        ..PRUNE_ALL
    };
    let first = store
        .prune_batch_for(&capped, &mqtt(Some(3)))
        .expect("prune");
    assert_eq!(first.rows, 4);
    assert_eq!(
        first.dropped,
        [SinkDrop {
            sink: "mqtt".into(),
            lost: Lost {
                rows: 2,
                row_ids: (3, 4),
                seqs: (3, 4)
            },
            delivered_id: 4,
        }]
    );
    let second = store
        .prune_batch_for(&capped, &mqtt(Some(3)))
        .expect("prune");
    assert_eq!((second.rows, second.dropped[0].lost.rows), (3, 3));
    assert_eq!(second.dropped[0].delivered_id, 7);
    assert_eq!(
        store
            .prune_batch_for(&capped, &mqtt(Some(3)))
            .expect("prune")
            .rows,
        0
    );
    assert_eq!(ids_left(&store), [8, 9, 10]);
    assert_eq!(store.sink_cursors().expect("cursors")[0].delivered_id, 7);
    assert_eq!(
        losses_in(&path),
        [("mqtt_backlog".into(), 5, 3, 7, 3, 7)],
        "one row for the drop, over its batches"
    );
    let reader = StoreReader::open(&path).expect("reader");
    assert_eq!(reader.backlog_dropped("mqtt").expect("count"), 5);
    assert_eq!(
        reader.count_after(7).expect("backlog"),
        3,
        "the cap's worth waits"
    );
    // Two more while the broker stays away: the drop goes on in the same row.
    old_rows(&mut store, 2, &[]);
    let third = store
        .prune_batch_for(&capped, &mqtt(Some(3)))
        .expect("prune");
    assert_eq!(third.dropped[0].lost.row_ids, (8, 9));
    assert_eq!(losses_in(&path), [("mqtt_backlog".into(), 7, 3, 9, 3, 9)]);
    assert_eq!(reader.backlog_dropped("mqtt").expect("count"), 7);
    let records = reader.losses(None, None, None).expect("losses");
    assert_eq!(records.len(), 1);
    assert_eq!((records[0].rows, records[0].events), (7, 0));
    assert_eq!(records[0].cause, "mqtt_backlog");
}

#[test]
fn a_drop_moves_the_cursor_only_up_to_a_result_left_for_the_sink() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = db(&dir);
    let (mut store, _) = open(&path);
    store.start_sink_cursor("mqtt").expect("cursor at 0");
    // Row 3 waits for the PLC: spared, and still to be sent.
    old_rows(&mut store, 8, &[3]);
    let spare_waiting = Retention {
        keep_waiting: 1,
        ..PRUNE_ALL
    };
    let pruned = store
        .prune_batch_for(&spare_waiting, &mqtt(Some(2)))
        .expect("prune");
    assert_eq!(pruned.rows, 5, "1, 2, 4, 5, 6 (7–8 within the cap)");
    assert_eq!(pruned.dropped[0].lost.rows, 5);
    assert_eq!(pruned.dropped[0].delivered_id, 2, "not over row 3");
    assert_eq!(ids_left(&store), [3, 7, 8]);
    assert_eq!(losses_in(&path), [("mqtt_backlog".into(), 5, 1, 6, 1, 6)]);
}

#[test]
fn results_a_sink_has_read_to_send_are_never_dropped_past_its_cap() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = db(&dir);
    let (mut store, _) = open(&path);
    old_rows(&mut store, 10, &[]);
    store.advance_sink_cursor("mqtt", 2).expect("delivered 1–2");
    // 3–10 undelivered, the cap spares the newest 3 (8–10); the forwarder holds 3–6.
    store.claim_for_sink("mqtt", 6);
    let first = store
        .prune_batch_for(&PRUNE_ALL, &mqtt(Some(3)))
        .expect("prune");
    assert_eq!(first.dropped.len(), 1);
    assert_eq!(
        (first.dropped[0].lost.rows, first.dropped[0].lost.row_ids),
        (1, (7, 7)),
        "only the row it has not read"
    );
    assert_eq!(
        first.dropped[0].delivered_id, 2,
        "not over the rows it holds"
    );
    assert_eq!(ids_left(&store), [3, 4, 5, 6, 8, 9, 10]);
    // While it reads, nothing above its cursor goes.
    store.claim_for_sink("mqtt", i64::MAX);
    let reading = store
        .prune_batch_for(&PRUNE_ALL, &mqtt(Some(3)))
        .expect("prune");
    assert!(reading.dropped.is_empty(), "{reading:?}");
    // The connection lost, it lets them go: now the cap drops them, counted.
    store.claim_for_sink("mqtt", 2);
    let second = store
        .prune_batch_for(&PRUNE_ALL, &mqtt(Some(3)))
        .expect("prune");
    assert_eq!(
        (second.dropped[0].lost.rows, second.dropped[0].lost.row_ids),
        (4, (3, 6))
    );
    assert_eq!(second.dropped[0].delivered_id, 6, "row 7 went before");
    assert_eq!(ids_left(&store), [8, 9, 10]);
}
