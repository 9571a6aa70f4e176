//! The plain options of a synthetic recording (camera, scene, conveyor, sensor, output),
//! their defaults, their checks, and what follows from them: the camera model, the sensor
//! model, the belt pose and the pieces' layout over time.

use std::path::PathBuf;

use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;

use crate::camera::Mode;
use crate::frame::Intrinsics;
use crate::recording::PngCompression;

use super::SynthError;
use super::conveyor::{DebrisSpec, Layout, PieceSpec, PieceVariation, draw_debris, draw_pieces};
use super::scene::BeltPose;
use super::sensor::SensorModel;
use super::speckle::SpeckleModel;

/// Which depth sensor renders the frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SensorKind {
    /// Depth from disparity with artefacts by rule ([`super::sensor`]): today's model.
    Rules,
    /// Depth by block matching a projected dot pattern ([`super::speckle`]): artefacts emerge.
    Speckle,
}

/// Which side of the IR camera the projector sits on; decides where the shadow falls.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProjectorSide {
    /// Projector at +x (image right) of the IR camera: shadows fall left of blocks.
    Right,
    /// Projector at −x (image left): shadows fall right of blocks.
    Left,
}

/// An image direction: which side of the piece an injected edge offset grows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ImageSide {
    /// Towards image +x.
    #[default]
    Right,
    /// Towards image −x.
    Left,
    /// Towards image −y.
    Up,
    /// Towards image +y.
    Down,
}

impl ImageSide {
    /// The direction in the camera frame (x right, y down).
    pub fn direction(self) -> nalgebra::Vector3<f64> {
        match self {
            ImageSide::Right => nalgebra::Vector3::new(1.0, 0.0, 0.0),
            ImageSide::Left => nalgebra::Vector3::new(-1.0, 0.0, 0.0),
            ImageSide::Up => nalgebra::Vector3::new(0.0, -1.0, 0.0),
            ImageSide::Down => nalgebra::Vector3::new(0.0, 1.0, 0.0),
        }
    }
}

/// The default of every [`SynthOptions`] field that has one: the values `treadgauge synth`
/// documents, written once for the library's `Default` and the command line.
pub mod defaults {
    use crate::camera::Mode;
    use crate::recording::PngCompression;

    use super::{ProjectorSide, SensorKind};

