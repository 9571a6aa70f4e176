//! The ends and sides of a region cut by the image's border, in one frame: along image lines
//! that run with the belt (for the ends) or across it (for the sides), where the height falls
//! through half the piece's thickness, interpolated between pixels and met with the plane of
//! the top (or of half height, where the camera sees the wall below the edge); each end a
//! straight line in belt coordinates, the sides two. A region whose end runs off the image has
//! no line for that end.

use nalgebra::Vector2;

use crate::measure::deproject::RayTable;
use crate::measure::edges::{BeltFrame, HeightMap};

use super::CentredSums;

/// An end of a piece in belt coordinates: along = `at_mm` + `slope` · across.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EndLine {
    /// Where the end crosses the belt's centre line (across = 0), mm along.
    pub at_mm: f64,
    /// d along / d across: −tan of the piece's turn from the running direction.
    pub slope: f64,
    /// Image lines it rests on.
    pub points: usize,
}

/// The two long sides of a piece in one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SideLines {
    /// Distance between them, mm.
    pub width_mm: f64,
    /// d across / d along of the sides (their mean): tan of the piece's turn.
    pub slope: f64,
    /// Image lines they rest on (both sides).
    pub points: usize,
}

/// What a cut region shows of its piece in one frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RegionEnds {
    /// The leading end (furthest along the running direction), when it is in view.
    pub lead: Option<EndLine>,
    /// The trailing end, when it is in view.
    pub trail: Option<EndLine>,
    /// The long sides, when both are in view.
    pub sides: Option<SideLines>,
    /// The top's height above the belt, mm (a trimmed mean of the region's heights).
    pub thickness_mm: Option<f64>,
}

/// Central share of the lines crossing an end (or a side) that are searched: the lines near
/// the corners meet the other side, not this one.
const LINE_SHARE: f64 = 0.6;
/// How far, pixels, the search may go from the region's outermost pixel for the top's last
/// pixel (inwards) and for the first low one (outwards, past holes and the projector's shadow).
const REACH_PX: i64 = 8;
/// Fewest lines an end or a side must have a crossing on.
const MIN_LINES: usize = 5;
/// Share of the searched lines that must cross an end for it to count as in view.
const MIN_CROSSED: f64 = 0.5;
/// Every n-th pixel's height goes into the thickness.
const HEIGHT_STRIDE: usize = 5;
/// Step between the lines searched across the sides.
const SIDE_STRIDE: usize = 2;

/// The ends, sides and thickness of the region of `pixels` (row-major indices; bounding box
/// `bbox` = min x, min y, max x, max y) whose centre is `centre` in belt coordinates.
pub(in crate::measure) fn find_ends(
    pixels: &[usize],
    bbox: [u32; 4],
    centre: Vector2<f64>,
    heights: &HeightMap<'_>,
    rays: &RayTable,
    frame: &BeltFrame,
) -> RegionEnds {
    let w = heights.width() as usize;
    let Some(thickness) = thickness(pixels, w, heights) else {
        return RegionEnds::default();
    };
    // Which image axis runs with the belt here, and which way.
    let image = |q: Vector2<f64>| rays.project(&frame.to_3d(&q, thickness));
    let (Some(p0), Some(p1)) = (image(centre), image(centre + Vector2::new(20.0, 0.0))) else {
        return RegionEnds::default();
    };
    let (du, dv) = (p1.0 - p0.0, p1.1 - p0.1);
    let rows_run_along = du.abs() >= dv.abs();
    let ahead = if rows_run_along { du } else { dv }.signum() as i64;
    let scan = Scan {
        heights,
        rays,
        frame,
        thickness,
    };
    // Lines along the belt (for the ends) and across it (for the sides).
    let along_lines = Extremes::of(pixels, w, bbox, rows_run_along);
    let across_lines = Extremes::of(pixels, w, bbox, !rows_run_along);
    let end = |outward: i64| {
        let points = scan.crossings(&along_lines, rows_run_along, outward, 1);
        let searched = along_lines.searched(1);
        (points.len() >= MIN_LINES && points.len() as f64 >= MIN_CROSSED * searched as f64)
            .then(|| {
                let points = scan.on_wall_or_top(points, |p| p.x * outward as f64 * ahead as f64);
                fit_line(points.iter().map(|p| (p.y, p.x)))
            })
            .flatten()
            .map(|(at_mm, slope, n)| EndLine {
                at_mm,
                slope,
                points: n,
            })
    };
    let side = |outward: i64| {
        let points = scan.crossings(&across_lines, !rows_run_along, outward, SIDE_STRIDE);
        (points.len() >= MIN_LINES).then_some(points)
    };
    let sides = match (side(-1), side(1)) {
        (Some(a), Some(b)) => {
            let (ma, mb) = (
                median_of(a.iter().map(|p| p.top.y)),
                median_of(b.iter().map(|p| p.top.y)),
            );
            let a = scan.on_wall_or_top(a, |p| p.y * (ma - mb).signum());
            let b = scan.on_wall_or_top(b, |p| p.y * (mb - ma).signum());
            side_lines(&a, &b)
        }
        _ => None,
    };
    RegionEnds {
        lead: end(ahead),
        trail: end(-ahead),
        sides,
        thickness_mm: Some(thickness),
    }
}

