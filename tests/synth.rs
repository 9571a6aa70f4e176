//! The synthetic camera: checks that can fail if the geometry, the sensor model or the
//! conveyor is wrong — exact ray casting, the disparity quantisation step, the noise spread,
//! artefacts where the model puts them, determinism, and the conveyor's ground truth.

use std::collections::BTreeSet;

mod support;

use nalgebra::Vector3;
use treadgauge::recording::{PngCompression, Recording};
use treadgauge::synth::sensor::{PixelKind, Rendered};
use treadgauge::synth::{self, ProjectorSide, SynthOptions};

fn render(opts: SynthOptions) -> (SynthOptions, Rendered) {
    let (layout, debris) = opts.layout().expect("layout");
    let (rendered, _, _) = synth::render_frame(&opts, &layout, &debris, 0).expect("render");
    (opts, rendered)
}

fn ray(opts: &SynthOptions, x: usize, y: usize) -> Vector3<f64> {
    let k = opts.mode.intrinsics(opts.hfov_deg);
    Vector3::new((x as f64 - k.cx) / k.fx, (y as f64 - k.cy) / k.fy, 1.0)
}

#[test]
fn noise_free_top_depth_equals_the_exact_ray_cast() {
    let (opts, out) = render(SynthOptions {
        ideal: true,
        unit_mm: 0.1,
        yaw_deg: 12.0,
        tilt_x_deg: 4.0,
        ..SynthOptions::default()
    });
    let belt = opts.belt();
    let (w, h) = opts.mode.size();
    let mut top_pixels = 0;
    for y in 0..h as usize {
        for x in 0..w as usize {
            let i = y * w as usize + x;
            if out.surfaces[i] != 1 || out.kinds[i] != PixelKind::Clean {
                continue;
            }
            // The top face is the plane n·P = n·O + T; a camera ray P = t·r meets it at
            // t = (n·O + T) / (n·r), and t is the depth because r has z = 1.
            let r = ray(&opts, x, y);
            let expected =
                (belt.normal.dot(&belt.origin) + opts.thickness_mm) / belt.normal.dot(&r);
            let measured = f64::from(out.depth[i]) * 0.1;
            assert!(
                (measured - expected).abs() <= 0.05 + 1e-9,
                "pixel ({x},{y}): {measured} vs {expected}"
            );
            assert!((f64::from(out.true_depth_mm[i]) - expected).abs() < 1e-3);
            top_pixels += 1;
        }
    }
    // 200 × 150 mm seen from ~670 mm with f ≈ 573 px covers about 21 900 pixels.
    assert!(
        (20_000..24_000).contains(&top_pixels),
        "{top_pixels} top pixels"
    );
}

#[test]
fn disparity_quantisation_step_matches_z2_over_fb8() {
    let args = SynthOptions {
        pieces: 0,
        disparity_noise_px: 0.0,
        dropout: 0.0,
        unit_mm: 0.1,
        tilt_x_deg: 6.0,
        ..SynthOptions::default()
    };
    let (opts, out) = render(args.clone());
    let k = opts.mode.intrinsics(opts.hfov_deg);
    let levels: BTreeSet<u16> = out.depth.iter().copied().filter(|&d| d != 0).collect();
    let levels: Vec<f64> = levels.into_iter().map(|d| f64::from(d) * 0.1).collect();
    let mut checked = 0;
    for pair in levels.windows(2) {
        let middle = (pair[0] + pair[1]) / 2.0;
        if !(680.0..720.0).contains(&middle) {
            continue;
        }
        let predicted = middle * middle / (k.fx * 75.0 * 8.0);
        assert!(
            (pair[1] - pair[0] - predicted).abs() <= 0.1 + 1e-9,
            "step {} at {middle} mm, predicted {predicted}",
            pair[1] - pair[0]
        );
        checked += 1;
    }
    assert!(checked >= 20, "only {checked} steps between 680 and 720 mm");
    let at_700 = opts.sensor().quantisation_step_mm(700.0, k.fx);
    assert!((1.40..1.45).contains(&at_700), "{at_700}");

    // Without quantisation the same belt takes every 0.1 mm value: the steps came from it.
    let unquantised = SynthOptions {
        subpixel: 0,
        ..args
    };
    let (_, smooth) = render(unquantised);
    let smooth_levels: BTreeSet<u16> = smooth.depth.iter().copied().filter(|&d| d != 0).collect();
    assert!(
        smooth_levels.len() > 10 * levels.len(),
        "{} vs {}",
        smooth_levels.len(),
        levels.len()
    );
}

