//! Sub-pixel edges of the piece's top face, the fix for the footprint bias of fitting a
//! rectangle to the piece's pixels.
//!
//! Each side of a coarse rectangle is crossed by many image scanlines (rows for sides that run
//! up the image, columns for sides that run across it). Along each, the edge is where the height
//! above the belt falls through half the thickness, interpolated between the two samples that
//! straddle it. That image position is turned into a belt-plane position with the geometry of
//! the side: where the side wall faces away from the camera the crossing marks the top corner
//! (intersect with the top plane); where the camera sees the wall the crossing lies on the wall
//! at half height (intersect there). Where two or more samples are missing next to the top (the
//! projector's shadow), interpolating across the gap would push the edge out, so the top corner
//! is put half a pixel beyond the outermost top sample instead. A rectangle with one common
//! orientation is then fitted to the four sides' points, with outliers rejected.

use nalgebra::{Vector2, Vector3};

use super::deproject::RayTable;
use super::plane::Plane;
use super::rect::Rect;

/// The belt plane's 2D frame, in which rectangles live.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeltFrame {
    /// The belt plane, normal towards the camera.
    pub plane: Plane,
    /// The foot of the perpendicular from the camera: the 2D origin.
    pub origin: Vector3<f64>,
    /// First axis: the belt's running direction.
    pub e1: Vector3<f64>,
    /// Second axis: normal × e1.
    pub e2: Vector3<f64>,
}

impl BeltFrame {
    /// The frame of `plane` with its first axis along `running` projected onto the plane.
    pub fn new(plane: Plane, running: &Vector3<f64>) -> Option<Self> {
        let origin = -plane.offset * plane.normal;
        let e1 = running - plane.normal * plane.normal.dot(running);
        let norm = e1.norm();
        if norm < 1e-9 {
            return None;
        }
        let e1 = e1 / norm;
        let e2 = plane.normal.cross(&e1);
        Some(Self {
            plane,
            origin,
            e1,
            e2,
        })
    }

    /// 2D belt coordinates of a point's foot on the belt.
    pub fn to_2d(&self, p: &Vector3<f64>) -> Vector2<f64> {
        let d = p - self.origin;
        Vector2::new(d.dot(&self.e1), d.dot(&self.e2))
    }

    /// The 3D point at 2D belt coordinates and `height` above the belt.
    pub fn to_3d(&self, q: &Vector2<f64>, height: f64) -> Vector3<f64> {
        self.origin + self.e1 * q.x + self.e2 * q.y + self.plane.normal * height
    }
}

/// How edges are searched.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeParams {
    /// Samples inward from the coarse edge, pixels.
    pub inward_px: i64,
    /// Samples outward from the coarse edge, pixels (covers visible side walls).
    pub outward_px: i64,
    /// Share of each side left out at both ends, away from the corners.
    pub corner_margin: f64,
    /// Fewest crossings a side needs to count as found.
    pub min_samples: usize,
}

impl Default for EdgeParams {
    fn default() -> Self {
        Self {
            inward_px: 6,
            outward_px: 14,
            corner_margin: 0.12,
            min_samples: 6,
        }
    }
}

/// The rectangle fitted to the edges.
#[derive(Debug, Clone, PartialEq)]
pub struct EdgeFit {
    /// The rectangle: `axis` along the length, `extent` = [length, width].
    pub rect: Rect,
    /// Per side (front, left, back, right): whether enough crossings were found.
    pub found: [bool; 4],
    /// Per side: crossings used after outlier rejection.
    pub samples: [usize; 4],
    /// RMS distance of the used crossings from their fitted side, mm.
    pub rms_mm: f64,
    /// The crossings used, in belt coordinates, per side (for reports and dumps).
    pub points: [Vec<Vector2<f64>>; 4],
}

/// Height above the belt per pixel (NaN where there is no data or outside the ROI).
pub struct HeightMap<'a> {
    /// Row-major heights, mm.
    pub heights: &'a [f64],
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
}

impl HeightMap<'_> {
    fn at(&self, x: i64, y: i64) -> Option<f64> {
        if x < 0 || y < 0 || x >= i64::from(self.width) || y >= i64::from(self.height) {
            return None;
        }
        let h = self.heights[(y * i64::from(self.width) + x) as usize];
        h.is_finite().then_some(h)
    }
}

