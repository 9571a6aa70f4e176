//! The live backend through the real OpenNI2 library: no hardware found, Debian's `Dummy`
//! device streamed through the live source and the daemon's channel, an `.oni` file made with
//! OpenNI2's own recorder and played back, frames and pixels checked. Plus the clear errors for
//! a missing library, which need no OpenNI2.
//!
//! The tests that need the library are `#[ignore]`d with the reason, so `cargo test` lists them
//! as ignored instead of passing where OpenNI2 is missing; `.ci/run` installs it and runs them
//! with `--ignored`, where a missing library is a failure.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;
use std::time::{Duration, Instant};
use tokio_util::sync::CancellationToken;

use treadgauge::camera::live::{Connector, LiveSettings, LiveSource, OpenNiConnector};
use treadgauge::camera::openni::{Abi, OpenNi, OpenNiError};
use treadgauge::camera::{FrameSource, Next, SourceState};

/// OpenNI2's context is process-wide: the tests that use it take turns.
static OPENNI: Mutex<()> = Mutex::new(());

/// Debian's OpenNI2; these tests run only when asked for, so a missing library fails them.
fn openni() -> OpenNi {
    match OpenNi::load(Path::new(openni2_sys::DEBIAN_LIBRARY), Abi::Debian) {
        Ok(openni) => openni,
        Err(err @ OpenNiError::Library { .. }) => {
            panic!("Debian's libopenni2-0 (OpenNI2) is needed but unavailable: {err}")
        }
        Err(err) => panic!("OpenNI2 is installed but does not initialise: {err}"),
    }
}

fn treadgauge() -> Command {
    Command::new(env!("CARGO_BIN_EXE_treadgauge"))
}

fn dummy(openni: &OpenNi) -> OpenNiConnector {
    OpenNiConnector {
        openni: openni.clone(),
        uri: "Dummy".into(),
        mode: None,
        registration: true,
        mirror: false,
        file_repeat: false,
        color: None,
    }
}

#[test]
#[ignore = "needs Debian's libopenni2-0 (OpenNI2); CI runs them with --ignored"]
fn no_hardware_and_the_dummy_device_streams_through_the_live_source() {
    let _turn = OPENNI.lock().unwrap_or_else(|e| e.into_inner());
    let openni = openni();
    let devices = openni.devices().expect("the device list");
    // No hardware here; the Dummy is listed only once something has opened it by name.
    let hardware: Vec<_> = devices.iter().filter(|d| d.uri != "Dummy").collect();
    println!("{} hardware devices: {hardware:?}", hardware.len());

    let mut source = LiveSource::new(Box::new(dummy(&openni)), LiveSettings::default());
    let stop = CancellationToken::new();
    let started = Instant::now();
    let mut frames = Vec::new();
    while frames.len() < 30 && started.elapsed() < Duration::from_secs(10) {
        if let Next::Frame(depth, _) = source.next(&stop) {
            frames.push(*depth);
        }
    }
    assert_eq!(frames.len(), 30, "30 frames within 10 s");
    assert_eq!(source.status().state, SourceState::Streaming);
    for (n, f) in frames.iter().enumerate() {
        assert_eq!((f.width(), f.height(), f.unit_mm()), (320, 240, 1.0));
        assert_eq!(f.data().len(), 320 * 240);
        assert_eq!(f.index(), n as u64, "numbered from 0 without gaps");
        // The Dummy draws a 2000 mm top row and a moving ball.
        assert!(f.data()[..320].iter().all(|d| *d == 2000));
    }
    let steps: Vec<u64> = frames
        .windows(2)
        .map(|w| w[1].timestamp_us() - w[0].timestamp_us())
        .collect();
    // The Dummy stamps frame k at k·33 000 µs; the source keeps those steps.
    assert!(steps.iter().all(|s| *s > 0 && s % 33_000 == 0), "{steps:?}");
    let elapsed = started.elapsed().as_secs_f64();
    println!(
        "30 Dummy frames in {elapsed:.2} s ({:.1} fps); timestamps step {:?} µs",
        29.0 / elapsed,
        steps.iter().min()
    );
}

/// Records `frames` Dummy frames with OpenNI2's recorder into `oni`; returns what the stream
/// gave, by device frame index.
fn record_dummy(openni: &OpenNi, oni: &Path, frames: usize) -> HashMap<i64, Vec<u16>> {
    let device = openni.open("Dummy").expect("Dummy opens");
    let mut stream = device.start_depth(None, false).expect("a depth stream");
    let mut seen = HashMap::new();
    {
        let _recorder = stream.record(oni).expect("a recorder");
        while seen.len() < frames {
            if let Some(frame) = stream.read(Duration::from_secs(2)).expect("a frame") {
                seen.insert(frame.frame_index, frame.data);
            }
        }
    }
    seen
}