#[test]
fn disparity_noise_has_the_modelled_depth_spread() {
    let (opts, out) = render(SynthOptions {
        pieces: 0,
        disparity_noise_px: 0.1,
        subpixel: 0,
        dropout: 0.0,
        unit_mm: 0.1,
        tilt_x_deg: 0.0,
        tilt_y_deg: 0.0,
        ..SynthOptions::default()
    });
    let k = opts.mode.intrinsics(opts.hfov_deg);
    let errors: Vec<f64> = out
        .depth
        .iter()
        .map(|&d| f64::from(d) * 0.1 - 700.0)
        .collect();
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    let sd =
        (errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (errors.len() - 1) as f64).sqrt();
    let predicted = 700.0 * 700.0 / (k.fx * 75.0) * 0.1;
    assert!(
        (sd / predicted - 1.0).abs() < 0.05,
        "σ {sd} mm, predicted {predicted} mm"
    );
    assert!(mean.abs() < 0.05, "mean error {mean} mm");
}

/// Pixels within one pixel of a change of surface in the noise-free render.
fn edge_band(out: &Rendered, w: usize, h: usize) -> Vec<bool> {
    let mut band = vec![false; w * h];
    for y in 0..h {
        for x in 0..w {
            let key = out.surfaces[y * w + x];
            for (dx, dy) in [
                (-1i64, 0i64),
                (1, 0),
                (0, -1),
                (0, 1),
                (-1, -1),
                (1, 1),
                (-1, 1),
                (1, -1),
            ] {
                let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                if nx >= 0
                    && ny >= 0
                    && (nx as usize) < w
                    && (ny as usize) < h
                    && out.surfaces[ny as usize * w + nx as usize] != key
                {
                    band[y * w + x] = true;
                }
            }
        }
    }
    band
}

#[test]
#[allow(clippy::needless_range_loop)] // parallel per-pixel arrays are clearer indexed
fn artefacts_occur_where_the_model_puts_them() {
    for (projector, side) in [
        ("right", ProjectorSide::Right),
        ("left", ProjectorSide::Left),
    ] {
        let (opts, out) = render(SynthOptions {
            yaw_deg: 20.0,
            projector: side,
            ..SynthOptions::default()
        });
        let (w, h) = (opts.mode.size().0 as usize, opts.mode.size().1 as usize);
        let band = edge_band(&out, w, h);
        let (mut band_holes, mut band_total, mut far_holes, mut far_total) = (0, 0, 0, 0);
        let (mut flying, mut far_outliers, mut shadow, mut dropout) = (0, 0, 0, 0);
        for i in 0..w * h {
            let error = f64::from(out.depth[i]) - f64::from(out.true_depth_mm[i]);
            if band[i] {
                band_total += 1;
                band_holes += usize::from(out.depth[i] == 0 && out.kinds[i] != PixelKind::Shadow);
                if out.depth[i] != 0 && error.abs() > 5.0 {
                    flying += 1;
                }
            } else {
                far_total += 1;
                far_holes += usize::from(out.depth[i] == 0 && out.kinds[i] != PixelKind::Shadow);
                assert!(
                    !matches!(out.kinds[i], PixelKind::Mixed | PixelKind::EdgeHole),
                    "edge artefact off the edge at {i}"
                );
                if out.depth[i] != 0 && error.abs() > 4.5 {
                    far_outliers += 1;
                }
                dropout += usize::from(out.kinds[i] == PixelKind::Dropout);
            }
            if out.kinds[i] == PixelKind::Shadow {
                shadow += 1;
                // Baseline along x makes the projector's rays image rows: the block that casts
                // the shadow lies in the same row, on the projector's side, a few pixels away.
                let (x, y) = (i % w, i / w);
                let toward: Vec<usize> = if projector == "right" {
                    (x + 1..(x + 10).min(w)).collect()
                } else {
                    (x.saturating_sub(10)..x).collect()
                };
                assert!(
                    toward.iter().any(|&u| out.surfaces[y * w + u] != 0),
                    "{projector}: shadow at ({x},{y}) with no block beside it"
                );
            }
        }
        let band_rate = band_holes as f64 / band_total as f64;
        let far_rate = far_holes as f64 / far_total as f64;
        assert!(
            band_rate > 5.0 * far_rate,
            "holes: {band_rate:.3} on edges vs {far_rate:.3} elsewhere"
        );
        assert!(flying > 40, "only {flying} flying pixels");
        assert!(
            far_outliers <= 2,
            "{far_outliers} clean pixels off by more than 4.5 mm"
        );
        // A 26 mm step at 700 mm shifts disparity by f·b·(1/674 − 1/700) ≈ 2.4 px: a strip of
        // about two pixels along ~180 rows.
        assert!(
            (200..800).contains(&shadow),
            "{projector}: {shadow} shadow pixels"
        );
        let dropout_rate = dropout as f64 / far_total as f64;
        assert!(
            (0.017..0.023).contains(&dropout_rate),
            "dropout {dropout_rate}"
        );
    }
}

