//! The measuring pipeline: a depth frame and its camera model in, a measurement out, no I/O.
//!
//! Stages (paper §3.5–3.6, with the fixes `method.md` calls for):
//! 1. [`deproject`]: depth pixels to 3D points, optionally snapped onto disparity levels.
//! 2. belt plane by seeded [`ransac`], taken as the farthest large plane, refitted.
//! 3. [`segment`]: pixels standing above the belt, 8-connected regions inside the ROI.
//! 4. top surface by RANSAC on the piece's points, refitted; its tilt to the belt.
//! 5. [`sor`]: statistical outlier removal on the top points (Open3D's definition).
//! 6. thickness: mean height of the cleaned top points above the belt plane.
//! 7. [`rect`] for a coarse rectangle, then [`edges`] for sub-pixel sides: length and width.
//!
//! The only clock here is the stage stopwatch, which is reported and never changes a result.

pub mod deproject;
pub mod edges;
pub mod icp;
pub mod plane;
pub mod ransac;
pub mod rect;
pub mod segment;
pub mod sor;

use std::time::Instant;

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::frame::{DepthFrame, Intrinsics};
use deproject::{DepthLut, DisparityModel, RayTable};
use edges::{BeltFrame, EdgeFit, EdgeParams, HeightMap};
use plane::Plane;
use ransac::RansacParams;
use rect::Rect;
use segment::{RoiMask, RoiShape};

/// How the pipeline measures; every field has a default (see the named functions).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeasureConfig {
    /// Region of the image that may hold the piece; the whole image when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub roi: Option<RoiShape>,
    /// A pixel belongs to a piece when it stands this far above the belt, mm. Debris is lower.
    #[serde(default = "default_height_threshold_mm")]
    pub height_threshold_mm: f64,
    /// Smaller regions above the belt are debris, mm².
    #[serde(default = "default_min_piece_area_mm2")]
    pub min_piece_area_mm2: f64,
    /// Belt RANSAC inlier distance, mm; by default it follows the sensor's noise, which grows
    /// with the square of the distance: 2.8 mm × (z / 700 mm)², at least 1.5 mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub belt_threshold_mm: Option<f64>,
    /// Top-surface RANSAC inlier distance, mm; the same default rule at the top's distance.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub top_threshold_mm: Option<f64>,
    /// RANSAC iteration cap (the paper's 500).
    #[serde(default = "default_ransac_iterations")]
    pub ransac_iterations: u32,
    /// Seed of RANSAC's sample draws: one frame, one answer.
    #[serde(default = "default_ransac_seed")]
    pub ransac_seed: u64,
    /// Planes turned more than this from the camera's axis cannot be the belt, degrees.
    #[serde(default = "default_max_belt_tilt_deg")]
    pub max_belt_tilt_deg: f64,
    /// Statistical outlier removal: neighbours per point (the paper's 15).
    #[serde(default = "default_sor_neighbours")]
    pub sor_neighbours: usize,
    /// Statistical outlier removal: standard-deviation ratio (the paper's 1.5).
    #[serde(default = "default_sor_ratio")]
    pub sor_ratio: f64,
    /// Neighbour search for outlier removal.
    #[serde(default)]
    pub sor_method: SorMethod,
    /// The belt's running direction in the image, `[dx, dy]`; the length is the side nearer it.
    #[serde(default = "default_running_direction")]
    pub running_direction: [f64; 2],
    /// The sensor's disparity model; when given, depth is snapped onto disparity levels.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub disparity: Option<DisparityModel>,
    /// Depth correction: true depth = (reported − `depth_offset_mm`) / `depth_scale`, as
    /// `treadgauge check-scale` derives it from gauge blocks.
    #[serde(default = "default_depth_scale")]
    pub depth_scale: f64,
    /// Depth offset of the correction, mm.
    #[serde(default)]
    pub depth_offset_mm: f64,
    /// A taught belt plane `[a, b, c, d]` (a·x + b·y + c·z + d = 0, camera frame, mm) used
    /// instead of searching for the belt.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub belt_plane: Option<[f64; 4]>,
}

fn default_height_threshold_mm() -> f64 {
    6.0
}
fn default_min_piece_area_mm2() -> f64 {
    400.0
}
fn default_depth_scale() -> f64 {
    1.0
}
fn default_ransac_iterations() -> u32 {
    500
}
fn default_ransac_seed() -> u64 {
    0x7EAD_6A06E
}
fn default_max_belt_tilt_deg() -> f64 {
    30.0
}
fn default_sor_neighbours() -> usize {
    15
}
fn default_sor_ratio() -> f64 {
    1.5
}
fn default_running_direction() -> [f64; 2] {
    [1.0, 0.0]
}