/// Where one scanline crosses the edge: the samples on either side of the half-height
/// crossing and the interpolated position between them.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Crossing {
    /// Half-height position interpolated between `last_top` and `first_low`, pixels.
    at: f64,
    /// Height of the plane the interpolated position is to be intersected with, mm.
    height: f64,
    /// Position of the outermost sample at or above half height.
    last_top: f64,
    /// Position of the first sample below half height beyond it.
    first_low: f64,
    /// Missing samples between the two.
    gap: usize,
    /// +1 or −1: the outward direction along the scan axis.
    step: f64,
}

fn crossing(
    samples: &[(f64, Option<f64>)],
    thickness: f64,
    wall_visible: bool,
) -> Option<Crossing> {
    let half = thickness / 2.0;
    let first_valid = samples.iter().position(|s| s.1.is_some())?;
    // The scan starts inside the top face.
    if samples[first_valid].1? < 0.75 * thickness {
        return None;
    }
    let mut last_top = first_valid;
    for (i, &(_, h)) in samples.iter().enumerate().skip(first_valid + 1) {
        let Some(h) = h else { continue };
        if h >= half {
            last_top = i;
            continue;
        }
        // First sample below half height after the top: the belt or the lower wall.
        let (s_a, h_a) = (samples[last_top].0, samples[last_top].1?);
        let after_is_low = samples[i + 1..]
            .iter()
            .find_map(|s| s.1)
            .is_none_or(|next| next < half);
        if !after_is_low {
            return None;
        }
        return Some(Crossing {
            at: s_a + (h_a - half) / (h_a - h) * (samples[i].0 - s_a),
            height: if wall_visible { half } else { thickness },
            last_top: s_a,
            first_low: samples[i].0,
            gap: i - last_top - 1,
            step: (samples[i].0 - s_a).signum(),
        });
    }
    None
}

/// What the edge search knows of the projector, to place edges next to its shadow.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShadowModel {
    /// Focal length × baseline, pixel·mm: disparity = fb / depth.
    pub focal_baseline: f64,
    /// Projector to IR camera distance, mm.
    pub baseline_mm: f64,
    /// +1: the projector is at +x of the IR camera (shadows fall towards −x); −1: at −x.
    pub projector_side: f64,
}

/// Finds the four sides of `coarse` (axis along the length) in the height map and fits a
/// rectangle to them. `thickness` is the top's height above the belt.
pub fn fit_edges(
    map: &HeightMap<'_>,
    rays: &RayTable,
    frame: &BeltFrame,
    coarse: &Rect,
    thickness: f64,
    params: &EdgeParams,
    shadow: Option<ShadowModel>,
) -> EdgeFit {
    let search = EdgeSearch {
        map,
        rays,
        frame,
        thickness,
        params,
        shadow,
    };
    let points = std::array::from_fn(|side| search.side_points(coarse, side));
    fit_rectangle(points, coarse, params.min_samples)
}

/// What every side's search shares.
struct EdgeSearch<'a> {
    map: &'a HeightMap<'a>,
    rays: &'a RayTable,
    frame: &'a BeltFrame,
    thickness: f64,
    params: &'a EdgeParams,
    shadow: Option<ShadowModel>,
}

/// One side of the coarse rectangle as the image shows it, and how scanlines cross it.
struct SideScan {
    /// The side's ends in the image.
    a: (f64, f64),
    b: (f64, f64),
    /// Scanlines are image rows (the side runs up the image), else columns.
    scan_rows: bool,
    /// The side's outward unit normal in the image.
    image_normal: (f64, f64),
    /// Outward direction along the scan axis, ±1 pixel.
    outward: f64,
    /// The scanlines crossing the side away from its corners.
    lines: std::ops::RangeInclusive<i64>,
    /// The camera sees the side's wall.
    wall_visible: bool,
    /// The projector casts a shadow beyond the side.
    wall_shadowed: bool,
}

