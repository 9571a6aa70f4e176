//! The measuring pipeline: a depth frame and its camera model in, a measurement out, no I/O.
//! This file holds the public types and the [`Measurer`] API; `pipeline` chains the stages,
//! `stages/` holds one file per stage, and the algorithms they use sit beside them.
//!
//! Stages (paper §3.5–3.6, with the fixes `docs/method.md` calls for):
//! 1. [`deproject`]: depth pixels to 3D points, optionally snapped onto disparity levels.
//! 2. belt plane by seeded [`ransac`], taken as the farthest large plane, refitted.
//! 3. [`segment`]: pixels standing above the belt, 8-connected regions inside the ROI.
//! 4. top surface by RANSAC on the piece's points, refitted; its tilt to the belt.
//! 5. [`sor`]: statistical outlier removal on the top points (Open3D's definition).
//! 6. thickness: mean height of the cleaned top points above the belt plane.
//! 7. [`rect`] for a coarse rectangle, then [`edges`] for sub-pixel sides: length and width.
//! 8. quality: a confidence score and the density and hole flags.
//! 9. [`master`]: when the configuration carries a taught master, its correction of L, W, T.
//!
//! A profiled tread (a recipe with a profile) is measured further by [`profile`], a stage of
//! its own on the frame and the belt the pipeline found; the slab's path does not run it.
//!
//! The only clock here is the stage stopwatch, which is reported and never changes a result.

pub mod colour_edges;
pub mod deproject;
pub mod edges;
mod flags;
pub mod icp;
pub mod master;
mod pipeline;
pub mod plane;
pub mod profile;
pub mod ransac;
pub mod rect;
pub mod segment;
pub mod sor;
mod stages;
pub mod stitch;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::frame::{DepthFrame, Intrinsics};
use crate::measurand::{Measurand, PerMeasurand};
use deproject::{DepthLut, DisparityModel, RayTable};
pub use flags::Flags;
use plane::Plane;
use segment::{RoiMask, RoiShape};

/// How the pipeline measures; every field has a default (see the named functions). The
/// configuration's `[measure]` section holds these keys (`config::measure` reads and resolves
/// it); this type is what the pipeline is given, taught belt and master included.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasureConfig {
    /// Region of the image that may hold the piece; the whole image when absent.
    pub roi: Option<RoiShape>,
    /// A pixel belongs to a piece when it stands this far above the belt, mm. Debris is lower.
    pub height_threshold_mm: f64,
    /// Smaller regions above the belt are debris, mm².
    pub min_piece_area_mm2: f64,
    /// Belt RANSAC inlier distance, mm; by default it follows the sensor's noise, which grows
    /// with the square of the distance: 2.8 mm × (z / 700 mm)², at least 1.5 mm.
    pub belt_threshold_mm: Option<f64>,
    /// Top-surface RANSAC inlier distance, mm; the same default rule at the top's distance.
    pub top_threshold_mm: Option<f64>,
    /// RANSAC iteration cap (the paper's 500).
    pub ransac_iterations: u32,
    /// Seed of RANSAC's sample draws: one frame, one answer.
    pub ransac_seed: u64,
    /// Planes turned more than this from the camera's axis cannot be the belt, degrees.
    pub max_belt_tilt_deg: f64,
    /// Statistical outlier removal: neighbours per point (the paper's 15).
    pub sor_neighbours: usize,
    /// Statistical outlier removal: standard-deviation ratio (the paper's 1.5).
    pub sor_ratio: f64,
    /// Neighbour search for outlier removal.
    pub sor_method: SorMethod,
    /// The belt's running direction in the image: `"auto"` (learnt from the pieces' motion) or
    /// `[dx, dy]`; the length is the side nearer it.
    pub running_direction: RunningDirection,
    /// The sensor's disparity model; when given, depth is snapped onto disparity levels.
    pub disparity: Option<DisparityModel>,
    /// Depth correction: true depth = (reported − `depth_offset_mm`) / `depth_scale`, as
    /// `treadgauge check-scale` derives it from gauge blocks.
    pub depth_scale: f64,
    /// Depth offset of the correction, mm.
    pub depth_offset_mm: f64,
    /// A taught belt plane `[a, b, c, d]` (a·x + b·y + c·z + d = 0, camera frame, mm) used
    /// instead of searching for the belt.
    pub belt_plane: Option<[f64; 4]>,
    /// A taught master's correction, applied to every measurement at the end (the
    /// configuration names the master's file; whoever resolves it loads the model).
    pub master: Option<master::MasterModel>,
    /// Which edges give length and width when a colour frame comes with the depth frame.
    pub edges: colour_edges::EdgeSource,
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
            running_direction: RunningDirection::Auto,
            disparity: None,
            depth_scale: default_depth_scale(),
            depth_offset_mm: 0.0,
            belt_plane: None,
            master: None,
            edges: colour_edges::EdgeSource::Auto,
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

