//! Colour edges (issue 27): the synthetic colour camera's outline measured against its truth,
//! registered and unregistered, the fallback to depth on a belt as dark as the rubber, and the
//! `[measure] edges` key.

use std::io::Write;

use treadgauge::camera::Mode;
use treadgauge::config::WrittenConfig;
use treadgauge::measure::colour_edges::{
    ColourCamera, ColourOutcome, ColourView, DimensionSource, EdgeSource,
};
use treadgauge::measure::deproject::{DisparityModel, ProjectorSide};
use treadgauge::measure::{MeasureConfig, Measurement, Measurer};
use treadgauge::recording::{COLOR_TIMESTAMP_COLUMN, Recording};
use treadgauge::synth::colour::{ColourOptions, ColourResolution};
use treadgauge::synth::{FrameRenderer, SynthOptions};

/// A still aliquot-sized piece on the ideal depth sensor, turned 7° so no edge runs along
/// the pixel grid.
fn scene(seed: u64, colour: ColourOptions) -> SynthOptions {
    SynthOptions {
        mode: Mode::Vga,
        seed,
        ideal: true,
        length_mm: 150.17,
        width_mm: 37.0,
        thickness_mm: 25.98,
        yaw_deg: 7.0 + seed as f64,
        across_mm: 10.0 - 4.0 * seed as f64,
        along_mm: -20.0 + 6.0 * seed as f64,
        frames: Some(1),
        colour_camera: Some(colour),
        ..SynthOptions::default()
    }
}

fn config(edges: EdgeSource) -> MeasureConfig {
    MeasureConfig {
        disparity: Some(DisparityModel {
            baseline_mm: 75.0,
            subpixel_steps: 8,
            projector: ProjectorSide::Right,
        }),
        edges,
        ..MeasureConfig::default()
    }
}

/// Frame 0 measured with depth alone and with its colour frame.
fn measure(options: &SynthOptions, edges: EdgeSource) -> (Measurement, Measurement, ColourOutcome) {
    let (layout, debris) = options.layout().expect("layout");
    let renderer = FrameRenderer::new(options);
    let (_, _, depth) = renderer.render(&layout, &debris, 0).expect("depth");
    let (colour, _) = renderer.render_colour(&layout, &debris, 0).expect("colour");
    let model = renderer.colour_camera().expect("a colour camera").model();
    let camera = ColourCamera::from_parts(
        model.registered_to_depth,
        (model.width, model.height),
        model.intrinsics,
        model.rotation,
        model.translation_mm,
        &options.intrinsics(),
    )
    .expect("the recorded camera is complete");
    let mut measurer = Measurer::new(&options.intrinsics(), config(edges)).expect("config");
    let depth_only = measurer.measure(&depth);
    let view = ColourView {
        frame: &colour,
        camera: &camera,
        moved_mm: [0.0; 2],
    };
    let (with_colour, outcome) = measurer.measure_with_colour(&depth, Some(&view));
    (
        depth_only,
        with_colour,
        outcome.expect("the colour stage ran"),
    )
}

/// Tolerance of a still colour-edge length or width on the ideal depth sensor with the
/// 1280 × 720 colour camera, mm: half a colour pixel at 0.67 m. Measured today: errors up to
/// +0.24 mm (W; glints and the rubber's shade bias the edge outwards), so the 0.10 mm
/// sd / 0.30 mm max is not yet shown by this test; a wrong pose or plane errs by millimetres.
const TOLERANCE_MM: f64 = 0.35;

#[test]
fn colour_edges_recover_the_piece_within_tolerance() {
    // Two scenes keep the test well under 5 s; examples/accuracy.rs --color measures more.
    for seed in 0..2 {
        let options = scene(seed, ColourOptions::default());
        let (depth_only, m, outcome) = measure(&options, EdgeSource::Color);
        assert!(!outcome.fallback, "seed {seed}: {outcome:?}");
        assert_eq!(outcome.source, [DimensionSource::Color; 2], "seed {seed}");
        let (l, w) = (m.length_mm.expect("length"), m.width_mm.expect("width"));
        assert!(
            (l - 150.17).abs() < TOLERANCE_MM,
            "seed {seed}: L {l} ({outcome:?})"
        );
        assert!(
            (w - 37.0).abs() < TOLERANCE_MM,
            "seed {seed}: W {w} ({outcome:?})"
        );
        // Thickness is depth's, untouched.
        assert_eq!(m.thickness_mm, depth_only.thickness_mm);
    }
}

#[test]
fn auto_fuses_and_depth_mode_ignores_colour() {
    let options = scene(1, ColourOptions::default());
    let (_, fused, outcome) = measure(&options, EdgeSource::Auto);
    assert_eq!(outcome.source, [DimensionSource::Fused; 2]);
    let w = fused.width_mm.expect("width");
    assert!((w - 37.0).abs() < TOLERANCE_MM, "W {w}");

    let (layout, debris) = options.layout().expect("layout");
    let renderer = FrameRenderer::new(&options);
    let (_, _, depth) = renderer.render(&layout, &debris, 0).expect("depth");
    let (colour, _) = renderer.render_colour(&layout, &debris, 0).expect("colour");
    let camera = ColourCamera::registered(&options.intrinsics());
    let mut measurer =
        Measurer::new(&options.intrinsics(), config(EdgeSource::Depth)).expect("config");
    let alone = measurer.measure(&depth);
    let view = ColourView {
        frame: &colour,
        camera: &camera,
        moved_mm: [0.0; 2],
    };
    let (m, outcome) = measurer.measure_with_colour(&depth, Some(&view));
    assert!(outcome.is_none());
    assert_eq!(m.length_mm, alone.length_mm);
    assert_eq!(m.width_mm, alone.width_mm);
}

