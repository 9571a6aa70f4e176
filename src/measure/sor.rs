//! Statistical outlier removal (paper Eq. 4), defined exactly as Open3D's
//! `remove_statistical_outlier` (checked against its 0.20 release): for each point the mean
//! distance to its k nearest neighbours, the point itself included (one distance is 0); the
//! threshold is the mean of those means plus `ratio` sample standard deviations; a point is kept
//! when its mean is strictly below the threshold and not exactly 0.
//!
//! Two neighbour searches give the means: a k-d tree (kiddo's `ImmutableKdTree`, the reference)
//! and a search in a window of the organised pixel grid, which is much faster on depth images.

use std::num::NonZeroUsize;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::Vector3;

/// Which points survive, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct SorResult {
    /// Per input point: kept?
    pub keep: Vec<bool>,
    /// Per input point: mean distance to its k nearest neighbours (−1 when it had none).
    pub mean_distances: Vec<f64>,
    /// The cut-off: mean + ratio · σ of the means.
    pub threshold: f64,
}

impl SorResult {
    /// Number of points kept.
    pub fn kept(&self) -> usize {
        self.keep.iter().filter(|&&k| k).count()
    }
}

/// Open3D's decision from the per-point mean distances, with its exact arithmetic: the mean
/// sums only positive means but divides by every point that had neighbours, and σ uses n − 1.
pub fn decide(mean_distances: Vec<f64>, ratio: f64) -> SorResult {
    let valid = mean_distances.iter().filter(|&&m| m >= 0.0).count();
    if valid < 2 {
        return SorResult {
            keep: vec![false; mean_distances.len()],
            mean_distances,
            threshold: 0.0,
        };
    }
    let cloud_mean = mean_distances.iter().filter(|&&m| m > 0.0).sum::<f64>() / valid as f64;
    let sq_sum: f64 = mean_distances
        .iter()
        .filter(|&&m| m > 0.0)
        .map(|m| (m - cloud_mean) * (m - cloud_mean))
        .sum();
    let sd = (sq_sum / (valid - 1) as f64).sqrt();
    let threshold = cloud_mean + ratio * sd;
    SorResult {
        keep: mean_distances
            .iter()
            .map(|&m| m > 0.0 && m < threshold)
            .collect(),
        mean_distances,
        threshold,
    }
}

/// The reference: neighbours from a k-d tree over all points.
pub fn remove_outliers_kdtree(points: &[Vector3<f64>], k: usize, ratio: f64) -> SorResult {
    let Some(k) = NonZeroUsize::new(k) else {
        return decide(vec![-1.0; points.len()], ratio);
    };
    let coords: Vec<[f64; 3]> = points.iter().map(|p| [p.x, p.y, p.z]).collect();
    let Ok(tree) = ImmutableKdTree::<f64, 3>::new_from_slice(&coords) else {
        return decide(vec![-1.0; points.len()], ratio);
    };
    let means = coords
        .iter()
        .map(|c| {
            let found = tree
                .query(c)
                .nearest_n::<SquaredEuclidean<f64>>(k)
                .execute();
            if found.is_empty() {
                -1.0
            } else {
                found.iter().map(|n| n.distance.sqrt()).sum::<f64>() / found.len() as f64
            }
        })
        .collect();
    decide(means, ratio)
}

/// Most neighbours the grid search keeps per point.
pub const MAX_GRID_NEIGHBOURS: usize = 64;

