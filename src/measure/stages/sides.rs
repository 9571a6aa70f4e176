//! Stage 7, length and width: the comparison rectangles of the cleaned top points, the coarse
//! rectangle the edge search starts from, and the sub-pixel sides that give the dimensions.

use nalgebra::{Vector2, Vector3};

use super::outliers::Cleaned;
use crate::measure::edges::{self, BeltFrame, EdgeFit, EdgeParams, HeightMap};
use crate::measure::rect::{self, Rect};
use crate::measure::{Detail, Flags, Measurer};

/// Coarse-to-edge disagreement allowed, as a share of the coarse side.
const EDGE_AGREEMENT: f64 = 0.05;
/// Coarse-to-edge disagreement always allowed, in pixels at the top's depth.
const EDGE_SLACK_PX: f64 = 4.0;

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

impl Measurer {
    /// The rectangles of the top points; `top_pixels` are the pixels of `cleaned.top_points`.
    pub(in crate::measure) fn boxes(
        &self,
        frame2d: &BeltFrame,
        cleaned: &Cleaned,
        top_pixels: &[usize],
    ) -> Boxes {
        let w = self.rays.width() as usize;
        let flat: Vec<Vector2<f64>> = cleaned.kept.iter().map(|p| frame2d.to_2d(p)).collect();
        let kept_pixels: Vec<usize> = top_pixels
            .iter()
            .zip(&cleaned.keep)
            .filter(|(_, k)| **k)
            .map(|(i, _)| *i)
            .collect();
        let outline = |pixels: &[usize], points: &[Vector3<f64>]| -> Vec<Vector2<f64>> {
            row_extremes(pixels, points, w)
                .iter()
                .map(|p| frame2d.to_2d(p))
                .collect()
        };
        let along_length = |r: Rect| self.along_length(r);
        let kept_outline = outline(&kept_pixels, &cleaned.kept);
        // The edge search starts from the rectangle of all top points: outlier removal strips
        // the outline ring, which would start it a pixel inside every side.
        let all_top = outline(top_pixels, &cleaned.top_points);
        Boxes {
            min_area_rect_mm: rect::min_area_rect(&kept_outline).map(|r| along_length(r).extent),
            pca_box_mm: rect::pca_box(&flat).map(|r| along_length(r).extent),
            coarse: rect::min_area_rect(&all_top).map(along_length),
        }
    }

    /// The sub-pixel sides of the top face at `thickness` above the belt, starting from
    /// `coarse`; `belt_depth` sets the agreement slack.
    pub(in crate::measure) fn fit_sides(
        &self,
        frame2d: &BeltFrame,
        coarse: &Rect,
        thickness: f64,
        belt_depth: f64,
    ) -> Sides {
        let map = HeightMap {
            heights: &self.heights,
            width: self.rays.width(),
            height: self.rays.height(),
        };
        let shadow = self.config.disparity.map(|d| edges::ShadowModel {
            focal_baseline: self.focal_px * d.baseline_mm,
            baseline_mm: d.baseline_mm,
            projector_side: d.projector_side(),
        });
        let fit = edges::fit_edges(
            &map,
            &self.rays,
            frame2d,
            coarse,
            thickness,
            &EdgeParams::default(),
            shadow,
        );
        let slack_mm = EDGE_SLACK_PX * (belt_depth - thickness) / self.focal_px;
        judge_edges(fit, coarse, slack_mm)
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

/// Takes length and width from the edge fit where its sides were found and agree with the
/// coarse rectangle (within 5 % or `slack_mm`); otherwise the dimension is invalid and flagged.
fn judge_edges(fit: EdgeFit, coarse: &Rect, slack_mm: f64) -> Sides {
    let agrees =
        |edge: f64, rough: f64| (edge - rough).abs() <= (EDGE_AGREEMENT * rough).max(slack_mm);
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
fn row_extremes(pixels: &[usize], points: &[Vector3<f64>], width: usize) -> Vec<Vector3<f64>> {
    let mut rows: std::collections::BTreeMap<usize, (usize, usize)> = Default::default();
    for (k, &i) in pixels.iter().enumerate() {
        let entry = rows.entry(i / width).or_insert((k, k));
        if i % width < pixels[entry.0] % width {
            entry.0 = k;
        }
        if i % width > pixels[entry.1] % width {
            entry.1 = k;
        }
    }
    rows.values()
        .flat_map(|&(a, b)| [points[a], points[b]])
        .collect()
}
