//! The scene as the manifest records it under `[extra]`: generator, seed, mode, sensor,
//! conveyor, every piece and crumb with its true size, so a recording carries its own truth.

use serde::Serialize;

use crate::camera::Mode;
use crate::recording::{ColorModel, DepthModel, DeviceInfo, Manifest, RecordingError};

use super::conveyor::{DebrisSpec, Layout, PieceSpec};
use super::{SensorKind, SynthError, SynthOptions};

impl SynthOptions {
    /// The manifest of the recording these options describe.
    pub(super) fn manifest(
        &self,
        layout: &Layout,
        debris: &[DebrisSpec],
    ) -> Result<Manifest, SynthError> {
        let intrinsics = self.intrinsics();
        let mut manifest = Manifest::new(
            DeviceInfo {
                model: "synthetic".to_owned(),
                serial: String::new(),
                created: None,
            },
            DepthModel::from_intrinsics(&intrinsics, self.unit_mm),
        );
        if let (false, Some(colour)) = (self.no_color, self.colour_camera) {
            let camera = super::colour::ColourCamera::new(colour, &intrinsics, self.seed);
            manifest.color = Some(camera.model());
        } else if !self.no_color {
            manifest.color = Some(ColorModel {
                width: intrinsics.width,
                height: intrinsics.height,
                registered_to_depth: true,
                intrinsics: None,
                rotation: None,
                translation_mm: None,
            });
        }
        let extra = SceneRecord {
            generator: "treadgauge synth",
            generator_version: env!("CARGO_PKG_VERSION"),
            seed: self.seed as i64,
            mode: self.mode,
            layout: if self.conveyor { "conveyor" } else { "static" },
            fps: self.fps,
            distance_mm: self.distance_mm,
            tilt_x_deg: self.tilt_x_deg,
            tilt_y_deg: self.tilt_y_deg,
            camera_yaw_deg: self.camera_yaw_deg,
            hfov_deg: self.hfov_deg,
            tilt_change_frame: self.tilt_change_frame,
            tilt_change_deg: if self.tilt_change_frame.is_some() {
                self.tilt_change_deg
            } else {
                0.0
            },
            sensor: self.sensor_record(),
            conveyor: match layout {
                Layout::Conveyor {
                    speed_mm_s,
                    gap_mm,
                    start_mm,
                    ..
                } => Some(ConveyorRecord {
                    speed_mm_s: *speed_mm_s,
                    gap_mm: *gap_mm,
                    start_mm: *start_mm,
                    ripple: self.belt_motion.ripple,
                    ripple_period_s: (self.belt_motion.ripple > 0.0)
                        .then_some(self.belt_motion.ripple_period_s),
                    speed_jitter: self.belt_motion.jitter,
                }),
                Layout::Static { .. } => None,
            },
            pieces: match layout {
                Layout::Static { pieces } => pieces
                    .iter()
                    .map(|(along, p)| PieceRecord::new(p, Some(*along)).tread(self))
                    .collect(),
                Layout::Conveyor { pieces, .. } => pieces
                    .iter()
                    .map(|p| PieceRecord::new(p, None).tread(self))
                    .collect(),
            },
            debris: debris
                .iter()
                .map(|d| DebrisRecord {
                    along_mm: d.along_mm,
                    across_mm: d.across_mm,
                    size_mm: d.size_mm,
                    height_mm: d.height_mm,
                    yaw_deg: d.yaw_deg,
                })
                .collect(),
        };
        manifest.extra = toml::Table::try_from(&extra).map_err(|err| {
            SynthError::Recording(RecordingError::Write {
                path: self.out.join(crate::recording::MANIFEST_FILE),
                message: format!("cannot record the scene parameters: {err}"),
            })
        })?;
        Ok(manifest)
    }
}

impl SynthOptions {
    /// The sensor's facts under `[extra.sensor]`: the rules model's as always (no `kind`, so
    /// recordings made before the speckle sensor read the same), the speckle sensor's with
    /// `kind = "speckle"`; both give `baseline_mm`, `projector_side` and `subpixel_steps`, the
    /// facts `measure` takes its sensor model from.
    fn sensor_record(&self) -> SensorRecords {
        let side = |s: f64| if s > 0.0 { "right" } else { "left" };
        if self.sensor_kind == SensorKind::Speckle && !self.ideal {
            let m = self.speckle();
            return SensorRecords::Speckle(SpeckleRecord {
                kind: "speckle",
                baseline_mm: m.baseline_mm,
                projector_side: side(m.projector_side),
                subpixel_steps: m.subpixel_steps,
                shadow: m.shadow,
                depth_scale: m.depth_scale,
                window: m.window as u32,
                albedo_belt: m.albedo_belt,
                albedo_rubber: m.albedo_rubber,
                reference_mm: m.reference_mm,
                min_score: m.min_score,
                uniqueness: m.uniqueness,
                dot_density: m.dot_density,
                dot_sigma_px: m.dot_sigma_px,
                blur_sigma_px: m.blur_sigma_px,
                read_noise_dn: m.read_noise_dn,
                ambient_dn: m.ambient_dn,
            });
        }
        let sensor = self.sensor();
        SensorRecords::Rules(SensorRecord {
            baseline_mm: sensor.baseline_mm,
            projector_side: side(sensor.projector_side),
            disparity_noise_px: sensor.disparity_noise_px,
            subpixel_steps: sensor.subpixel_steps,
            dropout: sensor.dropout,
            edge_hole: sensor.edge_hole,
            edge_mix: sensor.edge_mix,
            shadow: sensor.shadow,
            depth_scale: sensor.depth_scale,
        })
    }
}

