//! The measuring pipeline against ground truth from the synthetic camera: accuracy at both
//! resolutions over yaw, tilt and seed; the edge method against the footprint bias it removes;
//! frames that must be refused; the grid outlier removal against the k-d tree; and the
//! `measure` command's outputs and determinism.

mod support;

use std::collections::HashSet;

use treadgauge::camera::Mode;
use treadgauge::frame::DepthFrame;
use treadgauge::measure::deproject::DisparityModel;
use treadgauge::measure::{Flags, MeasureConfig, Measurement, Measurer, SorMethod};
use treadgauge::synth::SynthOptions;

const BIG: (f64, f64) = (200.28, 150.17);
const ALIQUOT: (f64, f64) = (150.17, 37.00);
const THICKNESS: f64 = 25.98;

/// A static synthetic scene rendered to one depth frame.
fn scene(opts: SynthOptions) -> (SynthOptions, DepthFrame) {
    let depth = support::render_first_frame(&opts);
    (opts, depth)
}

/// The configuration a line with this sensor would have: its disparity model is known.
fn config_for(opts: &SynthOptions) -> MeasureConfig {
    MeasureConfig {
        disparity: Some(DisparityModel {
            baseline_mm: opts.baseline_mm,
            subpixel_steps: opts.subpixel,
            projector: Default::default(),
        }),
        ..MeasureConfig::default()
    }
}

fn measure(opts: &SynthOptions, depth: &DepthFrame, config: MeasureConfig) -> Measurement {
    Measurer::new(&opts.mode.intrinsics(opts.hfov_deg), config)
        .expect("config")
        .measure(depth)
}

#[derive(Default)]
struct Errors(Vec<[f64; 3]>);

