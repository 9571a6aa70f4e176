//! The taught belt: `treadgauge teach-belt` captures empty-belt frames and stores a versioned
//! reference (the belt plane and a downsampled belt cloud, with the date, the calibration it was
//! taken with and the frame count). Measurement uses the taught plane as its belt; the drift
//! watch aligns the current belt to the reference cloud with ICP.

mod drift;
mod reference;
mod teach;

pub use drift::{DriftConfig, DriftReading, check_drift};
pub use reference::{BeltReference, REFERENCE_VERSION, ReferenceWriteError, write_reference};
pub use teach::{TeachError, teach};
