//! How a frame source's state reads to the PLC: `camera_state` (IR 2) and the `error_code`
//! (IR 102) that goes with it. The camera module speaks its own [`SourceState`]; only here does
//! it become register codes, so `camera` needs nothing from `plc`.

use super::registers::{CameraState, error_code};
use crate::camera::{LossReason, SourceState};

/// The camera registers for one source state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CameraCodes {
    /// `camera_state`, IR 2.
    pub state: CameraState,
    /// `error_code` while in that state ([`error_code::NONE`] for none).
    pub error_code: u16,
}

impl From<SourceState> for CameraCodes {
    fn from(source: SourceState) -> Self {
        let (state, error_code) = match source {
            SourceState::Streaming => (CameraState::Ok, error_code::NONE),
            // Not opened yet reads as disconnected, as the PLC cannot tell the two apart.
            SourceState::Starting
            | SourceState::Lost {
                reason: LossReason::Failed,
            } => (CameraState::Disconnected, error_code::CAMERA_DISCONNECTED),
            SourceState::Lost {
                reason: LossReason::Stalled,
            } => (CameraState::NoFrames, error_code::NO_FRAMES),
            // Open but silent, or at its end: no frames, yet nothing has failed.
            SourceState::WaitingForFrames | SourceState::Ended => {
                (CameraState::NoFrames, error_code::NONE)
            }
            SourceState::Unreadable => (CameraState::Disconnected, error_code::REPLAY_FAILED),
        };
        Self { state, error_code }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_source_state_has_the_codes_the_plc_always_saw() {
        let lost = |reason| SourceState::Lost { reason };
        let table = [
            (SourceState::Starting, CameraState::Disconnected, 1),
            (SourceState::WaitingForFrames, CameraState::NoFrames, 0),
            (SourceState::Streaming, CameraState::Ok, 0),
            (lost(LossReason::Failed), CameraState::Disconnected, 1),
            (lost(LossReason::Stalled), CameraState::NoFrames, 2),
            (SourceState::Ended, CameraState::NoFrames, 0),
            (SourceState::Unreadable, CameraState::Disconnected, 3),
        ];
        for (source, state, error_code) in table {
            assert_eq!(
                CameraCodes::from(source),
                CameraCodes { state, error_code },
                "{source:?}"
            );
        }
    }
}
