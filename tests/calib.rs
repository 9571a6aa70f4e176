//! Calibration against OpenCV's published figures on its sample stereo set, corner accuracy on
//! rendered boards with known corners, corner retention with and without bad corners, the
//! `calibrate` command, and a calibration file's effect on `measure`.

use std::path::{Path, PathBuf};
use std::process::Command;

use nalgebra::{Rotation3, Vector3};
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use treadgauge::calib::board::{Board, find_corners, match_labelling};
use treadgauge::calib::camera::CameraModel;
use treadgauge::calib::file::{CalibrationFile, CameraSection, FORMAT, RetentionSection};
use treadgauge::calib::mono::{self, Correspondences, FreeParams};
use treadgauge::calib::retention::{CameraViews, Retention, SearchParams, Selection};
use treadgauge::calib::stereo;
use treadgauge::calib::subpix::SubpixParams;
use treadgauge::cli::measure::{self, MeasureOptions};
use treadgauge::synth::{self, SynthOptions};

const NUMBERS: [u32; 13] = [1, 2, 3, 4, 5, 6, 7, 8, 9, 11, 12, 13, 14];

fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/opencv-stereo")
}

fn board() -> Board {
    Board {
        cols: 9,
        rows: 6,
        square_mm: 1.0,
    }
}

/// Every view of one side, or the panic naming the image whose board was not found.
fn opencv_views(side: &str) -> Vec<Correspondences> {
    NUMBERS
        .iter()
        .map(|n| {
            let path = data_dir().join(format!("{side}{n:02}.jpg"));
            let image = image::open(&path)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
                .to_luma8();
            let corners = find_corners(&image, &board(), &SubpixParams::default())
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            Correspondences {
                object: board().object_points(),
                image: corners,
            }
        })
        .collect()
}

fn opencv_pair() -> (Vec<Correspondences>, Vec<Correspondences>) {
    let left = opencv_views("left");
    let right = opencv_views("right")
        .into_iter()
        .zip(&left)
        .map(|(r, l)| Correspondences {
            image: match_labelling(&l.image, r.image, &board()),
            object: r.object,
        })
        .collect();
    (left, right)
}

fn within(value: f64, reference: f64, fraction: f64) -> bool {
    (value / reference - 1.0).abs() <= fraction
}

#[test]
fn opencv_sample_set_matches_opencvs_figures() {
    let (left, right) = opencv_pair();
    assert_eq!((left.len(), right.len()), (13, 13), "all 26 boards found");
    let l = mono::calibrate(&left, 640, 480, FreeParams::default(), None).expect("left");
    let r = mono::calibrate(&right, 640, 480, FreeParams::default(), None).expect("right");
    let pair = stereo::calibrate(&left, &right, &l.model, &r.model, &l.poses, &r.poses);
    let m = l.model;
    println!(
        "left rms {:.4} fx {:.3} fy {:.3} cx {:.3} cy {:.3}; right rms {:.4}; stereo rms {:.4}, T {:?}",
        l.rms_px, m.fx, m.fy, m.cx, m.cy, r.rms_px, pair.rms_px, pair.left_to_right.translation
    );
    // OpenCV 4.x: calibrateCamera with default flags after cornerSubPix, then stereoCalibrate
    // with CALIB_FIX_INTRINSIC.
    assert!(within(l.rms_px, 0.196, 0.03), "left rms {}", l.rms_px);
    assert!(within(r.rms_px, 0.208, 0.03), "right rms {}", r.rms_px);
    assert!(
        within(pair.rms_px, 0.218, 0.03),
        "stereo rms {}",
        pair.rms_px
    );
    for (value, reference) in [
        (m.fx, 532.79),
        (m.fy, 532.91),
        (m.cx, 342.48),
        (m.cy, 233.91),
    ] {
        assert!(within(value, reference, 0.005), "{value} vs {reference}");
    }
    // The sample's cameras sit side by side about 3.3 squares apart, nearly parallel.
    assert!((pair.left_to_right.translation.x + 3.33).abs() < 0.05);
    assert!(pair.left_to_right.rotation.norm().to_degrees() < 1.0);
}