impl Default for MeasureConfig {
    fn default() -> Self {
        Self {
            roi: None,
            height_threshold_mm: default_height_threshold_mm(),
            min_piece_area_mm2: default_min_piece_area_mm2(),
            belt_threshold_mm: None,
            top_threshold_mm: None,
            ransac_iterations: default_ransac_iterations(),
            ransac_seed: default_ransac_seed(),
            max_belt_tilt_deg: default_max_belt_tilt_deg(),
            sor_neighbours: default_sor_neighbours(),
            sor_ratio: default_sor_ratio(),
            sor_method: SorMethod::default(),
            running_direction: default_running_direction(),
            disparity: None,
            depth_scale: default_depth_scale(),
            depth_offset_mm: 0.0,
            belt_plane: None,
        }
    }
}

/// Neighbour search of the statistical outlier removal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SorMethod {
    /// Neighbours within a window of the pixel grid (fast; agrees with the k-d tree).
    #[default]
    Grid,
    /// Neighbours from a k-d tree over all top points (the reference).
    Kdtree,
}

/// Half-size of the pixel window the grid outlier removal searches: 9 × 9 pixels hold the 15
/// nearest neighbours even on the outline and next to holes (tests check agreement with the
/// k-d tree; 7 × 7 already agrees on 99.98 % of points).
pub const SOR_GRID_RADIUS: u32 = 4;

/// The points that are leftmost or rightmost in their image row. A planar set's pixels in one
/// row lie on one line in space, so only these can be vertices of its convex hull (up to
/// depth noise): the minimum-area rectangle needs no more, and is found much faster.
fn row_extremes(pixels: &[usize], points: &[Vector3<f64>], width: usize) -> Vec<Vector3<f64>> {
    let mut rows: std::collections::BTreeMap<usize, (usize, usize)> = Default::default();
    for (k, &i) in pixels.iter().enumerate() {
        let entry = rows.entry(i / width).or_insert((k, k));
        if i % width < pixels[entry.0] % width {
            entry.0 = k;
        }
        if i % width > pixels[entry.1] % width {
            entry.1 = k;
        }
    }
    rows.values()
        .flat_map(|&(a, b)| [points[a], points[b]])
        .collect()
}

/// Noise-following RANSAC threshold at depth `z_mm`.
pub fn default_threshold_mm(z_mm: f64) -> f64 {
    (2.8 * (z_mm / 700.0).powi(2)).max(1.5)
}

/// Quality flags. Bits 0–5 are the PLC's `quality_flags` (IR 128); higher bits are treadgauge's
/// own and never reach the PLC register.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct Flags(pub u16);

impl Flags {
    /// Too few top points for a trustworthy measurement.
    pub const LOW_POINT_DENSITY: u16 = 1 << 0;
    /// A side of the piece could not be located.
    pub const EDGE_NOT_FOUND: u16 = 1 << 1;
    /// The piece reaches the ROI's or the image's border.
    pub const PARTLY_OUT_OF_VIEW: u16 = 1 << 2;
    /// Motion blur or smear (reserved: not detected from single frames).
    pub const MOTION: u16 = 1 << 3;
    /// The top face has many depth holes.
    pub const TOO_MANY_HOLES: u16 = 1 << 4;
    /// More than one whole piece in view.
    pub const SEVERAL_PIECES: u16 = 1 << 5;
    /// No piece stands above the belt.
    pub const NO_PIECE: u16 = 1 << 8;
    /// No belt plane was found (empty or unusable frame).
    pub const NO_BELT: u16 = 1 << 9;
    /// The top face is not a plane nearly parallel to the belt.
    pub const NO_TOP: u16 = 1 << 10;

    /// Names of the set flags, for people and JSON.
    pub fn names(self) -> Vec<&'static str> {
        [
            (Self::LOW_POINT_DENSITY, "low_point_density"),
            (Self::EDGE_NOT_FOUND, "edge_not_found"),
            (Self::PARTLY_OUT_OF_VIEW, "partly_out_of_view"),
            (Self::MOTION, "motion"),
            (Self::TOO_MANY_HOLES, "too_many_holes"),
            (Self::SEVERAL_PIECES, "several_pieces"),
            (Self::NO_PIECE, "no_piece"),
            (Self::NO_BELT, "no_belt"),
            (Self::NO_TOP, "no_top"),
        ]
        .into_iter()
        .filter(|(bit, _)| self.0 & bit != 0)
        .map(|(_, name)| name)
        .collect()
    }

    /// Whether `bit` is set.
    pub fn has(self, bit: u16) -> bool {
        self.0 & bit != 0
    }

    /// The bits the PLC map defines.
    pub fn plc_bits(self) -> u16 {
        self.0 & 0x3F
    }
}

