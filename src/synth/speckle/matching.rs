//! Disparity by block matching, as a structured-light sensor computes it: each window of the IR
//! image is compared by zero-normalised cross-correlation (ZNCC) with the reference image
//! shifted along the same row (the images are rectified), over a range of whole-pixel shifts;
//! the best shift is refined by a parabola through its neighbours' scores, and windows whose
//! best score is low, whose best is not unique, or that hold no texture become holes.
//! Window sums come from running sums, so a shift costs a few operations per pixel.

use std::ops::RangeInclusive;

/// How matches are scored and refused.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MatchParams {
    /// Window side, pixels (odd).
    pub window: usize,
    /// Lowest ZNCC score a match may have.
    pub min_score: f64,
    /// The best score must exceed the best non-neighbouring shift's score divided by this
    /// (e.g. 0.9: the runner-up must stay below 90 % of the best).
    pub uniqueness: f64,
    /// Lowest standard deviation of the IR window, DN: flatter windows hold no pattern.
    pub min_contrast_dn: f64,
}

/// The reference image prepared for matching: the image and its window sums.
#[derive(Debug, Clone)]
pub struct Reference {
    width: usize,
    height: usize,
    /// Extra columns on either side: reference column `c` is pixel `c − margin`.
    margin: usize,
    window: usize,
    image: Vec<f32>,
    sum: Vec<f64>,
    sum_sq: Vec<f64>,
}

impl Reference {
    /// Prepares `image` (`width` columns including `margin` on each side) for windows of
    /// side `window`.
    pub fn new(image: Vec<f32>, width: usize, height: usize, margin: usize, window: usize) -> Self {
        let squared: Vec<f64> = image.iter().map(|&v| f64::from(v) * f64::from(v)).collect();
        let plain: Vec<f64> = image.iter().map(|&v| f64::from(v)).collect();
        Self {
            width,
            height,
            margin,
            window,
            sum: box_sum(&plain, width, height, window),
            sum_sq: box_sum(&squared, width, height, window),
            image,
        }
    }

    /// The largest shift a window can take either way without leaving the reference.
    pub fn max_shift(&self) -> i32 {
        (self.margin as i32 - self.window as i32 / 2 - 1).max(0)
    }
}

/// The refined shift of every IR pixel (`NaN`: a hole) and its ZNCC score.
#[derive(Debug, Clone)]
pub struct Matches {
    /// Shift δ in pixels with IR(u) = reference(u − side·δ); `NaN` where no match is trusted.
    pub shift: Vec<f32>,
    /// The best ZNCC score (0 where the window leaves the image).
    pub score: Vec<f32>,
}

/// Per-pixel state of the search over shifts.
#[derive(Clone, Copy)]
struct Best {
    score: f64,
    shift: i32,
    before: f64,
    after: f64,
}

/// Matches the IR image (`width` × `height`) against `reference` over `shifts`; `side` is the
/// projector side (+1 right, −1 left), which sets the direction of the shift.
pub fn match_rows(
    ir: &[f32],
    width: usize,
    height: usize,
    reference: &Reference,
    side: f64,
    shifts: RangeInclusive<i32>,
    params: &MatchParams,
) -> Matches {
    let window = reference.window;
    let n = (window * window) as f64;
    let ir_plain: Vec<f64> = ir.iter().map(|&v| f64::from(v)).collect();
    let ir_sq: Vec<f64> = ir_plain.iter().map(|v| v * v).collect();
    let ir_sum = box_sum(&ir_plain, width, height, window);
    let ir_sum_sq = box_sum(&ir_sq, width, height, window);
    let ir_var: Vec<f64> = ir_sum
        .iter()
        .zip(&ir_sum_sq)
        .map(|(s, sq)| n * sq - s * s)
        .collect();
    let limit = reference.max_shift();
    let (lo, hi) = ((*shifts.start()).max(-limit), (*shifts.end()).min(limit));
    let scores_at = |shift: i32| -> Vec<f64> {
        zncc(ir, &ir_sum, &ir_var, width, height, reference, side, shift)
    };
    let unset = Best {
        score: f64::NEG_INFINITY,
        shift: lo,
        before: f64::NAN,
        after: f64::NAN,
    };
    let mut best = vec![unset; width * height];
    let mut previous: Option<Vec<f64>> = None;
    for shift in lo..=hi {
        let scores = scores_at(shift);
        for (i, b) in best.iter_mut().enumerate() {
            if scores[i] > b.score {
                *b = Best {
                    score: scores[i],
                    shift,
                    before: previous.as_ref().map_or(f64::NAN, |p| p[i]),
                    after: f64::NAN,
                };
            } else if b.shift == shift - 1 {
                b.after = scores[i];
            }
        }
        previous = Some(scores);
    }
    // Second pass: the best score away from the peak, for uniqueness.
    let mut runner_up = vec![f64::NEG_INFINITY; width * height];
    for shift in lo..=hi {
        let scores = scores_at(shift);
        for (i, r) in runner_up.iter_mut().enumerate() {
            if (shift - best[i].shift).abs() >= 2 && scores[i] > *r {
                *r = scores[i];
            }
        }
    }
    let min_var = params.min_contrast_dn.powi(2) * n * n;
    let mut out = Matches {
        shift: vec![f32::NAN; width * height],
        score: vec![0.0; width * height],
    };
    for i in 0..width * height {
        let b = best[i];
        if !b.score.is_finite() {
            continue;
        }
        out.score[i] = b.score as f32;
        let trusted = b.score >= params.min_score
            && runner_up[i] < params.uniqueness * b.score
            && ir_var[i] >= min_var
            && b.before.is_finite()
            && b.after.is_finite();
        if trusted {
            out.shift[i] = (f64::from(b.shift) + parabola_peak(b.before, b.score, b.after)) as f32;
        }
    }
    out
}

