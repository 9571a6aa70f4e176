//! Profiled treads through the daemon (issue 28 item 6): for a piece whose recipe has a
//! `[profile]`, the cross-section of every frame the tracker took a whole sample of is
//! measured ([`crate::measure::profile`]), kept per piece until it leaves, fused by the median
//! ([`crate::track::fuse_profiles`]) and judged: length, width and thickness are then the base
//! length, the base width and the largest thickness (as `measure --json` reports them), and the
//! piece passes only when they, every station and both ends pass. A slab recipe never comes
//! here.

use std::collections::HashMap;

use crate::config::recipe::nominal_profile;
use crate::frame::DepthFrame;
use crate::inspect::Inspector;
use crate::line::{PROFILE_STATIONS, ProfileReport, StationReport};
use crate::measurand::PerMeasurand;
use crate::measure::Measurement;
use crate::measure::profile::{ProfileMeasurement, ProfileParams, measure_profile};
use crate::track::fuse_profiles;
use crate::verdict::{ProfileSpec, Recipe, Verdict, judge_piece, judge_profile};

/// How far the profile's piece may lie from the piece the frame's measurement was of, mm: with
/// two pieces in view the profile stage could take the other one (the tracker's gate).
const SAME_PIECE_MM: f64 = 80.0;

/// The per-frame profiles of the pieces in view, by track number.
#[derive(Debug, Default)]
pub(super) struct ProfileFrames {
    by_track: HashMap<u64, Vec<ProfileMeasurement>>,
    /// Frames whose profile was not measured (the stage's error), for the log.
    pub failed: u64,
}

impl ProfileFrames {
    /// Measures the frame's profile for the piece the tracker just took a whole sample of,
    /// when its recipe has a profile.
    pub(super) fn measure(
        &mut self,
        inspector: &Inspector,
        depth: &DepthFrame,
        measurement: &Measurement,
    ) {
        let Some((track, Some(recipe))) = inspector.sampled() else {
            return;
        };
        let Some(spec) = recipe.profile.as_deref() else {
            return;
        };
        let measured = inspector
            .measurer()
            .profile_input(depth, measurement)
            .ok_or("no_belt")
            .and_then(|input| {
                measure_profile(&input, &nominal_profile(spec), &ProfileParams::default())
                    .map_err(|e| e.name())
            });
        match measured {
            Ok(profile) if same_piece(&profile, measurement) => {
                self.by_track.entry(track).or_default().push(profile);
            }
            Ok(_) => self.failed += 1,
            Err(why) => {
                self.failed += 1;
                tracing::debug!(frame = depth.index(), why, "profile not measured");
            }
        }
    }

    /// The profiles kept for piece `track` (none: it had none measured), forgotten here.
    pub(super) fn take(&mut self, track: u64) -> Vec<ProfileMeasurement> {
        self.by_track.remove(&track).unwrap_or_default()
    }
}

/// The profile's piece is the measured one: the middle of its feet near the measurement's
/// centre (both in the measurer's belt coordinates).
fn same_piece(profile: &ProfileMeasurement, m: &Measurement) -> bool {
    let Some(centre) = m.center_mm else {
        return false;
    };
    let middle = [
        (profile.leading_foot_mm[0] + profile.trailing_foot_mm[0]) / 2.0,
        (profile.leading_foot_mm[1] + profile.trailing_foot_mm[1]) / 2.0,
    ];
    (middle[0] - centre[0]).hypot(middle[1] - centre[1]) <= SAME_PIECE_MM
}

/// A profiled piece judged: the verdict on base length, base width and largest thickness, and
/// the profile part of its report.
#[derive(Debug, Clone)]
pub(super) struct Judged {
    pub verdict: Verdict,
    pub report: ProfileReport,
}

/// Judges the piece's `frames` against `recipe` and its `spec`. `whole`: the tracker measured
/// the piece whole (false: interrupted or partly out of view), without which nothing is
/// valid. No profile measured, or not whole: invalid, and invalid never passes.
pub(super) fn judge(
    recipe: &Recipe,
    spec: &ProfileSpec,
    frames: &[ProfileMeasurement],
    whole: bool,
) -> Judged {
    let fused = fuse_profiles(frames).filter(|_| whole);
    let f = fused.as_ref();
    let stations: Vec<(Option<f64>, Option<f64>)> = match f {
        Some(p) => p.stations.iter().map(|&(_, t, d)| (Some(t), d)).collect(),
        None => vec![(None, None); spec.stations_mm.len()],
    };
    let judged = judge_profile(
        spec,
        &stations,
        f.map_or([None; 2], |p| p.skive_deg.map(Some)),
    );
    let mut verdict = judge_piece(
        recipe,
        PerMeasurand::from_array([
            f.map(|p| p.length_base_mm),
            f.map(|p| p.base_width_mm),
            f.map(|p| p.max_thickness_mm),
        ]),
    );
    let valid = f.is_some();
    verdict.pass = verdict.pass && judged.pass && valid;
    let um = |mm: f64| scaled(mm, 1000.0);
    let mut report = ProfileReport {
        valid,
        pass: judged.pass && valid,
        frames: f.map_or(0, |p| p.frames.min(usize::from(u16::MAX)) as u16),
        base_width_um: f.and_then(|p| um(p.base_width_mm)),
        cap_width_um: f.and_then(|p| um(p.cap_width_mm)),
        area_mm2_x100: f.and_then(|p| scaled(p.area_mm2, 100.0)),
        rms_to_nominal_um: f.and_then(|p| p.rms_to_nominal_mm).and_then(um),
        skive_cdeg: f.map_or([None; 2], |p| p.skive_deg.map(|a| scaled(a, 100.0))),
        skive_measured: f.map_or([false; 2], |p| p.skive_measured),
        skive_pass: judged.skive_pass,
        length_base_um: f.and_then(|p| um(p.length_base_mm)),
        volume_mm3: f.and_then(|p| scaled(p.volume_cm3, 1000.0)),
        mass_mg: f.and_then(|p| {
            spec.density_g_cm3
                .and_then(|d| scaled(d * p.volume_cm3, 1000.0))
        }),
        station_count: judged.stations.len().min(PROFILE_STATIONS) as u8,
        stations: [StationReport::default(); PROFILE_STATIONS],
    };
    for (k, (slot, s)) in report.stations.iter_mut().zip(&judged.stations).enumerate() {
        *slot = StationReport {
            offset_um: um(s.offset_mm).unwrap_or(0),
            thickness_um: s.thickness_mm.and_then(um),
            deviation_um: s.deviation_mm.and_then(um),
            tolerance_um: um(spec.tolerance_of(k)).unwrap_or(0),
            pass: s.pass,
        };
    }
    Judged { verdict, report }
}

/// `v` in units of `1/scale`, rounded; `None` when it does not fit.
fn scaled<T: TryFrom<i64>>(v: f64, scale: f64) -> Option<T> {
    let x = (v * scale).round();
    x.is_finite().then(|| T::try_from(x as i64).ok()).flatten()
}
