//! A measured run of the daemon, `cargo bench --bench daemon`: replays of synthetic conveyor
//! recordings at their recorded pace, the figures read from the published pieces and from
//! `/proc`:
//!
//! - **completing frame to verdict in the registers**: from the acquisition of the frame after
//!   which the tracker lets a piece go (the frame that completes it) to its verdict shown in
//!   the registers: the daemon's own delay (measuring that frame, tracking, judging,
//!   publishing). Issue 16's "frame acquired → verdict registers".
//! - **frame acquired to measured**: every frame's acquisition to the end of its measuring.
//! - **IR 138**: what the PLC reads as `latency_ms`, from the frame the verdict rests on (a
//!   whole-in-view frame near the median length), so it includes the piece's ride through the
//!   view after that frame.
//! - **piece leaves the view to verdict**: from the last frame the piece was seen in; it
//!   includes the `lost_frames` frames the tracker waits to be sure the piece has gone.
//! - **CPU share**: CPU time (user + system, `/proc/self/task/*/stat`) of the worker thread
//!   (`measure`) and of the acquisition thread (here it decodes the recording's PNGs; a camera
//!   costs it less) over the wall time of the run, as a share of one core.
//! - **RSS**: `treadgauge run` replaying the same recording as its own process, `VmHWM` (peak)
//!   and the median `VmRSS` over the second half of its run (steady) from `/proc/PID/status`.
//!
//! At 640×480 and 30 fps (10 pieces): the latencies with nothing else on, Modbus requests per
//! second served on loopback to 16 concurrent clients; then the latencies with the status page
//! on (`[http]`) and polled (`/metrics` and `/` every 100 ms), and once more with everything
//! on: the store, evidence, the status page polled and the MQTT link to a Mosquitto the bench
//! starts on a free port (left out, with a note, where `mosquitto` is not installed). At
//! 1280×1024 (3 pieces): at 7 fps, the real sensor's rate in that mode, and with
//! `cargo bench --bench daemon -- --sxga-30fps` also at 30 fps, where a frame that waits
//! behind a slower one is dropped as with a camera (counted).

use std::net::SocketAddr;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use tokio_modbus::client::Reader;
use treadgauge::camera::Mode;
use treadgauge::config::DaemonConfig;
use treadgauge::daemon::{Daemon, RunOptions};
use treadgauge::synth::{self, SynthOptions};

fn percentile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

/// What a run has on beside the measuring.
#[derive(Clone, Copy)]
enum Extras {
    Nothing,
    /// The status page.
    Http,
    /// The store, evidence, the status page and, with a broker port, MQTT.
    Everything {
        mqtt_port: Option<u16>,
    },
}

/// A conveyor recording the bench replays, with one piece more than its runs measure.
#[derive(Clone, Copy)]
struct Belt {
    /// Directory name, and the label of its runs.
    name: &'static str,
    mode: Mode,
    fps: f64,
    pieces: u32,
}

const VGA_30: Belt = Belt {
    name: "640x480 30fps",
    mode: Mode::Vga,
    fps: 30.0,
    pieces: 10,
};
const SXGA_7: Belt = Belt {
    name: "1280x1024 7fps",
    mode: Mode::Sxga,
    fps: 7.0,
    pieces: 3,
};
const SXGA_30: Belt = Belt {
    name: "1280x1024 30fps",
    mode: Mode::Sxga,
    fps: 30.0,
    pieces: 3,
};

/// `belt`'s recording (made once), its recipe and a daemon configuration replaying it at the
/// recorded pace with `extras`.
fn setup(dir: &Path, belt: Belt, extras: Extras) -> DaemonConfig {
    let out = dir.join(belt.name.replace(' ', "-"));
    if out.join("session.toml").is_file() {
        return write_config(dir, &out, extras);
    }
    let started = Instant::now();
    let made = synth::generate(&SynthOptions {
        out: out.clone(),
        mode: belt.mode,
        conveyor: true,
        fps: belt.fps,
        speed_mm_s: 300.0,
        length_mm: 150.17,
        width_mm: 37.0,
        gap_mm: 250.0,
        // One more than measured: the replay goes on past the last verdict the run waits
        // for, so that it comes from a frame, not from the end of the recording, and the
        // worker is still there for its CPU time to be read.
        pieces: belt.pieces + 1,
        reject_every: 4,
        no_color: true,
        seed: 5,
        compression: treadgauge::recording::PngCompression::Fast,
        ..SynthOptions::default()
    })
    .expect("generate");
    println!(
        "recording {}: {} frames, {} pieces, made in {:.0} s",
        belt.name,
        made.frames,
        belt.pieces + 1,
        started.elapsed().as_secs_f64()
    );
    write_config(dir, &out, extras)
}