impl SideScan {
    /// Heights along `line` across the side, from inside the top outwards.
    fn samples(
        &self,
        map: &HeightMap<'_>,
        line: i64,
        params: &EdgeParams,
    ) -> Vec<(f64, Option<f64>)> {
        let (a, b) = (self.a, self.b);
        // Where the coarse edge meets this scanline.
        let t = if self.scan_rows {
            (line as f64 - a.1) / (b.1 - a.1)
        } else {
            (line as f64 - a.0) / (b.0 - a.0)
        };
        let at_edge = if self.scan_rows {
            a.0 + t * (b.0 - a.0)
        } else {
            a.1 + t * (b.1 - a.1)
        };
        let base = at_edge.round() as i64;
        (-params.inward_px..=params.outward_px)
            .map(|k| {
                let s = base + k * self.outward as i64;
                let h = if self.scan_rows {
                    map.at(s, line)
                } else {
                    map.at(line, s)
                };
                (s as f64, h)
            })
            .collect()
    }

    /// The image pixel at position `at` along scanline `line`.
    fn to_image(&self, line: i64, at: f64) -> (f64, f64) {
        if self.scan_rows {
            (at, line as f64)
        } else {
            (line as f64, at)
        }
    }
}

impl EdgeSearch<'_> {
    /// The crossings of one side (front, left, back, right), in belt coordinates.
    fn side_points(&self, coarse: &Rect, side: usize) -> Vec<Vector2<f64>> {
        let Some(scan) = self.scan(coarse, side) else {
            return Vec::new();
        };
        scan.lines
            .clone()
            .filter_map(|line| {
                let samples = scan.samples(self.map, line, self.params);
                let c = crossing(&samples, self.thickness, scan.wall_visible)?;
                self.edge_point(&scan, line, &c)
            })
            .collect()
    }

    /// How `side` of `coarse` lies in the image; `None` when it does not project.
    fn scan(&self, coarse: &Rect, side: usize) -> Option<SideScan> {
        let normals = [coarse.axis, coarse.normal(), -coarse.axis, -coarse.normal()];
        let half_extent = [
            coarse.extent[0] / 2.0,
            coarse.extent[1] / 2.0,
            coarse.extent[0] / 2.0,
            coarse.extent[1] / 2.0,
        ];
        let m = normals[side];
        let along = Vector2::new(-m.y, m.x);
        let middle = coarse.center + m * half_extent[side];
        let half_len = half_extent[(side + 1) % 4];
        // The camera sees this side's wall when its foot (the 2D origin) lies outside it; the
        // projector lights it when its own foot does, and otherwise casts a shadow beyond it.
        let wall_visible = m.dot(&(Vector2::zeros() - middle)) > 0.0;
        let wall_shadowed = self.shadow.is_some_and(|model| {
            let projector = self.frame.to_2d(&Vector3::new(
                model.projector_side * model.baseline_mm,
                0.0,
                0.0,
            ));
            m.dot(&(projector - middle)) < 0.0
        });
        let project = |q: Vector2<f64>| self.rays.project(&self.frame.to_3d(&q, self.thickness));
        let a = project(middle - along * half_len)?;
        let b = project(middle + along * half_len)?;
        let out = project(middle + m * 5.0)?;
        let centre = project(middle)?;
        let scan_rows = (b.0 - a.0).abs() < (b.1 - a.1).abs();
        let image_normal = {
            let (ex, ey) = (b.0 - a.0, b.1 - a.1);
            let len = ex.hypot(ey).max(1e-9);
            let (nx, ny) = (-ey / len, ex / len);
            if nx * (out.0 - centre.0) + ny * (out.1 - centre.1) >= 0.0 {
                (nx, ny)
            } else {
                (-nx, -ny)
            }
        };
        let (outward, lo, hi) = if scan_rows {
            ((out.0 - centre.0).signum(), a.1.min(b.1), a.1.max(b.1))
        } else {
            ((out.1 - centre.1).signum(), a.0.min(b.0), a.0.max(b.0))
        };
        let margin = (hi - lo) * self.params.corner_margin;
        let (start, end) = ((lo + margin).ceil() as i64, (hi - margin).floor() as i64);
        Some(SideScan {
            a,
            b,
            scan_rows,
            image_normal,
            outward,
            lines: start..=end,
            wall_visible,
            wall_shadowed,
        })
    }

    /// The belt-coordinate point of the edge that crossing `c` on `line` marks.
    fn edge_point(&self, scan: &SideScan, line: i64, c: &Crossing) -> Option<Vector2<f64>> {
        let thickness = self.thickness;
        // Half a pixel beyond the outermost top sample.
        let from_top = c.last_top + 0.5 * c.step;
        let shadow_shift = self
            .shadow
            .and_then(|model| self.shadow_shift(scan, line, c, from_top, model));
        let (at, plane_height) = match shadow_shift {
            Some(shift) => {
                // The shadow's far end, moved back by the shadow's width.
                let far = c.first_low - c.step * (0.5 + shift);
                // Beside a wide shadow, an edge hole on the outermost top pixel shows as a
                // top estimate well inside the shadow estimate: trust the shadow then.
                // Otherwise both estimates are as good: average them.
                let at = if shift >= 1.5 && (far - from_top) * c.step > 0.75 {
                    far
                } else {
                    (far + from_top) / 2.0
                };
                (at, thickness)
            }
            // Samples missing beside the top without a known projector: assume shadow.
            None if c.gap >= 2 && self.shadow.is_none() => (from_top, thickness),
            None => (c.at, c.height),
        };
        let (u, v) = scan.to_image(line, at);
        let p = self
            .frame
            .plane
            .shifted(plane_height)
            .intersect_ray(&self.rays.ray_at(u, v))?;
        Some(self.frame.to_2d(&p))
    }

    /// On a side facing away from the projector, belt beside the edge lies in shadow: the edge
    /// moved away from the projector along x by the disparity step between top and belt.
    /// Along the scan axis that is a shift of (t·n)/(d·n) pixels; `None` where no shadow is.
    fn shadow_shift(
        &self,
        scan: &SideScan,
        line: i64,
        c: &Crossing,
        from_top: f64,
        model: ShadowModel,
    ) -> Option<f64> {
        let (u, v) = scan.to_image(line, from_top);
        let top_z = self
            .frame
            .plane
            .shifted(self.thickness)
            .intersect_ray(&self.rays.ray_at(u, v))?
            .z;
        let (u, v) = scan.to_image(line, c.first_low);
        let belt_z = self.frame.plane.intersect_ray(&self.rays.ray_at(u, v))?.z;
        let width_px = model.focal_baseline * (1.0 / top_z - 1.0 / belt_z);
        let along_normal = -model.projector_side * scan.image_normal.0;
        let scan_dot = if scan.scan_rows {
            scan.outward * scan.image_normal.0
        } else {
            scan.outward * scan.image_normal.1
        };
        let shift = width_px * along_normal / scan_dot;
        (scan.wall_shadowed && c.gap >= 1 && along_normal > 0.0 && scan_dot > 0.05 && shift > 0.05)
            .then_some(shift)
    }
}

