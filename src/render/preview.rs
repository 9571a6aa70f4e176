//! False-colour pictures of depth frames for people: near is warm, far is cool, no data is
//! black. Used by `synth --preview` and, later, by measurement reports.

use std::path::Path;

use crate::frame::DepthFrame;
use crate::recording::{PngCompression, RecordingError, write_rgb_png};

/// Colour stops of the palette from near (0) to far (1): red, orange, yellow, green, cyan,
/// blue, indigo — a rainbow ordering that keeps small steps visible across the range.
const STOPS: [[f64; 3]; 7] = [
    [180.0, 20.0, 30.0],
    [240.0, 120.0, 30.0],
    [245.0, 220.0, 60.0],
    [90.0, 200.0, 90.0],
    [40.0, 190.0, 210.0],
    [40.0, 90.0, 220.0],
    [50.0, 30.0, 120.0],
];

/// The palette colour at `t` in 0–1.
pub fn palette(t: f64) -> [u8; 3] {
    let t = t.clamp(0.0, 1.0) * (STOPS.len() - 1) as f64;
    let i = (t.floor() as usize).min(STOPS.len() - 2);
    let f = t - i as f64;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    [0, 1, 2].map(|k| (a[k] + (b[k] - a[k]) * f).round() as u8)
}

/// The depth range shown: the 0.5th to 99.5th percentile of valid counts, so a few flying
/// pixels do not wash out the picture. `None` when the frame has no data.
pub fn display_range(frame: &DepthFrame) -> Option<(u16, u16)> {
    let mut valid: Vec<u16> = frame.data().iter().copied().filter(|&d| d != 0).collect();
    if valid.is_empty() {
        return None;
    }
    let lo_at = valid.len() / 200;
    let hi_at = valid.len() - 1 - valid.len() / 200;
    let lo = *valid.select_nth_unstable(lo_at).1;
    let hi = *valid.select_nth_unstable(hi_at).1;
    Some((lo, hi.max(lo + 1)))
}

/// The false-colour RGB image of a depth frame.
pub fn depth_to_rgb(frame: &DepthFrame) -> Vec<u8> {
    let mut rgb = vec![0u8; frame.data().len() * 3];
    let Some((lo, hi)) = display_range(frame) else {
        return rgb;
    };
    let span = f64::from(hi - lo);
    for (pixel, &d) in rgb.chunks_exact_mut(3).zip(frame.data()) {
        if d != 0 {
            pixel.copy_from_slice(&palette(f64::from(d.saturating_sub(lo)) / span));
        }
    }
    rgb
}

/// Writes the false-colour preview of a depth frame as an RGB PNG.
pub fn write_depth_preview(path: &Path, frame: &DepthFrame) -> Result<(), RecordingError> {
    write_rgb_png(
        path,
        frame.width(),
        frame.height(),
        &depth_to_rgb(frame),
        PngCompression::Balanced,
    )
}