/// The belt's running direction in the image, which decides which side of a piece is its
/// length (the side nearer the running direction) and what "along" means for tracking.
///
/// In a configuration: `running_direction = "auto"` (the default) or `[dx, dy]` (an image
/// direction, x right, y down: `[1, 0]` for a belt running towards the image's right).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum RunningDirection {
    /// Learnt from the pieces' motion on the belt: the median direction of the first pieces
    /// that crossed the view (`track`), from then on used as if configured. Until then a frame
    /// is measured with its piece's longer side as the length and belt coordinates along image
    /// +x; a piece followed on the belt is judged with its side along its own observed motion
    /// (the tracker reorders its samples when it leaves), so the first pieces never get
    /// swapped verdicts. A single still frame has no motion: the longer side is the length.
    #[default]
    Auto,
    /// A configured image direction `[dx, dy]`; the pieces' motion only checks it.
    Fixed([f64; 2]),
}

/// The image direction belt coordinates follow while `"auto"` has not learnt the belt's.
pub const PROVISIONAL_DIRECTION: [f64; 2] = [1.0, 0.0];

impl Serialize for RunningDirection {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        match self {
            RunningDirection::Auto => serializer.serialize_str("auto"),
            RunningDirection::Fixed(d) => d.serialize(serializer),
        }
    }
}

impl<'de> Deserialize<'de> for RunningDirection {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer.deserialize_any(RunningDirectionVisitor)
    }
}

/// Reads `"auto"` or `[dx, dy]`.
struct RunningDirectionVisitor;

impl<'de> serde::de::Visitor<'de> for RunningDirectionVisitor {
    type Value = RunningDirection;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("\"auto\" or an image direction [dx, dy]")
    }

    fn visit_str<E: serde::de::Error>(self, text: &str) -> Result<Self::Value, E> {
        match text {
            "auto" => Ok(RunningDirection::Auto),
            other => Err(E::invalid_value(serde::de::Unexpected::Str(other), &self)),
        }
    }

    fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
        let mut next = |k: usize| -> Result<f64, A::Error> {
            seq.next_element::<f64>()?
                .ok_or_else(|| serde::de::Error::invalid_length(k, &self))
        };
        let direction = [next(0)?, next(1)?];
        if seq.next_element::<serde::de::IgnoredAny>()?.is_some() {
            return Err(serde::de::Error::invalid_length(3, &self));
        }
        Ok(RunningDirection::Fixed(direction))
    }
}

/// The image direction `[dx, dy]` whose belt coordinates' first axis is `along`, a unit
/// direction given in the belt coordinates built on image direction `measuring` of the belt
/// plane `belt_plane`: what a direction seen on the belt is as a `running_direction`. `None`
/// for a belt plane seen edge-on or a degenerate direction.
pub fn image_direction(
    belt_plane: [f64; 4],
    measuring: [f64; 2],
    along: [f64; 2],
) -> Option<[f64; 2]> {
    let plane = Plane::from_coefficients(belt_plane)?;
    let frame = edges::BeltFrame::new(plane, &Vector3::new(measuring[0], measuring[1], 0.0))?;
    let on_belt = frame.e1 * along[0] + frame.e2 * along[1];
    let n = plane.normal;
    if n.z.abs() < 1e-9 {
        return None;
    }
    // The image direction (dx, dy, 0) projects onto the belt along `on_belt` when it differs
    // from it by a multiple of the normal.
    let d = [
        on_belt.x - on_belt.z * n.x / n.z,
        on_belt.y - on_belt.z * n.y / n.z,
    ];
    let norm = d[0].hypot(d[1]);
    (norm > 1e-9).then(|| [d[0] / norm, d[1] / norm])
}

/// Half-size of the pixel window the grid outlier removal searches: 9 × 9 pixels hold the 15
/// nearest neighbours even on the outline and next to holes (tests check agreement with the
/// k-d tree; 7 × 7 already agrees on 99.98 % of points).
pub const SOR_GRID_RADIUS: u32 = 4;

/// Most RANSAC draws a configuration may ask for (200 × the paper's 500): enough to find a
/// plane holding 5 % of the points with 99.99 % confidence; more only spends the frame's time.
pub const MAX_RANSAC_ITERATIONS: u32 = 100_000;

