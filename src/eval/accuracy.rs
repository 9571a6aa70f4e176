//! The accuracy harness every accuracy figure is reported with: seeded scenes of one piece
//! rendered in memory by each synthetic sensor (`--ideal`, `--sensor rules`, `--sensor speckle`)
//! at each resolution, measured with the one release configuration ([`release_config`]: the
//! documented sensor facts of an Astra Pro, the same for every sensor), and summarised as bias,
//! spread and worst error of length, width and thickness, refused frames, and the offset of
//! each side of the fitted rectangle from the true one.
//!
//! Sides are named by what the sensor does to them, from the projector's position and the side's
//! outward normal `n` (camera frame) — the projector sits `baseline` along the camera's ±x:
//! - of the two pairs of opposite sides, in the pair whose normals lie nearer the baseline axis
//!   (the larger |n·x|), the **shadow
//!   side** faces away from the projector (its wall is unlit and the projector's shadow falls on
//!   the belt beyond it) and the **lit side** faces the projector;
//! - of the other two, the **seen wall** is the one whose wall faces the camera more squarely
//!   (the larger cosine between its outward normal and the direction to the camera; the camera
//!   sees it when the piece lies off-centre), the **unseen wall** the other.
//!
//! An edge offset is the distance, along the true side's outward normal on the measured belt
//! plane, from the true top edge's midpoint to the measured rectangle's side: positive when the
//! measurement puts the side outside the true one. In pixels it is scaled by fx / z of that
//! midpoint.

use nalgebra::{Vector2, Vector3};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use serde::Serialize;

use crate::camera::Mode;
use crate::measurand::{Measurand, PerMeasurand};
use crate::measure::colour_edges::{ColourCamera, ColourView, EdgeSource};
use crate::measure::deproject::{DisparityModel, ProjectorSide};
use crate::measure::edges::BeltFrame;
use crate::measure::master::{self, MasterFit, MasterPose};
use crate::measure::plane::Plane;
use crate::measure::{MeasureConfig, Measurement, Measurer};
use crate::synth::colour::ColourOptions;
use crate::synth::scene::{Block, BlockKind};
use crate::synth::{FrameRenderer, SensorKind, SynthError, SynthOptions};

/// A piece's true size: one value per measurand, mm.
pub type Size = PerMeasurand<f64>;

/// The piece every scene holds unless another is named: the paper's slab, length × width ×
/// thickness, mm.
pub const PIECE_MM: Size = PerMeasurand::from_array([200.0, 150.0, 26.0]);
/// The paper's aliquot, mm: narrow, so each short side has only 20–25 scanlines at 640×480.
pub const ALIQUOT_MM: Size = PerMeasurand::from_array([150.17, 37.00, 25.98]);
/// A thin piece, mm: the slab's footprint at 10 mm, so that the half-height crossing (5 mm)
/// lies near the segmentation's 6 mm threshold and a wall is a few disparity steps high.
pub const THIN_MM: Size = PerMeasurand::from_array([200.0, 150.0, 10.0]);
/// The pieces the tables are made for, by name.
pub const PIECES: [(&str, Size); 3] = [
    ("slab", PIECE_MM),
    ("aliquot", ALIQUOT_MM),
    ("thin", THIN_MM),
];
/// Camera to belt, mm.
pub const DISTANCE_MM: f64 = 700.0;
/// The Astra Pro's documented facts: projector to IR camera, mm.
pub const BASELINE_MM: f64 = 75.0;
/// Disparity steps per pixel (1/8-pixel sub-pixel matching).
pub const DISPARITY_STEPS: u32 = 8;

/// The three synthetic sensors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Sensor {
    /// Exact depth (`synth --ideal`).
    Ideal,
    /// Depth by rule (`synth --sensor rules`).
    Rules,
    /// Depth by block matching a dot pattern (`synth --sensor speckle`).
    Speckle,
}

impl Sensor {
    /// All three, in report order.
    pub const ALL: [Sensor; 3] = [Sensor::Ideal, Sensor::Rules, Sensor::Speckle];

    /// The name `synth` gives it.
    pub fn name(self) -> &'static str {
        match self {
            Sensor::Ideal => "ideal",
            Sensor::Rules => "rules",
            Sensor::Speckle => "speckle",
        }
    }

    /// The sensors a `--sensor` option selects: the one named, or all when none is.
    pub fn selected(name: Option<&str>) -> Result<Vec<Sensor>, String> {
        match name {
            None => Ok(Sensor::ALL.to_vec()),
            Some(name) => Sensor::ALL
                .into_iter()
                .find(|s| s.name() == name)
                .map(|s| vec![s])
                .ok_or_else(|| format!("--sensor: expected ideal, rules or speckle, got {name:?}")),
        }
    }
}

/// The four kinds of side, see the module doc.
pub const SIDE_NAMES: [&str; 4] = ["shadow side", "lit side", "seen wall", "unseen wall"];

/// One scene's pose of the piece.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ScenePose {
    /// The synth seed (noise and speckle pattern).
    pub seed: u64,
    /// Turn from the running direction, degrees (−30…30).
    pub yaw_deg: f64,
    /// Centre along the belt (image x), mm.
    pub along_mm: f64,
    /// Centre across the belt (image −y), mm.
    pub across_mm: f64,
    /// Camera tilts about x and y, degrees (≤ 5).
    pub tilt_deg: [f64; 2],
}

