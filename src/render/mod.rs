//! Pictures for people: the false-colour depth preview, and, drawn with plotters (text in the
//! 8 × 8 font, no system font needed), the measurement report, the calibration retention plot,
//! the gauge study's charts, the SPC control charts and histograms, and a profiled tread's
//! stations.

mod font_backend;
pub mod gauge_plot;
pub mod preview;
pub mod profile_plot;
pub mod report;
pub mod retention_plot;
pub mod spc_plot;
