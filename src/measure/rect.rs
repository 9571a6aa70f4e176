//! Rectangles around 2D point sets in the belt plane: the exact minimum-area rectangle (convex
//! hull by Andrew's monotone chain, then rotating calipers over the hull's edges) and, for
//! comparison only, the PCA box that Open3D's default oriented bounding box amounts to.

use nalgebra::{Matrix2, Vector2};

/// An oriented rectangle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    /// Centre.
    pub center: Vector2<f64>,
    /// Unit vector along the first side (`extent[0]`).
    pub axis: Vector2<f64>,
    /// Side lengths along `axis` and along its perpendicular.
    pub extent: [f64; 2],
}

impl Rect {
    /// Area.
    pub fn area(&self) -> f64 {
        self.extent[0] * self.extent[1]
    }

    /// The perpendicular of `axis` (counter-clockwise).
    pub fn normal(&self) -> Vector2<f64> {
        Vector2::new(-self.axis.y, self.axis.x)
    }

    /// The four corners, counter-clockwise.
    pub fn corners(&self) -> [Vector2<f64>; 4] {
        let a = self.axis * self.extent[0] / 2.0;
        let b = self.normal() * self.extent[1] / 2.0;
        [
            self.center - a - b,
            self.center + a - b,
            self.center + a + b,
            self.center - a + b,
        ]
    }

    /// The same rectangle described with its first axis the side nearer `direction`
    /// (pointing the same way), so that length and width never swap between frames.
    pub fn aligned_to(&self, direction: &Vector2<f64>) -> Rect {
        let normal = self.normal();
        let (axis, extent) = if self.axis.dot(direction).abs() >= normal.dot(direction).abs() {
            (self.axis, self.extent)
        } else {
            (normal, [self.extent[1], self.extent[0]])
        };
        let axis = if axis.dot(direction) < 0.0 {
            -axis
        } else {
            axis
        };
        Rect {
            center: self.center,
            axis,
            extent,
        }
    }
}

fn cross(o: &Vector2<f64>, a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
}

/// The buffers of a hull and its minimum-area rectangle, kept between calls so that neither
/// allocates once they have grown to the point sets' size.
#[derive(Debug, Default)]
pub struct HullScratch {
    /// The finite points, sorted and deduplicated.
    sorted: Vec<Vector2<f64>>,
    /// The hull being built.
    hull: Vec<Vector2<f64>>,
}

/// Convex hull, counter-clockwise, without collinear points (Andrew's monotone chain).
pub fn convex_hull(points: &[Vector2<f64>]) -> Vec<Vector2<f64>> {
    let mut scratch = HullScratch::default();
    convex_hull_in(points, &mut scratch);
    scratch.hull
}

/// [`convex_hull`] into `scratch.hull`.
fn convex_hull_in(points: &[Vector2<f64>], scratch: &mut HullScratch) {
    let HullScratch { sorted, hull } = scratch;
    sorted.clear();
    sorted.extend(
        points
            .iter()
            .copied()
            .filter(|p| p.x.is_finite() && p.y.is_finite()),
    );
    // Unstable is exact: points equal under `total_cmp` are the same bits.
    sorted.sort_unstable_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    sorted.dedup();
    hull.clear();
    if sorted.len() < 3 {
        hull.extend_from_slice(sorted);
        return;
    }
    hull.reserve(2 * sorted.len());
    half_hull(hull, sorted.iter());
    half_hull(hull, sorted.iter().rev());
}

/// Appends one monotone chain of the sorted points to `hull`, without its last point.
fn half_hull<'a>(hull: &mut Vec<Vector2<f64>>, sorted: impl Iterator<Item = &'a Vector2<f64>>) {
    let start = hull.len();
    for p in sorted {
        while hull.len() >= start + 2
            && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], p) <= 0.0
        {
            hull.pop();
        }
        hull.push(*p);
    }
    hull.pop();
}

/// The minimum-area rectangle enclosing the points: one of its sides lies on a hull edge, so
/// every edge is tried, with three calipers (farthest along the edge's normal, extreme forward
/// and backward along the edge) that only ever advance around the hull.
pub fn min_area_rect(points: &[Vector2<f64>]) -> Option<Rect> {
    min_area_rect_in(points, &mut HullScratch::default())
}

