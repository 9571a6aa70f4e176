//! The speckle sensor against theory: depth noise growing as z², the projector shadow's width
//! from the baseline, holes over the shadow, edge spill whose sign follows the albedo contrast,
//! and recordings (conveyor, 1280×1024 with true depth) that `measure` reads. Determinism too.

use std::process::Command;

use treadgauge::recording::Recording;
use treadgauge::synth::speckle::{self, SpeckleFrame};
use treadgauge::synth::{self, FrameRenderer, SensorKind, SynthOptions};

/// A flat-on speckle scene: no tilt, so belt and top each lie at one depth.
fn flat(overrides: SynthOptions) -> SynthOptions {
    SynthOptions {
        sensor_kind: SensorKind::Speckle,
        tilt_x_deg: 0.0,
        tilt_y_deg: 0.0,
        no_color: true,
        ..overrides
    }
}

fn render(opts: &SynthOptions) -> SpeckleFrame {
    let (layout, debris) = opts.layout().expect("layout");
    let scene = FrameRenderer::new(opts).scene(&layout, &debris, 0);
    let device = speckle::SpeckleDevice::new(opts.speckle(), &opts.intrinsics(), opts.seed);
    speckle::render(&scene, &device, &mut synth::frame_rng(opts.seed, 0))
}

/// Least-squares slope of y on x.
fn slope(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    let (mx, my) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), (x, y)| (a + x / n, b + y / n));
    let sxy: f64 = points.iter().map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = points.iter().map(|(x, _)| (x - mx) * (x - mx)).sum();
    sxy / sxx
}

#[test]
fn plane_depth_noise_grows_as_z_squared() {
    let mut points = Vec::new();
    for distance_mm in [500.0, 700.0, 1000.0, 1400.0] {
        // A tilted plane, so that its disparity sweeps every sub-pixel phase.
        let opts = SynthOptions {
            distance_mm,
            pieces: 0,
            unit_mm: 0.1,
            tilt_x_deg: 4.0,
            tilt_y_deg: 3.0,
            ..flat(SynthOptions::default())
        };
        let frame = render(&opts);
        let (w, h) = opts.mode.size();
        let (w, h) = (w as usize, h as usize);
        let errors: Vec<f64> = (h / 4..3 * h / 4)
            .flat_map(|y| (w / 4..3 * w / 4).map(move |x| y * w + x))
            .filter(|&i| frame.rendered.depth[i] > 0)
            .map(|i| {
                f64::from(frame.rendered.depth[i]) * 0.1
                    - f64::from(frame.rendered.true_depth_mm[i])
            })
            .collect();
        assert!(
            errors.len() > w * h / 8,
            "{distance_mm} mm: too few valid pixels"
        );
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        let sd =
            (errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / errors.len() as f64).sqrt();
        println!("plane at {distance_mm} mm: depth error mean {mean:+.3} mm, sd {sd:.3} mm");
        points.push((distance_mm.ln(), sd.ln()));
    }
    let exponent = slope(&points);
    println!("depth noise ∝ z^{exponent:.2}");
    assert!(
        (exponent - 2.0).abs() <= 0.35,
        "depth noise grows as z^{exponent:.2}, theory z²"
    );
}

/// A block centred in the view, with the projector on the right: its shadow falls left.
fn block_scene(thickness_mm: f64, albedo_belt: f64, albedo_rubber: f64) -> SynthOptions {
    flat(SynthOptions {
        thickness_mm,
        albedo_belt,
        albedo_rubber,
        length_mm: 200.0,
        width_mm: 150.0,
        ..SynthOptions::default()
    })
}