/// Record types in an `.oni` file (OpenNI 1.x container: `NIR\0`, type, node, sizes).
fn oni_records(path: &Path) -> HashMap<u32, usize> {
    let bytes = std::fs::read(path).expect("the .oni file");
    let mut counts = HashMap::new();
    let mut at = 0;
    while let Some(found) = bytes[at..].windows(4).position(|w| w == b"NIR\0") {
        let start = at + found;
        if let Some(t) = bytes.get(start + 4..start + 8) {
            *counts
                .entry(u32::from_le_bytes([t[0], t[1], t[2], t[3]]))
                .or_insert(0) += 1;
        }
        at = start + 4;
    }
    counts
}

/// OpenNI 1.x record type of a frame (`RECORD_NEW_DATA`).
const ONI_NEW_DATA: u32 = 10;

#[test]
#[ignore = "needs Debian's libopenni2-0 (OpenNI2); CI runs them with --ignored"]
fn openni2s_recorder_writes_the_dummy_stream_and_the_file_driver_opens_it() {
    let _turn = OPENNI.lock().unwrap_or_else(|e| e.into_inner());
    let openni = openni();
    let dir = tempfile::tempdir().expect("a temporary directory");
    let oni = dir.path().join("dummy.oni");
    let seen = record_dummy(&openni, &oni, 30);
    let records = oni_records(&oni);
    let frames = records.get(&ONI_NEW_DATA).copied().unwrap_or(0);
    println!(
        "{}: {} bytes, {frames} frame records (30 read live), record types {records:?}",
        oni.display(),
        std::fs::metadata(&oni).map(|m| m.len()).unwrap_or(0)
    );
    // The frame in flight when the recorder starts may precede it.
    assert!(
        frames >= 29,
        "every frame after the recorder started was recorded"
    );
    assert_eq!(seen.len(), 30);
    // The file driver opens it as a device with the Dummy's depth mode.
    let device = openni.open(&oni.to_string_lossy()).expect("the file opens");
    let modes = device.depth_modes();
    assert_eq!(
        modes.first().map(|m| (m.width, m.height, m.fps)),
        Some((320, 240, 30))
    );
    let info = device.info().expect("device info");
    assert!(info.name.contains("oni File"), "{info:?}");
}

/// Fails with Debian's OpenNI2 2.2.0.33: its file driver opens a recording of the Dummy device
/// (previous test) but never hands a frame to the stream, at playback speed 1 or −1, and even a
/// blocking `oniStreamReadFrame` never returns. The file has its frames but no stride or
/// cropping property (the Dummy answers neither, so the recorder writes none), and the
/// player's `PlayerStream::OnNewDataCallback` drops frames whose source lacks them (read in
/// OpenNI2's source; the driver ships without symbols). Run with `--ignored` to check again.
#[test]
#[ignore = "Debian's OniFile driver delivers no frames from a Dummy recording (see docs/architecture.md)"]
fn an_oni_file_made_by_openni2s_recorder_plays_back_frame_for_frame() {
    let _turn = OPENNI.lock().unwrap_or_else(|e| e.into_inner());
    let openni = openni();
    let dir = tempfile::tempdir().expect("a temporary directory");
    let oni = dir.path().join("dummy.oni");
    let seen = record_dummy(&openni, &oni, 30);
    let mut connector = OpenNiConnector {
        uri: oni.to_string_lossy().into_owned(),
        ..dummy(&openni)
    };
    assert!(connector.finite());
    let mut reader = connector.connect().expect("the file opens");
    let mut played = Vec::new();
    while let Some(captured) = reader.read(Duration::from_millis(500)).expect("reads") {
        played.push(captured.depth);
        assert!(played.len() < 1000, "playback ends");
    }
    let matched = played
        .iter()
        .filter(|f| {
            seen.get(&(f.index() as i64))
                .is_some_and(|d| *d == f.data())
        })
        .count();
    println!(
        "played {} frames back, {matched} identical to the frames read live",
        played.len()
    );
    assert!(played.len() >= 29, "{} frames played", played.len());
    assert_eq!(matched, played.len());
}

