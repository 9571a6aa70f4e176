//! A small RGB canvas with lines and 8 × 8 text, for the PNG reports and plots people read.

use font8x8::UnicodeFonts;

/// An RGB canvas.
pub(crate) struct Canvas {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Pixels, row-major RGB.
    pub rgb: Vec<u8>,
}

impl Canvas {
    /// Sets one pixel; outside the canvas nothing happens.
    pub fn put(&mut self, x: i64, y: i64, color: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            let i = (y as usize * self.width + x as usize) * 3;
            self.rgb[i..i + 3].copy_from_slice(&color);
        }
    }

    /// A one-pixel line.
    pub fn line(&mut self, (x0, y0): (f64, f64), (x1, y1): (f64, f64), color: [u8; 3]) {
        let steps = (x1 - x0).abs().max((y1 - y0).abs()).ceil().max(1.0) as usize;
        for s in 0..=steps {
            let t = s as f64 / steps as f64;
            self.put(
                (x0 + t * (x1 - x0)).round() as i64,
                (y0 + t * (y1 - y0)).round() as i64,
                color,
            );
        }
    }

    /// Text in the 8 × 8 font, `scale` pixels per font pixel.
    pub fn text(&mut self, x: i64, y: i64, text: &str, color: [u8; 3], scale: i64) {
        for (n, ch) in text.chars().enumerate() {
            let glyph = font8x8::BASIC_FONTS.get(ch).unwrap_or([0; 8]);
            for (row, bits) in glyph.iter().enumerate() {
                for col in 0..8 {
                    if bits & (1 << col) != 0 {
                        for dy in 0..scale {
                            for dx in 0..scale {
                                self.put(
                                    x + (n as i64 * 8 + col) * scale + dx,
                                    y + row as i64 * scale + dy,
                                    color,
                                );
                            }
                        }
                    }
                }
            }
        }
    }
}