#[test]
fn shadow_width_follows_the_baseline_and_is_all_holes() {
    let thickness_mm = 60.0;
    let opts = block_scene(thickness_mm, 0.5, 0.2);
    let frame = render(&opts);
    let k = opts.intrinsics();
    let (w, h) = (k.width as usize, k.height as usize);
    let z_belt = opts.distance_mm;
    let z_top = opts.distance_mm - thickness_mm;
    let theory = k.fx * opts.baseline_mm * (1.0 / z_top - 1.0 / z_belt);
    let top = |i: usize| frame.rendered.surfaces[i] == 1;
    let (mut widths, mut shadow, mut shadow_holes) = (Vec::new(), 0usize, 0usize);
    for y in h / 2 - 40..h / 2 + 40 {
        let row = y * w;
        let Some(edge) = (0..w).find(|&x| top(row + x)) else {
            panic!("row {y} does not see the block");
        };
        // The unlit run on the belt just left of the top's left edge.
        let run = (0..edge).rev().take_while(|&x| !frame.lit[row + x]).count();
        widths.push(run as f64);
        for i in row..row + w {
            if !frame.lit[i] && frame.rendered.true_depth_mm[i] > 0.0 {
                shadow += 1;
                shadow_holes += usize::from(frame.rendered.depth[i] == 0);
            }
        }
    }
    let mean = widths.iter().sum::<f64>() / widths.len() as f64;
    println!("shadow width {mean:.2} px, theory f·b·(1/z_top − 1/z_belt) = {theory:.2} px");
    for width in &widths {
        assert!(
            (width - theory).abs() <= 1.0,
            "a row's shadow is {width} px, theory {theory:.2}"
        );
    }
    let coverage = shadow_holes as f64 / shadow as f64;
    println!(
        "holes cover {:.1} % of the {shadow} shadow pixels",
        100.0 * coverage
    );
    assert!(
        coverage >= 0.95,
        "holes cover {:.1} % of the shadow",
        100.0 * coverage
    );
}

/// How far the top face's depth reaches past its true edge, pixels (outward positive), on the
/// left (shadow side), right, up and down sides, averaged over the middle rows and columns.
fn edge_spill(opts: &SynthOptions, frame: &SpeckleFrame) -> [f64; 4] {
    let k = opts.intrinsics();
    let (w, h) = (k.width as usize, k.height as usize);
    let middle_mm = opts.distance_mm - opts.thickness_mm / 2.0;
    let reads_top = |i: usize| {
        let d = frame.rendered.depth[i];
        d > 0 && f64::from(d) * opts.unit_mm < middle_mm
    };
    let is_top = |i: usize| frame.rendered.surfaces[i] == 1;
    // Outermost index along a line (`at(step)` from the centre outward) that is top, truly and
    // as measured, searched up to 15 px past the true edge.
    let extent = |at: &dyn Fn(usize) -> Option<usize>, truth: bool| -> f64 {
        let limit = (0..).take_while(|&s| at(s).is_some_and(is_top)).count();
        if truth {
            return limit as f64;
        }
        (0..limit + 15)
            .filter(|&s| at(s).is_some_and(reads_top))
            .max()
            .map_or(0.0, |s| s as f64 + 1.0)
    };
    let (cx, cy) = (w / 2, h / 2);
    let mut sides = [0.0; 4];
    let band = 30;
    for offset in 0..2 * band {
        let (y, x) = (cy - band + offset, cx - band + offset);
        let lines: [Box<dyn Fn(usize) -> Option<usize>>; 4] = [
            Box::new(move |s| (s <= cx).then(|| y * w + cx - s)),
            Box::new(move |s| (cx + s < w).then(|| y * w + cx + s)),
            Box::new(move |s| (s <= cy).then(|| (cy - s) * w + x)),
            Box::new(move |s| (cy + s < h).then(|| (cy + s) * w + x)),
        ];
        for (side, line) in lines.iter().enumerate() {
            sides[side] +=
                (extent(line.as_ref(), false) - extent(line.as_ref(), true)) / (2 * band) as f64;
        }
    }
    sides
}

#[test]
fn edge_spill_follows_the_albedo_contrast() {
    let half_window = 4.5;
    let names = ["left (shadow side)", "right", "up", "down"];
    let mut spills = Vec::new();
    for (belt, rubber) in [(0.5, 0.2), (0.2, 0.6)] {
        let opts = block_scene(26.0, belt, rubber);
        let spill = edge_spill(&opts, &render(&opts));
        for (name, px) in names.iter().zip(spill) {
            println!("belt {belt}, rubber {rubber}: spill on the {name}: {px:+.2} px");
            assert!(
                px.abs() <= half_window + 1.0,
                "{name}: {px:+.2} px, beyond half a window"
            );
        }
        spills.push(spill);
    }
    let (dark_rubber, bright_rubber) = (spills[0], spills[1]);
    for side in 1..4 {
        // A window straddling two lit surfaces follows the one with more pattern contrast: the
        // brighter belt wins over dark rubber (the top shrinks), bright rubber over the belt.
        assert!(
            dark_rubber[side] < 0.0,
            "{}: {:+.2}",
            names[side],
            dark_rubber[side]
        );
        assert!(
            bright_rubber[side] > dark_rubber[side] + 1.0,
            "{}: {:+.2} with bright rubber, {:+.2} with dark",
            names[side],
            bright_rubber[side],
            dark_rubber[side]
        );
    }
    // Windows centred in the shadow see at most half a window of pattern: the top cannot
    // spill into it.
    for spill in &spills {
        assert!(
            spill[0] <= 0.5,
            "the top spills {:+.2} px into its shadow",
            spill[0]
        );
    }
}

