//! The running daemon end to end: a synthetic conveyor of 22 pieces (some out of tolerance) is
//! replayed through it while a Modbus client in the test plays PLC, in buffered and in latest
//! mode, with a recipe written over Modbus; plus a bad configuration and SIGTERM.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use tokio_modbus::client::{Reader, Writer};
mod support;

use treadgauge::config::DaemonConfig;
use treadgauge::daemon::{InjectedFault, RunOptions};
use treadgauge::plc::map::{status, verdict_bits};
use treadgauge::synth::SynthOptions;

const PIECES: usize = 22;

/// A conveyor recording of `PIECES` aliquots, every fourth out of tolerance; the true pieces.
fn conveyor(dir: &Path) -> (PathBuf, Vec<toml::Table>) {
    let scene = support::depth_only(SynthOptions {
        conveyor: true,
        fps: 10.0,
        speed_mm_s: 500.0,
        gap_mm: 450.0,
        pieces: PIECES as u32,
        reject_every: 4,
        seed: 21,
        ..support::aliquot()
    });
    let (out, _) = support::write_recording(dir, "conveyor", scene);
    let pieces = support::true_pieces(&out);
    (out, pieces)
}

fn write_config(dir: &Path, recording: &Path, extra_plc: &str) -> PathBuf {
    write_config_at_pace(dir, recording, "fast", extra_plc)
}

/// As [`write_config`], with the replay's `pace`.
fn write_config_at_pace(dir: &Path, recording: &Path, pace: &str, extra_plc: &str) -> PathBuf {
    support::write_file(
        dir,
        "recipe.toml",
        "id = 1\n[length]\nnominal_mm = 150.17\n[width]\nnominal_mm = 37.0\n[thickness]\nnominal_mm = 25.98\n",
    );
    support::write_file(
        dir,
        "treadgauge.toml",
        &format!(
            "recipe = \"recipe.toml\"\n[replay]\nrecording = \"{}\"\npace = \"{pace}\"\nloop = false\n\
             [measure.disparity]\nbaseline_mm = 75.0\nsubpixel_steps = 8\n[plc]\nbind = \"127.0.0.1:0\"\nfifo_depth = 64\n{extra_plc}",
            recording.display()
        ),
    )
}

/// One result as the PLC read it.
#[derive(Debug, Clone)]
struct Seen {
    seq: u16,
    piece_no: u32,
    verdict: u16,
    length_um: i32,
    width_um: i32,
    thickness_um: i32,
    recipe_id: u16,
}

fn i32_at(r: &[u16], k: usize) -> i32 {
    (u32::from(r[k]) << 16 | u32::from(r[k + 1])) as i32
}

fn seen(block: &[u16]) -> Seen {
    Seen {
        seq: block[4],
        piece_no: i32_at(block, 5) as u32,
        verdict: block[7],
        length_um: i32_at(block, 12),
        width_um: i32_at(block, 14),
        thickness_um: i32_at(block, 16),
        recipe_id: block[29],
    }
}

