//! Stage 1, deprojection: a sparse grid of valid ROI pixels as 3D points, enough for the belt
//! plane; every other pixel's height is later computed from its ray without building its point.

use nalgebra::Vector3;

use crate::frame::DepthFrame;
use crate::measure::Measurer;
use crate::measure::deproject::DepthLut;

/// Pixels the belt sample aims at, whatever the resolution.
const BELT_SAMPLE_PIXELS: f64 = 20_000.0;

impl Measurer {
    /// The belt sample of `frame` into `sample`, with the depth table brought to the frame's
    /// unit first.
    pub(in crate::measure) fn deproject(
        &mut self,
        frame: &DepthFrame,
        sample: &mut Vec<Vector3<f64>>,
    ) {
        if frame.unit_mm() != self.lut_unit {
            self.lut = DepthLut::new(
                frame.unit_mm(),
                self.config.disparity.map(|d| (d, self.focal_px)),
                self.config.depth_scale,
                self.config.depth_offset_mm,
            );
            self.lut_unit = frame.unit_mm();
        }
        self.sparse_sample(frame, sample);
    }

    /// The 3D points of a sparse grid of valid ROI pixels (about 20 000 whatever the
    /// resolution), enough for the belt plane, into `sample` (cleared first).
    pub(in crate::measure) fn sparse_sample(
        &self,
        frame: &DepthFrame,
        sample: &mut Vec<Vector3<f64>>,
    ) {
        let step = self.belt_sample_step();
        let (w, h) = (self.rays.width() as usize, self.rays.height() as usize);
        sample.clear();
        sample.reserve((w / step + 1) * (h / step + 1));
        let separable = self.rays.separable();
        for y in (step / 2..h).step_by(step) {
            for x in (step / 2..w).step_by(step) {
                let i = y * w + x;
                let count = frame.data()[i];
                if count != 0 && self.roi.inside[i] {
                    let z = self.lut.mm(count);
                    sample.push(match separable {
                        // The same products as `RayTable::point`, from the smaller tables.
                        Some((columns, rows)) => Vector3::new(columns[x] * z, rows[y] * z, z),
                        None => self.rays.point(i, z),
                    });
                }
            }
        }
    }

    /// Grid step of the belt sample.
    fn belt_sample_step(&self) -> usize {
        let pixels = self.rays.width() as usize * self.rays.height() as usize;
        ((pixels as f64 / BELT_SAMPLE_PIXELS).sqrt().round() as usize).max(1)
    }
}
