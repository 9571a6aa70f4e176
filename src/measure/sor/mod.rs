//! Statistical outlier removal (paper Eq. 4), defined exactly as Open3D's
//! `remove_statistical_outlier` (checked against its 0.20 release): for each point the mean
//! distance to its k nearest neighbours, the point itself included (one distance is 0); the
//! threshold is the mean of those means plus `ratio` sample standard deviations; a point is kept
//! when its mean is strictly below the threshold and not exactly 0.
//!
//! Two neighbour searches give the means: a k-d tree (kiddo's `ImmutableKdTree`, the reference)
//! and a search in a window of the organised pixel grid, which is much faster on depth images.
//! The pipeline needs only the decision, which [`GridSearch::keep`] reaches faster still by
//! bounding the means instead of computing them to the last bit ([`block`]).

mod block;

use std::num::NonZeroUsize;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::Vector3;

use crate::measure::deproject::RayTable;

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
    let mut keep = Vec::new();
    let threshold = decide_into(&mean_distances, ratio, &mut keep);
    SorResult {
        keep,
        mean_distances,
        threshold,
    }
}

/// [`decide`] into a reused `keep`; returns the threshold.
fn decide_into(mean_distances: &[f64], ratio: f64, keep: &mut Vec<bool>) -> f64 {
    keep.clear();
    let Some(cut) = Cut::of(mean_distances, ratio) else {
        keep.resize(mean_distances.len(), false);
        return 0.0;
    };
    keep.extend(mean_distances.iter().map(|&m| m > 0.0 && m < cut.threshold));
    cut.threshold
}

/// Open3D's threshold and what it is made of.
#[derive(Debug, Clone, Copy)]
struct Cut {
    /// Points that had neighbours.
    valid: usize,
    /// The mean of the means (of the positive ones, over `valid`).
    mean: f64,
    /// Their sample standard deviation.
    sd: f64,
    threshold: f64,
}

impl Cut {
    /// `None` when fewer than two points had neighbours (Open3D then keeps none).
    fn of(mean_distances: &[f64], ratio: f64) -> Option<Cut> {
        let valid = mean_distances.iter().filter(|&&m| m >= 0.0).count();
        if valid < 2 {
            return None;
        }
        let mean = mean_distances.iter().filter(|&&m| m > 0.0).sum::<f64>() / valid as f64;
        let sq_sum: f64 = mean_distances
            .iter()
            .filter(|&&m| m > 0.0)
            .map(|m| (m - mean) * (m - mean))
            .sum();
        let sd = (sq_sum / (valid - 1) as f64).sqrt();
        Some(Cut {
            valid,
            mean,
            sd,
            threshold: mean + ratio * sd,
        })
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
/// `ray_slope[i]` the length of its ray's (x/z, y/z); `ray_spacing` the rays' smallest spacing
/// ([`min_ray_spacing`]). Builds its buffers for this one call; [`GridSearch`] keeps them from
/// call to call.
#[allow(clippy::too_many_arguments)]
pub fn remove_outliers_grid(
    points: &[Vector3<f64>],
    pixel_of: &[(u32, u32)],
    ray_slope: &[f64],
    ray_spacing: f64,
    radius: u32,
    k: usize,
    ratio: f64,
) -> SorResult {
    let params = GridParams {
        ray_spacing,
        radius,
        neighbours: k,
        ratio,
    };
    GridSearch::default()
        .run(points, pixel_of, ray_slope, &params)
        .to_result()
}

/// Shrinks the measured spacing so that rounding in the points' coordinates and distances can
/// never lift the bound above a true distance.
const SPACING_MARGIN: f64 = 1.0 - 1e-9;

/// The smallest distance in (x/z, y/z) between the rays of two pixels of `rays` within a
/// `radius` window of each other, per pixel of their separation, slightly shrunk for rounding:
/// any two such rays g pixels apart are at least g times this apart. For an ideal pinhole it is
/// 1 / max(fx, fy); lens distortion makes it smaller where the undistortion compresses the
/// rays. Measured from the table itself (once per table: a pass over every pixel and half the
/// window when the table has distortion), so the grid search's early exit stays exact for any
/// calibration.
pub fn min_ray_spacing(rays: &RayTable, radius: u32) -> f64 {
    let r = radius as usize;
    let spacing2 = match rays.separable() {
        // |Δ|² = Δx² + Δy² ≥ σx² dx² + σy² dy² ≥ min(σx, σy)² g².
        Some((columns, rows)) => axis_spacing2(columns, r).min(axis_spacing2(rows, r)),
        None => table_spacing2(
            rays.normalised(),
            rays.width() as usize,
            rays.height() as usize,
            r,
        ),
    };
    spacing2.sqrt() * SPACING_MARGIN
}

/// The smallest (Δvalue / Δindex)² over index steps 1..=r of one axis; infinite if none.
fn axis_spacing2(values: &[f64], r: usize) -> f64 {
    let mut least = f64::INFINITY;
    for step in 1..=r {
        let scale = 1.0 / (step * step) as f64;
        for pair in values.windows(step + 1) {
            let d = pair[step] - pair[0];
            least = least.min(d * d * scale);
        }
    }
    least
}

/// The smallest |Δray|² / g² over every pixel and every offset of the window (half of them:
/// the pair is the same either way round); infinite if none.
fn table_spacing2(rays: &[[f64; 2]], width: usize, height: usize, r: usize) -> f64 {
    let mut least = f64::INFINITY;
    let r = r as isize;
    for dy in 0..=r {
        for dx in -r..=r {
            if dy == 0 && dx <= 0 {
                continue;
            }
            let scale = 1.0 / (dx * dx + dy * dy) as f64;
            let x_range = (0.max(-dx) as usize)..(width as isize - dx.max(0)).max(0) as usize;
            for y in 0..height.saturating_sub(dy as usize) {
                let row = &rays[y * width..(y + 1) * width];
                let other = &rays[(y + dy as usize) * width..(y + dy as usize + 1) * width];
                for x in x_range.clone() {
                    let [ax, ay] = row[x];
                    let [bx, by] = other[x.wrapping_add_signed(dx)];
                    let d2 = (bx - ax) * (bx - ax) + (by - ay) * (by - ay);
                    least = least.min(d2 * scale);
                }
            }
        }
    }
    least
}

/// The grid search's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridParams {
    /// The rays' smallest distance in (x/z, y/z) per pixel of separation within the window
    /// ([`min_ray_spacing`]); a lower bound keeps the early exit exact.
    pub ray_spacing: f64,
    /// Half the side of the pixel window searched.
    pub radius: u32,
    /// k: neighbours per point, the point itself included.
    pub neighbours: usize,
    /// Standard deviations above the mean a point's mean distance may reach.
    pub ratio: f64,
}

/// The decision of a [`GridSearch`], borrowed from its buffers until the next run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SorView<'a> {
    /// Per input point: kept?
    pub keep: &'a [bool],
    /// Per input point: mean distance to its k nearest neighbours (−1 when it had none).
    pub mean_distances: &'a [f64],
    /// The cut-off: mean + ratio · σ of the means.
    pub threshold: f64,
}

