//! `session.toml`: the schema of recording-format version 1, parsed strictly (unknown keys are
//! errors everywhere but `[extra]`) and checked field by field after parsing.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::RecordingError;
use crate::frame::Intrinsics;

/// The exact value of the `format` key.
pub const FORMAT_NAME: &str = "treadgauge-recording";
/// The one version this reader understands.
pub const FORMAT_VERSION: u32 = 1;

/// The whole manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Must be `treadgauge-recording`; guards against pointing the reader at another dataset.
    pub format: String,
    /// Format version, 1.
    pub version: u32,
    /// Which camera made the recording.
    pub device: DeviceInfo,
    /// The depth camera's pinhole model and depth unit.
    pub depth: DepthModel,
    /// Colour images, when the recording has them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub color: Option<ColorModel>,
    /// Free-form data, e.g. a synthetic scene's parameters and ground truth.
    #[serde(default, skip_serializing_if = "toml::Table::is_empty")]
    pub extra: toml::Table,
}

/// `[device]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeviceInfo {
    /// Free text; "synthetic" for generated scenes.
    pub model: String,
    /// Serial number, when known; lets a line engineer tie a recording to a camera.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub serial: String,
    /// RFC 3339 creation time, when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub created: Option<toml::value::Datetime>,
}

/// `[depth]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DepthModel {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Focal length x, pixels.
    pub fx: f64,
    /// Focal length y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
    /// Millimetres per depth count.
    pub unit_mm: f64,
    /// `[k1, k2, p1, p2, k3]`; absent means none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distortion: Option<[f64; 5]>,
}

/// `[color]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColorModel {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// True when colour pixels are already aligned to depth pixels.
    pub registered_to_depth: bool,
    /// Focal length x, pixels (unregistered colour only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fx: Option<f64>,
    /// Focal length y, pixels (unregistered colour only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fy: Option<f64>,
    /// Principal point x, pixels (unregistered colour only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cx: Option<f64>,
    /// Principal point y, pixels (unregistered colour only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cy: Option<f64>,
    /// Colour lens distortion, OpenCV order.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distortion: Option<[f64; 5]>,
    /// Depth→colour rotation, row-major.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation: Option<[f64; 9]>,
    /// Depth→colour translation in mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub translation_mm: Option<[f64; 3]>,
}

impl DepthModel {
    /// The pinhole model as the measuring code wants it.
    pub fn intrinsics(&self) -> Intrinsics {
        Intrinsics {
            width: self.width,
            height: self.height,
            fx: self.fx,
            fy: self.fy,
            cx: self.cx,
            cy: self.cy,
            distortion: self.distortion,
        }
    }

    /// The manifest section for a camera model and depth unit.
    pub fn from_intrinsics(intrinsics: &Intrinsics, unit_mm: f64) -> Self {
        Self {
            width: intrinsics.width,
            height: intrinsics.height,
            fx: intrinsics.fx,
            fy: intrinsics.fy,
            cx: intrinsics.cx,
            cy: intrinsics.cy,
            unit_mm,
            distortion: intrinsics.distortion,
        }
    }
}

impl Manifest {
    /// A manifest with the fixed format keys, for a writer to fill in.
    pub fn new(device: DeviceInfo, depth: DepthModel) -> Self {
        Self {
            format: FORMAT_NAME.to_owned(),
            version: FORMAT_VERSION,
            device,
            depth,
            color: None,
            extra: toml::Table::new(),
        }
    }

    /// Parses and validates manifest text; `path` only names the file in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self, RecordingError> {
        let manifest: Manifest =
            toml::from_str(text).map_err(|err| RecordingError::ManifestSyntax {
                path: path.to_owned(),
                message: err.to_string().trim_end().to_owned(),
            })?;
        manifest.validate(path)?;
        Ok(manifest)
    }

    /// Checks every value the schema alone cannot.
    pub fn validate(&self, path: &Path) -> Result<(), RecordingError> {
        let field_error =
            |field: &str, expected: &str, found: String| RecordingError::ManifestField {
                path: path.to_owned(),
                field: field.to_owned(),
                expected: expected.to_owned(),
                found,
            };
        if self.format != FORMAT_NAME {
            return Err(field_error(
                "format",
                &format!("must be exactly \"{FORMAT_NAME}\""),
                format!("\"{}\"", self.format),
            ));
        }
        if self.version != FORMAT_VERSION {
            return Err(field_error(
                "version",
                &format!("this reader understands version {FORMAT_VERSION}"),
                self.version.to_string(),
            ));
        }
        let depth = &self.depth;
        for (field, value) in [("depth.width", depth.width), ("depth.height", depth.height)] {
            if value == 0 || value > 16384 {
                return Err(field_error(
                    field,
                    "must be 1…16384 pixels",
                    value.to_string(),
                ));
            }
        }
        for (field, value) in [("depth.fx", depth.fx), ("depth.fy", depth.fy)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(field_error(
                    field,
                    "must be a positive focal length in pixels",
                    value.to_string(),
                ));
            }
        }
        for (field, value) in [("depth.cx", depth.cx), ("depth.cy", depth.cy)] {
            if !value.is_finite() {
                return Err(field_error(
                    field,
                    "must be a finite number of pixels",
                    value.to_string(),
                ));
            }
        }
        if !(depth.unit_mm.is_finite() && depth.unit_mm > 0.0) {
            return Err(field_error(
                "depth.unit_mm",
                "must be a positive number of millimetres per count (1.0 or 0.1)",
                depth.unit_mm.to_string(),
            ));
        }
        if let Some(k) = depth.distortion
            && k.iter().any(|c| !c.is_finite())
        {
            return Err(field_error(
                "depth.distortion",
                "must be five finite numbers",
                format!("{k:?}"),
            ));
        }
        if let Some(color) = &self.color {
            for (field, value) in [("color.width", color.width), ("color.height", color.height)] {
                if value == 0 || value > 16384 {
                    return Err(field_error(
                        field,
                        "must be 1…16384 pixels",
                        value.to_string(),
                    ));
                }
            }
            if color.registered_to_depth {
                if (color.width, color.height) != (depth.width, depth.height) {
                    return Err(field_error(
                        "color.width",
                        &format!(
                            "registered colour must have the depth size {}×{}",
                            depth.width, depth.height
                        ),
                        format!("{}×{}", color.width, color.height),
                    ));
                }
            } else {
                let required = [
                    ("color.fx", color.fx.is_some()),
                    ("color.fy", color.fy.is_some()),
                    ("color.cx", color.cx.is_some()),
                    ("color.cy", color.cy.is_some()),
                    ("color.rotation", color.rotation.is_some()),
                    ("color.translation_mm", color.translation_mm.is_some()),
                ];
                if let Some((field, _)) = required.iter().find(|(_, present)| !present) {
                    return Err(field_error(
                        field,
                        "is required when color.registered_to_depth = false",
                        "nothing".to_owned(),
                    ));
                }
            }
        }
        Ok(())
    }

    /// The manifest as TOML text.
    pub fn to_toml(&self) -> Result<String, toml::ser::Error> {
        toml::to_string(self)
    }
}