#[test]
fn same_seed_same_bytes() {
    let dir = tempfile::tempdir().expect("tempdir");
    let make = |name: &str, seed: u64| {
        let opts = SynthOptions {
            out: dir.path().join(name),
            frames: Some(1),
            seed,
            sensor_kind: SensorKind::Speckle,
            no_color: true,
            ..SynthOptions::default()
        };
        synth::generate(&opts).expect("synth");
        std::fs::read(dir.path().join(name).join("depth/000000.png")).expect("depth png")
    };
    let (a, b, c) = (make("a", 5), make("b", 5), make("c", 6));
    assert_eq!(a, b, "one seed gave two recordings");
    assert_ne!(a, c, "two seeds gave one recording");
}

#[test]
fn speckle_options_are_checked() {
    for (opts, option) in [
        (
            SynthOptions {
                window: 8,
                ..SynthOptions::default()
            },
            "--window",
        ),
        (
            SynthOptions {
                ideal: true,
                ..SynthOptions::default()
            },
            "--ideal",
        ),
        (
            SynthOptions {
                albedo_rubber: 0.0,
                ..SynthOptions::default()
            },
            "--albedo-rubber",
        ),
    ] {
        let opts = SynthOptions {
            sensor_kind: SensorKind::Speckle,
            out: std::env::temp_dir().join("never-written"),
            ..opts
        };
        let err = synth::generate(&opts).expect_err("refused");
        assert!(err.to_string().starts_with(option), "{err}");
    }
}

fn treadgauge(args: &[&str]) -> String {
    let output = Command::new(env!("CARGO_BIN_EXE_treadgauge"))
        .args(args)
        .output()
        .expect("run treadgauge");
    assert!(
        output.status.success(),
        "treadgauge {args:?}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8_lossy(&output.stdout).into_owned()
}

#[test]
fn conveyor_and_sxga_speckle_recordings_measure() {
    let dir = tempfile::tempdir().expect("tempdir");
    let conveyor = dir.path().join("conveyor");
    let conveyor = conveyor.to_str().expect("utf-8 path");
    treadgauge(&[
        "synth",
        conveyor,
        "--sensor",
        "speckle",
        "--conveyor",
        "--pieces",
        "1",
        "--fps",
        "10",
        "--speed-mm-s",
        "3000",
        "--no-color",
        "--compression",
        "fast",
    ]);
    let manifest = Recording::open(conveyor).expect("open");
    let sensor = manifest.manifest().extra["sensor"]
        .as_table()
        .expect("[extra.sensor]");
    assert_eq!(sensor["kind"].as_str(), Some("speckle"));
    assert_eq!(sensor["baseline_mm"].as_float(), Some(75.0));
    let measured = treadgauge(&["measure", conveyor]);
    assert!(measured.contains("against truth"), "{measured}");

    let sxga = dir.path().join("sxga");
    let sxga = sxga.to_str().expect("utf-8 path");
    treadgauge(&[
        "synth",
        sxga,
        "--sensor",
        "speckle",
        "--mode",
        "1280x1024",
        "--frames",
        "1",
        "--true-depth",
        "--unit-mm",
        "0.1",
        "--projector",
        "left",
        "--no-color",
    ]);
    let recording = Recording::open(sxga).expect("open");
    assert!(recording.column(synth::TRUE_DEPTH_COLUMN).is_some());
    let frame = recording
        .frames()
        .expect("frames")
        .next()
        .expect("a frame")
        .expect("reads");
    assert_eq!((frame.depth.width(), frame.depth.height()), (1280, 1024));
    let measured = treadgauge(&["measure", sxga]);
    assert!(measured.contains("against truth"), "{measured}");
}
