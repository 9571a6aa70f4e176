//! `[tracker]`: piece tracking, whose schema is [`TrackerConfig`]'s own; checked here for the
//! daemon and for `measure` alike.

use super::origin::Origin;
use crate::toml_file::ConfigError;
use crate::track::TrackerConfig;

/// `[tracker]`'s ranges.
pub fn check_tracker(
    tracker: &TrackerConfig,
    origin: &Origin,
) -> Result<TrackerConfig, ConfigError> {
    if tracker.gate_mm.is_nan() || tracker.gate_mm <= 0.0 || tracker.lost_frames == 0 {
        return Err(origin.invalid("tracker.gate_mm must be > 0 and tracker.lost_frames ≥ 1"));
    }
    Ok(*tracker)
}
