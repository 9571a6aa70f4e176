//! Encoding for the PLC: a piece's published result into the result block, a recipe and the
//! line's status flags into their words, 32- and 64-bit values into 16-bit registers in the
//! configured word order. Pure and stateless: the line state decides *what* is shown, this
//! module only *how*.

use super::registers::{INVALID_I16, INVALID_I32, ir, measurand_slots};
use crate::line::{PieceReport, Published, StatusFlags};
use crate::measurand::Measurand;
use crate::verdict::Recipe;

/// Order of the 16-bit words of 32- and 64-bit values, in both directions: what treadgauge
/// writes into the input registers and what it reads from the PLC's holding registers (HR 5–6,
/// the recipe block HR 11–16). A 64-bit value's four words are reversed as a whole under
/// [`WordOrder::Cdab`] (lowest word first), so each of its halves reads as a CDAB u32.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WordOrder {
    /// High word first (the map's default).
    #[default]
    Abcd,
    /// Low word first.
    Cdab,
}

impl WordOrder {
    /// The two registers of a u32, in register order.
    pub fn u32_words(self, value: u32) -> [u16; 2] {
        let (hi, lo) = ((value >> 16) as u16, value as u16);
        match self {
            WordOrder::Abcd => [hi, lo],
            WordOrder::Cdab => [lo, hi],
        }
    }

    /// The u32 two registers hold, in register order.
    pub fn u32_from(self, words: [u16; 2]) -> u32 {
        let [hi, lo] = match self {
            WordOrder::Abcd => words,
            WordOrder::Cdab => [words[1], words[0]],
        };
        u32::from(hi) << 16 | u32::from(lo)
    }

    /// The four registers of a u64, in register order.
    pub fn u64_words(self, value: u64) -> [u16; 4] {
        let words = [
            (value >> 48) as u16,
            (value >> 32) as u16,
            (value >> 16) as u16,
            value as u16,
        ];
        match self {
            WordOrder::Abcd => words,
            WordOrder::Cdab => [words[3], words[2], words[1], words[0]],
        }
    }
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
        self.words[at..at + 2].copy_from_slice(&self.order.u32_words(value));
    }

    /// An i32 (two's complement) at `at`, `at + 1`.
    pub fn put_i32(&mut self, at: usize, value: i32) {
        self.put_u32(at, value as u32);
    }

    /// A u64 at `at` … `at + 3`.
    pub fn put_u64(&mut self, at: usize, value: u64) {
        self.words[at..at + 4].copy_from_slice(&self.order.u64_words(value));
    }
}

/// The status word, IR 101: the line's status flags at their bits ([`super::registers::status`]).
pub fn status_word(flags: &StatusFlags) -> u16 {
    flags.word()
}

/// The verdict word, IR 107: the report's verdict flags at their bits
/// ([`super::registers::verdict_bits`]).
pub fn verdict_word(report: &PieceReport) -> u16 {
    report.verdict_word()
}

/// The piece part of the result block (IR 104–139) for the result shown, or the invalid
/// sentinels in the value registers when there is none yet (everything else stays 0).
pub fn encode_shown(out: &mut InputWords, shown: Option<&Published>) {
    let Some(p) = shown else {
        for at in Measurand::ALL.map(measurand_slots) {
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
    for (m, d) in r.measurands.iter() {
        let at = measurand_slots(m);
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
    for (m, spec) in r.specs.iter() {
        let at = measurand_slots(m);
        out.put_i32(at.active_nominal_um, um(spec.nominal_mm));
        out.words[at.active_required_grade] = u16::from(spec.grade);
    }
}

/// Millimetres to the map's integer micrometres.
pub fn um(mm: f64) -> i32 {
    (mm * 1000.0).round() as i32
}
