//! The taught belt: `treadgauge teach-belt` captures empty-belt frames and stores a versioned
//! reference (the belt plane and a downsampled belt cloud, with the date, the calibration it was
//! taken with and the frame count). Measurement uses the taught plane as its belt; the drift
//! watch aligns the current belt to the reference cloud with ICP.

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::measure::icp::{IcpParams, icp};
use crate::measure::plane::Plane;
use crate::measure::{MeasureConfig, Measurer};
use crate::recording::Recording;
use crate::toml_file::ConfigError;

/// Format version of the reference file.
pub const REFERENCE_VERSION: u32 = 1;

/// A taught belt.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BeltReference {
    /// Format version, 1.
    pub version: u32,
    /// When it was taught, RFC 3339 UTC.
    pub created: String,
    /// The calibration in force when it was taught ("none" before calibration exists).
    pub calibration: String,
    /// Empty-belt frames it rests on.
    pub frames: u32,
    /// The belt plane `[a, b, c, d]`, camera frame, mm, normal towards the camera.
    pub plane: [f64; 4],
    /// A downsampled belt cloud, mm.
    pub cloud: Vec<[f64; 3]>,
}

impl BeltReference {
    /// Reads and checks a reference file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let reference: BeltReference = crate::toml_file::load_toml(path)?;
        let invalid = |message: String| ConfigError::Invalid {
            path: path.to_owned(),
            message,
        };
        if reference.version != REFERENCE_VERSION {
            return Err(invalid(format!(
                "version: this reader understands {REFERENCE_VERSION}, found {}",
                reference.version
            )));
        }
        let [a, b, c, _] = reference.plane;
        let norm_sq = a * a + b * b + c * c;
        if norm_sq.is_nan() || norm_sq <= 0.5 || reference.cloud.len() < 100 {
            return Err(invalid(
                "plane must have a unit normal and cloud at least 100 points".into(),
            ));
        }
        Ok(reference)
    }

    /// The cloud as vectors.
    pub fn points(&self) -> Vec<Vector3<f64>> {
        self.cloud
            .iter()
            .map(|&[x, y, z]| Vector3::new(x, y, z))
            .collect()
    }
}

/// What `teach-belt` could not do.
#[derive(Debug, thiserror::Error)]
pub enum TeachError {
    /// Reading the recording failed.
    #[error(transparent)]
    Recording(#[from] crate::recording::RecordingError),
    /// The measuring configuration is unusable.
    #[error(transparent)]
    Measure(#[from] crate::measure::MeasureConfigError),
    /// Not enough empty-belt frames.
    #[error("{}: only {found} empty-belt frames among the first {looked} (need {wanted})", recording.display())]
    TooFewFrames {
        /// The recording.
        recording: PathBuf,
        /// Frames found.
        found: u32,
        /// Frames looked at.
        looked: u32,
        /// Frames asked for.
        wanted: u32,
    },
    /// Writing the reference failed.
    #[error("{}: {message}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
}

/// Teaches the belt from the first `frames` empty-belt frames of a recording.
pub fn teach(
    recording: &Path,
    config: &MeasureConfig,
    frames: u32,
) -> Result<BeltReference, TeachError> {
    let rec = Recording::open(recording)?;
    let mut measurer = Measurer::new(
        &rec.intrinsics(),
        MeasureConfig {
            belt_plane: None,
            ..config.clone()
        },
    )?;
    let mut points: Vec<Vector3<f64>> = Vec::new();
    let (mut used, mut looked) = (0u32, 0u32);
    for frame in rec.frames()? {
        let frame = frame?;
        looked += 1;
        let m = measurer.measure(&frame.depth);
        if !m.regions.is_empty() {
            continue;
        }
        if let Some((_, inliers)) = measurer.belt_sample(&frame.depth) {
            points.extend(inliers);
            used += 1;
        }
        if used >= frames {
            break;
        }
    }
    if used < frames.max(1) {
        return Err(TeachError::TooFewFrames {
            recording: recording.to_owned(),
            found: used,
            looked,
            wanted: frames,
        });
    }
    let plane = Plane::fit(points.iter().copied())
        .map(|f| f.plane.facing(&Vector3::zeros()))
        .ok_or_else(|| TeachError::TooFewFrames {
            recording: recording.to_owned(),
            found: 0,
            looked,
            wanted: frames,
        })?;
    let stride = (points.len() / 5000).max(1);
    Ok(BeltReference {
        version: REFERENCE_VERSION,
        created: jiff::Timestamp::now().to_string(),
        calibration: "none".to_owned(),
        frames: used,
        plane: plane.to_coefficients(),
        cloud: points
            .iter()
            .step_by(stride)
            .map(|p| [p.x, p.y, p.z])
            .collect(),
    })
}

/// Writes a reference file.
pub fn write_reference(path: &Path, reference: &BeltReference) -> Result<(), TeachError> {
    let text = toml::to_string(reference).map_err(|e| TeachError::Write {
        path: path.to_owned(),
        message: e.to_string(),
    })?;
    std::fs::write(
        path,
        format!(
            "# treadgauge belt reference, taught from {} empty-belt frames\n{text}",
            reference.frames
        ),
    )
    .map_err(|e| TeachError::Write {
        path: path.to_owned(),
        message: e.to_string(),
    })
}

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
