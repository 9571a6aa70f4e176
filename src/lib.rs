//! treadgauge measures cut rubber tread pieces from an RGB-D camera's depth image and reports
//! pass/fail to the cutter's PLC.
//!
//! Data flow: frames (camera or [`recording`] replay) → measurement → piece verdict → PLC.
//! This crate is the library behind the `treadgauge` binary; `main.rs` only parses arguments.
//!
//! - [`belt`]: the taught belt reference and the drift watch.
//! - [`camera`]: acquisition backends (replay, OpenNI2 live camera), `devices` and `record`.
//! - [`calib`]: `calibrate` and `fov`.
//! - [`config`]: strict TOML loading with file, line and column in errors.
//! - [`frame`]: owned depth/colour frames and the pinhole model, the currency of the system.
//! - [`recording`]: the on-disk session format, streaming reader and writer.
//! - [`synth`]: the synthetic structured-light camera that makes recordings with ground truth.
//! - [`measure`]: the pure measuring pipeline, frame in, measurement out.
//! - [`verdict`]: recipes, tolerance grades, pass/fail.
//! - [`offline`]: `treadgauge measure`, the pipeline over a recording with its outputs.
//! - [`pcd`]: PCL point-cloud files, for checks on real data.
//! - [`scale`]: `treadgauge check-scale`, the depth correction from gauge blocks.
//! - [`denoise`]: `treadgauge eval-denoise`, the statistical filter scored by PSNR.
//! - [`info`]: the readable summary of a recording.
//! - [`preview`], [`report`], [`ply`]: pictures and clouds for people and viewers.

pub mod belt;
pub mod calib;
pub mod camera;
mod canvas;
pub mod config;
pub mod daemon;
pub mod denoise;
pub mod frame;
pub mod info;
pub mod measure;
pub mod offline;
pub mod pcd;
pub mod plc;
pub mod ply;
pub mod preview;
pub mod psnr;
pub mod recording;
pub mod report;
pub mod scale;
pub mod synth;
pub mod track;
pub mod verdict;