/// Time spent per stage, µs.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct StageTimes {
    /// Depth to 3D points.
    pub deproject_us: u64,
    /// Belt plane.
    pub belt_us: u64,
    /// Heights and connected regions.
    pub segment_us: u64,
    /// Top-surface plane.
    pub top_us: u64,
    /// Statistical outlier removal.
    pub sor_us: u64,
    /// Coarse rectangle, edges, rectangle fit.
    pub edges_us: u64,
    /// Everything.
    pub total_us: u64,
}

/// Point counts through the stages, for quality and diagnosis.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct PointCounts {
    /// Valid depth pixels inside the ROI.
    pub roi: usize,
    /// Belt inliers.
    pub belt: usize,
    /// Pixels of the measured piece.
    pub piece: usize,
    /// Top-surface RANSAC inliers.
    pub top: usize,
    /// Top points kept by outlier removal.
    pub top_kept: usize,
    /// Edge crossings used, per side (front, left, back, right).
    pub edge_samples: [usize; 4],
}

/// What the pipeline found in one frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Measurement {
    /// A whole piece was measured; false leaves every dimension `None` or partly `None`.
    pub valid: bool,
    /// Length along the running direction, mm.
    pub length_mm: Option<f64>,
    /// Width across it, mm.
    pub width_mm: Option<f64>,
    /// Thickness: mean height of the cleaned top points above the belt, mm.
    pub thickness_mm: Option<f64>,
    /// Thickness as the paper takes it, the difference of the planes' offsets, mm (comparison).
    pub thickness_plane_offset_mm: Option<f64>,
    /// The minimum-area rectangle of the cleaned top points, [length, width], mm (comparison).
    pub min_area_rect_mm: Option<[f64; 2]>,
    /// The PCA box of the cleaned top points, [length, width], mm (comparison).
    pub pca_box_mm: Option<[f64; 2]>,
    /// Angle between the top plane and the belt plane, degrees.
    pub top_tilt_deg: Option<f64>,
    /// Turn of the piece's length axis from the running direction, degrees.
    pub yaw_deg: Option<f64>,
    /// Centre of the piece in belt coordinates (along, across the running direction), mm.
    pub center_mm: Option<[f64; 2]>,
    /// Confidence, 0–1000 (0 when invalid).
    pub quality: u16,
    /// Quality flags.
    pub flags: Flags,
    /// Regions standing above the belt that are large enough to be pieces, whole or cut.
    pub pieces_in_view: usize,
    /// Where those regions are, for tracking pieces from frame to frame.
    pub regions: Vec<RegionSummary>,
    /// Points through the stages.
    pub counts: PointCounts,
    /// The belt plane `[a, b, c, d]`, normal towards the camera.
    pub belt_plane: Option<[f64; 4]>,
    /// Time per stage.
    pub times: StageTimes,
}

/// A region standing above the belt, in belt coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RegionSummary {
    /// Centre along the running direction, mm (from the camera's foot on the belt).
    pub along_mm: f64,
    /// Centre across it, mm.
    pub across_mm: f64,
    /// Not cut by the ROI or image border.
    pub whole: bool,
    /// Pixels.
    pub pixels: usize,
}

/// Intermediate clouds and shapes of one measurement, for `--dump` and `--report`.
#[derive(Debug, Clone, Default)]
pub struct Detail {
    /// Belt inlier points.
    pub belt: Vec<Vector3<f64>>,
    /// The measured piece's points.
    pub piece: Vec<Vector3<f64>>,
    /// Top-surface points before outlier removal.
    pub top: Vec<Vector3<f64>>,
    /// Top-surface points after outlier removal.
    pub top_kept: Vec<Vector3<f64>>,
    /// Pixel indices of the measured piece.
    pub piece_pixels: Vec<usize>,
    /// The fitted rectangle's corners in image pixels, at the top's height.
    pub rect_image: Vec<(f64, f64)>,
    /// Edge crossings in image pixels.
    pub edge_image: Vec<(f64, f64)>,
}

