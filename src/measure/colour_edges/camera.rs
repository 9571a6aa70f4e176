//! The colour camera as measuring sees it: its pinhole with distortion and the depth→colour
//! pose, to project depth-frame points into the colour image and to cast a colour pixel's ray
//! back onto a plane of the depth frame.

use nalgebra::{Matrix3, Vector2, Vector3};

use crate::frame::Intrinsics;
use crate::measure::deproject::{distort, undistort};

/// A colour camera: `x_colour = rotation · x_depth + translation` (mm), then its pinhole.
#[derive(Debug, Clone, PartialEq)]
pub struct ColourCamera {
    intrinsics: Intrinsics,
    rotation: Matrix3<f64>,
    translation: Vector3<f64>,
    /// The camera's centre in the depth frame.
    centre: Vector3<f64>,
    /// Its transfer curve undone: R + G + B → linear light (see `sampling.rs`).
    pub(super) linear: Vec<f64>,
}

impl ColourCamera {
    /// A camera with its own pinhole and the depth→colour pose (`rotation` row-major);
    /// `None` when the rotation is not one (det ≈ 1, orthonormal to 1e-3).
    pub fn new(
        intrinsics: Intrinsics,
        rotation: [f64; 9],
        translation_mm: [f64; 3],
    ) -> Option<Self> {
        let r = Matrix3::from_row_slice(&rotation);
        let orthonormal = (r * r.transpose() - Matrix3::identity()).abs().max() < 1e-3;
        if !orthonormal || (r.determinant() - 1.0).abs() > 1e-3 {
            return None;
        }
        let t = Vector3::from(translation_mm);
        Some(Self {
            intrinsics,
            rotation: r,
            translation: t,
            centre: -(r.transpose() * t),
            linear: super::sampling::linear_table(),
        })
    }

    /// Colour registered to depth: the depth camera's own pinhole and no offset.
    pub fn registered(depth: &Intrinsics) -> Self {
        Self {
            intrinsics: *depth,
            rotation: Matrix3::identity(),
            translation: Vector3::zeros(),
            centre: Vector3::zeros(),
            linear: super::sampling::linear_table(),
        }
    }

    /// The camera a recording's `[color]` describes, from its parts: registered colour takes
    /// the depth camera's pinhole (`None` when its size is not depth's); unregistered colour
    /// needs its pinhole, rotation and translation (`None` when one is missing or the
    /// rotation is not one).
    pub fn from_parts(
        registered: bool,
        size: (u32, u32),
        intrinsics: Option<Intrinsics>,
        rotation: Option<[f64; 9]>,
        translation_mm: Option<[f64; 3]>,
        depth: &Intrinsics,
    ) -> Option<Self> {
        if registered {
            return (size == (depth.width, depth.height)).then(|| Self::registered(depth));
        }
        Self::new(intrinsics?, rotation?, translation_mm?)
    }

    /// The pinhole model.
    pub fn intrinsics(&self) -> &Intrinsics {
        &self.intrinsics
    }

    /// The camera's centre in the depth frame, mm.
    pub fn centre(&self) -> Vector3<f64> {
        self.centre
    }

    /// The colour pixel a depth-frame point images to; `None` behind the camera.
    pub fn project(&self, p: &Vector3<f64>) -> Option<Vector2<f64>> {
        let q = self.rotation * p + self.translation;
        if q.z <= 1e-6 {
            return None;
        }
        let (x, y) = distort(&self.intrinsics, q.x / q.z, q.y / q.z);
        Some(Vector2::new(
            self.intrinsics.fx * x + self.intrinsics.cx,
            self.intrinsics.fy * y + self.intrinsics.cy,
        ))
    }

    /// Where the ray of colour pixel `m` meets the plane `normal · p = level` (depth frame).
    pub fn cast_onto(
        &self,
        m: &Vector2<f64>,
        normal: &Vector3<f64>,
        level: f64,
    ) -> Option<Vector3<f64>> {
        let [x, y] = undistort(&self.intrinsics, m.x, m.y);
        let dir = self.rotation.transpose() * Vector3::new(x, y, 1.0);
        let along = normal.dot(&dir);
        if along.abs() < 1e-12 {
            return None;
        }
        let s = (level - normal.dot(&self.centre)) / along;
        (s > 0.0).then(|| self.centre + dir * s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_projected_point_casts_back_onto_its_plane() {
        let mut k = Intrinsics::from_horizontal_fov(1280, 720, 66.0);
        k.distortion = Some([0.1, -0.2, 0.001, -0.001, 0.05]);
        let (s, c) = 0.01f64.sin_cos();
        let camera =
            ColourCamera::new(k, [c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0], [-25.0, 0.5, 1.0])
                .expect("a rotation");
        let p = Vector3::new(80.0, -40.0, 650.0);
        let m = camera.project(&p).expect("in front");
        let back = camera
            .cast_onto(&m, &Vector3::new(0.0, 0.0, 1.0), 650.0)
            .expect("meets the plane");
        assert!((back - p).norm() < 1e-4, "{back:?}");
        assert!(
            ColourCamera::new(k, [2.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0], [0.0; 3]).is_none()
        );
    }
}
