//! The rectangle fitted to the four sides' edge crossings: one orientation for all sides,
//! least squares with robust rejection of stray crossings.

use nalgebra::Vector2;

use super::EdgeFit;
use crate::measure::rect::Rect;

/// The outward normals of sides 0–3 of a rectangle turned by `theta` (one `sin_cos` for all).
fn side_normals(theta: f64) -> [Vector2<f64>; 4] {
    let (s, c) = theta.sin_cos();
    [
        Vector2::new(c, s),
        Vector2::new(-s, c),
        Vector2::new(-c, -s),
        Vector2::new(s, -c),
    ]
}

/// Each side's mean offset along its normal, `None` for a side without points.
fn offsets(points: &[Vec<Vector2<f64>>; 4], normals: &[Vector2<f64>; 4]) -> [Option<f64>; 4] {
    std::array::from_fn(|k| {
        let n = normals[k];
        (!points[k].is_empty())
            .then(|| points[k].iter().map(|p| n.dot(p)).sum::<f64>() / points[k].len() as f64)
    })
}

/// The squared residuals of the points from a rectangle turned by each of `thetas`, whose sides
/// pass through their points' mean offsets. Each sum runs over its side's points in order, as
/// `Iterator::sum` would; the eight running sums (four sides, two angles) are independent, so
/// they are advanced together and overlap in the processor instead of waiting on each other.
fn costs(points: &[Vec<Vector2<f64>>; 4], thetas: [f64; 2]) -> [f64; 2] {
    let normals = thetas.map(side_normals);
    let dots = side_sums(points, |k, p| [normals[0][k].dot(p), normals[1][k].dot(p)]);
    let means: [[Option<f64>; 2]; 4] = std::array::from_fn(|k| {
        let count = points[k].len() as f64;
        dots[k].map(|sum| (!points[k].is_empty()).then_some(sum / count))
    });
    let squares = side_sums(points, |k, p| {
        [0, 1].map(|j| (normals[j][k].dot(p) - means[k][j].unwrap_or(0.0)).powi(2))
    });
    [0, 1].map(|j| {
        (0..4)
            .map(|k| means[k][j].map_or(0.0, |_| squares[k][j]))
            .sum()
    })
}

/// Per side, the sums of `term`'s two values over the side's points, each in the points' order
/// and from the start value `Iterator::sum` uses, so each is the same bits as that sum.
fn side_sums(
    points: &[Vec<Vector2<f64>>; 4],
    term: impl Fn(usize, &Vector2<f64>) -> [f64; 2],
) -> [[f64; 2]; 4] {
    let start: f64 = std::iter::empty::<f64>().sum();
    let mut sums = [[start; 2]; 4];
    let longest = points.iter().map(Vec::len).max().unwrap_or(0);
    for i in 0..longest {
        for (side, side_points) in points.iter().enumerate() {
            if let Some(p) = side_points.get(i) {
                let [a, b] = term(side, p);
                sums[side][0] += a;
                sums[side][1] += b;
            }
        }
    }
    sums
}

/// Least-squares rectangle with one orientation for all four sides (golden-section search on
/// the angle; offsets are the sides' means), then two rounds of rejecting crossings more than
/// three robust deviations from their side. `residuals` is scratch.
pub(super) fn fit_rectangle(
    mut points: [Vec<Vector2<f64>>; 4],
    coarse: &Rect,
    min_samples: usize,
    residuals: &mut Vec<f64>,
) -> EdgeFit {
    let mut theta = coarse.axis.y.atan2(coarse.axis.x);
    for round in 0..3 {
        theta = best_angle(&points, theta);
        if round == 2 {
            break;
        }
        reject_stray(&mut points, theta, residuals);
    }
    rectangle_at(points, theta, coarse, min_samples)
}

/// The angle within ±0.05 rad of `theta` with the least squared residuals (golden section).
fn best_angle(points: &[Vec<Vector2<f64>>; 4], theta: f64) -> f64 {
    let (mut lo, mut hi) = (theta - 0.05, theta + 0.05);
    let golden = 0.618_033_988_749_895;
    for _ in 0..40 {
        let a = hi - golden * (hi - lo);
        let b = lo + golden * (hi - lo);
        let [cost_a, cost_b] = costs(points, [a, b]);
        if cost_a < cost_b {
            hi = b;
        } else {
            lo = a;
        }
    }
    (lo + hi) / 2.0
}

/// Drops crossings more than three robust deviations (at least 0.15 mm) from their side.
fn reject_stray(points: &mut [Vec<Vector2<f64>>; 4], theta: f64, residuals: &mut Vec<f64>) {
    let normals = side_normals(theta);
    let c = offsets(points, &normals);
    for k in 0..4 {
        let Some(ck) = c[k] else { continue };
        let n = normals[k];
        residuals.clear();
        residuals.extend(points[k].iter().map(|p| (n.dot(p) - ck).abs()));
        if residuals.len() < 4 {
            continue;
        }
        let middle = residuals.len() / 2;
        let (_, median, _) = residuals.select_nth_unstable_by(middle, f64::total_cmp);
        let scale = 1.4826 * *median;
        let limit = (3.0 * scale).max(0.15);
        points[k].retain(|p| (n.dot(p) - ck).abs() <= limit);
    }
}

