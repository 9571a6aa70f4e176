//! The pipeline timed as the line runs it, `cargo bench --bench line`: never the same frame
//! twice in a row. Issue 32, item 1.
//!
//! Each case (slab 200 × 150 × 26 mm and aliquot 150.17 × 37.00 × 25.98 mm, the rule-based and
//! the speckle sensor, 640×480 at 30 fps and 1280×1024 at 7 fps) is a conveyor recording written
//! once up front by `synth` into a temp dir (16-bit PNGs, seeded): the belt carries the pieces
//! through the view 600 mm apart, each with its own random turn and offset, so every frame is another pose.
//! The frames with one piece in view, whole (the truth columns), are the rotating set. Three
//! figures per case, per stage from the pipeline's own stopwatch ([`StageTimes`]), median and
//! p90 with counts:
//!
//! - **hot**: each frame of the set measured [`HOT_REPEATS`] times in a row, the first of each
//!   run left out (what `benches/measure.rs` times: one frame repeated, all of it in cache);
//! - **line**: the set in recorded order for [`LINE_ROUNDS`] rounds, each frame first decoded
//!   from its PNG through the replay's own path ([`Recording::load`]) into fresh buffers, then
//!   measured once; the decode is timed apart and left out of the stage figures;
//! - **daemon**: the same recording replayed by the daemon at its recorded pace (the line's
//!   real path: acquisition thread decoding, channel, worker thread), its own
//!   frame-acquired-to-measured latency ([`Daemon::frame_latencies_us`]) over every frame of
//!   the recording and over the set's frames alone.
//!
//! Prints one markdown table per figure; `docs/performance.md` ("Line-mode bench") quotes them.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use treadgauge::camera::Mode;
use treadgauge::config::DaemonConfig;
use treadgauge::daemon::{Daemon, RunOptions};
use treadgauge::measure::deproject::DisparityModel;
use treadgauge::measure::{MeasureConfig, Measurer, StageTimes};
use treadgauge::recording::{IndexEntry, PngCompression, Recording};
use treadgauge::synth::{self, SensorKind, SynthOptions};

/// Measurements of one frame in a row for the hot figure; the first of each run is left out.
const HOT_REPEATS: usize = 6;
/// Rounds through the rotating set for the line figure (after one round left out).
const LINE_ROUNDS: usize = 6;
/// Fewest frames a rotating set may have.
const MIN_POSES: usize = 8;

#[derive(Clone, Copy)]
struct Piece {
    name: &'static str,
    length_mm: f64,
    width_mm: f64,
    thickness_mm: f64,
}

const SLAB: Piece = Piece {
    name: "slab",
    length_mm: 200.0,
    width_mm: 150.0,
    thickness_mm: 26.0,
};
const ALIQUOT: Piece = Piece {
    name: "aliquot",
    length_mm: 150.17,
    width_mm: 37.0,
    thickness_mm: 25.98,
};

struct Case {
    name: String,
    piece: Piece,
    /// Frame rate of the recording, frames/s.
    fps: f64,
    /// The recording.
    dir: PathBuf,
    recording: Recording,
    /// Every row of the recording, in order.
    entries: Vec<IndexEntry>,
    /// Positions in `entries` of the frames with one whole piece in view: the rotating set.
    set: Vec<usize>,
}

fn write_case(root: &Path, piece: Piece, sensor: SensorKind, mode: Mode, seed: u64) -> Case {
    let (res, fps) = match mode {
        Mode::Sxga => ("1280x1024", 7.0),
        _ => ("640x480", 30.0),
    };
    let sensor_name = match sensor {
        SensorKind::Speckle => "speckle",
        _ => "rules",
    };
    let name = format!("{res} {} {sensor_name}", piece.name);
    let dir = root.join(name.replace(' ', "-"));
    let started = Instant::now();
    let made = synth::generate(&SynthOptions {
        out: dir.clone(),
        mode,
        conveyor: true,
        fps,
        speed_mm_s: 300.0,
        length_mm: piece.length_mm,
        width_mm: piece.width_mm,
        thickness_mm: piece.thickness_mm,
        gap_mm: 600.0,
        pieces: 2,
        yaw_jitter_deg: 8.0,
        across_jitter_mm: 40.0,
        sensor_kind: sensor,
        no_color: true,
        seed,
        compression: PngCompression::Fast,
        ..SynthOptions::default()
    })
    .unwrap_or_else(|e| panic!("synth {name}: {e}"));
    let recording = Recording::open(&dir).unwrap_or_else(|e| panic!("open {name}: {e}"));
    let entries: Vec<IndexEntry> = recording
        .entries()
        .unwrap_or_else(|e| panic!("index of {name}: {e}"))
        .collect::<Result<_, _>>()
        .unwrap_or_else(|e| panic!("index of {name}: {e}"));
    let truth = recording
        .column("true_length_mm")
        .unwrap_or_else(|| panic!("{name}: frames.csv has no true_length_mm column"));
    let visible = recording
        .column("pieces_visible")
        .unwrap_or_else(|| panic!("{name}: frames.csv has no pieces_visible column"));
    // One piece in view and whole: a frame the line measures, not one it refuses for a second
    // piece entering the view (whose time would be the refusal's, not the measuring's).
    let set: Vec<usize> = entries
        .iter()
        .enumerate()
        .filter(|(_, e)| {
            e.metadata.get(truth).is_some_and(|v| !v.is_empty())
                && e.metadata.get(visible).is_some_and(|v| !v.contains(';'))
        })
        .map(|(i, _)| i)
        .collect();
    assert!(
        set.len() >= MIN_POSES,
        "{name}: only {} frames with one whole piece alone in view, fewer than {MIN_POSES}",
        set.len()
    );
    println!(
        "recording {name}: {} frames, {} with one piece in view, whole, made in {:.0} s",
        made.frames,
        set.len(),
        started.elapsed().as_secs_f64()
    );
    Case {
        name,
        piece,
        fps,
        dir,
        recording,
        entries,
        set,
    }
}

