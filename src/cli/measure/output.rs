//! What `measure` writes per frame: the JSON line, the table row and the PLY dumps.

use std::path::Path;

use serde::Serialize;

use super::MeasureError;
use crate::measurand::{Measurand, PerMeasurand};
use crate::measure::{Detail, Measurement, StageTimes};
use crate::recording::IndexEntry;
use crate::verdict::Verdict;

/// Ground truth of a frame, when the recording has it.
#[derive(Debug, Clone, Copy, Serialize)]
pub(super) struct Truth {
    pub(super) length_mm: f64,
    pub(super) width_mm: f64,
    pub(super) thickness_mm: f64,
}

/// One JSON line.
#[derive(Serialize)]
pub(super) struct FrameRecord<'a> {
    frame: u64,
    timestamp_us: u64,
    valid: bool,
    length_mm: Option<f64>,
    width_mm: Option<f64>,
    thickness_mm: Option<f64>,
    pass: Option<bool>,
    grades: Option<PerMeasurand<u8>>,
    /// In [`Measurand::ALL`]'s order (an array: the golden outputs' shape).
    deviations_um: Option<[Option<i32>; Measurand::COUNT]>,
    deviations_cpct: Option<[Option<i16>; Measurand::COUNT]>,
    overall_grade: Option<u8>,
    quality: u16,
    flags: Vec<&'static str>,
    plc_flags: u16,
    pieces_in_view: usize,
    yaw_deg: Option<f64>,
    center_mm: Option<[f64; 2]>,
    top_tilt_deg: Option<f64>,
    thickness_plane_offset_mm: Option<f64>,
    min_area_rect_mm: Option<[f64; 2]>,
    pca_box_mm: Option<[f64; 2]>,
    counts: &'a crate::measure::PointCounts,
    /// A profiled piece's keys (only for a recipe with `[profile]`).
    #[serde(flatten)]
    profile: Option<super::profile::ProfileKeys>,
    #[serde(skip_serializing_if = "Option::is_none")]
    truth: Option<Truth>,
    #[serde(skip_serializing_if = "Option::is_none")]
    elapsed_us: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    stages: Option<StageTimes>,
}

impl FrameRecord<'_> {
    /// The line of a profiled piece: its keys added, and length, width and thickness the base
    /// length, the base width and the largest thickness; valid when the profile was measured.
    pub(super) fn with_profile(mut self, outcome: super::profile::ProfileOutcome) -> Self {
        self.length_mm = outcome.values_mm[Measurand::Length];
        self.width_mm = outcome.values_mm[Measurand::Width];
        self.thickness_mm = outcome.values_mm[Measurand::Thickness];
        self.valid = outcome.values_mm.values().all(|v| v.is_some());
        self.profile = Some(outcome.keys);
        self
    }
}

pub(super) fn frame_record<'a>(
    entry: &IndexEntry,
    m: &'a Measurement,
    verdict: Option<Verdict>,
    truth: Option<Truth>,
    no_timings: bool,
) -> FrameRecord<'a> {
    FrameRecord {
        frame: entry.index,
        timestamp_us: entry.timestamp_us,
        valid: m.valid,
        length_mm: m.length_mm,
        width_mm: m.width_mm,
        thickness_mm: m.thickness_mm,
        pass: verdict.map(|v| v.pass),
        grades: verdict.map(|v| v.measurands.map(|d| d.grade)),
        deviations_um: verdict.map(|v| Measurand::ALL.map(|m| v.measurands[m].deviation_um)),
        deviations_cpct: verdict.map(|v| Measurand::ALL.map(|m| v.measurands[m].deviation_cpct)),
        overall_grade: verdict.map(|v| v.overall_grade),
        quality: m.quality,
        flags: m.flags.names(),
        plc_flags: m.flags.plc_bits(),
        pieces_in_view: m.pieces_in_view,
        yaw_deg: m.yaw_deg,
        center_mm: m.center_mm,
        top_tilt_deg: m.top_tilt_deg,
        thickness_plane_offset_mm: m.thickness_plane_offset_mm,
        min_area_rect_mm: m.min_area_rect_mm,
        pca_box_mm: m.pca_box_mm,
        counts: &m.counts,
        profile: None,
        truth,
        elapsed_us: (!no_timings).then_some(m.times.total_us),
        stages: (!no_timings).then_some(m.times),
    }
}

