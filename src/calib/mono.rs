//! One camera: Zhang's start refined by Levenberg–Marquardt over the free intrinsics and
//! distortion and every view's pose, with per-corner residuals and RMS in pixels.

use nalgebra::Vector3;

use super::camera::{CameraModel, PARAM_NAMES, Pose};
use super::lm::{BlockProblem, LmParams, minimise};
use super::zhang;

/// The board corners of one view: board-plane positions (mm) and where they are in the image.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Correspondences {
    /// Board-plane positions, z = 0.
    pub object: Vec<[f64; 2]>,
    /// Pixel positions, in the same order.
    pub image: Vec<[f64; 2]>,
}

impl Correspondences {
    /// Only the corners whose flag is set.
    pub fn subset(&self, keep: &[bool]) -> Self {
        let pick = |v: &[[f64; 2]]| {
            v.iter()
                .zip(keep)
                .filter(|(_, k)| **k)
                .map(|(p, _)| *p)
                .collect()
        };
        Self {
            object: pick(&self.object),
            image: pick(&self.image),
        }
    }
}

/// Which of the nine camera parameters (fx fy cx cy k1 k2 p1 p2 k3) the refinement moves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FreeParams(pub [bool; 9]);

impl Default for FreeParams {
    /// Everything free, as OpenCV's `calibrateCamera` does without flags.
    fn default() -> Self {
        Self([true; 9])
    }
}

impl FreeParams {
    /// From a list of the distortion coefficients to estimate (`k1,k2,p1,p2,k3`, or `none`);
    /// focal lengths and principal point are always free.
    pub fn with_distortion(list: &str) -> Result<Self, String> {
        let mut free = [true, true, true, true, false, false, false, false, false];
        if list.trim() == "none" {
            return Ok(Self(free));
        }
        for name in list.split(',').map(str::trim) {
            let index = PARAM_NAMES[4..]
                .iter()
                .position(|n| *n == name)
                .ok_or_else(|| {
                    format!("`{name}` is not a distortion coefficient (k1, k2, p1, p2, k3 or none)")
                })?;
            free[4 + index] = true;
        }
        Ok(Self(free))
    }
}

/// Why a calibration could not be made.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CalibError {
    /// Zhang's method needs three views of the plane at least.
    #[error("{0} usable views; calibration needs at least 3")]
    TooFewViews(usize),
    /// A view has too few corners for its pose.
    #[error("view {view} has {count} corners; at least 6 are needed")]
    TooFewCorners {
        /// Index of the view.
        view: usize,
        /// Corners it has.
        count: usize,
    },
    /// A view's corners do not determine a homography (all on a line, or repeated).
    #[error("view {0}: its corners do not determine a homography (collinear or repeated)")]
    Degenerate(usize),
}

/// One camera's calibration.
#[derive(Clone, Debug)]
pub struct MonoCalibration {
    /// The estimated camera.
    pub model: CameraModel,
    /// Board-to-camera pose of each view.
    pub poses: Vec<Pose>,
    /// RMS reprojection error over all corners used, in pixels (√(Σ|r|²/N), OpenCV's figure).
    pub rms_px: f64,
    /// RMS of each view.
    pub view_rms_px: Vec<f64>,
    /// Corners used.
    pub corners: usize,
}

/// Reprojection residuals (detected − projected) of a view's corners, in pixels.
pub fn residuals(model: &CameraModel, pose: &Pose, view: &Correspondences) -> Vec<[f64; 2]> {
    view.object
        .iter()
        .zip(&view.image)
        .map(|(o, i)| {
            let p = model.project(&pose.apply(&Vector3::new(o[0], o[1], 0.0)));
            [i[0] - p[0], i[1] - p[1]]
        })
        .collect()
}

/// √(Σ|r|²/N) over residual vectors; 0 for none.
pub fn rms(residuals: impl IntoIterator<Item = [f64; 2]>) -> f64 {
    let (sum, n) = residuals.into_iter().fold((0.0, 0usize), |(s, n), r| {
        (s + r[0] * r[0] + r[1] * r[1], n + 1)
    });
    if n == 0 { 0.0 } else { (sum / n as f64).sqrt() }
}

