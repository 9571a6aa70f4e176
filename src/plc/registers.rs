//! The register map of `plc-interface.md` (map version 1.2: the contract's 1.0 and treadgauge's
//! extensions, IR 32 diagnostic flags (1.1) and the profile block IR 40–99 (1.2)) in code: every address, bit and code
//! the PLC programmer writes against, named once. The contract fixes them for good once shipped,
//! so nothing else in `plc` spells a bare address or bit. Addresses are 0-based PDU addresses;
//! 32- and 64-bit values start at the named address and span 2 or 4 registers. The *names* of
//! status, verdict and diagnostic bits and of the codes are the line state's (`crate::line`);
//! here each is given its place in the contract.

use std::ops::Range;

use crate::line::{
    CommandResult, DeviceState, DiagnosticFlag, ErrorCode, RecipeStatus, StatusFlag, VerdictFlag,
};

pub use crate::line::CameraState;
use crate::measurand::Measurand;

/// `map_version`, IR 0: 1.2 (the contract's 1.0, plus IR 32 [`ir::DIAGNOSTIC_FLAGS`] in 1.1
/// and the profile block [`ir::PROFILE_BLOCK`] in 1.2, both in space 1.0 left unused:
/// "additions go into reserved space and bump map_version").
pub const MAP_VERSION: u16 = 0x0102;
/// The invalid / not measured sentinel of int32 lengths.
pub const INVALID_I32: i32 = i32::MIN;
/// The invalid sentinel of int16 relative deviations.
pub const INVALID_I16: i16 = i16::MIN;

/// Input registers (FC04), also readable as holding registers at [`hr::INPUT_MIRROR`] + n.
pub mod ir {
    use super::Range;

    /// The diagnostics block, IR 0–39 (33–39 reserved, read as 0).
    pub const DIAGNOSTICS: Range<usize> = 0..40;
    /// The result block, IR 100–139, read in one request.
    pub const RESULT_BLOCK: Range<usize> = 100..140;
    /// The profile block, IR 40–99 (map 1.2): a profiled tread's result, read with the result
    /// block in one request (IR 40–139) so that both are one snapshot.
    pub const PROFILE_BLOCK: Range<usize> = 40..100;
    /// Registers 0…139 as one snapshot.
    pub const COUNT: usize = 140;

    // Diagnostics.
    /// u16, [`super::MAP_VERSION`].
    pub const MAP_VERSION: usize = 0;
    /// u16, a [`super::device_state`] code.
    pub const DEVICE_STATE: usize = 1;
    /// u16, a [`super::CameraState`] code.
    pub const CAMERA_STATE: usize = 2;
    /// u16, frames per second × 10.
    pub const CAMERA_FPS_X10: usize = 3;
    /// u16.
    pub const ACTIVE_RECIPE_ID: usize = 4;
    /// u16, a [`super::recipe_status`] code.
    pub const RECIPE_STATUS: usize = 5;
    /// u16, echo of HR 20 once processed.
    pub const RECIPE_ACK_SEQ: usize = 6;
    /// u16, last HR 0 seen.
    pub const RESULT_ACK_ECHO: usize = 7;
    /// u16, echo of HR 1.
    pub const PLC_HEARTBEAT_ECHO: usize = 8;
    /// u16, echo of HR 4 once processed.
    pub const COMMAND_ACK_SEQ: usize = 9;
    /// u16, a [`super::command_result`] code.
    pub const COMMAND_RESULT: usize = 10;
    /// u32.
    pub const PIECES_TOTAL: usize = 11;
    /// u32.
    pub const PIECES_FAILED: usize = 13;
    /// u32.
    pub const RESULTS_DROPPED: usize = 15;
    /// u16, saturating.
    pub const FRAMES_DROPPED: usize = 17;
    /// u32.
    pub const UPTIME_S: usize = 18;
    /// i32 µm, IR 20–21.
    pub const ACTIVE_NOMINAL_LENGTH_UM: usize = 20;
    /// i32 µm, IR 22–23.
    pub const ACTIVE_NOMINAL_WIDTH_UM: usize = 22;
    /// i32 µm, IR 24–25.
    pub const ACTIVE_NOMINAL_THICKNESS_UM: usize = 24;
    /// u16, 1–3.
    pub const ACTIVE_REQUIRED_LENGTH_GRADE: usize = 26;
    /// u16, 1–3.
    pub const ACTIVE_REQUIRED_WIDTH_GRADE: usize = 27;
    /// u16, 1–3.
    pub const ACTIVE_REQUIRED_THICKNESS_GRADE: usize = 28;
    /// 3 × u16: major, minor, patch (IR 29–31).
    pub const SOFTWARE_VERSION: usize = 29;
    /// [`super::diagnostic_flags`] bits (treadgauge's extension, map 1.1).
    pub const DIAGNOSTIC_FLAGS: usize = 32;

