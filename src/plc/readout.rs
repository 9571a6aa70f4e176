//! The register map read back, as a PLC sees it: the diagnostics block (IR 0–39) and the result
//! block (IR 100–139) decoded from their words into named values, and the bit fields into the
//! names the contract gives them. The inverse of [`super::encode`], for `treadgauge plc-status`
//! and for tests that play the PLC.

use serde::Serialize;

use super::encode::WordOrder;
use super::registers::{
    INVALID_I16, INVALID_I32, MeasurandSlots, ir, measurand_slots, quality_flags,
};
use crate::line::{
    CameraState, DeviceState, DiagnosticFlag, ErrorCode, RecipeStatus, StatusFlag, VerdictFlag,
};
use crate::measurand::{Measurand, PerMeasurand};

/// Named bits of `status` (IR 101), in bit order: the line's status flags.
pub fn status_bits() -> Vec<(u16, &'static str)> {
    StatusFlag::ALL.map(|f| (f.bit(), f.name())).to_vec()
}

/// Named bits of `verdict` (IR 107), in bit order: the line's verdict flags.
pub fn verdict_bits() -> Vec<(u16, &'static str)> {
    VerdictFlag::all()
        .into_iter()
        .filter(|f| f.bit() != 0)
        .map(|f| (f.bit(), f.name()))
        .collect()
}

/// Named bits of `quality_flags` (IR 128), in bit order.
pub const QUALITY_BITS: [(u16, &str); 7] = [
    (quality_flags::LOW_POINT_DENSITY, "low_point_density"),
    (quality_flags::EDGE_NOT_FOUND, "edge_not_found"),
    (quality_flags::PARTLY_OUT_OF_VIEW, "partly_out_of_view"),
    (quality_flags::MOTION, "motion"),
    (quality_flags::DEPTH_HOLES, "depth_holes"),
    (quality_flags::SEVERAL_PIECES, "several_pieces"),
    (quality_flags::INTERRUPTED, "interrupted"),
];

/// Named bits of `diagnostic_flags` (IR 32, treadgauge's extension), in bit order.
pub fn diagnostic_bits() -> Vec<(u16, &'static str)> {
    DiagnosticFlag::ALL.map(|f| (f.bit(), f.name())).to_vec()
}

/// The names of the bits set in `word`; bits without a name read as `bitN`.
pub fn bit_names(word: u16, names: &[(u16, &'static str)]) -> Vec<String> {
    (0..16)
        .map(|bit| 1u16 << bit)
        .filter(|mask| word & mask != 0)
        .map(|mask| {
            names.iter().find(|(named, _)| *named == mask).map_or_else(
                || format!("bit{}", mask.trailing_zeros()),
                |(_, name)| (*name).to_owned(),
            )
        })
        .collect()
}

/// The name of an `error_code` (IR 102).
pub fn error_name(code: u16) -> &'static str {
    ErrorCode::from_code(code).map_or("unknown", ErrorCode::name)
}

fn device_state_name(code: u16) -> &'static str {
    DeviceState::from_code(code).map_or("unknown", DeviceState::name)
}

fn camera_state_name(code: u16) -> &'static str {
    CameraState::from_code(code).map_or("unknown", CameraState::name)
}

fn recipe_status_name(code: u16) -> &'static str {
    RecipeStatus::from_code(code).map_or("unknown", RecipeStatus::name)
}

/// A code with its name.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Code {
    /// The register's value.
    pub code: u16,
    /// What the contract (or `docs/plc-interface.md`) calls it.
    pub name: &'static str,
}

impl Code {
    fn new(code: u16, name: fn(u16) -> &'static str) -> Self {
        Self {
            code,
            name: name(code),
        }
    }
}

