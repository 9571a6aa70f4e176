//! The result store's faults through the real binary (issue 26, findings 2–4): a `-wal`
//! deleted while running and then kill -9, a store truncated to 0 bytes while stopped, a store
//! overwritten with garbage, and writes failing while running (a file-size limit set on the
//! running daemon with `prlimit`, SIGXFSZ ignored, as a full disk fails them), and the store's
//! files made read-only while running with a PLC acknowledging (`chattr +i`: the daemon's open
//! descriptors then fail every write, as on a file system gone read-only). Each runs with a
//! PLC acknowledging over Modbus throughout, across restarts too: no `result_seq` is taken
//! twice, every result shown is acknowledged, left waiting or dropped (and counted), every
//! loss is logged and counted, and results made while the store could not write reach it
//! once it can.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use tokio_modbus::client::{Context, Reader};

mod support;

use support::service::Service;

/// The demo recording (41 frames at 10 fps, 3 pieces), copied beside the store.
fn demo_copy(dir: &Path) -> PathBuf {
    let from = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/demo");
    let to = dir.join("demo");
    copy_dir(&from, &to);
    to
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("mkdir");
    for entry in std::fs::read_dir(from).expect("read_dir") {
        let path = entry.expect("entry").path();
        let target = to.join(path.file_name().expect("name"));
        if path.is_dir() {
            copy_dir(&path, &target);
        } else {
            std::fs::copy(&path, &target).expect("copy");
        }
    }
}

/// A configuration replaying the demo in a loop, with the store at `state/treadgauge.db`, in
/// buffered mode if `buffered` (the PLC acknowledges each result; no drain at the stop, where
/// no PLC is left to take the last results, which are logged as left) and with `store_extra`
/// in `[store]`.
fn config_with(dir: &Path, buffered: bool, store_extra: &str) -> PathBuf {
    let drain = if buffered {
        "[service]\ndrain_s = 0\n"
    } else {
        ""
    };
    let recording = demo_copy(dir);
    std::fs::create_dir_all(dir.join("state")).expect("mkdir");
    let recipe = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/recipe-aliquot.toml");
    support::write_file(
        dir,
        "treadgauge.toml",
        &format!(
            "recipe = \"{}\"\n[replay]\nrecording = \"{}\"\npace = \"fast\"\nloop = true\n\
             [measure.disparity]\nbaseline_mm = 75.0\nsubpixel_steps = 8\n\
             [plc]\nbind = \"127.0.0.1:0\"\nbuffered = {buffered}\n\
             [store]\npath = \"state/treadgauge.db\"\n{store_extra}{drain}",
            recipe.display(),
            recording.display()
        ),
    )
}

fn store(dir: &Path) -> PathBuf {
    dir.join("state/treadgauge.db")
}

/// The seqs of the pieces a log published, in order (`seq=N` of each piece's line).
fn seqs_logged(log: &str) -> Vec<u16> {
    log.lines()
        .filter(|l| l.contains(" piece ") || l.contains("piece="))
        .filter_map(|l| {
            let at = l.find(" seq=")? + 5;
            l[at..]
                .chars()
                .take_while(char::is_ascii_digit)
                .collect::<String>()
                .parse()
                .ok()
        })
        .collect()
}

/// The seqs of the rows in the store, in row order, with plain SQL.
fn seqs_stored(path: &Path) -> Vec<u16> {
    let conn = rusqlite::Connection::open(path).expect("open the store");
    conn.prepare("SELECT seq FROM results ORDER BY id")
        .and_then(|mut stmt| {
            stmt.query_map([], |r| r.get(0))?
                .collect::<rusqlite::Result<Vec<u16>>>()
        })
        .expect("rows")
}

/// The losses the store recorded: `(cause, rows)`.
fn losses(path: &Path) -> Vec<(String, i64)> {
    let conn = rusqlite::Connection::open(path).expect("open the store");
    conn.prepare("SELECT cause, rows FROM losses ORDER BY id")
        .and_then(|mut stmt| {
            stmt.query_map([], |r| Ok((r.get(0)?, r.get(1)?)))?
                .collect::<rusqlite::Result<Vec<_>>>()
        })
        .expect("losses")
}

