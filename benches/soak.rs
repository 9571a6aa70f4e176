//! A soak of the daemon: a 30 fps conveyor recording replayed on a loop at its recorded pace,
//! 16 Modbus clients polling the diagnostics and the result block, and one PLC acknowledging
//! every result in buffered mode, for `TREADGAUGE_SOAK_S` seconds (default 60). Reports the
//! verdicts the PLC took against those expected from the recording, lost and duplicate seqs
//! (both must be 0), RSS and open file descriptors at start and end (of this process, which
//! holds the daemon and the clients), and the PLC-read latency (IR 138) percentiles per minute.
//! `TREADGAUGE_SOAK_S=3600 cargo bench --bench soak`.

use std::net::SocketAddr;
use std::path::Path;
use std::time::{Duration, Instant};

use tokio_modbus::client::{Reader, Writer};
use tokio_util::sync::CancellationToken;
use treadgauge::config::DaemonConfig;
use treadgauge::daemon::{Daemon, RunOptions};
use treadgauge::plc::map::status;
use treadgauge::synth::{self, SynthOptions};

/// Pieces in one pass of the recording.
const PIECES_PER_PASS: u32 = 10;
/// The polling clients beside the PLC.
const POLLERS: usize = 16;

/// A 30 fps conveyor recording, its recipe and a configuration replaying it on a loop.
fn setup(dir: &Path) -> (DaemonConfig, f64) {
    let out = dir.join("belt30");
    let made = synth::generate(&SynthOptions {
        out: out.clone(),
        conveyor: true,
        fps: 30.0,
        speed_mm_s: 300.0,
        length_mm: 150.17,
        width_mm: 37.0,
        gap_mm: 250.0,
        pieces: PIECES_PER_PASS,
        reject_every: 4,
        no_color: true,
        seed: 5,
        compression: treadgauge::recording::PngCompression::Fast,
        ..SynthOptions::default()
    })
    .expect("generate");
    // A loop adds 0.1 s between passes (the replay's offset).
    let pass_s = made.frames as f64 / 30.0 + 0.1;
    let recipe = dir.join("recipe.toml");
    std::fs::write(&recipe, "[length]\nnominal_mm = 150.17\n[width]\nnominal_mm = 37\n[thickness]\nnominal_mm = 25.98\n").expect("recipe");
    let config = dir.join("soak.toml");
    std::fs::write(
        &config,
        format!(
            "recipe = \"recipe.toml\"\n[replay]\nrecording = \"{}\"\npace = \"recorded\"\nloop = true\n\
             [measure.disparity]\nbaseline_mm = 75.0\nsubpixel_steps = 8\n[plc]\nbind = \"127.0.0.1:0\"\nfifo_depth = 64\n\
             max_connections = 32\n[service]\ndrain_s = 5.0\n[store]\npath = \"soak.db\"\n",
            out.display()
        ),
    )
    .expect("config");
    println!(
        "recording: {} frames at 30 fps, {PIECES_PER_PASS} pieces, {pass_s:.2} s a pass",
        made.frames
    );
    (DaemonConfig::load(&config).expect("config"), pass_s)
}

/// This process's resident memory, kB, and open file descriptors.
fn rss_and_fds() -> (u64, usize) {
    let rss = std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|v| v.parse().ok())
        })
        .unwrap_or(0);
    let fds = std::fs::read_dir("/proc/self/fd").map_or(0, |d| d.count());
    (rss, fds)
}

