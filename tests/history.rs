//! The results history end to end: a replay of the demo through the real binary leaves one
//! store row per piece logged (the JSON log's piece events carry their values as fields),
//! `history --csv` and `--json` read back as a spreadsheet and as `ResultRecord`s, failed pieces
//! and every n-th passed one keep their report and cloud (linked from the row, under the size
//! cap, oldest deleted first), the daemon hands out the last piece's view, and on a hand-built
//! store the filters select the right rows and retention prunes by age and count without
//! touching the results the PLC still waits for.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use treadgauge::line::{PieceReport, Published};
use treadgauge::measurand::PerMeasurand;
use treadgauge::store::{Evidence, Provenance, StoredResult};
use treadgauge::store::{HistoryFilter, ResultRecord, ResultStore, Retention, StoreReader};
use treadgauge::verdict::{MeasurandVerdict, Recipe};

mod support;

const BIN: &str = env!("CARGO_BIN_EXE_treadgauge");

/// A configuration replaying the demo once (3 pieces: pass, pass, fail), JSON logs, a store
/// in `dir`, with `extra` appended.
fn demo_config(dir: &Path, extra: &str) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    support::write_file(
        dir,
        "treadgauge.toml",
        &format!(
            "recipe = \"{}\"\n[replay]\nrecording = \"{}\"\npace = \"fast\"\nloop = false\n\
             [measure.disparity]\nbaseline_mm = 75.0\nsubpixel_steps = 8\n\
             [plc]\nbind = \"127.0.0.1:0\"\nbuffered = false\n[service]\ndrain_s = 0.0\n\
             [log]\nformat = \"json\"\n[store]\npath = \"history.db\"\n{extra}",
            root.join("config/recipe-aliquot.toml").display(),
            root.join("tests/data/demo").display()
        ),
    )
}

/// Runs the daemon to the end of the replay; its log lines.
fn run_daemon(config: &Path) -> String {
    let out = Command::new(BIN)
        .args(["run", "--config"])
        .arg(config)
        .output()
        .expect("run");
    let log = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "{log}");
    log
}

/// The piece events of a JSON log: their `fields` objects.
fn piece_events(log: &str) -> Vec<serde_json::Value> {
    log.lines()
        .filter_map(|line| serde_json::from_str::<serde_json::Value>(line).ok())
        .filter_map(|event| event.get("fields").cloned())
        .filter(|fields| fields.get("piece_no").is_some() && fields.get("seq").is_some())
        .collect()
}

fn history(db: &Path, args: &[&str]) -> String {
    let out = Command::new(BIN)
        .args(["history", "--db"])
        .arg(db)
        .args(args)
        .output()
        .expect("history");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("utf-8")
}