/// The scene parameters as written under `[extra]` of the manifest.
#[derive(Serialize)]
struct SceneRecord {
    generator: &'static str,
    generator_version: &'static str,
    seed: i64,
    mode: Mode,
    layout: &'static str,
    fps: f64,
    distance_mm: f64,
    tilt_x_deg: f64,
    tilt_y_deg: f64,
    camera_yaw_deg: f64,
    hfov_deg: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    tilt_change_frame: Option<u32>,
    tilt_change_deg: f64,
    sensor: SensorRecords,
    #[serde(skip_serializing_if = "Option::is_none")]
    conveyor: Option<ConveyorRecord>,
    pieces: Vec<PieceRecord>,
    debris: Vec<DebrisRecord>,
}

#[derive(Serialize)]
struct SensorRecord {
    baseline_mm: f64,
    projector_side: &'static str,
    disparity_noise_px: f64,
    subpixel_steps: u32,
    dropout: f64,
    edge_hole: f64,
    edge_mix: f64,
    shadow: bool,
    depth_scale: f64,
}

#[derive(Serialize)]
#[serde(untagged)]
enum SensorRecords {
    Rules(SensorRecord),
    Speckle(SpeckleRecord),
}

#[derive(Serialize)]
struct SpeckleRecord {
    kind: &'static str,
    baseline_mm: f64,
    projector_side: &'static str,
    subpixel_steps: u32,
    shadow: bool,
    depth_scale: f64,
    window: u32,
    albedo_belt: f64,
    albedo_rubber: f64,
    reference_mm: f64,
    min_score: f64,
    uniqueness: f64,
    dot_density: f64,
    dot_sigma_px: f64,
    blur_sigma_px: f64,
    read_noise_dn: f64,
    ambient_dn: f64,
}

#[derive(Serialize)]
struct ConveyorRecord {
    speed_mm_s: f64,
    gap_mm: f64,
    start_mm: f64,
    /// The speed's ripple and jitter as shares of it; absent when steady, so that a steady
    /// belt's manifest reads as before they existed.
    #[serde(skip_serializing_if = "is_zero")]
    ripple: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    ripple_period_s: Option<f64>,
    #[serde(skip_serializing_if = "is_zero")]
    speed_jitter: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

#[derive(Serialize)]
struct PieceRecord {
    id: u32,
    length_mm: f64,
    width_mm: f64,
    thickness_mm: f64,
    yaw_deg: f64,
    across_mm: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    along_mm: Option<f64>,
    out_of_tolerance: bool,
    /// A profiled tread's truth (`synth --tread`): base and cap width, area, stations,
    /// skive angles, base length, volume.
    #[serde(skip_serializing_if = "Option::is_none")]
    tread: Option<super::profiled::TreadTruth>,
}

impl PieceRecord {
    /// The record with the tread's truth when `options` render profiled treads: the profile
    /// scaled to this piece's width and thickness, as the renderer scales it.
    fn tread(mut self, options: &SynthOptions) -> Self {
        self.tread = options.tread.as_ref().map(|profile| {
            let across = self.width_mm / profile.base_width_mm();
            let up = self.thickness_mm / profile.max_thickness_mm();
            profile.scaled(across, up).truth(self.length_mm)
        });
        self
    }

    fn new(p: &PieceSpec, along_mm: Option<f64>) -> Self {
        Self {
            id: p.id,
            length_mm: p.length_mm,
            width_mm: p.width_mm,
            thickness_mm: p.thickness_mm,
            yaw_deg: p.yaw_deg,
            across_mm: p.across_mm,
            along_mm,
            out_of_tolerance: p.out_of_tolerance,
            tread: None,
        }
    }
}

#[derive(Serialize)]
struct DebrisRecord {
    along_mm: f64,
    across_mm: f64,
    size_mm: f64,
    height_mm: f64,
    yaw_deg: f64,
}
