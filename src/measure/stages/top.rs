//! Stage 4, the top surface: the piece's points, and the plane of its top face by RANSAC among
//! planes nearly parallel to the belt.

use nalgebra::Vector3;

use super::Reject;
use super::ScanPosition;
use crate::frame::DepthFrame;
use crate::measure::plane::Plane;
use crate::measure::ransac::{self, RansacBuffers, RansacParams};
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
    /// The 3D points of the piece's `pixels`, in pixel order, into `cloud`; their mean depth.
    pub(in crate::measure) fn piece_cloud(
        &self,
        frame: &DepthFrame,
        pixels: &[usize],
        detail: Option<&mut Detail>,
        cloud: &mut Vec<Vector3<f64>>,
    ) -> f64 {
        cloud.clear();
        let mut depth_sum = 0.0;
        let w = self.rays.width() as usize;
        let separable = self.rays.separable();
        let mut position = ScanPosition::new(w);
        cloud.extend(pixels.iter().map(|&i| {
            let z = self.lut.mm(frame.data()[i]);
            depth_sum += z;
            match separable {
                // The same products as `RayTable::point`, from the smaller tables.
                Some((columns, rows)) => {
                    let (column, row) = position.locate(i);
                    Vector3::new(columns[column] * z, rows[row] * z, z)
                }
                None => self.rays.point(i, z),
            }
        }));
        if let Some(d) = detail {
            d.piece = cloud.clone();
            d.piece_pixels = pixels.to_vec();
        }
        depth_sum / cloud.len().max(1) as f64
    }

    /// The top face of the piece `cloud` (of mean depth `top_depth`) standing on `belt`; its
    /// inliers are written to `inliers`, whose buffer the returned top then holds.
    pub(in crate::measure) fn top(
        &self,
        cloud: &[Vector3<f64>],
        top_depth: f64,
        belt: &Plane,
        buffers: &mut RansacBuffers,
        inliers: &mut Vec<usize>,
    ) -> Result<Top, Reject> {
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
        let found = ransac::fit_plane_into(
            cloud,
            &params,
            |p| p.angle_deg(belt) < MAX_TOP_TILT_DEG,
            buffers,
            inliers,
        )
        .ok_or(Reject::new(Flags::NO_TOP))?;
        let plane = found.plane.facing(&Vector3::zeros());
        Ok(Top {
            tilt_deg: plane.angle_deg(belt),
            plane_offset_thickness_mm: belt.offset - plane.offset,
            inliers: std::mem::take(inliers),
        })
    }
}