#[test]
fn same_seed_same_recording_other_seed_other_noise() {
    let dirs: Vec<_> = (0..3)
        .map(|_| tempfile::tempdir().expect("tempdir"))
        .collect();
    for (dir, seed) in dirs.iter().zip([5, 5, 6]) {
        let opts = SynthOptions {
            frames: Some(2),
            seed,
            debris: 5,
            compression: PngCompression::Fast,
            ..SynthOptions::default()
        };
        support::write_recording(dir.path(), "rec", opts);
    }
    let depth = |dir: &tempfile::TempDir| -> Vec<Vec<u16>> {
        let rec = Recording::open(dir.path().join("rec")).expect("open");
        rec.frames()
            .expect("frames")
            .map(|f| f.expect("frame").depth.into_data())
            .collect()
    };
    let (a, b, c) = (depth(&dirs[0]), depth(&dirs[1]), depth(&dirs[2]));
    assert_eq!(a, b);
    assert_ne!(a, c);
    assert_ne!(a[0], a[1], "every frame draws fresh noise");
    for file in ["session.toml", "frames.csv", "color/000001.png"] {
        let read =
            |d: &tempfile::TempDir| std::fs::read(d.path().join("rec").join(file)).expect("read");
        assert_eq!(read(&dirs[0]), read(&dirs[1]), "{file}");
    }
}

#[test]
fn conveyor_carries_pieces_through_the_view_with_truth() {
    let dir = tempfile::tempdir().expect("tempdir");
    let opts = support::depth_only(SynthOptions {
        conveyor: true,
        fps: 10.0,
        speed_mm_s: 500.0,
        pieces: 3,
        gap_mm: 500.0,
        reject_every: 3,
        ..support::aliquot()
    });
    let (out, summary) = support::write_recording(dir.path(), "belt", opts);
    let rec = Recording::open(&out).expect("open");
    let extra = &rec.manifest().extra;
    let pieces = extra["pieces"].as_array().expect("pieces");
    assert_eq!(pieces.len(), 3);
    let column = |name| rec.column(name);
    let (id_col, visible_col, len_col) = (
        column("true_piece_id"),
        column("pieces_visible"),
        column("true_length_mm"),
    );
    let mut runs: Vec<(u32, usize)> = Vec::new();
    let mut first_visible = None;
    let entries: Vec<_> = rec
        .entries()
        .expect("entries")
        .map(|e| e.expect("entry"))
        .collect();
    assert_eq!(entries.len() as u32, summary.frames);
    for entry in &entries {
        assert_eq!(entry.timestamp_us, entry.index * 100_000);
        if entry.meta(visible_col).is_some() && first_visible.is_none() {
            first_visible = Some(entry.index);
        }
        let Some(id) = entry.meta(id_col) else {
            continue;
        };
        let id: u32 = id.parse().expect("id");
        let truth: f64 = entry
            .meta(len_col)
            .expect("length")
            .parse()
            .expect("number");
        let spec = pieces[id as usize].as_table().expect("table");
        assert!((truth - spec["length_mm"].as_float().expect("float")).abs() < 1e-3);
        match runs.last_mut() {
            Some((last, n)) if *last == id => *n += 1,
            _ => runs.push((id, 1)),
        }
    }
    assert!(
        entries.first().and_then(|e| e.meta(visible_col)).is_none(),
        "the belt starts empty"
    );
    assert!(
        entries.last().and_then(|e| e.meta(visible_col)).is_none(),
        "the belt ends empty"
    );
    assert!(first_visible.is_some_and(|f| f > 0));
    let ids: Vec<u32> = runs.iter().map(|r| r.0).collect();
    assert_eq!(
        ids,
        [0, 1, 2],
        "each piece has one contiguous run of whole-in-view frames, in order"
    );
    // The view is ~780 mm long; a 150 mm piece at 50 mm per frame is whole in it for ~12 frames.
    assert!(runs.iter().all(|&(_, n)| (9..=14).contains(&n)), "{runs:?}");
    let reject = pieces[2].as_table().expect("table");
    assert_eq!(reject["out_of_tolerance"].as_bool(), Some(true));
    assert!((reject["length_mm"].as_float().expect("float") - 150.17 * 1.04).abs() < 1e-9);
}