    // The profile block (map 1.2). All 0 while the shown result has no profile (a slab
    // recipe, or no result shown).
    /// u16, the `result_seq` of the shown result when it has a profile; 0 otherwise.
    pub const PROFILE_SEQ: usize = 40;
    /// [`super::profile_flags`] bits.
    pub const PROFILE_FLAGS: usize = 41;
    /// u16, the recipe's stations (0–12).
    pub const STATION_COUNT: usize = 42;
    /// Bits, b k: station k passes.
    pub const STATION_PASS: usize = 43;
    /// i32 µm, width at belt level.
    pub const BASE_WIDTH_UM: usize = 44;
    /// i32 µm.
    pub const CAP_WIDTH_UM: usize = 46;
    /// i32, 0.01 mm².
    pub const AREA_MM2_X100: usize = 48;
    /// i32 µm.
    pub const RMS_TO_NOMINAL_UM: usize = 50;
    /// i16, 0.01°, the leading end's angle from the belt.
    pub const SKIVE_LEAD_CDEG: usize = 52;
    /// i16, 0.01°.
    pub const SKIVE_TRAIL_CDEG: usize = 53;
    /// i32 µm, the length at the base along the centre line.
    pub const LENGTH_BASE_UM: usize = 54;
    /// i32 mm³.
    pub const VOLUME_MM3: usize = 56;
    /// i32 mg (invalid without a density).
    pub const MASS_MG: usize = 58;
    /// 12 × i32 µm, station k's thickness at `STATION_THICKNESS_UM + 2k`.
    pub const STATION_THICKNESS_UM: usize = 60;
    /// 12 × i16 µm, station k's measured − nominal at `STATION_DEV_UM + k` (saturating).
    pub const STATION_DEV_UM: usize = 84;
    /// u16, copy of [`PROFILE_SEQ`]; a difference means a torn read.
    pub const PROFILE_SEQ_TAIL: usize = 99;