/// A configuration the measurer cannot work with.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("measure.{field}: {reason}")]
pub struct MeasureConfigError {
    /// The field at fault.
    pub field: &'static str,
    /// What is wrong.
    pub reason: String,
}

/// The pipeline for one camera model: tables built once, buffers reused frame to frame.
pub struct Measurer {
    /// The configuration.
    config: MeasureConfig,
    /// Focal length, for footprints.
    focal_px: f64,
    /// Vertical focal length, for the outlier search's distance bound.
    fy_px: f64,
    /// Pixel rays.
    rays: RayTable,
    /// The ROI mask.
    roi: RoiMask,
    /// Depth count → mm for the frame's unit (rebuilt when the unit changes).
    lut: DepthLut,
    /// The unit the LUT was built for.
    lut_unit: f64,
    /// Height above the belt per pixel, reused.
    heights: Vec<f64>,
    /// Pixels standing above the belt, reused.
    above: Vec<bool>,
}

impl Measurer {
    /// Builds the tables for a camera model; checks the configuration.
    pub fn new(intrinsics: &Intrinsics, config: MeasureConfig) -> Result<Self, MeasureConfigError> {
        let err = |field: &'static str, reason: String| Err(MeasureConfigError { field, reason });
        if !(config.height_threshold_mm.is_finite() && config.height_threshold_mm > 0.0) {
            return err(
                "height_threshold_mm",
                "must be a positive height in mm".into(),
            );
        }
        if !(config.sor_ratio.is_finite() && config.sor_ratio > 0.0) {
            return err("sor_ratio", "must be positive".into());
        }
        if !(2..=sor::MAX_GRID_NEIGHBOURS).contains(&config.sor_neighbours) {
            return err(
                "sor_neighbours",
                format!("must be 2…{}", sor::MAX_GRID_NEIGHBOURS),
            );
        }
        if !(0.5..=2.0).contains(&config.depth_scale) || !config.depth_offset_mm.is_finite() {
            return err(
                "depth_scale",
                "must lie within 0.5–2.0, with a finite depth_offset_mm".into(),
            );
        }
        if config.ransac_iterations == 0 {
            return err("ransac_iterations", "must be at least 1".into());
        }
        let [dx, dy] = config.running_direction;
        if !(dx.is_finite() && dy.is_finite() && dx.hypot(dy) > 0.0) {
            return err(
                "running_direction",
                "must be a non-zero [dx, dy] image direction".into(),
            );
        }
        for (field, value) in [
            ("belt_threshold_mm", config.belt_threshold_mm),
            ("top_threshold_mm", config.top_threshold_mm),
        ] {
            if value.is_some_and(|v| !(v.is_finite() && v > 0.0)) {
                return err(field, "must be a positive distance in mm".into());
            }
        }
        let roi = match &config.roi {
            None => RoiMask::full(intrinsics.width, intrinsics.height),
            Some(shape) => match RoiMask::new(shape, intrinsics.width, intrinsics.height) {
                Some(mask) => mask,
                None => {
                    return err(
                        "roi",
                        format!(
                            "covers no pixel of the {}×{} image",
                            intrinsics.width, intrinsics.height
                        ),
                    );
                }
            },
        };
        let pixels = intrinsics.pixel_count();
        Ok(Self {
            focal_px: intrinsics.fx,
            fy_px: intrinsics.fy,
            rays: RayTable::new(intrinsics),
            roi,
            lut: DepthLut::new(
                1.0,
                config.disparity.map(|d| (d, intrinsics.fx)),
                config.depth_scale,
                config.depth_offset_mm,
            ),
            lut_unit: 1.0,
            heights: vec![f64::NAN; pixels],
            above: vec![false; pixels],
            config,
        })
    }

    /// The configuration in use.
    pub fn config(&self) -> &MeasureConfig {
        &self.config
    }

    /// The pixel rays, for reports.
    pub fn rays(&self) -> &RayTable {
        &self.rays
    }

    /// Measures one frame.
    pub fn measure(&mut self, frame: &DepthFrame) -> Measurement {
        self.run(frame, None)
    }

    /// Measures one frame and keeps the intermediate clouds.
    pub fn measure_detailed(&mut self, frame: &DepthFrame) -> (Measurement, Detail) {
        let mut detail = Detail::default();
        let m = self.run(frame, Some(&mut detail));
        (m, detail)
    }

