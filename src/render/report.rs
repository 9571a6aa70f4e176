//! A picture of one measurement a person can read at a glance: the depth image in false colour
//! with its depth scale (mm) beside it, the piece's pixels tinted, the fitted rectangle drawn
//! with a dark halo so that it shows on any colour, the edge points, and a text band under
//! the image. For a frame (`measure --report`) the band holds the frame's dimensions and
//! verdict; for a published piece (the daemon's evidence and the status page) it holds what
//! identifies the piece (piece no, seq, time, recipe), the limits it was judged against, the
//! piece's verdict values (fused over its frames) and the failure reason, and the shown frame's
//! own values on a line of their own, named as the frame's. Drawn with plotters straight onto
//! the false-colour pixels, its text in the embedded DejaVu Sans.

use std::path::Path;

use plotters::prelude::*;

use crate::capability::spc::spec_limits_mm;
use crate::frame::DepthFrame;
use crate::measure::{Detail, Measurement};
use crate::recording::{PngCompression, RecordingError, write_rgb_png};
use crate::render::font_backend::{DrawResult, FAMILY, area};
use crate::render::preview::{depth_to_rgb, display_range, palette};
use crate::verdict::{Recipe, Verdict};

/// What the picture says of a published piece besides the frame: from its history record.
#[derive(Debug, Clone, Copy)]
pub struct PieceCaption<'a> {
    pub piece_no: u32,
    pub seq: u16,
    /// The verdict's time, RFC 3339.
    pub time: &'a str,
    /// The recipe judged against; `None`: no recipe.
    pub recipe: Option<&'a Recipe>,
    /// Each measurand's letter (`L`, …) and the piece's verdict value (fused over its
    /// frames), mm.
    pub values_mm: &'a [(&'a str, Option<f64>)],
    /// The frames fused into them.
    pub frames_used: u32,
    pub pass: bool,
    pub valid: bool,
    /// Why it failed (`too_long`, …), as the history names it.
    pub failures: &'a [String],
    /// The quality flags (`partly_out_of_view`, …).
    pub flags: &'a [String],
}

/// The width of the depth scale right of the image, pixels.
const SCALE: u32 = 110;
/// The height of one text line in the band, pixels.
const LINE: u32 = 22;
/// Text size (plotters' line height) in the band and on the scale.
const TEXT: u32 = 19;

const OUTLINE: RGBColor = RGBColor(255, 0, 255);
const PASS: RGBColor = RGBColor(80, 230, 80);
const FAIL: RGBColor = RGBColor(255, 80, 80);
const WARN: RGBColor = RGBColor(255, 200, 0);
const PLAIN: RGBColor = RGBColor(235, 235, 235);
const DIM: RGBColor = RGBColor(175, 175, 175);

/// The band's lines, each with its colour.
type Lines = Vec<(String, RGBColor)>;

/// The false-colour image with the piece tinted, on a black canvas with room for the scale
/// right and `band` text lines under it.
fn base(frame: &DepthFrame, detail: &Detail, band: u32) -> ((u32, u32), Vec<u8>) {
    let (w, h) = (frame.width(), frame.height());
    let size = (w + SCALE, h + band);
    let mut rgb = vec![0; size.0 as usize * size.1 as usize * 3];
    let depth = depth_to_rgb(frame);
    let row = w as usize * 3;
    let out_row = size.0 as usize * 3;
    for y in 0..h as usize {
        rgb[y * out_row..y * out_row + row].copy_from_slice(&depth[y * row..(y + 1) * row]);
    }
    for &i in &detail.piece_pixels {
        let (x, y) = (i % w as usize, i / w as usize);
        if y >= h as usize {
            continue;
        }
        let at = y * out_row + x * 3;
        for c in &mut rgb[at..at + 3] {
            *c = (u16::from(*c) / 3 + 170) as u8;
        }
    }
    (size, rgb)
}

fn mm(value: Option<f64>) -> String {
    value.map_or("--".to_owned(), |v| format!("{v:.2}"))
}

