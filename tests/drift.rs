//! The taught belt and the drift watch: a conveyor on which the camera tilts by 0.5° half-way
//! makes the daemon raise the drift alarm within a few frames, and not before; without the tilt
//! it never does, and the pieces are measured right against the taught belt.

use std::path::{Path, PathBuf};

mod support;

use std::time::Duration;

use treadgauge::belt::{teach, write_reference};
use treadgauge::measure::MeasureConfig;
use treadgauge::synth::SynthOptions;

fn make(dir: &Path, name: &str, scene: SynthOptions) -> (PathBuf, u32) {
    let (out, summary) = support::write_recording(dir, name, scene);
    (out, summary.frames)
}

/// Four aliquots on the conveyor.
fn belt() -> SynthOptions {
    support::depth_only(SynthOptions {
        conveyor: true,
        fps: 10.0,
        speed_mm_s: 500.0,
        gap_mm: 350.0,
        pieces: 4,
        ..support::aliquot()
    })
}

/// The empty belt, for teaching.
fn empty_belt(frames: u32) -> SynthOptions {
    support::depth_only(SynthOptions {
        pieces: 0,
        frames: Some(frames),
        ..SynthOptions::default()
    })
}

/// Runs the daemon over a recording with the taught belt; returns the frame the drift alarm
/// was raised at, the diagnostics registers, and the pieces published.
async fn run(
    dir: &Path,
    recording: &Path,
    frames: u32,
) -> (
    Option<u64>,
    Vec<u16>,
    Vec<treadgauge::daemon::PublishedPiece>,
) {
    support::write_file(
        dir,
        "recipe.toml",
        "[length]\nnominal_mm = 150.17\n[width]\nnominal_mm = 37\n[thickness]\nnominal_mm = 25.98\n",
    );
    let config = support::write_file(
        dir,
        "drift.toml",
        &format!(
            "recipe = \"recipe.toml\"\nbelt_reference = \"belt.toml\"\n[drift]\nevery_frames = 2\n\
             [replay]\nrecording = \"{}\"\npace = \"fast\"\nloop = false\n[plc]\nbind = \"127.0.0.1:0\"\n",
            recording.display()
        ),
    );
    let loaded = treadgauge::config::DaemonConfig::load(&config).expect("config");
    assert!(
        loaded.measure.settings.belt_plane.is_some(),
        "the taught plane is the belt"
    );
    let daemon = support::start_daemon(&config, support::replay_once()).await;
    let mut results = daemon.subscribe();
    support::wait_for_frames(&daemon, u64::from(frames), Duration::from_secs(60)).await;
    let drift = daemon.line().with(|line| line.drift_frame());
    let diag = daemon.line().with(|line| {
        treadgauge::plc::map::input_registers(line, treadgauge::plc::map::WordOrder::Abcd, 0)
            .to_vec()
    });
    daemon.shutdown().await;
    let mut pieces = Vec::new();
    while let Ok(p) = results.try_recv() {
        pieces.push(p);
    }
    (drift, diag, pieces)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_tilted_camera_raises_the_alarm_within_a_few_frames_and_not_before() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (empty, _) = make(dir.path(), "empty", empty_belt(6));
    let reference = teach(&empty, &MeasureConfig::default(), 5).expect("teach");
    assert_eq!(reference.frames, 5);
    assert!(reference.cloud.len() > 1000);
    write_reference(&dir.path().join("belt.toml"), &reference).expect("write");

    let (steady, frames) = make(dir.path(), "steady", belt());
    let (drift, diag, pieces) = run(dir.path(), &steady, frames).await;
    assert_eq!(drift, None, "no drift, no alarm");
    assert_eq!((diag[1], diag[102]), (0, 0));
    assert_eq!(pieces.len(), 4);
    for p in &pieces {
        let [l, w, t] = p.dimensions.expect("measured").into_array();
        assert!(
            (l - 150.17).abs() < 1.0 && (w - 37.0).abs() < 1.0 && (t - 25.98).abs() < 0.3,
            "{l} {w} {t}"
        );
    }

    let tilted_scene = SynthOptions {
        tilt_change_frame: Some(30),
        tilt_change_deg: 0.5,
        ..belt()
    };
    let (tilted, frames) = make(dir.path(), "tilted", tilted_scene);
    let (drift, diag, _) = run(dir.path(), &tilted, frames).await;
    let at = drift.expect("the alarm is raised");
    println!("tilt at frame 30, alarm at frame {at}");
    assert!((30..=36).contains(&at), "raised at frame {at}");
    assert_eq!(diag[1], 2, "device_state: out of spec");
    assert_eq!(diag[102], 6, "error_code: drift");
}

