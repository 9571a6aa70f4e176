//! The line's device status in named values: the camera's state, the error in force, the
//! device state it implies, the recipe and command outcomes, the status and diagnostic flags,
//! and [`LineStatus`], one snapshot of them all with the counters. Every name a consumer
//! reads (`camera_ok`, `drift`, `out_of_spec`, …) is spelled here once; a transport (the PLC's
//! registers) only places these values at its addresses and bits.

/// The camera's state. The discriminants are the codes the line reports (the PLC's IR 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u16)]
pub enum CameraState {
    /// Frames arrive.
    #[default]
    Ok = 0,
    /// The camera is gone.
    Disconnected = 1,
    /// No frames arrive.
    NoFrames = 2,
    /// Frames arrive but carry no usable depth.
    DepthInvalid = 3,
}

impl CameraState {
    /// The one whose code is `code`.
    pub fn from_code(code: u16) -> Option<Self> {
        Self::ALL.into_iter().find(|c| *c as u16 == code)
    }

    /// Every state, in code order.
    pub const ALL: [Self; 4] = [
        Self::Ok,
        Self::Disconnected,
        Self::NoFrames,
        Self::DepthInvalid,
    ];

    /// Its name (`ok`, `disconnected`, `no_frames`, `depth_invalid`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Ok => "ok",
            Self::Disconnected => "disconnected",
            Self::NoFrames => "no_frames",
            Self::DepthInvalid => "depth_invalid",
        }
    }
}

/// The error in force (`none` when all is well). The discriminants are the codes the line
/// reports (the PLC's IR 102, the error table in `docs/plc-interface.md`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u16)]
pub enum ErrorCode {
    /// No error.
    #[default]
    None = 0,
    /// The camera is disconnected.
    CameraDisconnected = 1,
    /// The camera delivers no frames (stalled).
    NoFrames = 2,
    /// The recording being replayed failed or ended.
    ReplayFailed = 3,
    /// The configured recipe is invalid.
    RecipeInvalid = 4,
    /// The measurement worker stopped.
    WorkerStopped = 5,
    /// The belt has moved against its taught reference (camera bumped or sagging).
    Drift = 6,
}

impl ErrorCode {
    /// The one whose code is `code`.
    pub fn from_code(code: u16) -> Option<Self> {
        Self::ALL.into_iter().find(|c| *c as u16 == code)
    }

    /// Every code, in code order.
    pub const ALL: [Self; 7] = [
        Self::None,
        Self::CameraDisconnected,
        Self::NoFrames,
        Self::ReplayFailed,
        Self::RecipeInvalid,
        Self::WorkerStopped,
        Self::Drift,
    ];

    /// Its name (`none`, `camera_disconnected`, …).
    pub fn name(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::CameraDisconnected => "camera_disconnected",
            Self::NoFrames => "no_frames",
            Self::ReplayFailed => "replay_failed",
            Self::RecipeInvalid => "recipe_invalid",
            Self::WorkerStopped => "worker_stopped",
            Self::Drift => "drift",
        }
    }

    /// A camera (or replay) error: cleared when the camera reports no error.
    pub fn is_camera(self) -> bool {
        matches!(
            self,
            Self::CameraDisconnected | Self::NoFrames | Self::ReplayFailed
        )
    }
}

/// The device state (NAMUR NE 107's categories). The discriminants are the line's codes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u16)]
pub enum DeviceState {
    /// Ok.
    #[default]
    Ok = 0,
    /// Maintenance (the result store cannot write, or lost results).
    Maintenance = 1,
    /// Out of spec (the belt drifted).
    OutOfSpec = 2,
    /// Function check.
    FunctionCheck = 3,
    /// Failure (camera, replay or worker down).
    Failure = 4,
}

impl DeviceState {
    /// The one whose code is `code`.
    pub fn from_code(code: u16) -> Option<Self> {
        Self::ALL.into_iter().find(|c| *c as u16 == code)
    }

    /// Every state, in code order.
    pub const ALL: [Self; 5] = [
        Self::Ok,
        Self::Maintenance,
        Self::OutOfSpec,
        Self::FunctionCheck,
        Self::Failure,
    ];

