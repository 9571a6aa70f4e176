//! The colour image's brightness between pixel centres: the mean of R, G and B, made linear in
//! light again (the camera's transfer curve undone, so a blurred edge's gradient peaks where
//! the edge is and not towards its dark side), bilinear.

use crate::frame::ColorFrame;

/// The camera's transfer curve, the sum of an 8-bit R, G and B → linear light on a 0–255
/// scale: the power 2.2 of sRGB-like UVC cameras.
pub(super) fn linear_table() -> Vec<f64> {
    (0..766)
        .map(|sum| 255.0 * (f64::from(sum) / 765.0).powf(2.2))
        .collect()
}

/// Brightness (0–255) at image point (`u`, `v`), pixel centres at integers; `None` when the
/// four neighbours are not all inside the image.
pub(super) fn grey_at(frame: &ColorFrame, table: &[f64], u: f64, v: f64) -> Option<f64> {
    let (w, h) = (frame.width() as usize, frame.height() as usize);
    if !(u >= 0.0 && v >= 0.0) {
        return None;
    }
    let (x0, y0) = (u.floor() as usize, v.floor() as usize);
    if x0 + 1 >= w || y0 + 1 >= h {
        return None;
    }
    let (fx, fy) = (u - x0 as f64, v - y0 as f64);
    let rgb = frame.rgb();
    let px = |x: usize, y: usize| {
        let i = (y * w + x) * 3;
        let sum = usize::from(rgb[i]) + usize::from(rgb[i + 1]) + usize::from(rgb[i + 2]);
        table.get(sum).copied().unwrap_or(255.0)
    };
    let top = px(x0, y0) + fx * (px(x0 + 1, y0) - px(x0, y0));
    let bottom = px(x0, y0 + 1) + fx * (px(x0 + 1, y0 + 1) - px(x0, y0 + 1));
    Some(top + fy * (bottom - top))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilinear_between_pixels_and_none_outside() {
        let mut frame = ColorFrame::black(4, 4);
        for (i, v) in frame.rgb_mut().chunks_mut(3).enumerate() {
            let x = (i % 4) as u8;
            v.copy_from_slice(&[x * 30, x * 30, x * 30]);
        }
        let lin = |g: f64| 255.0 * (g / 255.0).powf(2.2);
        let table = linear_table();
        let got = grey_at(&frame, &table, 1.5, 1.0).expect("inside");
        assert!((got - (lin(30.0) + lin(60.0)) / 2.0).abs() < 1e-9, "{got}");
        assert_eq!(grey_at(&frame, &table, 3.0, 1.0), None);
        assert_eq!(grey_at(&frame, &table, -0.1, 1.0), None);
    }
}