fn check_against_truth(results: &[Seen], pieces: &[toml::Table], from_recipe_9: Option<usize>) {
    assert_eq!(results.len(), PIECES, "one result per piece: {results:#?}");
    for (k, (r, truth)) in results.iter().zip(pieces).enumerate() {
        assert_eq!(r.piece_no, k as u32 + 1, "piece_no has no gaps");
        let f = |key: &str| truth[key].as_float().expect("float");
        let errors = [
            f64::from(r.length_um) / 1000.0 - f("length_mm"),
            f64::from(r.width_um) / 1000.0 - f("width_mm"),
            f64::from(r.thickness_um) / 1000.0 - f("thickness_mm"),
        ];
        assert!(r.verdict & verdict_bits::VALID != 0, "piece {k} measured");
        assert!(
            errors[0].abs() <= 1.0 && errors[1].abs() <= 1.0 && errors[2].abs() <= 0.3,
            "piece {k}: errors {errors:?}"
        );
        let expect_pass = !truth["out_of_tolerance"].as_bool().expect("bool");
        match from_recipe_9 {
            Some(j) if k >= j => {
                assert_eq!(r.recipe_id, 9, "piece {k}");
                assert!(
                    r.verdict & verdict_bits::PASS == 0
                        && r.verdict & verdict_bits::TOO_NARROW != 0,
                    "piece {k}: {r:?}"
                );
            }
            _ => {
                assert_eq!(r.recipe_id, 1, "piece {k}");
                assert_eq!(
                    r.verdict & verdict_bits::PASS != 0,
                    expect_pass,
                    "piece {k}: {r:?} truth {truth:?}"
                );
            }
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn buffered_handshake_one_result_per_piece_and_a_recipe_change() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (recording, pieces) = conveyor(dir.path());
    let config = write_config(dir.path(), &recording, "");
    let daemon = support::start_daemon(&config, support::replay_once()).await;
    let mut plc = tokio_modbus::client::tcp::connect(daemon.modbus_addr())
        .await
        .expect("connect");
    let first_heartbeat = plc
        .read_input_registers(100, 1)
        .await
        .expect("io")
        .expect("read")[0];
    let mut results: Vec<Seen> = Vec::new();
    let mut last_consumed = 0u16;
    let mut recipe_sent_after = None;
    let mut plc_heartbeat = 0u16;
    let deadline = Instant::now() + Duration::from_secs(120);
    while results.len() < PIECES && Instant::now() < deadline {
        let block = plc
            .read_input_registers(100, 40)
            .await
            .expect("io")
            .expect("read");
        let (st, seq, tail) = (block[1], block[4], block[39]);
        plc_heartbeat = plc_heartbeat.wrapping_add(1);
        plc.write_single_register(1, plc_heartbeat)
            .await
            .expect("io")
            .expect("heartbeat");
        if st & status::RESULT_AVAILABLE != 0 && seq != last_consumed && seq == tail {
            results.push(seen(&block));
            last_consumed = seq;
            plc.write_single_register(0, seq)
                .await
                .expect("io")
                .expect("ack");
            if results.len() == 6 {
                // Recipe 9: width 38.5 mm, which every normal piece fails (−4 %). HR 10–20 in
                // one write, HR 20 (the apply sequence) last.
                let mut block = [0u16; 11];
                block[0] = 9;
                for (k, um) in [150_170u32, 38_500, 25_980].into_iter().enumerate() {
                    (block[1 + 2 * k], block[2 + 2 * k]) = ((um >> 16) as u16, um as u16);
                }
                block[7..10].copy_from_slice(&[2, 2, 2]);
                block[10] = 1;
                plc.write_multiple_registers(10, &block)
                    .await
                    .expect("io")
                    .expect("recipe");
                let diag = plc
                    .read_input_registers(4, 3)
                    .await
                    .expect("io")
                    .expect("read");
                assert!(diag[1] == 0 || diag[1] == 1, "recipe accepted: {diag:?}");
                assert_eq!(diag[2], 1, "recipe_ack_seq echoes HR 20");
                recipe_sent_after = Some(results.len());
            }
        } else {
            tokio::time::sleep(Duration::from_millis(2)).await;
        }
    }
    let last_heartbeat = plc
        .read_input_registers(100, 1)
        .await
        .expect("io")
        .expect("read")[0];
    assert_ne!(first_heartbeat, last_heartbeat, "heartbeat advances");
    let diag = plc
        .read_input_registers(0, 40)
        .await
        .expect("io")
        .expect("read");
    assert_eq!(diag[0], 0x0102);
    assert_eq!(diag[4], 9, "recipe 9 active");
    assert_eq!(i32_at(&diag, 11), PIECES as i32, "pieces_total");
    assert_eq!(i32_at(&diag, 15), 0, "no result dropped");
    assert_eq!(diag[17], 0, "no frame dropped with fast replay");
    // Results already queued were judged with recipe 1; from some piece on, all with recipe 9.
    let switch = results
        .iter()
        .position(|r| r.recipe_id == 9)
        .expect("recipe 9 reached a piece");
    assert!(
        switch >= recipe_sent_after.expect("sent"),
        "a queued verdict is not re-judged"
    );
    check_against_truth(&results, &pieces, Some(switch));
    assert_eq!(daemon.shutdown().await, PIECES as u64);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn latest_mode_shows_every_piece_to_a_fast_poller() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (recording, pieces) = conveyor(dir.path());
    // At the recorded 10 fps, as on a line: latest mode promises every piece only to a PLC
    // that polls faster than pieces come, and a fast replay on a loaded machine shows them
    // sooner than the test's poller is scheduled (it missed some in 1 of 2 runs).
    let config = write_config_at_pace(dir.path(), &recording, "recorded", "buffered = false\n");
    let daemon = support::start_daemon(&config, support::replay_once()).await;
    let mut plc = tokio_modbus::client::tcp::connect(daemon.modbus_addr())
        .await
        .expect("connect");
    let mut results: Vec<Seen> = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(120);
    while results.len() < PIECES && Instant::now() < deadline {
        // FC03 on the mirror, as a PLC limited to holding registers would read it.
        let block = plc
            .read_holding_registers(1100, 40)
            .await
            .expect("io")
            .expect("read");
        assert_eq!(block[1] & status::BUFFERED_MODE, 0);
        let (seq, tail) = (block[4], block[39]);
        if seq != 0 && seq == tail && results.last().is_none_or(|r| r.seq != seq) {
            results.push(seen(&block));
        }
    }
    check_against_truth(&results, &pieces, None);
    daemon.shutdown().await;
}

/// One result the PLC saw, with when.
#[derive(Debug, Clone, Copy)]
struct Timed {
    seen_s: f64,
    seq: u16,
    verdict: u16,
    quality_flags: u16,
    timestamp_us: u64,
}

/// The source goes quiet for 3 s with a piece in view (`source-gap-after`): that piece is
/// published invalid with quality flag b6 `interrupted` within a bounded time of the outage,
/// nothing valid is published while the source is gone, and no piece from before the outage
/// is published afterwards as valid (every valid verdict after it rests on a later frame).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_source_outage_publishes_the_piece_in_view_invalid_at_once_never_late() {
    const INTERRUPTED: u16 = 1 << 6;
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = support::depth_only(SynthOptions {
        conveyor: true,
        fps: 10.0,
        speed_mm_s: 500.0,
        gap_mm: 450.0,
        pieces: 6,
        seed: 5,
        ..support::aliquot()
    });
    let (recording, _) = support::write_recording(dir.path(), "outage", scene);
    let config = write_config_at_pace(dir.path(), &recording, "recorded", "buffered = false\n");
    let options = RunOptions {
        no_loop: true,
        inject_fault: Some(InjectedFault::SourceGapAfter(20)),
        ..RunOptions::default()
    };
    let daemon = support::start_daemon(&config, options).await;
    let mut plc = tokio_modbus::client::tcp::connect(daemon.modbus_addr())
        .await
        .expect("connect");
    let started = Instant::now();
    let utc_us = || {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_micros() as u64)
    };
    let (mut gap, mut back, mut busy_at_gap) = (None, None, false);
    let mut results: Vec<Timed> = Vec::new();
    while Instant::now() < started + Duration::from_secs(40)
        && back.is_none_or(|b: f64| started.elapsed().as_secs_f64() < b + 4.0)
    {
        let diag = plc
            .read_input_registers(0, 3)
            .await
            .expect("io")
            .expect("read");
        let block = plc
            .read_input_registers(100, 40)
            .await
            .expect("io")
            .expect("read");
        let now_s = started.elapsed().as_secs_f64();
        match (diag[2], gap, back) {
            (2, None, _) => {
                gap = Some((now_s, utc_us()));
                busy_at_gap = block[1] & status::BUSY != 0;
            }
            (0, Some(_), None) => back = Some(now_s),
            _ => {}
        }
        let (seq, tail) = (block[4], block[39]);
        if seq != 0 && seq == tail && results.last().is_none_or(|r| r.seq != seq) {
            let word = |k: usize| u64::from(block[k]);
            results.push(Timed {
                seen_s: now_s,
                seq,
                verdict: block[7],
                quality_flags: block[28],
                timestamp_us: word(32) << 48 | word(33) << 32 | word(34) << 16 | word(35),
            });
        }
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    daemon.shutdown().await;
    let (gap_s, gap_utc) = gap.expect("the outage showed as camera state 2 (no frames)");
    let back_s = back.expect("frames came back");
    assert!(
        busy_at_gap,
        "a piece was in view when the source went: {results:#?}"
    );
    let interrupted: Vec<&Timed> = results
        .iter()
        .filter(|r| r.quality_flags & INTERRUPTED != 0)
        .collect();
    let [first, ..] = interrupted.as_slice() else {
        panic!("an interrupted result: {results:#?}");
    };
    assert_eq!(
        first.verdict & (verdict_bits::VALID | verdict_bits::PASS),
        0
    );
    assert!(
        first.seen_s - gap_s < 2.0 && first.seen_s < back_s,
        "published {:.2} s after the outage began, frames back after {:.2} s",
        first.seen_s - gap_s,
        back_s - gap_s
    );
    for r in results.iter().filter(|r| r.seen_s > gap_s) {
        if r.verdict & verdict_bits::VALID != 0 {
            assert!(
                r.seen_s >= back_s,
                "nothing valid while the source is gone: {r:?}"
            );
            assert!(
                r.timestamp_us > gap_utc,
                "a valid verdict after the outage rests on a frame from after it: {r:?}"
            );
        }
    }
    assert!(
        results
            .iter()
            .any(|r| r.seen_s > back_s && r.verdict & verdict_bits::VALID != 0),
        "pieces after the outage are measured again: {results:#?}"
    );
}

#[test]
fn a_bad_config_is_rejected_with_its_line() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("bad.toml");
    std::fs::write(
        &path,
        "recipe = \"r.toml\"\n[replay]\nrecording = \"x\"\n[plc]\nfifo = 3\n",
    )
    .expect("write");
    let err = DaemonConfig::load(&path).expect_err("rejected").to_string();
    assert!(
        err.contains("bad.toml:5:1: ") && err.contains("fifo"),
        "{err}"
    );
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_treadgauge"))
        .arg("check-config")
        .arg(&path)
        .output()
        .expect("run");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("bad.toml:5:1: "));
    let demo = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/demo.toml");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_treadgauge"))
        .arg("check-config")
        .arg(&demo)
        .output()
        .expect("run");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn sigterm_finishes_the_piece_in_flight_and_exits_cleanly() {
    let demo = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/demo.toml");
    let dir = tempfile::tempdir().expect("tempdir");
    // The demo configuration on free ports (Modbus and the status page).
    let text = std::fs::read_to_string(&demo)
        .expect("demo")
        .replace("127.0.0.1:5020", "127.0.0.1:0")
        .replace("127.0.0.1:8080", "127.0.0.1:0");
    let text = text.replace(
        "recipe-aliquot.toml",
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("config/recipe-aliquot.toml")
            .display()
            .to_string(),
    );
    let text = text.replace(
        "../tests/data/demo",
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/data/demo")
            .display()
            .to_string(),
    );
    let text = text.replace(
        "../target/treadgauge-demo.db",
        &dir.path().join("demo.db").display().to_string(),
    );
    let text = text.replace(
        "../target/demo-evidence",
        &dir.path().join("evidence").display().to_string(),
    );
    let config = dir.path().join("demo.toml");
    std::fs::write(&config, text).expect("write");
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_treadgauge"))
        .args(["run", "--config"])
        .arg(&config)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn");
    // Piece 1 is published about 2.1 s in; stop while piece 2 is in view.
    std::thread::sleep(Duration::from_millis(2600));
    let status = std::process::Command::new("kill")
        .arg("-TERM")
        .arg(child.id().to_string())
        .status()
        .expect("kill");
    assert!(status.success());
    let out = child.wait_with_output().expect("wait");
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "exit status {:?}: {log}", out.status);
    assert!(
        log.contains("SIGTERM: finishing the piece in flight"),
        "{log}"
    );
    assert!(
        log.contains("piece 2:"),
        "the piece in flight is published: {log}"
    );
    assert!(log.contains("treadgauge stopped"), "{log}");
}

