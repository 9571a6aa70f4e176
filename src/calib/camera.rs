//! The camera model calibration estimates: pinhole with OpenCV's five distortion coefficients
//! (k1, k2, p1, p2, k3), and a rigid pose as a rotation vector and a translation.

use nalgebra::{Rotation3, Vector3};

use crate::frame::Intrinsics;

/// Intrinsics and distortion of one camera, in pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraModel {
    /// Focal length along x.
    pub fx: f64,
    /// Focal length along y.
    pub fy: f64,
    /// Principal point x.
    pub cx: f64,
    /// Principal point y.
    pub cy: f64,
    /// k1, k2, p1, p2, k3 as OpenCV orders them.
    pub dist: [f64; 5],
}

impl CameraModel {
    /// The nine parameters in the order [`Self::from_params`] reads them.
    pub fn params(&self) -> [f64; 9] {
        let [k1, k2, p1, p2, k3] = self.dist;
        [self.fx, self.fy, self.cx, self.cy, k1, k2, p1, p2, k3]
    }

    /// The inverse of [`Self::params`].
    pub fn from_params(p: &[f64; 9]) -> Self {
        Self {
            fx: p[0],
            fy: p[1],
            cx: p[2],
            cy: p[3],
            dist: [p[4], p[5], p[6], p[7], p[8]],
        }
    }

    /// The model at an image size, in the form deprojection takes; all-zero coefficients are
    /// an ideal pinhole, so deprojection skips undistorting.
    pub fn intrinsics(&self, width: u32, height: u32) -> Intrinsics {
        Intrinsics {
            width,
            height,
            fx: self.fx,
            fy: self.fy,
            cx: self.cx,
            cy: self.cy,
            distortion: Some(self.dist).filter(|dist| dist.iter().any(|k| *k != 0.0)),
        }
    }

    /// The inverse of [`Self::intrinsics`]: the image size dropped, no distortion as zeros.
    pub fn from_intrinsics(intrinsics: &Intrinsics) -> Self {
        Self {
            fx: intrinsics.fx,
            fy: intrinsics.fy,
            cx: intrinsics.cx,
            cy: intrinsics.cy,
            dist: intrinsics.distortion.unwrap_or_default(),
        }
    }

    /// Pixel position of a point in camera coordinates (z forward).
    pub fn project(&self, p: &Vector3<f64>) -> [f64; 2] {
        let (xd, yd) = crate::measure::deproject::distort_with(&self.dist, p.x / p.z, p.y / p.z);
        [self.fx * xd + self.cx, self.fy * yd + self.cy]
    }
}

/// Names of the nine camera parameters, for options and reports.
pub const PARAM_NAMES: [&str; 9] = ["fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"];

/// A rigid transform from board (or left camera) coordinates into a camera's coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Rotation vector (axis × angle in radians), the minimal form the optimiser moves.
    pub rotation: Vector3<f64>,
    /// Translation, in the board's unit (millimetres).
    pub translation: Vector3<f64>,
}

impl Pose {
    /// The six parameters: rotation vector then translation.
    pub fn params(&self) -> [f64; 6] {
        let (r, t) = (self.rotation, self.translation);
        [r.x, r.y, r.z, t.x, t.y, t.z]
    }

    /// The inverse of [`Self::params`].
    pub fn from_params(p: &[f64]) -> Self {
        Self {
            rotation: Vector3::new(p[0], p[1], p[2]),
            translation: Vector3::new(p[3], p[4], p[5]),
        }
    }

    /// From a rotation matrix and a translation.
    pub fn from_rotation(rotation: &Rotation3<f64>, translation: Vector3<f64>) -> Self {
        Self {
            rotation: rotation.scaled_axis(),
            translation,
        }
    }

    /// The rotation as a matrix.
    pub fn rotation_matrix(&self) -> Rotation3<f64> {
        Rotation3::from_scaled_axis(self.rotation)
    }

    /// Applies the transform to a point.
    pub fn apply(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation_matrix() * p + self.translation
    }

    /// `other ∘ self`: first this transform, then `other`.
    pub fn then(&self, other: &Pose) -> Pose {
        let rotation = other.rotation_matrix() * self.rotation_matrix();
        Pose::from_rotation(
            &rotation,
            other.rotation_matrix() * self.translation + other.translation,
        )
    }
}