#[test]
fn registered_colour_works_too() {
    let colour = ColourOptions {
        registered: true,
        ..ColourOptions::default()
    };
    // Registered colour has the depth camera's 640 × 480 grid: 1.1 mm pixels; half a pixel.
    for seed in 0..2 {
        let (_, m, outcome) = measure(&scene(seed, colour), EdgeSource::Color);
        assert!(!outcome.fallback, "{outcome:?}");
        let (l, w) = (m.length_mm.expect("length"), m.width_mm.expect("width"));
        assert!((l - 150.17).abs() < 0.55, "seed {seed}: L {l}");
        assert!((w - 37.0).abs() < 0.55, "seed {seed}: W {w}");
    }
}

#[test]
fn unregistered_vga_colour_works() {
    let colour = ColourOptions {
        resolution: ColourResolution::Vga,
        ..ColourOptions::default()
    };
    let (_, m, outcome) = measure(&scene(2, colour), EdgeSource::Color);
    assert!(!outcome.fallback, "{outcome:?}");
    let (l, w) = (m.length_mm.expect("length"), m.width_mm.expect("width"));
    // 640 × 480 colour: 1.0 mm pixels; half a pixel.
    assert!((l - 150.17).abs() < 0.5, "L {l}");
    assert!((w - 37.0).abs() < 0.5, "W {w}");
}

#[test]
fn a_belt_as_dark_as_the_rubber_falls_back_to_depth_with_the_flag() {
    let colour = ColourOptions {
        belt_albedo: 0.05,
        ..ColourOptions::default()
    };
    let options = scene(0, colour);
    let (depth_only, m, outcome) = measure(&options, EdgeSource::Auto);
    assert!(outcome.fallback, "{outcome:?}");
    assert_eq!(outcome.source, [DimensionSource::Depth; 2]);
    assert_eq!(m.length_mm, depth_only.length_mm);
    assert_eq!(m.width_mm, depth_only.width_mm);
}

#[test]
fn the_edges_key_parses_and_a_bad_value_is_one_line_naming_it() {
    let dir = tempfile::tempdir().expect("temp dir");
    let write = |name: &str, text: &str| {
        let path = dir.path().join(name);
        let mut file = std::fs::File::create(&path).expect("create");
        file.write_all(text.as_bytes()).expect("write");
        path
    };
    let good = write("good.toml", "[measure]\nedges = \"color\"\n");
    let read = WrittenConfig::read(&good).expect("a good value parses");
    assert_eq!(read.keys.measure.edges, EdgeSource::Color);
    let none = write("none.toml", "[measure]\n");
    let read = WrittenConfig::read(&none).expect("parses");
    assert_eq!(read.keys.measure.edges, EdgeSource::Auto, "default");
    let bad = write("bad.toml", "[measure]\nedges = \"sideways\"\n");
    let err = WrittenConfig::read(&bad)
        .expect_err("a bad value is refused")
        .to_string();
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("bad.toml") && err.contains("sideways"),
        "{err}"
    );
    assert!(
        err.contains("auto") && err.contains("depth") && err.contains("color"),
        "{err}"
    );
}

/// The colour frames' capture times as the reader gives them, one per index row.
fn colour_times(recording: &std::path::Path) -> Vec<Result<Option<u64>, String>> {
    Recording::open(recording)
        .expect("open")
        .entries()
        .expect("entries")
        .map(|row| row.map(|e| e.color_timestamp_us).map_err(|e| e.to_string()))
        .collect()
}

#[test]
fn colour_times_are_read_by_name_and_a_bad_one_is_named() {
    let dir = tempfile::tempdir().expect("tempdir");
    let options = SynthOptions {
        out: dir.path().join("colour"),
        conveyor: true,
        frames: Some(3),
        ..scene(0, ColourOptions::default())
    };
    treadgauge::synth::generate(&options).expect("generate");
    let recorded = colour_times(&options.out);
    assert_eq!(recorded.len(), 3);
    for (k, row) in recorded.iter().enumerate() {
        let colour_us = row.clone().expect("row").expect("a colour time");
        let depth_us = (k as f64 * 1e6 / options.fps).round() as u64;
        assert!(
            (depth_us..=depth_us + 33_334).contains(&colour_us),
            "frame {k}: colour at {colour_us} µs, depth at {depth_us}"
        );
    }

    let index = options.out.join("frames.csv");
    let text = std::fs::read_to_string(&index).expect("read");
    let header: Vec<&str> = text.lines().next().expect("header").split(',').collect();
    let column = header
        .iter()
        .position(|c| *c == COLOR_TIMESTAMP_COLUMN)
        .expect("the column");
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    for (line, value) in [(2, "12.5e3"), (3, "")] {
        let mut cells: Vec<&str> = lines[line].split(',').collect();
        cells[column] = value;
        lines[line] = cells.join(",");
    }
    std::fs::write(&index, lines.join("\n") + "\n").expect("write");
    let rows = colour_times(&options.out);
    assert!(rows[0].as_ref().is_ok_and(Option::is_some));
    let error = rows[1].as_ref().expect_err("malformed");
    assert!(
        error.contains("frames.csv")
            && error.contains("line 3")
            && error.contains(COLOR_TIMESTAMP_COLUMN)
            && error.contains("12.5e3")
            && !error.contains('\n'),
        "{error}"
    );
    assert_eq!(rows[2], Ok(None), "an empty cell: no colour time");
}
