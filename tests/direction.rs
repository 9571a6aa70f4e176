//! Running direction from the belt (issue 12.6): with `running_direction = "auto"` (the
//! default) the daemon learns which way the belt runs from the first pieces' motion and gives
//! every verdict right whichever image axis the belt runs along, the first pieces included;
//! a configured direction the motion contradicts is logged and sets the diagnostics bit the
//! PLC reads at IR 32; `measure` learns it offline the same way, and on a still frame takes the
//! longer side as the length.
//!
//! The pieces are wider than long (120 mm along the belt, 160 mm across), so that neither
//! "the side along image x" nor "the longer side" gives the right length: only the belt's
//! motion does.

mod support;

use std::path::{Path, PathBuf};
use std::time::Duration;

use tokio_modbus::client::Reader;
use treadgauge::calib::master_file::MasterFile;
use treadgauge::daemon::PublishedPiece;
use treadgauge::measurand::{Measurand, PerMeasurand};
use treadgauge::measure::deproject::{DisparityModel, ProjectorSide};
use treadgauge::measure::master::{self, MasterPose};
use treadgauge::measure::{MeasureConfig, Measurer};
use treadgauge::plc::map::diagnostic_flags;
use treadgauge::synth::{SensorKind, SynthOptions};

/// Along the belt, across it, thickness, mm.
const PIECE_MM: [f64; 3] = [120.0, 160.0, 26.0];
const PIECES: u32 = 5;

/// A conveyor of `PIECES` pieces, the fifth too long, with the belt's running direction turned
/// `camera_yaw_deg` from image +x (90: along image +y).
fn conveyor(camera_yaw_deg: f64, sensor_kind: SensorKind) -> SynthOptions {
    support::depth_only(SynthOptions {
        conveyor: true,
        camera_yaw_deg,
        length_mm: PIECE_MM[0],
        width_mm: PIECE_MM[1],
        thickness_mm: PIECE_MM[2],
        // One piece whole in view at a time for part of its pass (several are not measured).
        speed_mm_s: 900.0,
        gap_mm: 500.0,
        pieces: PIECES,
        reject_every: 5,
        seed: 12,
        sensor_kind,
        ..SynthOptions::default()
    })
}

/// The daemon's configuration for `recording`, with `running` as `[measure]
/// running_direction` (None: the default).
fn config(dir: &Path, recording: &Path, running: Option<&str>) -> PathBuf {
    config_with_master(dir, recording, running, None)
}

/// The same with `[measure] master = MASTER` when `master` is given.
fn config_with_master(
    dir: &Path,
    recording: &Path,
    running: Option<&str>,
    master: Option<&Path>,
) -> PathBuf {
    support::write_file(
        dir,
        "recipe.toml",
        &format!(
            "id = 1\n[length]\nnominal_mm = {}\n[width]\nnominal_mm = {}\n[thickness]\nnominal_mm = {}\n",
            PIECE_MM[0], PIECE_MM[1], PIECE_MM[2]
        ),
    );
    let running = running.map_or(String::new(), |r| format!("running_direction = {r}\n"));
    let running = match master {
        Some(path) => format!("{running}master = \"{}\"\n", path.display()),
        None => running,
    };
    support::write_file(
        dir,
        "treadgauge.toml",
        &format!(
            "recipe = \"recipe.toml\"\n[replay]\nrecording = \"{}\"\npace = \"fast\"\nloop = false\n\
             [measure]\n{running}[measure.disparity]\nbaseline_mm = 75.0\nsubpixel_steps = 8\n\
             [plc]\nbind = \"127.0.0.1:0\"\nfifo_depth = 64\n",
            recording.display()
        ),
    )
}

/// Replays `recording` through the daemon: the published pieces and IR 32 as a PLC reads it
/// over Modbus once every frame is measured.
async fn run_daemon(config: &Path, frames: u64) -> (Vec<PublishedPiece>, u16) {
    let daemon = support::start_daemon(config, support::replay_once()).await;
    let mut results = daemon.subscribe();
    support::wait_for_frames(&daemon, frames, Duration::from_secs(180)).await;
    let mut plc = tokio_modbus::client::tcp::connect(daemon.modbus_addr())
        .await
        .expect("connect");
    let diagnostics = plc
        .read_input_registers(0, 40)
        .await
        .expect("io")
        .expect("FC04 IR 0–39");
    daemon.shutdown().await;
    let mut pieces = Vec::new();
    while let Ok(p) = results.try_recv() {
        pieces.push(p);
    }
    assert_eq!(diagnostics[0], 0x0102, "map version 1.2");
    (pieces, diagnostics[32])
}

