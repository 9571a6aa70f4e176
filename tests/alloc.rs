//! The measurer's steady state allocates nothing beyond the measurement it returns: every
//! stage writes into buffers the measurer keeps, sized by the first frames. Counted with a
//! counting global allocator (allocation-counter), on this test thread only.

mod support;

use treadgauge::frame::DepthFrame;
use treadgauge::measure::deproject::DisparityModel;
use treadgauge::measure::{MeasureConfig, Measurement, Measurer};
use treadgauge::synth::SynthOptions;

/// Frames measured before counting: the buffers grow to the frame's needs on the first.
const WARM_UP_FRAMES: usize = 3;

fn measurer_and_frame() -> (Measurer, DepthFrame) {
    let options = SynthOptions {
        yaw_deg: 7.0,
        ..SynthOptions::default()
    };
    let depth = support::render_first_frame(&options);
    let config = MeasureConfig {
        disparity: Some(DisparityModel {
            baseline_mm: options.baseline_mm,
            subpixel_steps: options.subpixel,
            projector: Default::default(),
        }),
        ..MeasureConfig::default()
    };
    let measurer =
        Measurer::new(&options.mode.intrinsics(options.hfov_deg), config).expect("config");
    (measurer, depth)
}

/// Allocations of one call of `step` after the warm-up frames, and its result.
fn allocations_once_warm(
    measurer: &mut Measurer,
    depth: &DepthFrame,
    step: fn(&mut Measurer, &DepthFrame) -> Measurement,
) -> (u64, Measurement) {
    for _ in 0..WARM_UP_FRAMES {
        step(measurer, depth);
    }
    let mut result = None;
    let counted = allocation_counter::measure(|| result = Some(step(measurer, depth)));
    (counted.count_total, result.expect("measured"))
}

#[test]
fn locating_allocates_only_the_returned_regions() {
    let (mut measurer, depth) = measurer_and_frame();
    // Deprojection, belt and segmentation: the first three stages.
    let (allocations, located) = allocations_once_warm(&mut measurer, &depth, Measurer::locate);
    assert_eq!(located.regions.len(), 1, "the piece is in view");
    assert_eq!(
        allocations, 1,
        "only the regions' list of the returned measurement may be allocated"
    );
}

#[test]
fn measuring_allocates_only_the_returned_regions() {
    let (mut measurer, depth) = measurer_and_frame();
    // Every stage: the three above, top plane, outlier removal, boxes and the side search.
    let (allocations, measured) = allocations_once_warm(&mut measurer, &depth, Measurer::measure);
    assert!(measured.valid);
    assert_eq!(
        allocations, 1,
        "only the regions' list of the returned measurement may be allocated"
    );
}
