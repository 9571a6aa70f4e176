//! plotters' bitmap backend with its text drawn in the 8 × 8 font, so that the charts need no
//! system font (the box has none to rely on), and the PNG encoding the charts share.

use font8x8::UnicodeFonts;
use plotters::backend::BitMapBackend;
use plotters::prelude::*;
use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingErrorKind,
};

/// plotters' bitmap backend with its text drawn in the 8 × 8 font.
pub(crate) struct Font8x8Backend<'a>(pub BitMapBackend<'a>);

/// What the bitmap backend fails with.
pub(crate) type BitmapError = <BitMapBackend<'static> as DrawingBackend>::ErrorType;

/// Font pixels per glyph pixel for a plotters font size.
fn glyph_scale(size: f64) -> i32 {
    ((size / 9.0).round() as i32).max(1)
}

impl DrawingBackend for Font8x8Backend<'_> {
    type ErrorType = BitmapError;

    fn get_size(&self) -> (u32, u32) {
        self.0.get_size()
    }
    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<BitmapError>> {
        self.0.ensure_prepared()
    }
    fn present(&mut self) -> Result<(), DrawingErrorKind<BitmapError>> {
        self.0.present()
    }
    fn draw_pixel(
        &mut self,
        point: BackendCoord,
        color: BackendColor,
    ) -> Result<(), DrawingErrorKind<BitmapError>> {
        self.0.draw_pixel(point, color)
    }
    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Result<(), DrawingErrorKind<BitmapError>> {
        self.0.draw_line(from, to, style)
    }
    fn draw_rect<S: BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<BitmapError>> {
        self.0.draw_rect(upper_left, bottom_right, style, fill)
    }

    fn estimate_text_size<T: BackendTextStyle>(
        &self,
        text: &str,
        style: &T,
    ) -> Result<(u32, u32), DrawingErrorKind<BitmapError>> {
        let scale = glyph_scale(style.size()) as u32;
        Ok((8 * scale * text.chars().count() as u32, 8 * scale))
    }

    fn draw_text<T: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &T,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<BitmapError>> {
        let scale = glyph_scale(style.size());
        let (width, height) = (8 * scale * text.chars().count() as i32, 8 * scale);
        let anchor = style.anchor();
        let dx = match anchor.h_pos {
            HPos::Left => 0,
            HPos::Center => -width / 2,
            HPos::Right => -width,
        };
        let dy = match anchor.v_pos {
            VPos::Top => 0,
            VPos::Center => -height / 2,
            VPos::Bottom => -height,
        };
        let (transform, color) = (style.transform(), style.color());
        let (w, h) = self.get_size();
        for (n, ch) in text.chars().enumerate() {
            let glyph = font8x8::BASIC_FONTS.get(ch).unwrap_or([0; 8]);
            for (row, bits) in glyph.iter().enumerate() {
                for col in (0..8).filter(|col| bits & (1 << col) != 0) {
                    for (sx, sy) in (0..scale).flat_map(|sx| (0..scale).map(move |sy| (sx, sy))) {
                        let x = (n as i32 * 8 + col) * scale + sx + dx;
                        let y = row as i32 * scale + sy + dy;
                        let (x, y) = transform.transform(x, y);
                        let (x, y) = (pos.0 + x, pos.1 + y);
                        if x >= 0 && y >= 0 && (x as u32) < w && (y as u32) < h {
                            self.0.draw_pixel((x, y), color)?;
                        }
                    }
                }
            }
        }
        Ok(())
    }
}

/// A chart's drawing area on the 8 × 8 font backend.
pub(crate) type Area<'a> = DrawingArea<Font8x8Backend<'a>, plotters::coord::Shift>;

/// What drawing on an [`Area`] returns.
pub(crate) type DrawResult = Result<(), DrawingAreaErrorKind<BitmapError>>;

/// The whole of `rgb` (row-major RGB, `size` pixels; what is there already stays, so a chart
/// can draw over a picture) as a drawing area.
pub(crate) fn area(rgb: &mut [u8], size: (u32, u32)) -> Area<'_> {
    Font8x8Backend(BitMapBackend::with_buffer(rgb, size)).into_drawing_area()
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