fn write_config(dir: &Path, out: &Path, extras: Extras) -> DaemonConfig {
    let recipe = dir.join("recipe.toml");
    std::fs::write(&recipe, "[length]\nnominal_mm = 150.17\n[width]\nnominal_mm = 37\n[thickness]\nnominal_mm = 25.98\n").expect("recipe");
    let http = "[http]\nbind = \"127.0.0.1:0\"\n";
    let (name, http) = match extras {
        Extras::Nothing => ("bench.toml", String::new()),
        Extras::Http => ("bench-http.toml", http.to_owned()),
        Extras::Everything { mqtt_port } => {
            let mqtt = mqtt_port.map_or(String::new(), |port| {
                format!("[mqtt]\nbroker = \"mqtt://127.0.0.1:{port}\"\nline = \"bench\"\nstation = \"one\"\n")
            });
            (
                "bench-all.toml",
                format!(
                    "{http}[store]\npath = \"bench.db\"\n[evidence]\ndir = \"evidence\"\nevery_nth_pass = 1\n{mqtt}"
                ),
            )
        }
    };
    let recording = out
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    let config = dir.join(format!("{recording}-{name}"));
    std::fs::write(
        &config,
        format!(
            "recipe = \"recipe.toml\"\n[replay]\nrecording = \"{}\"\npace = \"recorded\"\nloop = false\n\
             [measure.disparity]\nbaseline_mm = 75.0\nsubpixel_steps = 8\n[plc]\nbind = \"127.0.0.1:0\"\nfifo_depth = 64\n\
             [service]\ndrain_s = 0.5\n{http}",
            out.display()
        ),
    )
    .expect("config");
    DaemonConfig::load(&config).expect("config")
}

/// Throughput: 16 clients reading the 40-register result block as fast as they can.
async fn modbus_throughput(addr: SocketAddr) {
    let run_for = Duration::from_secs(3);
    let started = Instant::now();
    let clients: Vec<_> = (0..16)
        .map(|_| {
            tokio::spawn(async move {
                let mut ctx = tokio_modbus::client::tcp::connect(addr)
                    .await
                    .expect("connect");
                let mut n = 0u64;
                while started.elapsed() < run_for {
                    ctx.read_input_registers(100, 40)
                        .await
                        .expect("io")
                        .expect("read");
                    n += 1;
                }
                n
            })
        })
        .collect();
    let mut total = 0;
    for c in clients {
        total += c.await.expect("client");
    }
    let secs = started.elapsed().as_secs_f64();
    println!(
        "Modbus: 16 concurrent clients, {total} reads of IR 100-139 in {secs:.1} s = {:.0} requests/s",
        total as f64 / secs
    );
}