/// Input registers `at..at+n`.
async fn read_ir(plc: &mut Context, at: u16, n: u16) -> Vec<u16> {
    tokio::time::timeout(Duration::from_secs(2), plc.read_input_registers(at, n))
        .await
        .expect("in time")
        .expect("io")
        .expect("read")
}

/// Runs the daemon for `pieces` pieces and stops it cleanly; its log.
fn run_for(config: &Path, pieces: u64) -> String {
    let service = Service::start(config, &["--max-pieces", &pieces.to_string()], None);
    let (status, log) = service.wait(Duration::from_secs(60));
    assert!(status.success(), "{status:?}: {log}");
    log
}

/// Every seq of `later` is new against `earlier` (the runs here never reach the wrap).
fn assert_no_seq_reused(earlier: &[u16], later: &[u16], log: &str) {
    let before: BTreeSet<u16> = earlier.iter().copied().collect();
    let reused: Vec<u16> = later
        .iter()
        .filter(|s| before.contains(s))
        .copied()
        .collect();
    assert!(reused.is_empty(), "seqs used again: {reused:?}\n{log}");
    let top = earlier.iter().max().copied().unwrap_or(0);
    assert!(
        later.iter().all(|s| *s > top),
        "numbering restarted below {top}: {later:?}\n{log}"
    );
}

/// IR 101 b1: an unacknowledged result is shown.
const RESULT_AVAILABLE: u16 = 1 << 1;