impl SorView<'_> {
    /// An owned copy.
    pub fn to_result(&self) -> SorResult {
        SorResult {
            keep: self.keep.to_vec(),
            mean_distances: self.mean_distances.to_vec(),
            threshold: self.threshold,
        }
    }
}

/// The grid search with its buffers, reused from run to run: sized by the first cloud, grown
/// only by a bigger one, so runs on clouds of a steady size allocate nothing.
///
/// The points are written into a grid over their pixels' bounding box, padded by the radius so
/// that every window offset is one addition to the centre's cell. Window offsets are visited
/// ring by ring (equal pixel distance g), nearest first. A point q at depth z' lies at least
/// z' · |Δ| / √(1 + s²) from the ray of a point p (Δ: the difference of their rays' (x/z, y/z),
/// s: the slope of p's ray), hence from p itself; with |Δ| ≥ g · σ (σ: the table's smallest ray
/// spacing) and z' ≥ the cloud's least depth, once the k-th best distance is below that bound
/// for the next ring, no farther offset can change the answer and the rest of the window is
/// skipped. The result is exactly that of searching the whole window.
#[derive(Debug, Clone, Default)]
pub struct GridSearch {
    /// Points by padded pixel cell; infinite where there is none (so that its distance from
    /// any point is infinite, never NaN). All infinite between runs.
    cells: Cells,
    /// Per point: its cell.
    cell_of: Vec<usize>,
    /// The window's offsets as cell steps, ring by ring.
    window: Window,
    /// Per point: mean distance to its k nearest.
    means: Vec<f64>,
    /// Per point: kept.
    keep: Vec<bool>,
}

/// The grid's points as three planes of coordinates, so that neighbouring cells' coordinates
/// load side by side.
#[derive(Debug, Clone, Default)]
struct Cells {
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
}

impl Cells {
    fn len(&self) -> usize {
        self.x.len()
    }

    fn grow(&mut self, len: usize) {
        for plane in [&mut self.x, &mut self.y, &mut self.z] {
            plane.resize(len, f64::INFINITY);
        }
    }

    fn set(&mut self, cell: usize, [x, y, z]: [f64; 3]) {
        self.x[cell] = x;
        self.y[cell] = y;
        self.z[cell] = z;
    }

