//! How a frame source's state reads in the line state: its camera state and the error that
//! goes with it. The camera module speaks its own [`SourceState`]; only here does it become
//! the line's, so neither `camera` nor `line` needs the other.

use crate::camera::{LossReason, SourceState};
use crate::line::{CameraState, ErrorCode};

/// The line's camera status for one source state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CameraStatus {
    /// The camera's state.
    pub state: CameraState,
    /// The error while in that state ([`ErrorCode::None`] for none).
    pub error: ErrorCode,
}

impl From<SourceState> for CameraStatus {
    fn from(source: SourceState) -> Self {
        let (state, error) = match source {
            SourceState::Streaming => (CameraState::Ok, ErrorCode::None),
            // Not opened yet reads as disconnected, as the PLC cannot tell the two apart.
            SourceState::Starting
            | SourceState::Lost {
                reason: LossReason::Failed,
            } => (CameraState::Disconnected, ErrorCode::CameraDisconnected),
            SourceState::Lost {
                reason: LossReason::Stalled,
            } => (CameraState::NoFrames, ErrorCode::NoFrames),
            // Open but silent, or at its end: no frames, yet nothing has failed.
            SourceState::WaitingForFrames | SourceState::Ended => {
                (CameraState::NoFrames, ErrorCode::None)
            }
            SourceState::Unreadable => (CameraState::Disconnected, ErrorCode::ReplayFailed),
        };
        Self { state, error }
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
            let status = CameraStatus::from(source);
            assert_eq!(
                (status.state, status.error as u16),
                (state, error_code),
                "{source:?}"
            );
        }
    }
}
