//! Stage 3, segmentation: which pixels stand above the belt and which lie on it, and the
//! 8-connected regions standing on it; one whole region is the piece to measure. Heights are
//! not kept per pixel: a [`HeightMap`] computes them where they are read.

use nalgebra::{Vector2, Vector3};

use super::Reject;
use super::belt::Belt;
use super::{ScanPosition, Workspace};
use crate::frame::DepthFrame;
use crate::measure::deproject::DepthLut;
use crate::measure::edges::{BeltFrame, HeightMap};
use crate::measure::plane::Plane;
use crate::measure::rect::Rect;
use crate::measure::segment::{Component, Components, Labeller};
use crate::measure::stitch::ends::find_ends;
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
        self.deproject(frame, &mut work.sample);
        if let Ok(belt) = self.belt(&work.sample, &mut work.belt) {
            let regions = self.segment(frame, &belt, None, &mut work);
            located.belt_plane = Some(belt.plane.to_coefficients());
            located.pieces_in_view = regions.components.len();
            located.regions = regions.summaries;
            work.components = regions.components;
        } else {
            located.flags = Flags::NO_BELT;
        }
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

    /// Which pixels stand above the height threshold over `belt`, and their regions.
    pub(in crate::measure) fn segment(
        &mut self,
        frame: &DepthFrame,
        belt: &Belt,
        detail: Option<&mut Detail>,
        work: &mut Workspace,
    ) -> Regions {
        let (roi_pixels, belt_pixels) = self.classify(
            frame,
            &belt.plane,
            belt.threshold,
            &mut work.heights,
            &mut work.labeller,
        );
        if let Some(d) = detail {
            let map = self.height_map(frame, &belt.plane);
            let w = self.rays.width() as usize;
            d.belt = (0..frame.data().len())
                .filter(|&i| map.height_at(i % w, i / w).abs() <= belt.threshold)
                .map(|i| self.rays.point(i, self.lut.mm(frame.data()[i])))
                .collect();
        }
        let footprint = belt.depth / self.focal_px;
        let min_pixels = (self.config.min_piece_area_mm2 / (footprint * footprint))
            .ceil()
            .max(MIN_REGION_PIXELS) as usize;
        let mut components = std::mem::take(&mut work.components);
        work.labeller
            .label_rows(&self.roi, min_pixels, &mut components);
        let [dx, dy] = self.measuring_direction();
        let frame2d = BeltFrame::new(belt.plane, &Vector3::new(dx, dy, 0.0));
        let summaries = frame2d
            .as_ref()
            .map(|f| self.summarise(&components, &self.height_map(frame, &belt.plane), f))
            .unwrap_or_default();
        Regions {
            roi_pixels,
            belt_pixels,
            components,
            summaries,
            frame2d,
        }
    }

    /// The heights above `belt` of `frame`'s pixels, computed where they are read.
    pub(in crate::measure) fn height_map<'a>(
        &'a self,
        frame: &'a DepthFrame,
        belt: &Plane,
    ) -> HeightMap<'a> {
        HeightMap::new(frame.data(), &self.roi.inside, &self.lut, &self.rays, *belt)
    }

    /// Hands `labeller` the pixels standing above the gate, row by row; returns the valid ROI
    /// pixels and the belt pixels (within `threshold` of the belt). No height is stored: a
    /// full-frame map costs more to write than its few readers cost to recompute
    /// ([`HeightMap`]), and only a row's mask is written. `scratch` holds a row's heights and
    /// mask and, without distortion, the columns' share of n·ray.
    fn classify(
        &self,
        frame: &DepthFrame,
        belt: &Plane,
        threshold: f64,
        scratch: &mut HeightScratch,
        labeller: &mut Labeller,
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
        scratch.heights.resize(w, 0.0);
        scratch.along_ray.resize(w, 0.0);
        scratch.above.resize(w, false);
        labeller.start();
        let mut counts = (0, 0);
        let rows = frame
            .data()
            .chunks_exact(w)
            .zip(self.roi.inside.chunks_exact(w));
        for (y, (depth_counts, inside)) in rows.enumerate() {
            let roi = depths_of_row(&self.lut, depth_counts, inside, &mut scratch.heights);
            // n·ray = nx·x + ny·y + nz, in this order of operations either way (and as
            // `HeightMap` takes it, so heights read later are these to the bit); without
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
            let on_belt = heights_of_row(
                &mut scratch.heights,
                &scratch.along_ray,
                belt.offset,
                threshold,
            );
            mark_above(&scratch.heights, gate, &mut scratch.above);
            labeller.add_row(y, &scratch.above);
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
        heights: &HeightMap<'_>,
        frame2d: &BeltFrame,
    ) -> Vec<RegionSummary> {
        let belt = &frame2d.plane;
        let w = self.rays.width() as usize;
        let mut summaries = Vec::with_capacity(components.len());
        for region in components.list() {
            let pixels = components.pixels_of(region);
            let n = pixels.len() as f64;
            let (mut u, mut v, mut h) = (0.0, 0.0, 0.0);
            let mut position = ScanPosition::new(w);
            for &i in pixels {
                let (column, row) = position.locate(i);
                u += column as f64;
                v += row as f64;
                h += heights.height_at(column, row);
            }
            let centre = belt
                .shifted(h / n)
                .intersect_ray(&self.rays.ray_at(u / n, v / n));
            if let Some(c) = centre.map(|c| frame2d.to_2d(&c)) {
                // A cut region may be a piece longer than the view: what it shows of its ends
                // and sides goes to the tracker, which joins them (issue 29).
                let ends = region
                    .touches_border
                    .then(|| find_ends(pixels, region.bbox, c, heights, &self.rays, frame2d));
                summaries.push(RegionSummary {
                    along_mm: c.x,
                    across_mm: c.y,
                    whole: !region.touches_border,
                    pixels: pixels.len(),
                    ends,
                });
            }
        }
        summaries
    }
}

