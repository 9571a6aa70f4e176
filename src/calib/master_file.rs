//! `MASTER.toml`: a taught master ([`crate::measure::master`]) as `teach-master` writes it and
//! `measure --master` and the daemon's `[measure] master` read it. The file says what it was
//! taught on (master size, pose count, the sensor facts and image size) and how well it
//! generalised (leave-one-pose-out residuals); a master taught under other sensor facts or
//! another image size is refused by name, since its pixel offsets belong to that sensor.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::measurand::{Measurand, PerMeasurand};
use crate::measure::deproject::{DisparityModel, ProjectorSide};
use crate::measure::master::{LooResidual, MasterFit, MasterModel};
use crate::toml_file::{ConfigError, InputKind, load_toml_as};

/// The file's format tag.
pub const FORMAT: &str = "treadgauge-master";

/// The format version this build reads and writes.
pub const VERSION: u32 = 1;

/// A whole master file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MasterFile {
    /// Always [`FORMAT`], so a wrong file is refused by name.
    pub format: String,
    /// Format version, [`VERSION`].
    pub version: u32,
    /// When it was taught, UTC (RFC 3339).
    pub taught_utc: String,
    /// The recording it was taught from, as given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recording: Option<String>,
    /// The master piece.
    pub master: MasterSection,
    /// The sensor facts the pipeline used; absent when it measured without a sensor model.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor: Option<SensorSection>,
    /// The depth image size.
    pub image: ImageSection,
    /// The fitted terms.
    pub terms: TermsSection,
    /// Leave-one-pose-out residuals per dimension.
    pub loo: LooSection,
}

/// The master piece and how it was seen.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MasterSection {
    /// True length, mm (measured by hand).
    pub length_mm: f64,
    /// True width, mm.
    pub width_mm: f64,
    /// True thickness, mm.
    pub thickness_mm: f64,
    /// Valid poses the fit used.
    pub poses: usize,
}

/// The sensor facts: what decides the sensor's edge behaviour.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorSection {
    /// Projector to IR camera distance, mm.
    pub baseline_mm: f64,
    /// Which side of the IR camera the projector is on.
    pub projector: ProjectorSide,
    /// Disparity steps per pixel.
    pub subpixel_steps: u32,
}

impl From<&DisparityModel> for SensorSection {
    fn from(d: &DisparityModel) -> Self {
        Self {
            baseline_mm: d.baseline_mm,
            projector: d.projector,
            subpixel_steps: d.subpixel_steps,
        }
    }
}

/// The image size.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImageSection {
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
}

/// The model's terms (see [`crate::measure::master`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TermsSection {
    /// `a`: outward offset of every side, px.
    pub common_px: f64,
    /// `s = 2b`: extra offset of a pair of opposite sides along the projector direction, px.
    pub projector_px: f64,
    /// `t`: thickness error, mm.
    pub thickness_mm: f64,
    /// Condition number of the fit's design.
    pub condition: f64,
}

/// Leave-one-pose-out residuals.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LooSection {
    /// Length.
    pub length: LooResidual,
    /// Width.
    pub width: LooResidual,
    /// Thickness.
    pub thickness: LooResidual,
}

/// A master that does not belong to this gauge: what differs, as taught and as now.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("the master was taught with {what} {taught}, this gauge has {now}; teach it again")]
pub struct Mismatch {
    /// What differs: `image size`, `sensor baseline_mm`, ….
    pub what: &'static str,
    /// As taught.
    pub taught: String,
    /// As configured now.
    pub now: String,
}

/// Why a master file cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum MasterFileError {
    /// Unreadable, not TOML, or not a master file.
    #[error(transparent)]
    File(#[from] ConfigError),
    /// Taught for another sensor or image size.
    #[error("{}: {mismatch}", path.display())]
    Incompatible {
        /// The file.
        path: PathBuf,
        /// What differs.
        mismatch: Mismatch,
    },
}

impl MasterFile {
    /// The file for a fit of a master of size `master_mm`, taught under `sensor` at
    /// `width` × `height`, at `taught_utc`.
    pub fn new(
        fit: &MasterFit,
        master_mm: PerMeasurand<f64>,
        sensor: Option<&DisparityModel>,
        (width, height): (u32, u32),
        taught_utc: String,
    ) -> Self {
        let MasterModel {
            common_px,
            projector_px,
            thickness_mm,
            ..
        } = fit.model;
        Self {
            format: FORMAT.to_owned(),
            version: VERSION,
            taught_utc,
            recording: None,
            master: MasterSection {
                length_mm: master_mm[Measurand::Length],
                width_mm: master_mm[Measurand::Width],
                thickness_mm: master_mm[Measurand::Thickness],
                poses: fit.poses,
            },
            sensor: sensor.map(SensorSection::from),
            image: ImageSection { width, height },
            terms: TermsSection {
                common_px,
                projector_px,
                thickness_mm,
                condition: fit.condition,
            },
            loo: LooSection {
                length: fit.loo[Measurand::Length],
                width: fit.loo[Measurand::Width],
                thickness: fit.loo[Measurand::Thickness],
            },
        }
    }

