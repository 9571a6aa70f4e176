//! A result as the history shows it to people and programs: the one JSON object `history
//! --json` prints, the MQTT link publishes and the status page serves. Values are in mm and
//! named; the packed words (verdict bits, quality flags) are given as numbers and as names,
//! both taken from the result itself, so a consumer needs neither the register map nor the
//! recipe file to read a row.

use std::fmt;

use serde::de::{IgnoredAny, MapAccess, Visitor};
use serde::ser::SerializeMap;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::measurand::{Measurand, PerMeasurand};
use crate::measure::Flags;
use crate::store::StoredResult;
use crate::store::profile::ProfileRecord;
use crate::verdict::{MeasurandVerdict, Recipe};

/// Grades on the SW/ST scales: 1–3 the tightest met, 4 outside grade 3, 0 invalid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Grades {
    /// One per measurand, keyed by its name.
    #[serde(flatten)]
    pub measurands: PerMeasurand<u8>,
    /// The worst of them; 0 if any is invalid.
    pub overall: u16,
}

/// Each measurand's value, mm, as the record's top-level `<name>_mm` fields (`length_mm`, …:
/// the history's first fields, kept where they always were). A record without one reads
/// `None` for it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ValuesMm(pub PerMeasurand<Option<f64>>);

const MM_SUFFIX: &str = "_mm";

impl Serialize for ValuesMm {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(Some(Measurand::COUNT))?;
        for (m, value) in self.0.iter() {
            map.serialize_entry(&format!("{}{MM_SUFFIX}", m.name()), value)?;
        }
        map.end()
    }
}

impl<'de> Deserialize<'de> for ValuesMm {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer.deserialize_map(ValuesMmVisitor)
    }
}

struct ValuesMmVisitor;

impl<'de> Visitor<'de> for ValuesMmVisitor {
    type Value = ValuesMm;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("`<measurand>_mm` fields")
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<ValuesMm, A::Error> {
        let mut values = PerMeasurand::default();
        while let Some(key) = map.next_key::<String>()? {
            match key.strip_suffix(MM_SUFFIX).and_then(Measurand::from_name) {
                Some(m) => values[m] = map.next_value()?,
                None => {
                    map.next_value::<IgnoredAny>()?;
                }
            }
        }
        Ok(ValuesMm(values))
    }
}

/// A stored result for people and programs. Field names are the history's contract
/// (`docs/operations.md`, "History"): add fields, never rename them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResultRecord {
    /// The store's row id: increases with every result, never wraps or repeats within a
    /// store (0: not stored, the daemon runs without `[store]`).
    pub id: i64,
    /// The daemon start that made it: with `seq`, the key a consumer de-duplicates by.
    pub run_id: String,
    /// The PLC's `result_seq` (1…65535, wraps).
    pub seq: u16,
    pub piece_no: u32,
    /// The PLC's tag latched for this piece.
    pub piece_tag: u32,
    /// UTC time of the frame the verdict rests on, RFC 3339 with µs.
    pub time: String,
    /// The same, µs since the Unix epoch.
    pub time_us: u64,
    /// Camera frame number of that frame.
    pub frame_id: u32,
    /// Frame capture to verdict published, ms.
    pub latency_ms: u16,
    /// The piece passes.
    pub pass: bool,
    /// The piece was measured whole (all three dimensions valid).
    pub valid: bool,
    /// Measured, mm: `length_mm`, `width_mm`, `thickness_mm`.
    #[serde(flatten)]
    pub values_mm: ValuesMm,
    /// Measured − nominal, mm.
    pub deviation_mm: PerMeasurand<Option<f64>>,
    /// Measured − nominal, % of nominal.
    pub deviation_pct: PerMeasurand<Option<f64>>,
    pub grades: Grades,
    /// Each measurand valid and within its requirement.
    pub dimension_pass: PerMeasurand<bool>,
    /// The packed verdict word (bit n: `crate::line::VerdictFlag` n; the PLC's IR 107).
    pub verdict_bits: u16,
    /// What failed, in words: `too_short`, `too_long`, `too_narrow`, `too_wide`, `too_thin`,
    /// `too_thick`, `length_invalid`, `width_invalid`, `thickness_invalid`.
    pub failures: Vec<String>,
    /// Confidence 0–1000.
    pub quality: u16,
    /// The PLC's quality flags (IR 128).
    pub quality_flags: u16,
    /// Their names (`edge_not_found`, …).
    pub flags: Vec<String>,
    /// Whole-in-view frames the verdict was fused from.
    pub frames_used: u32,
    /// Max − min of each measurand across those frames, mm.
    pub spread_mm: PerMeasurand<Option<f64>>,
    /// The recipe judged against (its id is also in the PLC's registers).
    pub recipe_id: u16,
    /// The recipe in full; `None`: there was none, the verdict is invalid.
    pub recipe: Option<Recipe>,
    /// The master in force (file and when it was taught).
    pub master: Option<String>,
    /// The calibration in force.
    pub calibration: Option<String>,
    /// The measurement report picture kept for this piece.
    pub evidence_report: Option<String>,
    /// The top-face point cloud kept for this piece.
    pub evidence_cloud: Option<String>,
    /// A profiled tread's cross-section, ends, volume and mass (a recipe with `[profile]`);
    /// absent for a slab, so a slab's record is as it always was.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub profile: Option<ProfileRecord>,
}