/// `count` poses drawn from `seed`: yaw −30…30°, the piece anywhere it stays whole in a
/// 640×480 view at 700 mm, tilts up to 5°. The same poses for every sensor and resolution.
pub fn draw_poses(count: usize, seed: u64) -> Vec<ScenePose> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..count)
        .map(|k| ScenePose {
            seed: seed.wrapping_add(k as u64),
            yaw_deg: rng.random_range(-30.0..=30.0),
            along_mm: rng.random_range(-140.0..=140.0),
            across_mm: rng.random_range(-90.0..=90.0),
            tilt_deg: [rng.random_range(-5.0..=5.0), rng.random_range(-5.0..=5.0)],
        })
        .collect()
}

/// The one release configuration: the defaults with the sensor facts (75 mm baseline,
/// projector right, 8 disparity steps). No per-sensor switch.
pub fn release_config() -> MeasureConfig {
    MeasureConfig {
        disparity: Some(DisparityModel {
            baseline_mm: BASELINE_MM,
            subpixel_steps: DISPARITY_STEPS,
            projector: ProjectorSide::Right,
        }),
        ..MeasureConfig::default()
    }
}

/// The synth options of one scene.
pub fn scene_options(sensor: Sensor, mode: Mode, pose: &ScenePose) -> SynthOptions {
    SynthOptions {
        mode,
        seed: pose.seed,
        distance_mm: DISTANCE_MM,
        length_mm: PIECE_MM[Measurand::Length],
        width_mm: PIECE_MM[Measurand::Width],
        thickness_mm: PIECE_MM[Measurand::Thickness],
        yaw_deg: pose.yaw_deg,
        along_mm: pose.along_mm,
        across_mm: pose.across_mm,
        tilt_x_deg: pose.tilt_deg[0],
        tilt_y_deg: pose.tilt_deg[1],
        baseline_mm: BASELINE_MM,
        subpixel: DISPARITY_STEPS,
        ideal: sensor == Sensor::Ideal,
        sensor_kind: if sensor == Sensor::Speckle {
            SensorKind::Speckle
        } else {
            SensorKind::Rules
        },
        ..SynthOptions::default()
    }
}

/// What one scene gave.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneResult {
    /// The piece's true size, mm.
    pub piece_mm: Size,
    /// The pose.
    pub pose: ScenePose,
    /// Measured − true per measurand, mm; `None` when the frame was refused.
    pub errors_mm: Option<PerMeasurand<f64>>,
    /// Per side kind ([`SIDE_NAMES`]): edge offset, [mm, px]; `None` when refused.
    pub sides: Option<[[f64; 2]; 4]>,
    /// The measurement's flags (bits), for refused frames.
    pub flags: u16,
}

/// A scene rendered: its first frame's depth, the scene's blocks and the camera model.
struct Rendered {
    depth: crate::frame::DepthFrame,
    scene: crate::synth::scene::Scene,
    intrinsics: crate::frame::Intrinsics,
}

/// Renders one scene of a piece of size `piece_mm` at `pose`.
fn render_scene(
    sensor: Sensor,
    mode: Mode,
    pose: &ScenePose,
    piece_mm: Size,
) -> Result<Rendered, SynthError> {
    // synth draws boxes: a measurand it cannot render is a compile error here.
    let options = SynthOptions {
        length_mm: piece_mm[Measurand::Length],
        width_mm: piece_mm[Measurand::Width],
        thickness_mm: piece_mm[Measurand::Thickness],
        ..scene_options(sensor, mode, pose)
    };
    let (layout, debris) = options.layout()?;
    let renderer = FrameRenderer::new(&options);
    let (_, _, depth) = renderer.render(&layout, &debris, 0)?;
    Ok(Rendered {
        depth,
        scene: renderer.scene(&layout, &debris, 0),
        intrinsics: options.intrinsics(),
    })
}

fn measurer_for(
    intrinsics: &crate::frame::Intrinsics,
    config: &MeasureConfig,
) -> Result<Measurer, SynthError> {
    Measurer::new(intrinsics, config.clone()).map_err(|e| SynthError::InvalidOption {
        option: "measure",
        reason: e.to_string(),
    })
}

/// Renders and measures one scene of [`PIECE_MM`].
pub fn evaluate_scene(
    sensor: Sensor,
    mode: Mode,
    pose: &ScenePose,
    config: &MeasureConfig,
) -> Result<SceneResult, SynthError> {
    evaluate_piece_scene(sensor, mode, PIECE_MM, pose, config)
}

/// Renders and measures one scene of a piece of size `piece_mm`.
pub fn evaluate_piece_scene(
    sensor: Sensor,
    mode: Mode,
    piece_mm: Size,
    pose: &ScenePose,
    config: &MeasureConfig,
) -> Result<SceneResult, SynthError> {
    let rendered = render_scene(sensor, mode, pose, piece_mm)?;
    let m = measurer_for(&rendered.intrinsics, config)?.measure(&rendered.depth);
    Ok(scene_result(pose, piece_mm, &m, &rendered))
}

/// What a measurement of a rendered scene of a piece of size `piece_mm` gave.
fn scene_result(
    pose: &ScenePose,
    piece_mm: Size,
    m: &Measurement,
    rendered: &Rendered,
) -> SceneResult {
    let piece = rendered
        .scene
        .blocks
        .iter()
        .find(|b| b.kind == BlockKind::Piece);
    let errors_mm = m
        .values_mm()
        .all()
        .filter(|_| m.valid)
        .map(|v| PerMeasurand::from_fn(|q| v[q] - piece_mm[q]));
    let sides = errors_mm
        .and(piece)
        .and_then(|p| side_offsets(m, p, rendered.intrinsics.fx));
    SceneResult {
        piece_mm,
        pose: *pose,
        errors_mm,
        sides: if errors_mm.is_some() { sides } else { None },
        flags: m.flags.bits(),
    }
}