    /// The squared distance from `p` to the point in `cell` (infinite for an empty cell).
    #[inline(always)]
    fn distance2(&self, cell: usize, p: [f64; 3]) -> f64 {
        let (x, y, z) = (self.x[cell], self.y[cell], self.z[cell]);
        (x - p[0]) * (x - p[0]) + (y - p[1]) * (y - p[1]) + (z - p[2]) * (z - p[2])
    }
}

/// A window's offsets in a grid of one width, sorted by pixel distance.
#[derive(Debug, Clone, Default)]
struct Window {
    radius: u32,
    grid_width: usize,
    /// Cell steps, nearest first.
    steps: Vec<isize>,
    /// The rings of equal distance, in order.
    rings: Vec<Ring>,
}

/// The offsets `steps[..end]` are visited once this ring is; the next ring lies `next_g2`
/// squared pixels away (infinite after the last).
#[derive(Debug, Clone, Copy)]
struct Ring {
    end: usize,
    next_g2: f64,
}

impl Window {
    /// The squared pixel distance of the first ring beyond the block, when the window's first
    /// [`block::CELLS`] offsets are the block (a radius of 2 or more).
    fn after_block(&self) -> Option<f64> {
        self.rings
            .iter()
            .find(|ring| ring.end == block::CELLS)
            .map(|ring| ring.next_g2)
    }

    /// Rebuilds the offsets when the radius or the grid's width changed.
    fn fit(&mut self, radius: u32, grid_width: usize) {
        if self.radius == radius && self.grid_width == grid_width && !self.steps.is_empty() {
            return;
        }
        let r = i64::from(radius);
        let mut pixel_offsets: Vec<(i64, i64)> = (-r..=r)
            .flat_map(|dy| (-r..=r).map(move |dx| (dx, dy)))
            .collect();
        pixel_offsets.sort_unstable_by_key(|&(dx, dy)| (dx * dx + dy * dy, dy, dx));
        let g2 = |&(dx, dy): &(i64, i64)| dx * dx + dy * dy;
        self.steps.clear();
        self.rings.clear();
        for (at, offset) in pixel_offsets.iter().enumerate() {
            self.steps
                .push((offset.1 * grid_width as i64 + offset.0) as isize);
            let next = pixel_offsets.get(at + 1).map(g2);
            if next != Some(g2(offset)) {
                self.rings.push(Ring {
                    end: at + 1,
                    next_g2: next.map_or(f64::INFINITY, |n| n as f64),
                });
            }
        }
        self.radius = radius;
        self.grid_width = grid_width;
    }
}