    /// Its name (`ok`, `maintenance`, `out_of_spec`, `function_check`, `failure`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Ok => "ok",
            Self::Maintenance => "maintenance",
            Self::OutOfSpec => "out_of_spec",
            Self::FunctionCheck => "function_check",
            Self::Failure => "failure",
        }
    }
}

/// What became of the last recipe the PLC submitted. The discriminants are the line's codes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u16)]
pub enum RecipeStatus {
    /// The last recipe written is in force.
    #[default]
    Applied = 0,
    /// Valid, applies at the next piece boundary.
    Pending = 1,
    /// Refused: invalid values.
    Rejected = 2,
}

impl RecipeStatus {
    /// The one whose code is `code`.
    pub fn from_code(code: u16) -> Option<Self> {
        Self::ALL.into_iter().find(|c| *c as u16 == code)
    }

    /// Every status, in code order.
    pub const ALL: [Self; 3] = [Self::Applied, Self::Pending, Self::Rejected];

    /// Its name (`applied`, `pending`, `rejected`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Applied => "applied",
            Self::Pending => "pending",
            Self::Rejected => "rejected",
        }
    }
}

/// The outcome of the last command. The discriminants are the line's codes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u16)]
pub enum CommandResult {
    /// The command ran.
    #[default]
    Ok = 0,
    /// The command is unknown.
    Failed = 1,
}

/// A flag of the line's status. The discriminant is its bit in the packed status word.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u16)]
pub enum StatusFlag {
    /// Running, recipe valid, camera ok.
    Ready = 0,
    /// An unacknowledged result is shown (buffered mode).
    ResultAvailable = 1,
    /// A piece is being measured.
    Busy = 2,
    /// An error is in force.
    Fault = 3,
    /// The camera delivers frames.
    CameraOk = 4,
    /// The active recipe is valid.
    RecipeValid = 5,
    /// A result was dropped from the full FIFO (latched until cleared).
    BufferOverflow = 6,
    /// The PLC's heartbeat has not changed within the timeout.
    PlcHeartbeatLost = 7,
    /// Buffered (acknowledge) mode.
    BufferedMode = 8,
    /// Frames come from a recording.
    Replay = 9,
}

impl StatusFlag {
    /// Every flag, in bit order.
    pub const ALL: [Self; 10] = [
        Self::Ready,
        Self::ResultAvailable,
        Self::Busy,
        Self::Fault,
        Self::CameraOk,
        Self::RecipeValid,
        Self::BufferOverflow,
        Self::PlcHeartbeatLost,
        Self::BufferedMode,
        Self::Replay,
    ];

    /// Its name (`ready`, `result_available`, …, `camera_ok`, …).
    pub fn name(self) -> &'static str {
        match self {
            Self::Ready => "ready",
            Self::ResultAvailable => "result_available",
            Self::Busy => "busy",
            Self::Fault => "fault",
            Self::CameraOk => "camera_ok",
            Self::RecipeValid => "recipe_valid",
            Self::BufferOverflow => "buffer_overflow",
            Self::PlcHeartbeatLost => "plc_heartbeat_lost",
            Self::BufferedMode => "buffered_mode",
            Self::Replay => "replay",
        }
    }

    /// Its bit in the packed status word.
    pub const fn bit(self) -> u16 {
        1 << self as u16
    }
}

/// A diagnostic flag (treadgauge's own, beside the status). The discriminant is its bit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u16)]
pub enum DiagnosticFlag {
    /// The configured `running_direction` is more than 15° off the direction the pieces move
    /// in: lengths and widths may be swapped. Stands until the service restarts.
    RunningDirectionMismatch = 0,
    /// The result store cannot write: results wait in memory (bounded) and are written when it
    /// can; verdicts go on. Clears by itself once they are written.
    StoreFailing = 1,
    /// Results were lost from the result store (found at start: a lost journal, a truncated,
    /// emptied or damaged file; or more waited in memory than it holds): logged and recorded
    /// in its `losses` table; `result_seq` was never reused. Latched until latched errors are
    /// cleared (command 2).
    StoreLoss = 2,
}