/// Noise-following RANSAC threshold at depth `z_mm`.
pub fn default_threshold_mm(z_mm: f64) -> f64 {
    (2.8 * (z_mm / 700.0).powi(2)).max(1.5)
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
    /// Where the fitted top face lies in the image, for corrections made in pixels.
    pub image_pose: Option<ImagePose>,
    /// Each measurand's value before a master's correction, mm; `None` when no master
    /// corrected this measurement.
    pub uncorrected_mm: Option<PerMeasurand<Option<f64>>>,
    /// Time per stage.
    pub times: StageTimes,
}

/// The fitted top face in the image: what a correction in pixels needs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ImagePose {
    /// Local scale at the face's centre, mm per image pixel (≈ z / f; mean of both axes).
    pub mm_per_px: f64,
    /// Angle of the length axis in the image from +x, degrees (image y down).
    pub length_axis_deg: f64,
}

impl Measurement {
    /// The value the pipeline measured for `m`, mm.
    pub fn value_mm(&self, m: Measurand) -> Option<f64> {
        match m {
            Measurand::Length => self.length_mm,
            Measurand::Width => self.width_mm,
            Measurand::Thickness => self.thickness_mm,
        }
    }

    /// Every measurand's value, mm.
    pub fn values_mm(&self) -> PerMeasurand<Option<f64>> {
        PerMeasurand::from_fn(|m| self.value_mm(m))
    }

    /// A measurement of nothing: invalid, every value absent.
    pub fn empty() -> Self {
        pipeline::empty_measurement()
    }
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
    pub pixels: usize,
    /// What a cut region shows of its piece's ends and sides, for pieces longer than the view
    /// (`None` for a whole region).
    #[serde(skip)]
    pub ends: Option<stitch::RegionEnds>,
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
    /// The rays' smallest spacing in the outlier search's window, for its distance bound.
    sor_ray_spacing: f64,
    /// Pixel rays.
    rays: RayTable,
    roi: RoiMask,
    /// Depth count → mm for the frame's unit (rebuilt when the unit changes).
    lut: DepthLut,
    /// The unit the LUT was built for.
    lut_unit: f64,
    /// The stages' other buffers, reused.
    work: stages::Workspace,
    /// The belt's running direction in the image: the configured one, or the one learnt from
    /// the pieces' motion; `None` while `"auto"` has not learnt it.
    direction: Option<[f64; 2]>,
    /// The outlier search's buffers, reused.
    outliers: stages::outliers::OutlierBuffers,
}

impl MeasureConfig {
    /// Checks every value against what it may be for a camera of this model, naming the field.
    pub fn check(&self, intrinsics: &Intrinsics) -> Result<(), MeasureConfigError> {
        self.checked_roi(intrinsics).map(drop)
    }

    /// The checks, and the ROI mask they end with (a ROI must cover a pixel of the image).
    fn checked_roi(&self, intrinsics: &Intrinsics) -> Result<RoiMask, MeasureConfigError> {
        let err = |field: &'static str, reason: String| Err(MeasureConfigError { field, reason });
        if !(self.height_threshold_mm.is_finite() && self.height_threshold_mm > 0.0) {
            return err(
                "height_threshold_mm",
                "must be a positive height in mm".into(),
            );
        }
        if !(self.sor_ratio.is_finite() && self.sor_ratio > 0.0) {
            return err("sor_ratio", "must be positive".into());
        }
        if !(2..=sor::MAX_GRID_NEIGHBOURS).contains(&self.sor_neighbours) {
            return err(
                "sor_neighbours",
                format!("must be 2…{}", sor::MAX_GRID_NEIGHBOURS),
            );
        }
        if !(0.5..=2.0).contains(&self.depth_scale) || !self.depth_offset_mm.is_finite() {
            return err(
                "depth_scale",
                "must lie within 0.5–2.0, with a finite depth_offset_mm".into(),
            );
        }
        if !(1..=MAX_RANSAC_ITERATIONS).contains(&self.ransac_iterations) {
            return err(
                "ransac_iterations",
                format!("must be 1…{MAX_RANSAC_ITERATIONS}"),
            );
        }
        if let RunningDirection::Fixed([dx, dy]) = self.running_direction
            && !(dx.is_finite() && dy.is_finite() && dx.hypot(dy) > 0.0)
        {
            return err(
                "running_direction",
                "must be \"auto\" or a non-zero [dx, dy] image direction".into(),
            );
        }
        for (field, value) in [
            ("belt_threshold_mm", self.belt_threshold_mm),
            ("top_threshold_mm", self.top_threshold_mm),
        ] {
            if value.is_some_and(|v| !(v.is_finite() && v > 0.0)) {
                return err(field, "must be a positive distance in mm".into());
            }
        }
        match &self.roi {
            None => Ok(RoiMask::full(intrinsics.width, intrinsics.height)),
            Some(shape) => match RoiMask::new(shape, intrinsics.width, intrinsics.height) {
                Some(mask) => Ok(mask),
                None => err(
                    "roi",
                    format!(
                        "covers no pixel of the {}×{} image",
                        intrinsics.width, intrinsics.height
                    ),
                ),
            },
        }
    }
}