/// A board rendered through a pinhole camera: area-sampled, Gaussian blur, noise.
struct Rendered {
    pixels: image::GrayImage,
    corners: Vec<[f64; 2]>,
}

fn render_board(
    rotation: Rotation3<f64>,
    translation: Vector3<f64>,
    blur: f64,
    noise: f64,
    seed: u64,
) -> Rendered {
    let (w, h) = (640u32, 480u32);
    let (f, cx, cy) = (520.0, 319.5, 239.5);
    let square = 30.0;
    let rt = rotation.inverse();
    let board_t = rt * translation;
    let shade = |u: f64, v: f64| -> f64 {
        let d = rt * Vector3::new((u - cx) / f, (v - cy) / f, 1.0);
        let lambda = board_t.z / d.z;
        let p = d * lambda - board_t;
        let (i, j) = ((p.x / square).floor(), (p.y / square).floor());
        let inside = (-1.0..=8.0).contains(&i) && (-1.0..=5.0).contains(&j);
        if !inside {
            200.0
        } else if (i + j).rem_euclid(2.0) == 0.0 {
            30.0
        } else {
            220.0
        }
    };
    let mut plane = vec![0.0; (w * h) as usize];
    for y in 0..h {
        for x in 0..w {
            // 16 × 16 samples where the pixel straddles an edge (4 × 4 would quantise an edge's
            // position to a quarter pixel), one where its corners and centre agree.
            let (fx, fy) = (f64::from(x), f64::from(y));
            let probes = [
                shade(fx, fy),
                shade(fx - 0.5, fy - 0.5),
                shade(fx + 0.5, fy - 0.5),
                shade(fx - 0.5, fy + 0.5),
                shade(fx + 0.5, fy + 0.5),
            ];
            let sum = if probes.iter().all(|p| *p == probes[0]) {
                probes[0] * 256.0
            } else {
                (0..256)
                    .map(|k| {
                        let (sx, sy) = (f64::from(k % 16), f64::from(k / 16));
                        shade(fx - 0.5 + (sx + 0.5) / 16.0, fy - 0.5 + (sy + 0.5) / 16.0)
                    })
                    .sum()
            };
            plane[(y * w + x) as usize] = sum / 256.0;
        }
    }
    let radius = (3.0 * blur).ceil() as i64;
    let kernel: Vec<f64> = (-radius..=radius)
        .map(|k| (-(k as f64).powi(2) / (2.0 * blur * blur)).exp())
        .collect();
    let total: f64 = kernel.iter().sum();
    let blur_pass = |src: &[f64], horizontal: bool| -> Vec<f64> {
        let mut out = vec![0.0; src.len()];
        for y in 0..h as i64 {
            for x in 0..w as i64 {
                let mut acc = 0.0;
                for (k, weight) in kernel.iter().enumerate() {
                    let o = k as i64 - radius;
                    let (sx, sy) = if horizontal {
                        ((x + o).clamp(0, w as i64 - 1), y)
                    } else {
                        (x, (y + o).clamp(0, h as i64 - 1))
                    };
                    acc += weight * src[(sy * w as i64 + sx) as usize];
                }
                out[(y * w as i64 + x) as usize] = acc / total;
            }
        }
        out
    };
    let blurred = blur_pass(&blur_pass(&plane, true), false);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let gauss = Normal::new(0.0, noise).expect("a valid sigma");
    let pixels = image::GrayImage::from_fn(w, h, |x, y| {
        let v = blurred[(y * w + x) as usize] + gauss.sample(&mut rng);
        image::Luma([v.round().clamp(0.0, 255.0) as u8])
    });
    let corners = (0..6)
        .flat_map(|j| (0..9).map(move |i| (i, j)))
        .map(|(i, j)| {
            let p = rotation * Vector3::new(f64::from(i) * square, f64::from(j) * square, 0.0)
                + translation;
            [f * p.x / p.z + cx, f * p.y / p.z + cy]
        })
        .collect();
    Rendered { pixels, corners }
}