/// The fast variant for organised clouds: each point's k nearest are sought among the points
/// whose pixels lie within `radius` pixels of its own. `pixel_of[i]` is point i's (x, y) and
/// `ray_slope[i]` the length of its ray's (x/z, y/z); `focal_px` the focal length.
///
/// Window offsets are visited nearest first. Two rays `g` pixels apart carry points at least
/// z · g / (f · √(1 + s²)) apart (s: the ray's slope, z: the nearer depth), so once the k-th
/// best distance among the offsets up to 3 pixels is below that bound for the rest of the
/// window, the rest cannot change the answer and is skipped. The result is exactly that of
/// searching the whole window.
#[allow(clippy::too_many_arguments)]
pub fn remove_outliers_grid(
    points: &[Vector3<f64>],
    pixel_of: &[(u32, u32)],
    ray_slope: &[f64],
    focal_px: f64,
    radius: u32,
    k: usize,
    ratio: f64,
) -> SorResult {
    if points.is_empty() || k == 0 {
        return decide(vec![-1.0; points.len()], ratio);
    }
    let r = radius as i64;
    let min_x = i64::from(pixel_of.iter().map(|p| p.0).min().unwrap_or(0));
    let min_y = i64::from(pixel_of.iter().map(|p| p.1).min().unwrap_or(0));
    let max_x = i64::from(pixel_of.iter().map(|p| p.0).max().unwrap_or(0));
    let max_y = i64::from(pixel_of.iter().map(|p| p.1).max().unwrap_or(0));
    let gw = max_x - min_x + 1 + 2 * r;
    let gh = max_y - min_y + 1 + 2 * r;
    let mut grid = vec![[f64::NAN; 3]; (gw * gh) as usize];
    let cell = |&(x, y): &(u32, u32)| (i64::from(y) - min_y + r) * gw + (i64::from(x) - min_x + r);
    for (p, pixel) in points.iter().zip(pixel_of) {
        grid[cell(pixel) as usize] = [p.x, p.y, p.z];
    }
    // Offsets by distance; the first stage is every offset within 3 pixels.
    let mut offsets: Vec<(i64, i64)> = (-r..=r)
        .flat_map(|dy| (-r..=r).map(move |dx| (dx, dy)))
        .collect();
    offsets.sort_by_key(|&(dx, dy)| (dx * dx + dy * dy, dy, dx));
    let first_stage = offsets
        .iter()
        .take_while(|&&(dx, dy)| dx * dx + dy * dy <= 9)
        .count();
    let next_g = offsets.get(first_stage).map_or(f64::INFINITY, |&(dx, dy)| {
        ((dx * dx + dy * dy) as f64).sqrt()
    });
    let z_min = points.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
    // The k smallest squared distances so far, ascending; candidates come nearest first, so
    // most are rejected by one comparison with the worst kept.
    let k = k.min(MAX_GRID_NEIGHBOURS);
    let mut best = [0.0f64; MAX_GRID_NEIGHBOURS];
    let means = points
        .iter()
        .zip(pixel_of)
        .zip(ray_slope)
        .map(|((p, pixel), slope)| {
            let mut len = 0usize;
            let centre = cell(pixel);
            let gather = |range: &[(i64, i64)],
                          best: &mut [f64; MAX_GRID_NEIGHBOURS],
                          len: &mut usize| {
                for &(dx, dy) in range {
                    let [x, y, z] = grid[(centre + dy * gw + dx) as usize];
                    let d2 = (x - p.x) * (x - p.x) + (y - p.y) * (y - p.y) + (z - p.z) * (z - p.z);
                    // NaN (an empty cell) fails every comparison and is skipped here.
                    if d2.is_nan() || (*len == k && d2 >= best[k - 1]) {
                        continue;
                    }
                    let mut at = if *len == k { k - 1 } else { *len };
                    while at > 0 && best[at - 1] > d2 {
                        best[at] = best[at - 1];
                        at -= 1;
                    }
                    best[at] = d2;
                    *len = (*len + 1).min(k);
                }
            };
            gather(&offsets[..first_stage], &mut best, &mut len);
            let slope_max = slope + f64::from(radius) / focal_px;
            let bound = z_min * next_g / (focal_px * (1.0 + slope_max * slope_max).sqrt());
            if !(len == k && best[k - 1] <= bound * bound) {
                gather(&offsets[first_stage..], &mut best, &mut len);
            }
            if len == 0 {
                return -1.0;
            }
            best[..len].iter().map(|d| d.sqrt()).sum::<f64>() / len as f64
        })
        .collect();
    decide(means, ratio)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_case() {
        // Five points on a line 1 apart and one far away; k = 2 (the point and its nearest).
        let mut points: Vec<Vector3<f64>> = (0..5)
            .map(|i| Vector3::new(f64::from(i), 0.0, 0.0))
            .collect();
        points.push(Vector3::new(100.0, 0.0, 0.0));
        let result = remove_outliers_kdtree(&points, 2, 1.0);
        // Means: 0.5 for the five, (0 + 96) / 2 = 48 for the far one.
        assert_eq!(result.mean_distances, vec![0.5, 0.5, 0.5, 0.5, 0.5, 48.0]);
        let mean = (0.5 * 5.0 + 48.0) / 6.0;
        let sd = ((5.0 * (0.5f64 - mean).powi(2) + (48.0 - mean).powi(2)) / 5.0).sqrt();
        assert!((result.threshold - (mean + sd)).abs() < 1e-12);
        assert_eq!(result.keep, vec![true, true, true, true, true, false]);
    }

    #[test]
    fn zero_mean_points_are_dropped() {
        // Three coincident points with k = 2 have mean distance 0: Open3D drops them.
        let mut points = vec![Vector3::new(5.0, 5.0, 5.0); 3];
        points.extend((0..4).map(|i| Vector3::new(f64::from(i) * 2.0, 0.0, 0.0)));
        let result = remove_outliers_kdtree(&points, 2, 2.0);
        assert!(!result.keep[0] && !result.keep[1] && !result.keep[2]);
        assert!(result.keep[3..].iter().all(|&k| k));
    }
}