pub(super) fn dump(dir: &Path, index: u64, d: &Detail) -> Result<(), MeasureError> {
    let stages = [
        ("belt", &d.belt, [90, 90, 200]),
        ("piece", &d.piece, [230, 140, 40]),
        ("top", &d.top, [220, 40, 40]),
        ("top_clean", &d.top_kept, [40, 200, 40]),
    ];
    for (name, points, color) in stages {
        if points.is_empty() {
            continue;
        }
        let path = dir.join(format!("frame_{index:06}_{name}.ply"));
        crate::formats::ply::write_ply(&path, points, Some(color)).map_err(|source| {
            MeasureError::Output {
                path,
                cause: source,
            }
        })?;
    }
    Ok(())
}

pub(super) fn table_header(with_truth: bool) -> String {
    let mut s = format!(
        "{:>6} {:>8} {:>5} {:>8} {:>7} {:>6}  {:<5} {:<4} {:>4}",
        "frame", "t (s)", "valid", "length", "width", "thick", "grade", "pass", "q"
    );
    if with_truth {
        s.push_str(&format!(" {:>6} {:>6} {:>6}", "dL", "dW", "dT"));
    }
    s.push_str(&format!(" {:>7}  flags", "ms"));
    s
}

pub(super) fn table_row(
    index: u64,
    timestamp_us: u64,
    m: &Measurement,
    v: Option<&Verdict>,
    truth: Option<&Truth>,
    no_timings: bool,
) -> String {
    let mm = |x: Option<f64>, width: usize| {
        x.map_or(format!("{:>width$}", "-"), |x| format!("{x:>width$.2}"))
    };
    let grade = v.map_or("-".to_owned(), |v| {
        v.measurands
            .values()
            .map(|d| d.grade.to_string())
            .collect::<String>()
    });
    let pass = v.map_or("-", |v| if v.pass { "PASS" } else { "FAIL" });
    let mut s = format!(
        "{index:>6} {:>8.3} {:>5} {} {} {}  {grade:<5} {pass:<4} {:>4}",
        timestamp_us as f64 / 1e6,
        if m.valid { "yes" } else { "no" },
        mm(m.length_mm, 8),
        mm(m.width_mm, 7),
        mm(m.thickness_mm, 6),
        m.quality
    );
    if let Some(t) = truth {
        let d = |x: Option<f64>, truth: f64| {
            x.map_or(format!("{:>6}", "-"), |x| format!("{:>+6.2}", x - truth))
        };
        s.push_str(&format!(
            " {} {} {}",
            d(m.length_mm, t.length_mm),
            d(m.width_mm, t.width_mm),
            d(m.thickness_mm, t.thickness_mm)
        ));
    } else {
        s.push_str(&format!(" {:>6} {:>6} {:>6}", "", "", ""));
    }
    if no_timings {
        s.push_str(&format!(" {:>7}", ""));
    } else {
        s.push_str(&format!(" {:>7.2}", m.times.total_us as f64 / 1e3));
    }
    let flags = m.flags.names().join(",");
    if !flags.is_empty() {
        s.push_str("  ");
        s.push_str(&flags);
    }
    s.trim_end().to_owned()
}

/// The `colour` object of a JSON line measured with a colour frame: where length and width
/// came from, depth's own values, the colour outline's, whether colour fell back to depth.
pub(super) fn colour_record(
    outcome: &crate::measure::colour_edges::ColourOutcome,
    no_timings: bool,
) -> serde_json::Value {
    let edges = outcome.edges.as_ref();
    let mut v = serde_json::json!({
        "source": outcome.source,
        "fallback": outcome.fallback,
        "depth_mm": outcome.depth_mm,
        "colour_mm": edges.map(|e| e.extent_mm),
        "samples": edges.map(|e| e.samples),
        "scatter_mm": edges.map(|e| e.scatter_mm),
        "contrast": edges.map(|e| e.contrast),
        "shift_mm": edges.map(|e| e.shift_mm),
    });
    if !no_timings && let Some(map) = v.as_object_mut() {
        map.insert("colour_us".into(), outcome.colour_us.into());
    }
    v
}
