//! The OPC UA server beside Modbus: a second view of the line state for the plant's newer
//! controllers and MES, never a second copy of the daemon's logic. Variables are read from
//! the line, methods become the same line commands Modbus writes (so the FIFO and its
//! acknowledgement follow one set of rules), and every published piece raises an event.
//!
//! - [`settings`]: `[opcua]` resolved ([`OpcUaSettings`]).
//! - [`model`]: the object model and its values at one instant of the line (pure).
//! - [`commands`]: the methods and their arguments decoded (pure).
//! - [`event`]: `ResultEventType`, one event per piece.
//! - [`gate`]: the public port, capped, piped to the server on loopback.
//! - [`server`]: async-opcua set up from the above, and the task that follows the line.
//!
//! Imports `line`, `measurand`, `verdict` and `throttled_log` only; the daemon starts it.

pub mod commands;
pub mod event;
pub mod gate;
pub mod model;
pub mod server;
pub mod settings;

pub use server::{
    MadeCertificate, NAMESPACE, OpcUaError, OpcUaServer, certificate_paths, make_certificate,
};
pub use settings::{OpcUaSettings, OpcUaUser, Password};