impl GridSearch {
    /// Outlier removal of `points`, whose pixels are `pixel_of` and rays' slopes `ray_slope`
    /// (see [`remove_outliers_grid`]).
    pub fn run(
        &mut self,
        points: &[Vector3<f64>],
        pixel_of: &[(u32, u32)],
        ray_slope: &[f64],
        params: &GridParams,
    ) -> SorView<'_> {
        self.means.clear();
        let k = params.neighbours.min(MAX_GRID_NEIGHBOURS);
        if points.is_empty() || pixel_of.is_empty() || k == 0 {
            self.means.resize(points.len(), -1.0);
        } else {
            self.fill_grid(points, pixel_of, params.radius);
            self.search(points, ray_slope, params, k, None);
            self.clear_grid();
        }
        let threshold = decide_into(&self.means, params.ratio, &mut self.keep);
        SorView {
            keep: &self.keep,
            mean_distances: &self.means,
            threshold,
        }
    }

    /// Which points Open3D's rule keeps: the decision of [`GridSearch::run`], exactly, reached
    /// faster. Where a point's k nearest lie in the 5 × 5 block around it, its mean comes from
    /// [`block::mean`], within [`block::MEAN_RELATIVE_ERROR`] of the exact one; a mean that lies
    /// so near the threshold that the bound cannot tell which side it is on sends the whole
    /// cloud through [`GridSearch::run`], as do settings the block does not serve (k outside
    /// 15..=21, a radius under 2). The means themselves are not exposed: only the decision is
    /// exact.
    pub fn keep(
        &mut self,
        points: &[Vector3<f64>],
        pixel_of: &[(u32, u32)],
        ray_slope: &[f64],
        params: &GridParams,
    ) -> &[bool] {
        let k = params.neighbours.min(MAX_GRID_NEIGHBOURS);
        if points.is_empty() || pixel_of.is_empty() || !block::covers(k) {
            return self.run(points, pixel_of, ray_slope, params).keep;
        }
        self.fill_grid(points, pixel_of, params.radius);
        let decided = match self.window.after_block() {
            Some(next_g2) => {
                self.search(points, ray_slope, params, k, Some(next_g2));
                self.decide_bounded(params.ratio)
            }
            None => false,
        };
        self.clear_grid();
        if decided {
            return &self.keep;
        }
        self.run(points, pixel_of, ray_slope, params).keep
    }

    /// Open3D's decision from means known within [`block::MEAN_RELATIVE_ERROR`]; false (and
    /// `keep` unfinished) when one of them lies too near the threshold to tell, or when the
    /// ratio is not a positive number (the margin holds only for those; Open3D refuses others).
    fn decide_bounded(&mut self, ratio: f64) -> bool {
        self.keep.clear();
        if !ratio.is_finite() || ratio <= 0.0 {
            return false;
        }
        let Some(cut) = Cut::of(&self.means, ratio) else {
            // Whether a point had neighbours does not depend on the rounding.
            self.keep.resize(self.means.len(), false);
            return true;
        };
        let largest = self.means.iter().copied().fold(0.0, f64::max);
        let margin = block::threshold_margin(&cut, ratio, largest);
        for &m in &self.means {
            // A mean is 0 exactly when all its distances are, in any order of summing.
            if m <= 0.0 {
                self.keep.push(false);
                continue;
            }
            let error = block::MEAN_RELATIVE_ERROR * m + margin;
            if m + error < cut.threshold {
                self.keep.push(true);
            } else if m - error >= cut.threshold {
                self.keep.push(false);
            } else {
                return false;
            }
        }
        true
    }

    /// Empties the cells the last run filled.
    fn clear_grid(&mut self) {
        for &cell in &self.cell_of {
            self.cells.set(cell, [f64::INFINITY; 3]);
        }
    }

    /// Writes the points into the padded grid over their pixels' bounding box.
    fn fill_grid(&mut self, points: &[Vector3<f64>], pixel_of: &[(u32, u32)], radius: u32) {
        let (mut min_x, mut min_y, mut max_x, mut max_y) = (u32::MAX, u32::MAX, 0, 0);
        for &(x, y) in pixel_of {
            (min_x, max_x) = (min_x.min(x), max_x.max(x));
            (min_y, max_y) = (min_y.min(y), max_y.max(y));
        }
        let r = radius as usize;
        // The width only grows, so the window's offsets stay valid from run to run.
        let width = ((max_x - min_x) as usize + 1 + 2 * r).max(self.window.grid_width);
        let height = (max_y - min_y) as usize + 1 + 2 * r;
        if self.cells.len() < width * height {
            self.cells.grow(width * height);
        }
        self.window.fit(radius, width);
        self.cell_of.clear();
        for (p, &(x, y)) in points.iter().zip(pixel_of) {
            let cell = ((y - min_y) as usize + r) * width + (x - min_x) as usize + r;
            self.cells.set(cell, [p.x, p.y, p.z]);
            self.cell_of.push(cell);
        }
    }

    /// Each point's mean distance to its k nearest in the window. With `after_block` (the
    /// squared pixel distance of the ring after the block), a point whose k nearest lie in the
    /// block gets its mean from [`block::mean`] instead, within its bound.
    fn search(
        &mut self,
        points: &[Vector3<f64>],
        ray_slope: &[f64],
        params: &GridParams,
        k: usize,
        after_block: Option<f64>,
    ) {
        self.means.clear();
        let z_min = points.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
        let spacing2 = params.ray_spacing * params.ray_spacing;
        let width = self.window.grid_width;
        for ((p, &cell), &slope) in points.iter().zip(&self.cell_of).zip(ray_slope) {
            let bound2_per_g2 = exit_bound2_per_g2(z_min, spacing2, slope);
            let p = [p.x, p.y, p.z];
            let from_block = after_block.and_then(|next_g2| {
                block::mean(&self.cells, cell, width, p, k, bound2_per_g2 * next_g2)
            });
            let mean = from_block.unwrap_or_else(|| {
                nearest_mean(&self.cells, cell, p, &self.window, k, bound2_per_g2)
            });
            self.means.push(mean);
        }
    }
}

/// The least squared distance, per squared pixel of separation, of any point from a point whose
/// ray has `slope`, given the cloud's least depth and the rays' squared smallest spacing.
fn exit_bound2_per_g2(z_min: f64, spacing2: f64, slope: f64) -> f64 {
    z_min * z_min * spacing2 / (1.0 + slope * slope)
}

/// The mean distance from `p` (in `centre`) to its k nearest among the window's cells, the
/// sum of their square roots taken in ascending order; −1 when there are none.
fn nearest_mean(
    cells: &Cells,
    centre: usize,
    p: [f64; 3],
    window: &Window,
    k: usize,
    bound2_per_g2: f64,
) -> f64 {
    // The fewest lanes that hold k: each insertion costs all of them.
    match k {
        0..=16 => nearest_mean_in::<17>(cells, centre, p, window, k, bound2_per_g2),
        17..=32 => nearest_mean_in::<33>(cells, centre, p, window, k, bound2_per_g2),
        _ => nearest_mean_in::<65>(cells, centre, p, window, k, bound2_per_g2),
    }
}