#[test]
fn several_pieces_and_debris_in_a_static_scene() {
    let opts = SynthOptions {
        pieces: 2,
        length_mm: 120.0,
        width_mm: 40.0,
        debris: 30,
        seed: 3,
        ..SynthOptions::default()
    };
    let (layout, debris) = opts.layout().expect("layout");
    let (rendered, truth, _) = synth::render_frame(&opts, &layout, &debris, 0).expect("render");
    assert_eq!(truth.visible.len(), 2);
    assert_eq!(debris.len(), 30);
    let debris_keys: BTreeSet<u32> = (2..32)
        .flat_map(|b| [1 + 2 * b as u32, 2 + 2 * b as u32])
        .collect();
    let debris_pixels = rendered
        .surfaces
        .iter()
        .filter(|k| debris_keys.contains(k))
        .count();
    assert!(debris_pixels > 100, "{debris_pixels} debris pixels");
}

#[test]
fn bad_options_are_named() {
    let default = SynthOptions::default;
    for (args, option) in [
        (
            SynthOptions {
                dropout: 2.0,
                ..default()
            },
            "--dropout",
        ),
        (
            SynthOptions {
                unit_mm: 0.5,
                ..default()
            },
            "--unit-mm",
        ),
        (
            SynthOptions {
                distance_mm: -1.0,
                ..default()
            },
            "--distance-mm",
        ),
        (
            SynthOptions {
                conveyor: true,
                pieces: 0,
                ..default()
            },
            "--pieces",
        ),
        (
            SynthOptions {
                pieces: 40,
                ..default()
            },
            "--pieces",
        ),
    ] {
        let dir = tempfile::tempdir().expect("tempdir");
        let err = synth::generate(&SynthOptions {
            out: dir.path().join("rec"),
            ..args.clone()
        })
        .expect_err("rejected");
        assert!(err.to_string().starts_with(option), "{args:?}: {err}");
    }
}

/// The arguments that made `tests/data/demo` (also in the README).
const DEMO_ARGS: &str = "--conveyor --fps 10 --speed-mm-s 500 --length-mm 150.17 --width-mm 37 \
    --thickness-mm 25.98 --gap-mm 350 --pieces 3 --reject-every 3 --no-color --seed 7 --compression fast";

#[test]
fn bundled_demo_is_what_synth_makes() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let bundled = Recording::open(root.join("tests/data/demo")).expect("the bundled demo opens");
    let dir = tempfile::tempdir().expect("tempdir");
    // Through the command line, as the README gives the command.
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_treadgauge"))
        .arg("synth")
        .arg(dir.path().join("demo"))
        .args(DEMO_ARGS.split_whitespace())
        .stdout(std::process::Stdio::null())
        .status()
        .expect("run synth");
    assert!(status.success(), "synth {DEMO_ARGS}");
    let fresh = Recording::open(dir.path().join("demo")).expect("open");
    assert_eq!(bundled.manifest(), fresh.manifest());
    let read = |rec: &Recording| -> Vec<(u64, Vec<String>, Vec<u16>)> {
        rec.frames()
            .expect("frames")
            .map(|f| f.expect("frame"))
            .map(|f| (f.entry.timestamp_us, f.entry.metadata, f.depth.into_data()))
            .collect()
    };
    let (a, b) = (read(&bundled), read(&fresh));
    assert_eq!(a.len(), 41);
    assert!(
        a == b,
        "the bundled demo differs from a fresh `synth` run: regenerate it with the README's command"
    );
    let truth = a.iter().filter(|(_, meta, _)| !meta[0].is_empty()).count();
    assert_eq!(truth, 28);
}
