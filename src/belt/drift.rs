//! The drift watch: the current belt aligned to the taught cloud with ICP, judged by the tilt
//! and height change a bumped or sagging camera makes.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::measure::icp::{IcpParams, icp};
use crate::measure::plane::Plane;

/// Limits of the drift watch.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriftConfig {
    /// Largest rotation of the belt against its reference, degrees.
    #[serde(default = "default_max_angle_deg")]
    pub max_angle_deg: f64,
    /// Largest shift of the belt along its normal, mm.
    #[serde(default = "default_max_shift_mm")]
    pub max_shift_mm: f64,
    /// Check every this many measured frames.
    #[serde(default = "default_every_frames")]
    pub every_frames: u64,
}

fn default_max_angle_deg() -> f64 {
    0.25
}
fn default_max_shift_mm() -> f64 {
    3.0
}
fn default_every_frames() -> u64 {
    5
}

impl Default for DriftConfig {
    fn default() -> Self {
        Self {
            max_angle_deg: default_max_angle_deg(),
            max_shift_mm: default_max_shift_mm(),
            every_frames: default_every_frames(),
        }
    }
}

/// One drift check.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriftReading {
    /// Tilt of the current belt's normal against the reference's, degrees.
    pub angle_deg: f64,
    /// Shift along the reference normal, mm.
    pub shift_mm: f64,
    /// ICP's RMSE, mm.
    pub rmse_mm: f64,
    /// Outside the limits (or too few points found a partner within reach).
    pub out_of_spec: bool,
}

/// Aligns the current belt points to the reference with ICP and judges the motion. On a plane,
/// ICP cannot see sliding within it; tilt and height are what it measures, and what a bumped or
/// sagging camera changes.
pub fn check_drift(
    current: &[Vector3<f64>],
    reference: &[Vector3<f64>],
    plane: &Plane,
    limits: &DriftConfig,
) -> DriftReading {
    let result = icp(
        current,
        reference,
        &IcpParams {
            max_distance: 30.0,
            max_iterations: 40,
            tolerance: 1e-4,
            min_inlier_share: 0.3,
        },
    );
    // Only the tilt of the normal and the move along it are observable on a plane; the turn
    // about the normal and the slide within the plane are not, and are left out.
    let n = plane.normal;
    let angle_deg = (result.rotation * n)
        .dot(&n)
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees();
    let foot = -plane.offset * n;
    let shift_mm = n
        .dot(&(result.rotation * foot + result.translation - foot))
        .abs();
    DriftReading {
        angle_deg,
        shift_mm,
        rmse_mm: result.rmse,
        // On a plane ICP keeps sliding within it, slowly: the iteration cap is no failure, too
        // few correspondences is (the belt moved out of reach).
        out_of_spec: result.inlier_share < 0.3
            || angle_deg > limits.max_angle_deg
            || shift_mm > limits.max_shift_mm,
    }
}
