//! A picture of one measurement a person can read at a glance: the depth image in false colour,
//! the piece's pixels tinted, the fitted rectangle and edge points drawn, and the three
//! dimensions with pass/fail written on it. The overlay is drawn with plotters' bitmap backend
//! straight onto the false-colour pixels, its text in the 8 × 8 font.

use std::path::Path;

use plotters::prelude::*;

use crate::frame::DepthFrame;
use crate::measure::{Detail, Measurement};
use crate::recording::{PngCompression, RecordingError, write_rgb_png};
use crate::render::font_backend::{DrawResult, area};
use crate::render::preview::depth_to_rgb;
use crate::verdict::Verdict;

/// The text band under the image, pixels.
const BAND: u32 = 56;

/// The false-colour image with the piece tinted, over a black band for the text.
fn base(frame: &DepthFrame, detail: &Detail) -> ((u32, u32), Vec<u8>) {
    let (w, h) = (frame.width(), frame.height());
    let image_bytes = w as usize * h as usize * 3;
    let mut rgb = vec![0; w as usize * (h + BAND) as usize * 3];
    rgb[..image_bytes].copy_from_slice(&depth_to_rgb(frame));
    for &i in &detail.piece_pixels {
        if let Some(px) = rgb
            .get_mut(i * 3..i * 3 + 3)
            .filter(|_| i * 3 < image_bytes)
        {
            for c in px {
                *c = (u16::from(*c) / 3 + 170) as u8;
            }
        }
    }
    ((w, h + BAND), rgb)
}

/// The two lines of the band and the second one's colour.
fn lines(m: &Measurement, verdict: Option<&Verdict>) -> (String, String, RGBColor) {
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
            RGBColor(255, 200, 0),
        ),
        (Some(v), true) => (
            format!(
                "{} grades {} q{}",
                if v.pass { "PASS" } else { "FAIL" },
                v.measurands
                    .iter()
                    .map(|(m, d)| format!("{}{}", m.letter(), d.grade))
                    .collect::<Vec<_>>()
                    .join(" "),
                m.quality
            ),
            if v.pass {
                RGBColor(80, 230, 80)
            } else {
                RGBColor(255, 70, 70)
            },
        ),
        (None, true) => (
            format!("no recipe  quality {}", m.quality),
            RGBColor(220, 220, 220),
        ),
    };
    (first, second, color)
}

/// The rectangle, the edge points and the band's text, over `rgb`.
fn overlay(
    rgb: &mut [u8],
    size: (u32, u32),
    m: &Measurement,
    detail: &Detail,
    verdict: Option<&Verdict>,
) -> DrawResult {
    let root = area(rgb, size);
    let pixel = |(x, y): (f64, f64)| (x.round() as i32, y.round() as i32);
    let mut outline: Vec<(i32, i32)> = detail.rect_image.iter().copied().map(pixel).collect();
    if let Some(&first) = outline.first() {
        outline.push(first);
    }
    root.draw(&PathElement::new(outline, RGBColor(255, 0, 255)))?;
    for &point in &detail.edge_image {
        root.draw(&Pixel::new(pixel(point), BLACK))?;
    }
    let (first, second, color) = lines(m, verdict);
    // 8 × 8 glyphs at 3 font pixels a glyph pixel on a wide image, 2 otherwise.
    let scale = if size.0 >= 1000 { 3 } else { 2 };
    let font = |color: RGBColor| ("sans-serif", 9 * scale).into_font().color(&color);
    let top = (size.1 - BAND) as i32 + 6;
    root.draw(&Text::new(first, (8, top), font(WHITE)))?;
    root.draw(&Text::new(second, (8, top + 8 * scale + 6), font(color)))?;
    root.present()
}

/// Renders the report image (RGB, frame size plus a text band).
pub fn render(
    frame: &DepthFrame,
    m: &Measurement,
    detail: &Detail,
    verdict: Option<&Verdict>,
) -> (u32, u32, Vec<u8>) {
    let (size, mut rgb) = base(frame, detail);
    // plotters' errors are its backend's (file I/O, a buffer of the wrong size): none occurs on
    // this in-memory picture made to its size. `write_report` reports one all the same.
    let _ = overlay(&mut rgb, size, m, detail, verdict);
    (size.0, size.1, rgb)
}

/// Renders the report and writes it as a PNG.
pub fn write_report(
    path: &Path,
    frame: &DepthFrame,
    m: &Measurement,
    detail: &Detail,
    verdict: Option<&Verdict>,
) -> Result<(), RecordingError> {
    let (size, mut rgb) = base(frame, detail);
    overlay(&mut rgb, size, m, detail, verdict).map_err(|e| RecordingError::Write {
        path: path.to_owned(),
        message: format!("cannot draw the measurement report: {e}"),
    })?;
    write_rgb_png(path, size.0, size.1, &rgb, PngCompression::Balanced)
}
