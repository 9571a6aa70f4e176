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

/// The whole manifest. It is read only through [`Manifest::parse`], which checks the colour
/// section's raw fields before they become a [`ColorModel`].
#[derive(Debug, Clone, PartialEq, Serialize)]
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
    #[serde(skip_serializing_if = "Option::is_none")]
    pub color: Option<ColorModel>,
    /// Free-form data, e.g. a synthetic scene's parameters and ground truth.
    #[serde(skip_serializing_if = "toml::Table::is_empty")]
    pub extra: toml::Table,
}

/// `session.toml` as read: the manifest with its `[color]` section still in the file's layout,
/// because a partly given colour pinhole must be named field by field before it is dropped.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ManifestFile {
    format: String,
    version: u32,
    device: DeviceInfo,
    depth: DepthModel,
    #[serde(default)]
    color: Option<ColorSection>,
    #[serde(default)]
    extra: toml::Table,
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

/// `[depth]`: the depth camera's pinhole model and its depth unit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(from = "DepthSection", into = "DepthSection")]
pub struct DepthModel {
    /// The pinhole model, with distortion when the manifest has one.
    pub intrinsics: Intrinsics,
    /// Millimetres per depth count.
    pub unit_mm: f64,
}

/// `[depth]` as the recording format lays it out: the unit sits between the centre and the
/// distortion, so the section cannot simply embed [`Intrinsics`]' own layout.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct DepthSection {
    width: u32,
    height: u32,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    unit_mm: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    distortion: Option<[f64; 5]>,
}

impl From<DepthSection> for DepthModel {
    fn from(section: DepthSection) -> Self {
        let DepthSection {
            width,
            height,
            fx,
            fy,
            cx,
            cy,
            unit_mm,
            distortion,
        } = section;
        Self {
            intrinsics: Intrinsics {
                width,
                height,
                fx,
                fy,
                cx,
                cy,
                distortion,
            },
            unit_mm,
        }
    }
}

impl From<DepthModel> for DepthSection {
    fn from(model: DepthModel) -> Self {
        let Intrinsics {
            width,
            height,
            fx,
            fy,
            cx,
            cy,
            distortion,
        } = model.intrinsics;
        Self {
            width,
            height,
            fx,
            fy,
            cx,
            cy,
            unit_mm: model.unit_mm,
            distortion,
        }
    }
}

/// `[color]`: the colour camera, either registered to depth or with its own pinhole model and
/// the depth→colour extrinsics.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(into = "ColorSection")]
pub struct ColorModel {
    /// Image width in pixels; the section's `width`, also when `intrinsics` is given.
    pub width: u32,
    /// Image height in pixels; the section's `height`, also when `intrinsics` is given.
    pub height: u32,
    /// True when colour pixels are already aligned to depth pixels.
    pub registered_to_depth: bool,
    /// The colour pinhole model of the same `width` × `height` image (required for
    /// unregistered colour); on disk its fields sit beside `width` and `height`.
    pub intrinsics: Option<Intrinsics>,
    /// Depth→colour rotation, row-major.
    pub rotation: Option<[f64; 9]>,
    /// Depth→colour translation in mm.
    pub translation_mm: Option<[f64; 3]>,
}

/// `[color]` as the recording format lays it out: every pinhole field optional on its own, so
/// validation can name the first one missing.
#[derive(Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ColorSection {
    width: u32,
    height: u32,
    registered_to_depth: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    fx: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    fy: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    cx: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    cy: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    distortion: Option<[f64; 5]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    rotation: Option<[f64; 9]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    translation_mm: Option<[f64; 3]>,
}

/// Applied after [`ColorSection::check`]: a pinhole given only in part (which that check lets
/// through for registered colour alone) has no [`Intrinsics`] and is dropped.
impl From<ColorSection> for ColorModel {
    fn from(section: ColorSection) -> Self {
        let ColorSection {
            width,
            height,
            registered_to_depth,
            fx,
            fy,
            cx,
            cy,
            distortion,
            rotation,
            translation_mm,
        } = section;
        let intrinsics = match (fx, fy, cx, cy) {
            (Some(fx), Some(fy), Some(cx), Some(cy)) => Some(Intrinsics {
                width,
                height,
                fx,
                fy,
                cx,
                cy,
                distortion,
            }),
            _ => None,
        };
        Self {
            width,
            height,
            registered_to_depth,
            intrinsics,
            rotation,
            translation_mm,
        }
    }
}

impl From<ColorModel> for ColorSection {
    fn from(model: ColorModel) -> Self {
        let pinhole = model.intrinsics;
        Self {
            width: model.width,
            height: model.height,
            registered_to_depth: model.registered_to_depth,
            fx: pinhole.map(|k| k.fx),
            fy: pinhole.map(|k| k.fy),
            cx: pinhole.map(|k| k.cx),
            cy: pinhole.map(|k| k.cy),
            distortion: pinhole.and_then(|k| k.distortion),
            rotation: model.rotation,
            translation_mm: model.translation_mm,
        }
    }
}