/// Per side kind, the measured rectangle's offset from the piece's true top edge, [mm, px].
fn side_offsets(m: &Measurement, piece: &Block, fx: f64) -> Option<[[f64; 2]; 4]> {
    let plane = Plane::from_coefficients(m.belt_plane?)?;
    let frame = BeltFrame::new(plane, &Vector3::new(1.0, 0.0, 0.0))?;
    let (center, yaw) = (m.center_mm?, m.yaw_deg?.to_radians());
    let extent = [m.length_mm?, m.width_mm?];
    let axis = Vector2::new(yaw.cos(), yaw.sin());
    let normal = Vector2::new(-yaw.sin(), yaw.cos());
    let center = Vector2::new(center[0], center[1]);
    let measured: [(Vector2<f64>, f64); 4] = std::array::from_fn(|k| {
        let n = [axis, normal, -axis, -normal][k];
        (n, n.dot(&center) + extent[k % 2] / 2.0)
    });
    let top = piece.base_center + piece.axis_up * piece.thickness;
    let outward = [
        piece.axis_length,
        piece.axis_width,
        -piece.axis_length,
        -piece.axis_width,
    ];
    let half = [piece.length / 2.0, piece.width / 2.0];
    let mids: [Vector3<f64>; 4] = std::array::from_fn(|k| top + outward[k] * half[k % 2]);
    let kinds = side_kinds(&outward, &mids);
    let mut by_kind = [[f64::NAN; 2]; 4];
    for (k, n3) in outward.iter().enumerate() {
        let mid3 = mids[k];
        let mid = frame.to_2d(&mid3);
        // The measured side facing the same way.
        let n2 = (frame.to_2d(&(mid3 + n3)) - mid).normalize();
        let (nm, om) = measured
            .iter()
            .max_by(|a, b| a.0.dot(&n2).total_cmp(&b.0.dot(&n2)))?;
        let offset_mm = om - nm.dot(&mid);
        by_kind[kinds[k]] = [offset_mm, offset_mm * fx / mid3.z];
    }
    by_kind.iter().all(|s| s[0].is_finite()).then_some(by_kind)
}

/// The kind ([`SIDE_NAMES`]) of each side (front, left, back, right) with outward normals
/// `normals` and top-edge midpoints `mids`, for a projector at +x.
fn side_kinds(normals: &[Vector3<f64>; 4], mids: &[Vector3<f64>; 4]) -> [usize; 4] {
    // Sides 0 and 2 are one pair, 1 and 3 the other; the pair whose normals lie nearer the
    // baseline axis (x) holds the shadow and lit sides.
    let x_pair = if normals[0].x.abs() >= normals[1].x.abs() {
        0
    } else {
        1
    };
    let y_pair = 1 - x_pair;
    let mut kinds = [0; 4];
    let (a, b) = (x_pair, x_pair + 2);
    // Projector at +x: the side facing −x is the shadowed one.
    let (shadow, lit) = if normals[a].x < 0.0 { (a, b) } else { (b, a) };
    kinds[shadow] = 0;
    kinds[lit] = 1;
    // How squarely the wall faces the camera (at the origin): the seen wall faces it more.
    let facing = |k: usize| normals[k].dot(&(-mids[k])) / mids[k].norm();
    let (a, b) = (y_pair, y_pair + 2);
    let (seen, unseen) = if facing(a) >= facing(b) {
        (a, b)
    } else {
        (b, a)
    };
    kinds[seen] = 2;
    kinds[unseen] = 3;
    kinds
}

/// Mean, standard deviation and largest magnitude of a set of values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Stats {
    /// Mean (the bias, for errors).
    pub mean: f64,
    /// Sample standard deviation (0 for fewer than two values).
    pub sd: f64,
    /// Largest |value|.
    pub max_abs: f64,
    /// How many values.
    pub n: usize,
}