fn cases(root: &Path) -> Vec<Case> {
    let mut out = Vec::new();
    let mut seed = 32;
    for mode in [Mode::Vga, Mode::Sxga] {
        for piece in [SLAB, ALIQUOT] {
            for sensor in [SensorKind::Rules, SensorKind::Speckle] {
                out.push(write_case(root, piece, sensor, mode, seed));
                seed += 1;
            }
        }
    }
    out
}

/// The measurer the daemon's configuration below makes: the defaults with the sensor's
/// disparity model.
fn measurer(case: &Case) -> Measurer {
    let config = MeasureConfig {
        disparity: Some(DisparityModel {
            baseline_mm: 75.0,
            subpixel_steps: 8,
            projector: Default::default(),
        }),
        ..MeasureConfig::default()
    };
    Measurer::new(&case.recording.intrinsics(), config).expect("config")
}

fn load(case: &Case, i: usize) -> treadgauge::frame::DepthFrame {
    let entry = case.entries[i].clone();
    case.recording
        .load(entry)
        .unwrap_or_else(|e| panic!("{}: {e}", case.name))
        .depth
}

/// Stage times of one figure, and the decode times where frames were decoded.
#[derive(Default)]
struct Figure {
    times: Vec<StageTimes>,
    decode_us: Vec<u64>,
}

fn hot(case: &Case) -> Figure {
    let mut m = measurer(case);
    let mut figure = Figure::default();
    for &i in &case.set {
        let depth = load(case, i);
        for run in 0..HOT_REPEATS {
            let times = m.measure(&depth).times;
            if run > 0 {
                figure.times.push(times);
            }
        }
    }
    figure
}

fn line(case: &Case) -> Figure {
    let mut m = measurer(case);
    let mut figure = Figure::default();
    for round in 0..=LINE_ROUNDS {
        for &i in &case.set {
            let started = Instant::now();
            let depth = load(case, i);
            let decode = started.elapsed().as_micros() as u64;
            let times = m.measure(&depth).times;
            // The first round warms the measurer's buffers up, as the line's first frames do.
            if round > 0 {
                figure.decode_us.push(decode);
                figure.times.push(times);
            }
        }
    }
    figure
}

/// Median and p90 (nearest rank) of `values`.
fn median_p90(values: &mut [u64]) -> (u64, u64) {
    values.sort_unstable();
    let at = |q: f64| values[((values.len() - 1) as f64 * q).round() as usize];
    (at(0.5), at(0.9))
}

fn cell(values: &mut [u64]) -> String {
    if values.is_empty() {
        return "–".into();
    }
    let (median, p90) = median_p90(values);
    format!("{median} / {p90}")
}

/// A stage's time in a frame's stopwatch.
type Stage = fn(&StageTimes) -> u64;

const STAGES: [(&str, Stage); 7] = [
    ("deproject", |t| t.deproject_us),
    ("belt", |t| t.belt_us),
    ("segment", |t| t.segment_us),
    ("top", |t| t.top_us),
    ("SOR", |t| t.sor_us),
    ("edges", |t| t.edges_us),
    ("total", |t| t.total_us),
];