/// The diagnostics block, IR 0–39.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Diagnostics {
    /// `map_version` as "major.minor".
    pub map_version: String,
    /// IR 1.
    pub device_state: Code,
    /// IR 2.
    pub camera_state: Code,
    /// IR 3 / 10.
    pub camera_fps: f64,
    /// IR 4.
    pub active_recipe_id: u16,
    /// IR 5.
    pub recipe_status: Code,
    /// IR 6.
    pub recipe_ack_seq: u16,
    /// IR 7.
    pub result_ack_echo: u16,
    /// IR 8.
    pub plc_heartbeat_echo: u16,
    /// IR 9.
    pub command_ack_seq: u16,
    /// IR 10 (0 ok).
    pub command_result: u16,
    /// IR 11–12.
    pub pieces_total: u32,
    /// IR 13–14.
    pub pieces_failed: u32,
    /// IR 15–16.
    pub results_dropped: u32,
    /// IR 17.
    pub frames_dropped: u16,
    /// IR 18–19.
    pub uptime_s: u32,
    /// IR 20–25: the active recipe's nominals, mm, in [`Measurand::ALL`]'s order (None: the
    /// invalid sentinel).
    pub nominal_mm: [Option<f64>; Measurand::COUNT],
    /// IR 26–28: its required grades, in the same order.
    pub required_grades: [u16; Measurand::COUNT],
    /// IR 29–31 as "major.minor.patch".
    pub software_version: String,
    /// IR 32, by name (treadgauge's extension).
    pub diagnostic_flags: Vec<String>,
}

/// One measurand of the shown result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MeasurandReadout {
    /// Measured, mm (None: invalid).
    pub mm: Option<f64>,
    /// Measured − nominal, mm.
    pub deviation_mm: Option<f64>,
    /// Measured − nominal, % of nominal.
    pub deviation_percent: Option<f64>,
    /// 1–3, 4 outside grade 3, 0 invalid.
    pub grade: u16,
}

/// The result block, IR 100–139.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ResultBlock {
    /// IR 100.
    pub heartbeat: u16,
    /// IR 101, by name.
    pub status: Vec<String>,
    /// IR 102.
    pub error: Code,
    /// IR 103.
    pub results_buffered: u16,
    /// IR 104 (0: nothing published yet).
    pub result_seq: u16,
    /// IR 139; differs from `result_seq` when the read was torn.
    pub result_seq_tail: u16,
    /// IR 105–106.
    pub piece_no: u32,
    /// IR 107, by name.
    pub verdict: Vec<String>,
    /// IR 108.
    pub overall_grade: u16,
    /// IR 109–126, keyed by measurand (`length`, …).
    #[serde(flatten)]
    pub measurands: PerMeasurand<MeasurandReadout>,
    /// IR 127.
    pub quality_permille: u16,
    /// IR 128, by name.
    pub quality_flags: Vec<String>,
    /// IR 129.
    pub recipe_id: u16,
    /// IR 130–131.
    pub piece_tag: u32,
    /// IR 132–135, UTC µs of the frame the verdict rests on.
    pub timestamp_us: u64,
    /// IR 136–137.
    pub frame_id: u32,
    /// IR 138.
    pub latency_ms: u16,
}

/// Both blocks, read one after the other.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Readout {
    /// IR 0–39.
    pub diagnostics: Diagnostics,
    /// IR 100–139.
    pub result: ResultBlock,
}

/// Reads multi-word values out of one block of registers in the map's word order.
struct Words<'a> {
    words: &'a [u16],
    order: WordOrder,
}

impl Words<'_> {
    fn u16(&self, at: usize) -> u16 {
        self.words[at]
    }

    fn u32(&self, at: usize) -> u32 {
        let (high, low) = match self.order {
            WordOrder::Abcd => (self.words[at], self.words[at + 1]),
            WordOrder::Cdab => (self.words[at + 1], self.words[at]),
        };
        (u32::from(high) << 16) | u32::from(low)
    }

    fn u64(&self, at: usize) -> u64 {
        let high = u64::from(self.u32(at));
        let low = u64::from(self.u32(at + 2));
        match self.order {
            WordOrder::Abcd => (high << 32) | low,
            WordOrder::Cdab => (low << 32) | high,
        }
    }

    fn mm(&self, at: usize) -> Option<f64> {
        let um = self.u32(at) as i32;
        (um != INVALID_I32).then(|| f64::from(um) / 1000.0)
    }

    fn percent(&self, at: usize) -> Option<f64> {
        let cpct = self.words[at] as i16;
        (cpct != INVALID_I16).then(|| f64::from(cpct) / 100.0)
    }
}

