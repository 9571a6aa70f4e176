//! Stage 3, segmentation: every pixel's height above the belt, and the 8-connected regions
//! standing on it; one whole region is the piece to measure.

use nalgebra::{Vector2, Vector3};

use super::Workspace;
use super::belt::Belt;
use crate::frame::DepthFrame;
use crate::measure::edges::BeltFrame;
use crate::measure::pipeline::Reject;
use crate::measure::plane::Plane;
use crate::measure::rect::Rect;
use crate::measure::segment::{Component, Components};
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
    pub components: Components,
    /// Where they are in belt coordinates (empty without a belt frame).
    pub summaries: Vec<RegionSummary>,
    /// The belt's 2D frame along the running direction, when it has one.
    pub frame2d: Option<BeltFrame>,
}

impl Regions {
    /// The one whole region, or why there is none to measure.
    pub(in crate::measure) fn single_piece(&self) -> Result<&Component, Reject> {
        let mut whole = self.components.list().iter().filter(|c| !c.touches_border);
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
        let mut work = std::mem::take(&mut self.work);
        let mut sample = std::mem::take(&mut work.sample);
        self.deproject(frame, &mut sample);
        if let Ok(belt) = self.belt(&sample, &mut work.belt) {
            let regions = self.segment(frame, &belt, None, &mut work);
            located.belt_plane = Some(belt.plane.to_coefficients());
            located.pieces_in_view = regions.components.len();
            located.regions = regions.summaries;
            work.components = regions.components;
        } else {
            located.flags = Flags::NO_BELT;
        }
        work.sample = sample;
        self.work = work;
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
        work: &mut Workspace,
    ) -> Regions {
        let (roi_pixels, belt_pixels) =
            self.fill_heights(frame, &belt.plane, belt.threshold, &mut work.heights);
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
        let mut components = std::mem::take(&mut work.components);
        work.labeller
            .label(&self.above, &self.roi, min_pixels, &mut components);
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
    /// `scratch` holds a row's depths and, without distortion, the columns' share of n·ray.
    fn fill_heights(
        &mut self,
        frame: &DepthFrame,
        belt: &Plane,
        threshold: f64,
        scratch: &mut HeightScratch,
    ) -> (usize, usize) {
        let gate = self.config.height_threshold_mm;
        let (nx, ny, nz) = (belt.normal.x, belt.normal.y, belt.normal.z);
        let w = self.rays.width() as usize;
        let separable = self.rays.separable();
        if let Some((columns, _)) = separable {
            scratch.column_terms.clear();
            scratch
                .column_terms
                .extend(columns.iter().map(|&rx| nx * rx));
        }
        scratch.depths.resize(w, 0.0);
        scratch.along_ray.resize(w, 0.0);
        let mut counts = (0, 0);
        let rows = self
            .heights
            .chunks_exact_mut(w)
            .zip(self.above.chunks_exact_mut(w))
            .zip(
                frame
                    .data()
                    .chunks_exact(w)
                    .zip(self.roi.inside.chunks_exact(w)),
            );
        for (y, ((heights, above), (depth_counts, inside))) in rows.enumerate() {
            // The table look-up is a gather, kept out of the arithmetic so that vectorises.
            for (z, &count) in scratch.depths.iter_mut().zip(depth_counts) {
                *z = self.lut.mm(count);
            }
            // n·ray = nx·x + ny·y + nz, in this order of operations either way; without
            // distortion the column's product is taken once per frame and the row's per row.
            match separable {
                Some((_, rows)) => {
                    let row_term = ny * rows[y];
                    for (a, &column_term) in scratch.along_ray.iter_mut().zip(&scratch.column_terms)
                    {
                        *a = column_term + row_term + nz;
                    }
                }
                None => {
                    let rays = &self.rays.normalised()[y * w..(y + 1) * w];
                    for (a, &[rx, ry]) in scratch.along_ray.iter_mut().zip(rays) {
                        *a = nx * rx + ny * ry + nz;
                    }
                }
            }
            let row = RowHeights {
                depths: &scratch.depths,
                along_ray: &scratch.along_ray,
                depth_counts,
                inside,
                offset: belt.offset,
                threshold,
                gate,
            };
            let (roi, on_belt) = row.fill(heights, above);
            counts.0 += roi;
            counts.1 += on_belt;
        }
        counts
    }

    /// Each region's centre in belt coordinates: its mean pixel's ray met with the plane at its
    /// mean height.
    fn summarise(
        &self,
        components: &Components,
        belt: &Plane,
        frame2d: &BeltFrame,
    ) -> Vec<RegionSummary> {
        let w = self.rays.width() as usize;
        let mut summaries = Vec::with_capacity(components.len());
        for region in components.list() {
            let pixels = components.pixels_of(region);
            let n = pixels.len() as f64;
            let (mut u, mut v, mut h) = (0.0, 0.0, 0.0);
            for &i in pixels {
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
                    pixels: pixels.len(),
                });
            }
        }
        summaries
    }
}

/// Scratch space of the heights pass, reused frame after frame.
#[derive(Debug, Clone, Default)]
pub(in crate::measure) struct HeightScratch {
    /// Per column: the belt normal's x times the column's x/z (without distortion).
    column_terms: Vec<f64>,
    /// One row's depths, mm.
    depths: Vec<f64>,
    /// One row's n·ray.
    along_ray: Vec<f64>,
}

/// One image row's inputs to the heights pass.
struct RowHeights<'a> {
    depths: &'a [f64],
    along_ray: &'a [f64],
    depth_counts: &'a [u16],
    inside: &'a [bool],
    offset: f64,
    threshold: f64,
    gate: f64,
}

impl RowHeights<'_> {
    /// Writes the row's heights h = z·(n·ray) + d and which pixels stand above the gate; a
    /// pixel without depth or outside the ROI gets NaN, which is neither above the gate nor
    /// within the belt's threshold. Returns the row's valid pixels and belt pixels.
    fn fill(&self, heights: &mut [f64], above: &mut [bool]) -> (usize, usize) {
        let (mut roi, mut on_belt) = (0usize, 0usize);
        for (((((h, above), &z), &along_ray), &count), &inside) in heights
            .iter_mut()
            .zip(above)
            .zip(self.depths)
            .zip(self.along_ray)
            .zip(self.depth_counts)
            .zip(self.inside)
        {
            let valid = (count != 0) & inside;
            // Computed for every pixel and then chosen, so the loop has no branch and
            // vectorises (a count of 0 has depth 0: a finite value that is thrown away).
            let computed = z * along_ray + self.offset;
            let height = if valid { computed } else { f64::NAN };
            roi += usize::from(valid);
            on_belt += usize::from(height.abs() <= self.threshold);
            *above = height > self.gate;
            *h = height;
        }
        (roi, on_belt)
    }
}
