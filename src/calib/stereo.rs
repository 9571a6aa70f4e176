//! A camera pair: with both cameras' intrinsics fixed (each calibrated alone first), the
//! rotation and translation from the left (depth/IR) camera to the right (colour) camera, and
//! every view's left pose, by Levenberg–Marquardt over both images' residuals.

use super::camera::{CameraModel, Pose};
use super::lm::{BlockProblem, LmParams, minimise};
use super::mono::{Correspondences, residuals, rms};

/// A pair's calibration.
#[derive(Clone, Debug)]
pub struct StereoCalibration {
    /// Left-camera coordinates to right-camera coordinates.
    pub left_to_right: Pose,
    /// Board-to-left-camera pose of each view.
    pub left_poses: Vec<Pose>,
    /// RMS over every corner of both images, in pixels (OpenCV's `stereoCalibrate` figure).
    pub rms_px: f64,
    /// Corner observations used (left plus right).
    pub observations: usize,
}

struct StereoProblem<'a> {
    left: &'a [Correspondences],
    right: &'a [Correspondences],
    left_model: &'a CameraModel,
    right_model: &'a CameraModel,
}

impl BlockProblem for StereoProblem<'_> {
    fn block_len(&self) -> usize {
        6
    }

    fn residuals(&self, global: &[f64], block: usize, params: &[f64], out: &mut Vec<f64>) {
        let left_pose = Pose::from_params(params);
        let right_pose = left_pose.then(&Pose::from_params(global));
        for r in residuals(self.left_model, &left_pose, &self.left[block]) {
            out.extend(r);
        }
        for r in residuals(self.right_model, &right_pose, &self.right[block]) {
            out.extend(r);
        }
    }
}

/// The per-view relative poses' median (rotation vector and translation component-wise), the
/// robust start OpenCV also uses.
fn median_relative(left: &[Pose], right: &[Pose]) -> Pose {
    let relatives: Vec<[f64; 6]> = left
        .iter()
        .zip(right)
        .map(|(l, r)| {
            let rotation = r.rotation_matrix() * l.rotation_matrix().inverse();
            let translation = r.translation - rotation * l.translation;
            Pose::from_rotation(&rotation, translation).params()
        })
        .collect();
    let median: Vec<f64> = (0..6)
        .map(|k| {
            let mut values: Vec<f64> = relatives.iter().map(|p| p[k]).collect();
            values.sort_by(f64::total_cmp);
            values.get(values.len() / 2).copied().unwrap_or(0.0)
        })
        .collect();
    Pose::from_params(&median)
}

/// Calibrates the pair. `left_poses` and `right_poses` are the mono calibrations' view poses
/// (the start); views are matched by index.
pub fn calibrate(
    left: &[Correspondences],
    right: &[Correspondences],
    left_model: &CameraModel,
    right_model: &CameraModel,
    left_poses: &[Pose],
    right_poses: &[Pose],
) -> StereoCalibration {
    let start = median_relative(left_poses, right_poses);
    let problem = StereoProblem {
        left,
        right,
        left_model,
        right_model,
    };
    let solution = minimise(
        &problem,
        start.params().to_vec(),
        left_poses.iter().map(|p| p.params().to_vec()).collect(),
        &LmParams::default(),
    );
    let left_to_right = Pose::from_params(&solution.global);
    let left_poses: Vec<Pose> = solution
        .blocks
        .iter()
        .map(|b| Pose::from_params(b))
        .collect();
    summarise(
        left_to_right,
        left_poses,
        left,
        right,
        left_model,
        right_model,
    )
}

/// The figures of a pair's calibration on the given views.
pub fn summarise(
    left_to_right: Pose,
    left_poses: Vec<Pose>,
    left: &[Correspondences],
    right: &[Correspondences],
    left_model: &CameraModel,
    right_model: &CameraModel,
) -> StereoCalibration {
    let mut all = Vec::new();
    for ((pose, l), r) in left_poses.iter().zip(left).zip(right) {
        all.extend(residuals(left_model, pose, l));
        all.extend(residuals(right_model, &pose.then(&left_to_right), r));
    }
    StereoCalibration {
        left_to_right,
        rms_px: rms(all.iter().copied()),
        observations: all.len(),
        left_poses,
    }
}

/// The distance between the two optical centres, in the board's unit (|−Rᵀt| = |t|).
pub fn baseline(left_to_right: &Pose) -> f64 {
    left_to_right.translation.norm()
}
