//! `clap::ValueEnum` for the library's enums that appear on the command line, implemented here
//! so that the library stays free of clap. Each value keeps the name and help text its option
//! has always shown in `--help`.

use clap::ValueEnum;
use clap::builder::PossibleValue;

use crate::camera::Mode;
use crate::measure::SorMethod;
use crate::recording::PngCompression;
use crate::synth::{ProjectorSide, SensorKind};

/// `--mode 640x480|1280x1024` of `synth` and `fov`.
impl ValueEnum for Mode {
    fn value_variants<'a>() -> &'a [Self] {
        &[Mode::Vga, Mode::Sxga]
    }

    fn to_possible_value(&self) -> Option<PossibleValue> {
        let (name, help) = match self {
            Mode::Vga => ("640x480", "640×480 at up to 30 fps"),
            Mode::Sxga => ("1280x1024", "1280×1024 at up to 7 fps on the real sensor"),
        };
        Some(PossibleValue::new(name).help(help))
    }
}

/// `synth --projector right|left`.
impl ValueEnum for ProjectorSide {
    fn value_variants<'a>() -> &'a [Self] {
        &[ProjectorSide::Right, ProjectorSide::Left]
    }

    fn to_possible_value(&self) -> Option<PossibleValue> {
        let (name, help) = match self {
            ProjectorSide::Right => (
                "right",
                "Projector at +x (image right) of the IR camera: shadows fall left of blocks",
            ),
            ProjectorSide::Left => (
                "left",
                "Projector at −x (image left): shadows fall right of blocks",
            ),
        };
        Some(PossibleValue::new(name).help(help))
    }
}

/// `synth --sensor rules|speckle`.
impl ValueEnum for SensorKind {
    fn value_variants<'a>() -> &'a [Self] {
        &[SensorKind::Rules, SensorKind::Speckle]
    }

    fn to_possible_value(&self) -> Option<PossibleValue> {
        let (name, help) = match self {
            SensorKind::Rules => (
                "rules",
                "Depth from disparity with noise, quantisation and edge artefacts by rule",
            ),
            SensorKind::Speckle => (
                "speckle",
                "Depth by ZNCC block matching of a projected dot pattern: artefacts emerge",
            ),
        };
        Some(PossibleValue::new(name).help(help))
    }
}

/// `synth --compression fast|balanced|high`.
impl ValueEnum for PngCompression {
    fn value_variants<'a>() -> &'a [Self] {
        &[
            PngCompression::Fast,
            PngCompression::Balanced,
            PngCompression::High,
        ]
    }

    fn to_possible_value(&self) -> Option<PossibleValue> {
        let (name, help) = match self {
            PngCompression::Fast => ("fast", "Fast, larger files"),
            PngCompression::Balanced => ("balanced", "The default balance"),
            PngCompression::High => ("high", "Smallest files, slowest"),
        };
        Some(PossibleValue::new(name).help(help))
    }
}

/// `measure --sor grid|kdtree`.
impl ValueEnum for SorMethod {
    fn value_variants<'a>() -> &'a [Self] {
        &[SorMethod::Grid, SorMethod::Kdtree]
    }

    fn to_possible_value(&self) -> Option<PossibleValue> {
        let (name, help) = match self {
            SorMethod::Grid => (
                "grid",
                "Neighbours within a window of the pixel grid (fast; agrees with the k-d tree)",
            ),
            SorMethod::Kdtree => (
                "kdtree",
                "Neighbours from a k-d tree over all top points (the reference)",
            ),
        };
        Some(PossibleValue::new(name).help(help))
    }
}

/// The largest length an option may give, mm: 1 km, past any belt or mounting.
const MAX_LENGTH_MM: f64 = 1.0e6;

/// A length in mm that must be positive (`fov --distance`, `--baseline-mm`, `--square-mm`…):
/// zero, negative, NaN or absurd values are refused instead of giving nonsense.
pub(crate) fn positive_mm(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(mm) if mm > 0.0 && mm <= MAX_LENGTH_MM => Ok(mm),
        _ => Err("must be a positive distance in mm (at most 1 km)".to_owned()),
    }
}

/// A horizontal field of view in degrees, strictly between 0 and 180.
pub(crate) fn field_of_view_deg(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(deg) if deg > 0.0 && deg < 180.0 => Ok(deg),
        _ => Err("must be an angle in degrees between 0 and 180".to_owned()),
    }
}

/// A rate in frames per second: positive and finite.
pub(crate) fn positive_rate(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(rate) if rate > 0.0 && rate.is_finite() => Ok(rate),
        _ => Err("must be a positive number".to_owned()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lengths_must_be_positive_and_finite() {
        assert_eq!(positive_mm("1000"), Ok(1000.0));
        for bad in ["0", "-5", "NaN", "inf", "1e9", "abc"] {
            assert!(positive_mm(bad).is_err(), "{bad} accepted");
        }
    }

    #[test]
    fn fields_of_view_lie_between_0_and_180() {
        assert_eq!(field_of_view_deg("58.4"), Ok(58.4));
        for bad in ["0", "180", "-1", "NaN"] {
            assert!(field_of_view_deg(bad).is_err(), "{bad} accepted");
        }
    }

    #[test]
    fn rates_must_be_positive() {
        assert_eq!(positive_rate("30"), Ok(30.0));
        for bad in ["0", "-1", "NaN", "inf"] {
            assert!(positive_rate(bad).is_err(), "{bad} accepted");
        }
    }
}
