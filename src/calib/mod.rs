//! Calibration (issue #6): the checkerboard and its corners, Zhang's method refined by
//! Levenberg–Marquardt, the IR↔RGB pair, the paper's corner retention scored honestly with the
//! general multi-objective optimiser it uses, the calibration file, and the coverage figures
//! for choosing a mounting height.
//!
//! - [`board`], [`subpix`]: finding and refining the board's inner corners.
//! - [`camera`], [`zhang`], [`lm`], [`mono`], [`stereo`]: the models and their estimation.
//! - [`retention`], [`nsga2`]: corner retention and the optimiser.
//! - [`file`]: the calibration file `treadgauge calibrate` writes.
//! - [`master_file`]: `MASTER.toml`, the taught master `teach-master` writes.
//! - [`align`]: colour registered to depth with a pair's calibration.
//! - [`fov`]: `treadgauge fov`.

pub mod align;
pub mod board;
pub mod camera;
pub mod file;
pub mod fov;
pub mod lm;
pub mod master_file;
pub mod mono;
pub mod nsga2;
pub mod retention;
pub mod stereo;
pub mod subpix;
pub mod zhang;