    /// Depth mode.
    pub const MODE: Mode = Mode::Vga;
    /// Frame rate, Hz.
    pub const FPS: f64 = 30.0;
    /// Seed of every random choice.
    pub const SEED: u64 = 1;
    /// Camera to belt, mm.
    pub const DISTANCE_MM: f64 = 700.0;
    /// Camera tilt about x, degrees.
    pub const TILT_X_DEG: f64 = 2.0;
    /// Camera tilt about y, degrees.
    pub const TILT_Y_DEG: f64 = 1.0;
    /// Belt direction against the image x axis, degrees.
    pub const CAMERA_YAW_DEG: f64 = 0.0;
    /// Horizontal field of view, degrees.
    pub const HFOV_DEG: f64 = crate::camera::ASTRA_HFOV_DEG;
    /// Piece length, mm.
    pub const LENGTH_MM: f64 = 200.28;
    /// Piece width, mm.
    pub const WIDTH_MM: f64 = 150.17;
    /// Piece thickness, mm.
    pub const THICKNESS_MM: f64 = 25.98;
    /// Piece yaw, degrees.
    pub const YAW_DEG: f64 = 0.0;
    /// Piece position along the belt, mm.
    pub const ALONG_MM: f64 = 0.0;
    /// Piece position across the belt, mm.
    pub const ACROSS_MM: f64 = 0.0;
    /// Pieces in the scene.
    pub const PIECES: u32 = 1;
    /// Crumbs of debris.
    pub const DEBRIS: u32 = 0;
    /// Belt speed, mm/s.
    pub const SPEED_MM_S: f64 = 300.0;
    /// Free belt between pieces, mm.
    pub const GAP_MM: f64 = 300.0;
    /// Cut-to-cut size variation, fraction.
    pub const SIZE_SIGMA: f64 = 0.002;
    /// Largest random turn, degrees.
    pub const YAW_JITTER_DEG: f64 = 3.0;
    /// Largest random offset across, mm.
    pub const ACROSS_JITTER_MM: f64 = 10.0;
    /// Every n-th piece out of tolerance.
    pub const REJECT_EVERY: u32 = 5;
    /// Projector to IR camera, mm.
    pub const BASELINE_MM: f64 = 75.0;
    /// Projector side.
    pub const PROJECTOR: ProjectorSide = ProjectorSide::Right;
    /// Disparity noise, pixels.
    pub const DISPARITY_NOISE_PX: f64 = 0.05;
    /// Disparity steps per pixel.
    pub const SUBPIXEL: u32 = 8;
    /// Millimetres per depth count.
    pub const UNIT_MM: f64 = 1.0;
    /// Share of pixels lost.
    pub const DROPOUT: f64 = 0.02;
    /// Probability of an edge hole.
    pub const EDGE_HOLE: f64 = 0.35;
    /// Probability of a mixed edge depth.
    pub const EDGE_MIX: f64 = 0.6;
    /// Extra tilt of a bumped camera, degrees.
    pub const TILT_CHANGE_DEG: f64 = 0.5;
    /// Scale error of the reported depth.
    pub const DEPTH_SCALE: f64 = 1.0;
    /// Depth sensor.
    pub const SENSOR: SensorKind = SensorKind::Rules;
    /// Speckle: matching window side, pixels.
    pub const WINDOW: u32 = 9;
    /// Speckle: belt albedo.
    pub const ALBEDO_BELT: f64 = 0.5;
    /// Speckle: rubber albedo.
    pub const ALBEDO_RUBBER: f64 = 0.2;
    /// Speckle: reference plane distance, mm.
    pub const REFERENCE_MM: f64 = 1000.0;
    /// Speckle: lowest ZNCC score of a match.
    pub const MIN_SCORE: f64 = 0.7;
    /// Speckle: runner-up share of the best score above which a match is refused.
    pub const UNIQUENESS: f64 = 0.9;
    /// PNG compression.
    pub const COMPRESSION: PngCompression = PngCompression::Balanced;
}