#[test]
fn corners_of_rendered_boards_are_found_within_a_tenth_of_a_pixel() {
    let poses = [
        (
            Rotation3::from_euler_angles(0.0, 0.0, 0.05),
            Vector3::new(-130.0, -80.0, 520.0),
        ),
        (
            Rotation3::from_euler_angles(0.45, -0.3, 0.2),
            Vector3::new(-120.0, -60.0, 560.0),
        ),
        (
            Rotation3::from_euler_angles(-0.35, 0.5, -0.4),
            Vector3::new(-110.0, -50.0, 600.0),
        ),
        (
            Rotation3::from_euler_angles(0.2, 0.15, 1.4),
            Vector3::new(60.0, -140.0, 540.0),
        ),
    ];
    let mut worst: f64 = 0.0;
    let mut count = 0;
    for (n, (rotation, translation)) in poses.iter().enumerate() {
        for (blur, noise) in [(0.7, 0.0), (1.5, 0.0), (0.7, 2.0), (1.5, 2.0), (1.5, 4.0)] {
            let rendered = render_board(*rotation, *translation, blur, noise, n as u64);
            let found = find_corners(&rendered.pixels, &board(), &SubpixParams::default())
                .unwrap_or_else(|e| panic!("pose {n}, blur {blur}: {e}"));
            assert_eq!(found.len(), 54);
            let mut case_worst: f64 = 0.0;
            for truth in &rendered.corners {
                let nearest = found
                    .iter()
                    .map(|p| ((p[0] - truth[0]).powi(2) + (p[1] - truth[1]).powi(2)).sqrt())
                    .fold(f64::INFINITY, f64::min);
                case_worst = case_worst.max(nearest);
            }
            println!("pose {n}, blur σ {blur} px, noise σ {noise} grey: worst {case_worst:.4} px");
            // Noise σ 4 grey levels on a 190-level step, blurred: noise-limited, not biased.
            let bound = if noise > 2.0 { 0.25 } else { 0.1 };
            assert!(
                case_worst < bound,
                "pose {n}, blur {blur}, noise {noise}: {case_worst} px"
            );
            worst = worst.max(case_worst);
            count += 54;
        }
    }
    println!("{count} corners on 20 rendered boards: worst error {worst:.4} px");
}

fn left_camera(views: Vec<Correspondences>) -> CameraViews {
    CameraViews {
        views,
        width: 640,
        height: 480,
    }
}

fn scan_only() -> SearchParams {
    SearchParams {
        nsga: false,
        ..SearchParams::default()
    }
}

#[test]
fn retention_drops_shifted_corners_and_keeps_clean_data_whole() {
    let clean = left_camera(opencv_views("left"));
    let retention = Retention::new(&clean, None, FreeParams::default()).expect("calibrates");
    let report = retention.search(&scan_only()).expect("scan");
    assert_eq!(retention.gross_errors, 0);
    assert_eq!(report.chosen.r, 1.0, "clean data: keep every corner");
    // The paper's figure falls all the way down; the all-corner figure is lowest at r = 1.
    let kept: Vec<f64> = report.scan.iter().map(|p| p.left.kept_px).collect();
    assert!(
        kept.windows(2).all(|w| w[0] <= w[1] + 1e-12),
        "kept RMS rises with r"
    );
    let at_one = report.scan.last().expect("r = 1").left.all_px;
    assert!(report.scan.iter().all(|p| p.left.all_px >= at_one - 1e-9));

    // Five corners in five views shifted by 5 px.
    let mut corrupted = clean.clone();
    let picks = [(0, 10), (3, 20), (5, 33), (8, 40), (11, 5)];
    for &(v, k) in &picks {
        corrupted.views[v].image[k][0] += 4.0;
        corrupted.views[v].image[k][1] -= 3.0;
    }
    let retention = Retention::new(&corrupted, None, FreeParams::default()).expect("calibrates");
    let report = retention.search(&scan_only()).expect("scan");
    assert_eq!(retention.gross_errors, 5);
    let mask = retention.keep_mask(report.chosen.dropped);
    println!(
        "corrupted: chosen r {:.2} ({} dropped), inlier RMS {:.4} px vs {:.4} at r = 1; all-corner {:.4} vs {:.4}",
        report.chosen.r,
        report.chosen.dropped,
        report.chosen.left.inliers_px,
        report.scan.last().map_or(0.0, |p| p.left.inliers_px),
        report.chosen.left.all_px,
        report.scan.last().map_or(0.0, |p| p.left.all_px),
    );
    assert!(
        (0.95..1.0).contains(&report.chosen.r),
        "best just below 100 %: {}",
        report.chosen.r
    );
    assert!(
        picks.iter().all(|&(v, k)| !mask[v][k]),
        "every shifted corner dropped"
    );
    assert!(
        report.chosen.left.inliers_px < 0.2,
        "back to the clean level"
    );
    let at_one = report.scan.last().expect("r = 1");
    assert!(at_one.left.inliers_px > report.chosen.left.inliers_px * 1.05);
    // The all-corner RMS still prefers r = 1, which is why it cannot choose.
    assert!(
        report
            .scan
            .iter()
            .all(|p| p.left.all_px >= at_one.left.all_px - 1e-9)
    );
}

