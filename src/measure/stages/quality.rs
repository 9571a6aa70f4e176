//! Stage 8, quality: the top's fill against what its footprint predicts, the density and hole
//! flags, and the 0–1000 confidence of a valid measurement.

use super::sides::Sides;
use crate::measure::Flags;
use crate::measure::rect::Rect;

/// Fewer top points than this are flagged as low density.
const MIN_TOP_POINTS: usize = 200;
/// A top filling less of its rectangle than this has too many holes.
const MIN_FILL: f64 = 0.75;

/// The verdict on a measurement that went through every stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(in crate::measure) struct Quality {
    /// Length, width and thickness were all measured.
    pub valid: bool,
    /// Confidence, 0–1000 (0 when invalid).
    pub score: u16,
    /// Density and hole flags.
    pub flags: Flags,
}

/// Judges `top_points` top inliers filling `coarse`, with `sides` found; `top_footprint` is a
/// top pixel's size on the top face, mm, and `tilt_deg` the top's angle to the belt.
pub(in crate::measure) fn judge_quality(
    top_points: usize,
    coarse: &Rect,
    sides: &Sides,
    top_footprint: f64,
    tilt_deg: f64,
) -> Quality {
    let expected = coarse.area() / (top_footprint * top_footprint);
    let fill = top_points as f64 / expected.max(1.0);
    let low_density = top_points < MIN_TOP_POINTS;
    let mut flags = Flags::empty();
    flags.set(Flags::LOW_POINT_DENSITY, low_density);
    flags.set(Flags::TOO_MANY_HOLES, fill < MIN_FILL);
    // The thickness is known once the sides are searched.
    let valid = sides.length_mm.is_some() && sides.width_mm.is_some();
    let score = if valid {
        let missing_edges = sides.fit.found.iter().filter(|f| !**f).count() as f64;
        let score = 1000.0
            - 150.0 * missing_edges
            - (400.0 * (0.92 - fill).max(0.0)).min(300.0)
            - (200.0 * (sides.fit.rms_mm - 0.3).max(0.0)).min(200.0)
            - (50.0 * (tilt_deg - 1.0).max(0.0)).min(200.0)
            - if low_density { 300.0 } else { 0.0 };
        score.clamp(0.0, 1000.0).round() as u16
    } else {
        0
    };
    Quality {
        valid,
        score,
        flags,
    }
}
