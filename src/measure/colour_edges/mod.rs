//! Colour edges: the piece's outline in the colour image, which block matching cannot blur.
//!
//! Given what depth measured (the belt frame, the top face's height above the belt and the
//! fitted rectangle), each side is projected into the colour image through the colour camera's
//! pinhole, distortion and depth→colour pose (`camera.rs`). The colour frame is not taken at
//! the depth frame's instant, so the outline is first moved by the piece's motion over the
//! delay (the caller's estimate) and then slid, within a little, along each axis to where the
//! image's edges are strongest (`search.rs`); then, along many normals to each projected side, the
//! black rubber's edge against the belt is located to a fraction of a pixel (the gradient peak
//! with the largest step of brightness from rubber to belt, fitted by a parabola),
//! and back-projected onto the top plane, or onto the belt where the camera sees the side wall
//! and the edge it sees is the wall's foot. A rectangle with one orientation is fitted to the
//! four sides' points with Tukey's biweight, which rejects glints, stripes, texture and JPEG
//! blocks that fooled single normals (`line_fit.rs`). Length and width do not depend on where
//! the piece is, so the frame's delay does not matter to them. Each dimension is then fused
//! with the depth edges' by the two sides' measured scatter, or taken from depth alone, with
//! [`ColourOutcome::fallback`] set, when the colour image shows too little contrast or too few
//! edges (`fuse.rs`). `sampling.rs` reads the image's brightness between pixels.

mod camera;
mod fuse;
mod line_fit;
mod sampling;
mod search;

pub use camera::ColourCamera;
pub(in crate::measure) use fuse::fuse_with_depth;
pub use search::find_colour_edges;

use crate::frame::ColorFrame;
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

/// Which edges give length and width (`[measure] edges`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EdgeSource {
    /// Colour edges fused with depth edges when a colour frame is there and good; depth else.
    #[default]
    Auto,
    /// Depth edges only; colour frames are ignored.
    Depth,
    /// Colour edges alone where they are good; depth (flagged as a fallback) where not.
    Color,
}

/// A colour frame with the camera that took it.
#[derive(Debug, Clone, Copy)]
pub struct ColourView<'a> {
    /// The image.
    pub frame: &'a ColorFrame,
    /// Its camera: pinhole, distortion, depth→colour pose.
    pub camera: &'a ColourCamera,
    /// Where the piece has moved between the depth and the colour frame, in the belt frame's
    /// coordinates (image-aligned belt axes as the depth rectangle's), mm: the tracker's
    /// velocity × the colour frame's delay; zero for still pieces.
    pub moved_mm: [f64; 2],
}

/// How colour edges are searched and when they count.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColourParams {
    /// Largest slide of the outline from where `moved_mm` puts it, mm: what the motion's
    /// estimate and the calibration leave unknown. Smaller than the LED bar's shadow beside a
    /// side, so the shadow's edge cannot take the rubber's place.
    pub max_shift_mm: f64,
    /// Half-width of the search across each side, mm (the depth edge's error it absorbs).
    pub window_mm: f64,
    /// Share of each side left out at both ends, away from the corners.
    pub corner_margin: f64,
    /// Weakest rise of brightness across an edge that counts, linear grey levels (of 255).
    pub min_contrast: f64,
    /// Fewest edge points a side needs.
    pub min_samples: usize,
}

impl Default for ColourParams {
    fn default() -> Self {
        Self {
            max_shift_mm: 2.0,
            window_mm: 2.5,
            corner_margin: 0.12,
            min_contrast: 4.0,
            min_samples: 12,
        }
    }
}

/// The outline the colour image gives, in belt coordinates (shifted by the frame's delay).
#[derive(Debug, Clone, PartialEq)]
pub struct ColourEdges {
    /// [length, width], mm, where both sides of the dimension were found.
    pub extent_mm: [Option<f64>; 2],
    /// Per side (front, left, back, right, as the depth edges): edge points kept.
    pub samples: [usize; 4],
    /// Per side: RMS distance of the kept points from their side, mm.
    pub scatter_mm: [f64; 4],
    /// Per side: median rise of brightness across the edge, grey levels.
    pub contrast: [f64; 4],
    /// Per side: whether it was found (enough points with enough contrast).
    pub found: [bool; 4],
    /// The slide of the outline from depth's along its length and width axes, mm.
    pub shift_mm: [f64; 2],
    /// Turn of the length axis from depth's rectangle, degrees.
    pub turn_deg: f64,
    /// Per side, its line's offset along its outward normal (of `axis`) from the belt origin,
    /// mm, in the belt coordinates of the colour frame's instant.
    pub sides_mm: [f64; 4],
    /// The fitted length axis, belt coordinates (unit).
    pub axis: [f64; 2],
}

/// Where a dimension came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DimensionSource {
    /// Depth edges alone.
    Depth,
    /// Colour edges alone.
    Color,
    /// Both, weighted by their scatter.
    Fused,
}

/// What the colour stage did to one frame's measurement.
#[derive(Debug, Clone, PartialEq)]
pub struct ColourOutcome {
    /// The colour outline, when the stage ran.
    pub edges: Option<ColourEdges>,
    /// Depth's own [length, width] before fusion, mm.
    pub depth_mm: [Option<f64>; 2],
    /// Where length and width came from.
    pub source: [DimensionSource; 2],
    /// Colour was asked for but too weak (low contrast or too few edges) for a dimension,
    /// which then came from depth.
    pub fallback: bool,
    /// Time the colour stage took, µs.
    pub colour_us: u64,
}

/// The outward normals of sides 0–3 of `rect` (front, left, back, right).
pub(super) fn side_normals(axis: &Vector2<f64>) -> [Vector2<f64>; 4] {
    let n = Vector2::new(-axis.y, axis.x);
    [*axis, n, -axis, -n]
}
