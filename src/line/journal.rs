//! The line's event journal: the changes a store records (in order) so that a restart resumes
//! where the PLC left off ([`LineEvent`]), the control state among them ([`ControlState`]),
//! and the recorded state a store gives back on start ([`LineRestore`]).

use super::result::Published;
use crate::verdict::Recipe;

/// What the PLC set that must outlive a restart: the control state and the recipe it applied.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlState {
    /// Measuring is enabled.
    pub measure_enabled: bool,
    /// Buffered (acknowledge) mode.
    pub buffered: bool,
    /// The recipe in force when the PLC submitted it; `None` when the configuration's recipe
    /// is in force.
    pub plc_recipe: Option<Recipe>,
}

/// A change the caller records (in order) so that a restart resumes where the PLC left off.
#[derive(Debug, Clone, PartialEq)]
pub enum LineEvent {
    /// The PLC acknowledged this result; it left the FIFO.
    Acknowledged {
        /// Its `result_seq`.
        seq: u16,
    },
    /// The FIFO was full: this unacknowledged result was dropped to make room.
    Dropped {
        /// Its `result_seq`.
        seq: u16,
    },
    /// The handshake mode changed: every unacknowledged result left the FIFO unread.
    FifoCleared,
    /// The PLC cleared the counters: `piece_no` counts from 1 again.
    CountersCleared,
    /// The control state changed (set by the PLC, or a recipe it submitted applied).
    Control(ControlState),
}

/// A recorded state to resume from (what a store gives back on start).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LineRestore {
    /// Results not yet acknowledged, dropped or cleared, oldest first.
    pub waiting: Vec<Published>,
    /// The last result made durable (shown when the FIFO is empty, and in latest mode).
    pub newest: Option<Published>,
    /// The last `result_seq` used; `None` when none ever was.
    pub last_seq: Option<u16>,
    /// The last `piece_no` used (0 after a clear of the counters).
    pub last_piece_no: u32,
    /// The last `result_seq` the PLC acknowledged (echoed until the PLC writes another).
    pub last_ack_seq: u16,
    /// The PLC's control state; `None` when it never set one (the configuration's holds).
    pub control: Option<ControlState>,
}