/// [`min_area_rect`] with its hull built in `scratch`.
pub fn min_area_rect_in(points: &[Vector2<f64>], scratch: &mut HullScratch) -> Option<Rect> {
    convex_hull_in(points, scratch);
    let hull = &scratch.hull;
    let n = hull.len();
    if n < 3 {
        return None;
    }
    let at = |i: usize| hull[i % n];
    let frame = |i: usize| {
        let axis = (at(i + 1) - at(i)).normalize();
        (axis, Vector2::new(-axis.y, axis.x))
    };
    let argmax = |f: &dyn Fn(&Vector2<f64>) -> f64| {
        (0..n)
            .max_by(|&a, &b| f(&hull[a]).total_cmp(&f(&hull[b])))
            .unwrap_or(0)
    };
    let (axis0, normal0) = frame(0);
    let mut far = argmax(&|p| p.dot(&normal0));
    let mut forward = argmax(&|p| p.dot(&axis0));
    let mut backward = argmax(&|p| -p.dot(&axis0));
    let advance = |index: &mut usize, score: &dyn Fn(&Vector2<f64>) -> f64| {
        for _ in 0..n {
            if score(&at(*index + 1)) > score(&at(*index)) {
                *index = (*index + 1) % n;
            } else {
                break;
            }
        }
    };
    let mut best: Option<Rect> = None;
    for i in 0..n {
        let (axis, normal) = frame(i);
        advance(&mut far, &|p| p.dot(&normal));
        advance(&mut forward, &|p| p.dot(&axis));
        advance(&mut backward, &|p| -p.dot(&axis));
        let origin = at(i);
        let max_axis = (at(forward) - origin).dot(&axis);
        let min_axis = (at(backward) - origin).dot(&axis);
        let height = (at(far) - origin).dot(&normal);
        let rect = Rect {
            center: origin + axis * (max_axis + min_axis) / 2.0 + normal * height / 2.0,
            axis,
            extent: [max_axis - min_axis, height],
        };
        if best.is_none_or(|b| rect.area() < b.area()) {
            best = Some(rect);
        }
    }
    best
}

/// The PCA box: axes from the points' covariance, extents from their spread along the axes.
pub fn pca_box(points: &[Vector2<f64>]) -> Option<Rect> {
    pca_box_in(points.iter().copied(), &mut Vec::new())
}

/// [`pca_box`] of `points`, which are gathered into `flat` (emptied first) as their sum is
/// taken, to save a pass over them.
pub fn pca_box_in(
    points: impl IntoIterator<Item = Vector2<f64>>,
    flat: &mut Vec<Vector2<f64>>,
) -> Option<Rect> {
    flat.clear();
    let mut sum = Vector2::zeros();
    flat.extend(points.into_iter().inspect(|p| sum += p));
    if flat.len() < 3 {
        return None;
    }
    let mean = sum / flat.len() as f64;
    let cov = covariance(flat, &mean);
    let eigen = cov.symmetric_eigen();
    let major = if eigen.eigenvalues[0] >= eigen.eigenvalues[1] {
        0
    } else {
        1
    };
    let axis: Vector2<f64> = eigen.eigenvectors.column(major).into_owned().normalize();
    let normal = Vector2::new(-axis.y, axis.x);
    let (lo, hi) = spread(flat, &mean, [axis, normal]);
    Some(Rect {
        center: mean + axis * (lo[0] + hi[0]) / 2.0 + normal * (lo[1] + hi[1]) / 2.0,
        axis,
        extent: [hi[0] - lo[0], hi[1] - lo[1]],
    })
}

/// The sums of the outer products of the points' offsets from `mean`, in the points' order: the
/// same bits as adding up `d * d.transpose()`, whose two off-diagonal products are equal, so
/// only three sums are kept.
fn covariance(points: &[Vector2<f64>], mean: &Vector2<f64>) -> Matrix2<f64> {
    let (mut xx, mut xy, mut yy) = (0.0, 0.0, 0.0);
    for p in points {
        let d = p - mean;
        xx += d.x * d.x;
        xy += d.x * d.y;
        yy += d.y * d.y;
    }
    Matrix2::new(xx, xy, xy, yy)
}

