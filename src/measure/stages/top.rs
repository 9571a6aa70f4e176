//! Stage 4, the top surface: the piece's points, and the plane of its top face by RANSAC among
//! planes nearly parallel to the belt.

use nalgebra::Vector3;

use crate::frame::DepthFrame;
use crate::measure::pipeline::Reject;
use crate::measure::plane::Plane;
use crate::measure::ransac::{self, RansacParams};
use crate::measure::segment::Component;
use crate::measure::{Detail, Flags, Measurer, default_threshold_mm};

/// A top plane turned further than this from the belt is a side wall or a fold, degrees.
const MAX_TOP_TILT_DEG: f64 = 20.0;
/// Keeps the top's RANSAC draws apart from the belt's.
const TOP_SEED_SALT: u64 = 0x5EED;

/// The piece's top face.
pub(in crate::measure) struct Top {
    /// Indices of its inliers into the piece's points.
    pub inliers: Vec<usize>,
    /// Its angle to the belt, degrees.
    pub tilt_deg: f64,
    /// Thickness as the paper takes it: the difference of the planes' offsets, mm.
    pub plane_offset_thickness_mm: f64,
}

impl Measurer {
    /// The 3D points of the piece's pixels, in pixel order.
    pub(in crate::measure) fn piece_cloud(
        &self,
        frame: &DepthFrame,
        piece: &Component,
        detail: Option<&mut Detail>,
    ) -> Vec<Vector3<f64>> {
        let cloud: Vec<Vector3<f64>> = piece
            .pixels
            .iter()
            .map(|&i| self.rays.point(i, self.lut.mm(frame.data()[i])))
            .collect();
        if let Some(d) = detail {
            d.piece = cloud.clone();
            d.piece_pixels = piece.pixels.clone();
        }
        cloud
    }

    /// The top face of the piece `cloud` standing on `belt`.
    pub(in crate::measure) fn top(
        &self,
        cloud: &[Vector3<f64>],
        belt: &Plane,
    ) -> Result<Top, Reject> {
        let top_depth = cloud.iter().map(|p| p.z).sum::<f64>() / cloud.len().max(1) as f64;
        let threshold = self
            .config
            .top_threshold_mm
            .unwrap_or_else(|| default_threshold_mm(top_depth));
        let params = RansacParams {
            max_iterations: self.config.ransac_iterations,
            threshold,
            seed: self.config.ransac_seed ^ TOP_SEED_SALT,
            ..RansacParams::default()
        };
        let found =
            ransac::fit_plane_where(cloud, &params, |p| p.angle_deg(belt) < MAX_TOP_TILT_DEG)
                .ok_or(Reject::new(Flags::NO_TOP))?;
        let plane = found.plane.facing(&Vector3::zeros());
        Ok(Top {
            tilt_deg: plane.angle_deg(belt),
            plane_offset_thickness_mm: belt.offset - plane.offset,
            inliers: found.inliers,
        })
    }
}