impl Stats {
    /// The statistics of `values` (NaN mean when empty).
    pub fn of(values: &[f64]) -> Self {
        let n = values.len();
        let mean = values.iter().sum::<f64>() / n as f64;
        let sd = if n > 1 {
            (values.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else {
            0.0
        };
        Self {
            mean,
            sd,
            max_abs: values.iter().fold(0.0, |a, x| a.max(x.abs())),
            n,
        }
    }
}

/// One sensor at one resolution over all scenes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// The sensor.
    pub sensor: Sensor,
    /// The resolution, "640x480" or "1280x1024".
    pub mode: String,
    /// The piece's true size, mm.
    pub piece_mm: Size,
    /// Scenes rendered.
    pub scenes: usize,
    /// Scenes whose frame was refused (not every measurand valid).
    pub refused: usize,
    /// Errors per measurand, mm.
    pub dimensions: PerMeasurand<Stats>,
    /// Per side kind ([`SIDE_NAMES`]): edge offsets in mm and in px.
    pub sides_mm: [Stats; 4],
    /// The same in pixels.
    pub sides_px: [Stats; 4],
    /// Every scene.
    pub results: Vec<SceneResult>,
}

/// The label of a mode.
pub fn mode_name(mode: Mode) -> String {
    let (w, h) = mode.size();
    format!("{w}x{h}")
}

/// Evaluates `poses` of [`PIECE_MM`] for one sensor and resolution; `on_scene` hears of each
/// scene done.
pub fn evaluate(
    sensor: Sensor,
    mode: Mode,
    poses: &[ScenePose],
    config: &MeasureConfig,
    on_scene: &mut dyn FnMut(&SceneResult),
) -> Result<Summary, SynthError> {
    evaluate_piece(sensor, mode, PIECE_MM, poses, config, on_scene)
}

/// [`evaluate`] for a piece of size `piece_mm`.
pub fn evaluate_piece(
    sensor: Sensor,
    mode: Mode,
    piece_mm: Size,
    poses: &[ScenePose],
    config: &MeasureConfig,
    on_scene: &mut dyn FnMut(&SceneResult),
) -> Result<Summary, SynthError> {
    let mut results = Vec::with_capacity(poses.len());
    for pose in poses {
        let r = evaluate_piece_scene(sensor, mode, piece_mm, pose, config)?;
        on_scene(&r);
        results.push(r);
    }
    Ok(summarise(sensor, mode, piece_mm, results))
}

/// The statistics over `results` of one sensor, resolution and piece.
fn summarise(sensor: Sensor, mode: Mode, piece_mm: Size, results: Vec<SceneResult>) -> Summary {
    let valid: Vec<PerMeasurand<f64>> = results.iter().filter_map(|r| r.errors_mm).collect();
    let sides: Vec<[[f64; 2]; 4]> = results.iter().filter_map(|r| r.sides).collect();
    let column = |m: Measurand| Stats::of(&valid.iter().map(|e| e[m]).collect::<Vec<_>>());
    let side =
        |k: usize, unit: usize| Stats::of(&sides.iter().map(|s| s[k][unit]).collect::<Vec<_>>());
    Summary {
        sensor,
        mode: mode_name(mode),
        piece_mm,
        scenes: results.len(),
        refused: results.len() - valid.len(),
        dimensions: PerMeasurand::from_fn(column),
        sides_mm: std::array::from_fn(|k| side(k, 0)),
        sides_px: std::array::from_fn(|k| side(k, 1)),
        results,
    }
}

/// The master block of the mastered tables, L × W × T, mm: a reference piece of the same
/// compound as [`PIECE_MM`], 1 mm thinner, as a line would keep one.
pub const MASTER_MM: Size = PerMeasurand::from_array([200.0, 150.0, 25.0]);

/// One sensor at one resolution before and after mastering.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MasteredSummary {
    /// The held-out scenes measured without a master.
    pub before: Summary,
    /// The same frames measured with the taught master; `None` when the master could not be
    /// taught.
    pub after: Option<Summary>,
    /// Teaching poses offered.
    pub teach_poses: usize,
    /// The fit, as `teach-master` prints it; `None` when refused.
    pub fit: Option<MasterFit>,
    /// Why the master could not be taught.
    pub refused: Option<String>,
}

/// Teaches a master as `teach-master` does, on one frame of the [`MASTER_MM`] block at each of
/// `teach` (poses, seeds and so dot patterns of their own), then measures the
/// [`PIECE_MM`] scenes of `held_out` without and with it. The same frame of each held-out
/// scene is measured both ways, so the difference is the master's alone.
pub fn evaluate_mastered(
    sensor: Sensor,
    mode: Mode,
    teach: &[ScenePose],
    held_out: &[ScenePose],
    config: &MeasureConfig,
    on_scene: &mut dyn FnMut(&str, usize),
) -> Result<MasteredSummary, SynthError> {
    let mut summaries =
        evaluate_mastered_pieces(sensor, mode, teach, held_out, &[PIECE_MM], config, on_scene)?;
    Ok(summaries.remove(0))
}

/// [`evaluate_mastered`] for each of `pieces` (at least one), with one master taught on
/// [`MASTER_MM`]: a line keeps one master block per compound, not one per piece size.
pub fn evaluate_mastered_pieces(
    sensor: Sensor,
    mode: Mode,
    teach: &[ScenePose],
    held_out: &[ScenePose],
    pieces: &[Size],
    config: &MeasureConfig,
    on_scene: &mut dyn FnMut(&str, usize),
) -> Result<Vec<MasteredSummary>, SynthError> {
    let mut uncorrected = config.clone();
    uncorrected.master = None;
    let projector = config.disparity.map(|d| d.projector).unwrap_or_default();
    let mut poses = Vec::with_capacity(teach.len());
    for (k, pose) in teach.iter().enumerate() {
        let rendered = render_scene(sensor, mode, pose, MASTER_MM)?;
        let m = measurer_for(&rendered.intrinsics, &uncorrected)?.measure(&rendered.depth);
        poses.push(MasterPose::from_measurement(&m, projector));
        on_scene("teach", k + 1);
    }
    let fitted = master::fit(&poses, MASTER_MM, projector);
    let mut mastered = uncorrected.clone();
    mastered.master = fitted.as_ref().ok().map(|f| f.model);
    let mut summaries = Vec::with_capacity(pieces.len());
    for &piece_mm in pieces {
        let (mut before, mut after) = (Vec::new(), Vec::new());
        for (k, pose) in held_out.iter().enumerate() {
            let rendered = render_scene(sensor, mode, pose, piece_mm)?;
            let m = measurer_for(&rendered.intrinsics, &uncorrected)?.measure(&rendered.depth);
            before.push(scene_result(pose, piece_mm, &m, &rendered));
            if mastered.master.is_some() {
                let m = measurer_for(&rendered.intrinsics, &mastered)?.measure(&rendered.depth);
                after.push(scene_result(pose, piece_mm, &m, &rendered));
            }
            on_scene("held out", k + 1);
        }
        summaries.push(MasteredSummary {
            before: summarise(sensor, mode, piece_mm, before),
            after: mastered
                .master
                .map(|_| summarise(sensor, mode, piece_mm, after)),
            teach_poses: teach.len(),
            refused: fitted.as_ref().err().map(|e| e.to_string()),
            fit: fitted.as_ref().ok().cloned(),
        });
    }
    Ok(summaries)
}

