//! The service's life as systemd and a PLC see it, through the real binary: the watchdog pings
//! (read from a `NOTIFY_SOCKET` the test binds) continue while measuring is disabled, while the
//! recording is gone and after a replay ended, and stop when the worker is stuck; a worker
//! panic ends `run` non-zero with the error code set first; `loop = false`, `--max-pieces`,
//! SIGTERM and SIGHUP end it cleanly after a drain in which an acknowledging PLC gets every
//! published piece. Plus the replay's own bounds: a days-long timestamp gap and a recording
//! with no readable frame.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use tokio_modbus::client::{Context, Reader, Writer};
use tokio_util::sync::CancellationToken;
use treadgauge::camera::replay::{Pace, ReplaySource};
use treadgauge::camera::{FrameSource, Next, SourceState};

mod support;

use support::service::{Notifications, Service};

/// The demo recording (41 frames at 10 fps, 3 pieces), copied so a test may break it.
fn demo_copy(dir: &Path) -> PathBuf {
    let from = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/demo");
    let to = dir.join("demo");
    std::fs::create_dir_all(to.join("depth")).expect("mkdir");
    for entry in walk(&from) {
        let rel = entry.strip_prefix(&from).expect("prefix");
        std::fs::copy(&entry, to.join(rel)).expect("copy");
    }
    to
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).expect("read_dir") {
        let path = entry.expect("entry").path();
        if path.is_dir() {
            out.extend(walk(&path));
        } else {
            out.push(path);
        }
    }
    out
}

/// A daemon configuration over `recording`, Modbus on a free port, with `extra` appended.
fn config(dir: &Path, recording: &Path, replay: &str, extra: &str) -> PathBuf {
    let recipe = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/recipe-aliquot.toml");
    support::write_file(
        dir,
        "treadgauge.toml",
        &format!(
            "recipe = \"{}\"\n[replay]\nrecording = \"{}\"\n{replay}\n\
             [measure.disparity]\nbaseline_mm = 75.0\nsubpixel_steps = 8\n\
             [plc]\nbind = \"127.0.0.1:0\"\n{extra}",
            recipe.display(),
            recording.display()
        ),
    )
}

/// Input registers `at..at+n`, or None once the daemon is gone.
async fn read_ir(plc: &mut Context, at: u16, n: u16) -> Option<Vec<u16>> {
    match tokio::time::timeout(Duration::from_secs(2), plc.read_input_registers(at, n)).await {
        Ok(Ok(Ok(words))) => Some(words),
        _ => None,
    }
}