/// A client polling diagnostics and the result block until `stop`; returns its reads.
async fn poller(addr: SocketAddr, stop: CancellationToken) -> u64 {
    let mut ctx = tokio_modbus::client::tcp::connect(addr)
        .await
        .expect("connect");
    let mut reads = 0;
    while !stop.is_cancelled() {
        let Ok(Ok(_)) = ctx.read_input_registers(0, 40).await else {
            break;
        };
        let Ok(Ok(_)) = ctx.read_input_registers(100, 40).await else {
            break;
        };
        reads += 2;
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    reads
}

/// The acknowledging PLC: every result once, with when it was taken and its IR 138 latency.
async fn plc(addr: SocketAddr, stop: CancellationToken) -> Vec<(Instant, u16, u16)> {
    let mut ctx = tokio_modbus::client::tcp::connect(addr)
        .await
        .expect("connect");
    let mut taken: Vec<(Instant, u16, u16)> = Vec::new();
    let mut heartbeat = 0u16;
    while !stop.is_cancelled() {
        let Ok(Ok(block)) = ctx.read_input_registers(100, 40).await else {
            break;
        };
        heartbeat = heartbeat.wrapping_add(1);
        let _ = ctx.write_single_register(1, heartbeat).await;
        let (st, seq, latency, tail) = (block[1], block[4], block[38], block[39]);
        if st & status::RESULT_AVAILABLE != 0
            && seq == tail
            && taken.last().is_none_or(|t| t.1 != seq)
        {
            taken.push((Instant::now(), seq, latency));
            let _ = ctx.write_single_register(0, seq).await;
        } else {
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
    }
    taken
}

/// Lost and duplicate seqs in what the PLC took (seqs run 1…65535, skipping 0).
fn lost_and_duplicates(taken: &[(Instant, u16, u16)]) -> (u64, u64) {
    let (mut lost, mut duplicates) = (0u64, 0u64);
    let mut expected = 1u16;
    for &(_, seq, _) in taken {
        if seq == expected {
        } else if seq < expected && expected - seq < 1000 {
            duplicates += 1;
            continue;
        } else {
            lost += u64::from(seq.wrapping_sub(expected));
        }
        expected = if seq == u16::MAX { 1 } else { seq + 1 };
    }
    (lost, duplicates)
}

fn percentile(sorted: &[u16], q: f64) -> u16 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

fn main() {
    let soak_s: u64 = std::env::var("TREADGAUGE_SOAK_S")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(60);
    let dir = tempfile::tempdir().expect("tempdir");
    let (loaded, pass_s) = setup(dir.path());
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("runtime");
    runtime.block_on(async {
        let daemon = Daemon::start(&loaded, RunOptions::default())
            .await
            .expect("start");
        let addr = daemon.modbus_addr();
        let stop = CancellationToken::new();
        let started = Instant::now();
        let (rss0, fds0) = rss_and_fds();
        let plc = tokio::spawn(plc(addr, stop.clone()));
        let pollers: Vec<_> = (0..POLLERS)
            .map(|_| tokio::spawn(poller(addr, stop.clone())))
            .collect();
        tokio::time::sleep(Duration::from_secs(soak_s)).await;
        let (rss1, fds1) = rss_and_fds();
        let elapsed = started.elapsed().as_secs_f64();
        // Stop the daemon first: its drain lets the PLC take the last results.
        let stopping = tokio::spawn(daemon.stop());
        let outcome = stopping.await.expect("stop");
        stop.cancel();
        let taken = plc.await.expect("plc");
        let mut reads = 0;
        for p in pollers {
            reads += p.await.expect("poller");
        }
        report(&taken, outcome.pieces, elapsed, pass_s, reads);
        println!(
            "RSS {rss0} kB → {rss1} kB, open fds {fds0} → {fds1} (this process: daemon and clients)"
        );
    });
}

fn report(taken: &[(Instant, u16, u16)], published: u64, elapsed: f64, pass_s: f64, reads: u64) {
    let expected = (elapsed / pass_s).floor() as u64 * u64::from(PIECES_PER_PASS);
    let (lost, duplicates) = lost_and_duplicates(taken);
    println!(
        "{elapsed:.0} s: PLC took {} verdicts, daemon published {published}, expected ≥ {expected} \
         (whole passes); lost seqs {lost}, duplicate seqs {duplicates}; {reads} poller reads",
        taken.len()
    );
    let Some(first) = taken.first().map(|t| t.0) else {
        return;
    };
    let mut minute = 0;
    loop {
        let mut lat: Vec<u16> = taken
            .iter()
            .filter(|t| t.0.duration_since(first).as_secs() / 60 == minute)
            .map(|t| t.2)
            .collect();
        if lat.is_empty() {
            break;
        }
        lat.sort_unstable();
        println!(
            "minute {minute}: {} verdicts, latency (IR 138) p50 {} ms, p99 {} ms, max {} ms",
            lat.len(),
            percentile(&lat, 0.5),
            percentile(&lat, 0.99),
            lat[lat.len() - 1]
        );
        minute += 1;
    }
}
