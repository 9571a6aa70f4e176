//! The reference file `teach-belt` writes and the daemon reads: versioned TOML with the belt
//! plane and a downsampled belt cloud.

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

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
        let reference: BeltReference =
            crate::toml_file::load_toml_as(path, crate::toml_file::InputKind::BeltReference)?;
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

/// Writing the reference failed.
#[derive(Debug, thiserror::Error)]
#[error("{}: {message}", path.display())]
pub struct ReferenceWriteError {
    /// The file.
    pub path: PathBuf,
    /// Why.
    pub message: String,
}

/// Writes a reference file.
pub fn write_reference(path: &Path, reference: &BeltReference) -> Result<(), ReferenceWriteError> {
    let text = toml::to_string(reference).map_err(|e| ReferenceWriteError {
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
    .map_err(|e| ReferenceWriteError {
        path: path.to_owned(),
        message: e.to_string(),
    })
}