fn print_table(title: &str, rows: &[(String, Figure)]) {
    println!("\n{title} (µs per frame, median / p90, single thread)\n");
    let names: Vec<&str> = STAGES.iter().map(|(n, _)| *n).collect();
    println!("| case | n | {} | decode |", names.join(" | "));
    println!("|---|---|{}---|", "---|".repeat(STAGES.len()));
    for (name, figure) in rows {
        let stages: Vec<String> = STAGES
            .iter()
            .map(|(_, stage)| cell(&mut figure.times.iter().map(stage).collect::<Vec<_>>()))
            .collect();
        println!(
            "| {name} | {} | {} | {} |",
            figure.times.len(),
            stages.join(" | "),
            cell(&mut figure.decode_us.clone())
        );
    }
}

fn daemon_config(case: &Case) -> DaemonConfig {
    let root = case.dir.parent().expect("a recording has a parent");
    let stem = case.name.replace(' ', "-");
    let recipe = root.join(format!("{stem}-recipe.toml"));
    let p = case.piece;
    std::fs::write(
        &recipe,
        format!(
            "[length]\nnominal_mm = {}\n[width]\nnominal_mm = {}\n[thickness]\nnominal_mm = {}\n",
            p.length_mm, p.width_mm, p.thickness_mm
        ),
    )
    .expect("recipe");
    let config = root.join(format!("{stem}-daemon.toml"));
    std::fs::write(
        &config,
        format!(
            "recipe = \"{}\"\n[replay]\nrecording = \"{}\"\npace = \"recorded\"\nloop = false\n\
             [measure.disparity]\nbaseline_mm = 75.0\nsubpixel_steps = 8\n[plc]\nbind = \"127.0.0.1:0\"\n\
             fifo_depth = 64\n[service]\ndrain_s = 0.5\n",
            recipe.display(),
            case.dir.display()
        ),
    )
    .expect("config");
    DaemonConfig::load(&config).unwrap_or_else(|e| panic!("{}: {e}", config.display()))
}

/// The daemon's frame-acquired-to-measured latencies (µs), every frame in order, and the
/// frames it dropped.
async fn daemon_run(case: &Case) -> (Vec<u64>, u64) {
    let config = daemon_config(case);
    let daemon = Daemon::start(
        &config,
        RunOptions {
            no_loop: true,
            ..Default::default()
        },
    )
    .await
    .unwrap_or_else(|e| panic!("{}: daemon: {e}", case.name));
    let frames = case.entries.len() as u64;
    let deadline = Instant::now() + Duration::from_secs(120);
    while daemon.frames_taken() < frames && Instant::now() < deadline {
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    // The last frame's latency is stamped after it is taken.
    tokio::time::sleep(Duration::from_millis(200)).await;
    let dropped = daemon.line().with(|line| line.status(0).frames_dropped);
    let latencies = daemon
        .frame_latencies_us()
        .into_iter()
        .map(u64::from)
        .collect();
    daemon.shutdown().await;
    (latencies, dropped)
}

fn main() {
    let dir = tempfile::tempdir().expect("tempdir");
    let cases = cases(dir.path());
    let mut hot_figures = Vec::new();
    let mut line_figures = Vec::new();
    for case in &cases {
        // Line first: nothing of the case is in cache yet but what the first round left.
        line_figures.push((case.name.clone(), line(case)));
        hot_figures.push((case.name.clone(), hot(case)));
    }
    print_table(
        &format!("hot: each frame of the set {HOT_REPEATS} times in a row, the first left out"),
        &hot_figures,
    );
    print_table(
        &format!(
            "line: the set in order, {LINE_ROUNDS} rounds, each frame decoded from its PNG \
             (decode timed apart, not in total) then measured once"
        ),
        &line_figures,
    );

    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("runtime");
    println!(
        "\ndaemon: the recording replayed at its recorded pace, frame acquired → measured \
         (ms, median / p90)\n"
    );
    println!("| case | fps | frames | all frames | set's frames | frames dropped |");
    println!("|---|---|---|---|---|---|");
    for case in &cases {
        let (mut all, dropped) = runtime.block_on(daemon_run(case));
        // Latencies are kept in frame order; with none dropped, the n-th is the n-th frame.
        let mut set: Vec<u64> = if dropped == 0 && all.len() == case.entries.len() {
            case.set.iter().map(|&i| all[i]).collect()
        } else {
            Vec::new()
        };
        let ms = |values: &mut [u64]| {
            if values.is_empty() {
                return "–".to_owned();
            }
            let (median, p90) = median_p90(values);
            format!("{:.2} / {:.2}", median as f64 / 1e3, p90 as f64 / 1e3)
        };
        println!(
            "| {} | {} | {} of {} | {} | {} ({}) | {dropped} |",
            case.name,
            case.fps,
            all.len(),
            case.entries.len(),
            ms(&mut all),
            ms(&mut set),
            set.len()
        );
    }
}
