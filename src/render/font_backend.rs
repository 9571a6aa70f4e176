//! The charts' text in a real font: DejaVu Sans, embedded by the `dejavu` crate (nothing is
//! read from the system, which the box may not have), laid out and rasterised with `ab_glyph`.
//! [`Typeset`] wraps a plotters backend: on a bitmap it draws the glyphs anti-aliased, on SVG it
//! leaves `<text>` elements to the SVG backend (scalable, searchable) and only measures them
//! with the same font, so that both lay a chart out alike. Also the PNG encoding the charts
//! share.

use std::sync::OnceLock;

use ab_glyph::{Font, FontRef, PxScale, ScaleFont, point};
use plotters::backend::{BitMapBackend, SVGBackend};
use plotters::prelude::*;
use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingErrorKind,
};

/// The font family the charts name: what an SVG asks its viewer for (DejaVu Sans, else any
/// sans-serif); pixels and layout always use the embedded DejaVu Sans.
pub(crate) const FAMILY: &str = "DejaVu Sans, sans-serif";

/// plotters' text size is a line height: the em is this much smaller (as its SVG backend
/// writes `font-size`), so PNG and SVG agree.
const SIZE_PER_EM: f64 = 1.24;

/// The embedded font; `None` only if the crate's bytes were not a font (a unit test checks).
fn font() -> Option<&'static FontRef<'static>> {
    static FONT: OnceLock<Option<FontRef<'static>>> = OnceLock::new();
    FONT.get_or_init(|| FontRef::try_from_slice(dejavu::sans::regular()).ok())
        .as_ref()
}

/// The font scaled for a plotters text size.
fn scaled(size: f64) -> Option<ab_glyph::PxScaleFont<&'static FontRef<'static>>> {
    let font = font()?;
    let em = (size / SIZE_PER_EM) as f32;
    let per_em = font.height_unscaled() / font.units_per_em()?;
    Some(font.as_scaled(PxScale::from(em * per_em)))
}

/// The glyphs of `text` at `size`: each glyph's pen position along the baseline, the width of
/// the line and its height (ascent − descent), pixels.
fn layout(text: &str, size: f64) -> Option<(Vec<ab_glyph::Glyph>, f32, f32)> {
    let font = scaled(size)?;
    let mut caret = 0.0f32;
    let mut previous = None;
    let mut glyphs = Vec::with_capacity(text.len());
    for ch in text.chars() {
        let id = font.glyph_id(ch);
        if let Some(previous) = previous {
            caret += font.kern(previous, id);
        }
        glyphs.push(id.with_scale_and_position(font.scale(), point(caret, font.ascent())));
        caret += font.h_advance(id);
        previous = Some(id);
    }
    Some((glyphs, caret, font.ascent() - font.descent()))
}

/// A plotters backend whose text is DejaVu Sans: drawn by us on a bitmap (`raster`), left to
/// the backend (SVG `<text>`) otherwise; measured by us on both.
pub(crate) struct Typeset<B> {
    inner: B,
    raster: bool,
}

impl<B: DrawingBackend> DrawingBackend for Typeset<B> {
    type ErrorType = B::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.inner.get_size()
    }
    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<B::ErrorType>> {
        self.inner.ensure_prepared()
    }
    fn present(&mut self) -> Result<(), DrawingErrorKind<B::ErrorType>> {
        self.inner.present()
    }
    fn draw_pixel(
        &mut self,
        point: BackendCoord,
        color: BackendColor,
    ) -> Result<(), DrawingErrorKind<B::ErrorType>> {
        self.inner.draw_pixel(point, color)
    }
    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Result<(), DrawingErrorKind<B::ErrorType>> {
        self.inner.draw_line(from, to, style)
    }
    fn draw_rect<S: BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<B::ErrorType>> {
        self.inner.draw_rect(upper_left, bottom_right, style, fill)
    }
    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<B::ErrorType>> {
        self.inner.draw_path(path, style)
    }
    fn draw_circle<S: BackendStyle>(
        &mut self,
        center: BackendCoord,
        radius: u32,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<B::ErrorType>> {
        self.inner.draw_circle(center, radius, style, fill)
    }
    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<B::ErrorType>> {
        self.inner.fill_polygon(vert, style)
    }

    fn estimate_text_size<T: BackendTextStyle>(
        &self,
        text: &str,
        style: &T,
    ) -> Result<(u32, u32), DrawingErrorKind<B::ErrorType>> {
        let (_, width, height) = layout(text, style.size()).unwrap_or_default();
        Ok((width.ceil() as u32, height.ceil() as u32))
    }

    fn draw_text<T: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &T,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<B::ErrorType>> {
        if !self.raster {
            return self.inner.draw_text(text, style, pos);
        }
        let (Some(font), Some((glyphs, width, height))) =
            (scaled(style.size()), layout(text, style.size()))
        else {
            return Ok(());
        };
        let anchor = style.anchor();
        let dx = match anchor.h_pos {
            HPos::Left => 0.0,
            HPos::Center => -width / 2.0,
            HPos::Right => -width,
        };
        let dy = match anchor.v_pos {
            VPos::Top => 0.0,
            VPos::Center => -height / 2.0,
            VPos::Bottom => -height,
        };
        let (transform, color) = (style.transform(), style.color());
        // Coverage first, pixels after: `draw` takes a closure that cannot fail.
        let mut covered: Vec<(i32, i32, f32)> = Vec::new();
        for glyph in glyphs {
            let Some(outline) = font.outline_glyph(glyph) else {
                continue; // a space
            };
            let bounds = outline.px_bounds();
            outline.draw(|gx, gy, coverage| {
                let x = (bounds.min.x + gx as f32 + dx).round() as i32;
                let y = (bounds.min.y + gy as f32 + dy).round() as i32;
                covered.push((x, y, coverage));
            });
        }
        for (x, y, coverage) in covered {
            if coverage <= 0.0 {
                continue;
            }
            let (x, y) = transform.transform(x, y);
            let shade = BackendColor {
                alpha: color.alpha * f64::from(coverage.min(1.0)),
                rgb: color.rgb,
            };
            self.inner.draw_pixel((pos.0 + x, pos.1 + y), shade)?;
        }
        Ok(())
    }
}