/// Polls `/metrics` and `/` every 100 ms until `stop` is set; returns the requests made.
fn poll_status_page(addr: SocketAddr, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<u64> {
    std::thread::spawn(move || {
        let agent = ureq::Agent::new_with_defaults();
        let mut served = 0;
        while !stop.load(Ordering::Relaxed) {
            for path in ["/metrics", "/"] {
                let mut answer = agent
                    .get(format!("http://{addr}{path}"))
                    .call()
                    .expect("GET");
                answer.body_mut().read_to_vec().expect("body");
                served += 1;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        served
    })
}

/// CPU seconds used so far by this process's threads named `name`: user and system time of
/// `/proc/self/task/*/stat`.
fn thread_cpu_s(name: &str) -> f64 {
    let ticks_per_s = rustix::param::clock_ticks_per_second() as f64;
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
        return 0.0;
    };
    let mut ticks = 0u64;
    for task in tasks.flatten() {
        let path = task.path();
        let comm = std::fs::read_to_string(path.join("comm")).unwrap_or_default();
        if comm.trim_end() != name {
            continue;
        }
        let stat = std::fs::read_to_string(path.join("stat")).unwrap_or_default();
        // After the name (in parentheses, spaces allowed) come the state (field 3) onwards:
        // utime and stime, fields 14 and 15, are the 12th and 13th.
        let fields: Vec<&str> = stat
            .rsplit_once(')')
            .map_or(Vec::new(), |(_, rest)| rest.split_whitespace().collect());
        ticks += fields
            .get(11..13)
            .map_or(0, |t| t.iter().filter_map(|v| v.parse::<u64>().ok()).sum());
    }
    ticks as f64 / ticks_per_s
}

/// The p50 and p99 of `values`, as "p50 A ms, p99 B ms" with `decimals`.
fn p50_p99(values: &mut [f64], decimals: usize) -> String {
    values.sort_by(f64::total_cmp);
    if values.is_empty() {
        return "none".into();
    }
    format!(
        "p50 {:.*} ms, p99 {:.*} ms",
        decimals,
        percentile(values, 0.5),
        decimals,
        percentile(values, 0.99)
    )
}

/// One replay of `pieces` pieces: the latencies of its pieces and frames and its threads' CPU
/// shares; with `[http]`, the page polled meanwhile.
async fn measured_run(loaded: &DaemonConfig, label: &str, pieces: usize) -> Daemon {
    let started = Instant::now();
    let cpu_before = ["measure", "acquisition"].map(thread_cpu_s);
    let daemon = Daemon::start(
        loaded,
        RunOptions {
            no_loop: true,
            ..Default::default()
        },
    )
    .await
    .expect("start");
    let stop = Arc::new(AtomicBool::new(false));
    let poller = daemon
        .http_addr()
        .map(|addr| poll_status_page(addr, stop.clone()));
    let mut results = daemon.subscribe();
    let mut latencies = Vec::new();
    let mut behind_last_frame = Vec::new();
    let mut behind_completing_frame = Vec::new();
    while latencies.len() < pieces {
        match tokio::time::timeout(Duration::from_secs(30), results.recv()).await {
            Ok(Ok(p)) => {
                latencies.push(f64::from(p.published.report.latency_ms));
                behind_last_frame.push(p.after_last_frame_ms);
                behind_completing_frame.extend(p.after_completing_frame_ms);
            }
            _ => break,
        }
    }
    let wall_s = started.elapsed().as_secs_f64();
    let cpu_after = ["measure", "acquisition"].map(thread_cpu_s);
    stop.store(true, Ordering::Relaxed);
    if let Some(poller) = poller {
        let served = tokio::task::spawn_blocking(move || poller.join().expect("poller"))
            .await
            .expect("join");
        println!("[{label}] status page: {served} requests served while measuring");
    }
    let dropped = daemon.line().with(|line| line.status(0).frames_dropped);
    println!(
        "[{label}] completing frame to verdict in the registers, {} pieces: {}",
        behind_completing_frame.len(),
        p50_p99(&mut behind_completing_frame, 1)
    );
    let mut frames: Vec<f64> = daemon
        .frame_latencies_us()
        .into_iter()
        .map(|us| f64::from(us) / 1e3)
        .collect();
    println!(
        "[{label}] frame acquired to measured, {} frames: {}; frames dropped {dropped}",
        frames.len(),
        p50_p99(&mut frames, 1)
    );
    println!(
        "[{label}] IR 138 (from the frame the verdict rests on), {} pieces: {}",
        latencies.len(),
        p50_p99(&mut latencies, 0)
    );
    println!(
        "[{label}] piece leaves the view to verdict in the registers: {} (tracker waits {} frames)",
        p50_p99(&mut behind_last_frame, 0),
        loaded.tracker.lost_frames
    );
    println!(
        "[{label}] CPU over {wall_s:.1} s: worker {:.1} % of a core, acquisition {:.1} %",
        (cpu_after[0] - cpu_before[0]) / wall_s * 100.0,
        (cpu_after[1] - cpu_before[1]) / wall_s * 100.0,
    );
    daemon
}

/// `treadgauge run` replaying `config` in its own process: its peak resident memory (`VmHWM`)
/// and the median `VmRSS` over the second half of the run, MiB, sampled every 50 ms.
fn daemon_rss(config: &Path) -> Option<(f64, f64)> {
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_treadgauge"))
        .args(["run", "--no-loop", "--config"])
        .arg(config)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .ok()?;
    let status = format!("/proc/{}/status", child.id());
    let (mut peak_kib, mut rss_kib) = (0.0, Vec::new());
    while child.try_wait().ok()?.is_none() {
        let text = std::fs::read_to_string(&status).unwrap_or_default();
        let kib = |key: &str| {
            text.lines()
                .find_map(|line| line.strip_prefix(key))
                .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        };
        if let (Some(peak), Some(rss)) = (kib("VmHWM:"), kib("VmRSS:")) {
            peak_kib = peak;
            rss_kib.push(rss);
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let mut steady = rss_kib.split_off(rss_kib.len() / 2);
    steady.sort_by(f64::total_cmp);
    let median = steady.get(steady.len() / 2)?;
    Some((peak_kib / 1024.0, median / 1024.0))
}

/// Prints [`daemon_rss`] of `config`.
fn print_rss(config: &DaemonConfig, label: &str) {
    match daemon_rss(&config.path) {
        Some((peak, steady)) => println!(
            "[{label}] RSS of `treadgauge run`: peak {peak:.0} MiB, steady {steady:.0} MiB"
        ),
        None => println!("[{label}] RSS of `treadgauge run`: not measured"),
    }
}

/// A Mosquitto on a free loopback port, if one is installed; killed on drop.
struct Broker(std::process::Child, u16);

impl Broker {
    fn start(dir: &Path) -> Option<Self> {
        let exe = ["/usr/sbin/mosquitto", "/usr/bin/mosquitto"]
            .into_iter()
            .map(Path::new)
            .find(|p| p.is_file())?;
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .ok()?
            .port();
        let conf = dir.join("mosquitto.conf");
        std::fs::write(
            &conf,
            format!("listener {port} 127.0.0.1\nallow_anonymous true\n"),
        )
        .ok()?;
        let child = std::process::Command::new(exe)
            .arg("-c")
            .arg(&conf)
            .stderr(std::process::Stdio::null())
            .spawn()
            .ok()?;
        std::thread::sleep(Duration::from_millis(300));
        Some(Self(child, port))
    }
}

impl Drop for Broker {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn main() {
    let dir = tempfile::tempdir().expect("tempdir");
    let plain = setup(dir.path(), VGA_30, Extras::Nothing);
    let with_http = setup(dir.path(), VGA_30, Extras::Http);
    let broker = Broker::start(dir.path());
    if broker.is_none() {
        println!("mosquitto not installed: the run with everything on has no MQTT link");
    }
    let everything = setup(
        dir.path(),
        VGA_30,
        Extras::Everything {
            mqtt_port: broker.as_ref().map(|b| b.1),
        },
    );
    // 1280×1024 at 30 fps on request only: its recording takes longer to make than the rest
    // of the bench, and one core does not measure that mode at 30 fps.
    let belts: &[Belt] = if std::env::args().any(|a| a == "--sxga-30fps") {
        &[SXGA_7, SXGA_30]
    } else {
        &[SXGA_7]
    };
    let sxga: Vec<_> = belts
        .iter()
        .map(|&belt| (belt, setup(dir.path(), belt, Extras::Nothing)))
        .collect();
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("runtime");
    let vga_pieces = VGA_30.pieces as usize;
    runtime.block_on(async {
        let daemon = measured_run(&plain, "640x480 30fps", vga_pieces).await;
        modbus_throughput(daemon.modbus_addr()).await;
        daemon.shutdown().await;
        let daemon = measured_run(&with_http, "640x480 30fps, http polled", vga_pieces).await;
        daemon.shutdown().await;
        let label = "640x480 30fps, store+evidence+mqtt+http";
        let daemon = measured_run(&everything, label, vga_pieces).await;
        if let Some(link) = daemon.mqtt() {
            println!(
                "[{label}] mqtt: connected {}, backlog {}",
                link.connected(),
                link.backlog()
            );
        }
        daemon.shutdown().await;
        for (belt, config) in &sxga {
            let daemon = measured_run(config, belt.name, belt.pieces as usize).await;
            daemon.shutdown().await;
        }
    });
    drop(broker);
    print_rss(&plain, VGA_30.name);
    for (belt, config) in &sxga {
        print_rss(config, belt.name);
    }
}
