//! Stage 7, length and width: the comparison rectangles of the cleaned top points, the coarse
//! rectangle the edge search starts from, and the sub-pixel sides that give the dimensions.

use nalgebra::{Vector2, Vector3};

use super::ScanPosition;
use super::outliers::Cleaned;
use crate::frame::DepthFrame;
use crate::measure::edges::{self, BeltFrame, EdgeFit, EdgeParams, EdgeScratch};
use crate::measure::rect::{self, HullScratch, Rect};
use crate::measure::{Detail, Flags, Measurer};

/// Rectangles of the top points, in belt coordinates.
pub(in crate::measure) struct Boxes {
    /// The minimum-area rectangle of the cleaned top points, [length, width], mm (comparison).
    pub min_area_rect_mm: Option<[f64; 2]>,
    /// Their PCA box, [length, width], mm (comparison).
    pub pca_box_mm: Option<[f64; 2]>,
    /// The minimum-area rectangle of all top points, axis along the length: the edge search's
    /// start.
    pub coarse: Option<Rect>,
}

/// The piece's sides as the edge search found them.
pub(in crate::measure) struct Sides {
    /// The fitted rectangle and its crossings.
    pub fit: EdgeFit,
    /// Length, where both its sides were found and agree with the coarse rectangle, mm.
    pub length_mm: Option<f64>,
    /// Width, likewise, mm.
    pub width_mm: Option<f64>,
    /// Turn of the length axis from the running direction, degrees.
    pub yaw_deg: f64,
    /// Centre in belt coordinates, mm.
    pub center_mm: [f64; 2],
    /// `EDGE_NOT_FOUND` when a dimension is missing.
    pub flags: Flags,
}

/// The buffers of the boxes and the side search, kept between frames.
#[derive(Debug, Default)]
pub(in crate::measure) struct SideBuffers {
    /// The kept top points in belt coordinates.
    flat: Vec<Vector2<f64>>,
    /// The pixels of the kept top points.
    kept_pixels: Vec<usize>,
    /// Per image row, the indices of its leftmost and rightmost point.
    rows: RowExtremes,
    /// An outline in belt coordinates.
    outline: Vec<Vector2<f64>>,
    /// The hull of an outline.
    hull: HullScratch,
    /// The edge search's scratch.
    edges: EdgeScratch,
    /// The crossings of the last fit, handed to its `EdgeFit` and back.
    pub points: [Vec<Vector2<f64>>; 4],
}

impl Measurer {
    /// The rectangles of the top points; `top_pixels` are the pixels of `cleaned.top_points`.
    pub(in crate::measure) fn boxes(
        &self,
        frame2d: &BeltFrame,
        cleaned: &Cleaned,
        top_pixels: &[usize],
        buffers: &mut SideBuffers,
    ) -> Boxes {
        let (w, h) = (self.rays.width() as usize, self.rays.height() as usize);
        let SideBuffers {
            flat,
            kept_pixels,
            rows,
            outline,
            hull,
            ..
        } = buffers;
        kept_pixels.clear();
        kept_pixels.extend(
            top_pixels
                .iter()
                .zip(&cleaned.keep)
                .filter(|(_, k)| **k)
                .map(|(i, _)| *i),
        );
        let mut outline_rect = |pixels: &[usize], points: &[Vector3<f64>]| {
            rows.find(pixels, w, h);
            outline.clear();
            outline.extend(rows.points(points).map(|p| frame2d.to_2d(p)));
            rect::min_area_rect_in(outline, hull)
        };
        let along_length = |r: Rect| self.along_length(r);
        let kept_rect = outline_rect(kept_pixels.as_slice(), &cleaned.kept);
        // The edge search starts from the rectangle of all top points: outlier removal strips
        // the outline ring, which would start it a pixel inside every side.
        let all_top_rect = outline_rect(top_pixels, &cleaned.top_points);
        Boxes {
            min_area_rect_mm: kept_rect.map(|r| along_length(r).extent),
            pca_box_mm: rect::pca_box_in(cleaned.kept.iter().map(|p| frame2d.to_2d(p)), flat)
                .map(|r| along_length(r).extent),
            coarse: all_top_rect.map(along_length),
        }
    }

    /// The sub-pixel sides of the top face at `thickness` above the belt in `frame`, starting
    /// from `coarse`; `belt_depth` sets the agreement slack.
    #[allow(clippy::too_many_arguments)]
    pub(in crate::measure) fn fit_sides(
        &self,
        frame: &DepthFrame,
        frame2d: &BeltFrame,
        coarse: &Rect,
        thickness: f64,
        belt_depth: f64,
        buffers: &mut SideBuffers,
    ) -> Sides {
        let map = self.height_map(frame, &frame2d.plane);
        let shadow = self.config.disparity.map(|d| edges::ShadowModel {
            focal_baseline: self.focal_px * d.baseline_mm,
            baseline_mm: d.baseline_mm,
            projector_side: d.projector_side(),
        });
        let params = EdgeParams::default();
        let fit = edges::fit_edges(
            &map,
            &self.rays,
            frame2d,
            coarse,
            thickness,
            &params,
            shadow,
            &mut buffers.edges,
            std::mem::take(&mut buffers.points),
        );
        // The belt's depth comes signed as its plane's offset (negative in front of the
        // camera); the earlier 4 px slack took it as it came, and was never in force.
        let mm_per_px = (belt_depth.abs() - thickness) / self.focal_px;
        judge_edges(fit, coarse, &params, mm_per_px)
    }