/// A trimmed mean of the region's heights (those within a quarter of their median), mm.
fn thickness(pixels: &[usize], w: usize, heights: &HeightMap<'_>) -> Option<f64> {
    let mut hs: Vec<f64> = pixels
        .iter()
        .step_by(HEIGHT_STRIDE)
        .map(|&i| heights.height_at(i % w, i / w))
        .filter(|h| h.is_finite())
        .collect();
    if hs.len() < 16 {
        return None;
    }
    hs.sort_by(f64::total_cmp);
    let median = hs[hs.len() / 2];
    let kept: Vec<f64> = hs
        .into_iter()
        .filter(|h| (h - median).abs() <= 0.25 * median.abs())
        .collect();
    (!kept.is_empty() && median > 0.0).then(|| kept.iter().sum::<f64>() / kept.len() as f64)
}

/// The region's first and last pixel on each image line (rows, or columns).
struct Extremes {
    /// The first line's number.
    first: i64,
    /// Per line: the lowest and highest position of a region pixel on it.
    spans: Vec<Option<(i64, i64)>>,
}

impl Extremes {
    fn of(pixels: &[usize], w: usize, bbox: [u32; 4], rows: bool) -> Self {
        let (first, last) = if rows {
            (bbox[1], bbox[3])
        } else {
            (bbox[0], bbox[2])
        };
        let mut spans = vec![None; (last - first + 1) as usize];
        for &i in pixels {
            let (x, y) = ((i % w) as i64, (i / w) as i64);
            let (line, at) = if rows { (y, x) } else { (x, y) };
            let slot = &mut spans[(line - i64::from(first)) as usize];
            *slot = Some(slot.map_or((at, at), |(lo, hi): (i64, i64)| (lo.min(at), hi.max(at))));
        }
        Self {
            first: i64::from(first),
            spans,
        }
    }

    /// The central lines searched, every `stride`-th.
    fn central(&self, stride: usize) -> impl Iterator<Item = (i64, (i64, i64))> + '_ {
        let n = self.spans.len();
        let skip = ((1.0 - LINE_SHARE) / 2.0 * n as f64).round() as usize;
        self.spans
            .iter()
            .enumerate()
            .skip(skip)
            .take(n.saturating_sub(2 * skip))
            .step_by(stride.max(1))
            .filter_map(|(k, s)| s.map(|s| (self.first + k as i64, s)))
    }

    fn searched(&self, stride: usize) -> usize {
        self.central(stride).count()
    }
}

/// What every line's search shares.
struct Scan<'a> {
    heights: &'a HeightMap<'a>,
    rays: &'a RayTable,
    frame: &'a BeltFrame,
    thickness: f64,
}

/// A crossing found: the image point and the belt point at the top's height and at half.
#[derive(Debug, Clone, Copy)]
struct Crossing {
    top: Vector2<f64>,
    half: Vector2<f64>,
}

impl Scan<'_> {
    /// The height at position `at` of image line `line`; `None` outside the image, NaN
    /// without depth.
    fn at(&self, rows: bool, line: i64, at: i64) -> Option<f64> {
        let (x, y) = if rows { (at, line) } else { (line, at) };
        let (w, h) = (
            i64::from(self.heights.width()),
            i64::from(self.heights.height()),
        );
        (x >= 0 && y >= 0 && x < w && y < h).then(|| self.heights.height_at(x as usize, y as usize))
    }

    /// Where each searched line leaves the top `outward` (±1 along the line) past the region's
    /// outermost pixel on it, in belt coordinates at both heights.
    fn crossings(
        &self,
        lines: &Extremes,
        rows: bool,
        outward: i64,
        stride: usize,
    ) -> Vec<Crossing> {
        let half = self.thickness / 2.0;
        lines
            .central(stride)
            .filter_map(|(line, (lo, hi))| {
                let from = if outward > 0 { hi } else { lo };
                let s = self.crossing(rows, line, from, outward, half)?;
                let (u, v) = if rows {
                    (s, line as f64)
                } else {
                    (line as f64, s)
                };
                let ray = self.rays.ray_at(u, v);
                let on = |height: f64| {
                    self.frame
                        .plane
                        .shifted(height)
                        .intersect_ray(&ray)
                        .map(|p| self.frame.to_2d(&p))
                };
                Some(Crossing {
                    top: on(self.thickness)?,
                    half: on(half)?,
                })
            })
            .collect()
    }

    /// The sub-pixel position along `line` where the height falls through `half` going
    /// `outward` from near `from`; `None` when the line runs off the image or into a hole
    /// before it does (the end is cut there).
    fn crossing(&self, rows: bool, line: i64, from: i64, outward: i64, half: f64) -> Option<f64> {
        let top = (0..REACH_PX).find_map(|k| {
            let s = from - outward * k;
            self.at(rows, line, s)
                .filter(|h| *h >= half)
                .map(|h| (s, h))
        });
        let (s_top, h_top) = top?;
        let mut gap = 0;
        for k in 1..=REACH_PX {
            let s = s_top + outward * k;
            let h = self.at(rows, line, s)?;
            if h.is_nan() {
                gap += 1;
                continue;
            }
            if h >= half {
                return None;
            }
            // Between a top pixel and a low one the height is interpolated; across missing
            // pixels (a shadow, an edge hole) the top ends at its last pixel's outer border.
            let share = if gap == 0 {
                (h_top - half) / (h_top - h)
            } else {
                0.5
            };
            return Some(s_top as f64 + outward as f64 * share);
        }
        None
    }

    /// Each crossing at half height where the camera sees the wall below the edge (it lies
    /// beyond the edge, `outward_of` < 0 of the edge's median point), else at the top's height.
    fn on_wall_or_top(
        &self,
        crossings: Vec<Crossing>,
        outward_of: impl Fn(&Vector2<f64>) -> f64,
    ) -> Vec<Vector2<f64>> {
        let along = median_of(crossings.iter().map(|c| outward_of(&c.top)));
        let wall_seen = along < 0.0;
        crossings
            .into_iter()
            .map(|c| if wall_seen { c.half } else { c.top })
            .collect()
    }
}

