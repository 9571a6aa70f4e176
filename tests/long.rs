//! Pieces longer than the view (issue 29): the belt's travel in the recording (`belt_mm`),
//! written by `synth` over a rippling belt and read by name wherever it stands.

mod support;

use std::fs;
use std::path::Path;

use treadgauge::recording::{BELT_COLUMN, Recording};
use treadgauge::synth::SynthOptions;
use treadgauge::synth::conveyor::BeltMotion;

/// A short conveyor recording of one long piece on a rippling, jittering belt: `frames` frames
/// of the ideal sensor, the belt's travel written when `belt_mm`.
fn rippling(frames: u32, belt_mm: bool) -> SynthOptions {
    support::depth_only(SynthOptions {
        conveyor: true,
        ideal: true,
        length_mm: 1200.0,
        width_mm: 220.0,
        thickness_mm: 12.0,
        pieces: 1,
        speed_mm_s: 400.0,
        frames: Some(frames),
        belt_motion: BeltMotion {
            ripple: 0.05,
            ripple_period_s: 0.5,
            jitter: 0.02,
            record_travel: belt_mm,
        },
        ..SynthOptions::default()
    })
}

/// Each frame's `belt_mm`, read back.
fn travel(dir: &Path) -> Vec<Option<f64>> {
    let recording = Recording::open(dir).expect("open");
    recording
        .entries()
        .expect("entries")
        .map(|e| e.expect("row").belt_mm)
        .collect()
}

/// Rewrites `frames.csv` with its columns in the order `order` (positions in the old header).
fn reorder_columns(dir: &Path, order: &[usize]) {
    let path = dir.join("frames.csv");
    let text = fs::read_to_string(&path).expect("read");
    let lines: Vec<String> = text
        .lines()
        .map(|line| {
            let cells: Vec<&str> = line.split(',').collect();
            order
                .iter()
                .map(|&k| cells[k])
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect();
    fs::write(&path, lines.join("\n") + "\n").expect("write");
}

#[test]
fn synth_writes_the_rippling_travel_and_the_reader_finds_it_anywhere() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (out, _) = support::write_recording(dir.path(), "long", rippling(12, true));
    let recording = Recording::open(&out).expect("open");
    assert!(recording.has_belt_travel());
    assert_eq!(
        recording.extra_columns().last().map(String::as_str),
        Some(BELT_COLUMN)
    );
    let read: Vec<f64> = travel(&out)
        .into_iter()
        .map(|t| t.expect("filled"))
        .collect();
    assert_eq!(read.len(), 12);
    assert_eq!(read[0], 0.0, "travel from the start of the recording");
    // Steps at 30 fps of a 400 mm/s belt: 13.3 mm on average, but rippling by up to ±7 %.
    let steps: Vec<f64> = read.windows(2).map(|w| w[1] - w[0]).collect();
    assert!(steps.iter().all(|s| (12.0..14.7).contains(s)), "{steps:?}");
    let spread = steps.iter().cloned().fold(f64::MIN, f64::max)
        - steps.iter().cloned().fold(f64::MAX, f64::min);
    assert!(spread > 0.3, "the speed ripples: {steps:?}");

    // Moved to the first extra column, it is still found by name, with the same values.
    let columns = 4 + recording.extra_columns().len();
    let mut order: Vec<usize> = (0..4).collect();
    order.push(columns - 1);
    order.extend(4..columns - 1);
    reorder_columns(&out, &order);
    let moved = Recording::open(&out).expect("open");
    assert_eq!(moved.extra_columns()[0], BELT_COLUMN);
    let again: Vec<f64> = travel(&out)
        .into_iter()
        .map(|t| t.expect("filled"))
        .collect();
    assert_eq!(again, read);
}

#[test]
fn a_recording_without_belt_mm_reads_as_before_and_a_bad_value_is_named() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (plain, _) = support::write_recording(dir.path(), "plain", rippling(3, false));
    let recording = Recording::open(&plain).expect("open");
    assert!(!recording.has_belt_travel());
    assert!(!recording.extra_columns().iter().any(|c| c == BELT_COLUMN));
    assert_eq!(travel(&plain), vec![None; 3]);

    let (bad, _) = support::write_recording(dir.path(), "bad", rippling(3, true));
    let path = bad.join("frames.csv");
    let text = fs::read_to_string(&path).expect("read");
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    // Line 3 (frame 1): its travel replaced by something that is not a number.
    let cut = lines[2].rfind(',').expect("columns");
    lines[2] = format!("{},13.x", &lines[2][..cut]);
    // Line 4 (frame 2): left empty, a frame without a reading.
    let cut = lines[3].rfind(',').expect("columns");
    lines[3] = format!("{},", &lines[3][..cut]);
    fs::write(&path, lines.join("\n") + "\n").expect("write");
    let rows: Vec<_> = Recording::open(&bad)
        .expect("open")
        .entries()
        .expect("entries")
        .collect();
    assert!(rows[0].as_ref().is_ok_and(|e| e.belt_mm == Some(0.0)));
    let error = rows[1].as_ref().expect_err("malformed").to_string();
    assert!(
        error.contains("frames.csv")
            && error.contains("line 3")
            && error.contains("column `belt_mm`")
            && error.contains("13.x")
            && !error.contains('\n'),
        "{error}"
    );
    assert!(rows[2].as_ref().is_ok_and(|e| e.belt_mm.is_none()));
}