#[test]
fn the_production_example_fits_the_schema_and_its_defaults() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/treadgauge.toml");
    let config: treadgauge::config::ConfigFile =
        treadgauge::config::load_toml(&path).expect("schema");
    // The file documents the defaults: they must be the defaults.
    assert_eq!(
        config.measure,
        treadgauge::config::MeasureSection {
            disparity: config.measure.disparity,
            ..Default::default()
        }
    );
    assert_eq!(config.tracker, treadgauge::track::TrackerConfig::default());
    assert_eq!(config.drift, treadgauge::belt::DriftConfig::default());
    assert_eq!(config.plc.fifo_depth, 32);
    assert_eq!(config.service, treadgauge::config::ServiceConfig::default());
    // The [camera] section documents the camera's defaults.
    assert_eq!(
        config.camera,
        Some(treadgauge::config::CameraConfig::default())
    );
    assert_eq!(
        config.store,
        Some(treadgauge::config::StoreConfig {
            path: treadgauge::config::default_store_path(),
            keep_days: treadgauge::config::default_keep_days(),
            keep_rows: None,
            spill_results: None,
        })
    );
    // The commented [replay] section is a valid one.
    let text = std::fs::read_to_string(&path).expect("read");
    let replay: String = text
        .lines()
        .skip_while(|l| *l != "# [replay]")
        .skip(1)
        .take_while(|l| l.starts_with("# "))
        .map(|l| format!("{}\n", &l[2..]))
        .collect();
    let replay: treadgauge::config::ReplayConfig = toml::from_str(&replay).expect("replay schema");
    assert!(replay.repeat);
}

