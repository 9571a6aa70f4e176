//! Pictures for people: the false-colour depth preview, the measurement report and the
//! calibration retention plot, drawn on a small RGB canvas, and the gauge study's charts.

mod canvas;
pub mod gauge_plot;
pub mod preview;
pub mod report;
pub mod retention_plot;
pub mod view;
