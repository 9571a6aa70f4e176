//! Teaching the belt: empty-belt frames of a recording, their belt points, one plane fit and a
//! downsampled cloud.

use std::path::{Path, PathBuf};

use nalgebra::Vector3;

use super::{BeltReference, REFERENCE_VERSION};
use crate::measure::plane::Plane;
use crate::measure::{MeasureConfig, Measurer};
use crate::recording::Recording;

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
        recording: PathBuf,
        /// Frames found.
        found: u32,
        /// Frames looked at.
        looked: u32,
        /// Frames asked for.
        wanted: u32,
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