struct MonoProblem<'a> {
    views: &'a [Correspondences],
    base: [f64; 9],
    free: FreeParams,
}

impl MonoProblem<'_> {
    fn model(&self, global: &[f64]) -> CameraModel {
        let mut p = self.base;
        let mut it = global.iter();
        for (k, free) in self.free.0.iter().enumerate() {
            if *free && let Some(v) = it.next() {
                p[k] = *v;
            }
        }
        CameraModel::from_params(&p)
    }

    fn free_values(&self, model: &CameraModel) -> Vec<f64> {
        model
            .params()
            .iter()
            .zip(self.free.0)
            .filter(|(_, f)| *f)
            .map(|(v, _)| *v)
            .collect()
    }
}

impl BlockProblem for MonoProblem<'_> {
    fn block_len(&self) -> usize {
        6
    }

    fn residuals(&self, global: &[f64], block: usize, params: &[f64], out: &mut Vec<f64>) {
        let model = self.model(global);
        let pose = Pose::from_params(params);
        for r in residuals(&model, &pose, &self.views[block]) {
            out.extend(r);
        }
    }
}

/// Calibrates one camera from its views. `start` (a model and one pose per view) skips Zhang's
/// start, for recalibrations near a known solution; parameters not free keep `start`'s values
/// (or zero distortion without one).
pub fn calibrate(
    views: &[Correspondences],
    width: u32,
    height: u32,
    free: FreeParams,
    start: Option<(&CameraModel, &[Pose])>,
) -> Result<MonoCalibration, CalibError> {
    if views.len() < 3 {
        return Err(CalibError::TooFewViews(views.len()));
    }
    for (view, c) in views.iter().enumerate() {
        if c.image.len() < 6 {
            return Err(CalibError::TooFewCorners {
                view,
                count: c.image.len(),
            });
        }
    }
    let (model, poses) = match start {
        Some((model, poses)) if poses.len() == views.len() => (*model, poses.to_vec()),
        _ => {
            let homographies = views
                .iter()
                .enumerate()
                .map(|(v, c)| {
                    zhang::homography(&c.object, &c.image).ok_or(CalibError::Degenerate(v))
                })
                .collect::<Result<Vec<_>, _>>()?;
            let model = zhang::initial_intrinsics(&homographies, width, height);
            let poses = homographies
                .iter()
                .enumerate()
                .map(|(v, h)| {
                    zhang::pose_from_homography(h, &model).ok_or(CalibError::Degenerate(v))
                })
                .collect::<Result<Vec<_>, _>>()?;
            (model, poses)
        }
    };
    let problem = MonoProblem {
        views,
        base: model.params(),
        free,
    };
    let solution = minimise(
        &problem,
        problem.free_values(&model),
        poses.iter().map(|p| p.params().to_vec()).collect(),
        &LmParams::default(),
    );
    let model = problem.model(&solution.global);
    let poses: Vec<Pose> = solution
        .blocks
        .iter()
        .map(|b| Pose::from_params(b))
        .collect();
    Ok(summarise(model, poses, views))
}

/// The figures of a calibration on the given views.
pub fn summarise(
    model: CameraModel,
    poses: Vec<Pose>,
    views: &[Correspondences],
) -> MonoCalibration {
    let per_view: Vec<Vec<[f64; 2]>> = views
        .iter()
        .zip(&poses)
        .map(|(v, p)| residuals(&model, p, v))
        .collect();
    MonoCalibration {
        model,
        rms_px: rms(per_view.iter().flatten().copied()),
        view_rms_px: per_view.iter().map(|r| rms(r.iter().copied())).collect(),
        corners: per_view.iter().map(Vec::len).sum(),
        poses,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distortion_lists_parse() {
        assert_eq!(
            FreeParams::with_distortion("k1,k2").map(|f| f.0),
            Ok([true, true, true, true, true, true, false, false, false])
        );
        assert_eq!(
            FreeParams::with_distortion("none").map(|f| f.0[4..].iter().any(|b| *b)),
            Ok(false)
        );
        assert!(
            FreeParams::with_distortion("k4")
                .expect_err("no k4")
                .contains("`k4`")
        );
    }
}