/// What the bitmap backend fails with.
pub(crate) type BitmapError = <BitMapBackend<'static> as DrawingBackend>::ErrorType;

/// A chart's drawing area on a bitmap.
pub(crate) type Area<'a> = DrawingArea<Typeset<BitMapBackend<'a>>, plotters::coord::Shift>;

/// A chart's drawing area on SVG.
pub(crate) type SvgArea<'a> = DrawingArea<Typeset<SVGBackend<'a>>, plotters::coord::Shift>;

/// What drawing on an [`Area`] returns.
pub(crate) type DrawResult = Result<(), DrawingAreaErrorKind<BitmapError>>;

/// What drawing on any backend returns.
pub(crate) type Drawn<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// The whole of `rgb` (row-major RGB, `size` pixels; what is there already stays, so a chart
/// can draw over a picture) as a drawing area.
pub(crate) fn area(rgb: &mut [u8], size: (u32, u32)) -> Area<'_> {
    Typeset {
        inner: BitMapBackend::with_buffer(rgb, size),
        raster: true,
    }
    .into_drawing_area()
}

/// An SVG document of `size` written into `out` when the area is dropped, as a drawing area.
pub(crate) fn svg_area(out: &mut String, size: (u32, u32)) -> SvgArea<'_> {
    Typeset {
        inner: SVGBackend::with_string(out, size),
        raster: false,
    }
    .into_drawing_area()
}

/// The decimals a numeric axis over `range` needs for the ticks plotters puts on it when
/// asked for `labels` of them: the fewest that write every tick exactly (5 mm steps: 0, 0.5
/// mm steps: 1, 0.25: 2), at most 6.
pub(crate) fn tick_decimals(range: std::ops::Range<f64>, labels: usize) -> usize {
    use plotters::coord::ranged1d::Ranged;
    let ticks = plotters::coord::types::RangedCoordf64::from(range).key_points(labels);
    (0..=6)
        .find(|&d| {
            let scale = 10f64.powi(d as i32);
            ticks.iter().all(|t| {
                let scaled = t * scale;
                (scaled - scaled.round()).abs() <= 1e-6 * scaled.abs().max(1.0)
            })
        })
        .unwrap_or(6)
}

/// An RGB buffer as PNG bytes.
pub(crate) fn encode_png(
    width: u32,
    height: u32,
    rgb: &[u8],
) -> Result<Vec<u8>, image::ImageError> {
    use image::ImageEncoder;
    let mut png = Vec::new();
    image::codecs::png::PngEncoder::new(&mut png).write_image(
        rgb,
        width,
        height,
        image::ExtendedColorType::Rgb8,
    )?;
    Ok(png)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_font_loads_and_lays_text_out_by_its_glyphs() {
        assert!(font().is_some(), "the dejavu crate's bytes are a font");
        let (_, narrow, height) = layout("iiii", 24.8).expect("laid out");
        let (_, wide, _) = layout("MMMM", 24.8).expect("laid out");
        // A proportional font: four M are much wider than four i; the line of a 20 px em is
        // DejaVu's ascent + descent, about 1.16 em.
        assert!(wide > 2.0 * narrow, "{wide} vs {narrow}");
        assert!((height - 23.3).abs() < 1.0, "{height}");
    }

    #[test]
    fn tick_decimals_follow_the_step() {
        // 140..160 in about 8 ticks: steps of 2 or 5 mm, whole numbers; 149.8..150.6: steps
        // of 0.1, one decimal; 0..0.02: 0.002 or 0.0025 steps, three or four.
        assert_eq!(tick_decimals(140.0..160.0, 8), 0);
        assert_eq!(tick_decimals(149.8..150.6, 8), 1);
        assert!((3..=4).contains(&tick_decimals(0.0..0.02, 8)));
    }

    #[test]
    fn text_is_drawn_anti_aliased_within_its_box() {
        let size = (200u32, 60u32);
        let mut rgb = vec![255u8; (size.0 * size.1 * 3) as usize];
        {
            let root = area(&mut rgb, size);
            let style = (FAMILY, 24).into_font().color(&BLACK);
            root.draw(&Text::new("Cpk 1.33", (10, 10), style))
                .expect("drawn");
            root.present().expect("presented");
        }
        let grey = rgb.chunks(3).filter(|p| p[0] > 0 && p[0] < 255).count();
        let black = rgb.chunks(3).filter(|p| p[0] == 0).count();
        assert!(grey > 50 && black > 20, "{grey} grey, {black} black pixels");
        // Nothing above the box's top or left of its start.
        let ink = |x: u32, y: u32| rgb[((y * size.0 + x) * 3) as usize] < 255;
        assert!((0..size.0).all(|x| !ink(x, 5)) && (0..size.1).all(|y| !ink(5, y)));
    }
}