    // The result block.
    /// u16, +1 every 100 ms.
    pub const HEARTBEAT: usize = 100;
    /// [`super::status`] bits.
    pub const STATUS: usize = 101;
    /// u16, an [`super::error_code`].
    pub const ERROR_CODE: usize = 102;
    /// u16, unacknowledged results, the shown one included.
    pub const RESULTS_BUFFERED: usize = 103;
    /// u16, 1…65535, skips 0.
    pub const RESULT_SEQ: usize = 104;
    /// u32.
    pub const PIECE_NO: usize = 105;
    /// [`super::verdict_bits`].
    pub const VERDICT: usize = 107;
    /// u16, worst of the three grades; 0 if any is invalid.
    pub const OVERALL_GRADE: usize = 108;
    /// u16, SW scale.
    pub const LENGTH_GRADE: usize = 109;
    /// u16, SW scale.
    pub const WIDTH_GRADE: usize = 110;
    /// u16, ST scale.
    pub const THICKNESS_GRADE: usize = 111;
    /// i32.
    pub const LENGTH_UM: usize = 112;
    /// i32.
    pub const WIDTH_UM: usize = 114;
    /// i32.
    pub const THICKNESS_UM: usize = 116;
    /// i32, measured − nominal.
    pub const LENGTH_DEV_UM: usize = 118;
    /// i32.
    pub const WIDTH_DEV_UM: usize = 120;
    /// i32.
    pub const THICKNESS_DEV_UM: usize = 122;
    /// i16, 0.01 %.
    pub const LENGTH_DEV_CPCT: usize = 124;
    /// i16.
    pub const WIDTH_DEV_CPCT: usize = 125;
    /// i16.
    pub const THICKNESS_DEV_CPCT: usize = 126;
    /// u16, 0–1000.
    pub const QUALITY_PERMILLE: usize = 127;
    /// [`super::quality_flags`] bits.
    pub const QUALITY_FLAGS: usize = 128;
    /// u16, the recipe the verdict was judged against.
    pub const RECIPE_ID: usize = 129;
    /// u32, the PLC's tag (HR 5–6) latched for this piece.
    pub const PIECE_TAG: usize = 130;
    /// u64, UTC µs of the frame the verdict rests on.
    pub const TIMESTAMP_US: usize = 132;
    /// u32.
    pub const FRAME_ID: usize = 136;
    /// u16, frame capture to verdict published.
    pub const LATENCY_MS: usize = 138;
    /// u16, copy of [`RESULT_SEQ`]; a difference means a torn read.
    pub const RESULT_SEQ_TAIL: usize = 139;
}

/// Holding registers (FC03 / FC06 / FC16): PLC → treadgauge.
pub mod hr {
    use super::Range;

    /// HR 0–20.
    pub const COUNT: usize = 21;
    /// HR 7–9: inside the block but unmapped; writes answer 02.
    pub const UNMAPPED: Range<usize> = 7..10;
    /// Input register n reads as holding register `INPUT_MIRROR + n` (read-only).
    pub const INPUT_MIRROR: usize = 1000;

    /// u16, the result_seq the PLC consumed.
    pub const RESULT_ACK_SEQ: usize = 0;
    /// u16, changed by the PLC at least every 500 ms.
    pub const PLC_HEARTBEAT: usize = 1;
    /// [`super::control`] bits.
    pub const CONTROL: usize = 2;
    /// u16, a [`super::command`] code.
    pub const COMMAND: usize = 3;
    /// u16; the command runs when this changes.
    pub const COMMAND_SEQ: usize = 4;
    /// u32, HR 5–6, the cutter's id of the next piece.
    pub const NEXT_PIECE_TAG: usize = 5;
    /// u16; first register of the recipe block HR 10–20.
    pub const RECIPE_ID: usize = 10;
    /// i32 µm, > 0.
    pub const NOMINAL_LENGTH_UM: usize = 11;
    /// i32 µm, > 0.
    pub const NOMINAL_WIDTH_UM: usize = 13;
    /// i32 µm, > 0.
    pub const NOMINAL_THICKNESS_UM: usize = 15;
    /// u16, 1–3.
    pub const REQUIRED_LENGTH_GRADE: usize = 17;
    /// u16, 1–3.
    pub const REQUIRED_WIDTH_GRADE: usize = 18;
    /// u16, 1–3.
    pub const REQUIRED_THICKNESS_GRADE: usize = 19;
    /// u16, written last; a change validates and applies HR 10–19 as a whole.
    pub const RECIPE_APPLY_SEQ: usize = 20;
}

/// Modbus quantity limits per request (the protocol's, not the map's).
pub mod quantity {
    /// Most registers in one FC03/FC04 read.
    pub const MAX_READ: u16 = 125;
    /// Most registers in one FC16 write.
    pub const MAX_WRITE: u16 = 123;
}

/// Control bits, HR 2.
pub mod control {
    /// 1: acknowledge handshake with FIFO (the default); 0: latest result only.
    pub const BUFFERED_MODE: u16 = 1 << 0;
    /// Measuring enabled (default 1).
    pub const MEASURE_ENABLE: u16 = 1 << 1;
    /// Every defined bit; others are refused with exception 03.
    pub const ALL: u16 = BUFFERED_MODE | MEASURE_ENABLE;
}