/// Scratch space of the classifying pass, reused frame after frame.
#[derive(Debug, Clone, Default)]
pub(in crate::measure) struct HeightScratch {
    /// Per column: the belt normal's x times the column's x/z (without distortion).
    column_terms: Vec<f64>,
    /// One row's depths, mm, then its heights.
    heights: Vec<f64>,
    /// One row's n·ray.
    along_ray: Vec<f64>,
    /// One row's pixels standing above the gate.
    above: Vec<bool>,
}

/// A row's depths, mm, into `row` (NaN for a pixel without depth or outside the ROI, which is
/// neither above the gate nor within the belt's threshold); returns its valid pixels.
fn depths_of_row(lut: &DepthLut, depth_counts: &[u16], inside: &[bool], row: &mut [f64]) -> usize {
    // Sliced to the counts' range once, so the look-ups need no bounds check.
    let table = &lut.mm_table_gaps_nan()[..=usize::from(u16::MAX)];
    // The table look-up is a gather, kept out of the arithmetic so that vectorises; a row
    // wholly inside the ROI (the usual) is nothing but the gather.
    if inside.iter().fold(true, |all, &i| all & i) {
        for (z, &count) in row.iter_mut().zip(depth_counts) {
            *z = table[usize::from(count)];
        }
    } else {
        for ((z, &count), &inside) in row.iter_mut().zip(depth_counts).zip(inside) {
            let depth = table[usize::from(count)];
            *z = if inside { depth } else { f64::NAN };
        }
    }
    // Its own pass, counted in u16 lanes: eight to a register, where usize lanes took two
    // and their shuffles cost more than the gather above. A chunk of at most u16::MAX pixels
    // cannot overflow them.
    depth_counts
        .chunks(usize::from(u16::MAX))
        .zip(inside.chunks(usize::from(u16::MAX)))
        .map(|(counts, inside)| {
            let valid = counts
                .iter()
                .zip(inside)
                .map(|(&count, &inside)| u16::from(count != 0) & u16::from(inside))
                .fold(0u16, u16::wrapping_add);
            usize::from(valid)
        })
        .sum()
}

/// Turns a row's depths z (NaN without data) into heights h = z·(n·ray) + d in place; returns
/// how many lie within `threshold` of the belt.
fn heights_of_row(row: &mut [f64], along_ray: &[f64], offset: f64, threshold: f64) -> usize {
    let mut on_belt = 0;
    for (h, &along_ray) in row.iter_mut().zip(along_ray) {
        *h = *h * along_ray + offset;
        on_belt += usize::from(h.abs() <= threshold);
    }
    on_belt
}

/// Pixels tested together for any above the gate: most of a row is belt, and a test of the
/// whole chunk vectorises where writing each pixel's flag does not.
const ABOVE_CHUNK: usize = 32;

