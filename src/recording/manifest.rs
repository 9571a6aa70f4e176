//! `session.toml`: the schema of recording-format version 1, parsed strictly (unknown keys are
//! errors everywhere but `[extra]`) and checked field by field after parsing.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::RecordingError;
use crate::frame::Intrinsics;
use crate::toml_file::{QUOTE_CHARS, one_line_toml_error, quote_prefix};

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

/// Largest image side the format accepts, pixels.
pub const MAX_IMAGE_SIDE: u32 = 16384;

/// Most pixels a frame may have: measuring keeps about 32 bytes per pixel (rays, heights,
/// masks, the decoded frame), so 16 Mpx (4096 × 4096) is a 512 MB budget. Larger manifests are
/// refused before anything is allocated for them.
pub const MAX_FRAME_PIXELS: u64 = 4096 * 4096;

/// Depth units the format accepts, millimetres per count: 1 µm to 10 mm.
pub const UNIT_MM_RANGE: std::ops::RangeInclusive<f64> = 0.001..=10.0;

/// Fields of view a focal length may give across its image side, degrees.
const FIELD_OF_VIEW_DEG: (f64, f64) = (1.0, 170.0);

/// Largest magnitude of a radial (k1, k2, k3) and of a tangential (p1, p2) distortion
/// coefficient; real lenses stay well inside both (strong wide-angle lenses reach k1 ≈ −0.5).
const MAX_RADIAL: f64 = 100.0;
const MAX_TANGENTIAL: f64 = 1.0;

/// Builds the error for one manifest field: its dotted key, what it must be, what was found.
type FieldError<'a> = dyn Fn(&str, &str, String) -> RecordingError + 'a;

/// The size of a `section`'s images, within the side limit and the memory budget.
fn check_image_size(
    section: &str,
    width: u32,
    height: u32,
    field_error: &FieldError,
) -> Result<(), RecordingError> {
    for (key, value) in [("width", width), ("height", height)] {
        if value == 0 || value > MAX_IMAGE_SIDE {
            return Err(field_error(
                &format!("{section}.{key}"),
                &format!("must be 1…{MAX_IMAGE_SIDE} pixels"),
                value.to_string(),
            ));
        }
    }
    let pixels = u64::from(width) * u64::from(height);
    if pixels > MAX_FRAME_PIXELS {
        return Err(field_error(
            &format!("{section}.width × {section}.height"),
            &format!(
                "must be at most {MAX_FRAME_PIXELS} pixels (the memory budget of measuring a frame)"
            ),
            format!("{width} × {height} = {pixels} pixels"),
        ));
    }
    Ok(())
}

/// A pinhole model's values, each within what a real camera of this image size can have.
struct Pinhole {
    width: u32,
    height: u32,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    distortion: Option<[f64; 5]>,
}

impl Pinhole {
    fn of(k: &Intrinsics) -> Self {
        Self {
            width: k.width,
            height: k.height,
            fx: k.fx,
            fy: k.fy,
            cx: k.cx,
            cy: k.cy,
            distortion: k.distortion,
        }
    }

    /// Focal lengths within the field-of-view range, the principal point inside the image,
    /// distortion within the coefficient limits; fields named `section.key`.
    fn check(&self, section: &str, field_error: &FieldError) -> Result<(), RecordingError> {
        let (narrowest, widest) = FIELD_OF_VIEW_DEG;
        for (key, focal, side) in [("fx", self.fx, self.width), ("fy", self.fy, self.height)] {
            let half_side = f64::from(side) / 2.0;
            let shortest = half_side / (widest / 2.0).to_radians().tan();
            let longest = half_side / (narrowest / 2.0).to_radians().tan();
            if !(focal.is_finite() && (shortest..=longest).contains(&focal)) {
                return Err(field_error(
                    &format!("{section}.{key}"),
                    &format!(
                        "must be a focal length of {shortest:.1}…{longest:.1} pixels (a field \
                         of view of {narrowest}°…{widest}° across {side} pixels)"
                    ),
                    quote_number(focal),
                ));
            }
        }
        for (key, centre, side) in [("cx", self.cx, self.width), ("cy", self.cy, self.height)] {
            if !(centre.is_finite() && (0.0..=f64::from(side)).contains(&centre)) {
                return Err(field_error(
                    &format!("{section}.{key}"),
                    &format!("must lie inside the image, 0…{side} pixels"),
                    quote_number(centre),
                ));
            }
        }
        if let Some(k) = self.distortion {
            let radial = [k[0], k[1], k[4]];
            let tangential = [k[2], k[3]];
            if radial
                .iter()
                .any(|c| !(c.is_finite() && c.abs() <= MAX_RADIAL))
                || tangential
                    .iter()
                    .any(|c| !(c.is_finite() && c.abs() <= MAX_TANGENTIAL))
            {
                return Err(field_error(
                    &format!("{section}.distortion"),
                    &format!(
                        "must be [k1, k2, p1, p2, k3] with |k| ≤ {MAX_RADIAL} and |p| ≤ \
                         {MAX_TANGENTIAL}"
                    ),
                    quote_prefix(&format!("{k:?}"), QUOTE_CHARS).into_owned(),
                ));
            }
        }
        Ok(())
    }
}

