//! A piece's result as the line publishes it: the [`PieceReport`] (verdict, per-dimension
//! values, quality, provenance of the frame) and, once numbered, the [`Published`] result. The
//! verdict's flags are named here ([`VerdictFlag`]) and read from the report itself, so every
//! view (the PLC's verdict word, the store, the history) takes its names from one place.

use crate::verdict::DimensionVerdict;

/// A piece's result (sequence numbers are added on publishing).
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
    /// Quality flags (the pipeline's PLC bits 0–5).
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

/// A flag of a piece's verdict. The discriminant is its bit in the packed verdict word (the
/// PLC's IR 107 and the history's `verdict_bits`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u16)]
pub enum VerdictFlag {
    /// Piece pass.
    Pass = 0,
    /// Length pass.
    LengthPass = 1,
    /// Width pass.
    WidthPass = 2,
    /// Thickness pass.
    ThicknessPass = 3,
    /// Measurement valid.
    Valid = 4,
    /// Too short.
    TooShort = 5,
    /// Too long.
    TooLong = 6,
    /// Too narrow.
    TooNarrow = 7,
    /// Too wide.
    TooWide = 8,
    /// Too thin.
    TooThin = 9,
    /// Too thick.
    TooThick = 10,
    /// Length invalid.
    LengthInvalid = 11,
    /// Width invalid.
    WidthInvalid = 12,
    /// Thickness invalid.
    ThicknessInvalid = 13,
}

impl VerdictFlag {
    /// Every flag, in bit order.
    pub const ALL: [Self; 14] = [
        Self::Pass,
        Self::LengthPass,
        Self::WidthPass,
        Self::ThicknessPass,
        Self::Valid,
        Self::TooShort,
        Self::TooLong,
        Self::TooNarrow,
        Self::TooWide,
        Self::TooThin,
        Self::TooThick,
        Self::LengthInvalid,
        Self::WidthInvalid,
        Self::ThicknessInvalid,
    ];

    /// Its name (`pass`, `length_pass`, …, `too_short`, …, `thickness_invalid`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Pass => "pass",
            Self::LengthPass => "length_pass",
            Self::WidthPass => "width_pass",
            Self::ThicknessPass => "thickness_pass",
            Self::Valid => "valid",
            Self::TooShort => "too_short",
            Self::TooLong => "too_long",
            Self::TooNarrow => "too_narrow",
            Self::TooWide => "too_wide",
            Self::TooThin => "too_thin",
            Self::TooThick => "too_thick",
            Self::LengthInvalid => "length_invalid",
            Self::WidthInvalid => "width_invalid",
            Self::ThicknessInvalid => "thickness_invalid",
        }
    }

    /// Its bit in the packed verdict word.
    pub const fn bit(self) -> u16 {
        1 << self as u16
    }

    /// A flag that says what failed (out of tolerance or not measured).
    pub fn is_failure(self) -> bool {
        self as u16 >= Self::TooShort as u16
    }
}

impl PieceReport {
    /// Whether `flag` holds for this result.
    pub fn has(&self, flag: VerdictFlag) -> bool {
        let [l, w, t] = [&self.length, &self.width, &self.thickness];
        match flag {
            VerdictFlag::Pass => self.pass,
            VerdictFlag::LengthPass => l.pass,
            VerdictFlag::WidthPass => w.pass,
            VerdictFlag::ThicknessPass => t.pass,
            VerdictFlag::Valid => self.valid,
            VerdictFlag::TooShort => l.too_small,
            VerdictFlag::TooLong => l.too_large,
            VerdictFlag::TooNarrow => w.too_small,
            VerdictFlag::TooWide => w.too_large,
            VerdictFlag::TooThin => t.too_small,
            VerdictFlag::TooThick => t.too_large,
            VerdictFlag::LengthInvalid => l.value_um.is_none(),
            VerdictFlag::WidthInvalid => w.value_um.is_none(),
            VerdictFlag::ThicknessInvalid => t.value_um.is_none(),
        }
    }

    /// The flags that hold, in bit order.
    pub fn verdict_flags(&self) -> impl Iterator<Item = VerdictFlag> + '_ {
        VerdictFlag::ALL.into_iter().filter(|f| self.has(*f))
    }

    /// The names of what failed, in bit order (`too_long`, `width_invalid`, …).
    pub fn failures(&self) -> Vec<String> {
        self.verdict_flags()
            .filter(|f| f.is_failure())
            .map(|f| f.name().to_owned())
            .collect()
    }

    /// The packed verdict word (bit n: [`VerdictFlag`] n).
    pub fn verdict_word(&self) -> u16 {
        self.verdict_flags().fold(0, |word, f| word | f.bit())
    }
}