/// Residual of a point against side `k` of a rectangle turned by `theta`, given the side's offset.
fn side_normal(theta: f64, side: usize) -> Vector2<f64> {
    let (s, c) = theta.sin_cos();
    match side {
        0 => Vector2::new(c, s),
        1 => Vector2::new(-s, c),
        2 => Vector2::new(-c, -s),
        _ => Vector2::new(s, -c),
    }
}

fn offsets(points: &[Vec<Vector2<f64>>; 4], theta: f64) -> [Option<f64>; 4] {
    std::array::from_fn(|k| {
        let n = side_normal(theta, k);
        (!points[k].is_empty())
            .then(|| points[k].iter().map(|p| n.dot(p)).sum::<f64>() / points[k].len() as f64)
    })
}

fn cost(points: &[Vec<Vector2<f64>>; 4], theta: f64) -> f64 {
    let c = offsets(points, theta);
    (0..4)
        .map(|k| {
            let n = side_normal(theta, k);
            c[k].map_or(0.0, |ck| {
                points[k].iter().map(|p| (n.dot(p) - ck).powi(2)).sum()
            })
        })
        .sum()
}

/// Least-squares rectangle with one orientation for all four sides (golden-section search on
/// the angle; offsets are the sides' means), then two rounds of rejecting crossings more than
/// three robust deviations from their side.
fn fit_rectangle(mut points: [Vec<Vector2<f64>>; 4], coarse: &Rect, min_samples: usize) -> EdgeFit {
    let theta0 = coarse.axis.y.atan2(coarse.axis.x);
    let mut theta = theta0;
    for round in 0..3 {
        let (mut lo, mut hi) = (theta - 0.05, theta + 0.05);
        let golden = 0.618_033_988_749_895;
        for _ in 0..40 {
            let a = hi - golden * (hi - lo);
            let b = lo + golden * (hi - lo);
            if cost(&points, a) < cost(&points, b) {
                hi = b;
            } else {
                lo = a;
            }
        }
        theta = (lo + hi) / 2.0;
        if round == 2 {
            break;
        }
        let c = offsets(&points, theta);
        for k in 0..4 {
            let Some(ck) = c[k] else { continue };
            let n = side_normal(theta, k);
            let mut residuals: Vec<f64> = points[k].iter().map(|p| (n.dot(p) - ck).abs()).collect();
            if residuals.len() < 4 {
                continue;
            }
            residuals.sort_by(f64::total_cmp);
            let scale = 1.4826 * residuals[residuals.len() / 2];
            let limit = (3.0 * scale).max(0.15);
            points[k].retain(|p| (n.dot(p) - ck).abs() <= limit);
        }
    }
    let found: [bool; 4] = std::array::from_fn(|k| points[k].len() >= min_samples);
    let c = offsets(&points, theta);
    // A side without crossings keeps the coarse rectangle's side.
    let coarse_offset = |k: usize| {
        let n = side_normal(theta, k);
        n.dot(&coarse.center) + coarse.extent[k % 2] / 2.0
    };
    let offset: [f64; 4] = std::array::from_fn(|k| {
        if found[k] {
            c[k].unwrap_or_else(|| coarse_offset(k))
        } else {
            coarse_offset(k)
        }
    });
    let axis = side_normal(theta, 0);
    let normal = side_normal(theta, 1);
    let length = offset[0] + offset[2];
    let width = offset[1] + offset[3];
    let center = axis * (offset[0] - offset[2]) / 2.0 + normal * (offset[1] - offset[3]) / 2.0;
    let used: usize = (0..4).filter(|&k| found[k]).map(|k| points[k].len()).sum();
    let sq: f64 = (0..4)
        .filter(|&k| found[k])
        .map(|k| {
            let n = side_normal(theta, k);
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

    #[test]
    fn crossing_interpolates_at_half_height() {
        let s = |v: &[Option<f64>]| {
            v.iter()
                .enumerate()
                .map(|(i, h)| (i as f64, *h))
                .collect::<Vec<_>>()
        };
        // Top 26 mm, a mixed pixel at 13 → crossing exactly there.
        let c = crossing(
            &s(&[Some(26.0), Some(26.0), Some(13.0), Some(0.0)]),
            26.0,
            false,
        )
        .expect("edge");
        assert_eq!(
            (c.at, c.height, c.last_top, c.first_low, c.gap),
            (2.0, 26.0, 2.0, 3.0, 0)
        );
        // Straight from 26 to 0: halfway between the two pixels; visible wall → half height.
        let c = crossing(&s(&[Some(26.0), Some(26.0), Some(0.0)]), 26.0, true).expect("edge");
        assert_eq!((c.at, c.height), (1.5, 13.0));
        // A shadow gap of three pixels, scanning towards lower positions.
        let backwards: Vec<(f64, Option<f64>)> =
            [Some(26.0), Some(26.0), None, None, None, Some(0.0)]
                .iter()
                .enumerate()
                .map(|(i, h)| (10.0 - i as f64, *h))
                .collect();
        let c = crossing(&backwards, 26.0, true).expect("edge");
        assert_eq!(
            (c.last_top, c.first_low, c.gap, c.step),
            (9.0, 5.0, 3, -1.0)
        );
        // Not starting on the top, or a dip that rises again: no edge.
        assert!(crossing(&s(&[Some(2.0), Some(0.0)]), 26.0, false).is_none());
        assert!(crossing(&s(&[Some(26.0), Some(5.0), Some(26.0)]), 26.0, false).is_none());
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
        let fit = fit_rectangle(points, &coarse, 6);
        assert!((fit.rect.extent[0] - 150.0).abs() < 1e-6, "{:?}", fit.rect);
        assert!((fit.rect.extent[1] - 37.0).abs() < 1e-6);
        assert!((fit.rect.center - centre).norm() < 1e-6);
        assert!(fit.found.iter().all(|&f| f));
        assert_eq!(fit.samples[1], 40, "outlier rejected");
    }
}
