//! Sub-pixel edges of the piece's top face, the fix for the footprint bias of fitting a
//! rectangle to the piece's pixels.
//!
//! Each side of a coarse rectangle is crossed by many image scanlines (rows for sides that run
//! up the image, columns for sides that run across it). Along each, the edge is where the height
//! above the belt falls through half the thickness, interpolated between the two samples that
//! straddle it. That image position is turned into a belt-plane position with the geometry of
//! the side: where the side wall faces away from the camera the crossing marks the top corner
//! (intersect with the top plane); where the camera sees the wall the crossing lies on the wall
//! at half height (intersect there).
//!
//! Beyond a side facing away from the projector, the projector's shadow leaves a hole whose
//! width along the scanline the sensor facts predict (the disparity step between top and belt).
//! Interpolating across it would push the edge out. Whatever else the sensor loses next to the
//! shadow (a mixed pixel, a matching window's reach on block-matched depth, 1–2 px on each
//! side) widens the hole on both sides, so the edge is put at the hole's middle less half the
//! shadow: exact when the sensor loses alike on both sides, and a fixed offset (mastering's to
//! carry) when it does not. Where the data show no such hole (the outermost top sample and the
//! first belt sample closer than the shadow's width, in the median over the side: a sensor
//! without a projector shadow), the gap is bridged by interpolation as on any other side.
//! Without a sensor model, two or more missing samples next to the top are taken for a shadow
//! and the top corner is put half a pixel beyond the outermost top sample. A rectangle with one
//! common orientation is then fitted to the four sides' points, with outliers rejected.

use nalgebra::{Vector2, Vector3};

mod rectangle;
mod scan;

use super::deproject::{DepthLut, RayTable};
use super::plane::Plane;
use super::rect::Rect;
use rectangle::fit_rectangle;
pub use scan::EdgeScratch;
use scan::EdgeSearch;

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

/// Height above the belt of any pixel, h = z·(n·ray) + d from its depth and its ray, computed
/// where it is read: the edge search and the regions' sums read a small share of the pixels,
/// so no full-frame map is written. NaN where there is no depth or outside the ROI.
pub struct HeightMap<'a> {
    depth_counts: &'a [u16],
    inside: &'a [bool],
    lut: &'a DepthLut,
    /// Without distortion, the columns' and the rows' ray slopes.
    separable: Option<(&'a [f64], &'a [f64])>,
    rays: &'a [[f64; 2]],
    belt: Plane,
    width: u32,
    height: u32,
}

impl<'a> HeightMap<'a> {
    /// Heights above `belt` of a frame's row-major `depth_counts`, converted by `lut`, for the
    /// pixels `inside` the ROI, with the pixels' `rays`.
    pub fn new(
        depth_counts: &'a [u16],
        inside: &'a [bool],
        lut: &'a DepthLut,
        rays: &'a RayTable,
        belt: Plane,
    ) -> Self {
        Self {
            depth_counts,
            inside,
            lut,
            separable: rays.separable(),
            rays: rays.normalised(),
            belt,
            width: rays.width(),
            height: rays.height(),
        }
    }

    /// Image width.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Image height.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The height of the pixel at column `x`, row `y` (inside the image), mm; NaN where there
    /// is no depth or outside the ROI. The segmentation's heights pass takes the same products
    /// in the same order, so both give the same bits.
    pub fn height_at(&self, x: usize, y: usize) -> f64 {
        let i = y * self.width as usize + x;
        let count = self.depth_counts[i];
        if count == 0 || !self.inside[i] {
            return f64::NAN;
        }
        let [rx, ry] = match self.separable {
            Some((columns, rows)) => [columns[x], rows[y]],
            None => self.rays[i],
        };
        let n = &self.belt.normal;
        let along_ray = n.x * rx + n.y * ry + n.z;
        self.lut.mm(count) * along_ray + self.belt.offset
    }

    fn at(&self, x: i64, y: i64) -> Option<f64> {
        if x < 0 || y < 0 || x >= i64::from(self.width) || y >= i64::from(self.height) {
            return None;
        }
        let h = self.height_at(x as usize, y as usize);
        h.is_finite().then_some(h)
    }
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
/// Its working vectors live in `scratch`, and the crossings are collected in `points` (emptied
/// first; a previous fit's, to reuse their storage).
#[allow(clippy::too_many_arguments)]
pub fn fit_edges(
    map: &HeightMap<'_>,
    rays: &RayTable,
    frame: &BeltFrame,
    coarse: &Rect,
    thickness: f64,
    params: &EdgeParams,
    shadow: Option<ShadowModel>,
    scratch: &mut EdgeScratch,
    mut points: [Vec<Vector2<f64>>; 4],
) -> EdgeFit {
    let search = EdgeSearch {
        map,
        rays,
        frame,
        thickness,
        params,
        shadow,
    };
    for (side, side_points) in points.iter_mut().enumerate() {
        side_points.clear();
        search.side_points(coarse, side, scratch, side_points);
    }
    fit_rectangle(points, coarse, params.min_samples, &mut scratch.residuals)
}
