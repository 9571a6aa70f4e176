//! `[measure]` and the top-level keys measuring reads (`belt_reference`, `calibration`), as
//! written and resolved: the one resolver `run`, `check-config`, `teach-belt`, `measure`,
//! `gauge-study` and `teach-master` all measure through, so a frame measured offline and on
//! the line is measured with the same settings, taught belt, calibration and master.
//!
//! Resolving is: the taught belt loaded (its plane replaces the belt search); the calibration
//! loaded against the source's camera model (its depth intrinsics replace it); the file's
//! settings checked against that model; the command line's overrides applied; the master
//! loaded and checked against the sensor model and image size in force.

use std::path::{Path, PathBuf};

use super::origin::Origin;
use crate::belt::BeltReference;
use crate::calib::master_file::{self, MasterFile, MasterFileError};
use crate::frame::Intrinsics;
use crate::measure::colour_edges::EdgeSource;
use crate::measure::deproject::DisparityModel;
use crate::measure::segment::RoiShape;
use crate::measure::{MeasureConfig, RunningDirection, SorMethod};
use crate::toml_file::ConfigError;

/// `[measure]` as written: the pipeline's keys (their defaults are [`MeasureConfig`]'s) and
/// `master`, the taught master's file.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MeasureSection {
    /// Region of the image that may hold the piece; the whole image when absent.
    pub roi: Option<RoiShape>,
    /// A pixel belongs to a piece when it stands this far above the belt, mm.
    pub height_threshold_mm: f64,
    /// Smaller regions above the belt are debris, mm².
    pub min_piece_area_mm2: f64,
    /// Belt RANSAC inlier distance, mm; by default it follows the sensor's noise.
    pub belt_threshold_mm: Option<f64>,
    /// Top-surface RANSAC inlier distance, mm; by default it follows the sensor's noise.
    pub top_threshold_mm: Option<f64>,
    /// RANSAC iteration cap.
    pub ransac_iterations: u32,
    /// Seed of RANSAC's sample draws.
    pub ransac_seed: u64,
    /// Planes turned more than this from the camera's axis cannot be the belt, degrees.
    pub max_belt_tilt_deg: f64,
    /// Statistical outlier removal: neighbours per point.
    pub sor_neighbours: usize,
    /// Statistical outlier removal: standard-deviation ratio.
    pub sor_ratio: f64,
    /// Neighbour search for outlier removal.
    pub sor_method: SorMethod,
    /// `"auto"` or `[dx, dy]`: the belt's running direction in the image.
    pub running_direction: RunningDirection,
    /// The sensor's disparity model; when given, depth is snapped onto disparity levels.
    pub disparity: Option<DisparityModel>,
    /// Depth correction: true depth = (reported − `depth_offset_mm`) / `depth_scale`.
    pub depth_scale: f64,
    /// Depth offset of the correction, mm.
    pub depth_offset_mm: f64,
    /// A belt plane `[a, b, c, d]` used instead of searching for the belt (a configured
    /// `belt_reference` replaces it with its own).
    pub belt_plane: Option<[f64; 4]>,
    /// `master = "MASTER.toml"`: the master file to apply, relative to the configuration file.
    pub master: Option<PathBuf>,
    /// `"auto"` (colour edges fused with depth's when a colour frame is there and good),
    /// `"depth"` or `"color"`: which edges give length and width.
    pub edges: EdgeSource,
}

impl Default for MeasureSection {
    fn default() -> Self {
        let MeasureConfig {
            roi,
            height_threshold_mm,
            min_piece_area_mm2,
            belt_threshold_mm,
            top_threshold_mm,
            ransac_iterations,
            ransac_seed,
            max_belt_tilt_deg,
            sor_neighbours,
            sor_ratio,
            sor_method,
            running_direction,
            disparity,
            depth_scale,
            depth_offset_mm,
            belt_plane,
            master: _,
            edges,
        } = MeasureConfig::default();
        Self {
            roi,
            height_threshold_mm,
            min_piece_area_mm2,
            belt_threshold_mm,
            top_threshold_mm,
            ransac_iterations,
            ransac_seed,
            max_belt_tilt_deg,
            sor_neighbours,
            sor_ratio,
            sor_method,
            running_direction,
            disparity,
            depth_scale,
            depth_offset_mm,
            belt_plane,
            master: None,
            edges,
        }
    }
}