    /// The correction the file holds.
    pub fn model(&self) -> MasterModel {
        MasterModel {
            common_px: self.terms.common_px,
            projector_px: self.terms.projector_px,
            thickness_mm: self.terms.thickness_mm,
            projector: self
                .sensor
                .map_or(ProjectorSide::default(), |s| s.projector),
        }
    }

    /// Reads and checks a master file; errors name the file, line and field.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let file: Self = load_toml_as(path, InputKind::Master)?;
        let invalid = |message: String| ConfigError::Invalid {
            path: path.to_owned(),
            message,
        };
        if file.format != FORMAT || file.version != VERSION {
            return Err(invalid(format!(
                "`format` / `version` are \"{}\" / {}; a treadgauge master is \"{FORMAT}\" / {VERSION}",
                file.format, file.version
            )));
        }
        let terms = [
            file.terms.common_px,
            file.terms.projector_px,
            file.terms.thickness_mm,
        ];
        if !terms.iter().all(|v| v.is_finite()) {
            return Err(invalid(
                "[terms]: every term must be a finite number".into(),
            ));
        }
        if file.image.width == 0 || file.image.height == 0 {
            return Err(invalid("[image]: width and height must be positive".into()));
        }
        Ok(file)
    }

    /// Writes the file with a header comment.
    pub fn save(&self, path: &Path) -> std::io::Result<()> {
        let body = toml::to_string(self).map_err(std::io::Error::other)?;
        std::fs::write(
            path,
            format!(
                "# treadgauge master: written by `treadgauge teach-master`. The terms correct the\n\
                 # gauge's systematic edge offsets (px) and thickness offset (mm); they hold for this\n\
                 # sensor, image size, compound and belt only. [loo]: leave-one-pose-out residuals.\n\
                 {body}"
            ),
        )
    }
}

/// Whether `master` may correct a gauge with these sensor facts and image size; the first
/// difference, by name, if not.
pub fn check_compatible(
    master: &MasterFile,
    sensor: Option<&DisparityModel>,
    width: u32,
    height: u32,
) -> Result<(), Mismatch> {
    let taught = master.image;
    if (taught.width, taught.height) != (width, height) {
        return Err(Mismatch {
            what: "image size",
            taught: format!("{}x{}", taught.width, taught.height),
            now: format!("{width}x{height}"),
        });
    }
    let now = sensor.map(SensorSection::from);
    let describe = |s: Option<SensorSection>| match s {
        Some(s) => format!("{s:?}"),
        None => "no sensor model".to_owned(),
    };
    match (master.sensor, now) {
        (Some(t), Some(n)) => {
            if (t.baseline_mm - n.baseline_mm).abs() > 1e-9 {
                return Err(Mismatch {
                    what: "sensor baseline_mm",
                    taught: t.baseline_mm.to_string(),
                    now: n.baseline_mm.to_string(),
                });
            }
            if t.projector != n.projector {
                return Err(Mismatch {
                    what: "sensor projector side",
                    taught: format!("{:?}", t.projector).to_lowercase(),
                    now: format!("{:?}", n.projector).to_lowercase(),
                });
            }
            if t.subpixel_steps != n.subpixel_steps {
                return Err(Mismatch {
                    what: "sensor subpixel_steps",
                    taught: t.subpixel_steps.to_string(),
                    now: n.subpixel_steps.to_string(),
                });
            }
            Ok(())
        }
        (None, None) => Ok(()),
        (t, n) => Err(Mismatch {
            what: "sensor model",
            taught: describe(t),
            now: describe(n),
        }),
    }
}

/// Loads the master at `path` for a gauge with these sensor facts and image size: what
/// `measure --master` and `[measure] master` call.
pub fn load_for(
    path: &Path,
    sensor: Option<&DisparityModel>,
    width: u32,
    height: u32,
) -> Result<MasterModel, MasterFileError> {
    let file = MasterFile::load(path)?;
    check_compatible(&file, sensor, width, height).map_err(|mismatch| {
        MasterFileError::Incompatible {
            path: path.to_owned(),
            mismatch,
        }
    })?;
    Ok(file.model())
}