/// Command codes, HR 3.
pub mod command {
    /// No command.
    pub const NONE: u16 = 0;
    /// Clear counters (piece_no, pieces, results and frames dropped).
    pub const CLEAR_COUNTERS: u16 = 1;
    /// Clear latched errors, overflow and the drift alarm.
    pub const CLEAR_LATCHED: u16 = 2;
    /// The highest code a write may carry.
    pub const LAST: u16 = CLEAR_LATCHED;
}

/// `command_result` codes, IR 10.
pub mod command_result {
    use super::CommandResult;

    /// The command ran.
    pub const OK: u16 = CommandResult::Ok as u16;
    /// The command is unknown.
    pub const FAILED: u16 = CommandResult::Failed as u16;
}

/// Status bits, IR 101: the line's [`StatusFlag`]s.
pub mod status {
    use super::StatusFlag;

    /// Running, recipe valid, camera ok.
    pub const READY: u16 = StatusFlag::Ready.bit();
    /// An unacknowledged result is shown (buffered mode).
    pub const RESULT_AVAILABLE: u16 = StatusFlag::ResultAvailable.bit();
    /// A piece is being measured.
    pub const BUSY: u16 = StatusFlag::Busy.bit();
    /// error_code ≠ 0.
    pub const FAULT: u16 = StatusFlag::Fault.bit();
    /// The camera delivers frames.
    pub const CAMERA_OK: u16 = StatusFlag::CameraOk.bit();
    /// The active recipe is valid.
    pub const RECIPE_VALID: u16 = StatusFlag::RecipeValid.bit();
    /// A result was dropped from the full FIFO (latched until cleared).
    pub const BUFFER_OVERFLOW: u16 = StatusFlag::BufferOverflow.bit();
    /// The PLC's heartbeat has not changed within the timeout.
    pub const PLC_HEARTBEAT_LOST: u16 = StatusFlag::PlcHeartbeatLost.bit();
    /// Buffered (acknowledge) mode.
    pub const BUFFERED_MODE: u16 = StatusFlag::BufferedMode.bit();
    /// Frames come from a recording.
    pub const REPLAY: u16 = StatusFlag::Replay.bit();
}

/// Where one measurand sits in the map: its values in the result block, the active recipe's
/// nominal and grade in the diagnostics block, and the PLC's recipe block. The map's version
/// fixes these for the first three; a measurand added later gets registers in a documented
/// extension range here (the `match` makes the compiler ask for them).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MeasurandSlots {
    /// IR, u16 grade.
    pub grade: usize,
    /// IR, i32 µm.
    pub value_um: usize,
    /// IR, i32 µm, measured − nominal.
    pub deviation_um: usize,
    /// IR, i16 0.01 %.
    pub deviation_cpct: usize,
    /// IR, i32 µm: the active recipe's nominal.
    pub active_nominal_um: usize,
    /// IR, u16: the active recipe's required grade.
    pub active_required_grade: usize,
    /// HR, i32 µm: the nominal of the recipe the PLC writes.
    pub recipe_nominal_um: usize,
    /// HR, u16: its required grade.
    pub recipe_required_grade: usize,
}