/// The rectangle turned by `theta` through the sides' mean offsets, and its residual.
fn rectangle_at(
    points: [Vec<Vector2<f64>>; 4],
    theta: f64,
    coarse: &Rect,
    min_samples: usize,
) -> EdgeFit {
    let found: [bool; 4] = std::array::from_fn(|k| points[k].len() >= min_samples);
    let normals = side_normals(theta);
    let c = offsets(&points, &normals);
    // A side without crossings keeps the coarse rectangle's side.
    let coarse_offset = |k: usize| normals[k].dot(&coarse.center) + coarse.extent[k % 2] / 2.0;
    let offset: [f64; 4] = std::array::from_fn(|k| {
        if found[k] {
            c[k].unwrap_or_else(|| coarse_offset(k))
        } else {
            coarse_offset(k)
        }
    });
    let [axis, normal, _, _] = normals;
    let length = offset[0] + offset[2];
    let width = offset[1] + offset[3];
    let center = axis * (offset[0] - offset[2]) / 2.0 + normal * (offset[1] - offset[3]) / 2.0;
    let used: usize = (0..4).filter(|&k| found[k]).map(|k| points[k].len()).sum();
    let sq: f64 = (0..4)
        .filter(|&k| found[k])
        .map(|k| {
            let n = normals[k];
            points[k]
                .iter()
                .map(|p| (n.dot(p) - offset[k]).powi(2))
                .sum::<f64>()
        })
        .sum();
    EdgeFit {
        rect: Rect {
            center,
            axis,
            extent: [length, width],
        },
        found,
        samples: std::array::from_fn(|k| points[k].len()),
        rms_mm: if used > 0 {
            (sq / used as f64).sqrt()
        } else {
            0.0
        },
        points,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::ChaCha8Rng;
    use rand::{RngExt, SeedableRng};

    /// The cost one angle and one side at a time, with the iterators' own sums: what `costs`
    /// must give to the bit.
    fn cost_side_by_side(points: &[Vec<Vector2<f64>>; 4], theta: f64) -> f64 {
        let normals = side_normals(theta);
        let c = offsets(points, &normals);
        (0..4)
            .map(|k| {
                let n = normals[k];
                c[k].map_or(0.0, |ck| {
                    points[k].iter().map(|p| (n.dot(p) - ck).powi(2)).sum()
                })
            })
            .sum()
    }

    #[test]
    fn interleaved_costs_are_the_side_by_side_sums_to_the_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for trial in 0..50 {
            let points: [Vec<Vector2<f64>>; 4] = std::array::from_fn(|k| {
                let count = if k == trial % 4 {
                    trial % 3
                } else {
                    5 + (trial * (k + 1)) % 90
                };
                (0..count)
                    .map(|_| {
                        Vector2::new(rng.random_range(-80.0..80.0), rng.random_range(-30.0..30.0))
                    })
                    .collect()
            });
            let thetas = [rng.random_range(-0.2..0.2), rng.random_range(-0.2..0.2)];
            let expected = thetas.map(|t| cost_side_by_side(&points, t).to_bits());
            assert_eq!(
                costs(&points, thetas).map(f64::to_bits),
                expected,
                "trial {trial}"
            );
        }
    }

    #[test]
    fn rectangle_fit_recovers_sides() {
        let angle = 0.1f64;
        let axis = Vector2::new(angle.cos(), angle.sin());
        let normal = Vector2::new(-angle.sin(), angle.cos());
        let centre = Vector2::new(10.0, -5.0);
        let mut points: [Vec<Vector2<f64>>; 4] = Default::default();
        for i in 0..40 {
            let t = f64::from(i) - 20.0;
            let jitter = if i % 2 == 0 { 0.05 } else { -0.05 };
            points[0].push(centre + axis * (75.0 + jitter) + normal * t * 0.8);
            points[2].push(centre - axis * (75.0 + jitter) + normal * t * 0.8);
            points[1].push(centre + normal * (18.5 + jitter) + axis * t * 3.0);
            points[3].push(centre - normal * (18.5 + jitter) + axis * t * 3.0);
        }
        points[1].push(centre + normal * 30.0); // an outlier
        let coarse = Rect {
            center: centre,
            axis: Vector2::new(0.12f64.cos(), 0.12f64.sin()),
            extent: [148.0, 36.0],
        };
        let fit = fit_rectangle(points, &coarse, 6, &mut Vec::new());
        assert!((fit.rect.extent[0] - 150.0).abs() < 1e-6, "{:?}", fit.rect);
        assert!((fit.rect.extent[1] - 37.0).abs() < 1e-6);
        assert!((fit.rect.center - centre).norm() < 1e-6);
        assert!(fit.found.iter().all(|&f| f));
        assert_eq!(fit.samples[1], 40, "outlier rejected");
    }
}