fn dimensions(values: &[(&str, Option<f64>)]) -> String {
    let parts: Vec<String> = values
        .iter()
        .map(|&(letter, v)| format!("{letter} {}", mm(v)))
        .collect();
    format!("{} mm", parts.join("  "))
}

/// A measurement's values with their letters.
fn frame_values(m: &Measurement) -> [(&'static str, Option<f64>); 3] {
    [("L", m.length_mm), ("W", m.width_mm), ("T", m.thickness_mm)]
}

/// The lines of a frame's report (`measure --report`).
fn frame_lines(m: &Measurement, verdict: Option<&Verdict>) -> Lines {
    let values = frame_values(m);
    let first = (format!("this frame: {}", dimensions(&values)), PLAIN);
    let second = match (verdict, m.valid) {
        (_, false) => (format!("INVALID {}", m.flags.names().join(" ")), WARN),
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
            if v.pass { PASS } else { FAIL },
        ),
        (None, true) => (format!("no recipe  quality {}", m.quality), PLAIN),
    };
    vec![first, second]
}

/// `2026-12-15T08:15:00.123456Z` as `2026-12-15 08:15:00.123 UTC`.
fn readable(time: &str) -> String {
    time.parse::<jiff::Timestamp>().map_or_else(
        |_| time.to_owned(),
        |t| t.strftime("%Y-%m-%d %H:%M:%S%.3f UTC").to_string(),
    )
}

/// The lines of a published piece's report.
fn piece_lines(piece: &PieceCaption, m: &Measurement) -> Lines {
    let recipe = piece.recipe.map_or("no recipe".to_owned(), |r| {
        format!("recipe {} '{}'", r.id, r.name)
    });
    let mut lines = vec![(
        format!(
            "piece {}  seq {}  {}  {recipe}",
            piece.piece_no,
            piece.seq,
            readable(piece.time)
        ),
        PLAIN,
    )];
    if let Some(recipe) = piece.recipe {
        let limits: Vec<String> = (recipe.specs.iter())
            .map(|(d, _)| {
                let l = spec_limits_mm(recipe, d);
                let side = |v: f64| {
                    if v.is_finite() {
                        format!("{v:.2}")
                    } else {
                        "open".into()
                    }
                };
                format!(
                    "{} {}..{} ({})",
                    d.letter(),
                    side(l.lower),
                    side(l.upper),
                    l.short()
                )
            })
            .collect();
        lines.push((format!("limits: {}", limits.join("  ")), DIM));
    }
    let (verdict, color) = match (piece.valid, piece.pass) {
        (false, _) => ("INVALID".to_owned(), WARN),
        (true, true) => ("PASS".to_owned(), PASS),
        (true, false) => ("FAIL".to_owned(), FAIL),
    };
    let reasons: Vec<&str> = piece
        .failures
        .iter()
        .chain(piece.flags)
        .map(String::as_str)
        .collect();
    let reasons = if reasons.is_empty() {
        String::new()
    } else {
        format!(": {}", reasons.join(" "))
    };
    lines.push((format!("{verdict}{reasons}"), color));
    lines.push((
        format!(
            "piece (fused over {} frames): {}",
            piece.frames_used,
            dimensions(piece.values_mm)
        ),
        PLAIN,
    ));
    let values = frame_values(m);
    lines.push((
        format!(
            "this frame (shown): {}  quality {}{}",
            dimensions(&values),
            m.quality,
            if m.valid { "" } else { "  invalid" }
        ),
        DIM,
    ));
    lines
}