impl Errors {
    fn stats(&self, k: usize) -> (f64, f64, f64) {
        let e: Vec<f64> = self.0.iter().map(|x| x[k]).collect();
        let n = e.len() as f64;
        let mean = e.iter().sum::<f64>() / n;
        let sd = (e.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        (mean, sd, e.iter().fold(0.0, |a, x| a.max(x.abs())))
    }

    fn print(&self, label: &str) {
        for (k, name) in ["length", "width", "thickness"].iter().enumerate() {
            let (mean, sd, max) = self.stats(k);
            println!(
                "{label:<28} {name:<9} n {:>3}  mean {mean:+.3}  sd {sd:.3}  max {max:.3} mm",
                self.0.len()
            );
        }
    }
}

/// Measures the piece over seeds, yaws and tilts (up to 5°) at a resolution.
fn sweep(mode: Mode, piece: (f64, f64), seeds: u64, yaws: &[f64], snap: bool) -> (Errors, usize) {
    let mut errors = Errors::default();
    let mut invalid = 0;
    for seed in 0..seeds {
        for (k, &yaw) in yaws.iter().enumerate() {
            let tilt_x = (seed % 6) as f64;
            let tilt_y = -(((seed + k as u64) % 4) as f64);
            let along = ((seed * 7) % 60) as f64 - 30.0;
            let (opts, depth) = scene(SynthOptions {
                mode,
                seed,
                yaw_deg: yaw,
                tilt_x_deg: tilt_x,
                tilt_y_deg: tilt_y,
                along_mm: along,
                length_mm: piece.0,
                width_mm: piece.1,
                thickness_mm: THICKNESS,
                ..SynthOptions::default()
            });
            let config = if snap {
                config_for(&opts)
            } else {
                MeasureConfig::default()
            };
            let m = measure(&opts, &depth, config);
            match (m.length_mm, m.width_mm, m.thickness_mm) {
                (Some(l), Some(w), Some(t)) if m.valid => {
                    errors.0.push([l - piece.0, w - piece.1, t - THICKNESS])
                }
                _ => invalid += 1,
            }
        }
    }
    (errors, invalid)
}

const YAWS: [f64; 7] = [-30.0, -17.0, -6.0, 0.0, 4.0, 15.0, 30.0];

fn check_640(piece: (f64, f64), label: &str) {
    let (errors, invalid) = sweep(Mode::Vga, piece, 20, &YAWS, true);
    errors.print(label);
    assert_eq!(invalid, 0, "every frame of a whole piece is measured");
    for k in 0..2 {
        let (mean, _, max) = errors.stats(k);
        assert!(
            mean.abs() <= 0.5 && max <= 1.0,
            "{label}: dimension {k}: mean {mean:.3}, max {max:.3}"
        );
    }
    let (mean, _, _) = errors.stats(2);
    assert!(mean.abs() <= 0.3, "{label}: thickness mean {mean:.3}");
}

#[test]
fn accuracy_640_big_piece() {
    check_640(BIG, "640x480 200.28 x 150.17");
}

#[test]
fn accuracy_640_aliquot() {
    check_640(ALIQUOT, "640x480 150.17 x 37.00");
}

#[test]
fn accuracy_1280_is_tighter() {
    // One yaw per seed across −30…30° keeps the test short at this resolution.
    for (piece, label) in [
        (BIG, "1280x1024 200.28 x 150.17"),
        (ALIQUOT, "1280x1024 150.17 x 37.00"),
    ] {
        let mut all = Errors::default();
        for seed in 0..20u64 {
            let yaw = -30.0 + 60.0 * seed as f64 / 19.0;
            let (e, invalid) = sweep_one(Mode::Sxga, piece, seed, yaw);
            assert_eq!(invalid, 0);
            all.0.extend(e.0);
        }
        all.print(label);
        for k in 0..2 {
            let (mean, _, max) = all.stats(k);
            assert!(
                mean.abs() <= 0.15 && max <= 0.5,
                "{label}: dimension {k}: mean {mean:.3}, max {max:.3}"
            );
        }
        let (mean, _, max) = all.stats(2);
        assert!(
            mean.abs() <= 0.1 && max <= 0.3,
            "{label}: thickness mean {mean:.3}, max {max:.3}"
        );
    }
}

fn sweep_one(mode: Mode, piece: (f64, f64), seed: u64, yaw: f64) -> (Errors, usize) {
    let mut e = Errors::default();
    let (opts, depth) = scene(SynthOptions {
        mode,
        seed,
        yaw_deg: yaw,
        tilt_x_deg: (seed % 6) as f64,
        tilt_y_deg: -1.0,
        length_mm: piece.0,
        width_mm: piece.1,
        ..SynthOptions::default()
    });
    let m = measure(&opts, &depth, config_for(&opts));
    match (m.length_mm, m.width_mm, m.thickness_mm) {
        (Some(l), Some(w), Some(t)) if m.valid => {
            e.0.push([l - piece.0, w - piece.1, t - THICKNESS]);
            (e, 0)
        }
        _ => (e, 1),
    }
}

#[test]
fn thickness_without_the_disparity_model_still_meets_the_bound() {
    let (errors, invalid) = sweep(Mode::Vga, ALIQUOT, 20, &[-20.0, 0.0, 11.0], false);
    errors.print("640x480 aliquot, no snapping");
    assert_eq!(invalid, 0);
    let (mean, _, _) = errors.stats(2);
    assert!(mean.abs() <= 0.3, "thickness mean {mean:.3}");
}

#[test]
fn edges_remove_the_footprint_bias_of_the_filtered_outline() {
    // The paper's way, a rectangle around the points that survive outlier removal, comes out
    // short by about the stripped outline ring; the edge method does not, at every yaw.
    for yaw in [-25.0, -8.0, 0.0, 12.0, 28.0] {
        let mut edge = Vec::new();
        let mut outline = Vec::new();
        for seed in 0..6 {
            let (opts, depth) = scene(SynthOptions {
                seed,
                yaw_deg: yaw,
                ..support::aliquot()
            });
            let m = measure(&opts, &depth, config_for(&opts));
            let rect = m.min_area_rect_mm.expect("outline rectangle");
            edge.push(m.length_mm.expect("length") - ALIQUOT.0);
            outline.push(rect[0] - ALIQUOT.0);
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        println!(
            "yaw {yaw:>5}: edge method {:+.3} mm, filtered outline {:+.3} mm",
            mean(&edge),
            mean(&outline)
        );
        assert!(
            mean(&edge).abs() < 0.3,
            "yaw {yaw}: edge bias {:.3}",
            mean(&edge)
        );
        assert!(
            mean(&outline) < -1.0,
            "yaw {yaw}: the outline rectangle should be short, got {:.3}",
            mean(&outline)
        );
    }
}

fn expect_invalid(depth: &DepthFrame, opts: &SynthOptions, flag: Flags, what: &str) {
    let m = measure(opts, depth, config_for(opts));
    assert!(!m.valid, "{what}: measured as valid");
    assert!(
        m.flags.contains(flag),
        "{what}: flags {:?}",
        m.flags.names()
    );
    assert!(
        m.length_mm.is_none() && m.width_mm.is_none() && m.quality == 0,
        "{what}"
    );
}

#[test]
fn frames_that_must_not_be_measured_as_whole() {
    let (opts, empty) = scene(SynthOptions {
        pieces: 0,
        debris: 20,
        ..SynthOptions::default()
    });
    expect_invalid(&empty, &opts, Flags::NO_PIECE, "empty belt with debris");

    let mut zeros = empty.clone();
    zeros.data_mut().iter_mut().for_each(|d| *d = 0);
    expect_invalid(&zeros, &opts, Flags::NO_BELT, "all-zero frame");

    let (opts, two) = scene(SynthOptions {
        pieces: 2,
        length_mm: 120.0,
        width_mm: 40.0,
        seed: 3,
        ..SynthOptions::default()
    });
    expect_invalid(&two, &opts, Flags::SEVERAL_PIECES, "two pieces");

    let (opts, cut) = scene(SynthOptions {
        along_mm: 330.0,
        ..SynthOptions::default()
    });
    expect_invalid(
        &cut,
        &opts,
        Flags::PARTLY_OUT_OF_VIEW,
        "piece cut by the image border",
    );

    // A frame of another size than the camera model is refused, not indexed out of bounds.
    let (opts, _) = scene(SynthOptions {
        pieces: 0,
        ..SynthOptions::default()
    });
    let small = DepthFrame::new(10, 10, 1.0, vec![700; 100], 0, 0).expect("10×10 pixels");
    expect_invalid(&small, &opts, Flags::NO_BELT, "frame of the wrong size");
}

#[test]
fn roi_cuts_a_piece_and_excludes_another() {
    let (opts, depth) = scene(support::aliquot());
    // An ROI through the piece: partly out of view.
    let config = MeasureConfig {
        roi: Some(treadgauge::measure::segment::RoiShape::Rect {
            x0: 0,
            y0: 0,
            x1: 320,
            y1: 480,
        }),
        ..config_for(&opts)
    };
    let m = measure(&opts, &depth, config);
    assert!(
        !m.valid && m.flags.contains(Flags::PARTLY_OUT_OF_VIEW),
        "{:?}",
        m.flags.names()
    );
    // An ROI around it: measured.
    let config = MeasureConfig {
        roi: Some(treadgauge::measure::segment::RoiShape::Polygon(vec![
            [150.0, 100.0],
            [500.0, 100.0],
            [500.0, 380.0],
            [150.0, 380.0],
        ])),
        ..config_for(&opts)
    };
    let m = measure(&opts, &depth, config);
    assert!(m.valid, "{:?}", m.flags.names());
}

#[test]
fn grid_outlier_removal_keeps_the_same_points_as_the_kdtree() {
    let mut total = 0usize;
    let mut differ = 0usize;
    for (args, _) in [
        (
            SynthOptions {
                yaw_deg: 17.0,
                seed: 1,
                ..SynthOptions::default()
            },
            "640 big",
        ),
        (
            SynthOptions {
                yaw_deg: -9.0,
                seed: 2,
                ..support::aliquot()
            },
            "640 aliquot",
        ),
        (
            SynthOptions {
                mode: Mode::Sxga,
                yaw_deg: 23.0,
                seed: 3,
                ..support::aliquot()
            },
            "1280 aliquot",
        ),
    ] {
        let (opts, depth) = scene(args);
        let k = opts.mode.intrinsics(opts.hfov_deg);
        let mut grid = Measurer::new(&k, config_for(&opts)).expect("grid");
        let mut tree = Measurer::new(
            &k,
            MeasureConfig {
                sor_method: SorMethod::Kdtree,
                ..config_for(&opts)
            },
        )
        .expect("kdtree");
        let (_, a) = grid.measure_detailed(&depth);
        let (_, b) = tree.measure_detailed(&depth);
        assert_eq!(a.top.len(), b.top.len());
        let key = |p: &nalgebra::Vector3<f64>| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()];
        let kept_a: HashSet<_> = a.top_kept.iter().map(key).collect();
        let kept_b: HashSet<_> = b.top_kept.iter().map(key).collect();
        assert!(
            a.top.len() > kept_a.len() + 100,
            "the filter removes the outline ring"
        );
        total += a.top.len();
        differ += kept_a.symmetric_difference(&kept_b).count();
    }
    let agreement = 1.0 - differ as f64 / total as f64;
    println!(
        "grid vs k-d tree: {differ} of {total} decisions differ ({:.4} % agree)",
        100.0 * agreement
    );
    assert!(agreement >= 0.999);
}

fn run_measure(args: &[&str]) -> (bool, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_treadgauge"))
        .arg("measure")
        .args(args)
        .output()
        .expect("run measure");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn demo() -> String {
    format!("{}/tests/data/demo", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn measure_json_is_deterministic_and_complete() {
    let recipe = format!("{}/config/recipe-aliquot.toml", env!("CARGO_MANIFEST_DIR"));
    let args = [
        demo().as_str(),
        "--json",
        "--no-timings",
        "--recipe",
        recipe.as_str(),
    ]
    .map(str::to_owned);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let (ok_a, a, err_a) = run_measure(&args);
    let (ok_b, b, _) = run_measure(&args);
    assert!(ok_a && ok_b, "{err_a}");
    assert_eq!(a, b, "two runs differ");
    let lines: Vec<serde_json::Value> = a
        .lines()
        .map(|l| serde_json::from_str(l).expect("JSON line"))
        .collect();
    assert_eq!(lines.len(), 41);
    for key in [
        "frame",
        "timestamp_us",
        "valid",
        "length_mm",
        "width_mm",
        "thickness_mm",
        "pass",
        "grades",
        "quality",
        "flags",
    ] {
        assert!(
            lines.iter().all(|l| l.get(key).is_some()),
            "missing `{key}`"
        );
    }
    let valid: Vec<&serde_json::Value> = lines.iter().filter(|l| l["valid"] == true).collect();
    assert_eq!(valid.len(), 28);
    // The third piece is 4 % too long: fails on length, grade 4; the others pass.
    let fails = valid.iter().filter(|l| l["pass"] == false).count();
    assert_eq!(fails, 10);
    assert!(
        valid
            .iter()
            .filter(|l| l["pass"] == false)
            .all(|l| l["grades"]["length"] == 4)
    );

    let (ok, timed, _) = run_measure(&[demo().as_str(), "--json"]);
    assert!(ok);
    let first: serde_json::Value =
        serde_json::from_str(timed.lines().nth(5).expect("line")).expect("JSON");
    assert!(first["elapsed_us"].as_u64().is_some() && first["stages"]["sor_us"].as_u64().is_some());
}

#[test]
fn measure_table_summary_report_and_dump() {
    let dir = tempfile::tempdir().expect("tempdir");
    let report = dir.path().join("report.png");
    let dump = dir.path().join("dump");
    let (ok, out, err) = run_measure(&[
        demo().as_str(),
        "--report",
        report.to_str().expect("utf-8"),
        "--dump",
        dump.to_str().expect("utf-8"),
    ]);
    assert!(ok, "{err}");
    assert!(out.contains("41 frames: 28 valid, 13 invalid"), "{out}");
    assert!(
        out.contains("against truth: 28 frames with a whole piece, 28 measured"),
        "{out}"
    );
    let image = image::open(&report).expect("report decodes");
    // The frame, the depth scale beside it (110 px), two text lines under it (56 px).
    assert_eq!((image.width(), image.height()), (640 + 110, 536));
    for stage in ["belt", "piece", "top", "top_clean"] {
        let path = dump.join(format!("frame_000010_{stage}.ply"));
        let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(bytes.starts_with(b"ply\nformat binary_little_endian 1.0\n"));
    }
    assert!(
        !dump.join("frame_000000_piece.ply").exists(),
        "no piece on the empty belt"
    );
}

#[test]
fn measure_reports_bad_input_clearly() {
    let dir = tempfile::tempdir().expect("tempdir");
    let recipe = dir.path().join("bad.toml");
    std::fs::write(&recipe, "id = 1\n[length]\nnominal_mm = 150\ngrade = 9\n[width]\nnominal_mm = 37\n[thickness]\nnominal_mm = 26\n").expect("write");
    let (ok, _, err) = run_measure(&[demo().as_str(), "--recipe", recipe.to_str().expect("utf-8")]);
    assert!(
        !ok && err.contains("bad.toml") && err.contains("length.grade"),
        "{err}"
    );
    std::fs::write(&recipe, "id = 1\n[length]\nnominal = 150\n").expect("write");
    let (ok, _, err) = run_measure(&[demo().as_str(), "--recipe", recipe.to_str().expect("utf-8")]);
    assert!(
        !ok && err.contains("bad.toml:3:1: ") && err.contains("nominal"),
        "{err}"
    );
    let (ok, _, err) = run_measure(&[demo().as_str(), "--roi", "10,10,5,5"]);
    assert!(!ok && err.contains("--roi"), "{err}");

    // A damaged frame: the others are still measured, the exit status says so.
    let copy = dir.path().join("demo");
    std::fs::create_dir_all(copy.join("depth")).expect("mkdir");
    for entry in std::fs::read_dir(demo())
        .expect("demo")
        .chain(std::fs::read_dir(format!("{}/depth", demo())).expect("depth"))
    {
        let entry = entry.expect("entry");
        if entry.path().is_file() {
            let rel = entry
                .path()
                .strip_prefix(demo())
                .expect("inside")
                .to_owned();
            std::fs::copy(entry.path(), copy.join(rel)).expect("copy");
        }
    }
    std::fs::write(copy.join("depth/000007.png"), b"\x89PNG truncated").expect("damage");
    let (ok, out, err) = run_measure(&[copy.to_str().expect("utf-8"), "--json", "--no-timings"]);
    assert!(!ok, "damage is reported in the exit status");
    assert!(err.contains("depth/000007.png"), "{err}");
    assert_eq!(out.lines().count(), 40, "every other frame is measured");
}

/// Measures `depth` on another thread; `None` when it has not finished within `deadline` (a
/// hang then fails the test instead of stalling the suite; the thread is left behind).
fn measure_within(
    intrinsics: treadgauge::frame::Intrinsics,
    config: MeasureConfig,
    depth: DepthFrame,
    deadline: std::time::Duration,
) -> Option<Measurement> {
    let (done, result) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let measured = Measurer::new(&intrinsics, config)
            .expect("config")
            .measure(&depth);
        let _ = done.send(measured);
    });
    result.recv_timeout(deadline).ok()
}

#[test]
fn extreme_lens_distortion_is_refused_in_bounded_time() {
    // A finite but absurd distortion projects the piece's sides billions of pixels away; the
    // edge search used to walk every scanline in between and never ended.
    let (opts, depth) = scene(support::aliquot());
    for distortion in [
        [1e12, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 1e30],
        [-1e12, 1e12, 1e6, -1e6, 1e300],
    ] {
        let mut intrinsics = opts.mode.intrinsics(opts.hfov_deg);
        intrinsics.distortion = Some(distortion);
        let m = measure_within(
            intrinsics,
            config_for(&opts),
            depth.clone(),
            std::time::Duration::from_secs(60),
        )
        .unwrap_or_else(|| panic!("distortion {distortion:?}: measuring did not end"));
        assert!(
            !m.valid && m.length_mm.is_none() && !m.flags.is_empty(),
            "distortion {distortion:?}: {m:?}"
        );
    }
}
