//! Calibration (issue #6, in progress): so far the general multi-objective optimiser the paper
//! uses for corner retention, and the coverage figures for choosing a mounting height.

pub mod fov;
pub mod nsga2;
