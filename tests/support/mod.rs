//! Set-up shared by the integration tests: synthetic scenes and recordings built from the plain
//! [`SynthOptions`] (not from command-line strings), configuration and recipe files, and the
//! daemon started over a replay and run until it has measured a recording.
//!
//! Each test file includes this with `mod support;` and uses a part of it.
#![allow(dead_code)]

pub mod service;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use treadgauge::config::DaemonConfig;
use treadgauge::daemon::{Daemon, RunOptions};
use treadgauge::frame::DepthFrame;
use treadgauge::recording::{PngCompression, Recording};
use treadgauge::synth::{self, SynthOptions, SynthSummary};

/// Where a master block is put to teach a master, as a line engineer would: (yaw from the
/// belt's direction in degrees, along and across the belt in mm), yaws across ±30° and
/// positions across the view.
pub const MASTER_TEACHING_POSES: [(f64, f64, f64); 8] = [
    (-30.0, -60.0, -30.0),
    (-20.0, 40.0, 25.0),
    (-10.0, -20.0, 35.0),
    (0.0, 0.0, 0.0),
    (5.0, 60.0, -25.0),
    (15.0, -50.0, 10.0),
    (22.0, 20.0, -35.0),
    (30.0, 50.0, 30.0),
];

/// The aliquot most tests measure: 150.17 × 37 mm (25.98 mm thick, synth's default).
pub fn aliquot() -> SynthOptions {
    SynthOptions {
        length_mm: 150.17,
        width_mm: 37.0,
        ..SynthOptions::default()
    }
}

/// A recording read only for its depth: no colour images, fast PNG compression.
pub fn depth_only(options: SynthOptions) -> SynthOptions {
    SynthOptions {
        no_color: true,
        compression: PngCompression::Fast,
        ..options
    }
}

/// Renders frame 0 of the static scene `options` describes, without writing anything.
pub fn render_first_frame(options: &SynthOptions) -> DepthFrame {
    let (layout, debris) = options.layout().expect("layout");
    let (_, _, depth) = synth::render_frame(options, &layout, &debris, 0).expect("render");
    depth
}

/// Writes the recording `options` describes to `dir/name`; returns its directory and what
/// synth reported.
pub fn write_recording(dir: &Path, name: &str, options: SynthOptions) -> (PathBuf, SynthSummary) {
    let out = dir.join(name);
    let summary = synth::generate(&SynthOptions {
        out: out.clone(),
        ..options
    })
    .expect("generate");
    (out, summary)
}

/// The true pieces a conveyor recording lists in its manifest (`[[extra.pieces]]`).
pub fn true_pieces(recording: &Path) -> Vec<toml::Table> {
    let rec = Recording::open(recording).expect("open");
    rec.manifest().extra["pieces"]
        .as_array()
        .expect("pieces")
        .iter()
        .map(|p| p.as_table().expect("table").clone())
        .collect()
}

/// Writes `text` to `dir/name` and returns the path.
pub fn write_file(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    path
}

/// Loads `config` and starts the daemon on it.
pub async fn start_daemon(config: &Path, options: RunOptions) -> Daemon {
    let loaded = DaemonConfig::load(config).expect("config");
    Daemon::start(&loaded, options).await.expect("start")
}

/// Waits until the daemon has measured `frames` frames or `timeout` has passed.
pub async fn wait_for_frames(daemon: &Daemon, frames: u64, timeout: Duration) {
    let deadline = Instant::now() + timeout;
    while daemon.frames_measured() < frames && Instant::now() < deadline {
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// Run options that replay the recording once and stop at its end.
pub fn replay_once() -> RunOptions {
    RunOptions {
        no_loop: true,
        ..RunOptions::default()
    }
}

/// A multi-threaded runtime with `workers` threads, whose spawned tasks run while the test
/// thread waits on a process.
pub fn runtime(workers: usize) -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(workers)
        .enable_all()
        .build()
        .expect("runtime")
}
