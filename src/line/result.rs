//! A piece's result as the line publishes it: the [`PieceReport`] (verdict, per-measurand
//! values, quality, provenance of the frame) and, once numbered, the [`Published`] result. The
//! verdict's flags are named here ([`VerdictFlag`]) and read from the report itself, so every
//! view (the PLC's verdict word, the store, the history) takes its names from one place.

use crate::measurand::{Measurand, PerMeasurand};
use crate::verdict::MeasurandVerdict;

/// A piece's result (sequence numbers are added on publishing).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PieceReport {
    /// The piece passes.
    pub pass: bool,
    /// The measurement is valid.
    pub valid: bool,
    pub measurands: PerMeasurand<MeasurandVerdict>,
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
    /// A profiled tread's cross-section, skived ends and volume (a recipe with `[profile]`);
    /// `None` for a slab. Held inline, in integers as the registers carry them, so that the
    /// report stays `Copy` and publishing allocates nothing.
    pub profile: Option<ProfileReport>,
}

/// Stations a [`ProfileReport`] holds: as many as the register map's profile block has room
/// for (IR 60–95); a recipe may list no more (`profile.stations_mm`).
pub const PROFILE_STATIONS: usize = crate::verdict::MAX_STATIONS;

/// The thickness at one station of a profiled piece.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StationReport {
    /// Offset from the centre line, µm (the recipe's).
    pub offset_um: i32,
    /// Measured thickness, µm; `None` when not measured.
    pub thickness_um: Option<i32>,
    /// Measured − nominal, µm.
    pub deviation_um: Option<i32>,
    /// ± tolerance, µm (the recipe's).
    pub tolerance_um: i32,
    /// Measured and within ± the tolerance.
    pub pass: bool,
}

/// A profiled piece's result beyond length, width and thickness (which are then its base
/// length, base width and largest thickness), fused over the frames it was seen whole in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ProfileReport {
    /// The profile was measured (in at least one frame).
    pub valid: bool,
    /// Every station and both ends pass (never when not valid).
    pub pass: bool,
    /// Frames fused.
    pub frames: u16,
    /// Width at belt level, wings included, µm.
    pub base_width_um: Option<i32>,
    /// Width of the cap, µm.
    pub cap_width_um: Option<i32>,
    /// Cross-section area, 0.01 mm².
    pub area_mm2_x100: Option<i32>,
    /// RMS of the profile against the nominal, µm.
    pub rms_to_nominal_um: Option<i32>,
    /// End angles from the belt, [leading, trailing], 0.01°.
    pub skive_cdeg: [Option<i16>; 2],
    /// Per end: the angle was fitted to the face the camera saw (false: inferred).
    pub skive_measured: [bool; 2],
    /// Per end: measured and within the recipe's skive tolerance.
    pub skive_pass: [bool; 2],
    /// Length at the base along the centre line, µm.
    pub length_base_um: Option<i32>,
    /// Volume, mm³.
    pub volume_mm3: Option<i32>,
    /// Mass from the recipe's density, mg (`None` without a density).
    pub mass_mg: Option<i32>,
    /// Stations used in [`Self::stations`].
    pub station_count: u8,
    /// Per station, in the recipe's order; the first [`Self::station_count`] hold values.
    pub stations: [StationReport; PROFILE_STATIONS],
}

impl ProfileReport {
    /// The recipe's stations.
    pub fn stations(&self) -> &[StationReport] {
        &self.stations[..usize::from(self.station_count).min(PROFILE_STATIONS)]
    }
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

/// A flag of a piece's verdict: the piece's own and four per measurand. Those with a bit
/// ([`VerdictFlag::bit`]) make up the packed verdict word (the PLC's IR 107 and the history's
/// `verdict_bits`); every flag has a name in the history's `failures`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VerdictFlag {
    /// Piece pass.
    Pass,
    /// Measurement valid.
    Valid,
    /// The measurand is valid and within its requirement.
    MeasurandPass(Measurand),
    /// Below its lower bound (too short, too narrow, too thin).
    TooSmall(Measurand),
    /// Above its upper bound (too long, too wide, too thick).
    TooLarge(Measurand),
    /// Not measured.
    Invalid(Measurand),
}

