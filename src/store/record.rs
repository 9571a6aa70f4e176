//! A result as the history shows it to people and programs: the one JSON object `history
//! --json` prints, the MQTT link publishes and the status page serves. Values are in mm and
//! named; the packed words (verdict bits, quality flags) are given as numbers and as names,
//! both taken from the result itself, so a consumer needs neither the register map nor the
//! recipe file to read a row.

use serde::{Deserialize, Serialize};

use crate::measure::Flags;
use crate::store::StoredResult;
use crate::verdict::{DimensionVerdict, Recipe};

/// One value per dimension.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct PerDimension<T> {
    pub length: T,
    pub width: T,
    pub thickness: T,
}

impl<T> PerDimension<T> {
    /// Applies `f` to each dimension's value.
    pub fn map<U>(self, mut f: impl FnMut(T) -> U) -> PerDimension<U> {
        PerDimension {
            length: f(self.length),
            width: f(self.width),
            thickness: f(self.thickness),
        }
    }
}

/// Grades on the SW/ST scales: 1–3 the tightest met, 4 outside grade 3, 0 invalid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Grades {
    pub length: u8,
    pub width: u8,
    pub thickness: u8,
    /// The worst of the three; 0 if any is invalid.
    pub overall: u16,
}

/// A stored result for people and programs. Field names are the history's contract
/// (`docs/operations.md`, "History"): add fields, never rename them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResultRecord {
    /// The store's row id: increases with every result, never wraps or repeats within a
    /// store (0: not stored, the daemon runs without `[store]`).
    pub id: i64,
    /// The daemon start that made it: with `seq`, the key a consumer de-duplicates by.
    pub boot_id: String,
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
    pub length_mm: Option<f64>,
    pub width_mm: Option<f64>,
    pub thickness_mm: Option<f64>,
    /// Measured − nominal, mm.
    pub deviation_mm: PerDimension<Option<f64>>,
    /// Measured − nominal, % of nominal.
    pub deviation_pct: PerDimension<Option<f64>>,
    pub grades: Grades,
    /// Each dimension valid and within its requirement.
    pub dimension_pass: PerDimension<bool>,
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
    /// Max − min of each dimension across those frames, mm.
    pub spread_mm: PerDimension<Option<f64>>,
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
}

fn mm(um: Option<i32>) -> Option<f64> {
    um.map(|v| f64::from(v) / 1000.0)
}

impl ResultRecord {
    /// The record of `stored`, row `id` of the store, made by boot `boot_id`.
    pub fn of(id: i64, boot_id: &str, stored: &StoredResult) -> Self {
        let p = &stored.published;
        let r = &p.report;
        let dims = PerDimension {
            length: r.length,
            width: r.width,
            thickness: r.thickness,
        };
        let [length_spread, width_spread, thickness_spread] = stored.spread_mm;
        Self {
            id,
            boot_id: boot_id.to_owned(),
            seq: p.seq,
            piece_no: p.piece_no,
            piece_tag: p.piece_tag,
            time: rfc3339_us(r.timestamp_us),
            time_us: r.timestamp_us,
            frame_id: r.frame_id,
            latency_ms: r.latency_ms,
            pass: r.pass,
            valid: r.valid,
            length_mm: mm(r.length.value_um),
            width_mm: mm(r.width.value_um),
            thickness_mm: mm(r.thickness.value_um),
            deviation_mm: dims.map(|d: DimensionVerdict| mm(d.deviation_um)),
            deviation_pct: dims.map(|d| d.deviation_cpct.map(|c| f64::from(c) / 100.0)),
            grades: Grades {
                length: r.length.grade,
                width: r.width.grade,
                thickness: r.thickness.grade,
                overall: r.overall_grade,
            },
            dimension_pass: dims.map(|d| d.pass),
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
            spread_mm: PerDimension {
                length: length_spread,
                width: width_spread,
                thickness: thickness_spread,
            },
            recipe_id: r.recipe_id,
            recipe: stored.recipe.clone(),
            master: stored.provenance.master.clone(),
            calibration: stored.provenance.calibration.clone(),
            evidence_report: stored.evidence.report.clone(),
            evidence_cloud: stored.evidence.cloud.clone(),
        }
    }
}

/// `us` since the epoch as RFC 3339 UTC with microseconds (the epoch itself if out of range).
fn rfc3339_us(us: u64) -> String {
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

    fn stored() -> StoredResult {
        let dim = |value_um, deviation_um, grade, pass, too_large| DimensionVerdict {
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
                    length: dim(206_300, 6_300, 4, false, true),
                    width: dim(150_120, 120, 1, true, false),
                    thickness: dim(25_990, -10, 1, true, false),
                    overall_grade: 4,
                    quality: 870,
                    quality_flags: 0b10,
                    recipe_id: 2,
                    timestamp_us: 1_765_785_600_000_123,
                    frame_id: 990,
                    latency_ms: 12,
                },
            },
            recipe: Some(Recipe::nominal(200.0, 150.0, 26.0)),
            buffered: true,
            frames_used: 9,
            spread_mm: [Some(0.25), None, Some(0.03)],
            provenance: Default::default(),
            evidence: Default::default(),
        }
    }

    #[test]
    fn a_record_names_what_the_words_pack() {
        let record = ResultRecord::of(12, "boot", &stored());
        assert_eq!(record.length_mm, Some(206.3));
        assert_eq!(record.deviation_mm.length, Some(6.3));
        assert_eq!(record.deviation_pct.length, Some(3.15));
        assert_eq!(record.failures, vec!["too_long"]);
        assert_eq!(record.flags, vec!["edge_not_found"]);
        assert_eq!(record.time, "2025-12-15T08:00:00.000123Z");
        assert!(!record.dimension_pass.length && record.dimension_pass.width);
        assert_eq!(record.spread_mm.width, None);
    }

    #[test]
    fn a_record_round_trips_through_json() {
        let record = ResultRecord::of(12, "boot", &stored());
        let json = serde_json::to_string(&record).expect("serialise");
        assert!(json.contains("\"length_mm\":206.3"), "{json}");
        let back: ResultRecord = serde_json::from_str(&json).expect("parse");
        assert_eq!(back, record);
    }
}
