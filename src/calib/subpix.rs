//! Sub-pixel refinement of chessboard corners by gradient orthogonality (the criterion of
//! Förstner and of OpenCV's `cornerSubPix`): at the true saddle point `q`, every image gradient
//! `g` at a nearby point `p` is orthogonal to `p − q`, so `q` solves
//! `Σ w·g·gᵀ · q = Σ w·g·gᵀ · p` over a Gaussian-weighted window. Iterated from the detector's
//! estimate until the step is below `epsilon_px`.

use nalgebra::{Matrix2, Vector2};

/// How [`refine`] searches.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SubpixParams {
    /// Half-size of the window in pixels: the window is `(2·half_window + 1)²`. It must stay
    /// inside one square, so it is smaller than half a square's side in the image.
    pub half_window: u32,
    /// Stop when a step is shorter than this.
    pub epsilon_px: f64,
    /// Stop after this many steps.
    pub max_iterations: u32,
}

impl Default for SubpixParams {
    /// An 11 × 11 window and at most 30 steps, as OpenCV's calibration sample uses; the stop is
    /// 0.001 px rather than its 0.1 px, since a stricter stop costs little and only brings the
    /// corner closer to the fixed point.
    fn default() -> Self {
        Self {
            half_window: 5,
            epsilon_px: 0.001,
            max_iterations: 30,
        }
    }
}

/// A grey image borrowed as rows of bytes.
#[derive(Clone, Copy, Debug)]
pub struct GrayView<'a> {
    /// Pixels, row-major.
    pub pixels: &'a [u8],
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
}

impl GrayView<'_> {
    /// Bilinear sample with the border pixels repeated outside the image.
    fn sample(&self, x: f64, y: f64) -> f64 {
        let max_x = (self.width - 1) as f64;
        let max_y = (self.height - 1) as f64;
        let x = x.clamp(0.0, max_x);
        let y = y.clamp(0.0, max_y);
        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
        let (x1, y1) = ((x0 + 1).min(self.width - 1), (y0 + 1).min(self.height - 1));
        let (fx, fy) = (x - x0 as f64, y - y0 as f64);
        let at = |xx: usize, yy: usize| f64::from(self.pixels[yy * self.width + xx]);
        let top = at(x0, y0) * (1.0 - fx) + at(x1, y0) * fx;
        let bottom = at(x0, y1) * (1.0 - fx) + at(x1, y1) * fx;
        top * (1.0 - fy) + bottom * fy
    }
}

/// Refines one corner from `start`. Returns `start` unchanged when the window has no structure
/// (a singular system) or when the iteration wanders further than the window from `start`,
/// which means the estimate was not near a saddle.
pub fn refine(image: &GrayView<'_>, start: [f64; 2], params: &SubpixParams) -> [f64; 2] {
    if image.width < 2 || image.height < 2 {
        return start;
    }
    let half = i64::from(params.half_window.max(1));
    let weight = |d: f64| (-(d / half as f64).powi(2)).exp();
    let origin = Vector2::new(start[0], start[1]);
    let mut current = origin;
    for _ in 0..params.max_iterations.max(1) {
        let mut normal = Matrix2::zeros();
        let mut rhs = Vector2::zeros();
        for dy in -half..=half {
            for dx in -half..=half {
                let (x, y) = (current.x + dx as f64, current.y + dy as f64);
                let g = Vector2::new(
                    image.sample(x + 1.0, y) - image.sample(x - 1.0, y),
                    image.sample(x, y + 1.0) - image.sample(x, y - 1.0),
                );
                let outer = g * g.transpose() * (weight(dx as f64) * weight(dy as f64));
                normal += outer;
                rhs += outer * Vector2::new(dx as f64, dy as f64);
            }
        }
        let Some(inverse) = normal.try_inverse() else {
            return start;
        };
        let step = inverse * rhs;
        current += step;
        if (current - origin).abs().max() > half as f64 {
            return start;
        }
        if step.norm() < params.epsilon_px {
            break;
        }
    }
    [current.x, current.y]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An anti-aliased checkerboard saddle at (cx, cy), supersampled 16 × 16 per pixel.
    fn saddle(width: usize, height: usize, cx: f64, cy: f64) -> Vec<u8> {
        let mut out = vec![0; width * height];
        for y in 0..height {
            for x in 0..width {
                let mut sum = 0.0_f64;
                for sy in 0..16 {
                    for sx in 0..16 {
                        let px = x as f64 - 0.5 + (sx as f64 + 0.5) / 16.0 - cx;
                        let py = y as f64 - 0.5 + (sy as f64 + 0.5) / 16.0 - cy;
                        sum += if (px > 0.0) == (py > 0.0) {
                            220.0
                        } else {
                            30.0
                        };
                    }
                }
                out[y * width + x] = (sum / 256.0).round() as u8;
            }
        }
        out
    }

    #[test]
    fn finds_an_anti_aliased_saddle_from_two_pixels_away() {
        let (cx, cy) = (20.37, 18.81);
        let pixels = saddle(40, 40, cx, cy);
        let view = GrayView {
            pixels: &pixels,
            width: 40,
            height: 40,
        };
        let [x, y] = refine(&view, [cx + 1.6, cy - 1.2], &SubpixParams::default());
        assert!((x - cx).abs() < 0.1 && (y - cy).abs() < 0.1, "{x} {y}");
    }

    #[test]
    fn a_flat_window_leaves_the_estimate_alone() {
        let pixels = vec![128; 30 * 30];
        let view = GrayView {
            pixels: &pixels,
            width: 30,
            height: 30,
        };
        assert_eq!(
            refine(&view, [15.2, 14.9], &SubpixParams::default()),
            [15.2, 14.9]
        );
    }
}
