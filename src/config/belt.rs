//! `[belt]`: where the belt's travel between frames comes from, which joins the leading and the
//! trailing edge of a piece longer than the view (issue 29). `encoder = "none" | "recording" |
//! "plc"` (default `"recording"` when the recording has a `belt_mm` column, else `"none"`) and
//! `mm_per_count` (the PLC's encoder scale); exactly these keys.

use super::origin::Origin;
use crate::toml_file::ConfigError;

/// Where the belt's travel comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Encoder {
    /// No encoder: the travel is estimated from the piece's own edges while they are visible,
    /// the speed assumed steady in between (flagged `travel_estimated`).
    None,
    /// The recording's `belt_mm` column.
    Recording,
    /// The PLC's encoder count and millisecond counter in holding registers.
    Plc,
}

/// `[belt]` as written.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BeltSection {
    /// Where the travel comes from; absent: `"recording"` when the recording has `belt_mm`,
    /// else `"none"`.
    #[serde(default)]
    pub encoder: Option<Encoder>,
    /// Belt travel per encoder count, mm (the PLC path).
    #[serde(default)]
    pub mm_per_count: Option<f64>,
}

/// `[belt]` resolved for a source: `has_belt_mm` is whether the recording replayed carries a
/// `belt_mm` column (`None`: the source is a live camera, not a recording).
pub fn resolve_belt(
    section: &BeltSection,
    has_belt_mm: Option<bool>,
    origin: &Origin,
) -> Result<Encoder, ConfigError> {
    if let Some(mm) = section.mm_per_count
        && !(mm.is_finite() && mm > 0.0)
    {
        return Err(origin.invalid(format!(
            "belt.mm_per_count must be a positive number of mm, got {mm}"
        )));
    }
    let encoder = section.encoder.unwrap_or(match has_belt_mm {
        Some(true) => Encoder::Recording,
        _ => Encoder::None,
    });
    match encoder {
        Encoder::Recording if has_belt_mm != Some(true) => Err(origin.invalid(match has_belt_mm {
            None => "belt.encoder = \"recording\" needs a recording to replay (the source is a camera)",
            _ => "belt.encoder = \"recording\" needs a `belt_mm` column in the recording's frames.csv, which it has not",
        })),
        Encoder::Plc => Err(origin.invalid(
            "belt.encoder = \"plc\" is not available in this build (the PLC encoder registers are not implemented yet); use \"recording\" or \"none\"",
        )),
        encoder => Ok(encoder),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn origin() -> Origin {
        Origin::of(std::path::Path::new("treadgauge.toml"))
    }

    #[test]
    fn the_encoder_defaults_to_the_recordings_column() {
        let none = BeltSection::default();
        assert_eq!(
            resolve_belt(&none, Some(true), &origin()).ok(),
            Some(Encoder::Recording)
        );
        assert_eq!(
            resolve_belt(&none, Some(false), &origin()).ok(),
            Some(Encoder::None)
        );
        assert_eq!(
            resolve_belt(&none, None, &origin()).ok(),
            Some(Encoder::None)
        );
        let forced = BeltSection {
            encoder: Some(Encoder::None),
            ..none
        };
        assert_eq!(
            resolve_belt(&forced, Some(true), &origin()).ok(),
            Some(Encoder::None)
        );
    }

    #[test]
    fn impossible_choices_are_one_line_errors_naming_the_key() {
        let recording = BeltSection {
            encoder: Some(Encoder::Recording),
            mm_per_count: None,
        };
        for has in [Some(false), None] {
            let error = resolve_belt(&recording, has, &origin())
                .expect_err("refused")
                .to_string();
            assert!(
                error.contains("treadgauge.toml") && error.contains("belt.encoder"),
                "{error}"
            );
            assert!(!error.contains('\n'), "{error}");
        }
        for mm in [0.0, -1.0, f64::NAN] {
            let bad = BeltSection {
                encoder: None,
                mm_per_count: Some(mm),
            };
            let error = resolve_belt(&bad, Some(true), &origin())
                .expect_err("refused")
                .to_string();
            assert!(error.contains("belt.mm_per_count"), "{error}");
        }
        let keys: Result<BeltSection, _> = toml::from_str("encoder = \"plc\"\nmm_per_count = 0.1");
        let keys = keys.expect("the schema takes exactly these keys");
        assert!(resolve_belt(&keys, Some(true), &origin()).is_err());
        let unknown: Result<BeltSection, _> = toml::from_str("speed = 1.0");
        assert!(unknown.is_err(), "an unknown key is refused");
        let wrong: Result<BeltSection, _> = toml::from_str("encoder = \"laser\"");
        assert!(wrong.is_err());
    }
}