impl MeasureSection {
    /// The pipeline's settings as written, without a master.
    fn settings(&self) -> MeasureConfig {
        MeasureConfig {
            roi: self.roi.clone(),
            height_threshold_mm: self.height_threshold_mm,
            min_piece_area_mm2: self.min_piece_area_mm2,
            belt_threshold_mm: self.belt_threshold_mm,
            top_threshold_mm: self.top_threshold_mm,
            ransac_iterations: self.ransac_iterations,
            ransac_seed: self.ransac_seed,
            max_belt_tilt_deg: self.max_belt_tilt_deg,
            sor_neighbours: self.sor_neighbours,
            sor_ratio: self.sor_ratio,
            sor_method: self.sor_method,
            running_direction: self.running_direction,
            disparity: self.disparity,
            depth_scale: self.depth_scale,
            depth_offset_mm: self.depth_offset_mm,
            belt_plane: self.belt_plane,
            master: None,
            edges: self.edges,
        }
    }
}

/// The keys measuring reads from one configuration file, as written, and where the file is.
#[derive(Debug, Clone, Copy)]
pub struct MeasureKeys<'a> {
    /// `[measure]`.
    pub measure: &'a MeasureSection,
    /// `belt_reference`.
    pub belt_reference: Option<&'a Path>,
    /// `calibration`.
    pub calibration: Option<&'a Path>,
    /// The file they are in.
    pub origin: &'a Origin,
}

/// What the command line puts over a configuration file's measuring keys (`measure`,
/// `gauge-study`, `teach-master`); the daemon takes the file as it is (`Default`).
#[derive(Debug, Clone, Default)]
pub struct MeasureOverrides {
    /// A calibration file instead of the configured one (as given: relative to the current
    /// directory).
    pub calibration: Option<PathBuf>,
    /// Which master to apply.
    pub master: MasterChoice,
    /// `--roi`.
    pub roi: Option<RoiShape>,
    /// `--sor`.
    pub sor_method: Option<SorMethod>,
    /// `--depth-scale`.
    pub depth_scale: Option<f64>,
    /// `--depth-offset-mm`.
    pub depth_offset_mm: Option<f64>,
    /// The sensor model instead of the configured one: `Some(None)` for none.
    pub disparity: Option<Option<DisparityModel>>,
}

/// The master to measure with.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub enum MasterChoice {
    /// `[measure] master`, if the file names one.
    #[default]
    Configured,
    /// This file instead (as given: relative to the current directory).
    Given(PathBuf),
    /// None, whatever the file says (a master is taught on uncorrected measurements).
    Without,
}

/// What measuring needs, resolved.
#[derive(Debug, Clone)]
pub struct Measuring {
    /// The pipeline's settings: the taught belt's plane in `belt_plane` and the master's
    /// correction in `master` where configured.
    pub settings: MeasureConfig,
    /// The camera model to deproject with: the calibration's, else the source's.
    pub intrinsics: Intrinsics,
    /// The taught belt, when configured (the drift watch compares the belt against it).
    pub belt: Option<BeltReference>,
    /// The calibration file in force, resolved.
    pub calibration: Option<PathBuf>,
    /// The master in force.
    pub master: Option<MasterInUse>,
}

/// The master applied, for the log, the history's provenance and the status page.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MasterInUse {
    /// Its file as written in the configuration (or on the command line).
    pub written: PathBuf,
    /// Its file, resolved.
    pub path: PathBuf,
    /// When it was taught, UTC RFC 3339.
    pub taught_utc: String,
}

