//! Pictures for people: the false-colour depth preview, the measurement report and the
//! calibration retention plot, drawn on a small RGB canvas.

mod canvas;
pub mod preview;
pub mod report;
pub mod retention_plot;
