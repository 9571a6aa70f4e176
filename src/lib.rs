//! treadgauge measures cut rubber tread pieces from an RGB-D camera's depth image and reports
//! pass/fail to the cutter's PLC.
//!
//! Data flow: frames (camera or [`recording`] replay) → measurement → piece verdict → PLC.
//! This crate is the library behind the `treadgauge` binary, whose `main` is [`cli::main`].
//!
//! - [`cli`]: the subcommands and their I/O.
//! - [`belt`]: the taught belt reference and the drift watch.
//! - [`camera`]: acquisition backends (replay, OpenNI2 live camera, UVC colour).
//! - [`calib`]: camera calibration and the coverage figures.
//! - [`config`]: the daemon's configuration and its resolution (the composition root).
//! - [`throttled_log`]: warnings an outsider could repeat, logged once per interval.
//! - [`toml_file`]: strict TOML loading with file, line and column in errors.
//! - [`frame`]: owned depth/colour frames and the pinhole model, the currency of the system.
//! - [`recording`]: the on-disk session format, streaming reader and writer.
//! - [`synth`]: the synthetic structured-light camera that makes recordings with ground truth.
//! - [`measure`]: the pure measuring pipeline, frame in, measurement out.
//! - [`track`]: pieces followed along the belt, one fused result each.
//! - [`inspect`]: the inspection core, measure + track + judge + drift watch, shared by the
//!   daemon and `measure`.
//! - [`verdict`]: recipes, tolerance grades, pass/fail.
//! - [`line`]: the transport-neutral line state: device status, results queue, counters,
//!   control, recipe selection and the event journal.
//! - [`plc`]: the Modbus adapter over the line state: the register map and the TCP server.
//! - [`daemon`]: the tasks of `treadgauge run` and their wiring.
//! - [`eval`]: experiments against references: PSNR, denoising, accuracy, the depth scale.
//! - [`capability`]: the statistics of production: process capability (SPC), gauge study.
//! - [`store`]: the embedded result store (SQLite): results, acknowledgements, control state.
//! - [`plant`]: results to the plant's MQTT broker and the status page.
//! - [`render`], [`formats`]: pictures and point-cloud files.

pub mod belt;
pub mod calib;
pub mod camera;
pub mod capability;
pub mod cli;
pub mod config;
pub mod daemon;
pub mod eval;
pub mod formats;
pub mod frame;
pub mod inspect;
pub mod line;
pub mod measurand;
pub mod measure;
pub mod opcua;
pub mod plant;
pub mod plc;
pub mod recording;
pub mod render;
pub mod store;
pub mod synth;
pub mod throttled_log;
pub mod toml_file;
pub mod track;
pub mod verdict;
