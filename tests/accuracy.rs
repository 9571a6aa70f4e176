//! The accuracy harness's quick run (issue 12.2): a few scenes at 640×480 per synthetic sensor,
//! measured with the one release configuration, against what the edges meet today (the full
//! targets on the ideal and rules sensors), so that a regression fails. The full tables: `cargo run --release --example accuracy`.

use treadgauge::camera::Mode;
use treadgauge::eval::accuracy::{self, Sensor, Summary};
use treadgauge::measurand::Measurand;

/// Scenes per sensor: enough for a bias and a spread, few enough for a quick test.
const SCENES: usize = 5;

fn run(sensor: Sensor) -> Summary {
    let poses = accuracy::draw_poses(SCENES, 1);
    let summary = accuracy::evaluate(
        sensor,
        Mode::Vga,
        &poses,
        &accuracy::release_config(),
        &mut |_| {},
    )
    .expect("scenes render");
    print!("{}", accuracy::markdown(std::slice::from_ref(&summary)));
    summary
}

/// Issue 12.2's targets at 640×480 for length and width (bias, sd, max) and thickness (bias).
fn assert_targets(s: &Summary) {
    let name = s.sensor.name();
    assert_eq!(s.refused, 0, "{name}: no whole piece refused");
    for dim in [Measurand::Length, Measurand::Width] {
        let d = s.dimensions[dim];
        assert!(
            d.mean.abs() <= 0.15 && d.sd <= 0.15 && d.max_abs <= 0.5,
            "{name} {dim}: bias {:+.3}, sd {:.3}, max {:.3}",
            d.mean,
            d.sd,
            d.max_abs
        );
    }
    let t = s.dimensions[Measurand::Thickness];
    assert!(t.mean.abs() <= 0.05, "{name} thickness bias {:+.3}", t.mean);
}

#[test]
fn ideal_sensor_meets_the_targets() {
    // Before wave 6 the shadow-side rule took a one-pixel hole at a wall the camera sees for a
    // projector shadow and scattered the length (sd 0.21, max 0.57 mm over 12 scenes); a side
    // whose holes are narrower than the predicted shadow is now bridged like any other.
    assert_targets(&run(Sensor::Ideal));
}

#[test]
fn rule_sensor_meets_the_targets() {
    assert_targets(&run(Sensor::Rules));
}

#[test]
fn speckle_sensor_measures_every_whole_piece() {
    // Block matching shrinks the top face by about a pixel a side (the belt's brighter dots win
    // windows that straddle the edge): that offset is mastering's; here every frame is measured,
    // thickness holds its target, and no side is off by more than 2 px (the shadow side read
    // up to +2.1 px when the edge was put one shadow width short of the first belt sample).
    let s = run(Sensor::Speckle);
    assert_eq!(s.refused, 0, "speckle: no whole piece refused");
    assert!(
        s.dimensions[Measurand::Thickness].mean.abs() <= 0.05,
        "speckle thickness"
    );
    for (k, side) in s.sides_px.iter().enumerate() {
        assert!(
            side.max_abs <= 2.0,
            "{}: {:.2} px",
            accuracy::SIDE_NAMES[k],
            side.max_abs
        );
    }
}

#[test]
fn side_offsets_add_up_to_the_dimension_errors() {
    // The per-side table and the dimension table describe the same rectangle.
    let s = run(Sensor::Rules);
    for r in &s.results {
        let (Some(e), Some(sides)) = (r.errors_mm, r.sides) else {
            continue;
        };
        let total: f64 = sides.iter().map(|x| x[0]).sum();
        let footprint = e[Measurand::Length] + e[Measurand::Width];
        assert!(
            (total - footprint).abs() < 0.05,
            "sides {total:+.3} vs L+W {footprint:+.3}"
        );
    }
}

#[test]
fn the_aliquot_is_measured_on_every_sensor_at_every_pose() {
    // Issue 27.4: the aliquot (150.17 × 37.00) was refused with `edge_not_found` on
    // block-matching sensors although each side had 20–100 crossings: its width was held to
    // 5 % of the coarse rectangle's or 4 px, while the top points on such a sensor lie 2–4 px
    // inside every edge. Still scenes at 12 poses, both resolutions (6 at 1280×1024 on the
    // speckle sensor, 2.3 s a frame to render).
    let mut refused = Vec::new();
    for mode in [Mode::Vga, Mode::Sxga] {
        for sensor in Sensor::ALL {
            let scenes = if sensor == Sensor::Speckle && mode == Mode::Sxga {
                6
            } else {
                12
            };
            let poses = accuracy::draw_poses(scenes, 27);
            let s = accuracy::evaluate_piece(
                sensor,
                mode,
                accuracy::ALIQUOT_MM,
                &poses,
                &accuracy::release_config(),
                &mut |_| {},
            )
            .expect("scenes render");
            print!("{}", accuracy::markdown(std::slice::from_ref(&s)));
            refused.extend(
                s.results
                    .iter()
                    .filter(|r| r.errors_mm.is_none())
                    .map(|r| (sensor.name(), s.mode.clone(), r.pose, r.flags)),
            );
        }
    }
    assert!(refused.is_empty(), "refused: {refused:#?}");
}

/// The tables of docs/metrology.md for three pieces (issue 27.4): the slab, the aliquot and a
/// 10 mm thin piece, 12 still scenes each (seed 1), every sensor at both resolutions, before and
/// after a master taught on 8 poses of the 200 × 150 × 25 mm block (seed 1001). About 4.5
/// minutes: `cargo test --release --test accuracy -- --ignored --nocapture three_pieces`.
#[test]
#[ignore = "renders 264 scenes, 88 on the speckle sensor (about 4.5 minutes)"]
fn three_pieces_before_and_after_mastering() {
    let held_out = accuracy::draw_poses(12, 1);
    let teach = accuracy::draw_poses(8, 1001);
    let pieces = accuracy::PIECES.map(|(_, size)| size);
    let mut summaries = Vec::new();
    for mode in [Mode::Vga, Mode::Sxga] {
        for sensor in Sensor::ALL {
            summaries.extend(
                accuracy::evaluate_mastered_pieces(
                    sensor,
                    mode,
                    &teach,
                    &held_out,
                    &pieces,
                    &accuracy::release_config(),
                    &mut |_, _| {},
                )
                .expect("scenes render"),
            );
        }
    }
    print!("{}", accuracy::markdown_pieces(&summaries));
    let refused: usize = summaries
        .iter()
        .map(|m| m.before.refused + m.after.as_ref().map_or(0, |a| a.refused))
        .sum();
    assert_eq!(refused, 0, "no still scene refused");
}