#[test]
fn nsga_on_the_sample_pair_agrees_with_the_dense_scan() {
    let (left, right) = opencv_pair();
    let (left, right) = (left_camera(left), left_camera(right));
    let retention = Retention::new(&left, Some(&right), FreeParams::default()).expect("calibrates");
    for selection in [Selection::Inliers, Selection::Kept] {
        let report = retention
            .search(&SearchParams {
                selection,
                ..SearchParams::default()
            })
            .expect("search");
        let best_in_scan = report
            .scan
            .iter()
            .min_by(|a, b| {
                let s = |p: &treadgauge::calib::retention::RetentionPoint| match selection {
                    Selection::Inliers => p.stereo.map_or(f64::INFINITY, |s| s.inliers_px),
                    Selection::Kept => p.stereo.map_or(f64::INFINITY, |s| s.kept_px),
                };
                s(a).total_cmp(&s(b))
            })
            .expect("a scan");
        println!(
            "{selection:?}: NSGA-II front {} points r {:?}…{:?}, scan front {} points; chosen r {:.2}",
            report.nsga_front.len(),
            report.nsga_front.first(),
            report.nsga_front.last(),
            report.scan_front.len(),
            report.chosen.r
        );
        assert_eq!(
            report.chosen.r, best_in_scan.r,
            "NSGA-II finds the scan's best stereo point"
        );
        for r in &report.nsga_front {
            assert!(
                report.scan_front.iter().any(|s| (s - r).abs() < 1e-9),
                "NSGA-II point r = {r} is not on the exact front"
            );
        }
        match selection {
            Selection::Inliers => assert_eq!(report.chosen.r, 1.0),
            Selection::Kept => {
                assert_eq!(report.chosen.r, 0.5, "the paper's figure drops all it may")
            }
        }
    }
}

/// Equal JSON, numbers to 1e-12 relative (text round trips may move the last digit).
fn same(a: &serde_json::Value, b: &serde_json::Value) -> bool {
    use serde_json::Value;
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => match (x.as_f64(), y.as_f64()) {
            (Some(x), Some(y)) => (x - y).abs() <= 1e-12 * x.abs().max(y.abs()).max(1.0),
            _ => x == y,
        },
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(p, q)| same(p, q))
        }
        (Value::Object(x), Value::Object(y)) => {
            x.len() == y.len() && x.iter().all(|(k, v)| y.get(k).is_some_and(|w| same(v, w)))
        }
        _ => a == b,
    }
}

fn treadgauge() -> Command {
    Command::new(env!("CARGO_BIN_EXE_treadgauge"))
}

fn camera(
    width: u32,
    height: u32,
    k: &treadgauge::frame::Intrinsics,
    dist: [f64; 5],
) -> CameraSection {
    let model = CameraModel {
        fx: k.fx,
        fy: k.fy,
        cx: k.cx,
        cy: k.cy,
        dist,
    };
    CameraSection {
        intrinsics: model.intrinsics(width, height),
        rms_px: 0.0,
    }
}

