//! check-scale recovers an injected 1 % depth-scale error from gauge blocks to 0.05 %, and the
//! correction brings the measurement back within its bounds.

mod support;

use std::path::Path;

use treadgauge::cli::check_scale::{CheckScaleOptions, run};
use treadgauge::synth::SynthOptions;

fn make(dir: &Path, name: &str, scene: SynthOptions) -> std::path::PathBuf {
    support::write_recording(dir, name, support::depth_only(scene)).0
}

#[test]
fn recovers_a_one_percent_scale_error_and_corrects_the_measurement() {
    let dir = tempfile::tempdir().expect("tempdir");
    let block = SynthOptions {
        length_mm: 100.0,
        width_mm: 100.0,
        depth_scale: 1.01,
        frames: Some(10),
        unit_mm: 0.1,
        ..SynthOptions::default()
    };
    let first = make(
        dir.path(),
        "block25",
        SynthOptions {
            thickness_mm: 25.0,
            yaw_deg: 8.0,
            ..block.clone()
        },
    );
    let second = make(
        dir.path(),
        "block50",
        SynthOptions {
            thickness_mm: 50.0,
            yaw_deg: -5.0,
            seed: 2,
            ..block
        },
    );
    let options = CheckScaleOptions {
        recording: first,
        block_mm: 25.0,
        block2: Some(second),
        block2_mm: Some(50.0),
        belt_distance_mm: Some(700.0),
        out: Some(dir.path().join("correction.toml")),
    };
    let correction = run(&options).expect("check-scale");
    println!(
        "recovered depth scale {:.6}, offset {:.3} mm",
        correction.depth_scale, correction.depth_offset_mm
    );
    assert!(
        (correction.depth_scale - 1.01).abs() <= 0.0005,
        "{}",
        correction.depth_scale
    );
    assert!(
        correction.depth_offset_mm.abs() < 1.0,
        "{}",
        correction.depth_offset_mm
    );
    let fragment = std::fs::read_to_string(dir.path().join("correction.toml")).expect("written");
    assert!(
        fragment.contains("[measure]") && fragment.contains("depth_scale = 1.0"),
        "{fragment}"
    );

    // The aliquot seen by the same miscalibrated sensor: off without the correction, right with it.
    let piece = make(
        dir.path(),
        "aliquot",
        SynthOptions {
            depth_scale: 1.01,
            frames: Some(6),
            yaw_deg: 9.0,
            ..support::aliquot()
        },
    );
    let measure = |scale: f64| {
        let mut options = treadgauge::cli::measure::MeasureOptions::for_recording(&piece, None);
        options.depth_scale = Some(scale);
        options.depth_offset_mm = Some(0.0);
        treadgauge::cli::measure::run(&options, &mut std::io::sink()).expect("measure")
    };
    let raw = measure(1.0);
    let corrected = measure(correction.depth_scale);
    println!(
        "thickness error {:+.3} mm raw, {:+.3} mm corrected; length {:+.3} / {:+.3} mm",
        raw.thickness.mean(),
        corrected.thickness.mean(),
        raw.length.mean(),
        corrected.length.mean()
    );
    assert!(
        raw.length.mean() > 1.0,
        "a 1 % scale error makes the length ~1.5 mm long"
    );
    assert!(
        corrected.thickness.mean().abs() <= 0.3
            && corrected.length.mean().abs() <= 0.5
            && corrected.width.mean().abs() <= 0.5
    );
}
