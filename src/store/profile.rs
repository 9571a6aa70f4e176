//! A profiled tread's result as the history, the MQTT payload and the store's `profile`
//! column (JSON) carry it: [`ProfileRecord`], in mm, cm³ and g, and back to the line's
//! integer [`ProfileReport`] word for word.

use serde::{Deserialize, Serialize};

use crate::line::{PROFILE_STATIONS, ProfileReport, StationReport};

/// One station of a profiled piece, mm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StationRecord {
    /// Offset from the centre line (the recipe's station).
    pub offset_mm: f64,
    /// Measured thickness; `None`: not measured.
    pub thickness_mm: Option<f64>,
    /// Measured − nominal.
    pub deviation_mm: Option<f64>,
    /// The recipe's ± tolerance there.
    pub tolerance_mm: f64,
    /// Measured and within the tolerance.
    pub pass: bool,
}

/// A profiled piece's result beyond length, width and thickness (then its base length, base
/// width and largest thickness), in mm, cm³ and g: the history's, the MQTT payload's and the
/// store's `profile` column (JSON). It carries exactly what [`ProfileReport`] does, so a
/// restored result shows the PLC the same words.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProfileRecord {
    /// The profile was measured in at least one frame.
    pub valid: bool,
    /// Every station and both ends pass.
    pub pass: bool,
    /// Frames fused (the median of each value over them).
    pub frames: u16,
    /// Width at belt level, wings included.
    pub base_width_mm: Option<f64>,
    /// Width of the cap.
    pub cap_width_mm: Option<f64>,
    /// Cross-section area, mm².
    pub area_mm2: Option<f64>,
    /// Per station, in the recipe's order.
    pub stations: Vec<StationRecord>,
    /// RMS of the profile against the nominal.
    pub rms_to_nominal_mm: Option<f64>,
    /// End angles from the belt, [leading, trailing], degrees.
    pub skive_deg: [Option<f64>; 2],
    /// Per end: fitted to the face the camera saw (false: inferred).
    pub skive_measured: [bool; 2],
    /// Per end: within the recipe's skive tolerance.
    pub skive_pass: [bool; 2],
    /// Length at the base along the centre line.
    pub length_base_mm: Option<f64>,
    /// Volume, cm³.
    pub volume_cm3: Option<f64>,
    /// Mass from the recipe's density, g.
    pub mass_g: Option<f64>,
}

/// `v` in units of `1/scale` as the report's integer (`None` out of range or not finite).
fn scaled<T: TryFrom<i64>>(v: Option<f64>, scale: f64) -> Option<T> {
    let x = (v? * scale).round();
    if !x.is_finite() {
        return None;
    }
    T::try_from(x as i64).ok()
}

impl ProfileRecord {
    /// The record of `report`.
    pub fn of(report: &ProfileReport) -> Self {
        let per = |v: Option<i32>, scale: f64| v.map(|v| f64::from(v) / scale);
        Self {
            valid: report.valid,
            pass: report.pass,
            frames: report.frames,
            base_width_mm: per(report.base_width_um, 1000.0),
            cap_width_mm: per(report.cap_width_um, 1000.0),
            area_mm2: per(report.area_mm2_x100, 100.0),
            stations: report
                .stations()
                .iter()
                .map(|s| StationRecord {
                    offset_mm: f64::from(s.offset_um) / 1000.0,
                    thickness_mm: per(s.thickness_um, 1000.0),
                    deviation_mm: per(s.deviation_um, 1000.0),
                    tolerance_mm: f64::from(s.tolerance_um) / 1000.0,
                    pass: s.pass,
                })
                .collect(),
            rms_to_nominal_mm: per(report.rms_to_nominal_um, 1000.0),
            skive_deg: report.skive_cdeg.map(|a| a.map(|a| f64::from(a) / 100.0)),
            skive_measured: report.skive_measured,
            skive_pass: report.skive_pass,
            length_base_mm: per(report.length_base_um, 1000.0),
            volume_cm3: per(report.volume_mm3, 1000.0),
            mass_g: per(report.mass_mg, 1000.0),
        }
    }

    /// The report this record was made of; an error names what does not fit it (more
    /// stations than [`PROFILE_STATIONS`]).
    pub fn report(&self) -> Result<ProfileReport, String> {
        if self.stations.len() > PROFILE_STATIONS {
            return Err(format!(
                "profile.stations: {} stations, at most {PROFILE_STATIONS}",
                self.stations.len()
            ));
        }
        let mut stations = [StationReport::default(); PROFILE_STATIONS];
        for (slot, s) in stations.iter_mut().zip(&self.stations) {
            *slot = StationReport {
                offset_um: scaled(Some(s.offset_mm), 1000.0).unwrap_or(0),
                thickness_um: scaled(s.thickness_mm, 1000.0),
                deviation_um: scaled(s.deviation_mm, 1000.0),
                tolerance_um: scaled(Some(s.tolerance_mm), 1000.0).unwrap_or(0),
                pass: s.pass,
            };
        }
        Ok(ProfileReport {
            valid: self.valid,
            pass: self.pass,
            frames: self.frames,
            base_width_um: scaled(self.base_width_mm, 1000.0),
            cap_width_um: scaled(self.cap_width_mm, 1000.0),
            area_mm2_x100: scaled(self.area_mm2, 100.0),
            rms_to_nominal_um: scaled(self.rms_to_nominal_mm, 1000.0),
            skive_cdeg: self.skive_deg.map(|a| scaled(a, 100.0)),
            skive_measured: self.skive_measured,
            skive_pass: self.skive_pass,
            length_base_um: scaled(self.length_base_mm, 1000.0),
            volume_mm3: scaled(self.volume_cm3, 1000.0),
            mass_mg: scaled(self.mass_g, 1000.0),
            station_count: self.stations.len() as u8,
            stations,
        })
    }
}
