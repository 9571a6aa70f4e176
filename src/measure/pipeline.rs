//! The chain of stages for one frame: each stage either hands its output on or rejects the
//! frame with the flag that says why; whatever the stages found up to there is reported.

use std::time::Instant;

use super::colour_edges::{self, ColourOutcome, ColourParams, ColourView, EdgeSource};
use super::edges::BeltFrame;
use super::rect::Rect;
use super::stages::belt::Belt;
use super::stages::mean_height;
use super::stages::outliers::Cleaned;
use super::stages::quality::{Quality, judge_quality};
use super::stages::regions::Regions;
use super::stages::sides::{Boxes, Sides};
use super::stages::top::Top;
use super::stages::{Reject, Workspace};
use super::{Detail, Flags, ImagePose, Measurement, Measurer, PointCounts, StageTimes};
use crate::frame::DepthFrame;
use nalgebra::Vector2;

/// The stages' outputs so far: the one source the measurement is filled from.
#[derive(Default)]
struct Findings {
    belt: Option<Belt>,
    regions: Option<Regions>,
    piece_pixels: usize,
    top: Option<Top>,
    cleaned: Option<Cleaned>,
    thickness_mm: Option<f64>,
    boxes: Option<Boxes>,
    sides: Option<Sides>,
    image_pose: Option<ImagePose>,
    quality: Option<Quality>,
    /// What the colour stage did, when it ran.
    colour: Option<ColourOutcome>,
}

/// Times the stages one after the other.
struct Stopwatch {
    started: Instant,
    last: Instant,
    times: StageTimes,
}

impl Stopwatch {
    fn start() -> Self {
        let now = Instant::now();
        Self {
            started: now,
            last: now,
            times: StageTimes::default(),
        }
    }

    /// Microseconds since the previous lap.
    fn lap(&mut self) -> u64 {
        let now = Instant::now();
        let us = now.duration_since(self.last).as_micros() as u64;
        self.last = now;
        us
    }

    fn finish(mut self) -> StageTimes {
        self.times.total_us = self.started.elapsed().as_micros() as u64;
        self.times
    }
}

impl Measurer {
    pub(super) fn run(&mut self, frame: &DepthFrame, detail: Option<&mut Detail>) -> Measurement {
        self.run_with_colour(frame, detail, None).0
    }

    /// [`Measurer::run`] with a colour frame for the sides (`None`: depth alone, the same
    /// bits as `run`); also what the colour stage did.
    pub(super) fn run_with_colour(
        &mut self,
        frame: &DepthFrame,
        detail: Option<&mut Detail>,
        colour: Option<&ColourView<'_>>,
    ) -> (Measurement, Option<ColourOutcome>) {
        // A frame's buffer is always width × height, so its size alone tells whether it fits
        // the per-pixel tables.
        if (frame.width(), frame.height()) != (self.rays.width(), self.rays.height()) {
            // Not this camera's frame: nothing was measured, not even the time.
            let m = Findings::default().into_measurement(Flags::NO_BELT, StageTimes::default());
            return (m, None);
        }
        let mut clock = Stopwatch::start();
        let mut found = Findings::default();
        let mut work = std::mem::take(&mut self.work);
        let flags = match self.stages(frame, detail, colour, &mut clock, &mut found, &mut work) {
            Ok(flags) => flags,
            Err(reject) => reject.flags,
        };
        let mut measurement = found.measurement(flags, clock.finish());
        let outcome = found.colour.take();
        self.outliers.reuse(found.cleaned.take());
        found.recycle(&mut work);
        self.work = work;
        if let Some(model) = &self.config.master {
            super::master::apply(model, &mut measurement);
        }
        (measurement, outcome)
    }

    /// Runs the stages in order, recording each output in `found`; the flags of a complete run.
    /// The stages' buffers come from `work`.
    fn stages(
        &mut self,
        frame: &DepthFrame,
        mut detail: Option<&mut Detail>,
        colour: Option<&ColourView<'_>>,
        clock: &mut Stopwatch,
        found: &mut Findings,
        work: &mut Workspace,
    ) -> Result<Flags, Reject> {
        self.deproject(frame, &mut work.sample);
        clock.times.deproject_us = clock.lap();

        let belt = self.belt(&work.sample, &mut work.belt);
        clock.times.belt_us = clock.lap();
        let belt = &*found.belt.insert(belt?);

        let regions = self.segment(frame, belt, detail.as_deref_mut(), work);
        let regions = &*found.regions.insert(regions);
        clock.times.segment_us = clock.lap();
        let piece = regions.single_piece()?;
        let piece_pixels = regions.components.pixels_of(piece);
        found.piece_pixels = piece_pixels.len();

        let depth = self.piece_cloud(frame, piece_pixels, detail.as_deref_mut(), &mut work.cloud);
        let cloud = &work.cloud;
        let top = self.top(
            cloud,
            depth,
            &belt.plane,
            &mut work.ransac,
            &mut work.top_inliers,
        );
        clock.times.top_us = clock.lap();
        let top = &*found.top.insert(top?);

        let cleaned = &*found
            .cleaned
            .insert(self.remove_outliers(cloud, top, piece_pixels));
        clock.times.sor_us = clock.lap();
        if let Some(d) = detail.as_deref_mut() {
            cleaned.record(d);
        }
        cleaned.enough()?;

        let thickness = *found
            .thickness_mm
            .insert(mean_height(&belt.plane, &cleaned.kept));
        let frame2d = regions.frame2d.ok_or(Reject::new(Flags::NO_BELT))?;
        let top_pixels = &mut work.top_pixels;
        top_pixels.clear();
        top_pixels.extend(top.inliers.iter().map(|&k| piece_pixels[k]));
        let boxes =
            &*found
                .boxes
                .insert(self.boxes(&frame2d, cleaned, top_pixels, &mut work.sides));
        let coarse = boxes.coarse.ok_or(Reject::new(Flags::LOW_POINT_DENSITY))?;
        let mut sides = self.fit_sides(
            frame,
            &frame2d,
            &coarse,
            thickness,
            belt.depth,
            &mut work.sides,
        );
        if let Some(view) = colour
            && self.config.edges != EdgeSource::Depth
        {
            let started = Instant::now();
            let edges = colour_edges::find_colour_edges(
                view,
                &frame2d,
                &sides.fit.rect,
                thickness,
                &ColourParams::default(),
            );
            let ([length, width], mut outcome) = colour_edges::fuse_with_depth(
                Some(edges),
                &sides.fit,
                [sides.length_mm, sides.width_mm],
                self.config.edges,
            );
            outcome.colour_us = started.elapsed().as_micros() as u64;
            sides.length_mm = length;
            sides.width_mm = width;
            if length.is_some() && width.is_some() {
                sides.flags.remove(Flags::EDGE_NOT_FOUND);
            }
            found.colour = Some(outcome);
        }
        let sides = &*found.sides.insert(sides);
        found.image_pose = self.image_pose(&frame2d, &sides.fit.rect, thickness);
        clock.times.edges_us = clock.lap();
        if let Some(d) = detail {
            self.record_sides(d, sides, &frame2d, thickness);
        }

        let quality = judge_quality(
            top.inliers.len(),
            &coarse,
            sides,
            (belt.depth - thickness) / self.focal_px,
            top.tilt_deg,
        );
        Ok(sides.flags | found.quality.insert(quality).flags)
    }
}

