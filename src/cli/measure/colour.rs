//! The colour frames of a recording for `measure`: the colour camera its `[color]` describes,
//! each frame's delay after its depth frame (`color_timestamp_us`, when recorded), and the
//! piece's motion between consecutive frames, which moves the outline by that delay.

use crate::frame::Intrinsics;
use crate::measure::Measurement;
use crate::measure::colour_edges::ColourCamera;
use crate::recording::{IndexEntry, Recording};

/// Fastest motion believed between two frames, mm/s: faster is two different pieces.
const MAX_SPEED_MM_S: f64 = 3000.0;
/// Frames further apart than this say nothing of the motion, µs.
const MAX_GAP_US: u64 = 200_000;

/// The colour camera of `recording`, `None` without `[color]` or with an incomplete one.
pub(super) fn colour_camera(recording: &Recording, depth: &Intrinsics) -> Option<ColourCamera> {
    let model = recording.manifest().color?;
    ColourCamera::from_parts(
        model.registered_to_depth,
        (model.width, model.height),
        model.intrinsics,
        model.rotation,
        model.translation_mm,
        depth,
    )
}

/// Follows the measured centre frame to frame for the velocity over a colour frame's delay.
#[derive(Debug, Default)]
pub(super) struct Motion {
    last: Option<([f64; 2], u64)>,
    velocity_mm_us: [f64; 2],
}

impl Motion {
    /// How far the piece moved between the depth frame of `entry` and its colour frame, mm
    /// (none when the colour time is not recorded or the motion is not known).
    pub(super) fn moved_mm(&self, entry: &IndexEntry) -> [f64; 2] {
        let Some(colour_us) = entry.color_timestamp_us else {
            return [0.0; 2];
        };
        let delay = colour_us.saturating_sub(entry.timestamp_us) as f64;
        self.velocity_mm_us.map(|v| v * delay)
    }

    /// Learns from a frame's measurement.
    pub(super) fn follow(&mut self, m: &Measurement, timestamp_us: u64) {
        let Some(centre) = m.center_mm.filter(|_| m.valid) else {
            self.last = None;
            self.velocity_mm_us = [0.0; 2];
            return;
        };
        if let Some((before, at)) = self.last
            && timestamp_us > at
            && timestamp_us - at <= MAX_GAP_US
        {
            let dt = (timestamp_us - at) as f64;
            let v = [(centre[0] - before[0]) / dt, (centre[1] - before[1]) / dt];
            self.velocity_mm_us = if v[0].hypot(v[1]) * 1e6 <= MAX_SPEED_MM_S {
                v
            } else {
                [0.0; 2]
            };
        } else {
            self.velocity_mm_us = [0.0; 2];
        }
        self.last = Some((centre, timestamp_us));
    }
}