/// Everything that describes a synthetic recording: camera, scene, conveyor, sensor and
/// output. `Default` gives the values `treadgauge synth --help` documents (see [`defaults`]);
/// the option names in [`SynthError::InvalidOption`] are the command line's.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthOptions {
    /// Directory to write the recording into (created if missing).
    pub out: PathBuf,
    /// Depth mode.
    pub mode: Mode,
    /// Frames to write; `None`: 10 for a static scene, for the conveyor until the last piece
    /// has left the view.
    pub frames: Option<u32>,
    /// Frame rate; sets the timestamps (and the belt travel between frames).
    pub fps: f64,
    /// Seed of every random choice (scene layout, sensor noise); one seed, one recording.
    pub seed: u64,

    /// Perpendicular distance from the camera to the belt, mm.
    pub distance_mm: f64,
    /// Camera tilt about its x axis (image rows), degrees.
    pub tilt_x_deg: f64,
    /// Camera tilt about its y axis (image columns), degrees.
    pub tilt_y_deg: f64,
    /// Turn of the belt's running direction from the image x axis, degrees.
    pub camera_yaw_deg: f64,
    /// Horizontal field of view of the depth camera, degrees; sets the focal length.
    pub hfov_deg: f64,

    /// Piece length (along the belt at zero yaw), mm.
    pub length_mm: f64,
    /// Piece width, mm.
    pub width_mm: f64,
    /// Piece thickness, mm.
    pub thickness_mm: f64,
    /// Piece turn from the belt's running direction, degrees.
    pub yaw_deg: f64,
    /// Static scene: the first piece's centre along the belt from the view centre, mm.
    pub along_mm: f64,
    /// The (first) piece's centre across the belt from the view centre, mm.
    pub across_mm: f64,
    /// Number of pieces: extra ones at random free spots in a static scene, the length of the
    /// sequence on the conveyor.
    pub pieces: u32,
    /// Crumbs of debris scattered on the belt (3–9 mm, 1–4 mm high).
    pub debris: u32,

    /// Conveyor mode: the belt moves and carries the pieces through the view one after another.
    pub conveyor: bool,
    /// Conveyor: belt speed, mm/s.
    pub speed_mm_s: f64,
    /// Conveyor: free belt between consecutive pieces, mm.
    pub gap_mm: f64,
    /// Conveyor: cut-to-cut size variation, standard deviation as a fraction of each dimension.
    pub size_sigma: f64,
    /// Conveyor: largest random turn of a piece, degrees (uniform ±).
    pub yaw_jitter_deg: f64,
    /// Conveyor: largest random offset of a piece across the belt, mm (uniform ±).
    pub across_jitter_mm: f64,
    /// Conveyor: every n-th piece is made out of tolerance; 0 for none.
    pub reject_every: u32,
    /// Conveyor: how the belt's speed ripples and jitters, and whether its travel is written.
    pub belt_motion: super::conveyor::BeltMotion,

    /// IR projector to IR camera distance, mm.
    pub baseline_mm: f64,
    /// Side of the IR camera the projector is on (decides the shadow's side).
    pub projector: ProjectorSide,
    /// Standard deviation of the disparity noise, pixels.
    pub disparity_noise_px: f64,
    /// Disparity quantisation steps per pixel (8 = 1/8 pixel); 0 turns quantisation off.
    pub subpixel: u32,
    /// Millimetres per depth count: 1 (whole mm) or 0.1 (100 µm mode).
    pub unit_mm: f64,
    /// Share of pixels lost at random.
    pub dropout: f64,
    /// Probability that a pixel on a depth edge becomes a hole.
    pub edge_hole: f64,
    /// Probability that a surviving edge pixel reports a mixed (flying) depth.
    pub edge_mix: f64,
    /// No projector shadow.
    pub no_shadow: bool,
    /// A perfect sensor: no noise, no quantisation, no artefacts (only the unit's rounding).
    pub ideal: bool,
    /// From this frame on the camera is tilted by a further `tilt_change_deg` about its x axis.
    pub tilt_change_frame: Option<u32>,
    /// The extra tilt from `tilt_change_frame` on, degrees.
    pub tilt_change_deg: f64,
    /// Lens distortion of the depth camera, `k1,k2,p1,p2,k3` (OpenCV's model).
    pub distortion: Option<[f64; 5]>,
    /// Scale error of the reported depth (1.01: every depth 1 % long).
    pub depth_scale: f64,
    /// The depth sensor: artefacts by rule or by block matching a dot pattern.
    pub sensor_kind: SensorKind,
    /// Speckle: matching window side, pixels (odd).
    pub window: u32,
    /// Speckle: share of the projector's light the belt returns.
    pub albedo_belt: f64,
    /// Speckle: share of the projector's light the rubber returns.
    pub albedo_rubber: f64,
    /// Speckle: distance of the reference plane the pattern was recorded on, mm.
    pub reference_mm: f64,
    /// Speckle: lowest ZNCC score a match may have.
    pub min_score: f64,
    /// Speckle: a match is refused when the best other shift scores above this share of it.
    pub uniqueness: f64,
    /// A known systematic edge error to inject: every piece is rendered this many pixels (at
    /// its top face's distance) larger on the side facing `extra_edge_side`, while the truth
    /// keeps its true size. 0: none. For testing mastering.
    pub extra_edge_px: f64,
    /// The image side whose piece edge `extra_edge_px` grows.
    pub extra_edge_side: ImageSide,
    /// A profiled tread instead of a rectangular block: every piece is this cross-section
    /// (scaled to the piece's width and thickness) with its skived ends; `None`: a slab.
    pub tread: Option<super::profiled::TreadProfile>,

    /// Do not write colour images.
    pub no_color: bool,
    /// The colour camera as a real one (`synth --color`): its own model, pose, light and
    /// noise; `None` keeps the plain registered shading of the depth renderer.
    pub colour_camera: Option<super::colour::ColourOptions>,
    /// Also write each frame's noise-free depth under `true_depth/`.
    pub true_depth: bool,
    /// PNG compression of the recording's images.
    pub compression: PngCompression,
    /// Replace an existing recording in `out`.
    pub force: bool,
}