    /// Keeps the fitted rectangle and the crossings in image pixels for reports.
    pub(in crate::measure) fn record_sides(
        &self,
        detail: &mut Detail,
        sides: &Sides,
        frame2d: &BeltFrame,
        thickness: f64,
    ) {
        let to_image = |c: &Vector2<f64>| self.rays.project(&frame2d.to_3d(c, thickness));
        detail.rect_image = sides
            .fit
            .rect
            .corners()
            .iter()
            .filter_map(to_image)
            .collect();
        detail.edge_image = sides
            .fit
            .points
            .iter()
            .flatten()
            .filter_map(to_image)
            .collect();
    }
}

/// Takes length and width from the edge fit where both their sides were found (at least
/// `params.min_samples` crossings each after rejecting strays) and lie where the search looked:
/// each side at most `inward_px` inside and `outward_px` outside the coarse one, so the
/// dimension within −2·inward_px … +2·outward_px pixels (`mm_per_px` at the top's depth) of the
/// coarse one. Otherwise the dimension is invalid and flagged.
///
/// The coarse rectangle is the outline of the top points, which on a block-matching sensor lie
/// 2–4 px inside every true edge (the brighter belt wins the windows that straddle it): the edge
/// search is there to recover that, so how far it recovers cannot be held against it. A check
/// of 5 % of the coarse side or 4 px refused narrow pieces (37 mm: 1.9 mm or 4.7 mm) whose
/// sides had 20–100 crossings each.
fn judge_edges(fit: EdgeFit, coarse: &Rect, params: &EdgeParams, mm_per_px: f64) -> Sides {
    let inward_mm = 2.0 * params.inward_px as f64 * mm_per_px;
    let outward_mm = 2.0 * params.outward_px as f64 * mm_per_px;
    let agrees = |edge: f64, rough: f64| (-inward_mm..=outward_mm).contains(&(edge - rough));
    let length_ok = fit.found[0] && fit.found[2] && agrees(fit.rect.extent[0], coarse.extent[0]);
    let width_ok = fit.found[1] && fit.found[3] && agrees(fit.rect.extent[1], coarse.extent[1]);
    Sides {
        length_mm: length_ok.then_some(fit.rect.extent[0]),
        width_mm: width_ok.then_some(fit.rect.extent[1]),
        yaw_deg: fit.rect.axis.y.atan2(fit.rect.axis.x).to_degrees(),
        center_mm: [fit.rect.center.x, fit.rect.center.y],
        flags: if length_ok && width_ok {
            Flags::empty()
        } else {
            Flags::EDGE_NOT_FOUND
        },
        fit,
    }
}

/// The points that are leftmost or rightmost in their image row. A planar set's pixels in one
/// row lie on one line in space, so only these can be vertices of its convex hull (up to
/// depth noise): the minimum-area rectangle needs no more, and is found much faster.
#[derive(Debug, Default)]
struct RowExtremes {
    /// Per image row, the index in the set of its leftmost pixel and that pixel's column
    /// (`NONE` for a row without pixels of the set).
    leftmost: Vec<(usize, usize)>,
    /// Per image row, the index and column of its rightmost pixel.
    rightmost: Vec<(usize, usize)>,
}

impl RowExtremes {
    /// Marks a row without pixels of the set.
    const NONE: (usize, usize) = (usize::MAX, usize::MAX);

    /// Finds the extremes of `pixels` (row-major, image `width` × `height`); the first of
    /// equal columns counts.
    fn find(&mut self, pixels: &[usize], width: usize, height: usize) {
        for extremes in [&mut self.leftmost, &mut self.rightmost] {
            extremes.clear();
            extremes.resize(height, Self::NONE);
        }
        let mut position = ScanPosition::new(width);
        for (k, &i) in pixels.iter().enumerate() {
            let (column, row) = position.locate(i);
            let left = &mut self.leftmost[row];
            if *left == Self::NONE {
                *left = (k, column);
                self.rightmost[row] = (k, column);
                continue;
            }
            if column < left.1 {
                *left = (k, column);
            }
            let right = &mut self.rightmost[row];
            if column > right.1 {
                *right = (k, column);
            }
        }
    }

    /// The extreme points row by row, top row first, leftmost before rightmost.
    fn points<'a>(&'a self, points: &'a [Vector3<f64>]) -> impl Iterator<Item = &'a Vector3<f64>> {
        self.leftmost
            .iter()
            .zip(&self.rightmost)
            .filter(|(left, _)| **left != Self::NONE)
            .flat_map(move |(left, right)| [&points[left.0], &points[right.0]])
    }
}
