//! The page's pictures, all PNG and all made on the page's background thread: the last
//! piece's report picture (from the daemon where it can render one, else the newest evidence
//! file the records name, else a placeholder), and the I-MR control chart of a dimension.

use std::path::Path;

use crate::capability::spc::{capability, individuals_chart, out_of_spec, spec_limits_mm};
use crate::measurand::Measurand;
use crate::render::spc_plot::{ControlLines, SpcPlotError, SpcSeries, control_chart_png};
use crate::store::ResultRecord;
use crate::toml_file::{InputKind, read_bounded};
use crate::verdict::Recipe;

/// The daemon's last piece, rendered on demand.
pub trait LastPicture: Send + Sync {
    /// The last piece's measurement report as PNG bytes; `None` before the first piece.
    /// Called on the page's background thread: it may take milliseconds.
    fn last_picture_png(&self) -> Option<Vec<u8>>;
}

impl<F: Fn() -> Option<Vec<u8>> + Send + Sync> LastPicture for F {
    fn last_picture_png(&self) -> Option<Vec<u8>> {
        self()
    }
}

/// The newest report picture among `records` (newest first) that can be read, as PNG bytes.
pub(super) fn newest_evidence(records: &[ResultRecord]) -> Option<Vec<u8>> {
    records
        .iter()
        .filter_map(|r| r.evidence_report.as_deref())
        .find_map(|path| read_png(Path::new(path)))
}

fn read_png(path: &Path) -> Option<Vec<u8>> {
    // Bounded and never blocking on a FIFO, as in the evidence route.
    let bytes = read_bounded(path, InputKind::Evidence).ok()?;
    bytes.starts_with(b"\x89PNG\r\n\x1a\n").then_some(bytes)
}

/// The chart's size, px: the page shows it at this size, so its text is not scaled.
pub(super) const CHART_SIZE: (u32, u32) = (1000, 700);

/// The I-MR chart of `values` (oldest first) of `dimension`, against the limits `recipe`
/// passes pieces within (its required grade or its absolute limits); a placeholder while there are fewer than two values or no recipe.
pub(super) fn chart_png(dimension: Measurand, values: &[f64], recipe: Option<&Recipe>) -> Vec<u8> {
    let name = dimension.name();
    let (width, height) = CHART_SIZE;
    let Some(recipe) = recipe else {
        return placeholder_png(width, height, &format!("{name}: no piece this shift"));
    };
    let limits = spec_limits_mm(recipe, dimension);
    let (lower, upper) = (limits.lower, limits.upper);
    let subtitle = format!(
        "recipe {} {}, the shift's last {} pieces",
        recipe.id,
        recipe.name,
        values.len()
    );
    let (Some(chart), Some(capability)) =
        (individuals_chart(values), capability(values, lower, upper))
    else {
        return placeholder_png(
            width,
            height,
            &format!("{name}: {} value(s), a chart needs 2", values.len()),
        );
    };
    let figures = capability.summary();
    let outside = out_of_spec(values, lower, upper);
    let series = SpcSeries {
        dimension: name,
        values,
        piece_no: &[],
        time_axis: None,
        lower,
        upper,
        limits: limits.short(),
        out_of_spec: &outside,
        subtitle: &subtitle,
        lines: ControlLines::of(&chart),
        sd_overall: capability.sd_overall,
        figures: &figures,
    };
    match control_chart_png(&series, CHART_SIZE) {
        Ok(png) => png,
        Err(SpcPlotError::TooFew { n, .. }) => placeholder_png(
            width,
            height,
            &format!("{name}: {n} value(s), a chart needs 2"),
        ),
        Err(err) => {
            tracing::warn!(error = %err, "status page: cannot draw the control chart");
            placeholder_png(width, height, &format!("{name}: cannot draw the chart"))
        }
    }
}

/// Light grey.
const BACKGROUND: [u8; 3] = [236, 238, 240];
/// Dark grey.
const INK: [u8; 3] = [70, 76, 84];

/// A `width` × `height` PNG saying `message`, centred, for a picture there is not yet.
pub(super) fn placeholder_png(width: u32, height: u32, message: &str) -> Vec<u8> {
    let mut image = image::RgbImage::from_pixel(width, height, image::Rgb(BACKGROUND));
    let scale = 2u32;
    let text_width = message.chars().count() as u32 * 8 * scale;
    let x0 = width.saturating_sub(text_width) / 2;
    let y0 = height.saturating_sub(8 * scale) / 2;
    for (n, ch) in message.chars().enumerate() {
        let glyph = font8x8::UnicodeFonts::get(&font8x8::BASIC_FONTS, ch).unwrap_or([0; 8]);
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..8u32 {
                if bits & (1 << col) == 0 {
                    continue;
                }
                for (dx, dy) in (0..scale).flat_map(|dx| (0..scale).map(move |dy| (dx, dy))) {
                    let x = x0 + (n as u32 * 8 + col) * scale + dx;
                    let y = y0 + row as u32 * scale + dy;
                    if x < width && y < height {
                        image.put_pixel(x, y, image::Rgb(INK));
                    }
                }
            }
        }
    }
    encode_png(&image)
}

/// `image` as PNG bytes (encoding into memory does not fail for an RGB image; an empty
/// answer would show as a broken picture).
pub(super) fn encode_png(image: &image::RgbImage) -> Vec<u8> {
    let mut bytes = std::io::Cursor::new(Vec::new());
    if let Err(err) = image.write_to(&mut bytes, image::ImageFormat::Png) {
        tracing::error!(error = %err, "cannot encode a PNG");
    }
    bytes.into_inner()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_placeholder_is_a_png_of_its_size_with_text_on_it() {
        let bytes = placeholder_png(320, 120, "no picture yet");
        let image = image::load_from_memory(&bytes).expect("png").to_rgb8();
        assert_eq!(image.dimensions(), (320, 120));
        assert!(image.pixels().any(|p| p.0 == INK));
        assert!(image.pixels().any(|p| p.0 == BACKGROUND));
    }
}