/// One table row of `s`: sensor, resolution, the `stage` column where there is one, scenes,
/// refused, and bias / sd / max of each measurand.
fn dimension_row(s: &Summary, stage: Option<&str>) -> String {
    let stage = stage.map_or(String::new(), |stage| format!(" {stage} |"));
    let cells: String = s
        .dimensions
        .values()
        .map(|d| format!(" {:+.3} / {:.3} / {:.3} |", d.mean, d.sd, d.max_abs))
        .collect();
    format!(
        "| {} | {} |{stage} {} | {} |{cells}\n",
        s.sensor.name(),
        s.mode,
        s.scenes,
        s.refused,
    )
}

/// The header cells of the measurands' columns (` L bias / sd / max |` …) and their
/// separators (`---|` …).
fn dimension_header() -> (String, String) {
    (
        Measurand::ALL
            .map(|m| format!(" {} bias / sd / max |", m.letter()))
            .concat(),
        "---|".repeat(Measurand::COUNT),
    )
}

/// `L, W, T`: the measurands' letters.
fn letters(separator: &str) -> String {
    Measurand::ALL.map(Measurand::letter).join(separator)
}

/// The before/after table of mastered summaries: one row per sensor, resolution and stage.
pub fn markdown_mastered(summaries: &[MasteredSummary]) -> String {
    let (header, rule) = dimension_header();
    let mut out = format!(
        "| sensor | resolution | master | scenes | refused |{header}\n|---|---|---|---|---|{rule}\n"
    );
    for m in summaries {
        out.push_str(&dimension_row(&m.before, Some("before")));
        match &m.after {
            Some(after) => out.push_str(&dimension_row(after, Some("after"))),
            None => out.push_str(&format!(
                "| {} | {} | after | — | — | not taught: {} | | |\n",
                m.before.sensor.name(),
                m.before.mode,
                m.refused.as_deref().unwrap_or("refused")
            )),
        }
    }
    out.push_str(&format!("\nMaster terms per sensor and resolution (common, projector px; thickness mm) and leave-one-pose-out RMS of {} (mm):\n\n{}", letters(", "), master_terms_header()));
    for m in summaries {
        out.push_str(&master_terms_row(m));
    }
    out.push_str(&format!("\n{}: measured − true, mm: mean (bias) / sample sd / max |error| over the measured held-out scenes; the same frames before and after.\n", letters(", ")));
    out
}

/// The master-terms table's header and separator lines.
fn master_terms_header() -> String {
    format!(
        "| sensor | resolution | valid teaching poses | a px | s px | t mm | LOO RMS {} |\n|---|---|---|---|---|---|---|\n",
        letters(" / ")
    )
}

/// The master-terms table's row of `m`'s sensor and resolution (empty when none was taught).
fn master_terms_row(m: &MasteredSummary) -> String {
    let Some(fit) = &m.fit else {
        return String::new();
    };
    let rms: Vec<String> = fit
        .loo
        .values()
        .map(|r| format!("{:.3}", r.rms_mm))
        .collect();
    format!(
        "| {} | {} | {} of {} | {:+.3} | {:+.3} | {:+.3} | {} |\n",
        m.before.sensor.name(),
        m.before.mode,
        fit.poses,
        m.teach_poses,
        fit.model.common_px,
        fit.model.projector_px,
        fit.model.thickness_mm,
        rms.join(" / ")
    )
}

/// A piece's name in [`PIECES`] and its size (the first measurand as given, the others to
/// 0.01 mm), else its size alone.
pub fn piece_name(piece_mm: Size) -> String {
    let join = |cell: &dyn Fn(usize, f64) -> String| {
        piece_mm
            .values()
            .enumerate()
            .map(|(k, v)| cell(k, *v))
            .collect::<Vec<_>>()
            .join(" × ")
    };
    PIECES
        .iter()
        .find(|(_, size)| *size == piece_mm)
        .map_or_else(
            || join(&|_, v| format!("{v}")),
            |(name, _)| {
                let size = join(&|k, v| {
                    if k == 0 {
                        format!("{v}")
                    } else {
                        format!("{v:.2}")
                    }
                });
                format!("{name} {size}")
            },
        )
}

