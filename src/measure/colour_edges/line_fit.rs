//! A rectangle with one orientation fitted to the four sides' colour edge points by
//! iteratively reweighted least squares with Tukey's biweight: a point further than
//! 4.685 robust deviations (MAD) from its side weighs nothing, so a glint, a stripe or a JPEG
//! block that fooled a normal does not move the side.

use nalgebra::Vector2;

use super::side_normals;
use crate::measure::rect::Rect;

/// Tukey's tuning constant (95 % efficiency under Gaussian noise).
const TUKEY_C: f64 = 4.685;
/// Smallest robust deviation, mm: below it the points agree to the image's own precision.
const MIN_SCALE_MM: f64 = 0.01;
/// Reweighting rounds.
const ROUNDS: usize = 8;

/// The fitted outline.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct OutlineFit {
    /// Per side, the offset of its line along its outward normal from the belt origin, mm.
    pub offsets: [f64; 4],
    /// Per side, points with weight above zero.
    pub samples: [usize; 4],
    /// Per side, weighted RMS distance of those points from the line, mm.
    pub scatter_mm: [f64; 4],
    /// Turn of the fitted orientation from `start`'s, radians.
    pub turn_rad: f64,
}

/// Fits the outline to `points` per side, starting from the orientation of `start`.
pub(super) fn fit_outline(points: &[Vec<Vector2<f64>>; 4], start: &Rect) -> OutlineFit {
    let theta0 = start.axis.y.atan2(start.axis.x);
    let mut theta = theta0;
    let mut weights: [Vec<f64>; 4] = std::array::from_fn(|k| vec![1.0; points[k].len()]);
    let mut offsets = [0.0; 4];
    for round in 0..ROUNDS {
        let axis = Vector2::new(theta.cos(), theta.sin());
        let normals = side_normals(&axis);
        // d(n_k · p)/dθ = n_{k+1} · p: the orientation's step, with each side's offset the
        // weighted mean, in closed form.
        let (mut num, mut den) = (0.0, 0.0);
        let mut means = [(0.0, 0.0); 4];
        for k in 0..4 {
            let (n, dn) = (normals[k], normals[(k + 1) % 4]);
            let wsum: f64 = weights[k].iter().sum();
            if wsum <= 0.0 {
                continue;
            }
            let a: f64 = points[k]
                .iter()
                .zip(&weights[k])
                .map(|(p, w)| w * n.dot(p))
                .sum::<f64>()
                / wsum;
            let j: f64 = points[k]
                .iter()
                .zip(&weights[k])
                .map(|(p, w)| w * dn.dot(p))
                .sum::<f64>()
                / wsum;
            means[k] = (a, j);
            for (p, w) in points[k].iter().zip(&weights[k]) {
                let (da, dj) = (n.dot(p) - a, dn.dot(p) - j);
                num += w * da * dj;
                den += w * dj * dj;
            }
        }
        let step = if den > 1e-9 {
            (-num / den).clamp(-0.02, 0.02)
        } else {
            0.0
        };
        theta += step;
        offsets = std::array::from_fn(|k| means[k].0 + step * means[k].1);
        if round + 1 == ROUNDS {
            break;
        }
        // Reweight at the new orientation.
        let axis = Vector2::new(theta.cos(), theta.sin());
        let normals = side_normals(&axis);
        for k in 0..4 {
            let residuals: Vec<f64> = points[k]
                .iter()
                .map(|p| normals[k].dot(p) - offsets[k])
                .collect();
            let mut abs: Vec<f64> = residuals.iter().map(|r| r.abs()).collect();
            if abs.is_empty() {
                continue;
            }
            let middle = abs.len() / 2;
            let (_, mad, _) = abs.select_nth_unstable_by(middle, f64::total_cmp);
            let scale = (1.4826 * *mad).max(MIN_SCALE_MM);
            for (w, r) in weights[k].iter_mut().zip(&residuals) {
                let u = r / (TUKEY_C * scale);
                *w = if u.abs() < 1.0 {
                    (1.0 - u * u).powi(2)
                } else {
                    0.0
                };
            }
        }
    }
    let axis = Vector2::new(theta.cos(), theta.sin());
    let normals = side_normals(&axis);
    let samples: [usize; 4] =
        std::array::from_fn(|k| weights[k].iter().filter(|&&w| w > 0.0).count());
    let scatter_mm: [f64; 4] = std::array::from_fn(|k| {
        let wsum: f64 = weights[k].iter().sum();
        if wsum <= 0.0 {
            return 0.0;
        }
        let sq: f64 = points[k]
            .iter()
            .zip(&weights[k])
            .map(|(p, w)| w * (normals[k].dot(p) - offsets[k]).powi(2))
            .sum();
        (sq / wsum).sqrt()
    });
    OutlineFit {
        offsets,
        samples,
        scatter_mm,
        turn_rad: theta - theta0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_turned_rectangle_through_stray_points() {
        let angle = 0.2f64;
        let axis = Vector2::new(angle.cos(), angle.sin());
        let normal = Vector2::new(-angle.sin(), angle.cos());
        let centre = Vector2::new(12.0, -4.0);
        let mut points: [Vec<Vector2<f64>>; 4] = Default::default();
        for i in 0..60 {
            let t = f64::from(i) - 30.0;
            let jitter = 0.03 * if i % 3 == 0 { 1.0 } else { -0.5 };
            points[0].push(centre + axis * (100.0 + jitter) + normal * t);
            points[2].push(centre - axis * (100.0 - jitter) + normal * t);
            points[1].push(centre + normal * (75.0 + jitter) + axis * t * 2.0);
            points[3].push(centre - normal * (75.0 - jitter) + axis * t * 2.0);
        }
        for side in &mut points {
            side.push(centre + axis * 3.0); // glints inside
        }
        let start = Rect {
            center: centre,
            axis: Vector2::new(0.21f64.cos(), 0.21f64.sin()),
            extent: [199.0, 149.0],
        };
        let fit = fit_outline(&points, &start);
        let length = fit.offsets[0] + fit.offsets[2];
        let width = fit.offsets[1] + fit.offsets[3];
        assert!((length - 200.0).abs() < 0.01, "{length}");
        assert!((width - 150.0).abs() < 0.01, "{width}");
        assert!((fit.turn_rad + 0.01).abs() < 1e-3, "{}", fit.turn_rad);
        assert_eq!(fit.samples, [60; 4]);
    }
}
