//! The status page under attack from the plant network, through the real binary run with a
//! low open-file limit (`prlimit`): an idle flood far over the page's caps, slowloris headers,
//! idle keep-alive connections and a request flood. Whatever the page suffers, the PLC must
//! still connect, read and get new verdicts (issue 26). Nothing here times the daemon: the
//! checks are counts (reads that failed, verdicts taken, descriptors held, answers by status).

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use tokio_modbus::client::{Context, Reader, Writer};
use tokio_util::sync::CancellationToken;

mod support;

use support::service::Service;

/// The open-file limit the daemon runs under: well under the flood, above its budget
/// (16 Modbus + 64 page connections + the 128 kept for files).
const NOFILE: u32 = 256;
/// IR 101 b1: an unacknowledged result is shown.
const RESULT_AVAILABLE: u16 = 1 << 1;

/// The bundled demo on a loop at its recorded pace, a store, the page on a free port with a
/// 2 s idle timeout and `http_extra` in `[http]`.
fn config(dir: &Path, http_extra: &str) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    support::write_file(
        dir,
        "treadgauge.toml",
        &format!(
            "recipe = \"{}\"\n[replay]\nrecording = \"{}\"\npace = \"recorded\"\nloop = true\n\
             [measure.disparity]\nbaseline_mm = 75.0\nsubpixel_steps = 8\n\
             [plc]\nbind = \"127.0.0.1:0\"\n[store]\npath = \"results.db\"\n\
             [http]\nbind = \"127.0.0.1:0\"\nidle_timeout_s = 2\n{http_extra}",
            root.join("config/recipe-aliquot.toml").display(),
            root.join("tests/data/demo").display(),
        ),
    )
}

fn start(config: &Path) -> Service {
    let limit = format!("--nofile={NOFILE}:{NOFILE}");
    Service::start_under(&["prlimit", &limit, "--"], config, &[], None)
}

/// What a PLC saw while it polled: reads that answered and that failed, and the seqs it took.
#[derive(Debug, Default)]
struct Polled {
    reads: usize,
    failed_reads: usize,
    taken: Vec<u16>,
}