/// Every piece measured within `tolerance_mm` of its truth in length and width (0.3 mm in
/// thickness) and judged as its truth says.
fn every_verdict_right(pieces: &[PublishedPiece], truth: &[toml::Table], tolerance_mm: f64) {
    assert_eq!(
        pieces.len(),
        truth.len(),
        "one result per piece: {pieces:#?}"
    );
    for (k, (p, t)) in pieces.iter().zip(truth).enumerate() {
        let f = |key: &str| t[key].as_float().expect("float");
        let [l, w, th] = p
            .dimensions
            .unwrap_or_else(|| panic!("piece {k} measured whole: {pieces:#?}"))
            .into_array();
        let errors = [
            l - f("length_mm"),
            w - f("width_mm"),
            th - f("thickness_mm"),
        ];
        assert!(
            errors[0].abs() <= tolerance_mm
                && errors[1].abs() <= tolerance_mm
                && errors[2].abs() <= 0.3,
            "piece {k}: {l:.2} × {w:.2} × {th:.2}, errors {errors:?}"
        );
        let expect_pass = !t["out_of_tolerance"].as_bool().expect("bool");
        assert_eq!(
            p.published.report.pass, expect_pass,
            "piece {k}: {l:.2} × {w:.2} × {th:.2}"
        );
    }
}