impl Default for SynthOptions {
    fn default() -> Self {
        Self {
            out: PathBuf::new(),
            mode: defaults::MODE,
            frames: None,
            fps: defaults::FPS,
            seed: defaults::SEED,
            distance_mm: defaults::DISTANCE_MM,
            tilt_x_deg: defaults::TILT_X_DEG,
            tilt_y_deg: defaults::TILT_Y_DEG,
            camera_yaw_deg: defaults::CAMERA_YAW_DEG,
            hfov_deg: defaults::HFOV_DEG,
            length_mm: defaults::LENGTH_MM,
            width_mm: defaults::WIDTH_MM,
            thickness_mm: defaults::THICKNESS_MM,
            yaw_deg: defaults::YAW_DEG,
            along_mm: defaults::ALONG_MM,
            across_mm: defaults::ACROSS_MM,
            pieces: defaults::PIECES,
            debris: defaults::DEBRIS,
            conveyor: false,
            speed_mm_s: defaults::SPEED_MM_S,
            gap_mm: defaults::GAP_MM,
            size_sigma: defaults::SIZE_SIGMA,
            yaw_jitter_deg: defaults::YAW_JITTER_DEG,
            across_jitter_mm: defaults::ACROSS_JITTER_MM,
            reject_every: defaults::REJECT_EVERY,
            belt_motion: super::conveyor::BeltMotion {
                ripple_period_s: super::conveyor::RIPPLE_PERIOD_S,
                ..Default::default()
            },
            baseline_mm: defaults::BASELINE_MM,
            projector: defaults::PROJECTOR,
            disparity_noise_px: defaults::DISPARITY_NOISE_PX,
            subpixel: defaults::SUBPIXEL,
            unit_mm: defaults::UNIT_MM,
            dropout: defaults::DROPOUT,
            edge_hole: defaults::EDGE_HOLE,
            edge_mix: defaults::EDGE_MIX,
            no_shadow: false,
            ideal: false,
            tilt_change_frame: None,
            tilt_change_deg: defaults::TILT_CHANGE_DEG,
            distortion: None,
            depth_scale: defaults::DEPTH_SCALE,
            sensor_kind: defaults::SENSOR,
            window: defaults::WINDOW,
            albedo_belt: defaults::ALBEDO_BELT,
            albedo_rubber: defaults::ALBEDO_RUBBER,
            reference_mm: defaults::REFERENCE_MM,
            min_score: defaults::MIN_SCORE,
            uniqueness: defaults::UNIQUENESS,
            extra_edge_px: 0.0,
            tread: None,
            extra_edge_side: ImageSide::default(),
            no_color: false,
            colour_camera: None,
            true_depth: false,
            compression: defaults::COMPRESSION,
            force: false,
        }
    }
}

impl SynthOptions {
    /// These options with every piece the tread `profile`: width and thickness its base
    /// width and largest thickness (so that the truth columns are the base's).
    pub fn with_tread(self, profile: super::profiled::TreadProfile) -> Self {
        Self {
            width_mm: profile.base_width_mm(),
            thickness_mm: profile.max_thickness_mm(),
            tread: Some(profile),
            ..self
        }
    }

    /// The depth camera's model: the mode's pinhole with [`SynthOptions::distortion`].
    pub fn intrinsics(&self) -> Intrinsics {
        Intrinsics {
            distortion: self.distortion,
            ..self.mode.intrinsics(self.hfov_deg)
        }
    }

