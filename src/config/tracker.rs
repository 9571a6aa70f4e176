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
    // Infinity is no speed limit; anything a belt can be must stay linkable, so it must also
    // be above the speed to predict with.
    if tracker.max_speed_mm_s.is_nan()
        || tracker.max_speed_mm_s <= 0.0
        || !tracker.belt_speed_mm_s.is_finite()
        || tracker.belt_speed_mm_s.abs() > tracker.max_speed_mm_s
    {
        return Err(origin.invalid(
            "tracker.max_speed_mm_s must be > 0 and at least |tracker.belt_speed_mm_s| (a finite speed)",
        ));
    }
    Ok(*tracker)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_speed_limit_is_positive_and_above_the_belt_speed() {
        let origin = Origin::of(std::path::Path::new("treadgauge.toml"));
        let good = TrackerConfig::default();
        assert!(check_tracker(&good, &origin).is_ok());
        for (max, belt) in [
            (0.0, 0.0),
            (-1.0, 0.0),
            (f64::NAN, 0.0),
            (500.0, 600.0),
            (500.0, f64::NAN),
        ] {
            let config = TrackerConfig {
                max_speed_mm_s: max,
                belt_speed_mm_s: belt,
                ..good
            };
            let error = check_tracker(&config, &origin)
                .expect_err("refused")
                .to_string();
            assert!(error.contains("tracker.max_speed_mm_s"), "{error}");
        }
        let unlimited = TrackerConfig {
            max_speed_mm_s: f64::INFINITY,
            ..good
        };
        assert!(check_tracker(&unlimited, &origin).is_ok());
    }
}
