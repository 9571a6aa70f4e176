//! A measured run of the daemon: frame-to-verdict latency in the registers at 30 fps replay
//! (IR 138, p50/p99 over the pieces), and Modbus requests per second served on loopback to 16
//! concurrent clients; then the latency again with the status page on (`[http]`) and polled
//! (`/metrics` and `/` every 100 ms), to show what serving it costs the worker; and once more
//! with everything on: the store, evidence, the status page polled and the MQTT link to a
//! Mosquitto the bench starts on a free port (left out, with a note, where `mosquitto` is not
//! installed). `cargo bench --bench daemon`.

use std::net::SocketAddr;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use tokio_modbus::client::Reader;
use treadgauge::config::{LoadedConfig, load_daemon_config};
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

/// A 30 fps conveyor recording of 10 pieces, its recipe and a daemon configuration replaying
/// it at the recorded pace with `extras`.
fn setup(dir: &Path, extras: Extras) -> LoadedConfig {
    let out = dir.join("belt30");
    if out.join("session.toml").is_file() {
        return write_config(dir, &out, extras);
    }
    let made = synth::generate(&SynthOptions {
        out: out.clone(),
        conveyor: true,
        fps: 30.0,
        speed_mm_s: 300.0,
        length_mm: 150.17,
        width_mm: 37.0,
        gap_mm: 250.0,
        pieces: 10,
        reject_every: 4,
        no_color: true,
        seed: 5,
        compression: treadgauge::recording::PngCompression::Fast,
        ..SynthOptions::default()
    })
    .expect("generate");
    println!("recording: {} frames at 30 fps, 10 pieces", made.frames);
    write_config(dir, &out, extras)
}

fn write_config(dir: &Path, out: &Path, extras: Extras) -> LoadedConfig {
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
    let config = dir.join(name);
    std::fs::write(
        &config,
        format!(
            "recipe = \"recipe.toml\"\n[replay]\nrecording = \"{}\"\npace = \"recorded\"\nloop = false\n\
             [measure.disparity]\nbaseline_mm = 75.0\nsubpixel_steps = 8\n[plc]\nbind = \"127.0.0.1:0\"\nfifo_depth = 64\n{http}",
            out.display()
        ),
    )
    .expect("config");
    load_daemon_config(&config).expect("config")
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

/// One replay: the latencies of its pieces and frames; with `[http]`, the page polled meanwhile.
async fn measured_run(loaded: &LoadedConfig, label: &str) -> Daemon {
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
    while latencies.len() < 10 {
        match tokio::time::timeout(Duration::from_secs(30), results.recv()).await {
            Ok(Ok(p)) => {
                latencies.push(f64::from(p.published.report.latency_ms));
                behind_last_frame.push(p.after_last_frame_ms);
            }
            _ => break,
        }
    }
    stop.store(true, Ordering::Relaxed);
    if let Some(poller) = poller {
        let served = tokio::task::spawn_blocking(move || poller.join().expect("poller"))
            .await
            .expect("join");
        println!("[{label}] status page: {served} requests served while measuring");
    }
    latencies.sort_by(f64::total_cmp);
    let dropped = daemon.map().with(|m| m.input_registers(0)[17]);
    println!(
        "[{label}] frame to verdict in the registers (IR 138, from the frame the verdict rests on), {} pieces: p50 {:.0} ms, p99 {:.0} ms; frames dropped {dropped}",
        latencies.len(),
        percentile(&latencies, 0.5),
        percentile(&latencies, 0.99)
    );
    behind_last_frame.sort_by(f64::total_cmp);
    println!(
        "[{label}] piece leaves the view to verdict in the registers: p50 {:.0} ms, p99 {:.0} ms (tracker waits {} frames)",
        percentile(&behind_last_frame, 0.5),
        percentile(&behind_last_frame, 0.99),
        loaded.config.tracker.lost_frames
    );
    let mut frames: Vec<f64> = daemon
        .frame_latencies_us()
        .into_iter()
        .map(|us| f64::from(us) / 1e3)
        .collect();
    frames.sort_by(f64::total_cmp);
    println!(
        "[{label}] frame acquired to measured, {} frames: p50 {:.1} ms, p99 {:.1} ms",
        frames.len(),
        percentile(&frames, 0.5),
        percentile(&frames, 0.99)
    );
    daemon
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
    let plain = setup(dir.path(), Extras::Nothing);
    let with_http = setup(dir.path(), Extras::Http);
    let broker = Broker::start(dir.path());
    if broker.is_none() {
        println!("mosquitto not installed: the run with everything on has no MQTT link");
    }
    let everything = setup(
        dir.path(),
        Extras::Everything {
            mqtt_port: broker.as_ref().map(|b| b.1),
        },
    );
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("runtime");
    runtime.block_on(async {
        let daemon = measured_run(&plain, "no http").await;
        modbus_throughput(daemon.modbus_addr()).await;
        daemon.shutdown().await;
        let daemon = measured_run(&with_http, "http polled").await;
        daemon.shutdown().await;
        let daemon = measured_run(&everything, "store+evidence+mqtt+http").await;
        if let Some(link) = daemon.mqtt() {
            println!(
                "[store+evidence+mqtt+http] mqtt: connected {}, backlog {}",
                link.connected(),
                link.backlog()
            );
        }
        daemon.shutdown().await;
    });
    drop(broker);
}
