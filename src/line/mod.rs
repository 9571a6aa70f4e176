//! The line state, transport-neutral: what the inspection line sees and what the PLC asked of
//! it, with the Modbus registers, the store, MQTT, the status page and `/metrics` as its views.
//!
//! - [`status`]: device status in named values (camera, error, device state, status and
//!   diagnostic flags) and [`LineStatus`], one snapshot with the counters.
//! - [`result`]: a piece's result ([`PieceReport`], [`Published`]) and its named verdict flags.
//! - [`state`]: [`Line`], the state itself: results queue, counters, control, recipe
//!   selection, and the commands a transport decodes ([`LineCommands`]).
//! - [`journal`]: the events a store records and the state it gives back ([`LineRestore`]).
//! - [`shared`]: the one lock every task and transport holds the line under.
//!
//! Pure but for [`shared`] (a lock and the clock its milliseconds count from): no
//! configuration, no I/O. It imports only `verdict`; `plc`, `store`, `plant` and `daemon`
//! import it, never the other way.

pub mod journal;
mod queue;
pub mod result;
pub mod shared;
pub mod state;
pub mod status;

pub use journal::{ControlState, LineEvent, LineRestore};
pub use result::{
    PROFILE_STATIONS, PieceReport, ProfileReport, Published, StationReport, VerdictFlag,
};
pub use shared::{Durable, LineJournal, SharedLine};
pub use state::{Command, Control, Line, LineCommands, LineSettings};
pub use status::{
    CameraState, CommandResult, DeviceState, DiagnosticFlag, ErrorCode, LineStatus, RecipeStatus,
    StatusFlag, StatusFlags,
};