fn calibration_file(left: CameraSection) -> CalibrationFile {
    CalibrationFile {
        format: FORMAT.to_owned(),
        version: 1,
        board: "9x6".to_owned(),
        square_mm: 36.0,
        views: 0,
        corners: 0,
        left,
        right: None,
        stereo: None,
        retention: RetentionSection {
            mode: "off".to_owned(),
            selection: "inliers".to_owned(),
            r: 1.0,
            dropped: 0,
            gross_errors: 0,
            rms_kept_px: 0.0,
            rms_all_px: 0.0,
            rms_inliers_px: 0.0,
            stereo_rms_kept_px: None,
            stereo_rms_all_px: None,
            stereo_rms_inliers_px: None,
        },
    }
}

#[test]
fn measure_is_right_on_a_distorting_lens_only_with_the_calibration() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let recording = dir.path().join("distorted");
    let dist = [-0.12, 0.05, 0.001, -0.0005, 0.0];
    let options = SynthOptions {
        out: recording.clone(),
        frames: Some(3),
        no_color: true,
        distortion: Some([-0.12, 0.05, 0.001, -0.0005, 0.0]),
        along_mm: 80.0,
        across_mm: 50.0,
        ..SynthOptions::default()
    };
    synth::generate(&options).expect("synth");
    // A camera that reports a bare pinhole: the recording forgets its lens.
    let session = recording.join("session.toml");
    let text = std::fs::read_to_string(&session).expect("session.toml");
    assert!(text.contains("distortion = "), "synth recorded the lens");
    let bare: String = text
        .lines()
        .filter(|l| !l.starts_with("distortion = "))
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(&session, bare).expect("rewrite");
    let k = options.intrinsics();
    let calib = dir.path().join("calib.toml");
    calibration_file(camera(640, 480, &k, dist))
        .save(&calib)
        .expect("write");

    let measure = |calibration: Option<PathBuf>| {
        let mut opts = MeasureOptions::for_recording(&recording, None);
        opts.calibration = calibration;
        measure::run(&opts, &mut std::io::sink()).expect("measure")
    };
    let bare = measure(None);
    let calibrated = measure(Some(calib.clone()));
    println!(
        "pinhole only: L {:+.3} W {:+.3} T {:+.3} mm; with the calibration: L {:+.3} W {:+.3} T {:+.3} mm",
        bare.length.mean(),
        bare.width.mean(),
        bare.thickness.mean(),
        calibrated.length.mean(),
        calibrated.width.mean(),
        calibrated.thickness.mean()
    );
    assert_eq!((bare.valid, calibrated.valid), (3, 3));
    assert!(bare.length.mean().abs() > 1.5 && bare.width.mean().abs() > 1.0);
    assert!(calibrated.length.mean().abs() < 0.4 && calibrated.width.mean().abs() < 0.2);
    assert!(calibrated.thickness.mean().abs() < 0.05);

    // A calibration for another image size is refused by name.
    let wrong = dir.path().join("wrong.toml");
    calibration_file(camera(1280, 1024, &k, dist))
        .save(&wrong)
        .expect("write");
    let output = treadgauge()
        .args([
            "measure",
            recording.to_str().unwrap_or_default(),
            "--calibration",
        ])
        .arg(&wrong)
        .output()
        .expect("runs");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    assert!(
        stderr.contains("wrong.toml") && stderr.contains("1280x1024") && stderr.contains("640x480"),
        "{stderr}"
    );
}