/// A PLC that polls the result block every 20 ms and acknowledges each result once (HR 0),
/// until `stop`; the seqs it took, in order, each pushed once its acknowledge was answered.
async fn acknowledge_as_a_plc(
    addr: std::net::SocketAddr,
    stop: Arc<AtomicBool>,
    taken: Arc<Mutex<Vec<u16>>>,
) {
    use tokio_modbus::client::Writer as _;
    let mut plc = tokio_modbus::client::tcp::connect(addr)
        .await
        .expect("connect");
    while !stop.load(Ordering::SeqCst) {
        // A daemon that died under the PLC ends its polling (the test then sees the count).
        let Ok(Ok(Ok(block))) =
            tokio::time::timeout(Duration::from_secs(2), plc.read_input_registers(100, 40)).await
        else {
            return;
        };
        let (status, seq, tail) = (block[1], block[4], block[39]);
        let last = taken.lock().expect("taken").last().copied();
        if status & RESULT_AVAILABLE != 0 && seq == tail && last != Some(seq) {
            // An acknowledge the dying daemon did not answer is not counted as taken.
            let Ok(Ok(Ok(()))) =
                tokio::time::timeout(Duration::from_secs(2), plc.write_single_register(0, seq))
                    .await
            else {
                return;
            };
            taken.lock().expect("taken").push(seq);
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// [`acknowledge_as_a_plc`] on its own task while one daemon runs.
struct AckingPlc {
    stop: Arc<AtomicBool>,
    taken: Arc<Mutex<Vec<u16>>>,
    task: tokio::task::JoinHandle<()>,
}

impl AckingPlc {
    fn start(rt: &tokio::runtime::Runtime, service: &Service) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let taken = Arc::new(Mutex::new(Vec::new()));
        let task = rt.spawn(acknowledge_as_a_plc(
            service.modbus_addr(),
            stop.clone(),
            taken.clone(),
        ));
        Self { stop, taken, task }
    }

    fn count(&self) -> usize {
        self.taken.lock().expect("taken").len()
    }

    /// Waits until the PLC took `n` results (30 s at most).
    fn wait_taken(&self, n: usize, service: &Service) {
        let deadline = Instant::now() + Duration::from_secs(30);
        while self.count() < n {
            assert!(
                Instant::now() < deadline,
                "PLC took fewer than {n}\n{}",
                service.log()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Stops polling and returns the seqs taken. Called before the daemon is stopped or
    /// killed, so that no acknowledge is cut short between the daemon and the count.
    fn finish(self, rt: &tokio::runtime::Runtime) -> Vec<u16> {
        self.stop.store(true, Ordering::SeqCst);
        rt.block_on(self.task).expect("the PLC's task");
        self.taken.lock().expect("taken").clone()
    }
}

/// The number after `key=` on the first line containing `what`.
fn field_of(log: &str, what: &str, key: &str) -> Option<u64> {
    let line = log.lines().find(|l| l.contains(what))?;
    let at = line.find(&format!(" {key}="))? + key.len() + 2;
    line[at..]
        .chars()
        .take_while(char::is_ascii_digit)
        .collect::<String>()
        .parse()
        .ok()
}

/// Results dropped from a full FIFO, as the (rate-limited, flushed at the stop) warnings count.
fn fifo_dropped_logged(log: &str) -> u64 {
    log.lines()
        .filter(|l| l.contains("results FIFO full"))
        .filter_map(|l| field_of(l, "results FIFO full", "count"))
        .sum()
}

/// Every seq `taken` (by the PLC, over every run) is distinct, and every row of the store is
/// accounted for: acknowledged exactly when the PLC took its seq, else still waiting (as many
/// as the last stop, in `last_log`, logged unacknowledged) or dropped from a full FIFO (as
/// many as `logs` counted). No result is gone without a count.
fn assert_accounted(db: &Path, taken: &[u16], logs: &[&str], last_log: &str) {
    let distinct: BTreeSet<u16> = taken.iter().copied().collect();
    assert_eq!(distinct.len(), taken.len(), "a seq taken twice: {taken:?}");
    let conn = rusqlite::Connection::open(db).expect("open the store");
    let rows: Vec<(u16, Option<String>)> = conn
        .prepare("SELECT seq, disposition FROM results ORDER BY id")
        .and_then(|mut stmt| {
            stmt.query_map([], |r| Ok((r.get(0)?, r.get(1)?)))?
                .collect::<rusqlite::Result<Vec<_>>>()
        })
        .expect("rows");
    let (mut waiting, mut dropped) = (0u64, 0u64);
    for (seq, disposition) in &rows {
        let acknowledged = disposition.as_deref() == Some("acknowledged");
        assert_eq!(
            acknowledged,
            distinct.contains(seq),
            "seq {seq} is {disposition:?}, taken {taken:?}\n{last_log}"
        );
        match disposition.as_deref() {
            None => waiting += 1,
            Some("dropped") => dropped += 1,
            Some("acknowledged") => {}
            Some(other) => panic!("seq {seq}: disposition {other}"),
        }
    }
    let stored: BTreeSet<u16> = rows.iter().map(|(seq, _)| *seq).collect();
    assert!(
        distinct.is_subset(&stored),
        "taken {taken:?}, stored {stored:?}"
    );
    assert_eq!(
        field_of(last_log, "treadgauge stopped", "unacknowledged"),
        Some(waiting),
        "the results left are logged at the stop\n{last_log}"
    );
    assert_eq!(
        logs.iter().map(|log| fifo_dropped_logged(log)).sum::<u64>(),
        dropped,
        "every drop is logged"
    );
}

/// Starts the daemon with an acknowledging PLC, stops the PLC once it took `n` results, then
/// the daemon (SIGTERM); the seqs taken and the log.
fn run_acknowledged(rt: &tokio::runtime::Runtime, config: &Path, n: usize) -> (Vec<u16>, String) {
    let service = Service::start(config, &[], None);
    let plc = AckingPlc::start(rt, &service);
    plc.wait_taken(n, &service);
    let taken = plc.finish(rt);
    service.signal("TERM");
    let (status, log) = service.wait(Duration::from_secs(30));
    assert!(status.success(), "{status:?}: {log}");
    (taken, log)
}

/// A `-wal` deleted while the daemon runs with a PLC acknowledging, then kill -9 (the PLC
/// stopped just before), and a restart with a PLC again: every result shown is stored, the
/// PLC takes no seq twice across the restart (results left waiting at the kill are shown
/// again under their own seqs), and every row is acknowledged, waiting or dropped, counted.
#[test]
fn a_wal_deleted_while_running_then_kill_9_loses_no_row_and_reuses_no_seq() {
    let dir = tempfile::tempdir().expect("tempdir");
    let config = config_with(dir.path(), true, "");
    let rt = support::runtime(1);
    let mut first = Service::start(&config, &[], None);
    let plc = AckingPlc::start(&rt, &first);
    plc.wait_taken(3, &first);
    let wal = PathBuf::from(format!("{}-wal", store(dir.path()).display()));
    std::fs::remove_file(&wal).expect("delete the -wal");
    let deleted_after = plc.count();
    plc.wait_taken(deleted_after + 4, &first);
    let taken1 = plc.finish(&rt);
    first.child.kill().expect("kill -9");
    let _ = first.child.wait();
    std::thread::sleep(Duration::from_millis(100));
    let log1 = first.log();
    let shown1 = seqs_logged(&log1);
    assert!(
        log1.contains("-wal file was deleted while running"),
        "noticed: {log1}"
    );

    let (taken2, log2) = run_acknowledged(&rt, &config, 3);
    let shown2 = seqs_logged(&log2);
    assert_no_seq_reused(&shown1, &shown2, &log2);
    let stored = seqs_stored(&store(dir.path()));
    let all: Vec<u16> = shown1.iter().chain(&shown2).copied().collect();
    assert_eq!(
        stored, all,
        "every result shown is stored, in order\n{log2}"
    );
    assert!(!log2.contains("not in it"), "nothing lost: {log2}");
    let taken: Vec<u16> = taken1.iter().chain(&taken2).copied().collect();
    assert_accounted(&store(dir.path()), &taken, &[&log1, &log2], &log2);
}

/// A store emptied while the daemon is stopped, with a PLC acknowledging before and after:
/// the empty file is set aside, the rows of the first run (each acknowledged or left waiting,
/// counted) are logged and counted as lost, and the PLC takes no seq twice.
#[test]
fn a_store_truncated_to_0_bytes_while_stopped_is_set_aside_and_seq_goes_on_above() {
    let dir = tempfile::tempdir().expect("tempdir");
    let config = config_with(dir.path(), true, "");
    let rt = support::runtime(1);
    let (taken1, log1) = run_acknowledged(&rt, &config, 7);
    let shown1 = seqs_logged(&log1);
    assert!(shown1.len() >= 7, "{log1}");
    assert_accounted(&store(dir.path()), &taken1, &[&log1], &log1);
    std::fs::write(store(dir.path()), b"").expect("truncate to 0");

    let service = Service::start(&config, &[], None);
    let plc = AckingPlc::start(&rt, &service);
    let addr = service.modbus_addr();
    let diagnostics = rt.block_on(async {
        let mut plc = tokio_modbus::client::tcp::connect(addr)
            .await
            .expect("connect");
        read_ir(&mut plc, 0, 33).await
    });
    plc.wait_taken(3, &service);
    let taken2 = plc.finish(&rt);
    service.signal("TERM");
    let (status, log2) = service.wait(Duration::from_secs(30));
    assert!(status.success(), "{status:?}: {log2}");
    assert!(
        log2.lines()
            .any(|l| l.contains("ERROR") && l.contains("empty (0 bytes)")),
        "{log2}"
    );
    let lost_line = format!("{} result(s) numbered before are not in it", shown1.len());
    assert!(
        log2.lines()
            .any(|l| l.contains("ERROR") && l.contains(&lost_line)),
        "{log2}"
    );
    let store_loss = treadgauge::plc::registers::diagnostic_flags::STORE_LOSS;
    assert_ne!(diagnostics[32] & store_loss, 0, "IR 32 b2: {diagnostics:?}");
    assert_eq!(diagnostics[1], 1, "device state maintenance");
    let shown2 = seqs_logged(&log2);
    assert_no_seq_reused(&shown1, &shown2, &log2);
    assert_eq!(seqs_stored(&store(dir.path())), shown2);
    assert_eq!(
        losses(&store(dir.path())),
        vec![("behind_mark".into(), shown1.len() as i64)]
    );
    let taken: Vec<u16> = taken1.iter().chain(&taken2).copied().collect();
    let distinct: BTreeSet<u16> = taken.iter().copied().collect();
    assert_eq!(distinct.len(), taken.len(), "a seq taken twice: {taken:?}");
    assert_accounted(&store(dir.path()), &taken2, &[&log2], &log2);
    let aside = std::fs::read_dir(dir.path().join("state"))
        .expect("list")
        .filter_map(|e| e.ok())
        .any(|e| e.file_name().to_string_lossy().contains(".corrupt-"));
    assert!(aside, "the empty file is set aside");
}

/// A store overwritten with garbage while the daemon is stopped, with a PLC acknowledging
/// before and after: set aside, its rows logged as lost, no seq taken twice.
#[test]
fn a_garbage_store_is_set_aside_and_seq_goes_on_above() {
    let dir = tempfile::tempdir().expect("tempdir");
    let config = config_with(dir.path(), true, "");
    let rt = support::runtime(1);
    let (taken1, log1) = run_acknowledged(&rt, &config, 5);
    let shown1 = seqs_logged(&log1);
    assert_accounted(&store(dir.path()), &taken1, &[&log1], &log1);
    let noise: Vec<u8> = (0..20_000u32)
        .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
        .collect();
    std::fs::write(store(dir.path()), noise).expect("garbage");

    let (taken2, log2) = run_acknowledged(&rt, &config, 3);
    assert!(
        log2.lines()
            .any(|l| l.contains("ERROR") && l.contains("was damaged")),
        "{log2}"
    );
    let lost_line = format!("{} result(s) numbered before are not in it", shown1.len());
    assert!(
        log2.lines()
            .any(|l| l.contains("ERROR") && l.contains(&lost_line)),
        "{log2}"
    );
    let shown2 = seqs_logged(&log2);
    assert_no_seq_reused(&shown1, &shown2, &log2);
    assert_eq!(seqs_stored(&store(dir.path())), shown2);
    let taken: Vec<u16> = taken1.iter().chain(&taken2).copied().collect();
    let distinct: BTreeSet<u16> = taken.iter().copied().collect();
    assert_eq!(distinct.len(), taken.len(), "a seq taken twice: {taken:?}");
    assert_accounted(&store(dir.path()), &taken2, &[&log2], &log2);
}

/// `prlimit --pid PID --fsize=LIMIT:unlimited`.
fn limit_file_size(pid: u32, limit: &str) {
    let status = Command::new("prlimit")
        .arg("--pid")
        .arg(pid.to_string())
        .arg(format!("--fsize={limit}:unlimited"))
        .status()
        .expect("prlimit");
    assert!(status.success(), "prlimit --fsize={limit}");
}

/// Writes failing while the daemon runs with a PLC acknowledging throughout: the PLC goes on
/// taking verdicts, each once, and every result and acknowledge reaches the store once it
/// writes again.
#[test]
fn writes_failing_while_running_keep_verdicts_flowing_and_reach_the_store_once_it_writes() {
    let dir = tempfile::tempdir().expect("tempdir");
    let config = config_with(dir.path(), true, "");
    // SIGXFSZ ignored, so that a write past the limit fails with EFBIG, as on a full disk,
    // instead of killing the process.
    let service = Service::start_under(
        &["sh", "-c", "trap '' XFSZ; exec \"$@\"", "sh"],
        &config,
        &[],
        None,
    );
    let addr = service.modbus_addr();
    let rt = support::runtime(1);
    let plc = AckingPlc::start(&rt, &service);
    plc.wait_taken(3, &service);
    let pid = service.child.id();
    // 1 KiB: every write to the store's file and journal fails; its 1 KiB mark still takes its
    // overwrites in place.
    limit_file_size(pid, "1024");
    service.wait_log("result store cannot write", Duration::from_secs(30));
    let failing_from = plc.count();
    plc.wait_taken(failing_from + 6, &service);
    let diagnostics = rt.block_on(async {
        let mut plc = tokio_modbus::client::tcp::connect(addr)
            .await
            .expect("connect");
        read_ir(&mut plc, 0, 33).await
    });
    let store_failing = treadgauge::plc::registers::diagnostic_flags::STORE_FAILING;
    assert_ne!(
        diagnostics[32] & store_failing,
        0,
        "IR 32 b1: {diagnostics:?}"
    );
    limit_file_size(pid, "unlimited");
    service.wait_log("result store writes again", Duration::from_secs(30));
    let after = plc.count();
    plc.wait_taken(after + 2, &service);
    let taken = plc.finish(&rt);
    service.signal("TERM");
    let (status, log) = service.wait(Duration::from_secs(30));
    assert!(status.success(), "{status:?}: {log}");
    let shown = seqs_logged(&log);
    assert_eq!(
        seqs_stored(&store(dir.path())),
        shown,
        "every result, those made while the store failed included, is stored in order\n{log}"
    );
    assert!(losses(&store(dir.path())).is_empty());
    // The acknowledges made while the store failed reach it too.
    assert_accounted(&store(dir.path()), &taken, &[&log], &log);
}

/// `chattr FLAG FILES`: whether it worked (it needs CAP_LINUX_IMMUTABLE and a file system
/// with the flag: ext4, xfs, btrfs).
fn chattr(flag: &str, files: &[PathBuf]) -> bool {
    Command::new("chattr")
        .arg(flag)
        .args(files)
        .status()
        .is_ok_and(|status| status.success())
}

/// Clears the immutable flag again however the test ends, so the folder can be removed.
struct Immutable(Vec<PathBuf>);

impl Drop for Immutable {
    fn drop(&mut self) {
        chattr("-i", &self.0);
    }
}

/// The store's file, journal and mark made read-only while the daemon runs in buffered mode
/// with a PLC acknowledging, and a spill of 2 results, so that some are dropped: verdicts go
/// on, every shown result the spill kept is stored once writes work again, the dropped ones
/// are logged and counted in `losses` (exactly the shown seqs missing from the rows), the PLC
/// takes no seq twice, and a restart numbers above every seq shown. The `-shm` index stays
/// writable: SQLite maps it, and a mapped page of an immutable file is not written but
/// faulted (SIGBUS), which no store can survive.
#[test]
fn a_store_made_read_only_while_running_keeps_verdicts_flowing_and_counts_what_it_drops() {
    // On the target folder's disk, where `chattr` works more often than on a tmpfs /tmp.
    let dir = tempfile::tempdir_in(env!("CARGO_TARGET_TMPDIR")).expect("tempdir");
    let config = config_with(dir.path(), true, "spill_results = 2\n");
    let service = Service::start(&config, &[], None);
    let addr = service.modbus_addr();
    let rt = support::runtime(1);
    let plc = AckingPlc::start(&rt, &service);
    plc.wait_taken(3, &service);
    let db = store(dir.path());
    let files: Vec<PathBuf> = ["", "-wal", ".seq"]
        .iter()
        .map(|suffix| PathBuf::from(format!("{}{suffix}", db.display())))
        .collect();
    assert!(files.iter().all(|f| f.exists()), "{files:?}");
    let guard = Immutable(files.clone());
    if !chattr("+i", &files) {
        eprintln!(
            "SKIPPED: chattr +i is not possible here (no CAP_LINUX_IMMUTABLE, or a file system without it)"
        );
        return;
    }
    service.wait_log("result store cannot write", Duration::from_secs(30));
    let failing_from = plc.count();
    plc.wait_taken(failing_from + 6, &service);
    let diagnostics = rt.block_on(async {
        let mut plc = tokio_modbus::client::tcp::connect(addr)
            .await
            .expect("connect");
        read_ir(&mut plc, 0, 33).await
    });
    let store_failing = treadgauge::plc::registers::diagnostic_flags::STORE_FAILING;
    assert_ne!(
        diagnostics[32] & store_failing,
        0,
        "IR 32 b1: {diagnostics:?}"
    );
    assert!(chattr("-i", &files), "chattr -i");
    drop(guard);
    service.wait_log("result store writes again", Duration::from_secs(30));
    let writable_from = plc.count();
    plc.wait_taken(writable_from + 3, &service);
    let taken = plc.finish(&rt);
    service.signal("TERM");
    let (status, log) = service.wait(Duration::from_secs(30));
    assert!(status.success(), "{status:?}: {log}");
    assert!(
        log.contains("high-water mark (FILE.seq) cannot be written"),
        "{log}"
    );

    let shown = seqs_logged(&log);
    let distinct: BTreeSet<u16> = taken.iter().copied().collect();
    assert_eq!(distinct.len(), taken.len(), "a seq taken twice: {taken:?}");
    assert!(
        taken.iter().all(|seq| shown.contains(seq)),
        "taken {taken:?}, shown {shown:?}"
    );
    let stored = seqs_stored(&db);
    let kept: Vec<u16> = shown
        .iter()
        .copied()
        .filter(|s| stored.contains(s))
        .collect();
    assert_eq!(
        stored, kept,
        "the stored rows are the shown results, in order, less the dropped (shown {shown:?})"
    );
    let missing = shown.len() - stored.len();
    assert!(
        missing > 0,
        "a spill of 2 through 6 pieces drops some\n{log}"
    );
    let lost = losses(&db);
    assert_eq!(
        lost.iter()
            .filter(|(cause, _)| cause == "spill_overflow")
            .map(|(_, rows)| rows)
            .sum::<i64>(),
        missing as i64,
        "{lost:?}"
    );
    assert!(
        log.contains("dropped from memory while the store could not write"),
        "{log}"
    );
    let later = seqs_logged(&run_for(&config, 2));
    assert_no_seq_reused(&shown, &later, &log);
}

/// The store's `-shm` (SQLite's WAL index, which it maps into memory) made unwritable while
/// the daemon runs with a PLC acknowledging: the next commit's write to the mapped page is a
/// SIGBUS and the daemon dies (systemd restarts it). Started again with the `-shm` still
/// unwritable, it runs the store without it: one ERROR line names the `-shm`, verdicts flow,
/// the PLC takes each once, and no seq shown before is used again. Once the `-shm` is
/// writable again a normal start reads every row. Before, the restart was refused ("attempt
/// to write a readonly database"), so the line stayed without verdicts.
#[test]
fn an_unwritable_shm_costs_one_restart_and_then_verdicts_flow_without_it() {
    use std::os::unix::process::ExitStatusExt;
    let dir = tempfile::tempdir_in(env!("CARGO_TARGET_TMPDIR")).expect("tempdir");
    let config = config_with(dir.path(), true, "");
    let db = store(dir.path());
    let shm = PathBuf::from(format!("{}-shm", db.display()));
    let rt = support::runtime(1);

    let service = Service::start(&config, &[], None);
    // This PLC's task ends when the daemon dies under it.
    let first_plc = AckingPlc::start(&rt, &service);
    first_plc.wait_taken(3, &service);
    assert!(shm.exists(), "{shm:?}");
    let guard = Immutable(vec![shm.clone()]);
    if !chattr("+i", std::slice::from_ref(&shm)) {
        eprintln!(
            "SKIPPED: chattr +i is not possible here (no CAP_LINUX_IMMUTABLE, or a file system without it)"
        );
        return;
    }
    let (status, log) = service.wait(Duration::from_secs(30));
    first_plc.finish(&rt);
    assert_eq!(
        status.signal(),
        Some(7),
        "killed by SIGBUS: {status:?}\n{log}"
    );
    let shown = seqs_logged(&log);

    let service = Service::start(&config, &[], None);
    let plc = AckingPlc::start(&rt, &service);
    plc.wait_taken(4, &service);
    let taken = plc.finish(&rt);
    service.signal("TERM");
    let (status, log2) = service.wait(Duration::from_secs(30));
    assert!(status.success(), "{status:?}: {log2}");
    let named = format!("store index {} cannot be written", shm.display());
    assert_eq!(
        log2.lines()
            .filter(|l| l.contains("ERROR") && l.contains(&named))
            .count(),
        1,
        "{log2}"
    );
    let distinct: BTreeSet<u16> = taken.iter().copied().collect();
    assert_eq!(distinct.len(), taken.len(), "a seq taken twice: {taken:?}");
    let later = seqs_logged(&log2);
    // A result whose commit the SIGBUS cut short is in the journal but was never shown: it
    // is shown after the restart under its own seq, once.
    let new: Vec<u16> = later
        .iter()
        .copied()
        .filter(|s| !shown.contains(s))
        .collect();
    assert_no_seq_reused(&shown, &new, &log2);
    assert!(
        new.len() >= 3,
        "new pieces after the restart: {later:?}\n{log2}"
    );

    assert!(chattr("-i", std::slice::from_ref(&shm)), "chattr -i");
    drop(guard);
    let stored = seqs_stored(&db);
    assert!(
        new.iter().all(|s| stored.contains(s)),
        "every result made without the -shm is in the store: {new:?} of {stored:?}"
    );
    let again = seqs_logged(&run_for(&config, 2));
    assert_no_seq_reused(&later, &again, &log2);
}
