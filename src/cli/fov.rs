//! `treadgauge fov`: prints the coverage of [`crate::calib::fov`] for a mounting distance.

use crate::calib::fov::{ASTRA_BASELINE_MM, ASTRA_SUBPIXEL, FovOptions, coverage};
use crate::camera::{ASTRA_HFOV_DEG, Mode};

/// Options of `treadgauge fov`.
#[derive(Debug, Clone, clap::Args)]
pub struct FovArgs {
    /// Perpendicular distance from the camera to the belt, mm.
    #[arg(long, value_parser = crate::cli::values::positive_mm, allow_negative_numbers = true)]
    pub distance: f64,
    /// Depth mode.
    #[arg(long, value_enum, default_value_t = Mode::Vga)]
    pub mode: Mode,
    /// Horizontal field of view, degrees.
    #[arg(long, value_parser = crate::cli::values::field_of_view_deg, default_value_t = ASTRA_HFOV_DEG)]
    pub hfov_deg: f64,
    /// Projector–camera baseline, mm.
    #[arg(long, value_parser = crate::cli::values::positive_mm, default_value_t = ASTRA_BASELINE_MM)]
    pub baseline_mm: f64,
    /// Disparity steps per pixel.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..), default_value_t = ASTRA_SUBPIXEL)]
    pub subpixel: u32,
}

/// Prints the coverage.
pub fn run(args: &FovArgs) {
    let options = FovOptions {
        distance: args.distance,
        mode: args.mode,
        hfov_deg: args.hfov_deg,
        baseline_mm: args.baseline_mm,
        subpixel: args.subpixel,
    };
    println!("{}", coverage(&options));
}