/// The before/after table of mastered summaries of several pieces: one row per piece, sensor,
/// resolution and stage, the piece first; then the master terms once per sensor and resolution.
pub fn markdown_pieces(summaries: &[MasteredSummary]) -> String {
    let (header, rule) = dimension_header();
    let mut out = format!(
        "| piece | sensor | resolution | master | scenes | refused |{header}\n|---|---|---|---|---|---|{rule}\n"
    );
    for m in summaries {
        let piece = piece_name(m.before.piece_mm);
        out.push_str(&format!("| {piece} "));
        out.push_str(&dimension_row(&m.before, Some("before")));
        out.push_str(&format!("| {piece} "));
        match &m.after {
            Some(after) => out.push_str(&dimension_row(after, Some("after"))),
            None => out.push_str(&format!(
                "| {} | {} | after | — | — | not taught: {} | | |\n",
                m.before.sensor.name(),
                m.before.mode,
                m.refused.as_deref().unwrap_or("refused")
            )),
        }
    }
    out.push_str(&format!(
        "\nMaster terms (taught once per sensor and resolution on the {} mm block) and leave-one-pose-out RMS of {} (mm):\n\n{}",
        piece_name(MASTER_MM),
        letters(", "),
        master_terms_header()
    ));
    let mut seen: Vec<(Sensor, &str)> = Vec::new();
    for m in summaries {
        let key = (m.before.sensor, m.before.mode.as_str());
        if seen.contains(&key) {
            continue;
        }
        seen.push(key);
        out.push_str(&master_terms_row(m));
    }
    out.push_str(&format!("\n{}: measured − true, mm: mean (bias) / sample sd / max |error| over the measured held-out scenes; the same frames before and after.\n", letters(", ")));
    out
}

/// Which edges the colour rows measure with: the three `[measure] edges` settings, in table
/// order.
pub const EDGE_SETTINGS: [EdgeSource; 3] = [EdgeSource::Depth, EdgeSource::Color, EdgeSource::Auto];

/// One sensor, resolution and piece measured on the same frames with each of
/// [`EDGE_SETTINGS`], the colour camera beside the depth camera.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ColourSummary {
    /// Per setting of [`EDGE_SETTINGS`], the summary.
    pub by_edges: Vec<(EdgeSource, Summary)>,
    /// Per setting, frames whose colour stage fell back to depth for a dimension.
    pub fallbacks: Vec<usize>,
    /// The colour image's size, px.
    pub colour_size: [u32; 2],
}

/// A rendered scene's colour frame and the colour camera its recording would describe.
struct RenderedColour {
    frame: crate::frame::ColorFrame,
    camera: ColourCamera,
}

/// Renders one scene of a piece of size `piece_mm` at `pose` with the colour camera
/// `colour` (frame 0 of both cameras, as `synth --color` writes them).
fn render_colour_scene(
    sensor: Sensor,
    mode: Mode,
    pose: &ScenePose,
    piece_mm: Size,
    colour: &ColourOptions,
) -> Result<(Rendered, RenderedColour), SynthError> {
    let options = SynthOptions {
        length_mm: piece_mm[Measurand::Length],
        width_mm: piece_mm[Measurand::Width],
        thickness_mm: piece_mm[Measurand::Thickness],
        colour_camera: Some(*colour),
        ..scene_options(sensor, mode, pose)
    };
    let (layout, debris) = options.layout()?;
    let renderer = FrameRenderer::new(&options);
    let (_, _, depth) = renderer.render(&layout, &debris, 0)?;
    let missing = |reason: &str| SynthError::InvalidOption {
        option: "color",
        reason: reason.into(),
    };
    let (frame, _delay_us) = renderer
        .render_colour(&layout, &debris, 0)
        .ok_or_else(|| missing("no colour camera"))?;
    let model = renderer
        .colour_camera()
        .ok_or_else(|| missing("no colour camera"))?
        .model();
    let camera = ColourCamera::from_parts(
        model.registered_to_depth,
        (model.width, model.height),
        model.intrinsics,
        model.rotation,
        model.translation_mm,
        &options.intrinsics(),
    )
    .ok_or_else(|| missing("the colour camera's model is incomplete"))?;
    Ok((
        Rendered {
            depth,
            scene: renderer.scene(&layout, &debris, 0),
            intrinsics: options.intrinsics(),
        },
        RenderedColour { frame, camera },
    ))
}

/// Measures `poses` of a piece of size `piece_mm` with the colour camera `colour` once per
/// setting of [`EDGE_SETTINGS`] on the same depth and colour frames (still pieces: the
/// colour frame's delay moves nothing). `config`'s own `edges` is overridden.
pub fn evaluate_piece_colour(
    sensor: Sensor,
    mode: Mode,
    piece_mm: Size,
    poses: &[ScenePose],
    config: &MeasureConfig,
    colour: &ColourOptions,
    on_scene: &mut dyn FnMut(usize),
) -> Result<ColourSummary, SynthError> {
    let mut results: Vec<Vec<SceneResult>> = vec![Vec::new(); EDGE_SETTINGS.len()];
    let mut fallbacks = vec![0; EDGE_SETTINGS.len()];
    let mut colour_size = [0, 0];
    for (k, pose) in poses.iter().enumerate() {
        let (rendered, image) = render_colour_scene(sensor, mode, pose, piece_mm, colour)?;
        colour_size = [image.frame.width(), image.frame.height()];
        let view = ColourView {
            frame: &image.frame,
            camera: &image.camera,
            moved_mm: [0.0; 2],
        };
        for (j, &edges) in EDGE_SETTINGS.iter().enumerate() {
            let config = MeasureConfig {
                edges,
                ..config.clone()
            };
            let (m, outcome) = measurer_for(&rendered.intrinsics, &config)?
                .measure_with_colour(&rendered.depth, Some(&view));
            if outcome.as_ref().is_some_and(|o| o.fallback) {
                fallbacks[j] += 1;
            }
            let mut result = scene_result(pose, piece_mm, &m, &rendered);
            // Colour alone: the sides are the colour outline's (depth's rectangle else).
            if edges == EdgeSource::Color
                && result.errors_mm.is_some()
                && let Some(outline) = outcome.as_ref().and_then(|o| o.edges.as_ref())
                && let Some(sides) = colour_sides(&m, outline, &rendered)
            {
                result.sides = Some(sides);
            }
            results[j].push(result);
        }
        on_scene(k + 1);
    }
    Ok(ColourSummary {
        by_edges: EDGE_SETTINGS
            .iter()
            .zip(results)
            .map(|(&edges, r)| (edges, summarise(sensor, mode, piece_mm, r)))
            .collect(),
        fallbacks,
        colour_size,
    })
}