/// A block of the wrong length.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("the {block} block needs {expected} registers, got {got}")]
pub struct BlockLengthError {
    /// Which block.
    pub block: &'static str,
    /// Its length.
    pub expected: usize,
    /// What was given.
    pub got: usize,
}

fn check_length(
    block: &'static str,
    words: &[u16],
    expected: usize,
) -> Result<(), BlockLengthError> {
    if words.len() == expected {
        Ok(())
    } else {
        Err(BlockLengthError {
            block,
            expected,
            got: words.len(),
        })
    }
}

/// Decodes IR 0–39.
pub fn diagnostics(words: &[u16], order: WordOrder) -> Result<Diagnostics, BlockLengthError> {
    check_length("diagnostics", words, ir::DIAGNOSTICS.len())?;
    let w = Words { words, order };
    let version = w.u16(ir::MAP_VERSION);
    let software = &words[ir::SOFTWARE_VERSION..ir::SOFTWARE_VERSION + 3];
    Ok(Diagnostics {
        map_version: format!("{}.{}", version >> 8, version & 0xff),
        device_state: Code::new(w.u16(ir::DEVICE_STATE), device_state_name),
        camera_state: Code::new(w.u16(ir::CAMERA_STATE), camera_state_name),
        camera_fps: f64::from(w.u16(ir::CAMERA_FPS_X10)) / 10.0,
        active_recipe_id: w.u16(ir::ACTIVE_RECIPE_ID),
        recipe_status: Code::new(w.u16(ir::RECIPE_STATUS), recipe_status_name),
        recipe_ack_seq: w.u16(ir::RECIPE_ACK_SEQ),
        result_ack_echo: w.u16(ir::RESULT_ACK_ECHO),
        plc_heartbeat_echo: w.u16(ir::PLC_HEARTBEAT_ECHO),
        command_ack_seq: w.u16(ir::COMMAND_ACK_SEQ),
        command_result: w.u16(ir::COMMAND_RESULT),
        pieces_total: w.u32(ir::PIECES_TOTAL),
        pieces_failed: w.u32(ir::PIECES_FAILED),
        results_dropped: w.u32(ir::RESULTS_DROPPED),
        frames_dropped: w.u16(ir::FRAMES_DROPPED),
        uptime_s: w.u32(ir::UPTIME_S),
        nominal_mm: Measurand::ALL.map(|m| w.mm(measurand_slots(m).active_nominal_um)),
        required_grades: Measurand::ALL.map(|m| w.u16(measurand_slots(m).active_required_grade)),
        software_version: format!("{}.{}.{}", software[0], software[1], software[2]),
        diagnostic_flags: bit_names(w.u16(ir::DIAGNOSTIC_FLAGS), &diagnostic_bits()),
    })
}

