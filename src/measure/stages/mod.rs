//! The pipeline's stages, one file each, in the order `pipeline` runs them: `sample` (depth to
//! points), `belt`, `regions` (heights and segmentation), `top`, `outliers`, thickness (here),
//! `sides` (rectangles and edges) and `quality`.

pub(super) mod belt;
pub(super) mod outliers;
pub(super) mod quality;
pub(super) mod regions;
pub(super) mod sample;
pub(super) mod sides;
pub(super) mod top;

use nalgebra::Vector3;

use super::plane::Plane;

/// Thickness: the mean height of the cleaned top points above the belt.
pub(super) fn mean_height(belt: &Plane, kept: &[Vector3<f64>]) -> f64 {
    kept.iter().map(|p| belt.signed_distance(p)).sum::<f64>() / kept.len() as f64
}
