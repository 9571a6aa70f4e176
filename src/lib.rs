//! treadgauge measures cut rubber tread pieces from an RGB-D camera's depth image and reports
//! pass/fail to the cutter's PLC.
//!
//! Data flow: frames (camera or [`recording`] replay) → measurement → piece verdict → PLC.
//! This crate is the library behind the `treadgauge` binary; `main.rs` only parses arguments.
//!
//! - [`frame`]: owned depth/colour frames and the pinhole model, the currency of the system.
//! - [`recording`]: the on-disk session format, streaming reader and writer.
//! - [`synth`]: the synthetic structured-light camera that makes recordings with ground truth.
//! - [`info`]: the readable summary of a recording.
//! - [`preview`]: false-colour depth pictures for people.

pub mod frame;
pub mod info;
pub mod preview;
pub mod recording;
pub mod synth;