/// An acknowledging PLC that connects afresh (so the accept path is tested too) and polls
/// the result block every 20 ms until `stop`.
async fn poll_as_a_plc(addr: SocketAddr, stop: CancellationToken) -> Polled {
    let mut polled = Polled::default();
    let Ok(Ok(mut plc)) = tokio::time::timeout(
        Duration::from_secs(2),
        tokio_modbus::client::tcp::connect(addr),
    )
    .await
    else {
        polled.failed_reads += 1;
        return polled;
    };
    while !stop.is_cancelled() {
        match read_block(&mut plc).await {
            Some(block) => {
                polled.reads += 1;
                let (status, seq, tail) = (block[1], block[4], block[39]);
                if status & RESULT_AVAILABLE != 0
                    && seq == tail
                    && polled.taken.last() != Some(&seq)
                {
                    polled.taken.push(seq);
                    let _ = plc.write_single_register(0, seq).await;
                }
            }
            None => polled.failed_reads += 1,
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    polled
}

async fn read_block(plc: &mut Context) -> Option<Vec<u16>> {
    match tokio::time::timeout(Duration::from_secs(2), plc.read_input_registers(100, 40)).await {
        Ok(Ok(Ok(words))) => Some(words),
        _ => None,
    }
}

fn open_descriptors(service: &Service) -> usize {
    std::fs::read_dir(format!("/proc/{}/fd", service.child.id()))
        .map(|dir| dir.count())
        .unwrap_or(0)
}

/// Keeps `hold` idle connections to `addr` open until `stop`, from 127.0.1.10, .11, … (8 from
/// each, so the page's cap in all is reached, not only the one per peer): when the page closes
/// one, or the attacker holds `hold`, the oldest is dropped and a new one made. Returns how
/// many connections were made.
async fn keep_flooding(addr: SocketAddr, hold: usize, stop: CancellationToken) -> usize {
    let mut held = std::collections::VecDeque::with_capacity(hold);
    let mut made = 0usize;
    while !stop.is_cancelled() {
        let source: SocketAddr = ([127, 0, 1, (10 + (made / 8) % 200) as u8], 0).into();
        if held.len() >= hold {
            held.pop_front();
        }
        match connect_from(source, addr).await {
            Some(stream) => {
                made += 1;
                held.push_back(stream);
            }
            None => tokio::time::sleep(Duration::from_millis(5)).await,
        }
        tokio::task::yield_now().await;
    }
    made
}

/// A TCP connection from `source` (std has no bind-before-connect).
async fn connect_from(source: SocketAddr, to: SocketAddr) -> Option<tokio::net::TcpStream> {
    let socket = tokio::net::TcpSocket::new_v4().ok()?;
    socket.bind(source).ok()?;
    tokio::time::timeout(Duration::from_secs(1), socket.connect(to))
        .await
        .ok()?
        .ok()
}

/// True once `stream` is closed by the peer (a read gives EOF or an error) within `within`.
fn closed_within(stream: &mut TcpStream, within: Duration) -> bool {
    stream.set_read_timeout(Some(within)).expect("read timeout");
    let mut buf = [0u8; 4096];
    loop {
        match stream.read(&mut buf) {
            Ok(0) => return true,
            Ok(_) => continue,
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => return false,
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => return false,
            Err(_) => return true,
        }
    }
}

#[test]
fn an_idle_flood_under_a_low_open_file_limit_leaves_the_plc_served() {
    let dir = tempfile::tempdir().expect("tempdir");
    let service = start(&config(dir.path(), ""));
    let (modbus, http) = (service.modbus_addr(), service.http_addr());
    service.wait_log("piece 1:", Duration::from_secs(30));

    // Twice the open-file limit in idle connections to the page, renewed for the whole test.
    let rt = support::runtime(2);
    let stop = CancellationToken::new();
    let flood = rt.spawn(keep_flooding(http, 2 * NOFILE as usize, stop.clone()));
    std::thread::sleep(Duration::from_secs(1));
    let plc = rt.spawn(poll_as_a_plc(modbus, stop.clone()));
    // Two loops of the demo's three pieces (8.2 s), the daemon's descriptors counted each 0.5 s.
    let mut held_by_daemon = 0;
    for _ in 0..18 {
        std::thread::sleep(Duration::from_millis(500));
        held_by_daemon = held_by_daemon.max(open_descriptors(&service));
    }
    stop.cancel();
    let polled = rt.block_on(plc).expect("plc");
    let made = rt.block_on(flood).expect("flood");

    let log = service.log();
    service.signal("TERM");
    let (status, _) = service.wait(Duration::from_secs(30));
    assert!(status.success(), "{status:?}: {log}");
    assert!(
        made > 2 * NOFILE as usize,
        "the flood made only {made} connections"
    );
    assert_eq!(polled.failed_reads, 0, "{polled:?}: {log}");
    assert!(polled.reads > 100, "{polled:?}");
    assert!(polled.taken.len() >= 4, "verdicts went on: {polled:?}");
    assert!(
        held_by_daemon <= 16 + 64 + 128,
        "{held_by_daemon} descriptors open in the daemon during the flood"
    );
    let refused_lines = log
        .lines()
        .filter(|l| l.contains("refused connections over its caps"))
        .count();
    assert!(
        (1..=3).contains(&refused_lines),
        "{refused_lines} lines: {log}"
    );
    assert!(!log.contains("Modbus accept failed"), "{log}");
}

#[test]
fn slowloris_and_idle_connections_are_closed_and_a_flood_of_requests_gets_429() {
    let dir = tempfile::tempdir().expect("tempdir");
    let service = start(&config(dir.path(), "requests_per_s = 20\n"));
    let (modbus, http) = (service.modbus_addr(), service.http_addr());

    // Headers that never end, one line every 0.5 s: bytes keep coming, so only the deadline
    // for a request's headers (5 s) can close it.
    let mut slow = TcpStream::connect(http).expect("connect");
    let opened = Instant::now();
    slow.write_all(b"GET / HTTP/1.1\r\nHost: x\r\n")
        .expect("write");
    let mut closed_after = None;
    for i in 0..40 {
        std::thread::sleep(Duration::from_millis(500));
        if slow.write_all(format!("X-{i}: y\r\n").as_bytes()).is_err()
            || closed_within(&mut slow, Duration::from_millis(1))
        {
            closed_after = Some(opened.elapsed());
            break;
        }
    }
    let closed_after = closed_after.expect("the slowloris connection was never closed");
    assert!(closed_after < Duration::from_secs(10), "{closed_after:?}");

    // A keep-alive connection left idle after one answer: closed after idle_timeout_s (2 s).
    let mut idle = TcpStream::connect(http).expect("connect");
    idle.write_all(b"GET /api/status HTTP/1.1\r\nHost: x\r\n\r\n")
        .expect("write");
    let mut answer = [0u8; 12];
    idle.read_exact(&mut answer).expect("an answer");
    assert_eq!(&answer, b"HTTP/1.1 200");
    assert!(
        closed_within(&mut idle, Duration::from_secs(8)),
        "idle kept open"
    );

    // Four clients asking as fast as they can for 3 s at 20 requests/s for the whole page
    // (bursts of 40): most are told to come back, the PLC is served throughout.
    let rt = support::runtime(2);
    let stop = CancellationToken::new();
    let plc = rt.spawn(poll_as_a_plc(modbus, stop.clone()));
    let flooders: Vec<_> = (0..4)
        .map(|_| std::thread::spawn(move || request_flood(http, Duration::from_secs(3))))
        .collect();
    let (mut ok, mut too_many, mut other) = (0, 0, 0);
    for flooder in flooders {
        let (o, t, x) = flooder.join().expect("flooder");
        (ok, too_many, other) = (ok + o, too_many + t, other + x);
    }
    stop.cancel();
    let polled = rt.block_on(plc).expect("plc");
    let log = service.log();
    service.signal("TERM");
    let (status, _) = service.wait(Duration::from_secs(30));
    assert!(status.success(), "{status:?}: {log}");
    assert!(too_many > ok, "200: {ok}, 429: {too_many}, other: {other}");
    // 40 of burst and 20 a second for 3 s, with a second of slack for the clock.
    assert!(
        (20..=40 + 20 * 4).contains(&ok),
        "200: {ok}, 429: {too_many}"
    );
    assert_eq!(polled.failed_reads, 0, "{polled:?}");
}

/// Keep-alive GETs of /api/status on one connection for `for_how_long` (reconnecting when
/// the page closes it); the answers counted as (200, 429, anything else).
fn request_flood(http: SocketAddr, for_how_long: Duration) -> (usize, usize, usize) {
    let end = Instant::now() + for_how_long;
    let (mut ok, mut too_many, mut other) = (0, 0, 0);
    while Instant::now() < end {
        let Ok(mut stream) = TcpStream::connect(http) else {
            other += 1;
            std::thread::sleep(Duration::from_millis(10));
            continue;
        };
        let _ = stream.set_read_timeout(Some(Duration::from_secs(5)));
        let mut reader = std::io::BufReader::new(stream.try_clone().expect("clone"));
        while Instant::now() < end {
            if stream
                .write_all(b"GET /api/status HTTP/1.1\r\nHost: x\r\n\r\n")
                .is_err()
            {
                break;
            }
            match read_response(&mut reader) {
                Some(200) => ok += 1,
                Some(429) => too_many += 1,
                Some(_) => other += 1,
                None => break,
            }
        }
    }
    (ok, too_many, other)
}

/// One HTTP/1.1 response with a Content-Length body; its status.
fn read_response(reader: &mut impl std::io::BufRead) -> Option<u16> {
    let mut line = String::new();
    reader.read_line(&mut line).ok()?;
    let status: u16 = line.split_whitespace().nth(1)?.parse().ok()?;
    let mut length = 0usize;
    loop {
        line.clear();
        reader.read_line(&mut line).ok()?;
        let header = line.trim_end();
        if header.is_empty() {
            break;
        }
        if let Some((name, value)) = header.split_once(':')
            && name.eq_ignore_ascii_case("content-length")
        {
            length = value.trim().parse().ok()?;
        }
    }
    let mut body = vec![0u8; length];
    reader.read_exact(&mut body).ok()?;
    Some(status)
}