fn mm(um: Option<i32>) -> Option<f64> {
    um.map(|v| f64::from(v) / 1000.0)
}

impl ResultRecord {
    /// The record of `stored`, row `id` of the store, made by run `run_id`.
    pub fn of(id: i64, run_id: &str, stored: &StoredResult) -> Self {
        let p = &stored.published;
        let r = &p.report;
        let verdicts = r.measurands;
        Self {
            id,
            run_id: run_id.to_owned(),
            seq: p.seq,
            piece_no: p.piece_no,
            piece_tag: p.piece_tag,
            time: rfc3339_us(r.timestamp_us),
            time_us: r.timestamp_us,
            frame_id: r.frame_id,
            latency_ms: r.latency_ms,
            pass: r.pass,
            valid: r.valid,
            values_mm: ValuesMm(verdicts.map(|d: MeasurandVerdict| mm(d.value_um))),
            deviation_mm: verdicts.map(|d| mm(d.deviation_um)),
            deviation_pct: verdicts.map(|d| d.deviation_cpct.map(|c| f64::from(c) / 100.0)),
            grades: Grades {
                measurands: verdicts.map(|d| d.grade),
                overall: r.overall_grade,
            },
            dimension_pass: verdicts.map(|d| d.pass),
            verdict_bits: r.verdict_word(),
            failures: r.failures(),
            quality: r.quality,
            quality_flags: r.quality_flags,
            flags: Flags::from_bits_truncate(r.quality_flags)
                .names()
                .into_iter()
                .map(str::to_owned)
                .collect(),
            frames_used: stored.frames_used,
            spread_mm: stored.spread_mm,
            recipe_id: r.recipe_id,
            recipe: stored.recipe.clone(),
            master: stored.provenance.master.clone(),
            calibration: stored.provenance.calibration.clone(),
            evidence_report: stored.evidence.report.clone(),
            evidence_cloud: stored.evidence.cloud.clone(),
            profile: r.profile.as_ref().map(ProfileRecord::of),
        }
    }
}

/// `us` since the epoch as RFC 3339 UTC with microseconds (the epoch itself if out of range).
pub(super) fn rfc3339_us(us: u64) -> String {
    let stamp = i64::try_from(us)
        .ok()
        .and_then(|us| jiff::Timestamp::from_microsecond(us).ok())
        .unwrap_or(jiff::Timestamp::UNIX_EPOCH);
    format!("{stamp:.6}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::line::{PieceReport, Published};
    use crate::measurand::Measurand::{Length, Thickness, Width};

    fn stored() -> StoredResult {
        let dim = |value_um, deviation_um, grade, pass, too_large| MeasurandVerdict {
            value_um: Some(value_um),
            deviation_um: Some(deviation_um),
            deviation_cpct: Some((deviation_um / 20) as i16),
            grade,
            pass,
            too_small: false,
            too_large,
        };
        StoredResult {
            published: Published {
                seq: 7,
                piece_no: 41,
                piece_tag: 3,
                report: PieceReport {
                    pass: false,
                    valid: true,
                    measurands: PerMeasurand::from_fn(|m| match m {
                        Length => dim(206_300, 6_300, 4, false, true),
                        Width => dim(150_120, 120, 1, true, false),
                        Thickness => dim(25_990, -10, 1, true, false),
                    }),
                    overall_grade: 4,
                    quality: 870,
                    quality_flags: 0b10,
                    recipe_id: 2,
                    timestamp_us: 1_765_785_600_000_123,
                    frame_id: 990,
                    latency_ms: 12,
                    profile: None,
                },
            },
            recipe: Some(Recipe::nominal(200.0, 150.0, 26.0)),
            buffered: true,
            frames_used: 9,
            spread_mm: PerMeasurand::from_fn(|m| [Some(0.25), None, Some(0.03)][m.index()]),
            provenance: Default::default(),
            evidence: Default::default(),
        }
    }

    #[test]
    fn a_record_names_what_the_words_pack() {
        let record = ResultRecord::of(12, "run", &stored());
        assert_eq!(record.values_mm.0[Length], Some(206.3));
        assert_eq!(record.deviation_mm[Length], Some(6.3));
        assert_eq!(record.deviation_pct[Length], Some(3.15));
        assert_eq!(record.failures, vec!["too_long"]);
        assert_eq!(record.flags, vec!["edge_not_found"]);
        assert_eq!(record.time, "2025-12-15T08:00:00.000123Z");
        assert!(!record.dimension_pass[Length] && record.dimension_pass[Width]);
        assert_eq!(record.spread_mm[Width], None);
    }

    #[test]
    fn a_record_round_trips_through_json() {
        let record = ResultRecord::of(12, "run", &stored());
        let json = serde_json::to_string(&record).expect("serialise");
        assert!(json.contains("\"length_mm\":206.3"), "{json}");
        assert!(
            json.contains("\"grades\":{\"length\":4,\"width\":1,\"thickness\":1,\"overall\":4}"),
            "{json}"
        );
        let back: ResultRecord = serde_json::from_str(&json).expect("parse");
        assert_eq!(back, record);
    }
}