impl DiagnosticFlag {
    /// Every flag, in bit order.
    pub const ALL: [Self; 3] = [
        Self::RunningDirectionMismatch,
        Self::StoreFailing,
        Self::StoreLoss,
    ];

    /// Its name (`running_direction_mismatch`, `store_failing`, `store_loss`).
    pub fn name(self) -> &'static str {
        match self {
            Self::RunningDirectionMismatch => "running_direction_mismatch",
            Self::StoreFailing => "store_failing",
            Self::StoreLoss => "store_loss",
        }
    }

    /// Its bit in the packed diagnostic word.
    pub const fn bit(self) -> u16 {
        1 << self as u16
    }
}

/// The status flags, by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StatusFlags {
    /// Recipe valid, camera ok and measuring enabled.
    pub ready: bool,
    /// Buffered mode and a result waits for its acknowledge.
    pub result_available: bool,
    /// A piece is in flight.
    pub busy: bool,
    /// An error is in force.
    pub fault: bool,
    /// The camera delivers frames.
    pub camera_ok: bool,
    /// The active recipe is valid.
    pub recipe_valid: bool,
    /// The overflow latch.
    pub buffer_overflow: bool,
    /// The PLC's heartbeat timed out.
    pub plc_heartbeat_lost: bool,
    /// Buffered (acknowledge) mode.
    pub buffered_mode: bool,
    /// Frames come from a recording.
    pub replay: bool,
}

impl StatusFlags {
    /// Whether `flag` is on.
    pub fn is_on(&self, flag: StatusFlag) -> bool {
        match flag {
            StatusFlag::Ready => self.ready,
            StatusFlag::ResultAvailable => self.result_available,
            StatusFlag::Busy => self.busy,
            StatusFlag::Fault => self.fault,
            StatusFlag::CameraOk => self.camera_ok,
            StatusFlag::RecipeValid => self.recipe_valid,
            StatusFlag::BufferOverflow => self.buffer_overflow,
            StatusFlag::PlcHeartbeatLost => self.plc_heartbeat_lost,
            StatusFlag::BufferedMode => self.buffered_mode,
            StatusFlag::Replay => self.replay,
        }
    }

    /// The flags that are on, in bit order.
    pub fn on(&self) -> impl Iterator<Item = StatusFlag> + '_ {
        StatusFlag::ALL.into_iter().filter(|f| self.is_on(*f))
    }

    /// The names of the flags that are on, in bit order.
    pub fn names(&self) -> Vec<String> {
        self.on().map(|f| f.name().to_owned()).collect()
    }

    /// The packed status word (bit n: [`StatusFlag`] n).
    pub fn word(&self) -> u16 {
        self.on().fold(0, |word, f| word | f.bit())
    }
}