/// Where a measurand's flags sit in the verdict word.
struct MeasurandBits {
    pass: u16,
    too_small: u16,
    too_large: u16,
    invalid: u16,
}

/// The register map fixes these for the first three measurands; the word has two bits left
/// (14, 15), so a measurand added later returns `None` here and is read from its own registers.
const fn measurand_bits(m: Measurand) -> Option<MeasurandBits> {
    let (pass, too_small, too_large, invalid) = match m {
        Measurand::Length => (1, 5, 6, 11),
        Measurand::Width => (2, 7, 8, 12),
        Measurand::Thickness => (3, 9, 10, 13),
    };
    Some(MeasurandBits {
        pass,
        too_small,
        too_large,
        invalid,
    })
}

impl VerdictFlag {
    /// Every flag: those with a bit in bit order, then any without one.
    pub fn all() -> Vec<Self> {
        let mut flags = vec![Self::Pass, Self::Valid];
        for m in Measurand::ALL {
            flags.extend([
                Self::MeasurandPass(m),
                Self::TooSmall(m),
                Self::TooLarge(m),
                Self::Invalid(m),
            ]);
        }
        flags.sort_by_key(|f| f.bit_number().unwrap_or(u16::MAX));
        flags
    }

    /// Its name (`pass`, `length_pass`, …, `too_short`, …, `thickness_invalid`).
    pub const fn name(self) -> &'static str {
        match self {
            Self::Pass => "pass",
            Self::Valid => "valid",
            Self::MeasurandPass(m) => m.pass_word(),
            Self::TooSmall(m) => m.too_small_word(),
            Self::TooLarge(m) => m.too_large_word(),
            Self::Invalid(m) => m.invalid_word(),
        }
    }

    /// Its bit's number in the packed verdict word, if it has one.
    pub const fn bit_number(self) -> Option<u16> {
        match self {
            Self::Pass => Some(0),
            Self::Valid => Some(4),
            Self::MeasurandPass(m) | Self::TooSmall(m) | Self::TooLarge(m) | Self::Invalid(m) => {
                let Some(bits) = measurand_bits(m) else {
                    return None;
                };
                Some(match self {
                    Self::TooSmall(_) => bits.too_small,
                    Self::TooLarge(_) => bits.too_large,
                    Self::Invalid(_) => bits.invalid,
                    _ => bits.pass,
                })
            }
        }
    }

    /// Its bit in the packed verdict word (0 when it has none).
    pub const fn bit(self) -> u16 {
        match self.bit_number() {
            Some(n) => 1 << n,
            None => 0,
        }
    }

    /// A flag that says what failed (out of tolerance or not measured).
    pub fn is_failure(self) -> bool {
        matches!(
            self,
            Self::TooSmall(_) | Self::TooLarge(_) | Self::Invalid(_)
        )
    }
}

impl PieceReport {
    /// The verdict of one measurand.
    pub fn verdict(&self, m: Measurand) -> &MeasurandVerdict {
        &self.measurands[m]
    }

    /// Whether `flag` holds for this result.
    pub fn has(&self, flag: VerdictFlag) -> bool {
        match flag {
            VerdictFlag::Pass => self.pass,
            VerdictFlag::Valid => self.valid,
            VerdictFlag::MeasurandPass(m) => self.measurands[m].pass,
            VerdictFlag::TooSmall(m) => self.measurands[m].too_small,
            VerdictFlag::TooLarge(m) => self.measurands[m].too_large,
            VerdictFlag::Invalid(m) => self.measurands[m].value_um.is_none(),
        }
    }

    /// The flags that hold, in bit order.
    pub fn verdict_flags(&self) -> impl Iterator<Item = VerdictFlag> + '_ {
        VerdictFlag::all().into_iter().filter(|f| self.has(*f))
    }

    /// The names of what failed, in bit order (`too_long`, `width_invalid`, …).
    pub fn failures(&self) -> Vec<String> {
        self.verdict_flags()
            .filter(|f| f.is_failure())
            .map(|f| f.name().to_owned())
            .collect()
    }

    /// The packed verdict word (bit n: the [`VerdictFlag`] whose bit number is n).
    pub fn verdict_word(&self) -> u16 {
        self.verdict_flags().fold(0, |word, f| word | f.bit())
    }
}
