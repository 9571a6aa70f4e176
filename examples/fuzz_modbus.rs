//! Sends any number of random, mutated and valid Modbus TCP request frames to a server and
//! reports what happened: frames sent, answers, hangs, panics, memory and log growth.
//!
//! Against a running daemon (its log on stderr redirected to a file):
//!
//! ```text
//! target/release/treadgauge run --config config/demo.toml 2> /tmp/daemon.log &
//! cargo run --release --example fuzz_modbus -- --addr 127.0.0.1:5020 --pid $! \
//!     --log /tmp/daemon.log --frames 1000000
//! ```
//!
//! Without `--addr` it starts the server in this process on a loopback port and counts panics
//! with a panic hook. Each connection gets up to `--batch` frames back to back (a frame whose
//! header no longer frames it ends the batch, so every frame is seen), then a half-close; the
//! server must answer what it can and close within `--timeout-ms`, or the connection counts as a
//! hang. The exit status is non-zero on any panic or hang.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use clap::Parser;
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};

use treadgauge::line::{Line, SharedLine};
use treadgauge::plc::map::{MapSettings, WordOrder};
use treadgauge::plc::server::{ServerSettings, serve};
use treadgauge::verdict::Recipe;

/// Modbus TCP frame fuzzer.
#[derive(Parser, Debug)]
struct Options {
    /// Server to fuzz; without it one is started in this process.
    #[arg(long)]
    addr: Option<SocketAddr>,
    /// Frames to send in all.
    #[arg(long, default_value_t = 100_000)]
    frames: u64,
    /// Frames per connection.
    #[arg(long, default_value_t = 16)]
    batch: u64,
    /// Connections at once.
    #[arg(long, default_value_t = 4)]
    connections: usize,
    /// Seed of the frame generator (one seed, one sequence of frames per connection slot).
    #[arg(long, default_value_t = 13)]
    seed: u64,
    /// How long a connection may take to answer and close after its half-close.
    #[arg(long, default_value_t = 5000)]
    timeout_ms: u64,
    /// Process whose memory to report (default: this one).
    #[arg(long)]
    pid: Option<u32>,
    /// The server's log, scanned for panic messages and measured.
    #[arg(long)]
    log: Option<PathBuf>,
}

/// What the run counted.
#[derive(Default)]
struct Tally {
    frames: AtomicU64,
    connections: AtomicU64,
    answers: AtomicU64,
    exceptions: AtomicU64,
    hangs: AtomicU64,
    connect_failures: AtomicU64,
    bad_answers: AtomicU64,
}

fn mbap(tid: u16, unit: u8, pdu: &[u8]) -> Vec<u8> {
    let mut frame = tid.to_be_bytes().to_vec();
    frame.extend_from_slice(&[0, 0]);
    frame.extend_from_slice(&((pdu.len() + 1) as u16).to_be_bytes());
    frame.push(unit);
    frame.extend_from_slice(pdu);
    frame
}

/// A well-formed request, of a function the map serves or not (FC15 with any quantity
/// included: the frame tokio-modbus 0.17 panicked on).
fn valid_frame(rng: &mut ChaCha8Rng) -> Vec<u8> {
    let address: u16 = match rng.random_range(0..4) {
        0 => rng.random_range(0..40),
        1 => rng.random_range(100..140),
        2 => rng.random_range(990..1140),
        _ => rng.random(),
    };
    let mut pdu = Vec::new();
    match rng.random_range(0..6) {
        0 | 1 => {
            pdu.push(if rng.random() { 3 } else { 4 });
            pdu.extend_from_slice(&address.to_be_bytes());
            pdu.extend_from_slice(&rng.random_range(1u16..=125).to_be_bytes());
        }
        2 => {
            pdu.push(6);
            pdu.extend_from_slice(&address.to_be_bytes());
            pdu.extend_from_slice(&rng.random::<u16>().to_be_bytes());
        }
        3 => {
            let count = rng.random_range(1u16..=123);
            pdu.push(0x10);
            pdu.extend_from_slice(&address.to_be_bytes());
            pdu.extend_from_slice(&count.to_be_bytes());
            pdu.push((2 * count) as u8);
            (0..2 * count).for_each(|_| pdu.push(rng.random()));
        }
        4 => {
            let count = rng.random_range(1u16..=121);
            pdu.push(0x17);
            pdu.extend_from_slice(&address.to_be_bytes());
            pdu.extend_from_slice(&rng.random_range(1u16..=125).to_be_bytes());
            pdu.extend_from_slice(&rng.random::<u16>().to_be_bytes());
            pdu.extend_from_slice(&count.to_be_bytes());
            pdu.push((2 * count) as u8);
            (0..2 * count).for_each(|_| pdu.push(rng.random()));
        }
        _ => {
            let bytes = rng.random_range(0..8usize);
            pdu.push(0x0F);
            pdu.extend_from_slice(&address.to_be_bytes());
            pdu.extend_from_slice(&rng.random::<u16>().to_be_bytes());
            pdu.push(bytes as u8);
            (0..bytes).for_each(|_| pdu.push(rng.random()));
        }
    }
    mbap(rng.random(), rng.random_range(0..3), &pdu)
}