/// Marks the heights of `row` above `gate` in `above`.
fn mark_above(row: &[f64], gate: f64, above: &mut [bool]) {
    for (heights, flags) in row.chunks(ABOVE_CHUNK).zip(above.chunks_mut(ABOVE_CHUNK)) {
        if heights.iter().fold(false, |any, &h| any | (h > gate)) {
            for (flag, &h) in flags.iter_mut().zip(heights) {
                *flag = h > gate;
            }
        } else {
            flags.fill(false);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::Intrinsics;
    use crate::measure::MeasureConfig;
    use crate::measure::segment::{self, RoiShape};

    /// A row longer than a u16 lane can count still has every valid pixel counted, inside
    /// the ROI or not.
    #[test]
    fn valid_pixels_of_a_very_long_row_are_all_counted() {
        use crate::measure::deproject::DepthLut;
        let lut = DepthLut::new(1.0, None, 1.0, 0.0);
        let len = 3 * usize::from(u16::MAX) + 7;
        let counts: Vec<u16> = (0..len).map(|i| if i % 5 == 0 { 0 } else { 900 }).collect();
        let mut row = vec![0.0; len];
        let all_inside = vec![true; len];
        let valid = counts.iter().filter(|&&c| c != 0).count();
        assert_eq!(depths_of_row(&lut, &counts, &all_inside, &mut row), valid);
        let half_inside: Vec<bool> = (0..len).map(|i| i % 2 == 0).collect();
        let valid_inside = (0..len).filter(|&i| counts[i] != 0 && i % 2 == 0).count();
        assert_eq!(
            depths_of_row(&lut, &counts, &half_inside, &mut row),
            valid_inside
        );
    }

    /// The row-by-row classification and the heights computed where they are read agree on
    /// every pixel: the same ROI pixels, belt pixels and regions, with and without distortion,
    /// with holes and a polygon ROI that cuts rows.
    #[test]
    fn classifying_agrees_with_the_heights_read_later() {
        let (w, h) = (64u32, 48u32);
        for distortion in [None, Some([-0.12, 0.05, 0.001, -0.0008, 0.01])] {
            let mut camera = Intrinsics::from_horizontal_fov(w, h, 58.4);
            camera.distortion = distortion;
            let config = MeasureConfig {
                roi: Some(RoiShape::Polygon(vec![
                    [2.0, 1.0],
                    [60.0, 4.0],
                    [55.0, 46.0],
                    [4.0, 40.0],
                ])),
                ..MeasureConfig::default()
            };
            let measurer = Measurer::new(&camera, config).expect("config");
            let mut state = 0x9E37_79B9_7F4A_7C15u64;
            let counts: Vec<u16> = (0..w * h)
                .map(|i| {
                    state ^= state << 13;
                    state ^= state >> 7;
                    state ^= state << 17;
                    let (x, y) = (i % w, i / w);
                    match state % 16 {
                        0 => 0,
                        _ if (20..40).contains(&x) && (15..30).contains(&y) => 970,
                        r => 996 + r as u16 % 8,
                    }
                })
                .collect();
            let frame = DepthFrame::new(w, h, 1.0, counts, 0, 0).expect("frame");
            let belt = Plane {
                normal: Vector3::new(0.01, -0.02, -1.0).normalize(),
                offset: 1000.0,
            };
            let threshold = 2.5;
            let mut labeller = Labeller::default();
            let (roi, on_belt) = measurer.classify(
                &frame,
                &belt,
                threshold,
                &mut HeightScratch::default(),
                &mut labeller,
            );
            let mut classified = Components::default();
            labeller.label_rows(&measurer.roi, 1, &mut classified);

            let map = measurer.height_map(&frame, &belt);
            let heights: Vec<f64> = (0..(w * h) as usize)
                .map(|i| map.height_at(i % w as usize, i / w as usize))
                .collect();
            let gate = measurer.config.height_threshold_mm;
            let above: Vec<bool> = heights.iter().map(|&z| z > gate).collect();
            assert_eq!(roi, heights.iter().filter(|z| !z.is_nan()).count());
            assert_eq!(
                on_belt,
                heights.iter().filter(|z| z.abs() <= threshold).count()
            );
            assert!(
                on_belt > 0 && above.iter().any(|&a| a),
                "both kinds present"
            );
            assert_eq!(classified, segment::components(&above, &measurer.roi, 1));
        }
    }
}
