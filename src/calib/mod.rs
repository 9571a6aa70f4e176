//! Calibration (issue #6, in progress): so far only the general multi-objective optimiser the
//! paper uses for corner retention.

pub mod nsga2;
