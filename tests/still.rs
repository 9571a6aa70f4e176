//! Still frames (issue 27.3): a recording of unrelated still scenes, one pose of the piece per
//! frame 33 ms apart (a piece repositioned on the bench, a gauge study), measured by `measure`
//! with the default `running_direction = "auto"`, learns no running direction, and every frame
//! reports the piece's longer side as its length. Before, the jumps between the scenes were
//! followed as one piece's motion and a direction was learnt from them, and L and W came out
//! swapped on most frames.
//!
//! The recording is assembled from synth's own frames: one camera (one sensor, one dot
//! pattern), the piece turned anywhere and put anywhere it stays whole, frame `k` rendered at
//! synth's time for frame `k` at 30 fps.

mod support;

use std::path::{Path, PathBuf};

use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use treadgauge::recording::{Recording, RecordingWriter, WriterOptions};
use treadgauge::synth::{FrameRenderer, SensorKind, SynthOptions};

/// Scenes per sweep.
const SCENES: u32 = 12;

/// The sensor of a sweep: (name, ideal, kind).
const SENSORS: [(&str, bool, SensorKind); 3] = [
    ("ideal", true, SensorKind::Rules),
    ("rules", false, SensorKind::Rules),
    ("speckle", false, SensorKind::Speckle),
];

/// The paper's slab and aliquot, length × width × thickness, mm.
const PIECES: [(&str, [f64; 3]); 2] = [
    ("slab", [200.0, 150.0, 26.0]),
    ("aliquot", [150.17, 37.0, 25.98]),
];

/// `SCENES` poses (yaw in degrees, along and across the belt in mm) drawn from `seed`: turned
/// anywhere in −90…90°, so that the longer side points every way, and placed across the view.
fn poses(seed: u64) -> Vec<(f64, f64, f64)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..SCENES)
        .map(|_| {
            (
                rng.random_range(-90.0..=90.0),
                rng.random_range(-140.0..=140.0),
                rng.random_range(-80.0..=80.0),
            )
        })
        .collect()
}

/// Writes a recording of still scenes of `base`'s piece at `poses` to `dir/name`: the camera
/// and sensor of `base`, frame `k` the piece at pose `k`.
fn still_sweep(dir: &Path, name: &str, base: &SynthOptions, poses: &[(f64, f64, f64)]) -> PathBuf {
    // A one-frame recording of the first pose gives the manifest (sensor facts) and columns.
    let first = SynthOptions {
        frames: Some(1),
        ..base.clone()
    };
    let (template, _) = support::write_recording(dir, &format!("{name}-template"), first);
    let template = Recording::open(&template).expect("template");
    let columns: Vec<&str> = template
        .extra_columns()
        .iter()
        .map(String::as_str)
        .collect();
    let out = dir.join(name);
    let mut writer = RecordingWriter::create(
        &out,
        template.manifest(),
        &columns,
        WriterOptions {
            overwrite: false,
            compression: base.compression,
        },
    )
    .expect("writer");
    let renderer = FrameRenderer::new(base);
    for (k, &(yaw_deg, along_mm, across_mm)) in poses.iter().enumerate() {
        let at_pose = SynthOptions {
            yaw_deg,
            along_mm,
            across_mm,
            ..base.clone()
        };
        let (layout, debris) = at_pose.layout().expect("layout");
        let (_, truth, depth) = renderer.render(&layout, &debris, k as u32).expect("render");
        assert_eq!(truth.whole.len(), 1, "pose {k} holds the piece whole");
        let metadata = [
            format!("{:.4}", base.length_mm),
            format!("{:.4}", base.width_mm),
            format!("{:.4}", base.thickness_mm),
            truth.whole[0].to_string(),
            truth.whole[0].to_string(),
            truth.whole[0].to_string(),
        ];
        writer
            .write_frame(&depth, None, &metadata[..columns.len()])
            .expect("frame");
    }
    writer.finish().expect("finish")
}

/// `measure --json --no-timings` over `recording`: each frame's JSON line, and standard error.
fn measure(recording: &Path) -> (Vec<serde_json::Value>, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_treadgauge"))
        .args(["measure", "--json", "--no-timings"])
        .arg(recording)
        .output()
        .expect("runs");
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{stderr}");
    let lines = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|line| serde_json::from_str(line).expect("JSON line"))
        .collect();
    (lines, stderr)
}