impl DepthModel {
    /// The manifest section for a camera model and depth unit.
    pub fn from_intrinsics(intrinsics: &Intrinsics, unit_mm: f64) -> Self {
        Self {
            intrinsics: *intrinsics,
            unit_mm,
        }
    }
}

/// Builds the error for one manifest field: its dotted key, what it must be, what was found.
type FieldError<'a> = dyn Fn(&str, &str, String) -> RecordingError + 'a;

/// Image sides the format accepts, pixels.
fn check_image_side(
    field: &str,
    value: u32,
    field_error: &FieldError,
) -> Result<(), RecordingError> {
    if value == 0 || value > 16384 {
        return Err(field_error(
            field,
            "must be 1…16384 pixels",
            value.to_string(),
        ));
    }
    Ok(())
}

impl DepthModel {
    fn check(&self, field_error: &FieldError) -> Result<(), RecordingError> {
        let k = &self.intrinsics;
        check_image_side("depth.width", k.width, field_error)?;
        check_image_side("depth.height", k.height, field_error)?;
        for (field, value) in [("depth.fx", k.fx), ("depth.fy", k.fy)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(field_error(
                    field,
                    "must be a positive focal length in pixels",
                    value.to_string(),
                ));
            }
        }
        for (field, value) in [("depth.cx", k.cx), ("depth.cy", k.cy)] {
            if !value.is_finite() {
                return Err(field_error(
                    field,
                    "must be a finite number of pixels",
                    value.to_string(),
                ));
            }
        }
        if !(self.unit_mm.is_finite() && self.unit_mm > 0.0) {
            return Err(field_error(
                "depth.unit_mm",
                "must be a positive number of millimetres per count (1.0 or 0.1)",
                self.unit_mm.to_string(),
            ));
        }
        if let Some(k) = k.distortion
            && k.iter().any(|c| !c.is_finite())
        {
            return Err(field_error(
                "depth.distortion",
                "must be five finite numbers",
                format!("{k:?}"),
            ));
        }
        Ok(())
    }
}

impl ColorSection {
    fn check(&self, depth: &Intrinsics, field_error: &FieldError) -> Result<(), RecordingError> {
        check_image_side("color.width", self.width, field_error)?;
        check_image_side("color.height", self.height, field_error)?;
        if self.registered_to_depth {
            if (self.width, self.height) != (depth.width, depth.height) {
                return Err(field_error(
                    "color.width",
                    &format!(
                        "registered colour must have the depth size {}×{}",
                        depth.width, depth.height
                    ),
                    format!("{}×{}", self.width, self.height),
                ));
            }
            return Ok(());
        }
        let required = [
            ("color.fx", self.fx.is_some()),
            ("color.fy", self.fy.is_some()),
            ("color.cx", self.cx.is_some()),
            ("color.cy", self.cy.is_some()),
            ("color.rotation", self.rotation.is_some()),
            ("color.translation_mm", self.translation_mm.is_some()),
        ];
        if let Some((field, _)) = required.iter().find(|(_, present)| !present) {
            return Err(field_error(
                field,
                "is required when color.registered_to_depth = false",
                "nothing".to_owned(),
            ));
        }
        Ok(())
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
        let file: ManifestFile =
            toml::from_str(text).map_err(|err| RecordingError::ManifestSyntax {
                path: path.to_owned(),
                message: err.to_string().trim_end().to_owned(),
            })?;
        let color_section = file.color;
        let manifest = Self {
            format: file.format,
            version: file.version,
            device: file.device,
            depth: file.depth,
            color: color_section.map(ColorModel::from),
            extra: file.extra,
        };
        manifest.validate_with_color(color_section.as_ref(), path)?;
        Ok(manifest)
    }

    /// Checks every value the schema alone cannot.
    pub fn validate(&self, path: &Path) -> Result<(), RecordingError> {
        let color_section = self.color.map(ColorSection::from);
        self.validate_with_color(color_section.as_ref(), path)
    }

    /// [`Manifest::validate`] with the colour section as the file lays it out.
    fn validate_with_color(
        &self,
        color: Option<&ColorSection>,
        path: &Path,
    ) -> Result<(), RecordingError> {
        let field_error =
            |field: &str, expected: &str, found: String| RecordingError::ManifestField {
                path: path.to_owned(),
                field: field.to_owned(),
                expected: expected.to_owned(),
                found,
            };
        self.check_format_keys(&field_error)?;
        self.depth.check(&field_error)?;
        if let Some(color) = color {
            color.check(&self.depth.intrinsics, &field_error)?;
        }
        Ok(())
    }

    fn check_format_keys(&self, field_error: &FieldError) -> Result<(), RecordingError> {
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
        Ok(())
    }

    /// The manifest as TOML text.
    pub fn to_toml(&self) -> Result<String, toml::ser::Error> {
        toml::to_string(self)
    }
}