    /// The sensor model these options describe.
    pub fn sensor(&self) -> SensorModel {
        if self.ideal {
            return SensorModel {
                baseline_mm: self.baseline_mm,
                depth_scale: self.depth_scale,
                ..SensorModel::ideal(self.unit_mm)
            };
        }
        SensorModel {
            baseline_mm: self.baseline_mm,
            projector_side: match self.projector {
                ProjectorSide::Right => 1.0,
                ProjectorSide::Left => -1.0,
            },
            disparity_noise_px: self.disparity_noise_px,
            subpixel_steps: self.subpixel,
            unit_mm: self.unit_mm,
            dropout: self.dropout,
            edge_hole: self.edge_hole,
            edge_mix: self.edge_mix,
            shadow: !self.no_shadow,
            depth_scale: self.depth_scale,
            ..SensorModel::default()
        }
    }

    /// The speckle sensor these options describe (used when `sensor_kind` is speckle).
    pub fn speckle(&self) -> SpeckleModel {
        SpeckleModel {
            baseline_mm: self.baseline_mm,
            projector_side: match self.projector {
                ProjectorSide::Right => 1.0,
                ProjectorSide::Left => -1.0,
            },
            shadow: !self.no_shadow,
            albedo_belt: self.albedo_belt,
            albedo_rubber: self.albedo_rubber,
            reference_mm: self.reference_mm,
            window: self.window as usize,
            min_score: self.min_score,
            uniqueness: self.uniqueness,
            subpixel_steps: self.subpixel,
            unit_mm: self.unit_mm,
            depth_scale: self.depth_scale,
            ..SpeckleModel::default()
        }
    }

    /// The belt as these options place it.
    pub fn belt(&self) -> BeltPose {
        BeltPose::new(
            self.distance_mm,
            self.tilt_x_deg,
            self.tilt_y_deg,
            self.camera_yaw_deg,
        )
    }