/// The registers of `m`.
pub const fn measurand_slots(m: Measurand) -> MeasurandSlots {
    match m {
        Measurand::Length => MeasurandSlots {
            grade: ir::LENGTH_GRADE,
            value_um: ir::LENGTH_UM,
            deviation_um: ir::LENGTH_DEV_UM,
            deviation_cpct: ir::LENGTH_DEV_CPCT,
            active_nominal_um: ir::ACTIVE_NOMINAL_LENGTH_UM,
            active_required_grade: ir::ACTIVE_REQUIRED_LENGTH_GRADE,
            recipe_nominal_um: hr::NOMINAL_LENGTH_UM,
            recipe_required_grade: hr::REQUIRED_LENGTH_GRADE,
        },
        Measurand::Width => MeasurandSlots {
            grade: ir::WIDTH_GRADE,
            value_um: ir::WIDTH_UM,
            deviation_um: ir::WIDTH_DEV_UM,
            deviation_cpct: ir::WIDTH_DEV_CPCT,
            active_nominal_um: ir::ACTIVE_NOMINAL_WIDTH_UM,
            active_required_grade: ir::ACTIVE_REQUIRED_WIDTH_GRADE,
            recipe_nominal_um: hr::NOMINAL_WIDTH_UM,
            recipe_required_grade: hr::REQUIRED_WIDTH_GRADE,
        },
        Measurand::Thickness => MeasurandSlots {
            grade: ir::THICKNESS_GRADE,
            value_um: ir::THICKNESS_UM,
            deviation_um: ir::THICKNESS_DEV_UM,
            deviation_cpct: ir::THICKNESS_DEV_CPCT,
            active_nominal_um: ir::ACTIVE_NOMINAL_THICKNESS_UM,
            active_required_grade: ir::ACTIVE_REQUIRED_THICKNESS_GRADE,
            recipe_nominal_um: hr::NOMINAL_THICKNESS_UM,
            recipe_required_grade: hr::REQUIRED_THICKNESS_GRADE,
        },
    }
}

/// Verdict bits, IR 107: the line's [`VerdictFlag`]s.
pub mod verdict_bits {
    use super::VerdictFlag;
    use crate::measurand::Measurand;

    /// Piece pass.
    pub const PASS: u16 = VerdictFlag::Pass.bit();
    /// Length pass.
    pub const LENGTH_PASS: u16 = VerdictFlag::MeasurandPass(Measurand::Length).bit();
    /// Width pass.
    pub const WIDTH_PASS: u16 = VerdictFlag::MeasurandPass(Measurand::Width).bit();
    /// Thickness pass.
    pub const THICKNESS_PASS: u16 = VerdictFlag::MeasurandPass(Measurand::Thickness).bit();
    /// Measurement valid.
    pub const VALID: u16 = VerdictFlag::Valid.bit();
    /// Too short.
    pub const TOO_SHORT: u16 = VerdictFlag::TooSmall(Measurand::Length).bit();
    /// Too long.
    pub const TOO_LONG: u16 = VerdictFlag::TooLarge(Measurand::Length).bit();
    /// Too narrow.
    pub const TOO_NARROW: u16 = VerdictFlag::TooSmall(Measurand::Width).bit();
    /// Too wide.
    pub const TOO_WIDE: u16 = VerdictFlag::TooLarge(Measurand::Width).bit();
    /// Too thin.
    pub const TOO_THIN: u16 = VerdictFlag::TooSmall(Measurand::Thickness).bit();
    /// Too thick.
    pub const TOO_THICK: u16 = VerdictFlag::TooLarge(Measurand::Thickness).bit();
    /// Length invalid.
    pub const LENGTH_INVALID: u16 = VerdictFlag::Invalid(Measurand::Length).bit();
    /// Width invalid.
    pub const WIDTH_INVALID: u16 = VerdictFlag::Invalid(Measurand::Width).bit();
    /// Thickness invalid.
    pub const THICKNESS_INVALID: u16 = VerdictFlag::Invalid(Measurand::Thickness).bit();
}

/// Quality flag bits, IR 128. The measuring pipeline produces them (`QualityFlags::plc_bits`;
/// `measure` imports nothing from here), so they are listed for the contract's sake.
pub mod quality_flags {
    /// Low point density.
    pub const LOW_POINT_DENSITY: u16 = 1 << 0;
    /// Edge not found.
    pub const EDGE_NOT_FOUND: u16 = 1 << 1;
    /// Piece partly out of view.
    pub const PARTLY_OUT_OF_VIEW: u16 = 1 << 2;
    /// Motion / smear.
    pub const MOTION: u16 = 1 << 3;
    /// Too many depth holes.
    pub const DEPTH_HOLES: u16 = 1 << 4;
    /// More than one piece in view.
    pub const SEVERAL_PIECES: u16 = 1 << 5;
    /// Measurement interrupted: the source was lost or measuring switched off while the piece
    /// was in view (treadgauge's extension in the register's unused bits).
    pub const INTERRUPTED: u16 = 1 << 6;
}