/// Per side kind, the colour outline's offset from the true top edge, [mm, px]: the
/// measurement with the outline's centre, axis and extent in place of depth's rectangle.
fn colour_sides(
    m: &Measurement,
    outline: &crate::measure::colour_edges::ColourEdges,
    rendered: &Rendered,
) -> Option<[[f64; 2]; 4]> {
    let piece = rendered
        .scene
        .blocks
        .iter()
        .find(|b| b.kind == BlockKind::Piece)?;
    let [length, width] = outline.extent_mm;
    let o = outline.sides_mm;
    let axis = Vector2::from(outline.axis);
    let normal = Vector2::new(-axis.y, axis.x);
    let centre = axis * ((o[0] - o[2]) / 2.0) + normal * ((o[1] - o[3]) / 2.0);
    let colour = Measurement {
        length_mm: Some(length?),
        width_mm: Some(width?),
        center_mm: Some([centre.x, centre.y]),
        yaw_deg: Some(axis.y.atan2(axis.x).to_degrees()),
        ..m.clone()
    };
    side_offsets(&colour, piece, rendered.intrinsics.fx)
}

/// The name `[measure] edges` gives a setting.
fn edges_name(edges: EdgeSource) -> &'static str {
    match edges {
        EdgeSource::Depth => "depth",
        EdgeSource::Color => "color",
        EdgeSource::Auto => "auto",
    }
}

/// The colour table: one row per piece, sensor, resolution and edges setting, with the
/// frames whose colour fell back to depth.
pub fn markdown_colour(summaries: &[ColourSummary]) -> String {
    let (header, rule) = dimension_header();
    let mut out = format!(
        "| piece | sensor | resolution | colour | edges | fallback | scenes | refused |{header}\n|---|---|---|---|---|---|---|---|{rule}\n"
    );
    for c in summaries {
        for ((edges, s), fallbacks) in c.by_edges.iter().zip(&c.fallbacks) {
            out.push_str(&format!(
                "| {} | {} | {} | {}x{} | {} | {} |",
                piece_name(s.piece_mm),
                s.sensor.name(),
                s.mode,
                c.colour_size[0],
                c.colour_size[1],
                edges_name(*edges),
                fallbacks,
            ));
            let cells: String = s
                .dimensions
                .values()
                .map(|d| format!(" {:+.3} / {:.3} / {:.3} |", d.mean, d.sd, d.max_abs))
                .collect();
            out.push_str(&format!(" {} | {} |{cells}\n", s.scenes, s.refused));
        }
    }
    out.push_str("\nEdge offsets of depth's rectangle and of the colour outline (edges = color), measured side outside the true one positive, mean ± sd (mm):\n\n| piece | sensor | resolution | edges |");
    for name in SIDE_NAMES {
        out.push_str(&format!(" {name} |"));
    }
    out.push_str("\n|---|---|---|---|---|---|---|---|\n");
    for c in summaries {
        for (edges, s) in c.by_edges.iter().filter(|(e, _)| *e != EdgeSource::Auto) {
            out.push_str(&format!(
                "| {} | {} | {} | {} |",
                piece_name(s.piece_mm),
                s.sensor.name(),
                s.mode,
                edges_name(*edges)
            ));
            for mm in &s.sides_mm {
                out.push_str(&format!(" {:+.3} ± {:.3} |", mm.mean, mm.sd));
            }
            out.push('\n');
        }
    }
    out.push_str(&format!(
        "\n{}: measured − true, mm: mean (bias) / sample sd / max |error| over the measured scenes; the same depth and colour frames for each edges setting; fallback: frames where colour was too weak for a dimension and depth gave it.\n",
        letters(", ")
    ));
    out
}