/// The offset (−0.5…0.5) of the vertex of the parabola through (−1, a), (0, b), (1, c).
fn parabola_peak(a: f64, b: f64, c: f64) -> f64 {
    let curvature = a - 2.0 * b + c;
    if curvature >= 0.0 {
        return 0.0;
    }
    (0.5 * (a - c) / curvature).clamp(-0.5, 0.5)
}

/// ZNCC of every IR window with the reference window `side·shift` columns to its left;
/// `NEG_INFINITY` where a window leaves the image or either window is flat.
#[allow(clippy::too_many_arguments)]
fn zncc(
    ir: &[f32],
    ir_sum: &[f64],
    ir_var: &[f64],
    width: usize,
    height: usize,
    reference: &Reference,
    side: f64,
    shift: i32,
) -> Vec<f64> {
    let window = reference.window;
    let n = (window * window) as f64;
    // Reference column of IR column u: u + margin − side·shift.
    let offset = reference.margin as i64 - (side * f64::from(shift)).round() as i64;
    let product: Vec<f64> = (0..width * height)
        .map(|i| {
            let (y, u) = (i / width, (i % width) as i64);
            let c = u + offset;
            if c < 0 || c as usize >= reference.width || y >= reference.height {
                return 0.0;
            }
            f64::from(ir[i]) * f64::from(reference.image[y * reference.width + c as usize])
        })
        .collect();
    let cross = box_sum(&product, width, height, window);
    let half = window / 2;
    let mut scores = vec![f64::NEG_INFINITY; width * height];
    for y in half..height.saturating_sub(half) {
        for u in half..width.saturating_sub(half) {
            let i = y * width + u;
            let c = u as i64 + offset;
            if c < half as i64 || c as usize + half >= reference.width {
                continue;
            }
            let r = y * reference.width + c as usize;
            let ref_var = n * reference.sum_sq[r] - reference.sum[r] * reference.sum[r];
            let denominator = (ir_var[i] * ref_var).sqrt();
            if denominator > 0.0 {
                scores[i] = (n * cross[i] - ir_sum[i] * reference.sum[r]) / denominator;
            }
        }
    }
    scores
}

/// The sum over the `window` × `window` square centred on each pixel, by running sums
/// (0 where the square leaves the image).
fn box_sum(image: &[f64], width: usize, height: usize, window: usize) -> Vec<f64> {
    let half = window / 2;
    let mut out = vec![0.0; width * height];
    if width < window || height < window {
        return out;
    }
    // Column sums of `window` rows, slid down the image.
    let mut columns = vec![0.0; width];
    for row in image.chunks_exact(width).take(window) {
        columns.iter_mut().zip(row).for_each(|(c, v)| *c += v);
    }
    for y in half..height - half {
        if y > half {
            let (gone, come) = (y - half - 1, y + half);
            for (u, c) in columns.iter_mut().enumerate() {
                *c += image[come * width + u] - image[gone * width + u];
            }
        }
        let mut acc: f64 = columns[..window].iter().sum();
        out[y * width + half] = acc;
        for u in half + 1..width - half {
            acc += columns[u + half] - columns[u - half - 1];
            out[y * width + u] = acc;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_sums_equal_direct_sums() {
        let (w, h) = (7, 6);
        let image: Vec<f64> = (0..w * h).map(|i| ((i * 37) % 11) as f64).collect();
        let sums = box_sum(&image, w, h, 3);
        for y in 1..h - 1 {
            for x in 1..w - 1 {
                let direct: f64 = (y - 1..=y + 1)
                    .flat_map(|yy| (x - 1..=x + 1).map(move |xx| (yy, xx)))
                    .map(|(yy, xx)| image[yy * w + xx])
                    .sum();
                assert!((sums[y * w + x] - direct).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn a_parabola_peaks_where_it_should() {
        // y = −(x − 0.3)²: samples at −1, 0, 1.
        let f = |x: f64| -(x - 0.3) * (x - 0.3);
        assert!((parabola_peak(f(-1.0), f(0.0), f(1.0)) - 0.3).abs() < 1e-12);
    }

    #[test]
    fn a_shifted_texture_is_found_at_its_shift() {
        let (w, h, margin) = (40, 20, 12);
        let texture = |x: i64, y: i64| (((x * 7919 + y * 104_729) % 97) as f32).abs();
        let reference: Vec<f32> = (0..h)
            .flat_map(|y| (0..w + 2 * margin).map(move |c| texture(c as i64, y as i64)))
            .collect();
        // IR(u) = reference(u − 3): the scene is shifted by 3 with the projector on the right
        // (a texture without correlation between neighbours: the parabola refines it only roughly).
        let ir: Vec<f32> = (0..h)
            .flat_map(|y| (0..w).map(move |u| texture((u + margin) as i64 - 3, y as i64)))
            .collect();
        let reference = Reference::new(reference, w + 2 * margin, h, margin, 5);
        let params = MatchParams {
            window: 5,
            min_score: 0.5,
            uniqueness: 0.95,
            min_contrast_dn: 1.0,
        };
        let matches = match_rows(&ir, w, h, &reference, 1.0, -6..=6, &params);
        let centre = 10 * w + 20;
        assert!(
            (matches.shift[centre] - 3.0).abs() < 0.05,
            "{}",
            matches.shift[centre]
        );
        assert!(matches.score[centre] > 0.99);
        assert!(matches.shift[0].is_nan());
    }
}