/// The straight line y = a + b·x through `(x, y)` points by least squares, once more without
/// those off it by more than three robust deviations (at least 0.5 mm); (a, b, points).
fn fit_line(points: impl Iterator<Item = (f64, f64)>) -> Option<(f64, f64, usize)> {
    let points: Vec<(f64, f64)> = points.collect();
    let (a, b) = least_squares(&points)?;
    let residuals: Vec<f64> = points.iter().map(|(x, y)| (y - a - b * x).abs()).collect();
    let spread = (3.0 * 1.4826 * median_of(residuals.iter().copied())).max(0.5);
    let kept: Vec<(f64, f64)> = points
        .iter()
        .zip(&residuals)
        .filter(|(_, r)| **r <= spread)
        .map(|(p, _)| *p)
        .collect();
    let (a, b) = least_squares(&kept)?;
    (kept.len() >= MIN_LINES).then_some((a, b, kept.len()))
}

fn least_squares(points: &[(f64, f64)]) -> Option<(f64, f64)> {
    let CentredSums { mx, my, sxx, sxy } = CentredSums::of(points)?;
    let b = if sxx > 1e-9 { sxy / sxx } else { 0.0 };
    Some((my - b * mx, b))
}

/// The width between the sides through points `a` and `b` (along, across): each side's line
/// across = c + d·along, their distance at the points' mean along over their mean slope.
fn side_lines(a: &[Vector2<f64>], b: &[Vector2<f64>]) -> Option<SideLines> {
    let (ca, da, na) = fit_line(a.iter().map(|p| (p.x, p.y)))?;
    let (cb, db, nb) = fit_line(b.iter().map(|p| (p.x, p.y)))?;
    let m = a.iter().chain(b).map(|p| p.x).sum::<f64>() / (a.len() + b.len()) as f64;
    let slope = 0.5 * (da + db);
    let width_mm = ((ca + da * m) - (cb + db * m)).abs() / slope.hypot(1.0);
    Some(SideLines {
        width_mm,
        slope,
        points: na + nb,
    })
}

fn median_of(values: impl Iterator<Item = f64>) -> f64 {
    let mut v: Vec<f64> = values.collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_is_fitted_through_its_points_and_a_stray_one_is_dropped() {
        let mut points: Vec<(f64, f64)> = (0..20)
            .map(|k| (f64::from(k), 3.0 + 0.05 * f64::from(k)))
            .collect();
        points[7].1 += 9.0;
        let (a, b, n) = fit_line(points.into_iter()).expect("fitted");
        assert!((a - 3.0).abs() < 1e-9 && (b - 0.05).abs() < 1e-9, "{a} {b}");
        assert_eq!(n, 19);
    }

    #[test]
    fn parallel_sides_are_their_distance_apart() {
        // Sides 200 mm apart turned by atan(0.1): across = ±100·√1.01 + 0.1·along.
        let offset = 100.0 * 0.1f64.hypot(1.0);
        let side = |c: f64| -> Vec<Vector2<f64>> {
            (0..30)
                .map(|k| {
                    let along = -300.0 + 20.0 * f64::from(k);
                    Vector2::new(along, c + 0.1 * along)
                })
                .collect()
        };
        let lines = side_lines(&side(offset), &side(-offset)).expect("sides");
        assert!((lines.width_mm - 200.0).abs() < 1e-9, "{lines:?}");
        assert!((lines.slope - 0.1).abs() < 1e-12);
    }
}
