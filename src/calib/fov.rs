//! The figures behind `treadgauge fov`: what the camera covers at a mounting distance (paper Eq. 11), the size of
//! one pixel on the belt and the depth quantisation step there, so that a line engineer can
//! choose the mounting height for a piece size.

use crate::camera::{ASTRA_HFOV_DEG, Mode};

/// The Astra Pro's projector–camera baseline, mm: `fov`'s default.
pub const ASTRA_BASELINE_MM: f64 = 75.0;
/// The Astra Pro's disparity steps per pixel: `fov`'s default.
pub const ASTRA_SUBPIXEL: u32 = 8;

/// A camera mounted over the belt: what [`coverage`] needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FovOptions {
    /// Perpendicular distance from the camera to the belt, mm.
    pub distance: f64,
    /// Depth mode.
    pub mode: Mode,
    /// Horizontal field of view, degrees.
    pub hfov_deg: f64,
    /// Projector–camera baseline, mm.
    pub baseline_mm: f64,
    /// Disparity steps per pixel.
    pub subpixel: u32,
}

impl FovOptions {
    /// An Astra Pro in its 640×480 mode at `distance` mm.
    pub fn astra_at(distance: f64) -> Self {
        Self {
            distance,
            mode: Mode::Vga,
            hfov_deg: ASTRA_HFOV_DEG,
            baseline_mm: ASTRA_BASELINE_MM,
            subpixel: ASTRA_SUBPIXEL,
        }
    }
}

/// The figures `fov` prints.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coverage {
    /// Belt length covered along the image's x axis, mm: 2·D·tan(θH/2).
    pub length_mm: f64,
    /// Belt width covered along the image's y axis, mm: 2·D·tan(θV/2).
    pub width_mm: f64,
    /// Vertical field of view of the mode, degrees.
    pub vfov_deg: f64,
    /// Belt footprint of one pixel, mm: D / f.
    pub pixel_mm: f64,
    /// Depth step of one disparity step at D, mm: D² / (f·b·steps).
    pub depth_step_mm: f64,
}

/// Computes the coverage.
pub fn coverage(options: &FovOptions) -> Coverage {
    let k = options.mode.intrinsics(options.hfov_deg);
    let half_h = (options.hfov_deg.to_radians() / 2.0).tan();
    let half_v = f64::from(k.height) / 2.0 / k.fy;
    let d = options.distance;
    Coverage {
        length_mm: 2.0 * d * half_h,
        width_mm: 2.0 * d * half_v,
        vfov_deg: 2.0 * half_v.atan().to_degrees(),
        pixel_mm: d / k.fx,
        depth_step_mm: d * d / (k.fx * options.baseline_mm * f64::from(options.subpixel.max(1))),
    }
}

impl std::fmt::Display for Coverage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "belt covered   {:.0} × {:.0} mm (vertical FOV {:.1}°)",
            self.length_mm, self.width_mm, self.vfov_deg
        )?;
        writeln!(f, "one pixel      {:.2} mm on the belt", self.pixel_mm)?;
        write!(
            f,
            "depth step     {:.2} mm (one disparity step)",
            self.depth_step_mm
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_paper_and_the_sensor_model() {
        let at = |distance: f64, mode: Mode| {
            coverage(&FovOptions {
                distance,
                mode,
                hfov_deg: 58.4,
                baseline_mm: 75.0,
                subpixel: 8,
            })
        };
        // Eq. 11 over 0.6–8 m gives the paper's lengths, 0.67–8.94 m. Its widths, 0.44–5.86 m,
        // follow from the colour camera's 40.2°; the depth camera's 45.5° gives 0.50–6.71 m.
        let near = at(600.0, Mode::Vga);
        let far = at(8000.0, Mode::Vga);
        assert!(
            (near.length_mm - 671.0).abs() < 2.0 && (far.length_mm - 8943.0).abs() < 10.0,
            "{near:?} {far:?}"
        );
        assert!((near.width_mm - 503.0).abs() < 2.0 && (far.width_mm - 6709.0).abs() < 10.0);
        assert!((near.vfov_deg - 45.5).abs() < 0.2);
        // About 1.2 mm per pixel at 0.7 m, and the 1.43 mm disparity step the synth tests check.
        let line = at(700.0, Mode::Vga);
        assert!(
            (line.pixel_mm - 1.22).abs() < 0.01 && (line.depth_step_mm - 1.43).abs() < 0.01,
            "{line:?}"
        );
        assert!((at(700.0, Mode::Sxga).pixel_mm - 0.61).abs() < 0.01);
    }
}