/// What is implausible about a camera model outside a manifest (a calibration file's), as
/// "`section.key`: what it must be, found what"; `None` when every value is plausible. The
/// same ranges as a manifest's `[depth]`.
pub fn intrinsics_problem(section: &str, intrinsics: &Intrinsics) -> Option<String> {
    let describe = |field: &str, expected: &str, found: String| RecordingError::ManifestField {
        path: std::path::PathBuf::new(),
        field: field.to_owned(),
        expected: expected.to_owned(),
        found,
    };
    let checked = check_image_size(section, intrinsics.width, intrinsics.height, &describe)
        .and_then(|()| Pinhole::of(intrinsics).check(section, &describe));
    match checked {
        Err(RecordingError::ManifestField {
            field,
            expected,
            found,
            ..
        }) => Some(format!("`{field}`: {expected}, found {found}")),
        _ => None,
    }
}

/// A number as an error quotes it (`1e300`, not three hundred digits).
fn quote_number(value: f64) -> String {
    if value != 0.0 && !(1e-4..1e9).contains(&value.abs()) {
        format!("{value:e}")
    } else {
        value.to_string()
    }
}

impl DepthModel {
    fn check(&self, field_error: &FieldError) -> Result<(), RecordingError> {
        let k = &self.intrinsics;
        check_image_size("depth", k.width, k.height, field_error)?;
        Pinhole::of(k).check("depth", field_error)?;
        if !(self.unit_mm.is_finite() && UNIT_MM_RANGE.contains(&self.unit_mm)) {
            return Err(field_error(
                "depth.unit_mm",
                &format!(
                    "must be {}…{} millimetres per count (1.0 or 0.1 for most cameras)",
                    UNIT_MM_RANGE.start(),
                    UNIT_MM_RANGE.end()
                ),
                quote_number(self.unit_mm),
            ));
        }
        Ok(())
    }
}

impl ColorSection {
    fn check(&self, depth: &Intrinsics, field_error: &FieldError) -> Result<(), RecordingError> {
        check_image_size("color", self.width, self.height, field_error)?;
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
        if let (Some(fx), Some(fy), Some(cx), Some(cy)) = (self.fx, self.fy, self.cx, self.cy) {
            let pinhole = Pinhole {
                width: self.width,
                height: self.height,
                fx,
                fy,
                cx,
                cy,
                distortion: self.distortion,
            };
            pinhole.check("color", field_error)?;
        }
        let rotation = self.rotation.unwrap_or_default();
        let translation = self.translation_mm.unwrap_or_default();
        for (field, values) in [
            ("color.rotation", &rotation[..]),
            ("color.translation_mm", &translation[..]),
        ] {
            if values.iter().any(|v| !(v.is_finite() && v.abs() <= 1e6)) {
                return Err(field_error(
                    field,
                    "must be finite numbers (rotation entries within ±1, translation in mm)",
                    quote_prefix(&format!("{values:?}"), QUOTE_CHARS).into_owned(),
                ));
            }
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
        let file: ManifestFile = toml::from_str(text).map_err(|err: toml::de::Error| {
            // One line, like every config error: position, then the parser's words.
            let (at, message) = one_line_toml_error(text, err.message(), err.span());
            RecordingError::ManifestSyntax {
                path: path.to_owned(),
                message: match at {
                    Some((line, column)) => format!("line {line}, column {column}: {message}"),
                    None => message,
                },
            }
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
                format!("\"{}\"", quote_prefix(&self.format, QUOTE_CHARS)),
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn manifest_syntax_errors_are_one_line_naming_file_line_and_key() {
        let path = Path::new("rec/session.toml");
        let syntax = Manifest::parse("format = [\n", path).expect_err("bad TOML");
        let said = syntax.to_string();
        assert!(
            said.starts_with("rec/session.toml: line 1, column "),
            "{said}"
        );
        assert!(!said.contains('\n'), "{said}");
        let unknown =
            Manifest::parse("format = \"x\"\nversion = 1\nfocal = 3.0\n", path).expect_err("bad");
        let said = unknown.to_string();
        assert!(!said.contains('\n'), "{said}");
        assert!(said.starts_with("rec/session.toml: "), "{said}");
    }
}