/// Step along each axis of the face for the local image scale, mm: short enough to be local,
/// long enough that rounding does not matter.
const SCALE_STEP_MM: f64 = 10.0;

impl Measurer {
    /// The fitted face `rect`, at `thickness` above the belt, as the image sees it.
    fn image_pose(&self, frame2d: &BeltFrame, rect: &Rect, thickness: f64) -> Option<ImagePose> {
        let to_image = |q: Vector2<f64>| {
            self.rays
                .project(&frame2d.to_3d(&q, thickness))
                .map(|(u, v)| Vector2::new(u, v))
        };
        let centre = to_image(rect.center)?;
        let across = Vector2::new(-rect.axis.y, rect.axis.x);
        let along_px = to_image(rect.center + rect.axis * SCALE_STEP_MM)? - centre;
        let across_px = to_image(rect.center + across * SCALE_STEP_MM)? - centre;
        let px_per_step = 0.5 * (along_px.norm() + across_px.norm());
        (px_per_step > 0.0).then(|| ImagePose {
            mm_per_px: SCALE_STEP_MM / px_per_step,
            length_axis_deg: along_px.y.atan2(along_px.x).to_degrees(),
        })
    }
}

/// The measurement of nothing, for [`Measurement::empty`].
pub(super) fn empty_measurement() -> Measurement {
    Findings::default().into_measurement(Flags::empty(), StageTimes::default())
}

impl Findings {
    /// The one place a measurement is filled in.
    fn into_measurement(mut self, flags: Flags, times: StageTimes) -> Measurement {
        self.measurement(flags, times)
    }

    /// The measurement of these findings; the regions' summaries move into it.
    fn measurement(&mut self, flags: Flags, times: StageTimes) -> Measurement {
        let (sides, top, boxes) = (self.sides.as_ref(), self.top.as_ref(), self.boxes.as_ref());
        let quality = self.quality.as_ref();
        let regions = self.regions.as_mut();
        let counts = PointCounts {
            roi: regions.as_ref().map_or(0, |r| r.roi_pixels),
            belt: regions.as_ref().map_or(0, |r| r.belt_pixels),
            piece: self.piece_pixels,
            top: top.map_or(0, |t| t.inliers.len()),
            top_kept: self.cleaned.as_ref().map_or(0, |c| c.kept.len()),
            edge_samples: sides.map_or([0; 4], |s| s.fit.samples),
        };
        Measurement {
            valid: quality.is_some_and(|q| q.valid),
            length_mm: sides.and_then(|s| s.length_mm),
            width_mm: sides.and_then(|s| s.width_mm),
            thickness_mm: self.thickness_mm,
            thickness_plane_offset_mm: top.map(|t| t.plane_offset_thickness_mm),
            min_area_rect_mm: boxes.and_then(|b| b.min_area_rect_mm),
            pca_box_mm: boxes.and_then(|b| b.pca_box_mm),
            top_tilt_deg: top.map(|t| t.tilt_deg),
            yaw_deg: sides.map(|s| s.yaw_deg),
            center_mm: sides.map(|s| s.center_mm),
            quality: quality.map_or(0, |q| q.score),
            flags,
            pieces_in_view: regions.as_ref().map_or(0, |r| r.components.len()),
            regions: regions
                .map(|r| std::mem::take(&mut r.summaries))
                .unwrap_or_default(),
            counts,
            belt_plane: self.belt.map(|b| b.plane.to_coefficients()),
            image_pose: self.image_pose,
            uncorrected_mm: None,
            times,
        }
    }

    /// Hands the buffers the findings hold back to `work` for the next frame.
    fn recycle(self, work: &mut Workspace) {
        if let Some(regions) = self.regions {
            work.components = regions.components;
        }
        if let Some(top) = self.top {
            work.top_inliers = top.inliers;
        }
        if let Some(sides) = self.sides {
            work.sides.points = sides.fit.points;
        }
    }
}