/// The production configuration as the package installs it (`/etc/treadgauge/` with the recipe
/// beside it, state under `/var/lib/treadgauge`) loads: a fresh install starts.
#[test]
fn the_production_example_passes_check_config_as_installed() {
    let root = tempfile::tempdir().expect("tempdir");
    let etc = root.path().join("etc/treadgauge");
    let state = root.path().join("var/lib/treadgauge");
    std::fs::create_dir_all(&etc).expect("etc");
    std::fs::create_dir_all(&state).expect("state");
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(manifest.join("config/treadgauge.toml"))
        .expect("read")
        .replace("/var/lib/treadgauge", &state.display().to_string());
    std::fs::write(etc.join("treadgauge.toml"), text).expect("write");
    // As [package.metadata.deb] installs it.
    std::fs::copy(
        manifest.join("config/recipe-aliquot.toml"),
        etc.join("recipe.toml"),
    )
    .expect("recipe");
    let loaded = DaemonConfig::load(&etc.join("treadgauge.toml")).expect("loads as installed");
    assert!(matches!(
        loaded.source,
        treadgauge::config::Source::Camera(_)
    ));
    assert_eq!(
        loaded.store.map(|store| store.path),
        Some(state.join("treadgauge.db"))
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn connection_cap_idle_timeout_and_unit_allow_list() {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let dir = tempfile::tempdir().expect("tempdir");
    let demo = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/demo");
    let config = write_config(
        dir.path(),
        &demo,
        "max_connections = 2\nidle_timeout_s = 1\nunit_ids = [1]\n",
    );
    let daemon = support::start_daemon(&config, RunOptions::default()).await;
    let addr = daemon.modbus_addr();
    let read_ir0 = |unit: u8| [0u8, 1, 0, 0, 0, 6, unit, 0x04, 0, 0, 0, 1];
    let mut a = tokio::net::TcpStream::connect(addr).await.expect("a");
    let mut b = tokio::net::TcpStream::connect(addr).await.expect("b");
    let mut reply = [0u8; 64];
    a.write_all(&read_ir0(1)).await.expect("write");
    let n = a.read(&mut reply).await.expect("read");
    assert_eq!(
        &reply[7..n],
        &[0x04, 2, 0x01, 0x02],
        "allowed unit answered"
    );
    b.write_all(&read_ir0(2)).await.expect("write");
    let n = b.read(&mut reply).await.expect("read");
    assert_eq!(&reply[7..n], &[0x84, 0x0B], "other unit: exception 0x0B");
    // A third connection is refused: closed without an answer.
    let mut c = tokio::net::TcpStream::connect(addr).await.expect("c");
    let _ = c.write_all(&read_ir0(1)).await;
    let n = tokio::time::timeout(Duration::from_secs(3), c.read(&mut reply))
        .await
        .expect("closed in time")
        .unwrap_or(0);
    assert_eq!(n, 0, "over the cap: closed");
    // After a second of silence both are closed, and a new connection is served again.
    tokio::time::sleep(Duration::from_millis(1600)).await;
    let n = tokio::time::timeout(Duration::from_secs(3), a.read(&mut reply))
        .await
        .expect("closed in time")
        .unwrap_or(0);
    assert_eq!(n, 0, "idle connection closed");
    let mut d = tokio::net::TcpStream::connect(addr).await.expect("d");
    d.write_all(&read_ir0(1)).await.expect("write");
    let n = d.read(&mut reply).await.expect("read");
    assert_eq!(&reply[7..n], &[0x04, 2, 0x01, 0x02]);
    daemon.shutdown().await;
}

/// Profiled treads through the daemon (issue 28 item 6): a conveyor of passenger treads, every
/// second one out of tolerance (too long, then too thin: its cap stations fail), replayed
/// with a recipe that has a `[profile]`. Every per-station verdict the PLC reads in the
/// profile block (IR 40–99, read with the result block in one request) is the one the
/// manifest's true profile gives at the recipe's stations, and the store holds the same values.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn profiled_treads_give_per_station_verdicts_in_the_registers_and_the_store() {
    use treadgauge::measure::profile::NominalProfile;
    use treadgauge::plc::map::profile_bits;
    use treadgauge::synth::profiled::TreadProfile;

    const TREADS: usize = 4;
    let dir = tempfile::tempdir().expect("tempdir");
    let tread = TreadProfile::passenger();
    let scene = support::depth_only(
        SynthOptions {
            conveyor: true,
            fps: 10.0,
            speed_mm_s: 800.0,
            gap_mm: 150.0,
            pieces: TREADS as u32,
            reject_every: 2,
            seed: 28,
            ..SynthOptions::default()
        }
        .with_tread(tread.clone()),
    );
    let (recording, _) = support::write_recording(dir.path(), "treads", scene);
    let pieces = support::true_pieces(&recording);
    // Cap and centre ±0.6 mm; the shoulders (a steep slope, where a tenth of a millimetre
    // across is most of a tenth in thickness) ±1.5; the wings ±1.0.
    let tolerance = [1.0, 1.5, 0.6, 0.6, 0.6, 1.5, 1.0];
    let points: Vec<String> = tread
        .points_mm
        .iter()
        .map(|[c, t]| format!("[{c}, {t}]"))
        .collect();
    let stations: Vec<String> = tread.stations_mm.iter().map(f64::to_string).collect();
    let tolerances: Vec<String> = tolerance.iter().map(f64::to_string).collect();
    support::write_file(
        dir.path(),
        "recipe.toml",
        &format!(
            "id = 4\nname = \"passenger\"\n[length]\nnominal_mm = {}\n[width]\nnominal_mm = 220.0\n\
             [thickness]\nnominal_mm = 16.8\n[profile]\npoints_mm = [{}]\ncrown_mm = {}\n\
             stations_mm = [{}]\ntolerance_mm = [{}]\nskive_deg = 25.0\nskive_tolerance_deg = 3.0\n\
             density_g_cm3 = 1.15\n",
            SynthOptions::default().length_mm,
            points.join(", "),
            tread.crown_mm,
            stations.join(", "),
            tolerances.join(", "),
        ),
    );
    let config = support::write_file(
        dir.path(),
        "treadgauge.toml",
        &format!(
            "recipe = \"recipe.toml\"\n[replay]\nrecording = \"{}\"\npace = \"fast\"\nloop = false\n\
             [tracker]\nbelt_speed_mm_s = 800.0\n[store]\npath = \"results.db\"\n\
             [http]\nbind = \"127.0.0.1:0\"\nrefresh_s = 0\n\
             [plc]\nbind = \"127.0.0.1:0\"\nfifo_depth = 16\n",
            recording.display()
        ),
    );
    let daemon = support::start_daemon(&config, support::replay_once()).await;
    let mut plc = tokio_modbus::client::tcp::connect(daemon.modbus_addr())
        .await
        .expect("connect");
    let mut blocks: Vec<Vec<u16>> = Vec::new();
    let mut last_consumed = 0u16;
    let deadline = Instant::now() + Duration::from_secs(60);
    while blocks.len() < TREADS && Instant::now() < deadline {
        // IR 40–139: the profile block and the result block, one snapshot.
        let words = plc
            .read_input_registers(40, 100)
            .await
            .expect("io")
            .expect("read");
        let at = |a: usize| words[a - 40];
        if at(101) & status::RESULT_AVAILABLE != 0 && at(104) != last_consumed {
            assert_eq!(
                (at(40), at(99), at(139)),
                (at(104), at(104), at(104)),
                "one snapshot"
            );
            last_consumed = at(104);
            blocks.push(words.clone());
            plc.write_single_register(0, last_consumed)
                .await
                .expect("io")
                .expect("ack");
        } else {
            tokio::time::sleep(Duration::from_millis(2)).await;
        }
    }
    // The page shows the last tread's stations; the thin one last failed its cap stations,
    // drawn red.
    let base = format!("http://{}", daemon.http_addr().expect("[http] is on"));
    let (page, picture) = tokio::task::spawn_blocking(move || {
        let get = |path: &str| {
            ureq::get(&format!("{base}{path}"))
                .call()
                .unwrap_or_else(|e| panic!("GET {path}: {e}"))
                .body_mut()
                .read_to_vec()
                .expect("body")
        };
        (get("/"), get("/profile.png"))
    })
    .await
    .expect("requests");
    assert!(String::from_utf8_lossy(&page).contains("/profile.png"));
    let picture = image::load_from_memory(&picture).expect("a PNG").to_rgb8();
    assert_eq!(picture.dimensions(), (720, 400), "not the placeholder");
    assert!(picture.pixels().filter(|p| p.0 == [220, 30, 30]).count() > 20);
    assert_eq!(daemon.shutdown().await, TREADS as u64);
    assert_eq!(blocks.len(), TREADS, "one result per tread");

    let reader =
        treadgauge::store::StoreReader::open(&dir.path().join("results.db")).expect("the store");
    let records = reader
        .history(&treadgauge::store::HistoryFilter::default())
        .expect("history");
    assert_eq!(records.len(), TREADS);
    let i32_at = |w: &[u16], a: usize| (u32::from(w[a - 40]) << 16 | u32::from(w[a - 39])) as i32;
    for (k, ((words, truth), record)) in blocks.iter().zip(&pieces).zip(&records).enumerate() {
        let at = |a: usize| words[a - 40];
        let t = truth["tread"].as_table().expect("the tread's truth");
        let true_points: Vec<[f64; 2]> = t["points_mm"]
            .as_array()
            .expect("points")
            .iter()
            .map(|p| {
                let p = p.as_array().expect("point");
                [p[0].as_float().expect("c"), p[1].as_float().expect("t")]
            })
            .collect();
        let true_profile = NominalProfile {
            points_mm: true_points,
            crown_mm: t["crown_mm"].as_float().expect("crown"),
            stations_mm: tread.stations_mm.clone(),
        };
        let nominal = NominalProfile {
            points_mm: tread.points_mm.clone(),
            crown_mm: tread.crown_mm,
            stations_mm: tread.stations_mm.clone(),
        };
        assert_eq!(at(42), tread.stations_mm.len() as u16, "piece {k}");
        let profile = record.profile.as_ref().expect("the stored profile");
        assert_eq!(
            record.seq,
            at(104),
            "piece {k}: the store's row is the PLC's result"
        );
        for (s, &offset) in tread.stations_mm.iter().enumerate() {
            let want = true_profile.thickness_at(offset).expect("on the base");
            let deviation = want - nominal.thickness_at(offset).expect("on the base");
            assert!(
                (deviation.abs() - tolerance[s]).abs() > 0.25,
                "piece {k} station {s}: the scene sits on the tolerance ({deviation:.2} vs ±{})",
                tolerance[s]
            );
            let expect_pass = deviation.abs() <= tolerance[s];
            let pass = at(43) & (1 << s) != 0;
            assert_eq!(
                pass, expect_pass,
                "piece {k} station {s} at {offset} mm: true deviation {deviation:.2}"
            );
            let thickness_um = i32_at(words, 60 + 2 * s);
            assert!(
                (f64::from(thickness_um) / 1000.0 - want).abs() < 0.4,
                "piece {k} station {s}: {thickness_um} µm vs true {want:.3} mm"
            );
            let stored = profile.stations[s];
            assert_eq!(
                stored.pass, pass,
                "piece {k} station {s}: store and registers"
            );
            assert_eq!(
                stored.thickness_mm.map(|mm| (mm * 1000.0).round() as i32),
                Some(thickness_um)
            );
            assert_eq!(
                stored.deviation_mm.map(|mm| (mm * 1000.0).round() as i16),
                Some(at(84 + s) as i16)
            );
        }
        let flags = at(41);
        assert!(
            flags & profile_bits::VALID != 0,
            "piece {k}: profile measured"
        );
        let skives = [at(52) as i16, at(53) as i16].map(|c| f64::from(c) / 100.0);
        assert!(
            skives.iter().all(|a| (a - 25.0).abs() < 1.5),
            "piece {k}: skives {skives:?}"
        );
        assert!(
            flags & profile_bits::SKIVE_LEAD_PASS != 0
                && flags & profile_bits::SKIVE_TRAIL_PASS != 0
        );
        assert_eq!(profile.skive_deg, skives.map(Some));
        let base_width_um = i32_at(words, 44);
        assert_eq!(
            i32_at(words, 114),
            base_width_um,
            "IR 114 is the base width"
        );
        assert!(
            (f64::from(base_width_um) / 1000.0 - truth["width_mm"].as_float().expect("w")).abs()
                < 1.0,
            "piece {k}: base width {base_width_um}"
        );
        assert_eq!(
            profile.base_width_mm,
            Some(f64::from(base_width_um) / 1000.0)
        );
        assert_eq!(
            profile.volume_cm3,
            Some(f64::from(i32_at(words, 56)) / 1000.0)
        );
        let stations_pass = (0..tread.stations_mm.len()).all(|s| at(43) & (1 << s) != 0);
        assert_eq!(flags & profile_bits::PASS != 0, stations_pass, "piece {k}");
        let expect_pass = !truth["out_of_tolerance"].as_bool().expect("bool");
        assert_eq!(
            at(107) & verdict_bits::PASS != 0,
            expect_pass,
            "piece {k}: {truth:?}"
        );
        assert_eq!(record.pass, expect_pass);
    }

    // `history --csv`: one thickness column per station, the values the store holds.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_treadgauge"))
        .args(["history", "--csv", "--db"])
        .arg(dir.path().join("results.db"))
        .output()
        .expect("history");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).expect("utf-8");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let column = |name: &str| header.iter().position(|h| *h == name).expect(name);
    assert!(header.iter().all(|h| *h != "station_8_mm"), "{header:?}");
    let mut rows = 0;
    for (line, record) in lines.zip(&records) {
        let cells: Vec<&str> = line.split(',').collect();
        let profile = record.profile.as_ref().expect("profile");
        for s in 0..tread.stations_mm.len() {
            let cell: f64 = cells[column(&format!("station_{}_mm", s + 1))]
                .parse()
                .expect("a thickness");
            assert_eq!(Some(cell), profile.stations[s].thickness_mm);
        }
        let failed: Vec<String> = (0..tread.stations_mm.len())
            .filter(|s| !profile.stations[*s].pass)
            .map(|s| (s + 1).to_string())
            .collect();
        assert_eq!(cells[column("stations_failed")], failed.join(" "));
        rows += 1;
    }
    assert_eq!(rows, TREADS);

    // `stats --json`: capability per station against the station's tolerance.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_treadgauge"))
        .args(["stats", "--json", "--db"])
        .arg(dir.path().join("results.db"))
        .output()
        .expect("stats");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stats: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    let stations = stats["stations"].as_array().expect("stations");
    assert_eq!(stations.len(), tread.stations_mm.len());
    for (s, st) in stations.iter().enumerate() {
        let thickness: Vec<f64> = records
            .iter()
            .filter_map(|r| r.profile.as_ref()?.stations[s].thickness_mm)
            .collect();
        let failed = records
            .iter()
            .filter(|r| r.profile.as_ref().is_some_and(|p| !p.stations[s].pass))
            .count();
        assert_eq!(st["n"], TREADS, "station {s}");
        assert_eq!(st["failed"].as_u64(), Some(failed as u64), "station {s}");
        assert_eq!(st["tolerance_mm"].as_f64(), Some(tolerance[s]));
        let nominal = NominalProfile {
            points_mm: tread.points_mm.clone(),
            crown_mm: tread.crown_mm,
            stations_mm: tread.stations_mm.clone(),
        }
        .thickness_at(tread.stations_mm[s])
        .expect("nominal");
        let got_nominal = st["nominal_mm"].as_f64().expect("nominal");
        assert!(
            (got_nominal - nominal).abs() < 0.002,
            "station {s}: {got_nominal} vs {nominal}"
        );
        let mean = thickness.iter().sum::<f64>() / thickness.len() as f64;
        let got_mean = st["capability"]["mean"].as_f64().expect("mean");
        assert!((got_mean - mean).abs() < 1e-9, "station {s}");
        assert!(st["capability"]["cpk"].is_number(), "station {s}: {st}");
    }
}