/// The depth scale right of the image: the palette from near (top) to far (bottom), its ends
/// and middle in mm.
fn depth_scale(root: &crate::render::font_backend::Area, frame: &DepthFrame) -> DrawResult {
    let (w, h) = (frame.width() as i32, frame.height() as i32);
    let (x0, x1) = (w + 10, w + 28);
    let (top, bottom) = (30, h - 12);
    let style = |color: &RGBColor| (FAMILY, TEXT).into_font().color(color);
    root.draw(&Text::new("depth mm", (w + 8, 6), style(&PLAIN)))?;
    let Some((lo, hi)) = display_range(frame) else {
        return root.draw(&Text::new("no data", (w + 8, 40), style(&DIM)));
    };
    for y in top..=bottom {
        let [r, g, b] = palette(f64::from(y - top) / f64::from(bottom - top));
        root.draw(&PathElement::new([(x0, y), (x1, y)], RGBColor(r, g, b)))?;
    }
    let unit = frame.unit_mm();
    for (t, at) in [(0.0, top), (0.5, (top + bottom) / 2), (1.0, bottom)] {
        let count = f64::from(lo) + t * f64::from(hi - lo);
        let label = format!("{:.0}", count * unit);
        root.draw(&Text::new(label, (x1 + 8, at - 10), style(&PLAIN)))?;
    }
    Ok(())
}

/// The rectangle (with a dark halo), the edge points, the depth scale and the band's lines,
/// over `rgb`.
fn overlay(
    rgb: &mut [u8],
    size: (u32, u32),
    frame: &DepthFrame,
    detail: &Detail,
    lines: &Lines,
) -> DrawResult {
    let root = area(rgb, size);
    let pixel = |(x, y): (f64, f64)| (x.round() as i32, y.round() as i32);
    for &point in &detail.edge_image {
        root.draw(&Circle::new(pixel(point), 1, BLACK.filled()))?;
    }
    let mut outline: Vec<(i32, i32)> = detail.rect_image.iter().copied().map(pixel).collect();
    if let Some(&first) = outline.first() {
        outline.push(first);
    }
    root.draw(&PathElement::new(outline.clone(), BLACK.stroke_width(5)))?;
    root.draw(&PathElement::new(outline, OUTLINE.stroke_width(3)))?;
    depth_scale(&root, frame)?;
    let top = frame.height() as i32 + 6;
    for (k, (text, color)) in lines.iter().enumerate() {
        let style = (FAMILY, TEXT).into_font().color(color);
        root.draw(&Text::new(
            text.clone(),
            (8, top + k as i32 * LINE as i32),
            style,
        ))?;
    }
    root.present()
}

fn band(lines: &Lines) -> u32 {
    lines.len() as u32 * LINE + 12
}

/// Renders a frame's report image (RGB: the frame plus the scale, and a text band).
pub fn render(
    frame: &DepthFrame,
    m: &Measurement,
    detail: &Detail,
    verdict: Option<&Verdict>,
) -> (u32, u32, Vec<u8>) {
    render_lines(frame, detail, &frame_lines(m, verdict))
}

/// Renders a published piece's report image: the frame its verdict rests on, measured as `m`,
/// with what `piece` says of the piece.
pub fn render_piece(
    frame: &DepthFrame,
    m: &Measurement,
    detail: &Detail,
    piece: &PieceCaption,
) -> (u32, u32, Vec<u8>) {
    render_lines(frame, detail, &piece_lines(piece, m))
}

fn render_lines(frame: &DepthFrame, detail: &Detail, lines: &Lines) -> (u32, u32, Vec<u8>) {
    let (size, mut rgb) = base(frame, detail, band(lines));
    // plotters' errors are its backend's (file I/O, a buffer of the wrong size): none occurs on
    // this in-memory picture made to its size. `write_report` reports one all the same.
    let _ = overlay(&mut rgb, size, frame, detail, lines);
    (size.0, size.1, rgb)
}

/// Renders a frame's report and writes it as a PNG.
pub fn write_report(
    path: &Path,
    frame: &DepthFrame,
    m: &Measurement,
    detail: &Detail,
    verdict: Option<&Verdict>,
) -> Result<(), RecordingError> {
    let lines = frame_lines(m, verdict);
    let (size, mut rgb) = base(frame, detail, band(&lines));
    overlay(&mut rgb, size, frame, detail, &lines).map_err(|e| RecordingError::Write {
        path: path.to_owned(),
        message: format!("cannot draw the measurement report: {e}"),
    })?;
    write_rgb_png(path, size.0, size.1, &rgb, PngCompression::Balanced)
}