/// The least and greatest offsets of the points from `mean` along each of `directions`. Minima
/// and maxima do not depend on order, so the points are taken in two interleaved halves whose
/// running extremes do not wait on each other.
fn spread(
    points: &[Vector2<f64>],
    mean: &Vector2<f64>,
    directions: [Vector2<f64>; 2],
) -> ([f64; 2], [f64; 2]) {
    let mut lo = [[f64::INFINITY; 2]; 2];
    let mut hi = [[f64::NEG_INFINITY; 2]; 2];
    let mut widen = |half: usize, p: &Vector2<f64>| {
        let d = p - mean;
        for (k, dir) in directions.iter().enumerate() {
            let s = d.dot(dir);
            lo[half][k] = lo[half][k].min(s);
            hi[half][k] = hi[half][k].max(s);
        }
    };
    let mut pairs = points.chunks_exact(2);
    for pair in &mut pairs {
        widen(0, &pair[0]);
        widen(1, &pair[1]);
    }
    for p in pairs.remainder() {
        widen(0, p);
    }
    (
        std::array::from_fn(|k| lo[0][k].min(lo[1][k])),
        std::array::from_fn(|k| hi[0][k].max(hi[1][k])),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::ChaCha8Rng;
    use rand::{RngExt, SeedableRng};

    /// The minimum over every hull edge direction, tried one by one in O(n²).
    fn brute_force(points: &[Vector2<f64>]) -> f64 {
        let hull = convex_hull(points);
        let mut best = f64::INFINITY;
        for i in 0..hull.len() {
            let axis = (hull[(i + 1) % hull.len()] - hull[i]).normalize();
            let normal = Vector2::new(-axis.y, axis.x);
            let span = |d: &Vector2<f64>| {
                let s: Vec<f64> = hull.iter().map(|p| p.dot(d)).collect();
                s.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
                    - s.iter().cloned().fold(f64::INFINITY, f64::min)
            };
            best = best.min(span(&axis) * span(&normal));
        }
        best
    }

    #[test]
    fn matches_brute_force_on_random_sets() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for trial in 0..200 {
            let n = 3 + trial % 60;
            let points: Vec<Vector2<f64>> = (0..n)
                .map(|_| Vector2::new(rng.random_range(-50.0..50.0), rng.random_range(-20.0..20.0)))
                .collect();
            let rect = min_area_rect(&points).expect("rect");
            let expected = brute_force(&points);
            assert!(
                (rect.area() - expected).abs() <= 1e-9 * expected.max(1.0),
                "trial {trial}: {} vs {expected}",
                rect.area()
            );
            for p in &points {
                let d = p - rect.center;
                assert!(d.dot(&rect.axis).abs() <= rect.extent[0] / 2.0 + 1e-9);
                assert!(d.dot(&rect.normal()).abs() <= rect.extent[1] / 2.0 + 1e-9);
            }
        }
    }

    /// The PCA box as first written: nalgebra's sums and outer products, one extreme at a time.
    fn pca_box_reference(points: &[Vector2<f64>]) -> Option<Rect> {
        if points.len() < 3 {
            return None;
        }
        let mean = points.iter().sum::<Vector2<f64>>() / points.len() as f64;
        let mut cov = Matrix2::zeros();
        for p in points {
            let d = p - mean;
            cov += d * d.transpose();
        }
        let eigen = cov.symmetric_eigen();
        let major = usize::from(eigen.eigenvalues[0] < eigen.eigenvalues[1]);
        let axis: Vector2<f64> = eigen.eigenvectors.column(major).into_owned().normalize();
        let normal = Vector2::new(-axis.y, axis.x);
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in points {
            let d = p - mean;
            for (k, dir) in [axis, normal].iter().enumerate() {
                let s = d.dot(dir);
                lo[k] = lo[k].min(s);
                hi[k] = hi[k].max(s);
            }
        }
        Some(Rect {
            center: mean + axis * (lo[0] + hi[0]) / 2.0 + normal * (lo[1] + hi[1]) / 2.0,
            axis,
            extent: [hi[0] - lo[0], hi[1] - lo[1]],
        })
    }

    #[test]
    fn pca_box_is_the_reference_to_the_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(23);
        for trial in 0..100 {
            let (angle, n) = (rng.random_range(-1.5..1.5f64), trial * 7 % 301);
            let points: Vec<Vector2<f64>> = (0..n)
                .map(|_| {
                    let (a, b) = (rng.random_range(-90.0..90.0), rng.random_range(-25.0..25.0));
                    Vector2::new(
                        a * angle.cos() - b * angle.sin(),
                        a * angle.sin() + b * angle.cos(),
                    )
                })
                .collect();
            let bits = |r: Option<Rect>| {
                r.map(|r| {
                    [
                        r.center.x,
                        r.center.y,
                        r.axis.x,
                        r.axis.y,
                        r.extent[0],
                        r.extent[1],
                    ]
                    .map(f64::to_bits)
                })
            };
            assert_eq!(
                bits(pca_box(&points)),
                bits(pca_box_reference(&points)),
                "trial {trial}"
            );
        }
    }

    #[test]
    fn recovers_a_turned_rectangle_and_aligns_it() {
        let angle = 0.3f64;
        let (axis, normal) = (
            Vector2::new(angle.cos(), angle.sin()),
            Vector2::new(-angle.sin(), angle.cos()),
        );
        let mut points = Vec::new();
        for i in 0..=20 {
            for j in 0..=5 {
                points.push(
                    axis * (f64::from(i) * 10.0 - 100.0) + normal * (f64::from(j) * 8.0 - 20.0),
                );
            }
        }
        let rect = min_area_rect(&points)
            .expect("rect")
            .aligned_to(&Vector2::x());
        assert!(
            (rect.extent[0] - 200.0).abs() < 1e-9 && (rect.extent[1] - 40.0).abs() < 1e-9,
            "{rect:?}"
        );
        assert!(rect.axis.dot(&axis) > 1.0 - 1e-12);
        let across = rect.aligned_to(&Vector2::y());
        assert!((across.extent[0] - 40.0).abs() < 1e-9);
        let pca = pca_box(&points).expect("pca").aligned_to(&Vector2::x());
        assert!((pca.extent[0] - 200.0).abs() < 1e-6);
    }
}