/// The markdown tables of `summaries`: dimensions, then edge offsets per side.
pub fn markdown(summaries: &[Summary]) -> String {
    let (header, rule) = dimension_header();
    let mut out =
        format!("| sensor | resolution | scenes | refused |{header}\n|---|---|---|---|{rule}\n");
    for s in summaries {
        out.push_str(&dimension_row(s, None));
    }
    out.push_str("\nEdge offsets, measured side outside the true one positive, mean ± sd (mm; px):\n\n| sensor | resolution |");
    for name in SIDE_NAMES {
        out.push_str(&format!(" {name} |"));
    }
    out.push_str("\n|---|---|---|---|---|---|\n");
    for s in summaries {
        out.push_str(&format!("| {} | {} |", s.sensor.name(), s.mode));
        for k in 0..4 {
            let (mm, px) = (&s.sides_mm[k], &s.sides_px[k]);
            out.push_str(&format!(
                " {:+.3} ± {:.3} mm; {:+.2} ± {:.2} px |",
                mm.mean, mm.sd, px.mean, px.sd
            ));
        }
        out.push('\n');
    }
    out.push_str(&format!(
        "\n{}: measured − true, mm: mean (bias) / sample sd / max |error| over the measured scenes.\n",
        letters(", ")
    ));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stats(mean: f64) -> Stats {
        Stats {
            mean,
            sd: 0.25,
            max_abs: 1.5,
            n: 3,
        }
    }

    fn summary(piece_mm: Size) -> Summary {
        Summary {
            sensor: Sensor::Rules,
            mode: "640x480".into(),
            piece_mm,
            scenes: 4,
            refused: 1,
            dimensions: PerMeasurand::from_array([stats(0.125), stats(-0.5), stats(0.0)]),
            sides_mm: [stats(0.0); 4],
            sides_px: [stats(0.0); 4],
            results: Vec::new(),
        }
    }

    #[test]
    fn the_tables_list_each_measurand_in_order_with_its_letter() {
        // The column layout the tables in docs/metrology.md were made with.
        let table = markdown(&[summary(PIECE_MM)]);
        let lines: Vec<&str> = table.lines().collect();
        assert_eq!(
            lines[0],
            "| sensor | resolution | scenes | refused | L bias / sd / max | W bias / sd / max | T bias / sd / max |"
        );
        assert_eq!(lines[1], "|---|---|---|---|---|---|---|");
        assert_eq!(
            lines[2],
            "| rules | 640x480 | 4 | 1 | +0.125 / 0.250 / 1.500 | -0.500 / 0.250 / 1.500 | +0.000 / 0.250 / 1.500 |"
        );
        assert!(table.ends_with(
            "\nL, W, T: measured − true, mm: mean (bias) / sample sd / max |error| over the measured scenes.\n"
        ));
    }

    #[test]
    fn the_colour_table_has_a_row_per_edges_setting_with_its_fallbacks() {
        let colour = ColourSummary {
            by_edges: EDGE_SETTINGS
                .iter()
                .map(|&e| (e, summary(ALIQUOT_MM)))
                .collect(),
            fallbacks: vec![0, 2, 1],
            colour_size: [1280, 720],
        };
        let table = markdown_colour(&[colour]);
        let lines: Vec<&str> = table.lines().collect();
        assert_eq!(
            lines[0],
            "| piece | sensor | resolution | colour | edges | fallback | scenes | refused | L bias / sd / max | W bias / sd / max | T bias / sd / max |"
        );
        assert_eq!(
            lines[3],
            "| aliquot 150.17 × 37.00 × 25.98 | rules | 640x480 | 1280x720 | color | 2 | 4 | 1 | +0.125 / 0.250 / 1.500 | -0.500 / 0.250 / 1.500 | +0.000 / 0.250 / 1.500 |"
        );
        assert!(lines[4].contains("| auto | 1 |"), "{}", lines[4]);
        // The side table: depth and colour rows, not the fused one.
        assert_eq!(table.matches("| rules | 640x480 | depth |").count(), 1);
        assert_eq!(table.matches("| rules | 640x480 | color |").count(), 1);
        assert_eq!(table.matches("| rules | 640x480 | auto |").count(), 0);
    }

    #[test]
    fn mastered_tables_name_the_piece_stage_and_terms() {
        let fit = MasterFit {
            model: master::MasterModel::none(ProjectorSide::Right),
            poses: 7,
            loo_per_pose_mm: Vec::new(),
            loo: PerMeasurand::from_fn(|m| master::LooResidual {
                rms_mm: 0.1 * (m.index() + 1) as f64,
                ..master::LooResidual::default()
            }),
            raw_error_mm: Vec::new(),
            condition: 2.0,
        };
        let mastered = MasteredSummary {
            before: summary(ALIQUOT_MM),
            after: Some(summary(ALIQUOT_MM)),
            teach_poses: 8,
            fit: Some(fit),
            refused: None,
        };
        let table = markdown_pieces(&[mastered]);
        let lines: Vec<&str> = table.lines().collect();
        assert_eq!(
            lines[0],
            "| piece | sensor | resolution | master | scenes | refused | L bias / sd / max | W bias / sd / max | T bias / sd / max |"
        );
        assert_eq!(lines[1], "|---|---|---|---|---|---|---|---|---|");
        assert_eq!(
            lines[3],
            "| aliquot 150.17 × 37.00 × 25.98 | rules | 640x480 | after | 4 | 1 | +0.125 / 0.250 / 1.500 | -0.500 / 0.250 / 1.500 | +0.000 / 0.250 / 1.500 |"
        );
        assert!(table.contains(
            "on the 200 × 150 × 25 mm block) and leave-one-pose-out RMS of L, W, T (mm):"
        ));
        assert!(table.contains(
            "| sensor | resolution | valid teaching poses | a px | s px | t mm | LOO RMS L / W / T |\n"
        ));
        assert!(table.contains(
            "| rules | 640x480 | 7 of 8 | +0.000 | +0.000 | +0.000 | 0.100 / 0.200 / 0.300 |\n"
        ));
        assert_eq!(piece_name(PIECE_MM), "slab 200 × 150.00 × 26.00");
        assert_eq!(
            piece_name(PerMeasurand::from_array([1.5, 2.0, 3.25])),
            "1.5 × 2 × 3.25"
        );
    }
}