/// Decodes IR 100–139.
pub fn result_block(words: &[u16], order: WordOrder) -> Result<ResultBlock, BlockLengthError> {
    check_length("result", words, ir::RESULT_BLOCK.len())?;
    let base = ir::RESULT_BLOCK.start;
    let w = Words { words, order };
    let at = |register: usize| register - base;
    let measurand = |slots: MeasurandSlots| MeasurandReadout {
        mm: w.mm(at(slots.value_um)),
        deviation_mm: w.mm(at(slots.deviation_um)),
        deviation_percent: w.percent(at(slots.deviation_cpct)),
        grade: w.u16(at(slots.grade)),
    };
    Ok(ResultBlock {
        heartbeat: w.u16(at(ir::HEARTBEAT)),
        status: bit_names(w.u16(at(ir::STATUS)), &status_bits()),
        error: Code::new(w.u16(at(ir::ERROR_CODE)), error_name),
        results_buffered: w.u16(at(ir::RESULTS_BUFFERED)),
        result_seq: w.u16(at(ir::RESULT_SEQ)),
        result_seq_tail: w.u16(at(ir::RESULT_SEQ_TAIL)),
        piece_no: w.u32(at(ir::PIECE_NO)),
        verdict: bit_names(w.u16(at(ir::VERDICT)), &verdict_bits()),
        overall_grade: w.u16(at(ir::OVERALL_GRADE)),
        measurands: PerMeasurand::from_fn(|m| measurand(measurand_slots(m))),
        quality_permille: w.u16(at(ir::QUALITY_PERMILLE)),
        quality_flags: bit_names(w.u16(at(ir::QUALITY_FLAGS)), &QUALITY_BITS),
        recipe_id: w.u16(at(ir::RECIPE_ID)),
        piece_tag: w.u32(at(ir::PIECE_TAG)),
        timestamp_us: w.u64(at(ir::TIMESTAMP_US)),
        frame_id: w.u32(at(ir::FRAME_ID)),
        latency_ms: w.u16(at(ir::LATENCY_MS)),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::line::PieceReport;
    use crate::measurand::Measurand::Length;
    use crate::plc::map::{MapSettings, PlcMap};
    use crate::verdict::{Recipe, judge_piece};

    fn map(order: WordOrder) -> PlcMap {
        let settings = MapSettings {
            fifo_depth: 4,
            holding_read_only: false,
            plc_heartbeat_timeout_ms: 2000,
            word_order: order,
            buffered: true,
            replay: true,
            version: [1, 2, 3],
        };
        PlcMap::new(settings, Some(Recipe::nominal(200.0, 150.0, 26.0)), 0)
    }

    fn readout(map: &PlcMap, order: WordOrder) -> Readout {
        let words = map.input_registers(0);
        Readout {
            diagnostics: diagnostics(&words[ir::DIAGNOSTICS], order).expect("diagnostics"),
            result: result_block(&words[ir::RESULT_BLOCK], order).expect("result"),
        }
    }

    #[test]
    fn a_published_result_reads_back_as_it_was_judged_in_both_word_orders() {
        for order in [WordOrder::Abcd, WordOrder::Cdab] {
            let mut map = map(order);
            let recipe = Recipe::nominal(200.0, 150.0, 26.0);
            let judged = judge_piece(
                &recipe,
                PerMeasurand::from_fn(|m| Some([203.5, 150.2, 26.0][m.index()])),
            );
            map.publish(PieceReport {
                pass: judged.pass,
                valid: true,
                measurands: judged.measurands,
                overall_grade: u16::from(judged.overall_grade),
                quality: 900,
                quality_flags: 0,
                recipe_id: judged.recipe_id,
                timestamp_us: 0x0123_4567_89ab,
                frame_id: 77,
                latency_ms: 12,
                profile: None,
            });
            let read = readout(&map, order);
            let d = &read.diagnostics;
            assert_eq!(
                (d.map_version.as_str(), d.software_version.as_str()),
                ("1.2", "1.2.3")
            );
            assert!(d.diagnostic_flags.is_empty());
            assert_eq!(d.nominal_mm, [Some(200.0), Some(150.0), Some(26.0)]);
            assert_eq!(d.pieces_total, 1);
            let r = &read.result;
            assert_eq!((r.result_seq, r.result_seq_tail, r.piece_no), (1, 1, 1));
            assert_eq!(r.measurands[Length].mm, Some(203.5));
            assert_eq!(r.measurands[Length].deviation_mm, Some(3.5));
            assert_eq!(r.measurands[Length].deviation_percent, Some(1.75));
            assert_eq!(r.timestamp_us, 0x0123_4567_89ab, "{order:?}");
            assert_eq!((r.frame_id, r.latency_ms), (77, 12));
            assert!(r.status.contains(&"result_available".to_owned()));
            assert!(r.verdict.contains(&"valid".to_owned()));
            assert!(
                r.verdict.contains(&"length_pass".to_owned()),
                "{:?}",
                r.verdict
            );
        }
    }

    #[test]
    fn an_empty_map_reads_invalid_dimensions_and_no_result() {
        let read = readout(&map(WordOrder::Abcd), WordOrder::Abcd);
        assert_eq!(read.result.result_seq, 0);
        assert_eq!(read.result.measurands[Length].mm, None);
        assert_eq!(read.result.error.name, "none");
    }

    #[test]
    fn unnamed_bits_and_wrong_lengths_are_reported() {
        assert_eq!(bit_names(1 << 15 | 1, &verdict_bits()), ["pass", "bit15"]);
        assert_eq!(
            result_block(&[0; 39], WordOrder::Abcd),
            Err(BlockLengthError {
                block: "result",
                expected: 40,
                got: 39
            })
        );
    }
}