/// One 1000 × 200 × 12 mm piece (the view is about 780 mm long) at 600 mm/s ±5 % seen at
/// 10 fps by `sensor`, the travel written: few frames, so that the test stays short.
fn one_long_piece(sensor: treadgauge::synth::SensorKind, ideal: bool) -> SynthOptions {
    SynthOptions {
        sensor_kind: sensor,
        ideal,
        length_mm: 1000.0,
        width_mm: 200.0,
        speed_mm_s: 600.0,
        fps: 10.0,
        frames: None,
        yaw_jitter_deg: 1.0,
        ..rippling(1, true)
    }
}

/// `measure --pieces --json` over `recording` (with `config` when given): one object per piece.
fn pieces(recording: &Path, config: Option<&Path>) -> Vec<serde_json::Value> {
    let options = treadgauge::cli::measure::MeasureOptions {
        pieces: true,
        json: true,
        config: config.map(Path::to_owned),
        ..treadgauge::cli::measure::MeasureOptions::for_recording(recording, None)
    };
    let mut out = Vec::new();
    treadgauge::cli::measure::run(&options, &mut out).expect("measure");
    String::from_utf8(out)
        .expect("UTF-8")
        .lines()
        .map(|l| serde_json::from_str(l).expect("JSON"))
        .collect()
}

/// The stitched length, width and thickness against the truth of the one piece, within `mm`.
fn joined_within(recording: &Path, config: Option<&Path>, mm: f64) -> serde_json::Value {
    let truth = &support::true_pieces(recording)[0];
    let got = pieces(recording, config);
    assert_eq!(got.len(), 1, "one result per piece: {got:?}");
    let piece = &got[0];
    assert_eq!(piece["valid"], true, "{piece}");
    for key in ["length_mm", "width_mm", "thickness_mm"] {
        let error = piece[key].as_f64().expect(key) - truth[key].as_float().expect(key);
        assert!(error.abs() <= mm, "{key} off by {error:.3} mm: {piece}");
    }
    piece.clone()
}

#[test]
fn a_piece_longer_than_the_view_is_joined_by_the_travel_ideal_sensor() {
    let dir = tempfile::tempdir().expect("tempdir");
    let options = one_long_piece(treadgauge::synth::SensorKind::Rules, true);
    let (out, summary) = support::write_recording(dir.path(), "ideal", options);
    assert_eq!(summary.frames_with_truth, 0, "never whole in view");
    let piece = joined_within(&out, None, 0.5);
    assert_eq!(piece["stitched"]["travel_estimated"], false);
    assert_eq!(piece["stitched"]["encoder_suspect"], false);
}

#[test]
fn a_piece_longer_than_the_view_is_joined_by_the_travel_rules_sensor() {
    let dir = tempfile::tempdir().expect("tempdir");
    let options = one_long_piece(treadgauge::synth::SensorKind::Rules, false);
    let (out, _) = support::write_recording(dir.path(), "rules", options);
    let piece = joined_within(&out, None, 1.5);
    assert_eq!(piece["stitched"]["travel_estimated"], false);
    // Without the encoder (`[belt] encoder = "none"`), the travel is estimated and flagged,
    // and the length is within the uncertainty it states.
    let config = support::write_file(dir.path(), "none.toml", "[belt]\nencoder = \"none\"\n");
    let truth = support::true_pieces(&out)[0]["length_mm"]
        .as_float()
        .expect("length");
    let estimated = &pieces(&out, Some(&config))[0];
    let stitched = &estimated["stitched"];
    assert_eq!(stitched["travel_estimated"], true, "{estimated}");
    let error = estimated["length_mm"].as_f64().expect("length") - truth;
    let uncertainty = stitched["length_uncertainty_mm"].as_f64().expect("u");
    assert!(
        error.abs() <= uncertainty && uncertainty > 1.0,
        "{error} against ±{uncertainty}"
    );
}