/// One frame: valid (40 %), a valid one mutated (bytes set, cut, appended; 55 %), or random
/// bytes (5 %); and whether its MBAP header still frames it truly (if not, the bytes after it
/// would be read as its continuation, so it ends its connection's batch).
fn frame(rng: &mut ChaCha8Rng) -> (Vec<u8>, bool) {
    match rng.random_range(0..20) {
        0..=7 => (valid_frame(rng), true),
        8..=18 => {
            let mut frame = valid_frame(rng);
            for _ in 0..rng.random_range(1..4) {
                match rng.random_range(0..3) {
                    0 => {
                        let at = rng.random_range(0..frame.len());
                        frame[at] = rng.random();
                    }
                    1 => frame.truncate(rng.random_range(0..frame.len())),
                    _ => (0..rng.random_range(1..20)).for_each(|_| frame.push(rng.random())),
                }
                if frame.is_empty() {
                    break;
                }
            }
            // Most mutated frames keep a true MBAP header, so that their PDU is what gets
            // checked rather than their framing (a broken framing ends the connection).
            let framed = frame.len() >= 8 && frame.len() <= 260 && rng.random_range(0..4) > 0;
            if framed {
                frame[2..4].copy_from_slice(&[0, 0]);
                let length = (frame.len() - 6) as u16;
                frame[4..6].copy_from_slice(&length.to_be_bytes());
            }
            (frame, framed)
        }
        _ => (
            (0..rng.random_range(0..300))
                .map(|_| rng.random())
                .collect(),
            false,
        ),
    }
}

/// Counts the answers in `bytes`; false when they are not whole Modbus TCP frames.
fn tally_answers(bytes: &[u8], tally: &Tally) -> bool {
    let mut rest = bytes;
    while !rest.is_empty() {
        if rest.len() < 9 || rest[2..4] != [0, 0] {
            return false;
        }
        let len = 6 + usize::from(u16::from_be_bytes([rest[4], rest[5]]));
        if rest.len() < len {
            return false;
        }
        tally.answers.fetch_add(1, Ordering::Relaxed);
        if rest[7] >= 0x80 {
            tally.exceptions.fetch_add(1, Ordering::Relaxed);
        }
        rest = &rest[len..];
    }
    true
}

/// One connection slot: connections of up to `batch` frames until `options.frames` are sent.
async fn worker(slot: usize, addr: SocketAddr, options: Arc<Options>, tally: Arc<Tally>) {
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed.wrapping_add(slot as u64));
    let timeout = Duration::from_millis(options.timeout_ms);
    loop {
        let taken = tally.frames.fetch_add(options.batch, Ordering::Relaxed);
        if taken >= options.frames {
            tally.frames.fetch_sub(options.batch, Ordering::Relaxed);
            return;
        }
        let count = options.batch.min(options.frames - taken);
        tally
            .frames
            .fetch_sub(options.batch - count, Ordering::Relaxed);
        let mut input = Vec::new();
        let mut sent = 0;
        while sent < count {
            let (bytes, framed) = frame(&mut rng);
            input.extend_from_slice(&bytes);
            sent += 1;
            if !framed {
                break;
            }
        }
        tally.frames.fetch_sub(count - sent, Ordering::Relaxed);
        let Ok(mut stream) = TcpStream::connect(addr).await else {
            tally.connect_failures.fetch_add(1, Ordering::Relaxed);
            tokio::time::sleep(Duration::from_millis(10)).await;
            continue;
        };
        tally.connections.fetch_add(1, Ordering::Relaxed);
        // The server may close early (broken framing): a failed write is part of the game.
        let _ = stream.write_all(&input).await;
        let _ = stream.shutdown().await;
        let mut answers = Vec::new();
        match tokio::time::timeout(timeout, stream.read_to_end(&mut answers)).await {
            Err(_) => {
                tally.hangs.fetch_add(1, Ordering::Relaxed);
            }
            Ok(_) => {
                if !tally_answers(&answers, &tally) {
                    tally.bad_answers.fetch_add(1, Ordering::Relaxed);
                }
            }
        }
    }
}