impl Measurer {
    /// Builds the tables for a camera model; checks the configuration.
    pub fn new(intrinsics: &Intrinsics, config: MeasureConfig) -> Result<Self, MeasureConfigError> {
        let roi = config.checked_roi(intrinsics)?;
        let rays = RayTable::new(intrinsics);
        Ok(Self {
            focal_px: intrinsics.fx,
            sor_ray_spacing: sor::min_ray_spacing(&rays, SOR_GRID_RADIUS),
            rays,
            roi,
            lut: DepthLut::new(
                1.0,
                config.disparity.map(|d| (d, intrinsics.fx)),
                config.depth_scale,
                config.depth_offset_mm,
            ),
            lut_unit: 1.0,
            work: stages::Workspace::default(),
            direction: match config.running_direction {
                RunningDirection::Fixed(d) => Some(d),
                RunningDirection::Auto => None,
            },
            outliers: Default::default(),
            config,
        })
    }

    /// The belt's running direction in the image the length is taken along: the configured
    /// one, or the learnt one; `None` while `"auto"` has not learnt it (then the longer side of
    /// each piece is its length, see [`RunningDirection::Auto`]).
    pub fn running_direction(&self) -> Option<[f64; 2]> {
        self.direction
    }

    /// The image direction the belt coordinates' first axis follows: the running direction,
    /// or image +x while it is not known.
    pub fn measuring_direction(&self) -> [f64; 2] {
        self.direction.unwrap_or(PROVISIONAL_DIRECTION)
    }

    /// From now on, the belt runs along image direction `direction` (learnt from the pieces'
    /// motion): belt coordinates follow it and the length is the side nearer it.
    pub fn learn_running_direction(&mut self, direction: [f64; 2]) {
        if direction[0].is_finite()
            && direction[1].is_finite()
            && direction[0].hypot(direction[1]) > 0.0
        {
            self.direction = Some(direction);
        }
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

    /// Measures one frame with the colour frame taken beside it: length and width from the
    /// edges `[measure] edges` names (colour fused with depth by default), the rest as
    /// [`Measurer::measure`]; also what the colour stage did (`None` without colour or with
    /// `edges = "depth"`, and then the same measurement as `measure`).
    pub fn measure_with_colour(
        &mut self,
        frame: &DepthFrame,
        colour: Option<&colour_edges::ColourView<'_>>,
    ) -> (Measurement, Option<colour_edges::ColourOutcome>) {
        self.run_with_colour(frame, None, colour)
    }

    /// Measures one frame and keeps the intermediate clouds.
    pub fn measure_detailed(&mut self, frame: &DepthFrame) -> (Measurement, Detail) {
        let mut detail = Detail::default();
        let m = self.run(frame, Some(&mut detail));
        (m, detail)
    }

    /// What the profiled-piece stage ([`profile`]) needs of `frame` besides its depth: this
    /// measurer's rays and depth correction, `measurement`'s belt plane and the measuring
    /// direction; `None` when the measurement found no belt.
    pub fn profile_input<'a>(
        &'a self,
        frame: &'a DepthFrame,
        measurement: &Measurement,
    ) -> Option<profile::ProfileInput<'a>> {
        Some(profile::ProfileInput {
            frame,
            rays: &self.rays,
            belt_plane: measurement.belt_plane?,
            running: self.measuring_direction(),
            depth_scale: self.config.depth_scale,
            depth_offset_mm: self.config.depth_offset_mm,
        })
    }

    /// The belt as this frame alone shows it (the taught plane ignored): a plane and its inlier
    /// points from the sparse sample, for checking the belt against its reference.
    pub fn belt_sample(&self, frame: &DepthFrame) -> Option<(Plane, Vec<Vector3<f64>>)> {
        if (frame.width(), frame.height()) != (self.rays.width(), self.rays.height())
            || frame.unit_mm() != self.lut_unit
        {
            return None;
        }
        let mut sample = Vec::new();
        self.sparse_sample(frame, &mut sample);
        let plane = self.search_belt(&sample, &mut Default::default())?;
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
}
