//! Encoding for the PLC: a piece's report into the result block, a recipe and status flags into
//! their words, 32- and 64-bit values into 16-bit registers in the configured word order. Pure and
//! stateless: the map's handshake state decides *what* is shown, this module only *how*.

use super::registers::{INVALID_I16, INVALID_I32, ir, status, verdict_bits};
use crate::verdict::{DimensionVerdict, Recipe};

/// Order of the 16-bit words of 32- and 64-bit values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WordOrder {
    /// High word first (the map's default).
    #[default]
    Abcd,
    /// Low word first.
    Cdab,
}

/// A piece's result as the PLC sees it (sequence numbers are added on publishing).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PieceReport {
    /// The piece passes.
    pub pass: bool,
    /// The measurement is valid.
    pub valid: bool,
    pub length: DimensionVerdict,
    pub width: DimensionVerdict,
    pub thickness: DimensionVerdict,
    /// Worst grade, 0 if any invalid.
    pub overall_grade: u16,
    /// Confidence 0–1000.
    pub quality: u16,
    /// Quality flags (PLC bits 0–5).
    pub quality_flags: u16,
    /// Recipe judged against.
    pub recipe_id: u16,
    /// UTC µs of the frame the verdict rests on.
    pub timestamp_us: u64,
    /// Camera frame number.
    pub frame_id: u32,
    /// Frame capture to publication, ms.
    pub latency_ms: u16,
}

/// A published result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Published {
    /// `result_seq`, 1…65535.
    pub seq: u16,
    /// `piece_no`.
    pub piece_no: u32,
    /// The PLC's tag latched for this piece.
    pub piece_tag: u32,
    /// The result.
    pub report: PieceReport,
}

/// Input registers 0…139 being filled, with the word order of wide values.
pub struct InputWords {
    /// The registers.
    pub words: [u16; ir::COUNT],
    /// Word order of 32- and 64-bit values.
    order: WordOrder,
}

impl InputWords {
    /// All zero.
    pub fn new(order: WordOrder) -> Self {
        Self {
            words: [0; ir::COUNT],
            order,
        }
    }

    /// A u32 at `at`, `at + 1`.
    pub fn put_u32(&mut self, at: usize, value: u32) {
        let (hi, lo) = ((value >> 16) as u16, value as u16);
        (self.words[at], self.words[at + 1]) = match self.order {
            WordOrder::Abcd => (hi, lo),
            WordOrder::Cdab => (lo, hi),
        };
    }

    /// An i32 (two's complement) at `at`, `at + 1`.
    pub fn put_i32(&mut self, at: usize, value: i32) {
        self.put_u32(at, value as u32);
    }

    /// A u64 at `at` … `at + 3`.
    pub fn put_u64(&mut self, at: usize, value: u64) {
        let words = [
            (value >> 48) as u16,
            (value >> 32) as u16,
            (value >> 16) as u16,
            value as u16,
        ];
        let ordered = match self.order {
            WordOrder::Abcd => words,
            WordOrder::Cdab => [words[3], words[2], words[1], words[0]],
        };
        self.words[at..at + 4].copy_from_slice(&ordered);
    }
}

/// The word with the bit of every pair that is on.
fn bits(pairs: &[(u16, bool)]) -> u16 {
    pairs
        .iter()
        .filter(|(_, on)| *on)
        .fold(0, |word, (bit, _)| word | bit)
}

/// What the status word (IR 101) is made of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StatusInputs {
    /// The active recipe is valid.
    pub recipe_valid: bool,
    /// The camera delivers frames.
    pub camera_ok: bool,
    /// The PLC enables measuring (HR 2 b1).
    pub measure_enabled: bool,
    /// Buffered (acknowledge) mode.
    pub buffered: bool,
    /// The FIFO holds an unacknowledged result.
    pub result_waiting: bool,
    /// A piece is in flight.
    pub busy: bool,
    /// error_code ≠ 0.
    pub fault: bool,
    /// The overflow latch.
    pub overflow: bool,
    /// The PLC's heartbeat timed out.
    pub plc_heartbeat_lost: bool,
    /// Frames come from a recording.
    pub replay: bool,
}

/// The status word, IR 101.
pub fn status_word(s: &StatusInputs) -> u16 {
    bits(&[
        (
            status::READY,
            s.recipe_valid && s.camera_ok && s.measure_enabled,
        ),
        (status::RESULT_AVAILABLE, s.buffered && s.result_waiting),
        (status::BUSY, s.busy),
        (status::FAULT, s.fault),
        (status::CAMERA_OK, s.camera_ok),
        (status::RECIPE_VALID, s.recipe_valid),
        (status::BUFFER_OVERFLOW, s.overflow),
        (status::PLC_HEARTBEAT_LOST, s.plc_heartbeat_lost),
        (status::BUFFERED_MODE, s.buffered),
        (status::REPLAY, s.replay),
    ])
}

