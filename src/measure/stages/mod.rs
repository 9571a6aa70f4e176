//! The pipeline's stages, one file each, in the order `pipeline` runs them: `sample` (depth to
//! points), `belt`, `regions` (heights and segmentation), `top`, `outliers`, thickness (here),
//! `sides` (rectangles and edges) and `quality`; and what a stage answers when it stops the
//! frame ([`Reject`]).

pub(super) mod belt;
pub(super) mod outliers;
pub(super) mod quality;
pub(super) mod regions;
pub(super) mod sample;
pub(super) mod sides;
pub(super) mod top;

use nalgebra::Vector3;

use super::Flags;
use super::plane::Plane;
use super::ransac::RansacBuffers;
use super::segment::{Components, Labeller};

/// A frame a stage stops measuring, and why. What the stages found before (and the stopping
/// stage's own findings: its gate is checked after its work is recorded) is still reported,
/// from the pipeline's findings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Reject {
    /// The flags that say why.
    pub flags: Flags,
}

impl Reject {
    pub(super) fn new(flags: Flags) -> Self {
        Self { flags }
    }
}

/// Everything a frame's stages write that does not outlive the frame, kept by the measurer so
/// that measuring allocates nothing once the buffers have grown to the frame's needs. Taken
/// out of the measurer for the frame's run and put back after it.
#[derive(Debug, Default)]
pub(super) struct Workspace {
    /// The belt sample's points.
    pub sample: Vec<Vector3<f64>>,
    /// The belt search's scratch.
    pub belt: belt::BeltBuffers,
    /// The heights pass's scratch.
    pub heights: regions::HeightScratch,
    /// The connected-region search's scratch.
    pub labeller: Labeller,
    /// The regions found, handed to the frame's `Regions` and back.
    pub components: Components,
    /// The piece's points.
    pub cloud: Vec<Vector3<f64>>,
    /// The top search's scratch.
    pub ransac: RansacBuffers,
    /// The top's inliers, handed to the frame's `Top` and back.
    pub top_inliers: Vec<usize>,
    /// The pixels of the top's inliers.
    pub top_pixels: Vec<usize>,
    /// The boxes' and the side search's scratch.
    pub sides: sides::SideBuffers,
}

/// Column and row of row-major pixel indices, for pixels that come row by row (a region's or
/// the top's, in scan order): one division per row instead of one per pixel. Any order gives
/// the right answer; it is only slower.
#[derive(Debug, Clone)]
pub(super) struct ScanPosition {
    width: usize,
    row: usize,
    row_start: usize,
}

impl ScanPosition {
    /// For an image `width` pixels wide (at least one).
    pub fn new(width: usize) -> Self {
        Self {
            width: width.max(1),
            row: 0,
            row_start: 0,
        }
    }

    /// Pixel `i`'s column and row.
    #[inline]
    pub fn locate(&mut self, i: usize) -> (usize, usize) {
        if i < self.row_start || i - self.row_start >= self.width {
            self.row = i / self.width;
            self.row_start = self.row * self.width;
        }
        (i - self.row_start, self.row)
    }
}

/// Thickness: the mean height of the cleaned top points above the belt.
pub(super) fn mean_height(belt: &Plane, kept: &[Vector3<f64>]) -> f64 {
    kept.iter().map(|p| belt.signed_distance(p)).sum::<f64>() / kept.len() as f64
}

#[cfg(test)]
mod tests {
    use super::ScanPosition;

    /// Scan order, jumps back and forward, row ends and a width of one all give what the
    /// division gives.
    #[test]
    fn scan_position_is_the_division_in_any_order() {
        for width in [1usize, 7, 640] {
            let mut position = ScanPosition::new(width);
            let scan = 0..5 * width;
            let jumps = [
                3 * width + 1,
                0,
                width - 1,
                width,
                10 * width + 2,
                2,
                9 * width,
            ];
            for i in scan.chain(jumps) {
                assert_eq!(
                    position.locate(i),
                    (i % width, i / width),
                    "width {width}, {i}"
                );
            }
        }
    }
}