/// The sweep of one sensor and piece: every frame measured, no direction learnt, the longer
/// side the length and within `tolerance_mm` of the truth (the unmastered speckle sensor reads
/// 1–3 mm short). Returns how many of the jumps between consecutive scenes lie within the
/// tracker's 80 mm gate: jumps the tracker before issue 27 followed as one piece's motion.
fn check_sweep(sensor: (&str, bool, SensorKind), piece: (&str, [f64; 3]), seed: u64) -> usize {
    let (sensor_name, ideal, sensor_kind) = sensor;
    let (piece_name, [length_mm, width_mm, thickness_mm]) = piece;
    let dir = tempfile::tempdir().expect("tempdir");
    let base = support::depth_only(SynthOptions {
        seed,
        length_mm,
        width_mm,
        thickness_mm,
        ideal,
        sensor_kind,
        ..SynthOptions::default()
    });
    let name = format!("{sensor_name}-{piece_name}");
    let recording = still_sweep(dir.path(), &name, &base, &poses(seed));
    let (frames, stderr) = measure(&recording);
    assert!(
        !stderr.contains("running direction"),
        "{name}: a direction learnt from still scenes: {stderr}"
    );
    assert_eq!(frames.len(), SCENES as usize, "{name}");
    let tolerance_mm = if sensor_kind == SensorKind::Speckle {
        4.0
    } else {
        1.0
    };
    let mut table = String::new();
    let centres: Vec<[f64; 2]> = frames
        .iter()
        .filter_map(|f| Some([f["center_mm"][0].as_f64()?, f["center_mm"][1].as_f64()?]))
        .collect();
    let within_gate = centres
        .windows(2)
        .filter(|p| (p[1][0] - p[0][0]).hypot(p[1][1] - p[0][1]) <= 80.0)
        .count();
    table.push_str(&format!(
        "{name}: {within_gate} of 11 jumps within the gate\n"
    ));
    for (k, frame) in frames.iter().enumerate() {
        let (l, w) = (frame["length_mm"].as_f64(), frame["width_mm"].as_f64());
        table.push_str(&format!(
            "{name} frame {k}: valid {} L {l:?} W {w:?} flags {}\n",
            frame["valid"], frame["flags"]
        ));
        let (Some(l), Some(w)) = (l, w) else {
            panic!("{name} frame {k} refused: {frame}");
        };
        assert!(frame["valid"] == true, "{name} frame {k}: {frame}");
        assert!(l >= w, "{name} frame {k}: L {l:.2} < W {w:.2}");
        assert!(
            (l - length_mm).abs() < tolerance_mm && (w - width_mm).abs() < tolerance_mm,
            "{name} frame {k}: {l:.2} × {w:.2} for {length_mm} × {width_mm}"
        );
    }
    print!("{table}");
    within_gate
}

#[test]
fn still_scenes_on_the_ideal_and_rules_sensors_learn_no_direction() {
    let mut within_gate = 0;
    for sensor in &SENSORS[..2] {
        for (k, piece) in PIECES.iter().enumerate() {
            within_gate += check_sweep(*sensor, *piece, 27 + k as u64);
        }
    }
    // The sweeps test something: some scenes lie near enough to the one before to be linked.
    assert!(within_gate >= 4, "{within_gate} jumps within the gate");
}

#[test]
fn still_scenes_on_the_speckle_sensor_learn_no_direction() {
    let within_gate: usize = PIECES
        .iter()
        .enumerate()
        .map(|(k, piece)| check_sweep(SENSORS[2], *piece, 27 + k as u64))
        .sum();
    assert!(within_gate >= 2, "{within_gate} jumps within the gate");
}

#[test]
fn a_conveyor_still_learns_its_direction() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (recording, _) = support::write_recording(
        dir.path(),
        "conveyor",
        support::depth_only(SynthOptions {
            conveyor: true,
            pieces: 3,
            camera_yaw_deg: 90.0,
            ..support::aliquot()
        }),
    );
    let (frames, stderr) = measure(&recording);
    assert!(
        stderr.contains("running direction learnt from the belt's motion (3 pieces)"),
        "{stderr}"
    );
    // Along image y the length is the side along the belt, which is also the longer one here.
    let valid: Vec<_> = frames.iter().filter(|f| f["valid"] == true).collect();
    assert!(valid.len() > 10, "{} valid frames", valid.len());
}