/// Renders `options` into `dir/name`: the recording, its frame count and its true pieces.
fn recording(dir: &Path, name: &str, options: SynthOptions) -> (PathBuf, u64, Vec<toml::Table>) {
    let (path, summary) = support::write_recording(dir, name, options);
    let truth = support::true_pieces(&path);
    (path, u64::from(summary.frames), truth)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn auto_gives_every_verdict_right_whichever_image_axis_the_belt_runs_along() {
    let dir = tempfile::tempdir().expect("tempdir");
    for (name, yaw) in [("along_x", 0.0), ("along_y", 90.0)] {
        let sub = dir.path().join(name);
        std::fs::create_dir_all(&sub).expect("mkdir");
        let (rec, frames, truth) = recording(&sub, "conveyor", conveyor(yaw, SensorKind::Rules));
        let (pieces, flags) = run_daemon(&config(&sub, &rec, None), frames).await;
        every_verdict_right(&pieces, &truth, 1.0);
        assert_eq!(flags, 0, "{name}: no diagnostic flag with \"auto\"");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_configured_direction_off_the_motion_sets_the_diagnostics_bit() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (rec, frames, truth) = recording(dir.path(), "along_y", conveyor(90.0, SensorKind::Rules));
    // What a camera mounted with the belt along image y did before "auto": the length is
    // taken across the belt, and every piece fails.
    let (pieces, flags) = run_daemon(&config(dir.path(), &rec, Some("[1.0, 0.0]")), frames).await;
    assert_eq!(
        flags & diagnostic_flags::RUNNING_DIRECTION_MISMATCH,
        diagnostic_flags::RUNNING_DIRECTION_MISMATCH,
        "IR 32 b0 over Modbus"
    );
    assert_eq!(pieces.len(), truth.len());
    assert!(
        pieces.iter().all(|p| !p.published.report.pass
            && p.dimensions
                .is_some_and(|d| (d.into_array()[0] - PIECE_MM[1]).abs() < 2.0)),
        "length and width swapped: {pieces:#?}"
    );
    // Configured right, the bit stays clear.
    let (pieces, flags) = run_daemon(&config(dir.path(), &rec, Some("[0.0, 1.0]")), frames).await;
    assert_eq!(flags, 0);
    every_verdict_right(&pieces, &truth, 1.0);
}

/// `measure --json` over `recording` with `--config`: per frame `[length, width]` of the valid
/// frames, and standard error.
fn measure_offline(config: &Path, recording: &Path) -> (Vec<[f64; 2]>, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_treadgauge"))
        .args(["measure", "--json", "--no-timings", "--config"])
        .arg(config)
        .arg(recording)
        .output()
        .expect("runs");
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{stderr}");
    let frames = String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|line| {
            let v: serde_json::Value = serde_json::from_str(line).expect("JSON line");
            (v["valid"].as_bool() == Some(true))
                .then(|| [v["length_mm"].as_f64(), v["width_mm"].as_f64()])
                .and_then(|d| Some([d[0]?, d[1]?]))
        })
        .collect();
    (frames, stderr)
}

#[test]
fn measure_learns_the_direction_offline_and_takes_the_longer_side_on_a_still() {
    let dir = tempfile::tempdir().expect("tempdir");
    let options = SynthOptions {
        pieces: 3,
        ..conveyor(90.0, SensorKind::Rules)
    };
    let (rec, _, _) = recording(dir.path(), "along_y", options);
    let (frames, stderr) = measure_offline(&config(dir.path(), &rec, None), &rec);
    assert!(stderr.contains("running direction learnt"), "{stderr}");
    assert!(frames.len() > 10, "{} valid frames", frames.len());
    for [l, w] in &frames {
        assert!(
            (l - PIECE_MM[0]).abs() < 4.0 && (w - PIECE_MM[1]).abs() < 4.0,
            "every frame measured along the belt: {l:.2} × {w:.2}"
        );
    }
    // A still frame has no motion: the longer side is the length (and a clean pass writes
    // nothing to standard error).
    let still = support::depth_only(SynthOptions {
        frames: Some(2),
        length_mm: PIECE_MM[0],
        width_mm: PIECE_MM[1],
        ..SynthOptions::default()
    });
    let (rec, _, _) = recording(dir.path(), "still", still);
    let (frames, stderr) = measure_offline(&config(dir.path(), &rec, None), &rec);
    assert!(stderr.is_empty(), "{stderr}");
    assert_eq!(frames.len(), 2);
    assert!(frames.iter().all(|[l, w]| l > w), "{frames:?}");
}

/// The same on the physics-based speckle sensor (about 0.5 s a frame to render, so not in the
/// default run): `cargo test --release --test direction -- --ignored`. Last run (w5-direction):
/// lengths and widths were taken the right way on both axes, and along image x every verdict
/// was right; along image y the too-long piece (124.78 mm) read 122.95 mm, the unmastered
/// speckle sensor's short reading of the image-y dimension, and passed at grade 3: an accuracy
/// limit a master addresses, not the direction.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "renders ~200 speckle frames (about two minutes); run with --ignored"]
async fn auto_on_the_speckle_sensor_whichever_image_axis_the_belt_runs_along() {
    let dir = tempfile::tempdir().expect("tempdir");
    for (name, yaw) in [("along_x", 0.0), ("along_y", 90.0)] {
        let sub = dir.path().join(name);
        std::fs::create_dir_all(&sub).expect("mkdir");
        let options = SynthOptions {
            pieces: 4,
            reject_every: 4,
            ..conveyor(yaw, SensorKind::Speckle)
        };
        let (rec, frames, truth) = recording(&sub, "conveyor", options);
        let (pieces, flags) = run_daemon(&config(&sub, &rec, None), frames).await;
        for p in &pieces {
            eprintln!(
                "{name}: {:?} pass {}",
                p.dimensions, p.published.report.pass
            );
        }
        // Unmastered, the speckle sensor reads the width 2–3 mm short (the accuracy tables);
        // a swapped length and width would be 40 mm off.
        every_verdict_right(&pieces, &truth, 3.5);
        assert_eq!(flags, 0);
    }
}

/// The master block a line keeps for mastering: the pieces' compound, L × W × T, mm.
const MASTER_MM: [f64; 3] = [200.0, 150.0, 25.0];
/// The same, by measurand.
const MASTER: PerMeasurand<f64> = PerMeasurand::from_array(MASTER_MM);

/// The sensor facts of the daemon's configuration.
const SENSOR_FACTS: DisparityModel = DisparityModel {
    baseline_mm: 75.0,
    subpixel_steps: 8,
    projector: ProjectorSide::Right,
};

/// Commissioning: the master block at eight poses (yaw from the belt's direction, along and
/// across the belt, mm) under the camera as mounted (`camera_yaw_deg`), taught as
/// `teach-master` does; the master file written to `dir/MASTER.toml`.
fn teach_speckle_master(dir: &Path, camera_yaw_deg: f64) -> PathBuf {
    let config = MeasureConfig {
        disparity: Some(SENSOR_FACTS),
        ..MeasureConfig::default()
    };
    let mut image_size = (0, 0);
    let poses: Vec<Option<MasterPose>> = support::MASTER_TEACHING_POSES
        .iter()
        .map(|&(yaw_deg, along_mm, across_mm)| {
            // The conveyor's seed: the same camera, so the same dot pattern.
            let options = SynthOptions {
                sensor_kind: SensorKind::Speckle,
                seed: 12,
                camera_yaw_deg,
                length_mm: MASTER_MM[0],
                width_mm: MASTER_MM[1],
                thickness_mm: MASTER_MM[2],
                yaw_deg,
                along_mm,
                across_mm,
                ..SynthOptions::default()
            };
            let intrinsics = options.intrinsics();
            image_size = (intrinsics.width, intrinsics.height);
            let depth = support::render_first_frame(&options);
            let m = Measurer::new(&intrinsics, config.clone())
                .expect("config")
                .measure(&depth);
            MasterPose::from_measurement(&m, ProjectorSide::Right)
        })
        .collect();
    let fit = master::fit(&poses, MASTER, ProjectorSide::Right).expect("the master fits");
    eprintln!(
        "master (camera yaw {camera_yaw_deg}°): a {:+.3} px, s {:+.3} px, t {:+.3} mm; LOO RMS L {:.3} W {:.3} T {:.3} mm",
        fit.model.common_px,
        fit.model.projector_px,
        fit.model.thickness_mm,
        fit.loo[Measurand::Length].rms_mm,
        fit.loo[Measurand::Width].rms_mm,
        fit.loo[Measurand::Thickness].rms_mm
    );
    let path = dir.join("MASTER.toml");
    MasterFile::new(
        &fit,
        MASTER,
        Some(&SENSOR_FACTS),
        image_size,
        "2026-12-15T12:00:00Z".into(),
    )
    .save(&path)
    .expect("save");
    path
}

/// Per piece: truth, measurement and verdict, as the report prints them.
fn verdict_table(name: &str, pieces: &[PublishedPiece], truth: &[toml::Table]) {
    eprintln!("| belt | piece | true L × W × T | measured L × W × T | expected | verdict |");
    for (k, (p, t)) in pieces.iter().zip(truth).enumerate() {
        let f = |key: &str| t[key].as_float().unwrap_or(f64::NAN);
        let measured = p
            .dimensions
            .map(|d| d.into_array())
            .map_or("—".to_owned(), |[l, w, th]| {
                format!("{l:.2} × {w:.2} × {th:.2}")
            });
        let expected = !t["out_of_tolerance"].as_bool().unwrap_or(false);
        eprintln!(
            "| {name} | {k} | {:.2} × {:.2} × {:.2} | {measured} | {} | {} |",
            f("length_mm"),
            f("width_mm"),
            f("thickness_mm"),
            if expected { "pass" } else { "fail" },
            if p.published.report.pass {
                "pass"
            } else {
                "fail"
            }
        );
    }
}

/// Issue 12's conveyor on the speckle sensor, mastered as a line is commissioned: a master
/// taught on eight poses of the master block under the camera as mounted, applied by the
/// daemon's `[measure] master`, with `running_direction = "auto"`; every verdict right along
/// image x and along image y, the 3 %-too-long piece included. About three minutes (renders
/// ~220 speckle frames): `cargo test --release --test direction -- --ignored`.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "renders ~220 speckle frames (about three minutes); run with --ignored"]
async fn a_mastered_speckle_conveyor_gives_every_verdict_right_on_either_axis() {
    let dir = tempfile::tempdir().expect("tempdir");
    for (name, yaw) in [("along_x", 0.0), ("along_y", 90.0)] {
        let sub = dir.path().join(name);
        std::fs::create_dir_all(&sub).expect("mkdir");
        let master = teach_speckle_master(&sub, yaw);
        let options = SynthOptions {
            pieces: 4,
            reject_every: 4,
            ..conveyor(yaw, SensorKind::Speckle)
        };
        let (rec, frames, truth) = recording(&sub, "conveyor", options);
        let config = config_with_master(&sub, &rec, Some("\"auto\""), Some(&master));
        let (pieces, flags) = run_daemon(&config, frames).await;
        verdict_table(name, &pieces, &truth);
        // Mastered, length and width are within a millimetre of the truth.
        every_verdict_right(&pieces, &truth, 1.0);
        assert_eq!(flags, 0);
    }
}