    fn run(&mut self, frame: &DepthFrame, mut detail: Option<&mut Detail>) -> Measurement {
        let started = Instant::now();
        let mut times = StageTimes::default();
        let mut lap = {
            let mut last = started;
            move || {
                let now = Instant::now();
                let us = now.duration_since(last).as_micros() as u64;
                last = now;
                us
            }
        };
        let mut m = Measurement {
            valid: false,
            length_mm: None,
            width_mm: None,
            thickness_mm: None,
            thickness_plane_offset_mm: None,
            min_area_rect_mm: None,
            pca_box_mm: None,
            top_tilt_deg: None,
            yaw_deg: None,
            center_mm: None,
            quality: 0,
            flags: Flags::default(),
            pieces_in_view: 0,
            regions: Vec::new(),
            counts: PointCounts::default(),
            belt_plane: None,
            times,
        };
        if (frame.width, frame.height) != (self.rays.width(), self.rays.height())
            || frame.data.len() != self.heights.len()
        {
            m.flags.0 |= Flags::NO_BELT;
            return m;
        }
        if frame.unit_mm != self.lut_unit {
            self.lut = DepthLut::new(
                frame.unit_mm,
                self.config.disparity.map(|d| (d, self.focal_px)),
                self.config.depth_scale,
                self.config.depth_offset_mm,
            );
            self.lut_unit = frame.unit_mm;
        }

        // 1. Deproject a sparse grid of valid ROI pixels: enough for the belt plane, and every
        //    other pixel's height is computed from its ray without building its point.
        let sample = self.sparse_sample(frame);
        times.deproject_us = lap();

        // 2. The belt: the farthest large plane, or the taught one.
        let Some(belt) = self.find_belt(&sample) else {
            m.flags.0 |= Flags::NO_BELT;
            times.belt_us = lap();
            return self.finish(m, times, started);
        };
        m.belt_plane = Some([belt.normal.x, belt.normal.y, belt.normal.z, belt.offset]);
        let belt_depth = -belt.offset / belt.normal.z.abs().max(1e-6);
        let belt_threshold = self
            .config
            .belt_threshold_mm
            .unwrap_or_else(|| default_threshold_mm(belt_depth));
        times.belt_us = lap();

        // 3. Heights above the belt and the regions standing on it.
        let mut roi_count = 0;
        let mut belt_count = 0;
        let gate = self.config.height_threshold_mm;
        // h = n·(z·ray) + d, written as one pass over parallel arrays (no bounds checks).
        let (nx, ny, nz, d) = (belt.normal.x, belt.normal.y, belt.normal.z, belt.offset);
        for ((((height, above), &count), &inside), &[rx, ry]) in self
            .heights
            .iter_mut()
            .zip(self.above.iter_mut())
            .zip(&frame.data)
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
            belt_count += usize::from(h.abs() <= belt_threshold);
        }
        m.counts.roi = roi_count;
        m.counts.belt = belt_count;
        if let Some(d) = detail.as_deref_mut() {
            d.belt = (0..frame.data.len())
                .filter(|&i| self.heights[i].abs() <= belt_threshold)
                .map(|i| self.rays.point(i, self.lut.mm(frame.data[i])))
                .collect();
        }
        let footprint = belt_depth / self.focal_px;
        let min_pixels = (self.config.min_piece_area_mm2 / (footprint * footprint))
            .ceil()
            .max(4.0) as usize;
        let regions = segment::components(&self.above, &self.roi, min_pixels);
        m.pieces_in_view = regions.len();
        let [dx, dy] = self.config.running_direction;
        let frame2d = BeltFrame::new(belt, &Vector3::new(dx, dy, 0.0));
        if let Some(frame2d) = &frame2d {
            let w = self.rays.width() as usize;
            for region in &regions {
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
                    m.regions.push(RegionSummary {
                        along_mm: c.x,
                        across_mm: c.y,
                        whole: !region.touches_border,
                        pixels: region.pixels.len(),
                    });
                }
            }
        }
        let whole: Vec<&segment::Component> =
            regions.iter().filter(|c| !c.touches_border).collect();
        times.segment_us = lap();
        let piece = match whole.as_slice() {
            [] => {
                m.flags.0 |= if regions.is_empty() {
                    Flags::NO_PIECE
                } else {
                    Flags::PARTLY_OUT_OF_VIEW
                };
                return self.finish(m, times, started);
            }
            [one] => *one,
            _ => {
                m.flags.0 |= Flags::SEVERAL_PIECES;
                return self.finish(m, times, started);
            }
        };
        m.counts.piece = piece.pixels.len();
        let piece_points: Vec<(Vector3<f64>, usize)> = piece
            .pixels
            .iter()
            .map(|&i| (self.rays.point(i, self.lut.mm(frame.data[i])), i))
            .collect();
        if let Some(d) = detail.as_deref_mut() {
            d.piece = piece_points.iter().map(|(p, _)| *p).collect();
            d.piece_pixels = piece.pixels.clone();
        }

        // 4. The top surface.
        let cloud: Vec<Vector3<f64>> = piece_points.iter().map(|(p, _)| *p).collect();
        let top_depth = cloud.iter().map(|p| p.z).sum::<f64>() / cloud.len().max(1) as f64;
        let top_threshold = self
            .config
            .top_threshold_mm
            .unwrap_or_else(|| default_threshold_mm(top_depth));
        let params = RansacParams {
            max_iterations: self.config.ransac_iterations,
            threshold: top_threshold,
            seed: self.config.ransac_seed ^ 0x5EED,
            ..RansacParams::default()
        };
        let top = ransac::fit_plane_where(&cloud, &params, |p| p.angle_deg(&belt) < 20.0);
        times.top_us = lap();
        let Some(top) = top else {
            m.flags.0 |= Flags::NO_TOP;
            return self.finish(m, times, started);
        };
        let top_plane = top.plane.facing(&Vector3::zeros());
        m.top_tilt_deg = Some(top_plane.angle_deg(&belt));
        m.counts.top = top.inliers.len();
        m.thickness_plane_offset_mm = Some(belt.offset - top_plane.offset);

        // 5. Statistical outlier removal on the top points.
        let top_points: Vec<Vector3<f64>> = top.inliers.iter().map(|&k| cloud[k]).collect();
        let sor = match self.config.sor_method {
            SorMethod::Kdtree => sor::remove_outliers_kdtree(
                &top_points,
                self.config.sor_neighbours,
                self.config.sor_ratio,
            ),
            SorMethod::Grid => {
                let w = self.rays.width() as usize;
                let pixels: Vec<(u32, u32)> = top
                    .inliers
                    .iter()
                    .map(|&k| {
                        let i = piece_points[k].1;
                        ((i % w) as u32, (i / w) as u32)
                    })
                    .collect();
                let slopes: Vec<f64> = top
                    .inliers
                    .iter()
                    .map(|&k| {
                        let ray = self.rays.ray(piece_points[k].1);
                        ray.x.hypot(ray.y)
                    })
                    .collect();
                sor::remove_outliers_grid(
                    &top_points,
                    &pixels,
                    &slopes,
                    self.focal_px.min(self.fy_px),
                    SOR_GRID_RADIUS,
                    self.config.sor_neighbours,
                    self.config.sor_ratio,
                )
            }
        };
        let kept: Vec<Vector3<f64>> = top_points
            .iter()
            .zip(&sor.keep)
            .filter(|(_, k)| **k)
            .map(|(p, _)| *p)
            .collect();
        m.counts.top_kept = kept.len();
        times.sor_us = lap();
        if let Some(d) = detail.as_deref_mut() {
            d.top = top_points.clone();
            d.top_kept = kept.clone();
        }
        if kept.len() < 10 {
            m.flags.0 |= Flags::LOW_POINT_DENSITY;
            return self.finish(m, times, started);
        }

        // 6. Thickness.
        let thickness =
            kept.iter().map(|p| belt.signed_distance(p)).sum::<f64>() / kept.len() as f64;
        m.thickness_mm = Some(thickness);

        // 7. Length and width from the edges.
        let Some(frame2d) = frame2d else {
            m.flags.0 |= Flags::NO_BELT;
            return self.finish(m, times, started);
        };
        let flat: Vec<Vector2<f64>> = kept.iter().map(|p| frame2d.to_2d(p)).collect();
        let w = self.rays.width() as usize;
        let top_pixels: Vec<usize> = top.inliers.iter().map(|&k| piece_points[k].1).collect();
        let kept_pixels: Vec<usize> = top_pixels
            .iter()
            .zip(&sor.keep)
            .filter(|(_, k)| **k)
            .map(|(i, _)| *i)
            .collect();
        let kept_outline: Vec<Vector2<f64>> = row_extremes(&kept_pixels, &kept, w)
            .iter()
            .map(|p| frame2d.to_2d(p))
            .collect();
        m.min_area_rect_mm =
            rect::min_area_rect(&kept_outline).map(|r| r.aligned_to(&Vector2::x()).extent);
        m.pca_box_mm = rect::pca_box(&flat).map(|r| r.aligned_to(&Vector2::x()).extent);
        // The edge search starts from the rectangle of all top points: outlier removal strips
        // the outline ring, which would start it a pixel inside every side.
        let all_top: Vec<Vector2<f64>> = row_extremes(&top_pixels, &top_points, w)
            .iter()
            .map(|p| frame2d.to_2d(p))
            .collect();
        let Some(coarse) = rect::min_area_rect(&all_top).map(|r| r.aligned_to(&Vector2::x()))
        else {
            m.flags.0 |= Flags::LOW_POINT_DENSITY;
            return self.finish(m, times, started);
        };
        let map = HeightMap {
            heights: &self.heights,
            width: self.rays.width(),
            height: self.rays.height(),
        };
        let shadow = self.config.disparity.map(|d| edges::ShadowModel {
            focal_baseline: self.focal_px * d.baseline_mm,
            baseline_mm: d.baseline_mm,
            projector_side: d.projector_side(),
        });
        let fit = edges::fit_edges(
            &map,
            &self.rays,
            &frame2d,
            &coarse,
            thickness,
            &EdgeParams::default(),
            shadow,
        );
        m.counts.edge_samples = fit.samples;
        self.judge_edges(
            &mut m,
            &fit,
            &coarse,
            4.0 * (belt_depth - thickness) / self.focal_px,
        );
        times.edges_us = lap();
        if let Some(d) = detail {
            d.rect_image = fit
                .rect
                .corners()
                .iter()
                .filter_map(|c| self.rays.project(&frame2d.to_3d(c, thickness)))
                .collect();
            d.edge_image = fit
                .points
                .iter()
                .flatten()
                .filter_map(|c| self.rays.project(&frame2d.to_3d(c, thickness)))
                .collect();
        }

        // Density and holes against what the footprint predicts.
        let top_footprint = (belt_depth - thickness) / self.focal_px;
        let expected = coarse.area() / (top_footprint * top_footprint);
        let fill = m.counts.top as f64 / expected.max(1.0);
        if m.counts.top < 200 {
            m.flags.0 |= Flags::LOW_POINT_DENSITY;
        }
        if fill < 0.75 {
            m.flags.0 |= Flags::TOO_MANY_HOLES;
        }
        m.valid = m.length_mm.is_some() && m.width_mm.is_some() && m.thickness_mm.is_some();
        if m.valid {
            let missing_edges = fit.found.iter().filter(|f| !**f).count() as f64;
            let tilt = m.top_tilt_deg.unwrap_or(0.0);
            let score = 1000.0
                - 150.0 * missing_edges
                - (400.0 * (0.92 - fill).max(0.0)).min(300.0)
                - (200.0 * (fit.rms_mm - 0.3).max(0.0)).min(200.0)
                - (50.0 * (tilt - 1.0).max(0.0)).min(200.0)
                - if m.flags.has(Flags::LOW_POINT_DENSITY) {
                    300.0
                } else {
                    0.0
                };
            m.quality = score.clamp(0.0, 1000.0).round() as u16;
        }
        self.finish(m, times, started)
    }

    /// Takes length and width from the edge fit where its sides were found and agree with the
    /// coarse rectangle (within 5 % or `slack_mm`, four pixels); otherwise the dimension is
    /// invalid and flagged.
    fn judge_edges(&self, m: &mut Measurement, fit: &EdgeFit, coarse: &Rect, slack_mm: f64) {
        let agrees = |edge: f64, rough: f64| (edge - rough).abs() <= (0.05 * rough).max(slack_mm);
        let length_ok =
            fit.found[0] && fit.found[2] && agrees(fit.rect.extent[0], coarse.extent[0]);
        let width_ok = fit.found[1] && fit.found[3] && agrees(fit.rect.extent[1], coarse.extent[1]);
        if !(length_ok && width_ok) {
            m.flags.0 |= Flags::EDGE_NOT_FOUND;
        }
        m.length_mm = length_ok.then_some(fit.rect.extent[0]);
        m.width_mm = width_ok.then_some(fit.rect.extent[1]);
        m.yaw_deg = Some(fit.rect.axis.y.atan2(fit.rect.axis.x).to_degrees());
        m.center_mm = Some([fit.rect.center.x, fit.rect.center.y]);
    }

    fn finish(&self, mut m: Measurement, mut times: StageTimes, started: Instant) -> Measurement {
        times.total_us = started.elapsed().as_micros() as u64;
        m.times = times;
        m
    }

    /// The belt as this frame alone shows it (the taught plane ignored): a plane and its inlier
    /// points from the sparse sample, for checking the belt against its reference.
    pub fn belt_sample(&self, frame: &DepthFrame) -> Option<(Plane, Vec<Vector3<f64>>)> {
        if (frame.width, frame.height) != (self.rays.width(), self.rays.height())
            || frame.unit_mm != self.lut_unit
        {
            return None;
        }
        let sample = self.sparse_sample(frame);
        let plane = self.search_belt(&sample)?;
        let threshold = self
            .config
            .belt_threshold_mm
            .unwrap_or_else(|| default_threshold_mm(-plane.offset));
        let inliers = sample
            .into_iter()
            .filter(|p| plane.signed_distance(p).abs() <= threshold)
            .collect();
        Some((plane, inliers))
    }

    /// The 3D points of a sparse grid of valid ROI pixels (about 20 000 whatever the
    /// resolution): enough for the belt plane.
    fn sparse_sample(&self, frame: &DepthFrame) -> Vec<Vector3<f64>> {
        let step = self.belt_sample_step();
        let (w, h) = (self.rays.width() as usize, self.rays.height() as usize);
        let mut sample = Vec::with_capacity((w / step + 1) * (h / step + 1));
        for y in (step / 2..h).step_by(step) {
            for x in (step / 2..w).step_by(step) {
                let i = y * w + x;
                let count = frame.data[i];
                if count != 0 && self.roi.inside[i] {
                    sample.push(self.rays.point(i, self.lut.mm(count)));
                }
            }
        }
        sample
    }

    /// Grid step of the belt sample: about 20 000 pixels whatever the resolution.
    fn belt_sample_step(&self) -> usize {
        let pixels = self.rays.width() as usize * self.rays.height() as usize;
        ((pixels as f64 / 20_000.0).sqrt().round() as usize).max(1)
    }

    /// The belt: the taught plane when configured, else the farthest large plane facing the
    /// camera, found by RANSAC on a subsample and refitted on all its inliers.
    fn find_belt(&self, points: &[Vector3<f64>]) -> Option<Plane> {
        let Some([a, b, c, d]) = self.config.belt_plane else {
            return self.search_belt(points);
        };
        let norm = (a * a + b * b + c * c).sqrt();
        (norm > 0.0).then(|| {
            Plane {
                normal: Vector3::new(a, b, c) / norm,
                offset: d / norm,
            }
            .facing(&Vector3::zeros())
        })
    }

    /// The farthest large plane facing the camera, by RANSAC on `points`, refitted.
    fn search_belt(&self, points: &[Vector3<f64>]) -> Option<Plane> {
        if points.len() < 50 {
            return None;
        }
        let median_depth = {
            let mut z: Vec<f64> = points.iter().step_by(97).map(|p| p.z).collect();
            let mid = z.len() / 2;
            *z.select_nth_unstable_by(mid, f64::total_cmp).1
        };
        let threshold = self
            .config
            .belt_threshold_mm
            .unwrap_or_else(|| default_threshold_mm(median_depth));
        let max_tilt = self.config.max_belt_tilt_deg.to_radians().cos();
        let mut candidates: Vec<Vector3<f64>> = points.to_vec();
        for attempt in 0..3u64 {
            let params = RansacParams {
                max_iterations: self.config.ransac_iterations,
                threshold,
                seed: self.config.ransac_seed.wrapping_add(attempt),
                ..RansacParams::default()
            };
            let found =
                ransac::fit_plane_where(&candidates, &params, |p| p.normal.z.abs() >= max_tilt)?;
            let plane = found.plane.facing(&Vector3::zeros());
            // Something large lies beyond this plane: it is not the belt.
            let beyond = candidates
                .iter()
                .filter(|p| plane.signed_distance(p) < -3.0 * threshold)
                .count();
            if beyond * 20 < candidates.len() || attempt == 2 {
                let inliers = points
                    .iter()
                    .filter(|p| plane.signed_distance(p).abs() <= threshold)
                    .copied();
                let refit = Plane::fit(inliers)
                    .map(|f| f.plane.facing(&Vector3::zeros()))
                    .unwrap_or(plane);
                return Some(refit);
            }
            let mut keep = vec![true; candidates.len()];
            for &i in &found.inliers {
                keep[i] = false;
            }
            let mut k = 0;
            candidates.retain(|_| {
                k += 1;
                keep[k - 1]
            });
            if candidates.len() < 50 {
                return None;
            }
        }
        None
    }
}