/// Plays an acknowledging PLC in buffered mode until the connection ends or `stop` is
/// cancelled: every result shown is taken once and acknowledged. Returns the seqs taken.
async fn acknowledging_plc(addr: SocketAddr, stop: CancellationToken) -> Vec<u16> {
    let mut plc = tokio_modbus::client::tcp::connect(addr)
        .await
        .expect("connect");
    let mut taken = Vec::new();
    while !stop.is_cancelled() {
        let Some(block) = read_ir(&mut plc, 100, 40).await else {
            break;
        };
        let (status, seq, tail) = (block[1], block[4], block[39]);
        let available = status & treadgauge::plc::map::status::RESULT_AVAILABLE != 0;
        if available && seq == tail && taken.last() != Some(&seq) {
            taken.push(seq);
            if !matches!(plc.write_single_register(0, seq).await, Ok(Ok(()))) {
                break;
            }
        } else {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }
    taken
}

/// Published pieces counted from the log's `piece N:` lines.
fn pieces_logged(log: &str) -> usize {
    log.lines().filter(|l| l.contains("seq=")).count()
}

#[test]
fn pings_go_on_with_measuring_disabled_and_with_the_recording_gone() {
    let dir = tempfile::tempdir().expect("tempdir");
    let recording = demo_copy(dir.path());
    let config = config(
        dir.path(),
        &recording,
        "pace = \"recorded\"\nloop = true",
        "",
    );
    let notify = Notifications::bind(dir.path());
    let service = Service::start(&config, &[], Some(&notify));
    let addr = service.modbus_addr();
    let rt = support::runtime(1);
    rt.block_on(async {
        let mut plc = tokio_modbus::client::tcp::connect(addr)
            .await
            .expect("connect");
        // HR 2: buffered on, measuring (b1) off, for 1.5 s: longer than WATCHDOG_USEC.
        plc.write_single_register(2, 0b01)
            .await
            .expect("io")
            .expect("write");
        let from = Instant::now() + Duration::from_millis(300);
        tokio::time::sleep(Duration::from_millis(1800)).await;
        let disabled = notify.pings_between(from, Instant::now());
        assert!(disabled >= 4, "{disabled} pings while measuring is off");
        plc.write_single_register(2, 0b11)
            .await
            .expect("io")
            .expect("write");
        // The recording goes away (a disk unmounted): the replay reports it and retries.
        std::fs::rename(&recording, dir.path().join("gone")).expect("rename");
        service.wait_log("replay has no readable frame", Duration::from_secs(10));
        let from = Instant::now();
        tokio::time::sleep(Duration::from_millis(1500)).await;
        let gone = notify.pings_between(from, Instant::now());
        assert!(gone >= 4, "{gone} pings with the recording gone");
        let diag = read_ir(&mut plc, 0, 3).await.expect("read");
        let error = read_ir(&mut plc, 102, 1).await.expect("read")[0];
        assert_eq!(diag[2], 1, "camera_state disconnected");
        assert_eq!(error, 3, "error_code replay failed");
        assert_eq!(diag[1], 4, "device_state failure");
    });
    service.signal("TERM");
    let (status, log) = service.wait(Duration::from_secs(20));
    assert!(status.success(), "{status:?}: {log}");
}

#[test]
fn a_stuck_worker_stops_the_pings_and_sigterm_still_ends_the_process() {
    let dir = tempfile::tempdir().expect("tempdir");
    let recording = demo_copy(dir.path());
    let config = config(
        dir.path(),
        &recording,
        "pace = \"recorded\"\nloop = true",
        "[service]\nstuck_after_s = 0.5\nframe_budget_ms = 500\ndrain_s = 0.5\n",
    );
    let notify = Notifications::bind(dir.path());
    let service = Service::start(
        &config,
        &["--inject-fault", "worker-stall-after=5"],
        Some(&notify),
    );
    service.wait_log("treadgauge running", Duration::from_secs(20));
    let start = Instant::now();
    let stuck = service.wait_log("watchdog pings stop", Duration::from_secs(10));
    assert!(
        notify.pings_between(start, stuck) >= 1,
        "pinged while it worked"
    );
    std::thread::sleep(Duration::from_millis(1500));
    assert_eq!(
        notify.pings_between(stuck, Instant::now()),
        0,
        "no ping once stuck"
    );
    service.signal("TERM");
    let (status, log) = service.wait(Duration::from_secs(15));
    assert!(!status.success(), "a stuck worker is a failure: {log}");
    assert!(log.contains("did not finish"), "{log}");
}

#[test]
fn a_worker_panic_sets_the_error_code_then_ends_run_non_zero() {
    let dir = tempfile::tempdir().expect("tempdir");
    let recording = demo_copy(dir.path());
    let config = config(
        dir.path(),
        &recording,
        "pace = \"fast\"\nloop = true",
        "[service]\ndrain_s = 2.0\n",
    );
    let notify = Notifications::bind(dir.path());
    let service = Service::start(
        &config,
        &["--inject-fault", "worker-panic-after=5"],
        Some(&notify),
    );
    let addr = service.modbus_addr();
    let rt = support::runtime(1);
    let (error, device_state) = rt.block_on(async {
        let mut plc = tokio_modbus::client::tcp::connect(addr)
            .await
            .expect("connect");
        let deadline = Instant::now() + Duration::from_secs(10);
        loop {
            let error = read_ir(&mut plc, 102, 1).await.expect("still serving")[0];
            let device_state = read_ir(&mut plc, 1, 1).await.expect("still serving")[0];
            if error != 0 || Instant::now() > deadline {
                return (error, device_state);
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    });
    assert_eq!(error, 5, "error_code worker stopped");
    assert_eq!(device_state, 4, "device_state failure");
    let dead = service.wait_log("a task died: watchdog pings stop", Duration::from_secs(5));
    let (status, log) = service.wait(Duration::from_secs(15));
    assert!(!status.success(), "non-zero: {log}");
    assert!(
        log.contains("injected fault: the worker panics after 5 frames"),
        "the panic's message is logged: {log}"
    );
    assert_eq!(notify.pings_between(dead, Instant::now()), 0);
}

#[test]
fn loop_false_ends_with_exit_0_after_a_drain_that_keeps_pinging_and_max_pieces_counts_the_flush() {
    let dir = tempfile::tempdir().expect("tempdir");
    let recording = demo_copy(dir.path());
    // Cut the recording while the third piece is in view: only the end-of-recording flush
    // publishes it.
    let index = recording.join("frames.csv");
    let rows: Vec<String> = std::fs::read_to_string(&index)
        .expect("read")
        .lines()
        .map(str::to_owned)
        .collect();
    let third_in_view = rows
        .iter()
        .rposition(|r| r.split(',').nth(8).is_some_and(|v| !v.is_empty()))
        .expect("a piece in view");
    std::fs::write(&index, rows[..third_in_view].join("\n") + "\n").expect("write");
    let config = config(
        dir.path(),
        &recording,
        "pace = \"fast\"\nloop = false",
        "[service]\ndrain_s = 1.5\n",
    );
    let notify = Notifications::bind(dir.path());
    let service = Service::start(&config, &[], Some(&notify));
    let ended = service.wait_log("the frame source ended: stopping", Duration::from_secs(60));
    let (status, log) = service.wait(Duration::from_secs(20));
    assert!(status.success(), "{status:?}: {log}");
    assert!(
        log.contains("drain time over"),
        "nobody acknowledged: {log}"
    );
    let after_end = notify.pings_between(ended, Instant::now());
    assert!(after_end >= 3, "{after_end} pings after the replay ended");
    let pieces = pieces_logged(&log);
    assert!(pieces >= 1, "{log}");

    // The same recording with --max-pieces of all of them: the flushed piece counts.
    let service = Service::start(&config, &["--max-pieces", &pieces.to_string()], None);
    let (status, log) = service.wait(Duration::from_secs(60));
    assert!(status.success(), "{status:?}: {log}");
    assert!(log.contains("--max-pieces reached"), "{log}");
    assert_eq!(pieces_logged(&log), pieces, "{log}");
}

/// Runs the demo on a loop with an acknowledging PLC, sends `signal` once piece 2 is in
/// flight, and checks that every published piece was taken by the PLC before the exit.
fn a_signal_drains_to_an_acknowledging_plc(signal: &str, logged: &str, exit_code: i32) {
    let dir = tempfile::tempdir().expect("tempdir");
    let recording = demo_copy(dir.path());
    let config = config(
        dir.path(),
        &recording,
        "pace = \"recorded\"\nloop = true",
        "[service]\ndrain_s = 5.0\n",
    );
    let service = Service::start(&config, &[], None);
    let addr = service.modbus_addr();
    let rt = support::runtime(1);
    let stop = CancellationToken::new();
    let plc = rt.spawn(acknowledging_plc(addr, stop.clone()));
    // Piece 1 is published about 2.1 s in; piece 2 is in view at 2.6 s.
    service.wait_log("piece 1:", Duration::from_secs(20));
    std::thread::sleep(Duration::from_millis(500));
    service.signal(signal);
    let (status, log) = service.wait(Duration::from_secs(20));
    stop.cancel();
    let taken = rt.block_on(plc).expect("plc");
    assert_eq!(status.code(), Some(exit_code), "{log}");
    assert!(log.contains(logged), "{log}");
    let published = pieces_logged(&log);
    assert!(published >= 2, "the piece in flight is published: {log}");
    let expected: Vec<u16> = (1..=published as u16).collect();
    assert_eq!(
        taken, expected,
        "every published piece reached the PLC: {log}"
    );
    assert!(!log.contains("results left unacknowledged"), "{log}");
}

#[test]
fn sigterm_loses_no_published_piece() {
    a_signal_drains_to_an_acknowledging_plc("TERM", "SIGTERM: finishing the piece in flight", 0);
}

#[test]
fn sighup_is_a_clean_stop_with_the_same_drain_then_asks_for_a_restart() {
    a_signal_drains_to_an_acknowledging_plc("HUP", "SIGHUP: stopping cleanly", 75);
}

#[test]
fn an_eleven_day_timestamp_gap_does_not_stall_the_replay() {
    let dir = tempfile::tempdir().expect("tempdir");
    let recording = demo_copy(dir.path());
    let index = recording.join("frames.csv");
    let text = std::fs::read_to_string(&index).expect("read");
    let gap_us: u64 = 11 * 24 * 3600 * 1_000_000;
    let mut rows = Vec::new();
    for (k, row) in text.lines().enumerate() {
        let mut cells: Vec<String> = row.split(',').map(str::to_owned).collect();
        if k > 5 {
            let t: u64 = cells[1].parse().expect("timestamp");
            cells[1] = (t + gap_us).to_string();
        }
        rows.push(cells.join(","));
    }
    std::fs::write(&index, rows.join("\n") + "\n").expect("write");
    let mut source = ReplaySource::new(&recording, Pace::Recorded, false);
    let stop = CancellationToken::new();
    let started = Instant::now();
    let mut frames = 0;
    while started.elapsed() < Duration::from_secs(20) {
        match source.next(&stop) {
            Next::Frame(..) => frames += 1,
            Next::Idle => {}
            Next::End => break,
        }
        assert_eq!(source.status().state, SourceState::Streaming);
    }
    assert_eq!(frames, 41, "every frame replayed");
    assert!(
        started.elapsed() < Duration::from_secs(10),
        "the gap is cut short: {:?}",
        started.elapsed()
    );
}

#[test]
fn a_looping_replay_with_no_readable_frame_backs_off_and_says_so() {
    let dir = tempfile::tempdir().expect("tempdir");
    let recording = demo_copy(dir.path());
    for png in walk(&recording.join("depth")) {
        std::fs::write(&png, b"not a png").expect("damage");
    }
    let mut source = ReplaySource::new(&recording, Pace::Recorded, true);
    let stop = CancellationToken::new();
    let started = Instant::now();
    let mut calls = 0;
    while started.elapsed() < Duration::from_millis(2500) {
        assert!(!matches!(source.next(&stop), Next::Frame(..)));
        calls += 1;
    }
    assert_eq!(source.status().state, SourceState::Unreadable);
    // Two passes at most (41 frames each, then 1 s and 2 s of backoff), not a busy loop.
    assert!(calls <= 2 * 42 + 2, "{calls} calls in 2.5 s");
}

/// Waits until the shown result's seq (IR 104) is `seq`; the block IR 100–139 then.
async fn wait_shown(plc: &mut Context, seq: u16, timeout: Duration) -> Vec<u16> {
    let deadline = Instant::now() + timeout;
    loop {
        if let Some(block) = read_ir(plc, 100, 40).await
            && block[4] == seq
            && block[39] == seq
        {
            return block;
        }
        assert!(Instant::now() < deadline, "seq {seq} never shown");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

#[test]
fn kill_9_with_unacknowledged_results_loses_none_and_reuses_no_seq() {
    let dir = tempfile::tempdir().expect("tempdir");
    let recording = demo_copy(dir.path());
    std::fs::create_dir(dir.path().join("state")).expect("mkdir");
    // A long drain keeps the first run serving at the end of the recording, with its three
    // results waiting, until it is killed.
    let config = config(
        dir.path(),
        &recording,
        "pace = \"fast\"\nloop = false",
        "[service]\ndrain_s = 60.0\n[store]\npath = \"state/treadgauge.db\"\n",
    );
    let rt = support::runtime(1);
    let first = Service::start(&config, &[], None);
    let addr = first.modbus_addr();
    let shown_before = rt.block_on(async {
        let mut plc = tokio_modbus::client::tcp::connect(addr)
            .await
            .expect("connect");
        let deadline = Instant::now() + Duration::from_secs(30);
        while read_ir(&mut plc, 103, 1).await != Some(vec![3]) {
            assert!(Instant::now() < deadline, "three results never waited");
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        wait_shown(&mut plc, 1, Duration::from_secs(5)).await;
        plc.write_single_register(0, 1)
            .await
            .expect("ack")
            .expect("ack accepted");
        wait_shown(&mut plc, 2, Duration::from_secs(5)).await
    });
    let mut first = first;
    first.child.kill().expect("kill -9");
    let _ = first.child.wait();

    let second = Service::start(&config, &[], None);
    let addr = second.modbus_addr();
    let stop = CancellationToken::new();
    let (shown_after, taken) = rt.block_on(async {
        let mut plc = tokio_modbus::client::tcp::connect(addr)
            .await
            .expect("connect");
        let shown = wait_shown(&mut plc, 2, Duration::from_secs(5)).await;
        drop(plc);
        (shown, acknowledging_plc(addr, stop.clone()).await)
    });
    let (status, log) = second.wait(Duration::from_secs(30));
    assert!(status.success(), "{status:?}: {log}");
    // IR 104–139, the result itself, is word for word what the PLC saw before the kill.
    assert_eq!(shown_after[4..], shown_before[4..], "{log}");
    // The two left unacknowledged come back first, then the second run's three, numbered on.
    assert_eq!(taken, vec![2, 3, 4, 5, 6], "{log}");
    assert!(log.contains("unacknowledged results restored"), "{log}");
}
