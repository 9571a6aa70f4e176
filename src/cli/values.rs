//! `clap::ValueEnum` for the library's enums that appear on the command line, implemented here
//! so that the library stays free of clap. Each value keeps the name and help text its option
//! has always shown in `--help`.

use clap::ValueEnum;
use clap::builder::PossibleValue;

use crate::camera::Mode;
use crate::measure::SorMethod;
use crate::recording::PngCompression;
use crate::synth::ProjectorSide;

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