/// The line's status at one instant: what a PLC, the status page or `/metrics` reads.
#[derive(Debug, Clone, PartialEq)]
pub struct LineStatus {
    /// Follows from the error and the drift alarm.
    pub device_state: DeviceState,
    /// The camera.
    pub camera_state: CameraState,
    /// Camera frames per second × 10.
    pub camera_fps_x10: u16,
    /// The error in force.
    pub error: ErrorCode,
    /// The status flags.
    pub flags: StatusFlags,
    /// The diagnostic flags, packed (bit n: [`DiagnosticFlag`] n).
    pub diagnostic_flags: u16,
    /// The line's heartbeat (+1 every 100 ms).
    pub heartbeat: u16,
    /// The PLC's heartbeat as last written.
    pub plc_heartbeat: u16,
    /// The last `result_seq` the PLC acknowledged (written).
    pub last_ack_seq: u16,
    /// The sequence number of the last command run.
    pub command_ack_seq: u16,
    /// Its outcome.
    pub command_result: CommandResult,
    /// The id of the recipe in force (0: none valid).
    pub active_recipe_id: u16,
    /// What became of the last recipe submitted.
    pub recipe_status: RecipeStatus,
    /// The sequence number of the last recipe submission processed.
    pub recipe_ack_seq: u16,
    /// Pieces published since counters were cleared.
    pub pieces_total: u32,
    /// Of those, failed.
    pub pieces_failed: u32,
    /// Results dropped from the full FIFO since counters were cleared.
    pub results_dropped: u32,
    /// Frames dropped since counters were cleared.
    pub frames_dropped: u64,
    /// Since the start, s.
    pub uptime_s: u32,
    /// Unacknowledged results (buffered mode), the shown one included.
    pub results_waiting: usize,
    /// Measuring is enabled.
    pub measure_enabled: bool,
    /// Buffered (acknowledge) mode.
    pub buffered: bool,
    /// Software version (major, minor, patch).
    pub version: [u16; 3],
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_code_reads_back_as_its_value() {
        for c in CameraState::ALL {
            assert_eq!(CameraState::from_code(c as u16), Some(c), "{}", c.name());
        }
        for e in ErrorCode::ALL {
            assert_eq!(ErrorCode::from_code(e as u16), Some(e), "{}", e.name());
        }
        for d in DeviceState::ALL {
            assert_eq!(DeviceState::from_code(d as u16), Some(d), "{}", d.name());
        }
        for r in RecipeStatus::ALL {
            assert_eq!(RecipeStatus::from_code(r as u16), Some(r), "{}", r.name());
        }
        assert_eq!(CameraState::from_code(4), None);
        assert_eq!(ErrorCode::from_code(7), None);
        assert_eq!(DeviceState::from_code(5), None);
        assert_eq!(RecipeStatus::from_code(3), None);
    }

    #[test]
    fn only_camera_and_replay_errors_are_the_cameras() {
        let camera: Vec<&str> = ErrorCode::ALL
            .into_iter()
            .filter(|e| e.is_camera())
            .map(ErrorCode::name)
            .collect();
        assert_eq!(
            camera,
            ["camera_disconnected", "no_frames", "replay_failed"]
        );
    }

    #[test]
    fn each_flag_has_its_own_bit_and_name() {
        let mut word = 0;
        for (n, f) in StatusFlag::ALL.into_iter().enumerate() {
            assert_eq!(f.bit(), 1 << n, "{}", f.name());
            assert_eq!(word & f.bit(), 0);
            word |= f.bit();
        }
        let mut diagnostic = 0;
        for (n, f) in DiagnosticFlag::ALL.into_iter().enumerate() {
            assert_eq!(f.bit(), 1 << n, "{}", f.name());
            diagnostic |= f.bit();
        }
        assert_eq!(diagnostic, 0b111);
        let mut names: Vec<&str> = StatusFlag::ALL.into_iter().map(StatusFlag::name).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), StatusFlag::ALL.len());
    }

    #[test]
    fn the_status_word_packs_the_named_flags_in_bit_order() {
        let flags = StatusFlags {
            ready: true,
            fault: true,
            buffer_overflow: true,
            replay: true,
            ..StatusFlags::default()
        };
        assert_eq!(flags.word(), 1 | 1 << 3 | 1 << 6 | 1 << 9);
        assert_eq!(
            flags.names(),
            ["ready", "fault", "buffer_overflow", "replay"]
        );
        assert!(flags.is_on(StatusFlag::Fault));
        assert!(!flags.is_on(StatusFlag::CameraOk));
        assert_eq!(StatusFlags::default().word(), 0);
        // Each flag alone sets exactly its bit.
        for f in StatusFlag::ALL {
            let mut one = StatusFlags::default();
            let field = match f {
                StatusFlag::Ready => &mut one.ready,
                StatusFlag::ResultAvailable => &mut one.result_available,
                StatusFlag::Busy => &mut one.busy,
                StatusFlag::Fault => &mut one.fault,
                StatusFlag::CameraOk => &mut one.camera_ok,
                StatusFlag::RecipeValid => &mut one.recipe_valid,
                StatusFlag::BufferOverflow => &mut one.buffer_overflow,
                StatusFlag::PlcHeartbeatLost => &mut one.plc_heartbeat_lost,
                StatusFlag::BufferedMode => &mut one.buffered_mode,
                StatusFlag::Replay => &mut one.replay,
            };
            *field = true;
            assert_eq!(one.word(), f.bit(), "{}", f.name());
        }
    }
}