#[test]
fn a_replay_leaves_one_row_per_logged_piece_readable_as_csv_and_json_with_its_evidence() {
    let dir = tempfile::tempdir().expect("tempdir");
    let config = demo_config(
        dir.path(),
        "[evidence]\ndir = \"evidence\"\nmax_mb = 100\nevery_nth_pass = 2\n",
    );
    let log = run_daemon(&config);
    let events = piece_events(&log);
    assert_eq!(events.len(), 3, "{log}");
    for fields in &events {
        for key in ["length_mm", "width_mm", "thickness_mm", "quality", "frames"] {
            assert!(fields[key].is_number(), "{key} is a number field: {fields}");
        }
        assert!(
            fields["pass"].is_boolean() && fields["grades"].is_string(),
            "{fields}"
        );
    }
    let db = dir.path().join("history.db");
    let reader = StoreReader::open(&db).expect("store");
    assert_eq!(reader.count().expect("count"), events.len() as u64);

    let csv_text = history(&db, &["--csv"]);
    let mut csv = csv::Reader::from_reader(csv_text.as_bytes());
    let header = csv.headers().expect("header").clone();
    for column in [
        "seq",
        "piece_no",
        "time",
        "length_mm",
        "pass",
        "grades",
        "flags",
    ] {
        assert!(header.iter().any(|h| h == column), "{column} in {header:?}");
    }
    let rows: Vec<csv::StringRecord> = csv.records().map(|r| r.expect("row")).collect();
    assert_eq!(rows.len(), events.len());
    let at = |name: &str| header.iter().position(|h| h == name).expect("column");
    for (row, fields) in rows.iter().zip(&events) {
        assert_eq!(row[at("seq")], fields["seq"].to_string());
        let length: f64 = row[at("length_mm")].parse().expect("a number");
        assert!((length - fields["length_mm"].as_f64().expect("mm")).abs() < 1e-9);
    }

    let records: Vec<ResultRecord> = history(&db, &["--json"])
        .lines()
        .map(|line| serde_json::from_str(line).expect("a ResultRecord"))
        .collect();
    let verdicts: Vec<bool> = records.iter().map(|r| r.pass).collect();
    assert_eq!(verdicts, [true, true, false], "the demo's pieces");
    // Evidence: the failed piece and the 2nd passed one, linked and on disk; not the 1st.
    assert_eq!(records[0].evidence_report, None);
    for record in &records[1..] {
        for file in [&record.evidence_report, &record.evidence_cloud] {
            let file = file.as_ref().expect("linked");
            assert!(Path::new(file).is_file(), "{file}");
            assert!(file.contains(&record.run_id) && file.contains(&format!("row{}", record.id)));
        }
    }
    let png = std::fs::read(records[2].evidence_report.as_ref().expect("report")).expect("png");
    let picture = image::load_from_memory(&png).expect("a PNG");
    // The frame and its depth scale (110 px); five lines of 22 px and 12 px of margin under
    // it: the piece (no, seq, time, recipe), its limits, the verdict and failure reason, the
    // piece's values and the shown frame's.
    assert_eq!(
        (picture.width(), picture.height()),
        (640 + 110, 480 + 5 * 22 + 12)
    );
    assert_eq!(
        std::fs::read_dir(dir.path().join("evidence"))
            .expect("dir")
            .count(),
        4
    );

    let table = history(&db, &["--failed"]);
    assert!(table.contains("FAIL") && !table.contains("PASS"), "{table}");
    assert!(table.trim_end().ends_with("1 results"), "{table}");
}