#[test]
fn taught_belt_measures_at_least_as_well_including_a_piece_over_half_the_view() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (empty, _) = make(dir.path(), "empty", empty_belt(4));
    let sensor = treadgauge::measure::deproject::DisparityModel {
        baseline_mm: 75.0,
        subpixel_steps: 8,
        projector: Default::default(),
    };
    let untaught = MeasureConfig {
        disparity: Some(sensor),
        ..MeasureConfig::default()
    };
    // Taught with the measuring configuration itself, so the plane sees the same snapped depth.
    let reference = teach(&empty, &untaught, 3).expect("teach");
    let taught = MeasureConfig {
        belt_plane: Some(reference.plane),
        ..untaught.clone()
    };
    let measure = |opts: &SynthOptions, config: &MeasureConfig| -> Option<[f64; 3]> {
        let depth = support::render_first_frame(opts);
        let m = treadgauge::measure::Measurer::new(
            &opts.mode.intrinsics(opts.hfov_deg),
            config.clone(),
        )
        .expect("config")
        .measure(&depth);
        m.length_mm
            .zip(m.width_mm)
            .zip(m.thickness_mm)
            .map(|((l, w), t)| [l, w, t])
    };
    let truth = [150.17, 37.0, 25.98];
    let mut errors = [[0.0f64; 3]; 2];
    let seeds = 6;
    for seed in 0..seeds {
        let args = SynthOptions {
            seed: u64::try_from(seed).expect("seed"),
            yaw_deg: f64::from(-25 + 10 * seed),
            ..support::aliquot()
        };
        for (k, config) in [&untaught, &taught].into_iter().enumerate() {
            let got = measure(&args, config).unwrap_or_else(|| panic!("{args:?}: not measured"));
            for d in 0..3 {
                errors[k][d] += (got[d] - truth[d]).abs() / f64::from(seeds);
            }
        }
    }
    println!(
        "aliquots, mean |error| (L, W, T) untaught {:.3?}, taught {:.3?}",
        errors[0], errors[1]
    );
    for d in 0..3 {
        assert!(
            errors[1][d] <= errors[0][d] + 0.005,
            "taught is worse in dimension {d}: {errors:?}"
        );
    }
    // A 600 × 440 mm piece covers 57 % of the view, so its top is the largest plane. The taught
    // belt measures it right; so does the search, because it takes the farthest large plane
    // (a search for the largest would take the top for the belt).
    let big = &SynthOptions {
        length_mm: 600.0,
        width_mm: 440.0,
        yaw_deg: 1.0,
        ..SynthOptions::default()
    };
    let error = |got: Option<[f64; 3]>| {
        got.map(|g| {
            (g[0] - 600.0)
                .abs()
                .max((g[1] - 440.0).abs())
                .max((g[2] - 25.98).abs())
        })
    };
    let (without, with) = (error(measure(big, &untaught)), error(measure(big, &taught)));
    println!("600 x 440 mm piece: largest error untaught {without:?} mm, taught {with:?} mm");
    assert!(with.is_some_and(|e| e < 1.0), "taught: {with:?}");
    assert!(without.is_some_and(|e| e < 1.0), "untaught: {without:?}");
}