/// Resolves the measuring keys of `keys` (`None`: no configuration file, the defaults) for a
/// source delivering `camera_model`, with the command line's `overrides` over them. Every
/// error names the file and the key, or the file a key names.
pub fn resolve_measure(
    keys: Option<MeasureKeys<'_>>,
    camera_model: Intrinsics,
    overrides: &MeasureOverrides,
) -> Result<Measuring, ConfigError> {
    let belt = match keys.and_then(|k| Some((k.origin, k.belt_reference?))) {
        Some((origin, written)) => Some(
            BeltReference::load(&origin.path("belt_reference", written)?)
                .map_err(origin.named("belt_reference"))?,
        ),
        None => None,
    };
    // The command line's calibration is the user's own path; the file's is named by its key.
    let configured = match (&overrides.calibration, keys) {
        (None, Some(k)) => k
            .calibration
            .map(|written| Ok::<_, ConfigError>((k.origin, k.origin.path("calibration", written)?)))
            .transpose()?,
        _ => None,
    };
    let calibration = overrides
        .calibration
        .clone()
        .or_else(|| configured.as_ref().map(|(_, path)| path.clone()));
    let intrinsics = match &calibration {
        Some(path) => crate::calib::file::CalibrationFile::load(path)
            .map_err(|err| match &configured {
                Some((origin, _)) => err.named_by(origin.file(), "calibration"),
                None => err,
            })?
            .depth_intrinsics(path, &camera_model)?,
        None => camera_model,
    };
    let mut settings = keys.map_or_else(MeasureConfig::default, |k| k.measure.settings());
    if let Some(reference) = &belt {
        settings.belt_plane = Some(reference.plane);
    }
    if let Some(keys) = keys {
        // The file's own values, checked before the command line's replace any, so that a
        // wrong value in the file is refused by its name whatever the command line gives.
        settings
            .check(&intrinsics)
            .map_err(|err| keys.origin.invalid(err.to_string()))?;
    }
    overrides.apply_to(&mut settings);
    let master = match (&overrides.master, keys) {
        (MasterChoice::Given(path), _) => {
            Some(load_master(path, path, &settings, &intrinsics).map_err(master_file_error)?)
        }
        (MasterChoice::Configured, Some(keys)) => match &keys.measure.master {
            Some(written) => Some(
                load_master(
                    written,
                    &keys.origin.path("measure.master", written)?,
                    &settings,
                    &intrinsics,
                )
                .map_err(|err| keys.origin.invalid(format!("measure.master: {err}")))?,
            ),
            None => None,
        },
        (MasterChoice::Configured, None) | (MasterChoice::Without, _) => None,
    };
    if let Some((_, model)) = &master {
        settings.master = Some(*model);
    }
    Ok(Measuring {
        settings,
        intrinsics,
        belt,
        calibration,
        master: master.map(|(in_use, _)| in_use),
    })
}

impl MeasureOverrides {
    /// The command line's settings over `settings` (its files are [`resolve_measure`]'s).
    pub fn apply_to(&self, settings: &mut MeasureConfig) {
        if let Some(roi) = &self.roi {
            settings.roi = Some(roi.clone());
        }
        if let Some(sor) = self.sor_method {
            settings.sor_method = sor;
        }
        if let Some(scale) = self.depth_scale {
            settings.depth_scale = scale;
        }
        if let Some(offset) = self.depth_offset_mm {
            settings.depth_offset_mm = offset;
        }
        if let Some(disparity) = self.disparity {
            settings.disparity = disparity;
        }
    }
}

/// The master at `path`, refused when taught under another sensor model or image size than
/// `settings` and `intrinsics` measure with.
fn load_master(
    written: &Path,
    path: &Path,
    settings: &MeasureConfig,
    intrinsics: &Intrinsics,
) -> Result<(MasterInUse, crate::measure::master::MasterModel), MasterFileError> {
    let file = MasterFile::load(path)?;
    master_file::check_compatible(
        &file,
        settings.disparity.as_ref(),
        intrinsics.width,
        intrinsics.height,
    )
    .map_err(|mismatch| MasterFileError::Incompatible {
        path: path.to_owned(),
        mismatch,
    })?;
    let in_use = MasterInUse {
        written: written.to_owned(),
        path: path.to_owned(),
        taught_utc: file.taught_utc.clone(),
    };
    Ok((in_use, file.model()))
}

/// A master file given on the command line that cannot be used, said as its own error says it.
fn master_file_error(err: MasterFileError) -> ConfigError {
    match err {
        MasterFileError::File(err) => err,
        MasterFileError::Incompatible { path, mismatch } => ConfigError::Invalid {
            path,
            message: mismatch.to_string(),
        },
    }
}