    pub(super) fn validate(&self) -> Result<(), SynthError> {
        let invalid = |option: &'static str, reason: &str| {
            Err(SynthError::InvalidOption {
                option,
                reason: reason.to_owned(),
            })
        };
        let positive = [
            ("fps", self.fps),
            ("distance-mm", self.distance_mm),
            ("length-mm", self.length_mm),
            ("width-mm", self.width_mm),
            ("thickness-mm", self.thickness_mm),
            ("baseline-mm", self.baseline_mm),
            ("speed-mm-s", self.speed_mm_s),
        ];
        for (option, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return invalid(option, &format!("must be a positive number, got {value}"));
            }
        }
        let motion = &self.belt_motion;
        for (option, value) in [("ripple", motion.ripple), ("speed-jitter", motion.jitter)] {
            if !(0.0..=0.3).contains(&value) {
                return invalid(
                    option,
                    &format!("is a share of the speed, 0–0.3, got {value}"),
                );
            }
        }
        if !(motion.ripple_period_s.is_finite() && motion.ripple_period_s > 0.0) {
            return invalid("ripple-period-s", "must be a positive number of seconds");
        }
        if !(self.hfov_deg > 1.0 && self.hfov_deg < 170.0) {
            return invalid("hfov-deg", "must lie between 1 and 170 degrees");
        }
        for (option, value) in [
            ("tilt-x-deg", self.tilt_x_deg),
            ("tilt-y-deg", self.tilt_y_deg),
        ] {
            if value.is_nan() || value.abs() > 30.0 {
                return invalid(
                    option,
                    "must lie within ±30 degrees (the camera looks down at the belt)",
                );
            }
        }
        if self.thickness_mm >= self.distance_mm {
            return invalid("thickness-mm", "must be less than --distance-mm");
        }
        for (option, value) in [
            ("dropout", self.dropout),
            ("edge-hole", self.edge_hole),
            ("edge-mix", self.edge_mix),
        ] {
            if !(0.0..=1.0).contains(&value) {
                return invalid(option, &format!("is a probability, 0–1, got {value}"));
            }
        }
        if !(self.disparity_noise_px >= 0.0 && self.disparity_noise_px.is_finite()) {
            return invalid("disparity-noise-px", "must be ≥ 0");
        }
        if !(0.0..0.2).contains(&self.size_sigma) {
            return invalid("size-sigma", "must be a fraction in [0, 0.2)");
        }
        if !(self.gap_mm >= 0.0 && self.gap_mm.is_finite()) {
            return invalid("gap-mm", "must be ≥ 0");
        }
        if !(0.8..=1.2).contains(&self.depth_scale) {
            return invalid("depth-scale", "must lie within 0.8–1.2");
        }
        if self.unit_mm != 1.0 && self.unit_mm != 0.1 {
            return invalid(
                "unit-mm",
                "must be 1 (whole millimetres) or 0.1 (100 µm mode)",
            );
        }
        if !(self.extra_edge_px.is_finite() && self.extra_edge_px.abs() <= 10.0) {
            return invalid("extra-edge-px", "must lie within ±10 pixels");
        }
        self.validate_speckle()?;
        if let Some(tread) = &self.tread {
            tread.validate().map_err(|e| SynthError::InvalidOption {
                option: "tread",
                reason: e.to_string(),
            })?;
            if self.extra_edge_px != 0.0 {
                return invalid("extra-edge-px", "cannot be combined with --tread");
            }
        }
        if self.conveyor && self.pieces == 0 {
            return invalid("pieces", "a conveyor sequence needs at least one piece");
        }
        if self.frames == Some(0) {
            return invalid("frames", "must be at least 1");
        }
        Ok(())
    }

    fn validate_speckle(&self) -> Result<(), SynthError> {
        let invalid = |option: &'static str, reason: String| {
            Err(SynthError::InvalidOption { option, reason })
        };
        if self.sensor_kind == SensorKind::Rules {
            return Ok(());
        }
        if self.ideal {
            return invalid(
                "ideal",
                "is a sensor of its own; it cannot be combined with --sensor speckle".to_owned(),
            );
        }
        if !(3..=31).contains(&self.window) || self.window.is_multiple_of(2) {
            return invalid(
                "window",
                format!("must be odd, 3–31 pixels, got {}", self.window),
            );
        }
        for (option, value) in [
            ("albedo-belt", self.albedo_belt),
            ("albedo-rubber", self.albedo_rubber),
        ] {
            if !(value > 0.0 && value <= 1.0) {
                return invalid(
                    option,
                    format!("is a share of light, in (0, 1], got {value}"),
                );
            }
        }
        if !(self.reference_mm.is_finite() && self.reference_mm > 0.0) {
            return invalid(
                "reference-mm",
                format!("must be a positive distance, got {}", self.reference_mm),
            );
        }
        if !(self.min_score > 0.0 && self.min_score < 1.0) {
            return invalid(
                "min-score",
                format!("is a ZNCC score in (0, 1), got {}", self.min_score),
            );
        }
        if !(self.uniqueness > 0.0 && self.uniqueness <= 1.0) {
            return invalid(
                "uniqueness",
                format!("is a share in (0, 1], got {}", self.uniqueness),
            );
        }
        Ok(())
    }

    /// How far the view reaches along the belt's running direction from the point below the
    /// camera, mm, plus a margin so that pieces start and end wholly outside it.
    pub(super) fn view_half_length_mm(&self) -> f64 {
        let intrinsics = self.intrinsics();
        let belt = self.belt();
        let (w, h) = (f64::from(intrinsics.width), f64::from(intrinsics.height));
        let reach = [
            (-0.5, -0.5),
            (w - 0.5, -0.5),
            (-0.5, h - 0.5),
            (w - 0.5, h - 0.5),
        ]
        .into_iter()
        .map(|(u, v)| {
            let [x, y] = crate::measure::deproject::undistort(&intrinsics, u, v);
            let ray = nalgebra::Vector3::new(x, y, 1.0);
            let t = belt.origin.dot(&belt.normal) / belt.normal.dot(&ray);
            (ray * t - belt.origin).dot(&belt.running).abs()
        })
        .fold(0.0, f64::max);
        reach + 30.0
    }

    /// The layout (static or conveyor) and debris these options describe.
    pub fn layout(&self) -> Result<(Layout, Vec<DebrisSpec>), SynthError> {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let view_half = self.view_half_length_mm();
        if self.conveyor {
            let variation = PieceVariation {
                length_mm: self.length_mm,
                width_mm: self.width_mm,
                thickness_mm: self.thickness_mm,
                size_sigma: self.size_sigma,
                yaw_jitter_deg: self.yaw_jitter_deg,
                across_jitter_mm: self.across_jitter_mm,
                reject_every: self.reject_every,
            };
            let pieces = draw_pieces(
                self.pieces,
                &variation,
                self.yaw_deg,
                self.across_mm,
                &mut rng,
            );
            let train: f64 = pieces.iter().map(|p| p.length_mm + self.gap_mm).sum();
            // Debris rides along the whole train, so it crosses the view with the pieces.
            let debris = draw_debris(
                self.debris,
                -train / 2.0,
                train + 2.0 * view_half,
                self.width_mm * 2.0,
                &mut rng,
            );
            Ok((
                Layout::Conveyor {
                    speed_mm_s: self.speed_mm_s,
                    gap_mm: self.gap_mm,
                    start_mm: -view_half,
                    pieces,
                    speed_wave: self.belt_motion.waves(self.seed),
                },
                debris,
            ))
        } else {
            let mut pieces = Vec::new();
            if self.pieces > 0 {
                pieces.push((
                    self.along_mm,
                    PieceSpec {
                        id: 0,
                        length_mm: self.length_mm,
                        width_mm: self.width_mm,
                        thickness_mm: self.thickness_mm,
                        yaw_deg: self.yaw_deg,
                        across_mm: self.across_mm,
                        out_of_tolerance: false,
                    },
                ));
            }
            let (w, h) = self.mode.size();
            let half_along = self.distance_mm * (self.hfov_deg.to_radians() / 2.0).tan();
            let half_across = half_along * f64::from(h) / f64::from(w);
            for id in 1..self.pieces {
                let radius = self.length_mm.hypot(self.width_mm) / 2.0;
                let mut placed = None;
                for _ in 0..2000 {
                    let along = rand::RngExt::random_range(&mut rng, -half_along..=half_along);
                    let across = rand::RngExt::random_range(&mut rng, -half_across..=half_across);
                    let clear = pieces.iter().all(|(a, p): &(f64, PieceSpec)| {
                        (a - along).hypot(p.across_mm - across)
                            > radius + p.length_mm.hypot(p.width_mm) / 2.0 + 10.0
                    });
                    if clear {
                        placed = Some((along, across));
                        break;
                    }
                }
                let Some((along, across)) = placed else {
                    return Err(SynthError::InvalidOption {
                        option: "pieces",
                        reason: format!(
                            "no free spot for piece {} of {} (pieces overlap); use fewer or smaller pieces",
                            id + 1,
                            self.pieces
                        ),
                    });
                };
                let yaw = rand::RngExt::random_range(&mut rng, -90.0..90.0);
                pieces.push((
                    along,
                    PieceSpec {
                        id,
                        length_mm: self.length_mm,
                        width_mm: self.width_mm,
                        thickness_mm: self.thickness_mm,
                        yaw_deg: yaw,
                        across_mm: across,
                        out_of_tolerance: false,
                    },
                ));
            }
            let debris = draw_debris(
                self.debris,
                0.0,
                2.0 * half_along,
                2.0 * half_across,
                &mut rng,
            );
            Ok((Layout::Static { pieces }, debris))
        }
    }

    pub(super) fn frame_count(&self, layout: &Layout) -> u32 {
        if let Some(frames) = self.frames {
            return frames;
        }
        match layout.duration_s(self.view_half_length_mm()) {
            Some(duration) => ((duration * self.fps).ceil() as u32).max(1),
            None => 10,
        }
    }
}