#[test]
fn the_calibrate_command_writes_what_it_reports() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let out = dir.path().join("pair.toml");
    let plot = dir.path().join("retention.png");
    let data = data_dir();
    let output = treadgauge()
        .args(["calibrate", "--board", "9x6", "--square-mm", "25", "--json"])
        .arg("--left")
        .arg(data.join("left*.jpg"))
        .arg("--right")
        .arg(data.join("right*.jpg"))
        .arg("--out")
        .arg(&out)
        .arg("--plot")
        .arg(&plot)
        .output()
        .expect("runs");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_slice(&output.stdout).expect("one JSON object");
    assert_eq!(summary["views"], 13);
    assert_eq!(summary["corners"], 702);
    for camera in ["left", "right"] {
        for field in ["rms_px", "fx", "fy", "cx", "cy"] {
            assert!(summary[camera][field].is_f64(), "{camera}.{field}");
        }
        assert_eq!(summary[camera]["dist"].as_array().map(Vec::len), Some(5));
    }
    assert!(summary["stereo"]["rms_px"].is_f64());
    assert_eq!(
        summary["stereo"]["rotation"].as_array().map(Vec::len),
        Some(3)
    );
    // Translations are in the board's unit: 3.33 squares of 25 mm.
    let tx = summary["stereo"]["translation"][0]
        .as_f64()
        .unwrap_or_default();
    assert!((tx + 83.2).abs() < 1.5, "{tx}");
    for field in ["r", "rms_kept_px", "rms_all_px"] {
        assert!(summary["retention"][field].is_f64(), "retention.{field}");
    }
    let file = CalibrationFile::load(&out).expect("the written file loads");
    let (colour, to_colour) = file.color_alignment().expect("a pair aligns colour");
    assert!((colour.fx - summary["right"]["fx"].as_f64().unwrap_or_default()).abs() < 1e-9);
    assert!((to_colour.translation.x - tx).abs() < 1e-9);
    assert!(
        same(&serde_json::to_value(&file).expect("json"), &summary),
        "the file holds what --json printed"
    );
    let png = image::open(&plot).expect("the plot is a PNG");
    assert!(png.width() > 400 && png.height() > 300);

    // Clear refusals.
    let run = |args: &[&str]| {
        let o = treadgauge()
            .arg("calibrate")
            .args(args)
            .output()
            .expect("runs");
        assert!(!o.status.success(), "{args:?} should fail");
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let nothing = dir.path().join("none-*.png");
    assert!(run(&["--images", nothing.to_str().unwrap_or_default()]).contains("matches no files"));
    assert!(run(&["--board", "9", "--images", "x"]).contains("COLSxROWS"));
    let few = data.join("left0[12].jpg");
    assert!(run(&["--images", few.to_str().unwrap_or_default()]).contains("at least 3 views"));
    let text = std::fs::read_to_string(&out)
        .expect("read")
        .replace("treadgauge-calibration", "x");
    std::fs::write(&out, text).expect("write");
    let err = CalibrationFile::load(&out).expect_err("a wrong format");
    assert!(
        err.to_string().contains("pair.toml") && err.to_string().contains("format"),
        "{err}"
    );
}

#[test]
fn the_daemon_configuration_takes_a_calibration_and_checks_its_size() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let demo = root.join("tests/data/demo");
    let recipe = root.join("config/recipe-aliquot.toml");
    let recorded = treadgauge::recording::Recording::open(&demo)
        .expect("the demo")
        .intrinsics();
    let dist = [-0.05, 0.01, 0.0, 0.0, 0.0];
    calibration_file(camera(640, 480, &recorded, dist))
        .save(&dir.path().join("calib.toml"))
        .expect("write");
    calibration_file(camera(1280, 1024, &recorded, dist))
        .save(&dir.path().join("sxga.toml"))
        .expect("write");
    let config = |calibration: &str| {
        let path = dir.path().join(format!("{calibration}.conf.toml"));
        std::fs::write(
            &path,
            format!(
                "recipe = {recipe:?}\ncalibration = \"{calibration}.toml\"\n[replay]\nrecording = {demo:?}\n"
            ),
        )
        .expect("write");
        path
    };
    let loaded = treadgauge::config::DaemonConfig::load(&config("calib")).expect("loads");
    assert_eq!(loaded.measure.intrinsics.distortion, Some(dist));
    let err = treadgauge::config::DaemonConfig::load(&config("sxga")).expect_err("wrong size");
    assert!(
        err.to_string().contains("sxga.toml") && err.to_string().contains("1280x1024"),
        "{err}"
    );
    let err = treadgauge::config::DaemonConfig::load(&config("missing")).expect_err("no file");
    assert!(err.to_string().contains("missing.toml"), "{err}");
}