#[test]
fn the_evidence_directory_keeps_to_its_cap_oldest_first_and_unlinks_what_went() {
    let dir = tempfile::tempdir().expect("tempdir");
    // About 0.5 MB a piece: a 1 MB cap holds the newest piece or two.
    let config = demo_config(
        dir.path(),
        "[evidence]\ndir = \"evidence\"\nmax_mb = 1\nevery_nth_pass = 1\n",
    );
    run_daemon(&config);
    let evidence = dir.path().join("evidence");
    let bytes: u64 = std::fs::read_dir(&evidence)
        .expect("dir")
        .map(|e| e.expect("entry").metadata().expect("meta").len())
        .sum();
    assert!(bytes <= 1_000_000, "{bytes} bytes");
    let records = StoreReader::open(&dir.path().join("history.db"))
        .expect("store")
        .history(&HistoryFilter::default())
        .expect("history");
    assert!(
        records[0].evidence_report.is_none(),
        "the oldest went first"
    );
    let newest = records.last().expect("rows");
    assert!(newest.evidence_report.is_some(), "the newest is kept");
    for file in records.iter().filter_map(|r| r.evidence_report.as_ref()) {
        assert!(Path::new(file).is_file(), "a link points at a file: {file}");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_daemon_hands_out_the_last_pieces_view_with_its_report_picture() {
    let dir = tempfile::tempdir().expect("tempdir");
    let config = demo_config(dir.path(), "");
    let daemon = support::start_daemon(&config, support::replay_once()).await;
    let mut results = daemon.subscribe();
    let mut last = None;
    for _ in 0..3 {
        let piece = tokio::time::timeout(Duration::from_secs(60), results.recv())
            .await
            .expect("a piece in time")
            .expect("published");
        last = Some(piece);
    }
    let last = last.expect("pieces");
    // The view is handed out right after the broadcast.
    let mut view = None;
    for _ in 0..100 {
        view = daemon
            .last_piece_view()
            .filter(|v| v.record.seq == last.published.seq);
        if view.is_some() {
            break;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let view = view.expect("the last piece's view");
    assert_eq!(view.frame.index(), u64::from(view.record.frame_id));
    assert_eq!(view.verdict.map(|v| v.pass), Some(view.record.pass));
    let png = tokio::task::spawn_blocking(move || view.report_png().expect("png"))
        .await
        .expect("join");
    let picture = image::load_from_memory(&png).expect("a PNG");
    assert_eq!(picture.width(), 640 + 110, "the frame and its depth scale");
    daemon.shutdown().await;
}

/// A result for the hand-built store: its time, recipe and verdict.
fn row(seq: u16, time_us: u64, recipe_id: u16, pass: bool, buffered: bool) -> StoredResult {
    let dim = |um: i32| MeasurandVerdict {
        value_um: Some(um),
        grade: 1,
        pass: true,
        ..Default::default()
    };
    StoredResult {
        published: Published {
            seq,
            piece_no: u32::from(seq),
            piece_tag: 0,
            report: PieceReport {
                pass,
                valid: true,
                measurands: PerMeasurand::from_array([dim(150_000), dim(37_000), dim(26_000)]),
                overall_grade: 1,
                quality: 900,
                quality_flags: 0,
                recipe_id,
                timestamp_us: time_us,
                frame_id: u32::from(seq),
                latency_ms: 5,
                profile: None,
            },
        },
        recipe: Some(Recipe {
            id: recipe_id,
            ..Recipe::nominal(150.0, 37.0, 26.0)
        }),
        buffered,
        frames_used: 5,
        spread_mm: PerMeasurand::from_array([Some(0.1); 3]),
        provenance: Provenance::default(),
        evidence: Evidence::default(),
    }
}

const DAY_US: u64 = 86_400_000_000;
/// 2026-12-15T00:00:00Z.
const DEC_15_US: u64 = 1_797_292_800_000_000;

#[test]
fn filters_select_by_verdict_recipe_and_time() {
    let dir = tempfile::tempdir().expect("tempdir");
    let db = dir.path().join("h.db");
    let (mut store, _) = ResultStore::open(&db, "test", 4).expect("open");
    // Two days, six pieces each: recipe 1 then 2, every third fails.
    for k in 0..12u16 {
        let time = DEC_15_US - DAY_US + u64::from(k / 6) * DAY_US + u64::from(k) * 1_000_000;
        let recipe = 1 + (k % 6) / 3;
        store
            .commit_result(&row(k + 1, time, recipe, k % 3 != 2, false))
            .expect("commit");
    }
    drop(store);
    let seqs = |args: &[&str]| -> Vec<u16> {
        history(&db, &[&["--json"], args].concat())
            .lines()
            .map(|l| serde_json::from_str::<ResultRecord>(l).expect("record").seq)
            .collect()
    };
    assert_eq!(seqs(&["--failed"]), [3, 6, 9, 12]);
    assert_eq!(seqs(&["--recipe", "2"]), [4, 5, 6, 10, 11, 12]);
    assert_eq!(seqs(&["--since", "2026-12-15"]), [7, 8, 9, 10, 11, 12]);
    assert_eq!(seqs(&["--until", "2026-12-14"]), [1, 2, 3, 4, 5, 6]);
    assert_eq!(
        seqs(&[
            "--since",
            "2026-12-15T00:00:08Z",
            "--recipe",
            "1",
            "--failed"
        ]),
        [9]
    );
    assert_eq!(
        seqs(&["--limit", "2"]),
        [11, 12],
        "the newest, oldest first"
    );
    assert!(seqs(&["--since", "2026-12-16"]).is_empty());
    let out = Command::new(BIN)
        .args(["history", "--db", "no-such.db"])
        .current_dir(dir.path())
        .output()
        .expect("history");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("no-such.db"), "{err}");
}

#[test]
fn retention_prunes_by_age_and_count_and_spares_the_waiting_results() {
    let dir = tempfile::tempdir().expect("tempdir");
    let db = dir.path().join("r.db");
    let (mut store, _) = ResultStore::open(&db, "test", 4).expect("open");
    let now_us = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .expect("clock")
        .as_micros() as u64;
    // 1–6: 400 days old, done with (1–2 with evidence files); 7–8: old but the PLC still
    // waits for them; 9–12: today, done with.
    let evidence = dir.path().join("old.png");
    std::fs::write(&evidence, b"png").expect("file");
    for seq in 1..=12u16 {
        let old = seq <= 8;
        let time = if old { now_us - 400 * DAY_US } else { now_us } + u64::from(seq);
        let mut result = row(seq, time, 1, true, (7..=8).contains(&seq));
        if seq <= 2 {
            result.evidence.report = Some(evidence.display().to_string());
        }
        store.commit_result(&result).expect("commit");
    }
    let by_age = Retention {
        max_age: Some(Duration::from_secs(365 * 86_400)),
        max_rows: None,
        batch: 4,
        keep_waiting: 4,
    };
    let first = store.prune_batch(&by_age).expect("prune");
    assert_eq!(first.rows, 4, "one batch at a time");
    assert_eq!(first.evidence, vec![evidence.display().to_string(); 2]);
    assert_eq!(store.prune_batch(&by_age).expect("prune").rows, 2);
    assert_eq!(store.prune_batch(&by_age).expect("prune").rows, 0);
    let left = |store: &ResultStore| -> Vec<u16> {
        store
            .records_after(0, 100)
            .expect("read")
            .iter()
            .map(|r| r.seq)
            .collect()
    };
    assert_eq!(left(&store), [7, 8, 9, 10, 11, 12], "waiting 7–8 stay");
    let by_count = Retention {
        max_age: None,
        max_rows: Some(2),
        ..by_age
    };
    while store.prune_batch(&by_count).expect("prune").rows > 0 {}
    assert_eq!(left(&store), [7, 8, 11, 12]);
}

#[test]
fn the_daemon_prunes_the_old_history_at_start() {
    let dir = tempfile::tempdir().expect("tempdir");
    let config = demo_config(dir.path(), "");
    let db = dir.path().join("history.db");
    {
        let (mut store, _) = ResultStore::open(&db, "test", 32).expect("open");
        for seq in 1..=5u16 {
            store
                .commit_result(&row(seq, DEC_15_US - 800 * DAY_US, 1, true, false))
                .expect("commit");
        }
    }
    run_daemon(&config);
    let records = StoreReader::open(&db)
        .expect("store")
        .history(&HistoryFilter::default())
        .expect("history");
    assert_eq!(
        records.len(),
        3,
        "the 800-day-old rows went, the demo's 3 stay"
    );
}

#[test]
fn the_losses_show_with_losses_and_in_the_tables_last_line_only() {
    use treadgauge::store::{ActiveSink, Sinks};
    let dir = tempfile::tempdir().expect("tempdir");
    let db = dir.path().join("l.db");
    let (mut store, _) = ResultStore::open(&db, "test", 4).expect("open");
    store.start_sink_cursor("mqtt").expect("cursor");
    for seq in 1..=5u16 {
        let time = DEC_15_US + u64::from(seq) * 1_000_000;
        store
            .commit_result(&row(seq, time, 1, true, false))
            .expect("commit");
    }
    // The broker never came; a cap of 2 lets the row cap take 1–3 undelivered.
    let sinks = Sinks::Active(vec![ActiveSink {
        sink: "mqtt".into(),
        max_backlog: Some(2),
    }]);
    let retention = Retention {
        max_age: None,
        max_rows: Some(1),
        batch: 100,
        keep_waiting: 0,
    };
    let pruned = store.prune_batch_for(&retention, &sinks).expect("prune");
    assert_eq!((pruned.rows, pruned.dropped[0].lost.rows), (3, 3));
    drop(store);
    let table = history(&db, &[]);
    let last = table.lines().last().expect("lines");
    assert_eq!(
        last,
        "and 3 results lost, recorded in this period (3 mqtt_backlog): see `treadgauge history --losses`"
    );
    assert!(table.contains("\n2 results\n"), "{table}");
    // JSON and CSV are results only.
    let json = history(&db, &["--json"]);
    assert_eq!(json.lines().count(), 2);
    for line in json.lines() {
        serde_json::from_str::<ResultRecord>(line).expect("a record");
    }
    assert_eq!(history(&db, &["--csv"]).lines().count(), 3);
    let losses = history(&db, &["--losses"]);
    assert!(losses.contains("mqtt_backlog"), "{losses}");
    assert!(losses.contains("1–3"), "{losses}");
    assert!(losses.ends_with("1 losses, 3 results\n"), "{losses}");
    let csv = history(&db, &["--losses", "--csv"]);
    assert_eq!(
        csv.lines().next(),
        Some("id,run_id,recorded,cause,rows,first_row_id,last_row_id,first_seq,last_seq,events")
    );
    // Recorded now: a period before it holds none.
    assert!(history(&db, &["--losses", "--json", "--until", "2026-12-16"]).is_empty());
    let json: serde_json::Value =
        serde_json::from_str(history(&db, &["--losses", "--json"]).trim()).expect("json");
    assert_eq!(json["last_seq"], 3);
}

/// `history` with `args` (no `--db`), its stdout; fails the test on an error.
fn history_with(args: &[&str], tz: &str) -> String {
    let out = Command::new(BIN)
        .arg("history")
        .args(args)
        .env("TZ", tz)
        .output()
        .expect("history");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("utf-8")
}

#[test]
fn csv_follows_the_separator_decimal_mark_and_time_zone_asked_for() {
    let dir = tempfile::tempdir().expect("tempdir");
    let db = dir.path().join("h.db");
    let (mut store, _) = ResultStore::open(&db, "boot", 4).expect("open");
    // 2026-12-15T06:00:00.250Z, length 150.123 mm.
    let mut result = row(7, DEC_15_US + 6 * 3_600_000_000 + 250_000, 1, true, false);
    result.published.report.measurands[treadgauge::measurand::Measurand::Length].value_um =
        Some(150_123);
    store.commit_result(&result).expect("commit");
    drop(store);
    let db = db.to_str().expect("utf-8 path");
    // Berlin is UTC+1 in December.
    let plain = history_with(&["--db", db, "--csv"], "Europe/Berlin");
    let german = history_with(
        &[
            "--db",
            db,
            "--csv",
            "--separator",
            ";",
            "--decimal",
            "comma",
            "--local-time",
        ],
        "Europe/Berlin",
    );
    let (plain_header, plain_row) = (plain.lines().next(), plain.lines().nth(1));
    assert!(
        plain_header.is_some_and(|h| h.starts_with(
            "id,run_id,seq,piece_no,piece_tag,time,length_mm,width_mm,thickness_mm,pass,"
        )),
        "{plain}"
    );
    // The run id is the store's own (a UUID); the rest is known.
    let run = plain_row
        .and_then(|r| r.split(',').nth(1))
        .unwrap_or_default();
    assert_eq!(
        plain_row,
        Some(
            format!(
                "1,{run},7,7,0,2026-12-15T06:00:00.250000Z,150.123,37,26,true,true,1/1/1,1,1,1,1,\
                 ,,,,900,,5,0.100,0.100,0.100,1,,150,37,26,,,,"
            )
            .as_str()
        ),
        "{plain}"
    );
    let lines: Vec<&str> = german.lines().collect();
    assert_eq!(lines.len(), 2, "{german}");
    assert!(
        lines[0].starts_with(
            "id;run_id;seq;piece_no;piece_tag;local_time;length_mm;width_mm;thickness_mm;pass;"
        ),
        "{german}"
    );
    assert_eq!(
        lines[1],
        format!(
            "1;{run};7;7;0;2026-12-15 07:00:00,250000;150,123;37;26;true;true;1/1/1;1;1;1;1;;;;;\
             900;;5;0,100;0,100;0,100;1;;150;37;26;;;;"
        ),
        "{german}"
    );
    // The same row with a comma separator and decimal comma: the numbers are quoted.
    let quoted = history_with(&["--db", db, "--csv", "--decimal", "comma"], "UTC");
    assert!(
        quoted
            .lines()
            .nth(1)
            .is_some_and(|r| r.contains(",\"150,123\",37,26,")),
        "{quoted}"
    );
    let bad = Command::new(BIN)
        .args(["history", "--db", db, "--csv", "--separator", "ab"])
        .output()
        .expect("history");
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        !bad.status.success() && err.contains("`ab`: the separator"),
        "{err}"
    );
}

#[test]
fn config_finds_the_store_by_its_store_path() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (mut store, _) = ResultStore::open(&dir.path().join("h.db"), "boot", 4).expect("open");
    store
        .commit_result(&row(3, DEC_15_US, 1, true, false))
        .expect("commit");
    drop(store);
    let config = support::write_file(dir.path(), "treadgauge.toml", "[store]\npath = \"h.db\"\n");
    let json = history_with(
        &["--config", config.to_str().expect("utf-8"), "--json"],
        "UTC",
    );
    let seqs: Vec<u16> = json
        .lines()
        .map(|l| serde_json::from_str::<ResultRecord>(l).expect("record").seq)
        .collect();
    assert_eq!(seqs, [3]);
    let both = Command::new(BIN)
        .args(["history", "--db", "x.db", "--config"])
        .arg(&config)
        .output()
        .expect("history");
    assert!(!both.status.success(), "--db and --config conflict");
}