#[test]
#[ignore = "needs Debian's libopenni2-0 (OpenNI2); CI runs them with --ignored"]
fn record_writes_dummy_frames_into_a_recording() {
    let _turn = OPENNI.lock().unwrap_or_else(|e| e.into_inner());
    // Fails here with the reason, not inside the command, where the library is missing.
    openni();
    let dir = tempfile::tempdir().expect("a temporary directory");
    let out = dir.path().join("dummy");
    let output = treadgauge()
        .args(["record", "--device", "Dummy", "--frames", "12"])
        .arg(&out)
        .output()
        .expect("runs");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let recording = treadgauge::recording::Recording::open(&out).expect("a recording");
    let frames: Vec<_> = recording
        .frames()
        .expect("frames")
        .collect::<Result<_, _>>()
        .expect("every frame reads");
    assert_eq!(frames.len(), 12);
    assert_eq!(
        frames[0].depth.timestamp_us(),
        0,
        "time starts at the first frame"
    );
    assert!(
        frames
            .windows(2)
            .all(|w| w[1].depth.timestamp_us() > w[0].depth.timestamp_us())
    );
    assert!(
        frames
            .iter()
            .all(|f| (f.depth.width(), f.depth.height()) == (320, 240))
    );
}

#[test]
#[ignore = "needs Debian's libopenni2-0 (OpenNI2); CI runs them with --ignored"]
fn the_daemon_measures_frames_from_the_dummy_camera() {
    let _turn = OPENNI.lock().unwrap_or_else(|e| e.into_inner());
    // Fails here with the reason, not inside the command, where the library is missing.
    openni();
    let dir = tempfile::tempdir().expect("a temporary directory");
    let recipe = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/recipe-aliquot.toml");
    let config = dir.path().join("camera.toml");
    std::fs::write(
        &config,
        format!(
            // A colour camera that is not there: depth alone goes on.
            "recipe = {recipe:?}\n[camera]\nuri = \"Dummy\"\ndevice_mode = true\n\
             color_device = \"/dev/nonexistent-video9\"\n[plc]\nbind = \"127.0.0.1:0\"\n"
        ),
    )
    .expect("write");
    let loaded = treadgauge::config::DaemonConfig::load(&config).expect("loads");
    let runtime = tokio::runtime::Runtime::new().expect("a runtime");
    runtime.block_on(async {
        let daemon = treadgauge::daemon::Daemon::start(&loaded, Default::default())
            .await
            .expect("starts");
        let started = Instant::now();
        while daemon.frames_measured() < 20 && started.elapsed() < Duration::from_secs(10) {
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        let measured = daemon.frames_measured();
        let now = daemon.line().now_ms();
        let registers = daemon.line().with(|line| {
            treadgauge::plc::map::input_registers(line, treadgauge::plc::map::WordOrder::Abcd, now)
        });
        println!(
            "{measured} Dummy frames measured in {:.2} s; camera_state {}, fps×10 {}",
            started.elapsed().as_secs_f64(),
            registers[2],
            registers[3]
        );
        assert!(measured >= 20);
        assert_eq!(registers[2], 0, "camera_state ok");
        assert!(registers[3] > 0, "a frame rate is reported");
        daemon.shutdown().await;
    });
}

#[test]
fn a_missing_library_is_named_with_the_way_to_install_one() {
    let output = treadgauge()
        .args(["devices", "--library", "/nonexistent/libOpenNI2.so.0"])
        .output()
        .expect("runs");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    assert!(stderr.contains("/nonexistent/libOpenNI2.so.0"), "{stderr}");
    assert!(stderr.contains("apt-get install libopenni2-0"), "{stderr}");

    let dir = tempfile::tempdir().expect("a temporary directory");
    let recipe = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/recipe-aliquot.toml");
    let config: PathBuf = dir.path().join("camera.toml");
    std::fs::write(
        &config,
        format!("recipe = {recipe:?}\n[camera]\nlibrary = \"/nonexistent/libOpenNI2.so.0\"\n"),
    )
    .expect("write");
    for command in ["check-config", "run"] {
        let mut cmd = treadgauge();
        if command == "run" {
            cmd.args(["run", "--config"]);
        } else {
            cmd.arg(command);
        }
        let output = cmd.arg(&config).output().expect("runs");
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success(), "{command} refuses");
        assert!(
            stderr.contains("/nonexistent/libOpenNI2.so.0") && stderr.contains("Orbbec"),
            "{command}: {stderr}"
        );
    }
}
