//! The calibration file (TOML) `calibrate` writes and `measure` and `run` read: each camera's
//! intrinsics and distortion, the depth→colour transform, the retention chosen and every error.
//! The same structure is the `--json` summary.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::camera::{CameraModel, Pose};
use crate::frame::Intrinsics;
use crate::recording::intrinsics_problem;
use crate::toml_file::{ConfigError, InputKind, QUOTE_CHARS, load_toml_as, quote_prefix};

/// The file's format tag.
pub const FORMAT: &str = "treadgauge-calibration";

/// A whole calibration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationFile {
    /// Always [`FORMAT`], so a wrong file is refused by name.
    pub format: String,
    /// Format version, 1.
    pub version: u32,
    /// The board, `COLSxROWS` inner corners.
    pub board: String,
    /// Side of a square, mm; the unit of `translation`.
    pub square_mm: f64,
    /// Views (images, or pairs) the board was found in.
    pub views: usize,
    /// Corners per camera over all views.
    pub corners: usize,
    /// The depth/IR camera (the left of a pair).
    pub left: CameraSection,
    /// The colour camera, for pairs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub right: Option<CameraSection>,
    /// Depth/IR camera coordinates → colour camera coordinates, for pairs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stereo: Option<StereoSection>,
    /// The corner retention applied.
    pub retention: RetentionSection,
}

/// One camera: its pinhole model and how well it fits the corners.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(from = "CameraFields", into = "CameraFields")]
pub struct CameraSection {
    /// The calibrated model at the image size it is for; no distortion is written as zeros.
    pub intrinsics: Intrinsics,
    /// RMS reprojection error on the corners used, px.
    pub rms_px: f64,
}

/// A camera as the file lays it out: `dist` is always five numbers (zeros for none), in
/// OpenCV's order and model, so the section cannot embed [`Intrinsics`]' own layout.
#[derive(Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraFields {
    width: u32,
    height: u32,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    dist: [f64; 5],
    rms_px: f64,
}

impl From<CameraFields> for CameraSection {
    fn from(fields: CameraFields) -> Self {
        let model = CameraModel {
            fx: fields.fx,
            fy: fields.fy,
            cx: fields.cx,
            cy: fields.cy,
            dist: fields.dist,
        };
        Self {
            intrinsics: model.intrinsics(fields.width, fields.height),
            rms_px: fields.rms_px,
        }
    }
}

impl From<CameraSection> for CameraFields {
    fn from(section: CameraSection) -> Self {
        let CameraModel {
            fx,
            fy,
            cx,
            cy,
            dist,
        } = CameraModel::from_intrinsics(&section.intrinsics);
        Self {
            width: section.intrinsics.width,
            height: section.intrinsics.height,
            fx,
            fy,
            cx,
            cy,
            dist,
            rms_px: section.rms_px,
        }
    }
}

/// The pair's transform.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StereoSection {
    /// RMS over both images' corners with intrinsics fixed, px.
    pub rms_px: f64,
    /// Rotation matrix, rows, depth → colour.
    pub rotation: [[f64; 3]; 3],
    /// The same rotation as a rotation vector (axis × angle, rad).
    pub rotation_vector: [f64; 3],
    /// Translation depth → colour, mm (the board's unit).
    pub translation: [f64; 3],
    /// Distance between the optical centres, mm.
    pub baseline_mm: f64,
}

/// What retention did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RetentionSection {
    /// `nsga`, `scan` or `off`.
    pub mode: String,
    /// The figure r was chosen by: `inliers` or `kept`.
    pub selection: String,
    /// The retention rate used.
    pub r: f64,
    /// Corners dropped (from each camera).
    pub dropped: usize,
    /// Corners the full calibration marked as gross errors.
    pub gross_errors: usize,
    /// The depth/IR camera's RMS on the kept corners (the paper's figure), px.
    pub rms_kept_px: f64,
    /// Its RMS on all corners, px.
    pub rms_all_px: f64,
    /// Its RMS on all corners but the gross errors (the selection figure), px.
    pub rms_inliers_px: f64,
    /// The pair's RMS on kept corners, px.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stereo_rms_kept_px: Option<f64>,
    /// The pair's RMS on all corners, px.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stereo_rms_all_px: Option<f64>,
    /// The pair's RMS on all corners but the gross errors, px.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stereo_rms_inliers_px: Option<f64>,
}

impl CalibrationFile {
    /// Reads and checks a calibration file; errors name the file, line and field.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let file: Self = load_toml_as(path, InputKind::Calibration)?;
        if file.format != FORMAT || file.version != 1 {
            return Err(ConfigError::Invalid {
                path: path.to_owned(),
                message: format!(
                    "`format` / `version` are \"{}\" / {}; a treadgauge calibration is \"{FORMAT}\" / 1",
                    quote_prefix(&file.format, QUOTE_CHARS),
                    file.version
                ),
            });
        }
        let cameras =
            std::iter::once(("left", &file.left)).chain(file.right.as_ref().map(|r| ("right", r)));
        for (name, cam) in cameras {
            let k = &cam.intrinsics;
            if !(k.fx > 0.0 && k.fy > 0.0 && k.width > 0 && k.height > 0)
                || k.distortion
                    .is_some_and(|dist| dist.iter().any(|c| !c.is_finite()))
            {
                return Err(ConfigError::Invalid {
                    path: path.to_owned(),
                    message: format!(
                        "[{name}]: fx, fy, width and height must be positive and dist finite"
                    ),
                });
            }
            // The ranges a recording's manifest has, so a calibration cannot bring in what a
            // manifest may not (a focal length of 1e-300, a principal point at 1e12).
            if let Some(problem) = intrinsics_problem(name, k) {
                return Err(ConfigError::Invalid {
                    path: path.to_owned(),
                    message: problem,
                });
            }
        }
        Ok(file)
    }

    /// The depth camera's model for frames shaped like `recording`'s, or an error naming the
    /// file when the calibration was made at another image size.
    pub fn depth_intrinsics(
        &self,
        path: &Path,
        recording: &Intrinsics,
    ) -> Result<Intrinsics, ConfigError> {
        let left = &self.left.intrinsics;
        if (left.width, left.height) != (recording.width, recording.height) {
            return Err(ConfigError::Invalid {
                path: path.to_owned(),
                message: format!(
                    "[left] is calibrated for {}x{} images, but the depth frames are {}x{}",
                    left.width, left.height, recording.width, recording.height
                ),
            });
        }
        Ok(*left)
    }

    /// The colour camera and the depth→colour transform, for
    /// [`super::align::align_color_to_depth`]; `None` for a one-camera calibration.
    pub fn color_alignment(&self) -> Option<(CameraModel, Pose)> {
        let (right, stereo) = (self.right.as_ref()?, self.stereo.as_ref()?);
        let model = CameraModel::from_intrinsics(&right.intrinsics);
        let pose = Pose {
            rotation: nalgebra::Vector3::from(stereo.rotation_vector),
            translation: nalgebra::Vector3::from(stereo.translation),
        };
        Some((model, pose))
    }

    /// Writes the file with a header comment.
    pub fn save(&self, path: &Path) -> std::io::Result<()> {
        let body = toml::to_string(self).map_err(std::io::Error::other)?;
        std::fs::write(
            path,
            format!(
                "# treadgauge calibration: written by `treadgauge calibrate`. The [left] camera is\n\
                 # the depth/IR one, used for deprojection; [stereo] maps it into the colour camera.\n\
                 {body}"
            ),
        )
    }
}
