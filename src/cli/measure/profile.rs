//! `measure` on a profiled tread (a recipe with `[profile]`): the profiled-piece stage on the
//! frame and the belt the pipeline found, its verdicts, and the keys it adds to the JSON line
//! (`profile`, `skive_deg`, `length_base_mm`, `volume_cm3`, `mass_g`). A slab recipe never
//! comes here, so its output stays as it was.

use serde::Serialize;

use crate::config::recipe::nominal_profile;
use crate::frame::DepthFrame;
use crate::measurand::PerMeasurand;
use crate::measure::profile::{ProfileMeasurement, ProfileParams, measure_profile};
use crate::measure::{Measurement, Measurer};
use crate::verdict::{ProfileSpec, ProfileVerdict, Recipe, Verdict, judge_piece, judge_profile};

/// One station in the JSON line.
#[derive(Debug, Clone, Copy, Serialize)]
pub(super) struct StationJson {
    offset_mm: f64,
    thickness_mm: Option<f64>,
    deviation_mm: Option<f64>,
    pass: bool,
}

/// The `profile` object.
#[derive(Debug, Clone, Serialize)]
pub(super) struct ProfileJson {
    base_width_mm: Option<f64>,
    cap_width_mm: Option<f64>,
    area_mm2: Option<f64>,
    stations: Vec<StationJson>,
    rms_to_nominal_mm: Option<f64>,
    /// Why the profile was not measured.
    #[serde(skip_serializing_if = "Option::is_none")]
    error: Option<&'static str>,
    /// Per end, [leading, trailing]: the angle was fitted to the face the camera saw
    /// (false: inferred, see the metrology doc).
    skive_measured: [bool; 2],
    skive_pass: [bool; 2],
    pass: bool,
}

/// The keys a profiled piece adds to the JSON line.
#[derive(Debug, Clone, Serialize)]
pub(super) struct ProfileKeys {
    profile: ProfileJson,
    skive_deg: Option<[f64; 2]>,
    length_base_mm: Option<f64>,
    volume_cm3: Option<f64>,
    mass_g: Option<f64>,
}

/// The stage's outcome on one frame: what the JSON line shows, the length, width and
/// thickness it stands for (base length, base width, largest thickness), and the verdict.
pub(super) struct ProfileOutcome {
    pub(super) keys: ProfileKeys,
    pub(super) values_mm: PerMeasurand<Option<f64>>,
    pub(super) verdict: Verdict,
}

/// Measures `frame`'s profiled piece for `recipe`'s `spec`.
pub(super) fn measure_frame_profile(
    measurer: &Measurer,
    frame: &DepthFrame,
    m: &Measurement,
    recipe: &Recipe,
    spec: &ProfileSpec,
) -> ProfileOutcome {
    let measured = match measurer.profile_input(frame, m) {
        None => Err("no_belt"),
        Some(input) => measure_profile(&input, &nominal_profile(spec), &ProfileParams::default())
            .map_err(|e| e.name()),
    };
    outcome(recipe, spec, measured)
}

fn outcome(
    recipe: &Recipe,
    spec: &ProfileSpec,
    measured: Result<ProfileMeasurement, &'static str>,
) -> ProfileOutcome {
    let ok = measured.as_ref().ok();
    let stations: Vec<(Option<f64>, Option<f64>)> = match ok {
        Some(p) => p
            .stations
            .iter()
            .map(|s| (Some(s.thickness_mm), s.deviation_mm))
            .collect(),
        None => vec![(None, None); spec.stations_mm.len()],
    };
    let skive = ok.map(ProfileMeasurement::skive_deg);
    let judged: ProfileVerdict =
        judge_profile(spec, &stations, skive.map_or([None; 2], |a| a.map(Some)));
    let values_mm = PerMeasurand::from_array([
        ok.map(|p| p.length_base_mm),
        ok.map(|p| p.base_width_mm),
        ok.map(|p| p.max_thickness_mm),
    ]);
    let mut verdict = judge_piece(recipe, values_mm);
    verdict.pass = verdict.pass && judged.pass;
    let keys = ProfileKeys {
        profile: ProfileJson {
            base_width_mm: ok.map(|p| p.base_width_mm),
            cap_width_mm: ok.map(|p| p.cap_width_mm),
            area_mm2: ok.map(|p| p.area_mm2),
            stations: judged
                .stations
                .iter()
                .map(|s| StationJson {
                    offset_mm: s.offset_mm,
                    thickness_mm: s.thickness_mm,
                    deviation_mm: s.deviation_mm,
                    pass: s.pass,
                })
                .collect(),
            rms_to_nominal_mm: ok.and_then(|p| p.rms_to_nominal_mm),
            error: measured.as_ref().err().copied(),
            skive_measured: ok.map_or([false; 2], |p| p.ends.map(|e| e.angle_measured)),
            skive_pass: judged.skive_pass,
            pass: judged.pass,
        },
        skive_deg: skive,
        length_base_mm: ok.map(|p| p.length_base_mm),
        volume_cm3: ok.map(|p| p.volume_cm3),
        mass_g: ok.and_then(|p| spec.density_g_cm3.map(|d| d * p.volume_cm3)),
    };
    ProfileOutcome {
        keys,
        values_mm,
        verdict,
    }
}