/// Profile flag bits, IR 41 (map 1.2).
pub mod profile_flags {
    /// The profile was measured.
    pub const VALID: u16 = 1 << 0;
    /// Every station and both ends pass.
    pub const PASS: u16 = 1 << 1;
    /// The leading end's angle is within tolerance.
    pub const SKIVE_LEAD_PASS: u16 = 1 << 2;
    /// The trailing end's angle is within tolerance.
    pub const SKIVE_TRAIL_PASS: u16 = 1 << 3;
    /// The leading end's angle was fitted to the face the camera saw (0: inferred).
    pub const SKIVE_LEAD_MEASURED: u16 = 1 << 4;
    /// The trailing end's angle was fitted to its face.
    pub const SKIVE_TRAIL_MEASURED: u16 = 1 << 5;
}

/// Diagnostic flag bits, IR 32 (treadgauge's extension in the contract's reserved space): the
/// line's [`DiagnosticFlag`]s.
pub mod diagnostic_flags {
    use super::DiagnosticFlag;

    /// The configured `running_direction` is more than 15° off the direction the pieces move
    /// in: lengths and widths may be swapped. Stands until the service restarts.
    pub const RUNNING_DIRECTION_MISMATCH: u16 = DiagnosticFlag::RunningDirectionMismatch.bit();
    /// The result store cannot write; results wait in memory. Clears once written.
    pub const STORE_FAILING: u16 = DiagnosticFlag::StoreFailing.bit();
    /// Results were lost from the result store. Latched until command 2.
    pub const STORE_LOSS: u16 = DiagnosticFlag::StoreLoss.bit();
}

/// `device_state` codes, IR 1: the line's [`DeviceState`].
pub mod device_state {
    use super::DeviceState;

    /// Ok.
    pub const OK: u16 = DeviceState::Ok as u16;
    /// Maintenance.
    pub const MAINTENANCE: u16 = DeviceState::Maintenance as u16;
    /// Out of spec (the belt drifted).
    pub const OUT_OF_SPEC: u16 = DeviceState::OutOfSpec as u16;
    /// Function check.
    pub const FUNCTION_CHECK: u16 = DeviceState::FunctionCheck as u16;
    /// Failure (camera, replay or worker down).
    pub const FAILURE: u16 = DeviceState::Failure as u16;
}

/// `recipe_status` codes, IR 5: the line's [`RecipeStatus`].
pub mod recipe_status {
    use super::RecipeStatus;

    /// The last recipe written is in force.
    pub const APPLIED: u16 = RecipeStatus::Applied as u16;
    /// Valid, applies at the next piece boundary.
    pub const PENDING: u16 = RecipeStatus::Pending as u16;
    /// Refused: invalid values.
    pub const REJECTED: u16 = RecipeStatus::Rejected as u16;
}

/// `error_code`, IR 102 (the error table in `docs/plc-interface.md`): the line's [`ErrorCode`].
pub mod error_code {
    use super::ErrorCode;

    /// No error.
    pub const NONE: u16 = ErrorCode::None as u16;
    /// The camera is disconnected.
    pub const CAMERA_DISCONNECTED: u16 = ErrorCode::CameraDisconnected as u16;
    /// The camera delivers no frames (stalled).
    pub const NO_FRAMES: u16 = ErrorCode::NoFrames as u16;
    /// The recording being replayed failed or ended.
    pub const REPLAY_FAILED: u16 = ErrorCode::ReplayFailed as u16;
    /// The configured recipe is invalid.
    pub const RECIPE_INVALID: u16 = ErrorCode::RecipeInvalid as u16;
    /// The measurement worker stopped.
    pub const WORKER_STOPPED: u16 = ErrorCode::WorkerStopped as u16;
    /// The belt has moved against its taught reference (camera bumped or sagging).
    pub const DRIFT: u16 = ErrorCode::Drift as u16;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::measure::Flags;

