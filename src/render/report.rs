//! A picture of one measurement a person can read at a glance: the depth image in false colour,
//! the piece's pixels tinted, the fitted rectangle and edge points drawn, and the three
//! dimensions with pass/fail written on it.

use std::path::Path;

use crate::frame::DepthFrame;
use crate::measure::{Detail, Measurement};
use crate::recording::{PngCompression, RecordingError, write_rgb_png};
use crate::render::canvas::Canvas;
use crate::render::preview::depth_to_rgb;
use crate::verdict::Verdict;

impl Canvas {
    fn shade_band(&mut self, y0: usize, y1: usize) {
        for y in y0..y1.min(self.height) {
            for x in 0..self.width {
                let i = (y * self.width + x) * 3;
                for c in &mut self.rgb[i..i + 3] {
                    *c /= 4;
                }
            }
        }
    }
}

/// Renders the report image (RGB, frame size plus a text band).
pub fn render(
    frame: &DepthFrame,
    m: &Measurement,
    detail: &Detail,
    verdict: Option<&Verdict>,
) -> (u32, u32, Vec<u8>) {
    let (w, h) = (frame.width() as usize, frame.height() as usize);
    let band = 56;
    let mut canvas = Canvas {
        width: w,
        height: h + band,
        rgb: vec![0; w * (h + band) * 3],
    };
    canvas.rgb[..w * h * 3].copy_from_slice(&depth_to_rgb(frame));
    for &i in &detail.piece_pixels {
        let px = &mut canvas.rgb[i * 3..i * 3 + 3];
        px[0] = (u16::from(px[0]) / 3 + 170) as u8;
        px[1] = (u16::from(px[1]) / 3 + 170) as u8;
        px[2] = (u16::from(px[2]) / 3 + 170) as u8;
    }
    let corners = &detail.rect_image;
    for k in 0..corners.len() {
        canvas.line(corners[k], corners[(k + 1) % corners.len()], [255, 0, 255]);
    }
    for &(x, y) in &detail.edge_image {
        canvas.put(x.round() as i64, y.round() as i64, [0, 0, 0]);
    }
    canvas.shade_band(h, h + band);
    let mm = |v: Option<f64>| v.map_or("  --  ".to_owned(), |v| format!("{v:.2}"));
    let first = format!(
        "L {} W {} T {} mm",
        mm(m.length_mm),
        mm(m.width_mm),
        mm(m.thickness_mm)
    );
    let (second, color) = match (verdict, m.valid) {
        (_, false) => (
            format!("INVALID {}", m.flags.names().join(" ")),
            [255, 200, 0],
        ),
        (Some(v), true) => (
            format!(
                "{} grades L{} W{} T{} q{}",
                if v.pass { "PASS" } else { "FAIL" },
                v.length.grade,
                v.width.grade,
                v.thickness.grade,
                m.quality
            ),
            if v.pass { [80, 230, 80] } else { [255, 70, 70] },
        ),
        (None, true) => (format!("no recipe  quality {}", m.quality), [220, 220, 220]),
    };
    let scale = if w >= 1000 { 3 } else { 2 };
    canvas.text(8, h as i64 + 6, &first, [255, 255, 255], scale);
    canvas.text(8, h as i64 + 6 + 8 * scale + 6, &second, color, scale);
    (w as u32, (h + band) as u32, canvas.rgb)
}

/// Renders the report and writes it as a PNG.
pub fn write_report(
    path: &Path,
    frame: &DepthFrame,
    m: &Measurement,
    detail: &Detail,
    verdict: Option<&Verdict>,
) -> Result<(), RecordingError> {
    let (w, h, rgb) = render(frame, m, detail, verdict);
    write_rgb_png(path, w, h, &rgb, PngCompression::Balanced)
}
