//! Stage 3, segmentation: every pixel's height above the belt, and the 8-connected regions
//! standing on it; one whole region is the piece to measure.

use nalgebra::{Vector2, Vector3};

use super::belt::Belt;
use crate::frame::DepthFrame;
use crate::measure::edges::BeltFrame;
use crate::measure::pipeline::Reject;
use crate::measure::plane::Plane;
use crate::measure::rect::Rect;
use crate::measure::segment::{self, Component};
use crate::measure::{Detail, Flags, Measurement, Measurer, RegionSummary};

/// Smallest region, pixels, whatever the configured area says.
const MIN_REGION_PIXELS: f64 = 4.0;

/// What stands on the belt.
pub(in crate::measure) struct Regions {
    /// Valid depth pixels inside the ROI.
    pub roi_pixels: usize,
    /// Of those, the ones on the belt plane.
    pub belt_pixels: usize,
    /// Regions large enough to be pieces, whole or cut by the border.
    pub components: Vec<Component>,
    /// Where they are in belt coordinates (empty without a belt frame).
    pub summaries: Vec<RegionSummary>,
    /// The belt's 2D frame along the running direction, when it has one.
    pub frame2d: Option<BeltFrame>,
}

impl Regions {
    /// The one whole region, or why there is none to measure.
    pub(in crate::measure) fn single_piece(&self) -> Result<&Component, Reject> {
        let mut whole = self.components.iter().filter(|c| !c.touches_border);
        match (whole.next(), whole.next()) {
            (Some(one), None) => Ok(one),
            (Some(_), Some(_)) => Err(Reject::new(Flags::SEVERAL_PIECES)),
            (None, _) if self.components.is_empty() => Err(Reject::new(Flags::NO_PIECE)),
            (None, _) => Err(Reject::new(Flags::PARTLY_OUT_OF_VIEW)),
        }
    }
}

impl Measurer {
    /// Where the regions standing on the belt are, and the belt, without measuring a piece:
    /// the first three stages only, for following pieces ahead of measuring them (the
    /// running direction learnt from a recording before it is measured). Invalid, with only
    /// the belt plane, the regions and the count of pieces in view filled in.
    pub fn locate(&mut self, frame: &DepthFrame) -> Measurement {
        let mut located = Measurement::empty();
        if (frame.width(), frame.height()) != (self.rays.width(), self.rays.height()) {
            located.flags = Flags::NO_BELT;
            return located;
        }
        let sample = self.deproject(frame);
        let Ok(belt) = self.belt(&sample) else {
            located.flags = Flags::NO_BELT;
            return located;
        };
        let regions = self.segment(frame, &belt, None);
        located.belt_plane = Some(belt.plane.to_coefficients());
        located.pieces_in_view = regions.components.len();
        located.regions = regions.summaries;
        located
    }

    /// `rect` described with its length first: the side nearer the running direction (belt
    /// coordinates' first axis), or, while `"auto"` has not learnt the direction, the longer
    /// side (pointing towards +x of the belt coordinates, else +y, so that it does not flip).
    pub(in crate::measure) fn along_length(&self, rect: Rect) -> Rect {
        if self.running_direction().is_some() {
            return rect.aligned_to(&Vector2::x());
        }
        let longer = if rect.extent[0] >= rect.extent[1] {
            rect.axis
        } else {
            rect.normal()
        };
        let towards_x = if longer.x.abs() > 1e-9 {
            longer.x
        } else {
            longer.y
        };
        rect.aligned_to(&(longer * towards_x.signum()))
    }

    /// Heights above `belt` for every pixel (kept in `self.heights` for the edge search) and
    /// the regions above the height threshold.
    pub(in crate::measure) fn segment(
        &mut self,
        frame: &DepthFrame,
        belt: &Belt,
        detail: Option<&mut Detail>,
    ) -> Regions {
        let (roi_pixels, belt_pixels) = self.fill_heights(frame, &belt.plane, belt.threshold);
        if let Some(d) = detail {
            d.belt = (0..frame.data().len())
                .filter(|&i| self.heights[i].abs() <= belt.threshold)
                .map(|i| self.rays.point(i, self.lut.mm(frame.data()[i])))
                .collect();
        }
        let footprint = belt.depth / self.focal_px;
        let min_pixels = (self.config.min_piece_area_mm2 / (footprint * footprint))
            .ceil()
            .max(MIN_REGION_PIXELS) as usize;
        let components = segment::components(&self.above, &self.roi, min_pixels);
        let [dx, dy] = self.measuring_direction();
        let frame2d = BeltFrame::new(belt.plane, &Vector3::new(dx, dy, 0.0));
        let summaries = frame2d
            .as_ref()
            .map(|f| self.summarise(&components, &belt.plane, f))
            .unwrap_or_default();
        Regions {
            roi_pixels,
            belt_pixels,
            components,
            summaries,
            frame2d,
        }
    }

    /// Fills `self.heights` and `self.above`; returns the valid ROI pixels and the belt pixels.
    fn fill_heights(&mut self, frame: &DepthFrame, belt: &Plane, threshold: f64) -> (usize, usize) {
        let mut roi_count = 0;
        let mut belt_count = 0;
        let gate = self.config.height_threshold_mm;
        // h = n·(z·ray) + d, written as one pass over parallel arrays (no bounds checks).
        let (nx, ny, nz, d) = (belt.normal.x, belt.normal.y, belt.normal.z, belt.offset);
        for ((((height, above), &count), &inside), &[rx, ry]) in self
            .heights
            .iter_mut()
            .zip(self.above.iter_mut())
            .zip(frame.data())
            .zip(&self.roi.inside)
            .zip(self.rays.normalised())
        {
            if count == 0 || !inside {
                *height = f64::NAN;
                *above = false;
                continue;
            }
            let h = self.lut.mm(count) * (nx * rx + ny * ry + nz) + d;
            *height = h;
            *above = h > gate;
            roi_count += 1;
            belt_count += usize::from(h.abs() <= threshold);
        }
        (roi_count, belt_count)
    }

    /// Each region's centre in belt coordinates: its mean pixel's ray met with the plane at its
    /// mean height.
    fn summarise(
        &self,
        components: &[Component],
        belt: &Plane,
        frame2d: &BeltFrame,
    ) -> Vec<RegionSummary> {
        let w = self.rays.width() as usize;
        let mut summaries = Vec::new();
        for region in components {
            let n = region.pixels.len() as f64;
            let (mut u, mut v, mut h) = (0.0, 0.0, 0.0);
            for &i in &region.pixels {
                u += (i % w) as f64;
                v += (i / w) as f64;
                h += self.heights[i];
            }
            let centre = belt
                .shifted(h / n)
                .intersect_ray(&self.rays.ray_at(u / n, v / n));
            if let Some(c) = centre.map(|c| frame2d.to_2d(&c)) {
                summaries.push(RegionSummary {
                    along_mm: c.x,
                    across_mm: c.y,
                    whole: !region.touches_border,
                    pixels: region.pixels.len(),
                });
            }
        }
        summaries
    }
}