    /// The contract's bit positions and codes, written out: the line's names may be reordered
    /// in code, but never move on the wire.
    #[test]
    fn the_contract_s_bits_and_codes_stay_where_they_are() {
        let status_bits = [
            status::READY,
            status::RESULT_AVAILABLE,
            status::BUSY,
            status::FAULT,
            status::CAMERA_OK,
            status::RECIPE_VALID,
            status::BUFFER_OVERFLOW,
            status::PLC_HEARTBEAT_LOST,
            status::BUFFERED_MODE,
            status::REPLAY,
        ];
        let verdict = [
            verdict_bits::PASS,
            verdict_bits::LENGTH_PASS,
            verdict_bits::WIDTH_PASS,
            verdict_bits::THICKNESS_PASS,
            verdict_bits::VALID,
            verdict_bits::TOO_SHORT,
            verdict_bits::TOO_LONG,
            verdict_bits::TOO_NARROW,
            verdict_bits::TOO_WIDE,
            verdict_bits::TOO_THIN,
            verdict_bits::TOO_THICK,
            verdict_bits::LENGTH_INVALID,
            verdict_bits::WIDTH_INVALID,
            verdict_bits::THICKNESS_INVALID,
        ];
        for (bits, count) in [(&status_bits[..], 10), (&verdict[..], 14)] {
            let expected: Vec<u16> = (0..count).map(|bit| 1 << bit).collect();
            assert_eq!(bits, &expected[..]);
        }
        assert_eq!(diagnostic_flags::RUNNING_DIRECTION_MISMATCH, 1);
        let errors = [
            error_code::NONE,
            error_code::CAMERA_DISCONNECTED,
            error_code::NO_FRAMES,
            error_code::REPLAY_FAILED,
            error_code::RECIPE_INVALID,
            error_code::WORKER_STOPPED,
            error_code::DRIFT,
        ];
        assert_eq!(errors, [0, 1, 2, 3, 4, 5, 6]);
        let devices = [
            device_state::OK,
            device_state::MAINTENANCE,
            device_state::OUT_OF_SPEC,
            device_state::FUNCTION_CHECK,
            device_state::FAILURE,
        ];
        assert_eq!(devices, [0, 1, 2, 3, 4]);
        let recipes = [
            recipe_status::APPLIED,
            recipe_status::PENDING,
            recipe_status::REJECTED,
        ];
        assert_eq!(recipes, [0, 1, 2]);
        assert_eq!((command_result::OK, command_result::FAILED), (0, 1));
        let cameras = CameraState::ALL.map(|c| c as u16);
        assert_eq!(cameras, [0, 1, 2, 3]);
    }

    /// The PLC's quality flag bits are the pipeline's bits 0–6, one for one, and no other flag
    /// of the pipeline reaches the register: the map and the pipeline cannot drift apart.
    #[test]
    fn quality_flags_are_the_pipelines_plc_bits() {
        let pairs = [
            (quality_flags::LOW_POINT_DENSITY, Flags::LOW_POINT_DENSITY),
            (quality_flags::EDGE_NOT_FOUND, Flags::EDGE_NOT_FOUND),
            (quality_flags::PARTLY_OUT_OF_VIEW, Flags::PARTLY_OUT_OF_VIEW),
            (quality_flags::MOTION, Flags::MOTION),
            (quality_flags::DEPTH_HOLES, Flags::TOO_MANY_HOLES),
            (quality_flags::SEVERAL_PIECES, Flags::SEVERAL_PIECES),
            (quality_flags::INTERRUPTED, Flags::INTERRUPTED),
        ];
        for (bit, (register, flag)) in pairs.into_iter().enumerate() {
            assert_eq!(register, 1 << bit, "quality_flags bit {bit}");
            assert_eq!(flag.bits(), register, "{flag:?}");
            assert_eq!(flag.plc_bits(), register, "{flag:?} reaches the PLC");
        }
        let mapped = Flags::from_bits_retain(pairs.iter().fold(0, |all, (bit, _)| all | bit));
        // Every other flag stays off the PLC's bits.
        assert_eq!(Flags::all().plc_bits(), mapped.bits());
    }
}