/// The verdict word, IR 107.
pub fn verdict_word(report: &PieceReport) -> u16 {
    let [l, w, t] = [&report.length, &report.width, &report.thickness];
    bits(&[
        (verdict_bits::PASS, report.pass),
        (verdict_bits::LENGTH_PASS, l.pass),
        (verdict_bits::WIDTH_PASS, w.pass),
        (verdict_bits::THICKNESS_PASS, t.pass),
        (verdict_bits::VALID, report.valid),
        (verdict_bits::TOO_SHORT, l.too_small),
        (verdict_bits::TOO_LONG, l.too_large),
        (verdict_bits::TOO_NARROW, w.too_small),
        (verdict_bits::TOO_WIDE, w.too_large),
        (verdict_bits::TOO_THIN, t.too_small),
        (verdict_bits::TOO_THICK, t.too_large),
        (verdict_bits::LENGTH_INVALID, l.value_um.is_none()),
        (verdict_bits::WIDTH_INVALID, w.value_um.is_none()),
        (verdict_bits::THICKNESS_INVALID, t.value_um.is_none()),
    ])
}

/// Where one dimension's values sit in the result block.
struct DimensionAddresses {
    grade: usize,
    value_um: usize,
    deviation_um: usize,
    deviation_cpct: usize,
}

/// Length, width, thickness, in that order.
const DIMENSIONS: [DimensionAddresses; 3] = [
    DimensionAddresses {
        grade: ir::LENGTH_GRADE,
        value_um: ir::LENGTH_UM,
        deviation_um: ir::LENGTH_DEV_UM,
        deviation_cpct: ir::LENGTH_DEV_CPCT,
    },
    DimensionAddresses {
        grade: ir::WIDTH_GRADE,
        value_um: ir::WIDTH_UM,
        deviation_um: ir::WIDTH_DEV_UM,
        deviation_cpct: ir::WIDTH_DEV_CPCT,
    },
    DimensionAddresses {
        grade: ir::THICKNESS_GRADE,
        value_um: ir::THICKNESS_UM,
        deviation_um: ir::THICKNESS_DEV_UM,
        deviation_cpct: ir::THICKNESS_DEV_CPCT,
    },
];

/// The piece part of the result block (IR 104–139) for the result shown, or the invalid
/// sentinels in the value registers when there is none yet (everything else stays 0).
pub fn encode_shown(out: &mut InputWords, shown: Option<&Published>) {
    let Some(p) = shown else {
        for at in &DIMENSIONS {
            out.put_i32(at.value_um, INVALID_I32);
            out.put_i32(at.deviation_um, INVALID_I32);
            out.words[at.deviation_cpct] = INVALID_I16 as u16;
        }
        return;
    };
    let r = &p.report;
    out.words[ir::RESULT_SEQ] = p.seq;
    out.put_u32(ir::PIECE_NO, p.piece_no);
    out.words[ir::VERDICT] = verdict_word(r);
    out.words[ir::OVERALL_GRADE] = r.overall_grade;
    for (at, d) in DIMENSIONS.iter().zip([&r.length, &r.width, &r.thickness]) {
        out.words[at.grade] = u16::from(d.grade);
        out.put_i32(at.value_um, d.value_um.unwrap_or(INVALID_I32));
        out.put_i32(at.deviation_um, d.deviation_um.unwrap_or(INVALID_I32));
        out.words[at.deviation_cpct] = d.deviation_cpct.unwrap_or(INVALID_I16) as u16;
    }
    out.words[ir::QUALITY_PERMILLE] = r.quality;
    out.words[ir::QUALITY_FLAGS] = r.quality_flags;
    out.words[ir::RECIPE_ID] = r.recipe_id;
    out.put_u32(ir::PIECE_TAG, p.piece_tag);
    out.put_u64(ir::TIMESTAMP_US, r.timestamp_us);
    out.put_u32(ir::FRAME_ID, r.frame_id);
    out.words[ir::LATENCY_MS] = r.latency_ms;
    out.words[ir::RESULT_SEQ_TAIL] = p.seq;
}

/// The active recipe's nominals and required grades (IR 20–28); left 0 without one.
pub fn encode_active_recipe(out: &mut InputWords, recipe: Option<&Recipe>) {
    let Some(r) = recipe else { return };
    let nominals = [
        ir::ACTIVE_NOMINAL_LENGTH_UM,
        ir::ACTIVE_NOMINAL_WIDTH_UM,
        ir::ACTIVE_NOMINAL_THICKNESS_UM,
    ];
    let grades = [
        ir::ACTIVE_REQUIRED_LENGTH_GRADE,
        ir::ACTIVE_REQUIRED_WIDTH_GRADE,
        ir::ACTIVE_REQUIRED_THICKNESS_GRADE,
    ];
    for ((nominal, grade), spec) in
        nominals
            .into_iter()
            .zip(grades)
            .zip([&r.length, &r.width, &r.thickness])
    {
        out.put_i32(nominal, um(spec.nominal_mm));
        out.words[grade] = u16::from(spec.grade);
    }
}

/// Millimetres to the map's integer micrometres.
pub fn um(mm: f64) -> i32 {
    (mm * 1000.0).round() as i32
}
