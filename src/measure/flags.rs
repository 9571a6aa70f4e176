//! Quality flags of a measurement: which bits exist, their names and the share the PLC sees.

use serde::Serialize;

/// Quality flags. Bits 0–5 are the PLC's `quality_flags` (IR 128); higher bits are treadgauge's
/// own and never reach the PLC register. Serialised as the plain number.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize)]
pub struct Flags(u16);

bitflags::bitflags! {
    impl Flags: u16 {
        /// Too few top points for a trustworthy measurement.
        const LOW_POINT_DENSITY = 1 << 0;
        /// A side of the piece could not be located.
        const EDGE_NOT_FOUND = 1 << 1;
        /// The piece reaches the ROI's or the image's border.
        const PARTLY_OUT_OF_VIEW = 1 << 2;
        /// Motion blur or smear (reserved: not detected from single frames).
        const MOTION = 1 << 3;
        /// The top face has many depth holes.
        const TOO_MANY_HOLES = 1 << 4;
        /// More than one whole piece in view.
        const SEVERAL_PIECES = 1 << 5;
        /// The piece's measurement was cut short while it was in view: the frame source was
        /// lost or measuring was switched off (HR 2 b1). Its result is invalid and published
        /// at once, never later with the frames that came back.
        const INTERRUPTED = 1 << 6;
        /// No piece stands above the belt.
        const NO_PIECE = 1 << 8;
        /// No belt plane was found (empty or unusable frame).
        const NO_BELT = 1 << 9;
        /// The top face is not a plane nearly parallel to the belt.
        const NO_TOP = 1 << 10;
    }
}

/// The bits the PLC map defines (0–5, and 6 in treadgauge's extension).
const PLC_MASK: u16 = 0x7F;

/// The flags' names in people's and JSON's spelling, in bit order.
const NAMES: [(Flags, &str); 10] = [
    (Flags::LOW_POINT_DENSITY, "low_point_density"),
    (Flags::EDGE_NOT_FOUND, "edge_not_found"),
    (Flags::PARTLY_OUT_OF_VIEW, "partly_out_of_view"),
    (Flags::MOTION, "motion"),
    (Flags::TOO_MANY_HOLES, "too_many_holes"),
    (Flags::SEVERAL_PIECES, "several_pieces"),
    (Flags::INTERRUPTED, "interrupted"),
    (Flags::NO_PIECE, "no_piece"),
    (Flags::NO_BELT, "no_belt"),
    (Flags::NO_TOP, "no_top"),
];

impl Flags {
    /// Names of the set flags, for people and JSON.
    pub fn names(self) -> Vec<&'static str> {
        NAMES
            .into_iter()
            .filter(|(flag, _)| self.contains(*flag))
            .map(|(_, name)| name)
            .collect()
    }

    /// The bits the PLC map defines.
    pub fn plc_bits(self) -> u16 {
        self.bits() & PLC_MASK
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bits_names_and_serialisation_stay_the_contract() {
        let flags = Flags::EDGE_NOT_FOUND | Flags::TOO_MANY_HOLES | Flags::NO_TOP;
        assert_eq!(flags.bits(), 0b100_0001_0010);
        assert_eq!(
            flags.names(),
            ["edge_not_found", "too_many_holes", "no_top"]
        );
        assert_eq!(flags.plc_bits(), 0b1_0010);
        assert_eq!(NAMES.len(), Flags::all().iter().count());
    }
}