/// Resident memory of `pid` (or this process), kB.
fn rss_kb(pid: Option<u32>) -> Option<u64> {
    let path = pid.map_or("/proc/self/status".to_string(), |p| {
        format!("/proc/{p}/status")
    });
    let status = std::fs::read_to_string(path).ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// Panic messages in the log and its size in bytes.
fn scan_log(log: &std::path::Path) -> (usize, u64) {
    let text = std::fs::read(log).unwrap_or_default();
    let text = String::from_utf8_lossy(&text);
    (text.matches("panicked").count(), text.len() as u64)
}

/// Starts a server in this process with a panic hook that counts; returns its address.
async fn in_process_server(panics: Arc<AtomicUsize>) -> SocketAddr {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        panics.fetch_add(1, Ordering::SeqCst);
        default(info);
    }));
    let settings = MapSettings {
        fifo_depth: 32,
        holding_read_only: false,
        plc_heartbeat_timeout_ms: 2000,
        word_order: WordOrder::Abcd,
        buffered: true,
        replay: true,
        version: [0, 1, 0],
    };
    let line = Line::new(settings.line(), Some(Recipe::nominal(150.0, 37.0, 26.0)), 0);
    let shared = SharedLine {
        line: Arc::new(Mutex::new(line)),
        epoch: Instant::now(),
        journal: None,
    };
    let listener = TcpListener::bind("127.0.0.1:0")
        .await
        .unwrap_or_else(|e| exit(&format!("cannot bind a loopback port: {e}")));
    let addr = listener
        .local_addr()
        .unwrap_or_else(|e| exit(&format!("no local address: {e}")));
    let server = ServerSettings {
        unit_ids: Vec::new(),
        max_connections: 64,
        idle_timeout: Duration::from_secs(60),
        word_order: settings.word_order,
    };
    tokio::spawn(serve(listener, shared, server, std::future::pending()));
    addr
}

fn exit(message: &str) -> ! {
    eprintln!("fuzz_modbus: {message}");
    std::process::exit(2)
}

#[tokio::main]
async fn main() {
    let options = Arc::new(Options::parse());
    if options.batch == 0 || options.connections == 0 {
        exit("--batch and --connections must be at least 1");
    }
    let panics = Arc::new(AtomicUsize::new(0));
    let addr = match options.addr {
        Some(addr) => addr,
        None => in_process_server(panics.clone()).await,
    };
    let pid = options.pid.filter(|_| options.addr.is_some());
    let log_before = options.log.as_deref().map(scan_log);
    let rss_before = rss_kb(pid);
    let tally = Arc::new(Tally::default());
    let started = Instant::now();
    let workers: Vec<_> = (0..options.connections)
        .map(|slot| tokio::spawn(worker(slot, addr, options.clone(), tally.clone())))
        .collect();
    for handle in workers {
        if handle.await.is_err() {
            panics.fetch_add(1, Ordering::SeqCst);
        }
    }
    let elapsed = started.elapsed().as_secs_f64();
    let rss_after = rss_kb(pid);
    let log_after = options.log.as_deref().map(scan_log);
    let load = |c: &AtomicU64| c.load(Ordering::Relaxed);
    let frames = load(&tally.frames);
    let log_panics = log_after.map_or(0, |(p, _)| p);
    let panics = panics.load(Ordering::SeqCst) + log_panics;
    println!("target            {addr}");
    println!("frames sent       {frames}");
    println!("connections       {}", load(&tally.connections));
    println!(
        "answers           {} ({} exceptions)",
        load(&tally.answers),
        load(&tally.exceptions)
    );
    println!("malformed answers {}", load(&tally.bad_answers));
    println!("connect failures  {}", load(&tally.connect_failures));
    println!("hangs             {}", load(&tally.hangs));
    println!("panics            {panics}");
    println!(
        "time              {elapsed:.1} s ({:.0} frames/s)",
        frames as f64 / elapsed
    );
    let kb = |v: Option<u64>| v.map_or("?".to_string(), |v| format!("{v} kB"));
    println!(
        "RSS               {} before, {} after",
        kb(rss_before),
        kb(rss_after)
    );
    if let (Some((_, before)), Some((_, after))) = (log_before, log_after) {
        println!("log               {before} bytes before, {after} after");
    }
    if panics > 0 || load(&tally.hangs) > 0 || load(&tally.bad_answers) > 0 {
        std::process::exit(1);
    }
}