/// [`nearest_mean`] with `LANES` − 1 ≥ k places for the best distances.
fn nearest_mean_in<const LANES: usize>(
    cells: &Cells,
    centre: usize,
    p: [f64; 3],
    window: &Window,
    k: usize,
    bound2_per_g2: f64,
) -> f64 {
    // best[1..=k]: the k smallest squared distances so far, ascending, infinite where none
    // yet; best[0] = −∞ so that every place has a predecessor. Every candidate enters, without
    // a branch: each place takes the larger of its predecessor and the smaller of itself and
    // the candidate, which shifts up everything above the candidate. A candidate no smaller
    // than the k-th (an empty cell's is infinite) leaves the places up to k as they were, and
    // the places above k are never read. A data-dependent shifting loop, or a test whether to
    // insert at all, mispredicts on almost every point; without the test the k best stay in
    // registers.
    let mut best = [f64::INFINITY; LANES];
    best[0] = f64::NEG_INFINITY;
    let mut start = 0;
    for ring in &window.rings {
        for &step in &window.steps[start..ring.end] {
            let d2 = cells.distance2(centre.wrapping_add_signed(step), p);
            let before = best;
            for place in 1..LANES {
                let low = if before[place] < d2 {
                    before[place]
                } else {
                    d2
                };
                best[place] = if before[place - 1] > low {
                    before[place - 1]
                } else {
                    low
                };
            }
        }
        start = ring.end;
        if best[k] <= bound2_per_g2 * ring.next_g2 {
            break;
        }
    }
    let found = best[1..=k].iter().take_while(|d| d.is_finite()).count();
    if found == 0 {
        return -1.0;
    }
    best[1..=found].iter().map(|d| d.sqrt()).sum::<f64>() / found as f64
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

#[cfg(test)]
mod grid_tests {
    //! The grid search against a plain search of the whole window: the same means, bit for
    //! bit, on clouds where an early exit taken too soon would show.

    use super::*;
    use proptest::prelude::*;

    /// Points, their pixels (x, y) and their rays' slopes.
    type Cloud = (Vec<Vector3<f64>>, Vec<(u32, u32)>, Vec<f64>);

    /// An organised cloud: per pixel of a w × h image an optional depth.
    struct Scene {
        width: u32,
        height: u32,
        focal_px: f64,
        depth: Vec<Option<f64>>,
    }

    impl Scene {
        /// The search's settings for this scene's pinhole rays.
        fn params(&self, radius: u32, k: usize, ratio: f64) -> GridParams {
            GridParams {
                ray_spacing: SPACING_MARGIN / self.focal_px,
                radius,
                neighbours: k,
                ratio,
            }
        }

        fn ray(&self, x: u32, y: u32) -> (f64, f64) {
            let cx = f64::from(self.width) / 2.0 - 0.5;
            let cy = f64::from(self.height) / 2.0 - 0.5;
            (
                (f64::from(x) - cx) / self.focal_px,
                (f64::from(y) - cy) / self.focal_px,
            )
        }

        /// Points, their pixels and their rays' slopes.
        fn cloud(&self) -> Cloud {
            let mut out = (Vec::new(), Vec::new(), Vec::new());
            for y in 0..self.height {
                for x in 0..self.width {
                    if let Some(z) = self.depth[(y * self.width + x) as usize] {
                        let (rx, ry) = self.ray(x, y);
                        out.0.push(Vector3::new(rx * z, ry * z, z));
                        out.1.push((x, y));
                        out.2.push(rx.hypot(ry));
                    }
                }
            }
            out
        }
    }

    /// Every point's mean over the whole window, found by sorting all candidates.
    fn whole_window_means(
        points: &[Vector3<f64>],
        pixels: &[(u32, u32)],
        radius: u32,
        k: usize,
    ) -> Vec<f64> {
        let at: std::collections::HashMap<(i64, i64), usize> = pixels
            .iter()
            .enumerate()
            .map(|(i, &(x, y))| ((i64::from(x), i64::from(y)), i))
            .collect();
        let r = i64::from(radius);
        points
            .iter()
            .zip(pixels)
            .map(|(p, &(x, y))| {
                let mut d2: Vec<f64> = (-r..=r)
                    .flat_map(|dy| (-r..=r).map(move |dx| (dx, dy)))
                    .filter_map(|(dx, dy)| at.get(&(i64::from(x) + dx, i64::from(y) + dy)))
                    .map(|&j| {
                        let q = points[j];
                        (q.x - p.x) * (q.x - p.x)
                            + (q.y - p.y) * (q.y - p.y)
                            + (q.z - p.z) * (q.z - p.z)
                    })
                    .collect();
                d2.sort_by(f64::total_cmp);
                d2.truncate(k);
                d2.iter().map(|d| d.sqrt()).sum::<f64>() / d2.len() as f64
            })
            .collect()
    }

    /// A plane tilted about the image's vertical (steep, but in front of the camera: the ray
    /// slope stays below 0.25 and the tilt below 68°) with depth quantised to steps (ties), speckle, holes and a raised block
    /// (edges), noise from a seeded xorshift.
    fn rough_scene(width: u32, height: u32, tilt_deg: f64, speckle: f64, seed: u64) -> Scene {
        let mut state = seed | 1;
        let mut uniform = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let focal_px = 2.0 * f64::from(width);
        let slope = tilt_deg.to_radians().tan();
        let scene = Scene {
            width,
            height,
            focal_px,
            depth: Vec::new(),
        };
        let depth = (0..width * height)
            .map(|i| {
                let (x, y) = (f64::from(i % width), f64::from(i / width));
                if uniform() < 0.05 {
                    return None;
                }
                let block = (x - 0.5 * f64::from(width)).abs() < 0.2 * f64::from(width)
                    && (y - 0.5 * f64::from(height)).abs() < 0.2 * f64::from(height);
                // The plane z = 700 + tan(tilt) · X along the ray through the pixel.
                let (ray_x, _) = scene.ray(x as u32, y as u32);
                let mut z = 700.0 / (1.0 - slope * ray_x) - if block { 26.0 } else { 0.0 };
                if uniform() < speckle {
                    z += 40.0 * (uniform() - 0.5);
                }
                z += 0.5 * (uniform() - 0.5);
                Some((z / 1.3).round() * 1.3)
            })
            .collect();
        Scene { depth, ..scene }
    }

    fn assert_same_means(search: &mut GridSearch, scene: &Scene, radius: u32, k: usize) {
        let (points, pixels, slopes) = scene.cloud();
        let params = scene.params(radius, k, 1.5);
        let expected = whole_window_means(&points, &pixels, radius, k);
        let got = search.run(&points, &pixels, &slopes, &params);
        for (i, (a, b)) in got.mean_distances.iter().zip(&expected).enumerate() {
            assert_eq!(a.to_bits(), b.to_bits(), "point {i}: {a} vs {b}");
        }
        assert_eq!(got.mean_distances.len(), expected.len());
    }

    #[test]
    fn same_means_as_the_whole_window_on_rough_steep_scenes() {
        // One search reused over scenes of growing and shrinking size, as frame to frame.
        let mut search = GridSearch::default();
        for (width, height, tilt, speckle, k) in [
            (64, 48, 0.0, 0.0, 15),
            (96, 80, 35.0, 0.02, 15),
            (40, 30, 68.0, 0.1, 15),
            (120, 90, 55.0, 0.3, 9),
            (64, 48, 66.0, 0.05, 30),
        ] {
            let scene = rough_scene(width, height, tilt, speckle, u64::from(width) * 7 + 3);
            assert_same_means(&mut search, &scene, SOR_RADIUS_FOR_TESTS, k);
        }
    }

    #[test]
    fn the_grid_agrees_with_the_kdtree_on_a_rough_scene() {
        let scene = rough_scene(96, 80, 35.0, 0.02, 11);
        let (points, pixels, slopes) = scene.cloud();
        let params = scene.params(SOR_RADIUS_FOR_TESTS, 15, 1.5);
        let grid = GridSearch::default()
            .run(&points, &pixels, &slopes, &params)
            .to_result();
        let tree = remove_outliers_kdtree(&points, 15, 1.5);
        let differ = grid
            .keep
            .iter()
            .zip(&tree.keep)
            .filter(|(a, b)| a != b)
            .count();
        assert!(grid.kept() + 50 < points.len(), "the speckle is removed");
        assert!(
            differ * 100 < points.len(),
            "{differ} of {} differ",
            points.len()
        );
    }

    /// A tilted, noisy plane seen through a wide lens with strong radial distortion (k1 > 0
    /// pincushion: undistortion crowds the edge rays together, k1 < 0 barrel: spreads them),
    /// on the rays of a real [`RayTable`]; the table comes along.
    fn distorted_cloud(k1: f64, tilt_deg: f64, seed: u64) -> (Cloud, RayTable) {
        let intrinsics = crate::frame::Intrinsics {
            width: 64,
            height: 48,
            fx: 40.0,
            fy: 36.0,
            cx: 31.5,
            cy: 23.5,
            distortion: Some([k1, 0.0, 0.0, 0.0, 0.0]),
        };
        let rays = RayTable::new(&intrinsics);
        let mut state = seed | 1;
        let mut uniform = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let slope = tilt_deg.to_radians().tan();
        let mut cloud = (Vec::new(), Vec::new(), Vec::new());
        for (i, &[rx, ry]) in rays.normalised().iter().enumerate() {
            if uniform() < 0.05 {
                continue;
            }
            let z = 700.0 / (1.0 - slope * rx) + 0.5 * (uniform() - 0.5);
            let z = (z / 1.3).round() * 1.3;
            cloud.0.push(Vector3::new(rx * z, ry * z, z));
            cloud.1.push(((i % 64) as u32, (i / 64) as u32));
            cloud.2.push(rx.hypot(ry));
        }
        (cloud, rays)
    }

    /// How many points' means differ from the whole window's with this ray spacing.
    fn means_differing(cloud: &Cloud, ray_spacing: f64, k: usize) -> usize {
        let (points, pixels, slopes) = cloud;
        let params = GridParams {
            ray_spacing,
            radius: SOR_RADIUS_FOR_TESTS,
            neighbours: k,
            ratio: 1.5,
        };
        let expected = whole_window_means(points, pixels, SOR_RADIUS_FOR_TESTS, k);
        let mut search = GridSearch::default();
        let got = search.run(points, pixels, slopes, &params);
        assert_eq!(got.mean_distances.len(), expected.len());
        got.mean_distances
            .iter()
            .zip(&expected)
            .filter(|(a, b)| a.to_bits() != b.to_bits())
            .count()
    }

    #[test]
    fn the_measured_ray_spacing_keeps_the_bound_under_strong_distortion() {
        let mut old_bound_failed = false;
        for (k1, tilt, k) in [
            (0.6, 0.0, 15),
            (0.6, 50.0, 9),
            (-0.1, 30.0, 15),
            (0.9, 35.0, 20),
        ] {
            let (cloud, rays) = distorted_cloud(k1, tilt, 17);
            let spacing = min_ray_spacing(&rays, SOR_RADIUS_FOR_TESTS);
            assert!(spacing > 0.0 && spacing.is_finite());
            if k1 > 0.0 {
                assert!(
                    spacing < 0.9 / 40.0,
                    "pincushion crowds the rays: {spacing}"
                );
            }
            assert_eq!(
                means_differing(&cloud, spacing, k),
                0,
                "k1 {k1}, tilt {tilt}"
            );
            old_bound_failed |= means_differing(&cloud, SPACING_MARGIN / 40.0, k) > 0;
        }
        assert!(old_bound_failed, "the 1/f bound skips true neighbours here");
    }

    #[test]
    fn an_ideal_pinhole_spacing_is_one_over_the_larger_focal_length() {
        let intrinsics = crate::frame::Intrinsics {
            distortion: None,
            ..crate::frame::Intrinsics::from_horizontal_fov(64, 48, 70.0)
        };
        let intrinsics = crate::frame::Intrinsics {
            fy: intrinsics.fx * 1.1,
            ..intrinsics
        };
        let spacing = min_ray_spacing(&RayTable::new(&intrinsics), 4);
        let expected = 1.0 / intrinsics.fy;
        assert!(
            (spacing - expected).abs() < 1e-8 * expected,
            "{spacing} vs {expected}"
        );
        assert!(spacing <= expected);
    }

    /// The pipeline's window radius.
    const SOR_RADIUS_FOR_TESTS: u32 = 4;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        #[test]
        fn same_means_as_the_whole_window(
            width in 4u32..28,
            height in 4u32..24,
            tilt in 0.0f64..68.0,
            speckle in 0.0f64..0.4,
            seed in any::<u64>(),
            radius in 1u32..=4,
            k in 2usize..=20,
        ) {
            let scene = rough_scene(width, height, tilt, speckle, seed);
            assert_same_means(&mut GridSearch::default(), &scene, radius, k);
        }

        #[test]
        fn the_bounded_decision_is_the_exact_one(
            width in 6u32..40,
            height in 6u32..32,
            tilt in 0.0f64..68.0,
            speckle in 0.0f64..0.4,
            seed in any::<u64>(),
            radius in 1u32..=4,
            k in 2usize..=24,
            ratio in 0.5f64..3.0,
        ) {
            let scene = rough_scene(width, height, tilt, speckle, seed);
            let (points, pixels, slopes) = scene.cloud();
            let params = scene.params(radius, k, ratio);
            let exact = GridSearch::default().run(&points, &pixels, &slopes, &params).to_result();
            // One search for both calls, as frame to frame: the two share its buffers.
            let mut search = GridSearch::default();
            let first = search.keep(&points, &pixels, &slopes, &params).to_vec();
            prop_assert_eq!(&first, &exact.keep);
            let again = search.keep(&points, &pixels, &slopes, &params).to_vec();
            prop_assert_eq!(&again, &exact.keep);
        }
    }

    /// Every point's mean from the block against the exact search's, and how many points the
    /// block served.
    fn block_errors(scene: &Scene, k: usize) -> (f64, usize, usize) {
        let (points, pixels, slopes) = scene.cloud();
        let params = scene.params(SOR_RADIUS_FOR_TESTS, k, 1.5);
        let exact = whole_window_means(&points, &pixels, SOR_RADIUS_FOR_TESTS, k);
        let mut search = GridSearch::default();
        search.fill_grid(&points, &pixels, params.radius);
        let next_g2 = search
            .window
            .after_block()
            .expect("radius 4 holds the block");
        let z_min = points.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
        let spacing2 = params.ray_spacing * params.ray_spacing;
        let (mut worst, mut served) = (0.0f64, 0);
        for (((p, &cell), &slope), &expected) in
            points.iter().zip(&search.cell_of).zip(&slopes).zip(&exact)
        {
            let bound2_per_g2 = exit_bound2_per_g2(z_min, spacing2, slope);
            let width = search.window.grid_width;
            let p = [p.x, p.y, p.z];
            if let Some(mean) =
                block::mean(&search.cells, cell, width, p, k, bound2_per_g2 * next_g2)
            {
                served += 1;
                worst = worst.max((mean - expected).abs() / expected);
            }
        }
        (worst, served, points.len())
    }

    #[test]
    fn block_means_lie_within_their_bound() {
        // Steeper surfaces stretch the distances past the next ring's bound, and the window
        // beyond the block is searched: so only gentle tilts, where the block serves most points.
        // k = 21 needs all 21 cells filled, which the scenes' holes make rarer.
        for (k, tilt, speckle, least_share) in [
            (15, 0.0, 0.0, 0.5),
            (15, 10.0, 0.05, 0.5),
            (16, 15.0, 0.0, 0.5),
            (17, 5.0, 0.02, 0.5),
            (18, 20.0, 0.02, 0.5),
            (19, 0.0, 0.0, 0.5),
            (20, 5.0, 0.0, 0.5),
            (21, 5.0, 0.0, 0.2),
        ] {
            let scene = rough_scene(80, 60, tilt, speckle, 5 + k as u64);
            let (worst, served, all) = block_errors(&scene, k);
            assert!(
                served as f64 > least_share * all as f64,
                "k {k}, tilt {tilt}: the block served {served} of {all}"
            );
            assert!(
                worst <= block::MEAN_RELATIVE_ERROR,
                "k {k}, tilt {tilt}: relative error {worst:e}"
            );
        }
    }

    #[test]
    fn a_mean_on_the_threshold_is_left_to_the_exact_search() {
        // Three means of 1 and one of 2 with ratio 1.5: mean 1.25, sd 0.5, threshold exactly 2,
        // all representable. The 2 is not below it, but no bound can tell.
        let mut search = GridSearch {
            means: vec![1.0, 1.0, 1.0, 2.0],
            ..GridSearch::default()
        };
        assert!(!search.decide_bounded(1.5));
        assert_eq!(decide(search.means.clone(), 1.5).threshold, 2.0);
        // Any three equal means and a fourth put the fourth on the threshold with ratio 1.5;
        // with a fifth, none is near it.
        search.means.push(1.5);
        assert!(search.decide_bounded(1.5));
        assert_eq!(search.keep, decide(search.means.clone(), 1.5).keep);
        // A negative ratio: 0.5 lies exactly on the threshold of [1, 1, 1, 0.5] at −1.5.
        search.means = vec![1.0, 1.0, 1.0, 0.5];
        assert_eq!(decide(search.means.clone(), -1.5).threshold, 0.5);
        assert!(!search.decide_bounded(-1.5));
        assert!(!search.decide_bounded(f64::NAN));
    }

    #[test]
    fn one_search_decides_clouds_of_changing_size_as_the_exact_search() {
        let mut search = GridSearch::default();
        for (width, height, tilt, speckle, k, radius) in [
            (64, 48, 0.0, 0.0, 15, 4),
            (96, 80, 15.0, 0.02, 16, 4),
            (40, 30, 5.0, 0.1, 21, 2),
            (120, 90, 25.0, 0.3, 17, 3),
            (64, 48, 10.0, 0.05, 19, 4),
        ] {
            let scene = rough_scene(width, height, tilt, speckle, u64::from(width) * 5 + 1);
            let (points, pixels, slopes) = scene.cloud();
            let params = scene.params(radius, k, 1.5);
            let exact = GridSearch::default()
                .run(&points, &pixels, &slopes, &params)
                .to_result();
            let got = search.keep(&points, &pixels, &slopes, &params);
            assert_eq!(got, exact.keep.as_slice(), "{width}x{height}, k {k}");
        }
    }
}
